"""DAC through the front doors: `learner.algorithm = "DAC"` in a scenario file (with its own
hyperparameters, checked like SB3's), a run whose self-play stage plays DAC checkpoints inside the
engine, and `piste eval` / `piste tournament` taking the DAC checkpoint it wrote."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import run_piste

TINY_DAC = """
[scenario]
name = "tiny_dac"
seed = 2

[env]
n_envs = 2
params = { time_limit = 100, extra_steps = 10 }

[learner]
algorithm = "DAC"
policy_net = [16]
hyperparameters = { n_steps = 64, n_epochs = 2, num_options = 3 }

[metrics]
every = 128
window = 20

[report]
clips_per_stage = 0

[[stage]]
name = "warmup"
steps = 256
opponent = "stationary"

[[stage]]
name = "selfplay"
steps = 256
opponent = { kind = "self", refresh_every = 128 }

[[evaluation]]
a = "learner"
b = "stationary"
episodes = 4
"""


@pytest.fixture(scope="module")
def dac_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("dac_scenario")
    (folder / "tiny_dac.toml").write_text(TINY_DAC)
    out = folder / "run"
    run_piste("run", str(folder / "tiny_dac.toml"), "--out", str(out), "--no-progress", check=True)
    return out


def test_a_dac_scenario_trains_plays_itself_in_the_engine_and_evaluates(dac_run: Path) -> None:
    from piste.actor_file import read_actor_metadata
    from piste.dac import DAC

    manifest = json.loads((dac_run / "checkpoints" / "manifest.json").read_text())["checkpoints"]
    assert [c["stage"] for c in manifest if c["kind"] == "stage_end"] == ["warmup", "selfplay"]
    final = dac_run / "checkpoints" / manifest[-1]["file"]
    model = DAC.load(final, device="cpu")
    assert model.num_options == 3 and model.policy.net_arch == [16] and model.n_steps == 64
    actors = sorted((dac_run / "opponents").glob("*.piste-actor"))
    assert actors and all(read_actor_metadata(a)["algorithm"] == "DAC" for a in actors)
    assert (dac_run / "evaluation.txt").exists()


def test_eval_and_tournament_take_a_dac_checkpoint(dac_run: Path, tmp_path: Path) -> None:
    manifest = json.loads((dac_run / "checkpoints" / "manifest.json").read_text())["checkpoints"]
    final = str(dac_run / "checkpoints" / manifest[-1]["file"])
    ev = json.loads(run_piste("eval", final, "stationary", "--episodes", "4", "--json", check=True).stdout)
    assert ev["episodes"] == 4 and sum(ev["counts"].values()) == 4
    assert ev["a_engine"].endswith(".piste-actor")  # exported to an options actor the engine played
    t = json.loads(
        run_piste(
            "tournament",
            final,
            "stationary",
            "lunge",
            "--episodes",
            "2",
            "--out",
            str(tmp_path / "t"),
            "--json",
            check=True,
        ).stdout
    )
    assert len(t["pairings"]) >= 3 and all(sum(p["counts"].values()) == 2 for p in t["pairings"])
    assert (tmp_path / "t" / "tournament.json").exists()


def test_dac_hyperparameters_are_checked_against_dacs_own(tmp_path: Path) -> None:
    bad = TINY_DAC.replace("num_options = 3", "num_option = 3")
    (tmp_path / "bad.toml").write_text(bad)
    proc = run_piste("run", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "out"), "--no-progress")
    assert proc.returncode != 0
    assert "num_option" in proc.stderr and "num_options" in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()
