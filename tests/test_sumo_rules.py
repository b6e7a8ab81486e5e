"""Sumo through the command line: its rule file checks clean, and `piste simulate --rules sumo` plays the
built-in players to outcomes (stationary ants draw at the time limit; a random one loses most of its
bouts); the
physics-only `piste.Arena` takes an ant's joint state."""

from __future__ import annotations

import numpy as np

import piste
from conftest import SPORTS, piste_json, run_piste


def test_sumo_rules_check_clean() -> None:
    proc = run_piste("rules", "check", str(SPORTS / "sumo.rules"))
    assert proc.returncode == 0, proc.stderr
    assert "sumo.rules: ok" in proc.stdout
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
