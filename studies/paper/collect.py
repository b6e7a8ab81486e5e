"""What docs/results/<run>/ keeps of a run folder: the small artefacts, copied, and the sha256 of
everything else (intermediate checkpoints, actor files, replays, TensorBoard logs), listed.

Kept: metrics.csv, times.csv (the wall times), the resolved scenario.toml, run.json and the checkpoint
manifest (manifest.json), the final evaluations (evaluation/NAME.json, episode counts inside) and,
for a complete full-scale run only, its final models (studies.paper.runs.Run.final_checkpoints) under
checkpoints/. `artefacts.json` lists every file of the run folder with its size and sha256, and
whether it was copied.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from piste.errors import PisteIOError
from piste.files import sha256_file, write_atomically
from piste.run_folder import CHECKPOINTS, EVALUATION, MANIFEST, METRICS, RUN_JSON, SCENARIO, TIMES
from studies.paper.runs import Run

#: Files copied as they are, run folder path -> path under docs/results/<run>/.
SMALL = {
    METRICS: METRICS,
    TIMES: TIMES,
    SCENARIO: SCENARIO,
    RUN_JSON: RUN_JSON,
    f"{CHECKPOINTS}/{MANIFEST}": MANIFEST,
}


def _copy(src: Path, dst: Path) -> None:
    try:
        dst.parent.mkdir(parents=True, exist_ok=True)
        tmp = dst.with_name(f".{dst.name}.tmp")
        shutil.copyfile(src, tmp)
        tmp.replace(dst)
    except OSError as e:
        raise PisteIOError(f"{dst}: cannot copy {src} there ({e.strerror or e})") from None


def collect(run: Run, dest: Path) -> dict[str, Any]:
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
        if rel in copied:
            _copy(f, dest / copied[rel])
        files.append({"file": rel, "bytes": f.stat().st_size, "sha256": sha256_file(f), "copied": copied.get(rel)})
    listing = {"run": run.name, "folder": str(run.folder), "status": run.status, "files": files}
    write_atomically(dest / "artefacts.json", (json.dumps(listing, indent=2) + "\n").encode())
    return listing


def collect_evaluation(src: Path, dest: Path) -> None:
    """A cross evaluation's table (Table 2), copied into `dest` under its own name."""
    _copy(src, dest / src.name)
