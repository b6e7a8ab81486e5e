"""What docs/results/<run>/ keeps of a run folder: the small artefacts, copied, and the sha256 of
everything else (intermediate checkpoints, actor files, replays, TensorBoard logs), listed.

Kept: metrics.csv, times.csv (the wall times), evaluations.csv (the periodic evaluations), the
resolved scenario.toml, run.json and the checkpoint manifest (manifest.json), the final evaluations
(evaluation/NAME.json, episode counts inside) and, for a complete full-scale run only, its final models
(studies.paper.runs.Run.final_checkpoints) under checkpoints/. `artefacts.json` lists every file of the
run folder with its size and sha256, and whether it was copied.

The copies of run.json, scenario.toml and the evaluation JSONs name no path of the machine that ran
them: a path under the runs root is written `runs/...`, a path into a checkout of piste as the
checkout's own path (`scenarios/...`, `bindings/python/...`). Such a copy's bytes differ from the run
folder's file, so artefacts.json gives its own sha256 beside the original's (`copy_sha256`; absent
where the copy is the file, byte for byte). A final
evaluation that does not record piste's commit gets the run's (`commit_from`: the final evaluations
run in the process that last wrote run.json).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from piste.errors import PisteIOError
from piste.files import sha256_file, write_atomically
from piste.run_folder import CHECKPOINTS, EVALUATION, EVALUATIONS, MANIFEST, METRICS, RUN_JSON, SCENARIO, TIMES
from studies.paper.paths import relative_path, relative_paths
from studies.paper.runs import Run

#: Files copied, run folder path -> path under docs/results/<run>/.
SMALL = {
    METRICS: METRICS,
    TIMES: TIMES,
    EVALUATIONS: EVALUATIONS,
    SCENARIO: SCENARIO,
    RUN_JSON: RUN_JSON,
    f"{CHECKPOINTS}/{MANIFEST}": MANIFEST,
}


def with_commit(text: str, commit: object) -> str:
    """An evaluation JSON with piste's commit added from its run's run.json, if it records none."""
    r = json.loads(text)
    if "commit" in r or not isinstance(commit, str):
        return text
    r["commit"], r["commit_from"] = commit, "run.json (the final evaluations ran in the run's last process)"
    return json.dumps(r, indent=2) + "\n"


def _copy(src: Path, dst: Path) -> None:
    try:
        dst.parent.mkdir(parents=True, exist_ok=True)
        tmp = dst.with_name(f".{dst.name}.tmp")
        shutil.copyfile(src, tmp)
        tmp.replace(dst)
    except OSError as e:
        raise PisteIOError(f"{dst}: cannot copy {src} there ({e.strerror or e})") from None


def _write(text: str, dst: Path) -> None:
    try:
        dst.parent.mkdir(parents=True, exist_ok=True)
        write_atomically(dst, text.encode("utf-8"))
    except OSError as e:
        raise PisteIOError(f"{dst}: cannot write it ({e.strerror or e})") from None


def collect(run: Run, dest: Path, runs_root: Path) -> dict[str, Any]:
    """Copies the run's small artefacts into `dest` and writes `dest/artefacts.json`; returns it."""
    copied: dict[str, str] = {}
    for rel, target in SMALL.items():
        if (run.folder / rel).is_file():
            copied[rel] = target
    for name in run.evaluations:
        copied[f"{EVALUATION}/{name}.json"] = f"{EVALUATION}/{name}.json"
    if run.full_scale and run.complete:  # an unfinished run's last checkpoint is an intermediate one
        for e in run.final_checkpoints():
            copied[f"{CHECKPOINTS}/{e['file']}"] = f"{CHECKPOINTS}/{e['file']}"
    files = []
    for f in sorted(p for p in run.folder.rglob("*") if p.is_file() and not p.name.startswith(".")):
        rel = f.relative_to(run.folder).as_posix()
        entry: dict[str, Any] = {"file": rel, "bytes": f.stat().st_size, "sha256": sha256_file(f)}
        entry["copied"] = copied.get(rel)
        if rel in copied and (rel in (RUN_JSON, SCENARIO) or rel.startswith(f"{EVALUATION}/")):
            text = relative_paths(f.read_text(encoding="utf-8"), str(runs_root.resolve()))
            if rel.startswith(f"{EVALUATION}/"):
                text = with_commit(text, run.data.get("commit"))
            _write(text, dest / copied[rel])
            copy_sha = sha256_file(dest / copied[rel])
            if copy_sha != entry["sha256"]:  # a portable run's files often need no rewriting
                entry["copy_sha256"] = copy_sha
        elif rel in copied:
            _copy(f, dest / copied[rel])
        files.append(entry)
    folder = relative_path(str(run.folder.resolve()), str(runs_root.resolve()))
    listing = {"run": run.name, "folder": folder, "status": run.status, "files": files}
    write_atomically(dest / "artefacts.json", (json.dumps(listing, indent=2) + "\n").encode())
    return listing


def collect_evaluation(src: Path, dest: Path, runs_root: Path) -> Path:
    """A cross evaluation's table (Table 2), copied into `dest` under its own name, its paths made
    relative; returns the copy."""
    _write(relative_paths(src.read_text(encoding="utf-8"), str(runs_root.resolve())), dest / src.name)
    return dest / src.name
