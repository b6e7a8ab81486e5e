"""A run's folder set up: made new (refused when it holds anything), or checked and tidied for `--resume`,
with the resolved scenario (scenario.toml) and the facts of the run (run.json) written once. What the
folder holds is `piste.run_folder`'s."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from piste.actor_file import SUFFIX as ACTOR_SUFFIX
from piste.errors import ConfigError, PisteIOError
from piste.files import remove_leftovers, write_atomically
from piste.run_folder import RUN_FORMAT, RunFolder
from piste.shipped import SPORTS, sport_path
from piste.training import trusted
from piste.training.checkpoints import source_commit, versions
from piste.training.resume import check_same_scenario, read_run_json
from piste.training.runlock import LOCK_NAME
from piste.training.scenario import Scenario, dumps


def refuse_not_folder(out: Path) -> None:
    """A run folder's path that names a file (or a device, /dev/null) is refused before anything is written."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: --out names a file, not a folder; choose a folder for the run")


def refuse_nonempty(out: Path) -> None:
    refuse_not_folder(out)
    if out.exists() and any(f.name != LOCK_NAME for f in out.iterdir()):
        raise ConfigError(f"{out}: the folder exists and is not empty; choose another --out, or --resume it")


def open_for_resume(
    out: Path, data: dict[str, Any], *, trust_folder: bool = False
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The run's own scenario (refused unless the one given now means the same) and the checkpoint to
    continue from (None: none is complete yet). A folder of the pickled format 1 is refused unless
    `trust_folder`, and then rewritten into the current format (`piste.training.trusted`)."""
    refuse_not_folder(out)
    saved = read_run_json(out, RUN_FORMAT, trusted.PICKLED_FORMAT)
    if saved["format"] == trusted.PICKLED_FORMAT and not trust_folder:
        trusted.refuse_untrusted(out)
    saved["scenario"] = located(saved["scenario"], out)
    # Refused unless the scenario given now means the same (seed, steps scale, every value).
    rules = check_same_scenario(out, data, saved["scenario"])
    if saved["format"] == trusted.PICKLED_FORMAT:
        trusted.convert(out)
    data = saved["scenario"]
    if rules is not None:
        data["env"]["rules"] = rules  # the run's own rules, found at another place
    folder = RunFolder(out)
    for d in folder.subfolders():
        # A folder copied without its empty subfolders (git, some sync tools) resumes too.
        d.mkdir(parents=True, exist_ok=True)
        remove_leftovers(d)
    return data, folder.manifest().last_complete()


#: The files a scenario names, by how their names end: kept relative to the run folder.
_FILES = (".rules", ".zip", ACTOR_SUFFIX, ".toml")
#: Keys whose strings are words, never files, whatever they end with.
_TEXT = {"name", "description", "reproduces"}


def _shipped_sport(path: str) -> str | None:
    """The name of the shipped sport whose file `path` is, if it is one."""
    p = Path(path)
    if p.stem in SPORTS and p.resolve() == sport_path(p.stem).resolve():
        return p.stem
    return None


def portable(value: Any, out: Path, key: Any = None) -> Any:
    """A scenario (or command line) as run.json and scenario.toml keep it: no absolute path of the
    machine that ran it, so the folder can be moved, committed and read elsewhere. A shipped sport is
    kept by name (its sha256 beside it, `rules_sha256`), every other file relative to the run folder.
    `located` is its inverse."""
    if isinstance(value, dict):
        return {k: portable(v, out, k) for k, v in value.items()}
    if isinstance(value, list):
        return [portable(v, out, key) for v in value]
    if (
        isinstance(value, str)
        and key not in _TEXT
        and os.path.isabs(value)
        and (value.endswith(_FILES) or Path(value).is_dir())
    ):
        sport = _shipped_sport(value) if key == "rules" else None
        return sport or os.path.relpath(value, out.resolve())
    return value


def located(value: Any, out: Path, key: Any = None) -> Any:
    """A scenario read back from run.json with its files where they are now: a sport's name is its
    shipped file, a relative file is read from the run folder (a run.json with absolute paths, as
    written before, is read as it is)."""
    if isinstance(value, dict):
        return {k: located(v, out, k) for k, v in value.items()}
    if isinstance(value, list):
        return [located(v, out, key) for v in value]
    if isinstance(value, str) and key == "rules" and value in SPORTS:
        return str(sport_path(value))
    if isinstance(value, str) and key not in _TEXT and value.endswith(_FILES) and not os.path.isabs(value):
        return os.path.normpath(out.resolve() / value)
    return value


def create(out: Path, data: dict[str, Any], argv: list[str]) -> None:
    """The folder of a new run, with scenario.toml and run.json."""
    refuse_not_folder(out)
    folder = RunFolder(out)
    try:
        refuse_nonempty(out)
        for d in folder.subfolders():
            d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise PisteIOError(f"{e.filename or out}: cannot create the run folder: {e.strerror or e}") from None
    kept = portable(data, out)
    write_atomically(folder.scenario, dumps(kept).encode())
    run = {
        "format": RUN_FORMAT,
        "scenario": kept,
        "versions": versions(),
        "argv": portable(argv, out),
        "commit": source_commit(),
    }
    write_atomically(folder.run_json, (json.dumps(run, indent=2) + "\n").encode())


def file_len(p: Path) -> int:
    return p.stat().st_size if p.exists() else 0


def truncate(p: Path, n: int) -> None:
    """Cuts a CSV back to its length at a checkpoint (rows written after it are written again)."""
    if p.exists():
        with open(p, "r+b") as f:
            f.truncate(n)
            f.flush()
            os.fsync(f.fileno())


def default_out(scenario: Scenario) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{scenario.name}-{stamp}"
    out, k = base, 1
    while out.exists():
        out = Path(f"{base}-{k}")
        k += 1
    return out
