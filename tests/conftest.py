"""End-to-end tests: the `piste` command as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from piste.envs.render import import_mujoco

# MuJoCo reads its GL backend once, at import, and must be loaded after triton (import_mujoco says
# why): imported here, before any test module, a test that imports mujoco itself (the oracles) does
# not leave the tests after it in this process unable to render headless.
import_mujoco()

ROOT = Path(__file__).resolve().parent.parent
SPORTS = ROOT / "rules" / "sports"


def run_piste(*args: str, check: bool = False) -> subprocess.CompletedProcess[str]:
    """Runs `piste ARGS` as a subprocess (the interpreter's own, so the venv's package)."""
    proc = subprocess.run(
        [sys.executable, "-m", "piste.cli", *args], capture_output=True, text=True, timeout=300, cwd=ROOT
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"piste {' '.join(args)} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}")
    return proc


def piste_json(*args: str) -> dict:
    return json.loads(run_piste(*args, "--json", check=True).stdout)


@pytest.fixture
def sports() -> Path:
    return SPORTS
