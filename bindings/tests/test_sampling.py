"""Sampled players: the engine draws a checkpoint's actions from the same distribution as
stable-baselines3 (PPO and A2C's Gaussian, SAC's squashed Gaussian), from seeded streams, so
evaluations that sample are reproducible bit for bit and count the distinct matches they played."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

import piste
from piste import _native
from piste.errors import ConfigError
from piste.evaluation import evaluate, table
from piste.players.actor import export_actor

pytest.importorskip("stable_baselines3")
from test_checkpoint import FencerSpaces, build, engine_observations, spread_outputs

FOIL = str(piste.sport_path("foil"))
TOLERANCE = 1e-5


@pytest.fixture(scope="module")
def actors(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Any, Path]]:
    out = {}
    root = tmp_path_factory.mktemp("sampled")
    for algo in ("PPO", "A2C", "SAC", "TD3"):
        model = build(algo, FencerSpaces())
        model.learn(total_timesteps=32)
        spread_outputs(model, algo)
        if algo in ("PPO", "A2C"):
            with torch.no_grad():  # a spread of standard deviations, some wide enough to reach the clip
                model.policy.log_std.copy_(torch.linspace(-2.0, 0.5, 10))
        zip_path = root / f"{algo.lower()}.zip"
        model.save(zip_path)
        out[algo] = (model, export_actor(zip_path))
    return out


@pytest.fixture(scope="module")
def observations() -> np.ndarray:
    return engine_observations(n_envs=2, steps=40)


@pytest.mark.parametrize("algo", ["PPO", "A2C", "SAC"])
def test_the_engines_draws_follow_sb3s_distribution(algo: str, actors: dict, observations: np.ndarray) -> None:
    model, actor = actors[algo]
    info = _native.actor_info(str(actor))
    assert info["version"] == 4
    assert info["distribution"] == ("squashed_gaussian" if algo == "SAC" else "gaussian")
    got, eps = _native.actor_sample(str(actor), observations, 7)
    obs = torch.as_tensor(observations)
    low, high = model.action_space.low.astype(np.float64), model.action_space.high.astype(np.float64)
    with torch.no_grad():
        if algo == "SAC":
            mean, log_std, _ = model.actor.get_action_dist_params(obs)
            u = mean.double().numpy() + np.exp(log_std.double().numpy()) * eps
            expected = low + 0.5 * (np.tanh(u) + 1.0) * (high - low)
        else:
            d = model.policy.get_distribution(obs).distribution  # torch Normal(mean, std)
            expected = np.clip(d.mean.double().numpy() + d.stddev.double().numpy() * eps, low, high)
    diff = float(np.abs(got - expected).max())
    print(f"{algo}: max |engine sample - SB3 distribution with the same draws| = {diff:.3g}")
    assert diff <= TOLERANCE, diff
    # The draws are standard normal (800 values: 4 standard errors) and the samples are not the mean.
    assert abs(eps.mean()) < 4 / np.sqrt(eps.size) and abs(eps.std() - 1.0) < 4 / np.sqrt(2 * eps.size)
    det, _ = model.predict(observations, deterministic=True)
    assert np.abs(got - det).max() > 0.1
    # Deterministic play of the same file still equals predict(deterministic=True).
    assert np.abs(_native.actor_act(str(actor), observations) - det).max() <= TOLERANCE
    # Same seed, same draws; another seed, others.
    again, eps2 = _native.actor_sample(str(actor), observations, 7)
    assert np.array_equal(again, got) and np.array_equal(eps2, eps)
    assert not np.array_equal(_native.actor_sample(str(actor), observations, 8)[0], got)


def test_td3_has_no_distribution_and_says_so(actors: dict, observations: np.ndarray) -> None:
    _, actor = actors["TD3"]
    assert _native.actor_info(str(actor))["distribution"] == "none"
    with pytest.raises(ConfigError, match="a TD3 actor has no action distribution"):
        _native.actor_sample(str(actor), observations, 0)
    r = evaluate(str(actor), "lunge", FOIL, 4, 0, sample="a")
    assert r["modes"] == {"a": "deterministic", "b": "deterministic"}
    assert any("TD3" in n for n in r["mode_notes"]), r["mode_notes"]
    assert "note:" in table(r)


def test_a_sampled_evaluation_is_reproducible_and_counts_its_matches(actors: dict, tmp_path: Path) -> None:
    _, ppo = actors["PPO"]
    det = evaluate(str(ppo), "lunge", FOIL, 8, 3)
    # Deterministic players from a fixed start: one match per side, again and again.
    assert det["sample"] == "none" and det["distinct_matches"] <= 2, det["distinct_matches"]
    assert det["modes"] == {"a": "deterministic", "b": "deterministic"}
    a = evaluate(str(ppo), "lunge", FOIL, 8, 3, sample="a", n_envs=3, record=tmp_path / "rep", record_count=2)
    b = evaluate(str(ppo), "lunge", FOIL, 8, 3, sample="a", n_envs=8, threads=2)
    c = evaluate(str(ppo), "lunge", FOIL, 8, 4, sample="a")
    assert a["modes"]["a"] == "sampled" and a["distinct_matches"] == 8
    assert [h["state_hash"] for h in a["halves"]] == [h["state_hash"] for h in b["halves"]], "same seed, same bits"
    assert a["counts"] == b["counts"]
    assert [h["state_hash"] for h in a["halves"]] != [h["state_hash"] for h in c["halves"]], "another seed"
    assert [h["state_hash"] for h in a["halves"]] != [h["state_hash"] for h in det["halves"]]
    assert "distinct matches: 8 of 8 episodes" in table(a) and "A sampled" in table(a)
    # The replays of sampled matches re-simulate exactly; the index records the mode.
    index = json.loads((tmp_path / "rep" / "index.json").read_text())
    assert index["sample"] == "a" and len(index["replays"]) == 4
    for rep in index["replays"]:
        out, err, code = _native.replay_verify(str(tmp_path / "rep" / rep["file"]))
        assert code == 0 and out.startswith("identical"), out + err


def test_each_player_samples_only_when_its_mode_says(actors: dict) -> None:
    _, ppo = actors["PPO"]
    _, sac = actors["SAC"]
    # B (SAC) samples in both; A (PPO) samples in one only: the modes say so, and sampling A as well
    # changes the matches (the engine's own test shows B's stream is its own whatever A does).
    only_b = evaluate(str(ppo), str(sac), FOIL, 4, 5, sample="b")
    both = evaluate(str(ppo), str(sac), FOIL, 4, 5, sample="both")
    assert only_b["modes"] == {"a": "deterministic", "b": "sampled"}
    assert both["modes"] == {"a": "sampled", "b": "sampled"}
    assert [h["state_hash"] for h in only_b["halves"]] != [h["state_hash"] for h in both["halves"]]


def test_a_bad_sample_mode_is_refused(actors: dict) -> None:
    with pytest.raises(ConfigError, match="sample must be one of none, a, b, both"):
        evaluate("lunge", "stationary", FOIL, 2, 0, sample="left")


def test_a_tournament_samples_the_players_it_is_told_and_counts_matches(actors: dict, tmp_path: Path) -> None:
    from piste.evaluation.tournament import run_tournament

    _, ppo = actors["PPO"]
    players = [str(ppo), "lunge", "stationary"]
    r = run_tournament(players, FOIL, 4, 0, tmp_path / "t", sampled=[str(ppo)])
    assert r["sampled"] == [str(ppo)]
    first = r["pairings"][0]
    assert first["modes"]["a"] == "sampled" and first["distinct_matches"] == 4
    assert r["pairings"][2]["distinct_matches"] <= 2  # lunge against stationary: deterministic
    assert "distinct matches per pairing" in r["text"] and "1 v 2: 4" in r["text"]
    with pytest.raises(ConfigError, match="not in the tournament"):
        run_tournament(players, FOIL, 2, 0, tmp_path / "u", sampled=["nobody"])
    from piste.cli.scenarios import sampled_players

    assert sampled_players("all", players) == players
    assert sampled_players("1,3", players) == [str(ppo), "stationary"]
    with pytest.raises(ConfigError, match="not a player number 1 to 3"):
        sampled_players("4", players)


def test_an_older_export_beside_the_checkpoint_is_left_alone_and_both_modes_play_the_cached_one(
    actors: dict, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import hashlib
    import shutil

    from piste.players.actor import actor_for_checkpoint

    _, ppo = actors["PPO"]
    zip_path = tmp_path / "old.zip"
    shutil.copy(ppo.with_suffix(".zip"), zip_path)
    # The export as version 2 wrote it beside the checkpoint: the same bytes less the distribution
    # (1 + 4 x 10), resealed.
    body = bytearray(ppo.read_bytes()[: -32 - 41])
    body[8:12] = (2).to_bytes(4, "little")
    old = zip_path.with_suffix(".piste-actor")
    old.write_bytes(bytes(body) + hashlib.sha256(bytes(body)).digest())
    before = old.read_bytes()
    assert _native.actor_info(str(old))["version"] == 2
    monkeypatch.setenv("PISTE_CACHE_DIR", str(tmp_path / "cache"))
    new = Path(actor_for_checkpoint(zip_path, sampled=True))
    assert new != old and _native.actor_info(str(new))["version"] == 4 and (tmp_path / "cache") in new.parents
    assert actor_for_checkpoint(zip_path) == str(new)  # one export serves deterministic play too
    assert actor_for_checkpoint(zip_path, sampled=True) == str(new)  # exported once
    assert old.read_bytes() == before, "a file beside the checkpoint is never replaced"
    obs = engine_observations(n_envs=1, steps=5)
    assert np.array_equal(_native.actor_act(str(old), obs), _native.actor_act(str(new), obs))


SCENARIO = """
[scenario]
name = "sampled"
seed = 2

