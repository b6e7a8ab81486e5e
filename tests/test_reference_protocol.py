"""The reference code's test protocol as an evaluation: one env, A sampling on the left against B
deterministic, the start drifting after the env's first steps, episodes cut after 501 steps, the
counts in all and by blocks; the same call gives the same counts."""

from __future__ import annotations

import pytest

from piste.errors import ConfigError
from piste.evaluation.reference import EPISODE_STEPS, evaluate_reference


def test_blocks_add_up_to_the_whole_and_the_call_is_deterministic() -> None:
    r = evaluate_reference("lunge", "stationary", rules="foil", episodes=12, seed=4, drift_after=300, block=5)
    assert [b["episodes"] for b in r["blocks"]] == [5, 5, 2]
    for k, n in r["counts"].items():
        if k != "physics_fault":
            assert sum(b["counts"][k] for b in r["blocks"]) == n, k
    assert sum(r["counts"].values()) == 12
    assert r["episode_steps"] == EPISODE_STEPS and r["drift"]["after_steps"] == 300
    assert r == evaluate_reference("lunge", "stationary", rules="foil", episodes=12, seed=4, drift_after=300, block=5)


def test_the_drift_changes_the_matches_only_after_its_start() -> None:
    # The lunge against a still fencer plays the same match from the on-guard pose every time (one
    # distinct final state); once the start drifts, the matches differ.
    still = evaluate_reference("lunge", "stationary", rules="foil", episodes=6, seed=1, drift_after=10**9)
    assert still["distinct_matches"] == 1
    assert still["counts"]["win"] == 6
    drifting = evaluate_reference("lunge", "stationary", rules="foil", episodes=6, seed=1, drift_after=0)
    assert drifting["distinct_matches"] > 1


def test_bad_counts_are_refused() -> None:
    with pytest.raises(ConfigError, match="block must be a whole number >= 1"):
        evaluate_reference("lunge", "stationary", episodes=2, block=0)
    with pytest.raises(ConfigError, match="drift_after = 100000000000000000000 is above the limit"):
        evaluate_reference("lunge", "stationary", episodes=2, drift_after=10**20)
    with pytest.raises(ConfigError, match="episodes must be"):
        evaluate_reference("lunge", "stationary", episodes=0)
