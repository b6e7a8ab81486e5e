"""No source file of piste reaches 1,000 lines (inline tests included): a file that grows past that
holds more than one concept and is split by concept."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 1000


def _sources() -> list[Path]:
    listed = subprocess.run(["git", "ls-files", "*.rs", "*.py"], cwd=ROOT, capture_output=True, text=True, check=True)
    return [ROOT / f for f in listed.stdout.split()]


def test_no_source_file_reaches_1000_lines() -> None:
    files = _sources()
    assert len(files) > 100, "the listing found the project's sources"
    long = {f.relative_to(ROOT).as_posix(): n for f in files if (n := len(f.read_text().splitlines())) >= LIMIT}
    assert not long, f"files of {LIMIT} lines or more (split them by concept): {long}"
