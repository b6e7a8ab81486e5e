"""The sumo training scenario (scenarios/sumo/ppo_self_play.toml) end to end at a tiny scale: PPO trains an
ant against the stationary one and in self-play, the final model is evaluated against the stationary and the
random ant, its checkpoints carry the ant's player record, and `piste report` writes the run's page, whose
tables have sumo's outcomes only."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import ROOT, run_piste
from piste.actor_file import read_actor_metadata

SCENARIO = ROOT / "scenarios" / "sumo" / "ppo_self_play.toml"


@pytest.fixture(scope="module")
def sumo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # The checks every shipped scenario gets (test_scenarios runs this one only here).
    from test_scenarios import _run_tiny

    return _run_tiny(SCENARIO, tmp_path_factory.mktemp("sumo") / "run")


def test_the_sumo_scenario_trains_an_ant_and_evaluates_it_against_stationary_and_random(sumo_run: Path) -> None:
    run = json.loads((sumo_run / "run.json").read_text())
    assert run["scenario"]["env"]["rules"] == "sumo"
    assert [s["name"] for s in run["scenario"]["stage"]] == ["vs_stationary", "self_play"]
    for name, opponent in (("final_vs_stationary", "stationary"), ("final_vs_random", "random")):
        result = json.loads((sumo_run / "evaluation" / f"{name}.json").read_text())
        assert result["b"] == opponent, result
        assert (result["rules"], result["random_init"]) == ("sumo", 0.1)
    # The learner exported for self-play and evaluation is an ant, not a fencer.
    actors = sorted((sumo_run / "opponents").rglob("*.piste-actor"))
    assert actors
    assert all(read_actor_metadata(a)["player"]["model"] == "ant" for a in actors)


def test_piste_report_writes_the_sumo_run_s_page(sumo_run: Path) -> None:
    proc = run_piste("report", str(sumo_run), check=True)
    page = (sumo_run / "report.html").read_text()
    assert page, proc.stdout
    # Its tables have the columns of sumo's outcomes: no fouls, no timeouts (foil's: tests/test_report.py).
    for column in ("foul by A", "foul by learner", "foul counts as loss", "timeout"):
        assert column not in page, column
    assert "draw 1/2, loss 0)" in page
