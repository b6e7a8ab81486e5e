"""Sumo's built-in players through the command line: the engine's `pusher` gives the controls of the Python
reference gait (tests/oracle/sumo_pusher.py) on every state of its recorded bouts, from either side; it wins
most bouts against a stationary ant, the same results for the same seed; `random` draws from the ant's
[-1, 1]; each sport's scripted players are refused on the other's; and the outcome tables and the
progress bar show the outcomes sumo's rules can give (no fouls, no timeouts), where foil's show all."""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from conftest import piste_json, run_piste
from oracle.sumo import FRAME_SKIP
from oracle.sumo_pusher import Pusher
from piste import _native

#: How far the engine's controls may stray from the reference's: the engine reads its observation, whose
#: values are float32, where the reference reads MuJoCo's float64 state (measured: about 1e-7).
TOLERANCE = 1e-5


def recorded_controls(path: Path) -> np.ndarray:
    """A replay's controls, (steps, 2, action size): the file's layout (sim/src/replay.rs `to_bytes`), the
    magic and format version, the header's length and JSON, the step count, then the controls as float64."""
    raw = path.read_bytes()
    (header_len,) = struct.unpack_from("<I", raw, 12)
    header = json.loads(raw[16 : 16 + header_len])
    at = 16 + header_len
    (steps,) = struct.unpack_from("<I", raw, at)
    width = header["action_size"]
    return np.frombuffer(raw, "<f8", steps * 2 * width, at + 4).reshape(steps, 2, width)


