"""Sumo through the command line: its rule file checks clean, and `piste simulate --rules sumo` plays the
built-in players to outcomes (stationary ants draw at the time limit; a random one loses most of its
bouts); the
physics-only `piste.Arena` takes an ant's joint state."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import piste
from conftest import SPORTS, piste_json, run_piste


@pytest.mark.parametrize("sport", ["sumo", "sumo_bout"])
def test_sumo_rules_check_clean(sport: str) -> None:
    proc = run_piste("rules", "check", str(SPORTS / f"{sport}.rules"))
    assert proc.returncode == 0, proc.stderr
    assert f"{sport}.rules: ok" in proc.stdout
    assert "model: sumo" in proc.stdout
    # RoboSumo's start, as the file declares it.
    assert "start: turned about the centre by U(0, turn_max) degrees per episode" in proc.stdout
    assert "start: velocity noise N(0, random_init)" in proc.stdout
    assert "warning" not in proc.stdout + proc.stderr


def test_simulate_sumo_stationary_ants_draw_at_the_time_limit() -> None:
    out = piste_json("simulate", "--rules", "sumo", "--left", "stationary", "--right", "stationary", "--episodes", "2")
    assert out["counts"]["draw"] == 2
    assert out["mean_length"] == 500.0


def test_simulate_sumo_random_ant_against_a_stationary_one_is_decided() -> None:
    args = ("simulate", "--rules", "sumo", "--left", "stationary", "--right", "random", "--episodes", "3")
    out = piste_json(*args, "--random-init", "0.1")
    # Most bouts are decided before the time limit: about 9 in 10 (35 of the first 40 of seed 0), and
    # two of these three.
    assert out["counts"]["win"] + out["counts"]["lose"] >= 2, out["counts"]
    assert out["mean_length"] < 500
    assert piste_json(*args, "--random-init", "0.1")["state_hash"] == out["state_hash"]


def test_an_ant_s_joint_state_round_trips_through_the_arena() -> None:
    arena = piste.Arena("sumo")
    q, v = arena.joint_positions("left"), arena.joint_velocities("right")
    # A free root (x, y, z, quaternion; 6 velocities) and 8 hinges; the file's start, at rest.
    assert (q.shape, v.shape) == ((15,), (14,))
    assert q[:7].tolist() == [-1.15, 0.0, 1.25, 1.0, 0.0, 0.0, 0.0]
    moved = q.copy()
    moved[0] = -1.0
    spin = np.zeros(14)
    spin[5] = 0.5
    arena.set_joint_state("left", moved, spin)
    assert arena.joint_positions("left").tolist() == moved.tolist()
    assert arena.joint_velocities("left").tolist() == spin.tolist()


def test_a_sumo_bout_goes_on_after_each_point_until_one_ant_has_three() -> None:
    """rules/sports/sumo_bout.rules: an ant out or fallen gives its opponent a point and both go back to the
    start; the bout is won at 3 points. The scripted pusher against a stationary ant: each bout runs
    through several points (longer than one round), and ends with the winner at 3."""
    import gymnasium as gym

    env = gym.make("piste/Match-v0", rules=str(SPORTS / "sumo_bout.rules"), opponent="pusher", random_init=0.1)
    wins = 0
    for episode in range(3):
        env.reset(seed=episode)
        scores: list[tuple[int, ...]] = []
        info: dict[str, Any] = {}
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(np.zeros(8, np.float32))
            if not scores or tuple(info["score"]) != scores[-1]:
                scores.append(tuple(info["score"]))
            done = terminated or truncated
        assert max(info["score"]) == 3 or info["cause"] == "time_limit", (episode, info)
        # The score rose a point at a time, as the bout resumed after each.
        assert len(scores) >= 3, (episode, scores)
        wins += info["score"][1] == 3
    assert wins >= 2, wins
