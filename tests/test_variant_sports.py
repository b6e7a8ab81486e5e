"""The shipped variants built on the newer constructs score in simulation, not only on scripted
events (their boundary cases run through `piste rules run` in rules/tests/right_of_way.rs)."""

from __future__ import annotations

from conftest import piste_json


def test_right_of_way_scores_in_simulation() -> None:
    # A lunging fencer against a stationary one wins the bout to 5 touches; a bout that scored
    # nothing would end on time as a draw-like timeout instead.
    out = piste_json(
        "simulate", "--rules", "foil_right_of_way", "--episodes", "2", "--left", "lunge", "--right", "stationary"
    )
    assert out["counts"]["win"] == 2, out
    # Negative control: two stationary fencers never touch, so the bout runs out its time.
    out = piste_json(
        "simulate", "--rules", "foil_right_of_way", "--episodes", "1", "--left", "stationary", "--right", "stationary"
    )
    assert out["counts"]["win"] == 0, out
