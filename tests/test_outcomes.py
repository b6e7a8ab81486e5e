"""Outcomes are declared by the terminal states of a rule file and classified once, in the engine:
renaming a sport's causes changes no count, and every layer (the `simulate` table, each step's info,
metrics) reads the same outcome."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import piste
from conftest import SPORTS, run_piste


def counts(rules: str) -> dict[str, int]:
    proc = run_piste(
        "simulate",
        "--rules",
        rules,
        "--episodes",
        "30",
        "--seed",
        "2",
        "--left",
        "lunge",
        "--right",
        "random",
        "--random-init",
        "0.1",
        "--json",
        check=True,
    )
    return json.loads(proc.stdout)["counts"]


def test_renaming_the_causes_changes_no_outcome(tmp_path: Path) -> None:
    text = (SPORTS / "foil.rules").read_text()
    renamed = text.replace("cause foul\n", "cause out_of_bounds\n").replace("cause timeout\n", "cause time_up\n")
    renamed = renamed.replace("cause double_foul\n", "cause both_out\n")
    assert renamed != text
    (tmp_path / "renamed.rules").write_text(renamed)
    before, after = counts("foil"), counts(str(tmp_path / "renamed.rules"))
    assert before == after, (before, after)
    assert before["foul_by_left"] + before["foul_by_right"] + before["timeout"] > 0, (
        "the sample needs fouls or timeouts"
    )


def test_a_variant_that_redefines_a_terminal_state_keeps_its_outcome(tmp_path: Path) -> None:
    # `foul(self)` redefined without an `outcome` line keeps foil's `outcome foul`, silently.
    v = tmp_path / "v.rules"
    v.write_text(
        f'include "{SPORTS / "foil.rules"}"\n'
        "terminal state foul(self) { winner none  cause out_of_bounds  reward self -1, opponent 0 }\n"
    )
    proc = run_piste("rules", "check", str(v))
    assert proc.returncode == 0 and "declares no outcome" not in proc.stderr, proc.stderr
    assert (
        counts(str(v))["foul_by_left"] + counts(str(v))["foul_by_right"]
        == counts("foil")["foul_by_left"] + counts("foil")["foul_by_right"]
    )


def test_a_state_without_an_outcome_gets_one_from_its_winner_with_a_warning(tmp_path: Path) -> None:
    v = tmp_path / "w.rules"
    v.write_text(
        f'include "{SPORTS / "foil.rules"}"\nterminal state stalemate {{ winner none  cause stalemate  reward both 0 }}\n'
        "initial state idle { on touch do score self -> hit(self)  on out -> foul(self)  on clock -> stalemate }\n"
    )
    proc = run_piste("rules", "check", str(v))
    assert proc.returncode == 0, proc.stderr
    assert "terminal state `stalemate` declares no outcome; it counts as `outcome draw`" in proc.stderr


def test_the_info_carries_the_outcome_from_each_fencers_view() -> None:
    assert piste._native.SIDE_OUTCOMES[:3] == ["win", "lose", "draw"]
    env = piste.PisteEnv(opponent="lunge")
    env.reset(seed=1)
    while True:
        _, _, term, trunc, info = env.step(np.zeros(10, dtype=np.float32))
        if term or trunc:
            break
    assert info["outcome"] in piste._native.SIDE_OUTCOMES, info
    # A stationary learner against a lunge loses to the touch (or is out, or times out): never a win.
    assert info["outcome"] != "win", info
