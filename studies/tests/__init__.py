"""The studies' own tests (pytest collects them with the package's: pytest.ini's testpaths)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

#: The checkout the studies belong to.
ROOT = Path(__file__).resolve().parents[2]


def run_piste(*args: str, check: bool = False) -> subprocess.CompletedProcess[str]:
    """`piste ARGS` in a subprocess of this interpreter, from the checkout (whose `piste results` loads the study)."""
    proc = subprocess.run(
        [sys.executable, "-m", "piste.cli", *args], capture_output=True, text=True, timeout=300, cwd=ROOT
    )
    assert not check or proc.returncode == 0, (
        f"piste {' '.join(args)} exited {proc.returncode}:\n{proc.stdout}{proc.stderr}"
    )
    return proc
