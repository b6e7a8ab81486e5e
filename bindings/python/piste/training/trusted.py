"""`piste run --resume --trust-folder`: a run folder of format 1, whose resume state piste kept as pickles
(`.state` files, `.replay.pkl` buffers, the episode buffers inside the zips' pickled `data`), rewritten
into format 2 (JSON and .npy arrays, `piste.training.checkpoints`) before it resumes. Unpickling runs
whatever code the pickles hold, so this happens only when the user says they trust who wrote the folder;
without the flag a format-1 folder is refused (`refuse_untrusted`). The one table of the module paths
piste had before its modules moved (`OLD_PATHS`) serves these pickles alone.
"""

from __future__ import annotations

import base64
import importlib
import io
import json
import pickle
from pathlib import Path
from typing import Any

from piste.errors import ConfigError
from piste.files import sha256_file, vouched_bytes, write_atomically
from piste.run_folder import MANIFEST_FORMAT, MANIFEST_VERSION, RUN_FORMAT, RunFolder
from piste.training.checkpoints import REPLAY_SUFFIX, STATE_SUFFIX, replay_bytes, save_state
from piste.training.run_state import rng_to_json
from piste.training.safe_load import STATE_KEYS

#: The format whose folders only --trust-folder resumes.
PICKLED_FORMAT = 1
FLAG = "--trust-folder"

#: Old module path -> the module it is now (the package's modules before they moved into sub-packages).
OLD_PATHS = {
    "piste._config": "piste.arguments",
    "piste.env": "piste.envs.single",
    "piste.vec_env": "piste.envs.vector",
    "piste.shm": "piste.envs.shm",
    "piste.parallel": "piste.envs.parallel",
    "piste.arena": "piste.envs.arena",
    "piste.ownership": "piste.envs.ownership",
    "piste.python_opponent": "piste.players.python",
    "piste.opponents": "piste.players.resolve",
    "piste.checkpoint": "piste.players.actor",
    "piste.checkpoint_reader": "piste.players.checkpoint_reader",
    "piste.runner": "piste.training.runner",
    "piste.scenario": "piste.training.scenario",
    "piste.checkpoints": "piste.training.checkpoints",
    "piste.resume": "piste.training.resume",
    "piste.runlock": "piste.training.runlock",
    "piste.algorithms": "piste.training.algorithms",
    "piste.metrics": "piste.training.metrics",
    "piste.tournament": "piste.evaluation.tournament",
    "piste.render": "piste.envs.render",
    "piste.video": "piste.media.video",
    "piste.clips": "piste.media.clips",
    "piste.plots": "piste.media.plots",
    "piste.cli_media": "piste.cli.media",
    "piste.cli_scenarios": "piste.cli.scenarios",
    "piste.argtypes": "piste.cli.argtypes",
    "piste.grid_report": "piste.report.grid",
}
#: (module, name) -> the module a class is in now, where it left its module.
OLD_NAMES = {
    ("piste.runner", "LRSchedule"): "piste.training.lr_schedule",
    ("piste.training.runner", "LRSchedule"): "piste.training.lr_schedule",
}


def refuse_untrusted(out: Path) -> None:
    raise ConfigError(
        f"{out}: run folder format {PICKLED_FORMAT} keeps its resume state as pickles, which run code when read; "
        f"this piste resumes format {RUN_FORMAT} without reading any. If you trust whoever wrote this folder, "
        f"resume it with {FLAG} (it is rewritten into format {RUN_FORMAT} first)"
    )


class _OldPaths(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        module = OLD_NAMES.get((module, name)) or OLD_PATHS.get(module, module)
        return getattr(importlib.import_module(module), name)


def _unpickle(data: bytes) -> Any:
    return _OldPaths(io.BytesIO(data)).load()


def _episode_buffers(zip_bytes: bytes) -> dict[str, Any]:
    """The episode buffers of a format-1 checkpoint zip (pickled in its `data`)."""
    import zipfile

    data = json.loads(zipfile.ZipFile(io.BytesIO(zip_bytes)).read("data"))
    out = {}
    for k in STATE_KEYS:
        v = data.get(k)
        if isinstance(v, dict) and ":serialized:" in v:
            out[k] = [dict(e) if isinstance(e, dict) else e for e in _unpickle(base64.b64decode(v[":serialized:"]))]
    return out


def convert(out: Path) -> None:
    """Rewrites a trusted format-1 folder into format 2: each complete checkpoint's state (and the
    latest replay buffer) as data, the manifest naming the new files, then run.json's format. New
    files are written before anything names them, so a kill at any point leaves a folder that resumes
    (a second trusted resume finishes the conversion)."""
    folder = RunFolder(out)
    manifest = folder.manifest()
    ck = folder.checkpoints
    old_files: list[Path] = []
    for e in manifest.entries:
        name = e.get("state_file")
        if not isinstance(name, str) or name.endswith(STATE_SUFFIX):
            continue
        spath = ck / name
        try:
            complete = sha256_file(spath) == e.get("state_sha256") and sha256_file(ck / e["file"]) == e["sha256"]
        except OSError:
            complete = False
        if not complete:
            continue  # not resumable in format 1 either (`Manifest.last_complete` skips it)
        state = _unpickle(vouched_bytes(spath, e["state_sha256"], "state file"))
        if e.get("algorithm") != "DAC":
            state["buffers"] = _episode_buffers(vouched_bytes(ck / e["file"], e["sha256"], "checkpoint"))
        if state.get("rng") is not None:
            state["rng"] = rng_to_json(state["rng"])
        replay = state.get("replay")
        if isinstance(replay, str) and not replay.endswith(REPLAY_SUFFIX):
            rpath = ck / replay
            if rpath.exists():
                buffer = _unpickle(vouched_bytes(rpath, e.get("replay_sha256"), "replay buffer"))
                new_replay = ck / (replay.removesuffix(".replay.pkl") + REPLAY_SUFFIX)
                body = replay_bytes(buffer)
                write_atomically(new_replay, body)
                state["replay"] = new_replay.name
                from piste.files import sha256_bytes

                e["replay_sha256"] = sha256_bytes(body)
                old_files.append(rpath)
        new_state = ck / (name.removesuffix(".state") + STATE_SUFFIX)
        e["state_sha256"] = save_state(state, new_state)
        e["state_file"] = new_state.name
        old_files.append(spath)
    doc = {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, "checkpoints": manifest.entries}
    write_atomically(manifest.path, (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode())
    run = json.loads(folder.run_json.read_text(encoding="utf-8"))
    run["format"] = RUN_FORMAT
    run["converted_from_format"] = PICKLED_FORMAT
    write_atomically(folder.run_json, (json.dumps(run, indent=2) + "\n").encode())
    for f in old_files:
        f.unlink(missing_ok=True)
