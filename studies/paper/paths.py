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
#: An export in piste's actor cache (an evaluation's `a_engine`): named by the checkpoint's sha256,
#: so the cache's place on the machine that ran it says nothing a reader can use.
_CACHED_ACTOR = re.compile(r"/piste/actors/([0-9a-f]{64}/.+)$")


def relative_path(p: str, runs_root: str) -> str:
    """An absolute path made relative: under `runs_root` (absolute) as `runs/...`, into a checkout of
    piste as this checkout's path, an export in piste's actor cache as `<piste cache>/actors/...`;
    anything else as it is."""
    root = runs_root.rstrip("/")
    if p == root or p.startswith(root + "/"):
        return PurePosixPath(RUNS, p[len(root) + 1 :]).as_posix()
    cached = _CACHED_ACTOR.search(p)
    if cached:
        return f"<piste cache>/actors/{cached.group(1)}"
    parts = PurePosixPath(p).parts[1:] if p.startswith("/") else ()
    for i in range(1, len(parts)):
        tail = PurePosixPath(*parts[i:])
        if tail.parts[0] in ("scenarios", "rules", "bindings", "studies") and (CHECKOUT / tail).exists():
            return tail.as_posix()
    return p


def relative_paths(text: str, runs_root: str) -> str:
    """`text` (JSON or TOML) with each quoted absolute path made relative (`relative_path`)."""
    return _QUOTED_ABSOLUTE.sub(lambda m: f'"{relative_path(m.group(1), runs_root)}"', text)
