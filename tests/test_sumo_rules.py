"""Sumo through the command line: its rule file checks clean, and `piste simulate --rules sumo` plays the
built-in players to outcomes (stationary ants draw at the time limit; a random one loses its bouts)."""

from __future__ import annotations

from conftest import SPORTS, piste_json, run_piste


def test_sumo_rules_check_clean() -> None:
    proc = run_piste("rules", "check", str(SPORTS / "sumo.rules"))
    assert proc.returncode == 0, proc.stderr
    assert "sumo.rules: ok" in proc.stdout
    assert "model: sumo" in proc.stdout
    assert "warning" not in proc.stdout + proc.stderr


def test_simulate_sumo_stationary_ants_draw_at_the_time_limit() -> None:
    out = piste_json("simulate", "--rules", "sumo", "--left", "stationary", "--right", "stationary", "--episodes", "2")
    assert out["counts"]["draw"] == 2
    assert out["mean_length"] == 500.0


def test_simulate_sumo_random_ant_against_a_stationary_one_is_decided() -> None:
    args = ("simulate", "--rules", "sumo", "--left", "stationary", "--right", "random", "--episodes", "3")
    out = piste_json(*args, "--random-init", "0.1")
    assert out["counts"]["draw"] == 0
    assert out["counts"]["win"] + out["counts"]["lose"] == 3
    assert out["mean_length"] < 500
    assert piste_json(*args, "--random-init", "0.1")["state_hash"] == out["state_hash"]