[env]
n_envs = 2
params = { time_limit = 60, extra_steps = 5 }

[learner]
policy_net = [8]
value_net = [8]
hyperparameters = { n_steps = 32, batch_size = 64, n_epochs = 1 }

[report]
replays_per_stage = 0

[[stage]]
name = "only"
steps = 64
opponent = "stationary"

[[evaluation]]
name = "sampled"
b = "lunge"
episodes = 6
sample = "a"

[[evaluation]]
name = "deterministic"
b = "lunge"
episodes = 6
"""


def test_a_scenario_evaluation_samples_as_its_table_says(tmp_path: Path) -> None:
    import subprocess
    import sys

    def run_piste(*args: str, check: bool = False) -> subprocess.CompletedProcess[str]:
        proc = subprocess.run([sys.executable, "-m", "piste.cli", *args], capture_output=True, text=True, timeout=300)
        assert not check or proc.returncode == 0, proc.stdout + proc.stderr
        return proc

    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    out = tmp_path / "run"
    run_piste("run", str(path), "--out", str(out), "--no-progress", check=True)
    sampled = json.loads((out / "evaluation" / "sampled.json").read_text())
    det = json.loads((out / "evaluation" / "deterministic.json").read_text())
    assert sampled["sample"] == "a" and sampled["modes"]["a"] == "sampled" and sampled["distinct_matches"] == 6
    assert det["sample"] == "none" and det["distinct_matches"] <= 2
    assert "distinct matches: 6 of 6 episodes" in (out / "evaluation.txt").read_text()
    path.write_text(SCENARIO.replace('sample = "a"', 'sample = "learner"'))
    proc = run_piste("run", str(path), "--out", str(tmp_path / "bad"), "--no-progress")
    assert proc.returncode != 0 and "'learner' is not one of 'none', 'a', 'b', 'both'" in proc.stderr, proc.stderr
