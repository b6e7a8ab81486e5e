"""A rule file that would run an episode forever is refused by `piste rules check`, and one whose
shaped term comes out infinite stops with an error naming the term and the step, in the command
line and in Python, instead of paying `inf`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import piste
from conftest import SPORTS, run_piste

LIMBO = """include "{foil}"
initial state idle {{ on touch do score self -> hit(self)  on out -> limbo  on clock -> timeout }}
state limbo {{ }}
"""

INF = """include "{foil}"
param w = 1
bonus inv weight w = 1 / (x(self.shoulder_pan) - x(self.shoulder_pan))
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text.format(foil=SPORTS / "foil.rules"))
    return p


def test_a_state_that_cannot_end_is_an_error_of_rules_check(tmp_path: Path) -> None:
    proc = run_piste("rules", "check", str(write(tmp_path, "limbo.rules", LIMBO)))
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "state `limbo` can never end" in proc.stderr and "limbo.rules:3:7" in proc.stderr, proc.stderr


def test_simulate_refuses_a_state_that_cannot_end_instead_of_hanging(tmp_path: Path) -> None:
    proc = run_piste(
        "simulate",
        "--rules",
        str(write(tmp_path, "limbo.rules", LIMBO)),
        "--episodes",
        "40",
        "--left",
        "lunge",
        "--right",
        "random",
    )
    assert proc.returncode in (1, 2) and "can never end" in proc.stderr, proc.stdout + proc.stderr


def test_an_infinite_term_stops_simulate_with_its_name_and_step(tmp_path: Path) -> None:
    proc = run_piste("simulate", "--rules", str(write(tmp_path, "inf.rules", INF)), "--episodes", "2")
    assert proc.returncode in (1, 2), proc.stdout + proc.stderr
    assert "reward term `inv`" in proc.stderr and "at step 1" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and "inf" not in proc.stdout


def test_an_infinite_term_is_a_piste_error_in_python(tmp_path: Path) -> None:
    env = piste.PisteEnv(rules=str(write(tmp_path, "inf.rules", INF)))
    env.reset(seed=0)
    with pytest.raises(piste.PisteError, match=r"reward term `inv`.*at step 1"):
        env.step(np.zeros(10, dtype=np.float32))
    # The shipped sport with the same actions pays a finite reward (a negative control).
    env = piste.PisteEnv(rules="foil")
    env.reset(seed=0)
    _, r, *_ = env.step(np.zeros(10, dtype=np.float32))
    assert np.isfinite(r)
