"""End to end: a run driven from Python re-simulates bit for bit in the Rust command line, and the
three Python interfaces agree with each other on the same seed and actions."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import piste
from conftest import SPORTS, run_piste


def python_opponent(obs: np.ndarray) -> np.ndarray:
    # A deterministic function of the observation, so the Rust side can only agree by re-simulating.
    return np.tanh(obs[:, :10] * 3.0 + obs[:, 20:21]) * 2.0


def play_recorded(path: Path, seed: int) -> tuple[int, int]:
    env = piste.PisteEnv(opponent=python_opponent, random_init=0.1, params={"time_limit": 120})
    env.record_next_episode(path)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    steps = 0
    while True:
        _, _, term, trunc, _ = env.step(rng.uniform(-2, 2, 10).astype(np.float32))
        steps += 1
        if term or trunc:
            return steps, env.state_hash()


def test_a_python_driven_episode_verifies_in_the_rust_cli(tmp_path: Path) -> None:
    replay = tmp_path / "py.replay"
    steps, _ = play_recorded(replay, seed=5)
    proc = run_piste("replay", "verify", str(replay), check=True)
    assert proc.stdout.strip() == f"identical ({steps} steps re-simulated)", proc.stdout
    # The same run again gives the same bytes (no clock or address in a replay).
    again = tmp_path / "again.replay"
    play_recorded(again, seed=5)
    assert replay.read_bytes() == again.read_bytes()


def test_verifying_under_other_rules_is_refused(tmp_path: Path) -> None:
    replay = tmp_path / "py.replay"
    play_recorded(replay, seed=6)
    other = tmp_path / "other.rules"
    other.write_text(
        (SPORTS / "foil.rules").read_text().replace("param extra_steps    = 30", "param extra_steps    = 29")
    )
    proc = run_piste("replay", "verify", str(replay), "--rules", str(other))
    assert proc.returncode == 2 and "recorded with rules of hash" in proc.stderr, proc.stdout + proc.stderr


def test_the_python_interfaces_agree_step_by_step() -> None:
    seed, steps = 9, 60
    acts = np.random.default_rng(0).uniform(-2, 2, (steps, 2, 10)).astype(np.float32)
    t = 0  # the step the opponents below read, set by the loop
    single = piste.PisteEnv(opponent=lambda o: acts[t, 1][None], random_init=0.1)
    par = piste.parallel_env(random_init=0.1)
    vec = piste.make_vec_env(1, 1, seed=seed, opponent=lambda o: acts[t, 1][None], random_init=0.1)
    engine = piste._native.Engine(str(piste.sport_path("foil")), 1, 1, [], 0.1, "learner", "learner")
    single.reset(seed=seed)
    par.reset(seed=seed)
    vec.reset()
    engine.reset(seed)
    for t in range(steps):
        single.step(acts[t, 0])
        par.step({"left": acts[t, 0], "right": acts[t, 1]})
        vec.step(acts[t, 0][None])
        engine.step(acts[t, 0][None], acts[t, 1][None])
        h = engine.state_hashes()[0]
        assert single.state_hash() == par.state_hash() == vec.state_hashes()[0] == h, t
