"""Paths as the committed run files and the page name them: relative, never a path of the machine
that ran the run (studies.paper.collect writes the copies so)."""

from __future__ import annotations

import re
from pathlib import Path, PurePosixPath

#: The checkout this study belongs to: a path into any checkout of piste is written as this one's.
CHECKOUT = Path(__file__).resolve().parents[2]
#: What the copies name as the runs root.
RUNS = "runs"
_QUOTED_ABSOLUTE = re.compile(r'"(/[^"\\]*)"')


def relative_path(p: str, runs_root: str) -> str:
    """An absolute path made relative: under `runs_root` (absolute) as `runs/...`, into a checkout of
    piste as this checkout's path; anything else as it is."""
    root = runs_root.rstrip("/")
    if p == root or p.startswith(root + "/"):
        return PurePosixPath(RUNS, p[len(root) + 1 :]).as_posix()
    parts = PurePosixPath(p).parts[1:] if p.startswith("/") else ()
    for i in range(1, len(parts)):
        tail = PurePosixPath(*parts[i:])
        if tail.parts[0] in ("scenarios", "rules", "bindings", "studies") and (CHECKOUT / tail).exists():
            return tail.as_posix()
    return p


def relative_paths(text: str, runs_root: str) -> str:
    """`text` (JSON or TOML) with each quoted absolute path made relative (`relative_path`)."""
    return _QUOTED_ABSOLUTE.sub(lambda m: f'"{relative_path(m.group(1), runs_root)}"', text)