def engine_step(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """One physics step as the engine takes it on sumo's RK4 model (sim/src/arena.rs `physics_step`): a whole
    `mj_step`, then the first half of the next, so positions and contacts describe the state reached."""
    mujoco.mj_step(model, data)
    mujoco.mj_step1(model, data)


@pytest.mark.parametrize(("left", "right"), [("pusher", "stationary"), ("stationary", "pusher"), ("pusher", "pusher")])
def test_the_engine_s_pusher_gives_the_reference_s_controls(tmp_path: Path, left: str, right: str) -> None:
    args = ("simulate", "--rules", "sumo", "--left", left, "--right", right, "--episodes", "1")
    piste_json(*args, "--record", str(tmp_path))
    path = tmp_path / "match_000000.replay"
    controls = recorded_controls(path)
    played = _native.replay_playback(str(path))
    model = mujoco.MjModel.from_xml_string(played["model_xml"])
    data = mujoco.MjData(model)
    # Without start noise the bout starts at rest from the recorded pose; the engine's steps are re-taken
    # here, each checked against the replay's pose, so the reference sees the engine's states.
    data.qpos[:] = played["qpos"][0]
    mujoco.mj_forward(model, data)
    sides = [
        (k, Pusher(model, side)) for k, (side, who) in enumerate((("left", left), ("right", right))) if who == "pusher"
    ]
    worst = 0.0
    for t, step in enumerate(controls):
        for k, pusher in sides:
            worst = max(worst, float(np.abs(pusher.controls(data, t) - step[k]).max()))
        data.ctrl[:] = step.ravel()  # the actuators are left's 8, then right's 8
        for _ in range(FRAME_SKIP):
            engine_step(model, data)
        np.testing.assert_array_equal(data.qpos, played["qpos"][t + 1], err_msg=f"step {t}")
    assert worst < TOLERANCE, worst
    assert len(controls) > 100  # a bout long enough to walk, turn the trot's phase and push


def test_simulate_the_pusher_wins_most_bouts_against_a_stationary_ant() -> None:
    args = ("simulate", "--rules", "sumo", "--left", "pusher", "--right", "stationary", "--episodes", "8")
    out = piste_json(*args, "--random-init", "0.1")
    assert out["counts"]["win"] >= 6, out["counts"]
    assert out["mean_length"] < 500
    again = piste_json(*args, "--random-init", "0.1")
    assert (again["state_hash"], again["counts"]) == (out["state_hash"], out["counts"])
    assert out["modes"]["left"] == "deterministic"


def test_tables_show_the_outcomes_the_sport_s_rules_can_give() -> None:
    from piste.training.metrics import sport_outcomes
    from piste.training.progress import bar_postfix

    args = ("--left", "pusher", "--right", "stationary", "--episodes", "4")
    sim = run_piste("simulate", "--rules", "sumo", *args, check=True).stdout
    assert "win " in sim and "draw " in sim and "foul" not in sim and "timeout" not in sim, sim
    assert piste_json("simulate", "--rules", "sumo", *args)["possible"] == ["win", "lose", "draw"]
    ev = run_piste("eval", "pusher", "stationary", "--rules", "sumo", "--episodes", "4", "--seed", "0", check=True)
    assert "foul" not in ev.stdout and "score of A (draw 1/2)" in ev.stdout, ev.stdout
    # Foil's tables keep every row, a zero count included.
    foil = run_piste("simulate", "--rules", "foil", "--episodes", "2", check=True).stdout
    for row in ("foul by left", "foul by right", "foul by both", "timeout"):
        assert row in foil, foil
    assert piste_json("simulate", "--rules", "foil", "--episodes", "2")["possible"] == [
        "win",
        "lose",
        "draw",
        "foul_by_left",
        "foul_by_right",
        "foul_by_both",
        "timeout",
    ]
    shown = sport_outcomes("sumo")
    assert shown == ("win", "lose", "draw")
    rates = {"win": 0.25, "lose": 0.5, "draw": 0.25, "foul_by_learner": 0.0, "timeout": 0.0}
    assert bar_postfix(rates, 4, shown) == "win 0.25 lose 0.50 draw 0.25"
    # An outcome the rules do not declare still shows when it happened (a match cut at a step cap).
    assert bar_postfix(rates | {"timeout": 0.25}, 4, shown).endswith("timeout 0.25")


def test_a_grid_page_shows_the_sport_s_outcomes() -> None:
    from piste.report.grid import _outcomes
    from piste.report.html import render_page
    from piste.run_folder import A_OUTCOMES

    counts = dict.fromkeys(A_OUTCOMES, 0) | {"win": 3, "draw": 1}
    as_loss = {"win": 3, "lose": 0, "draw": 1, "timeout": 0}
    sumo = {
        "episodes": 4,
        "counts": counts,
        "foul_as_loss": as_loss,
        "score": 0.875,
        "possible": ["win", "lose", "draw"],
    }
    page = render_page("grid", _outcomes(["cell 0", "cell 1"], [sumo, "cell_001 cannot be read"]))
    assert "foul" not in page and "timeout" not in page and "0.8750" in page, page
    # A result written before `possible` was recorded shows every outcome.
    old = {k: v for k, v in sumo.items() if k != "possible"}
    page = render_page("grid", _outcomes(["cell 0"], [old]))
    assert "foul by A" in page and "foul counts as loss" in page and "0.8750" in page


def test_the_outcome_plot_draws_the_sport_s_outcomes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib.figure

    from piste.files import append_rows
    from piste.media.plots import plot_metrics
    from piste.run_folder import METRICS_COLUMNS

    legends: list[list[str]] = []
    save = matplotlib.figure.Figure.savefig

    def spy(fig: matplotlib.figure.Figure, *args: Any, **kwargs: Any) -> None:
        legend = fig.axes[0].get_legend()
        assert legend is not None
        legends.append([t.get_text() for t in legend.get_texts()])
        save(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    row = dict.fromkeys(METRICS_COLUMNS, "0") | {"step": "100", "stage": "s", "win": "0.5", "draw": "0.5"}
    csv = tmp_path / "metrics.csv"
    append_rows(csv, [row, row | {"step": "200", "timeout": "0.1"}], METRICS_COLUMNS)
    plot_metrics(csv, tmp_path / "sumo.png", shown=("win", "lose", "draw"))
    plot_metrics(csv, tmp_path / "foil.png")
    assert legends[0] == ["win", "lose", "draw", "timeout"]  # a timeout happened, so it is drawn
    assert len(legends[1]) == 7 and (tmp_path / "sumo.png").stat().st_size > 0


def test_random_plays_the_ant_s_range(tmp_path: Path) -> None:
    args = ("simulate", "--rules", "sumo", "--left", "random", "--right", "stationary", "--episodes", "1")
    piste_json(*args, "--random-init", "0.1", "--record", str(tmp_path))
    left = recorded_controls(tmp_path / "match_000000.replay")[:, 0]
    # Drawn from [-1, 1]: none held at a bound, as fencing's [-2, 2] clamped to it would half the time.
    assert np.abs(left).max() < 1.0 and np.abs(left).max() > 0.9
    assert np.mean(np.abs(left)) < 0.6


@pytest.mark.parametrize(
    ("rules", "player", "expected"),
    [
        (
            "foil",
            "pusher",
            "`pusher` plays the `ant` of sumo (32 observations, 8 controls); a foil player is a `fencer`",
        ),
        ("sumo", "lunge", "`lunge` plays 60 observations and 10 controls; a sumo player has 32"),
        ("sumo", "retreat", "`retreat` plays 60 observations and 10 controls; a sumo player has 32"),
    ],
)
def test_a_scripted_player_is_refused_on_another_sport_s_bodies(rules: str, player: str, expected: str) -> None:
    proc = run_piste("simulate", "--rules", rules, "--left", player, "--right", "stationary", "--episodes", "1")
    assert proc.returncode != 0
    assert expected in proc.stderr, proc.stderr
