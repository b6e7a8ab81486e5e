"""The shipped variants built on the newer constructs score in simulation, not only on scripted
events (their boundary cases run through `piste rules run` in rules/tests/right_of_way.rs and
rules/tests/cards.rs)."""

from __future__ import annotations

from pathlib import Path

from conftest import piste_json, run_piste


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


def test_cards_scores_in_simulation() -> None:
    # The bout with cards and a sudden-death minute: a lunging fencer wins it against a still one.
    out = piste_json("simulate", "--rules", "foil_cards", "--episodes", "2", "--left", "lunge", "--right", "stationary")
    assert out["counts"]["win"] == 2, out


def test_rules_run_seeds_the_coin(tmp_path: Path) -> None:
    # Level at a short time limit: the overtime's coin toss decides, by the seed alone.
    events = tmp_path / "none.json"
    events.write_text("[]")
    sets = ["--set", "time_limit=20", "--set", "overtime_steps=10"]
    holders = [
        piste_json("rules", "run", "foil_cards", "--events", str(events), *sets, "--seed", str(s))["recorded"]
        for s in range(12)
    ]
    assert set(holders) == {"left", "right"}, holders
    again = piste_json("rules", "run", "foil_cards", "--events", str(events), *sets, "--seed", "5")["recorded"]
    assert again == holders[5]
    out = piste_json("rules", "run", "foil_cards", "--events", str(events), *sets)
    assert out["vars"] == {"cards": {"left": 0, "right": 0}}, out


def test_a_replay_of_a_coin_toss_verifies(tmp_path: Path) -> None:
    # Two still fencers reach the overtime, where the seeded coin decides: the replays re-simulate
    # the draws and verify bit for bit.
    sets = ["--set", "time_limit=20", "--set", "overtime_steps=10"]
    out = piste_json(
        "simulate", "--rules", "foil_cards", "--episodes", "4", "--seed", "3", *sets,
        "--left", "stationary", "--right", "stationary", "--record", str(tmp_path),
    )  # fmt: skip
    # Counted from left's view: every match is decided, by the toss, and the toss goes both ways.
    assert out["counts"]["win"] + out["counts"]["lose"] == 4 and out["counts"]["win"] > 0, out
    replays = sorted(tmp_path.glob("match_*.replay"))
    assert len(replays) == 4
    for r in replays:
        proc = run_piste("replay", "verify", str(r))
        assert proc.returncode == 0 and proc.stdout.startswith("identical"), proc.stdout + proc.stderr
