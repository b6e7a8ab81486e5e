"""The page from the committed run data alone: `piste results --from-docs` lays out, in a temporary
runs root, the run folders the manifest names as far as docs/results/<run>/ keeps them (metrics.csv,
times.csv, run.json, scenario.toml, the checkpoint manifest, the final evaluations, the evaluations'
tables), and builds the page from there. The original run folders are not needed, so the committed page
can be checked against its data anywhere (studies/tests/test_paper_committed.py); the artefact folders
themselves are left as committed (their artefacts.json describes the original folder, which is gone).
"""

from __future__ import annotations

import shutil
from pathlib import Path

from piste.errors import PisteIOError
from piste.run_folder import CHECKPOINTS, EVALUATION, MANIFEST, METRICS, RUN_JSON, SCENARIO, TIMES
from studies.paper.manifest import first_names, load_manifest

#: docs/results/<run>/ path -> the path in the run folder (collect.SMALL, read the other way).
_KEPT = {METRICS: METRICS, TIMES: TIMES, SCENARIO: SCENARIO, RUN_JSON: RUN_JSON, MANIFEST: f"{CHECKPOINTS}/{MANIFEST}"}


def _copy(src: Path, dst: Path) -> None:
    try:
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)
    except OSError as e:
        raise PisteIOError(f"{dst}: cannot copy {src} there ({e.strerror or e})") from None


def runs_from_docs(manifest: Path, results: Path, root: Path, only: set[str] | None = None) -> None:
    """Writes under `root` each run folder (and evaluation table) that `manifest` names (or those of
    the entries named in `only`), from what `results` (docs/results/) keeps of it; an entry with nothing
    kept is left absent (it reads "not run")."""
    first: dict[Path, str] = {}  # a run serving several claims is kept under its first name (build.build)
    entries = load_manifest(manifest, root)
    kept_as = first_names(entries)
    for e in entries:
        if only is not None and e.name not in only:
            first.setdefault(e.path, e.name)
            continue
        if e.kind == "evaluation":
            src = results / kept_as[e.path] / e.path.name
            if src.is_file():
                _copy(src, e.path)
            continue
        kept = results / first.setdefault(e.path, e.name)
        if not (kept / RUN_JSON).is_file() or (e.path / RUN_JSON).is_file():
            continue
        for rel, target in _KEPT.items():
            if (kept / rel).is_file():
                _copy(kept / rel, e.path / target)
        for f in sorted((kept / EVALUATION).glob("*.json")):
            _copy(f, e.path / EVALUATION / f.name)
