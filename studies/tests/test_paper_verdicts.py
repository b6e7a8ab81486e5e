"""The verdict rules of docs/results.md on made-up curves and tables, each with negative controls:
a verdict follows the documented criteria, and missing data never gives one."""

from __future__ import annotations

import json
from pathlib import Path

from piste.run_folder import LEARNER_OUTCOMES
from studies.paper import claims as C
from studies.paper.build import judge_curves, judge_table
from studies.paper.runs import Run, read_run

FIG7 = next(c for c in C.CURVES if c.key == "fig7")


#: The steps between two made-up metrics rows: ten rows are 2M steps, a full-scale run.
STEP = 200_000


def _rows(win: list[float], foul: float = 0.0) -> list[dict[str, str]]:
    """metrics.csv rows at steps STEP, 2 STEP, ... with the given win probabilities (the rest draws)."""
    out = []
    for k, w in enumerate(win):
        r = {o: "0.0" for o in LEARNER_OUTCOMES}
        r.update(
            step=str(STEP * (k + 1)),
            stage="s",
            episodes="10",
            win=str(w),
            foul_by_learner=str(foul),
            draw=str(max(0.0, 1 - w - foul)),
        )
        out.append(r)
    return out


def _run(name: str, random_init: float, win: list[float], status: str = "complete") -> Run:
    data = {"scenario": {"stage": [{"steps": STEP * len(win)}], "run": {"overrides": {"env.random_init": random_init}}}}
    return Run(name, Path(name), "fig7", status=status, data=data, rows=_rows(win))


FIXED = [0.2, 0.5, 0.8, 0.9, 0.9, 0.95, 0.95, 0.95, 0.95, 0.95]
UNSTABLE = [0.2, 0.5, 0.8, 0.3, 0.8, 0.4, 0.7, 0.9, 0.95, 0.95]  # a drop of 0.5 mid-training, then high


def test_curves_that_meet_every_check_are_reproduced_and_others_are_not() -> None:
    j = judge_curves(FIG7, [_run("f", 0.0, FIXED), _run("r", 0.1, UNSTABLE)])
    assert j["verdict"] == "reproduced", j["checks"]
    # Negative controls: stable (no mid-training drop) gives a part; low at the end as well gives none.
    j = judge_curves(FIG7, [_run("f", 0.0, FIXED), _run("r", 0.1, FIXED)])
    assert j["verdict"] == "partly reproduced"
    assert [c["result"] for c in j["checks"]] == ["fail", "pass", "pass"]
    j = judge_curves(FIG7, [_run("f", 0.0, FIXED), _run("r", 0.1, [0.1] * 10)])
    assert j["verdict"] == "not reproduced"


def test_a_missing_or_unfinished_setting_gives_no_verdict_from_its_data() -> None:
    j = judge_curves(FIG7, [_run("f", 0.0, FIXED)])
    assert j["verdict"] is None and j["missing"] == ["random U(-0.1, 0.1)"]
    assert {c["result"] for c in j["checks"]} == {"not run"}
    # An unfinished run counts as not run, even when its curve so far would pass every check.
    j = judge_curves(
        FIG7, [_run("f", 0.0, FIXED), _run("r", 0.1, UNSTABLE, status="incomplete: training reached step 9")]
    )
    assert j["verdict"] is None
    # With part of a claim's settings run, the claim is at most partly reproduced.
    fig4 = next(c for c in C.CURVES if c.key == "fig4")
    ppo = Run(
        "p",
        Path("p"),
        "fig4",
        data={"scenario": {"stage": [{"steps": 10 * STEP}], "run": {"overrides": {}}}},
        rows=_rows([0.95] * 10),
        status="complete",
    )
    j = judge_curves(fig4, [ppo])
    assert j["passed"] == j["judged"] == 1 and j["verdict"] == "partly reproduced"


def test_a_comparison_prints_its_two_figures_apart_when_they_differ() -> None:
    fig6 = next(c for c in C.CURVES if c.key == "fig6")
    slower = next(c for c in fig6.checks if c.text == "±20 rises more slowly than ±10")
    ok, shown = slower.test({"±20": {"reach win 0.5": 0.0307}, "±10": {"reach win 0.5": 0.0256}})
    assert ok and shown == "±20 reach win 0.5 = 0.031, ±10 reach win 0.5 = 0.026"
    ok, shown = slower.test({"±20": {"reach win 0.5": 0.5}, "±10": {"reach win 0.5": 0.5}})
    assert not ok and shown == "±20 reach win 0.5 = 0.50, ±10 reach win 0.5 = 0.50"


def _eval(rows: dict[str, float], n: int = 10000) -> dict:
    c = {
        k: round(rows[k] * n / 100)
        for k in ("win", "lose", "draw", "foul_by_a", "foul_by_b", "foul_by_both", "timeout")
    }
    f = {
        "win": c["win"] + c["foul_by_b"],
        "lose": c["lose"] + c["foul_by_a"],
        "draw": c["draw"] + c["foul_by_both"],
        "timeout": c["timeout"],
    }
    return {"episodes": n, "counts": c, "foul_as_loss": f, "seed": 0, "random_init": 0.0, "a": "A", "b": "B"}


PAPER3 = {
    "win": 38.31,
    "lose": 36.15,
    "draw": 3.69,
    "foul_by_a": 21.81,
    "foul_by_b": 0.04,
    "foul_by_both": 0.0,
    "timeout": 0.0,
}


def test_table_verdicts_follow_the_tolerance_and_the_qualitative_claim() -> None:
    def verdict(rows: dict[str, float], **extra: int) -> str | None:
        return judge_table(C.TABLE3, [("t", {**_eval(rows), **extra}, "complete", {})])["verdict"]

    assert verdict(PAPER3) == "reproduced"
    # 12 pp more touches against Step 1, 12 pp fewer of its fouls: the claim holds (fouls counted as
    # losses, the same), the normal-scoring lose and foul cells are out of tolerance.
    assert verdict({**PAPER3, "lose": 48.15, "foul_by_a": 9.81}) == "partly reproduced"
    # Step 1 wins most matches and never fouls: the claim fails.
    assert verdict({**PAPER3, "win": 80.0, "lose": 16.31, "foul_by_a": 0.0}) == "not reproduced"
    # Paper-like counts from only two distinct matches cannot count as reproduced.
    assert verdict(PAPER3, distinct_matches=2) == "partly reproduced"
    assert judge_table(C.TABLE3, [("t", None, "not run", {})])["verdict"] is None


def test_a_live_runs_half_written_line_is_left_out_and_resumes_sum_their_wall_time(tmp_path: Path) -> None:
    run = tmp_path / "run"
    (run / "evaluation").mkdir(parents=True)
    (run / "run.json").write_text(
        json.dumps({"scenario": {"stage": [{"steps": 300}], "evaluation": []}, "argv": ["run", "x.toml"]})
    )
    header = "step,stage,stage_step,episodes," + ",".join(LEARNER_OUTCOMES) + ",mean_length,mean_return\n"
    full = "100,s,100,5," + ",".join(["0.2"] * len(LEARNER_OUTCOMES)) + ",50.0,1.0\n"
    (run / "metrics.csv").write_text(header + full + "200,s,200,9,0.1")
    (run / "times.csv").write_text("step,elapsed_s,steps_per_s\n100,10.0,10\n200,20.0,10\n300,5.0,60\n")
    r = read_run("x", run, "fig7")
    assert r.reached_steps == 100 and r.status.startswith("incomplete: training reached step 100 of 300")
    assert r.wall_seconds() == 25.0 and r.command == "piste run x.toml"
    assert read_run("y", tmp_path / "absent", "fig7").status == "not run"


def test_a_grid_cells_command_names_its_grid_folder_under_the_runs_root(tmp_path: Path) -> None:
    # A portable run.json keeps --out relative to the run folder: `..` from a grid's cell folder.
    cell = tmp_path / "algorithms_c12" / "cell_012"
    cell.mkdir(parents=True)
    argv = ["run", "scenarios/paper/algorithms.toml", "--cell", "12", "--out", ".."]
    r = Run("c", cell, "fig4", status="complete", data={"argv": argv}, runs_root=str(tmp_path))
    assert r.command == "piste run scenarios/paper/algorithms.toml --cell 12 --out runs/algorithms_c12"


def test_the_copies_of_a_row_that_older_runs_wrote_count_once(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"scenario": {"stage": [{"steps": 300}], "evaluation": []}}))
    header = "step,stage,stage_step,episodes," + ",".join(LEARNER_OUTCOMES) + ",mean_length,mean_return\n"
    a = "100,s,100,5," + ",".join(["0.2"] * len(LEARNER_OUTCOMES)) + ",50.0,1.0\n"
    b = "200,s,200,9," + ",".join(["0.1"] * len(LEARNER_OUTCOMES)) + ",50.0,1.0\n"
    (run / "metrics.csv").write_text(header + a * 3 + b * 2 + a)
    assert [r["step"] for r in read_run("x", run, "fig7").rows] == ["100", "200", "100"]


def _fouls(learner: float, opponent: float, both: float, n: int = 10) -> list[dict[str, str]]:
    """metrics.csv rows whose window holds fouls by each side in the given shares (the rest draws)."""
    rows = _rows([0.0] * n)
    for r in rows:
        r.update(
            foul_by_learner=str(learner),
            foul_by_opponent=str(opponent),
            foul_by_both=str(both),
            draw=str(1 - learner - opponent - both),
        )
    return rows


def test_fig4s_foul_checks_count_a_foul_by_either_fencer_as_the_papers_curve_does() -> None:
    fig4 = next(c for c in C.CURVES if c.key == "fig4")
    fouling = next(c for c in fig4.checks if c.text.startswith("A2C: keeps fouling"))
    assert "either fencer" in fouling.text and "either fencer" in fouling.criterion

    def judged(rows: list[dict[str, str]]) -> bool | None:
        run = Run("a", Path("a"), "fig4", status="complete", rows=rows)
        run.data = {
            "scenario": {"stage": [{"steps": STEP * len(rows)}], "run": {"overrides": {"learner.algorithm": "A2C"}}}
        }
        return fouling.test({"A2C": run.figures()})[0]

    # The learner fouls 0.2, its opponent 0.2, both at once 0.2: 0.6 fouls in the paper's sense, though
    # the learner's own 0.2 alone would miss the 0.5.
    assert judged(_fouls(0.2, 0.2, 0.2)) is True
    assert judged(_fouls(0.0, 0.0, 0.6)) is True
    # Negative control: 0.4 fouls in all fails, whoever committed them.
    assert judged(_fouls(0.2, 0.1, 0.1)) is False
    assert judged(_fouls(0.0, 0.0, 0.0)) is False


def _check(claim: str, starts: str) -> C.Check:
    return next(c for c in next(x for x in C.CURVES if x.key == claim).checks if c.text.startswith(starts))


def _figures(win: list[float]) -> dict[str, float]:
    run = Run("x", Path("x"), "fig", status="complete", rows=_rows(win))
    run.data = {"scenario": {"stage": [{"steps": STEP * len(win)}], "run": {"overrides": {}}}}
    return run.figures()


# Both stages as every run has them: near 1 against the stationary opponent and into the first rows of
# self-play (the opponent is the learner's copy from 25% of training on), then a drop to 0 as the copy
# catches up, then what self-play makes of it. Each value is two rows: 20 rows.
SWITCH = [0.6, 0.99, 0.99, 0.0]
STEADY = SWITCH + [0.3, 0.35, 0.4, 0.45, 0.5, 0.5]
SWINGING = SWITCH + [0.9, 0.1, 0.8, 0.2, 0.5, 0.5]


def _stretch(win: list[float]) -> list[float]:
    return [w for w in win for _ in (0, 1)]


def _drawdown(win: list[float]) -> float:
    """The largest drop below the running maximum within 25-75% of training: what the old check read."""
    peak, dd = 0.0, 0.0
    for k, w in enumerate(win):
        if 0.25 < (k + 1) / len(win) <= 0.75:
            peak, dd = max(peak, w), max(dd, peak - w)
    return dd


def test_fig7s_unstable_mid_training_can_fail_where_every_run_drops_at_the_switch() -> None:
    unstable = _check("fig7", "random start: unstable mid-training")
    steady, swinging = _figures(_stretch(STEADY)), _figures(_stretch(SWINGING))
    # The old check (drawdown >= 0.30) holds for both: the drop after the switch sets it alone.
    assert _drawdown(_stretch(STEADY)) == _drawdown(_stretch(SWINGING)) == 0.99
    # A random start that swings mid-training, beside a fixed start that climbs steadily: it holds.
    assert unstable.test({"random U(-0.1, 0.1)": swinging, "fixed start": steady})[0] is True
    # Negative control: the random start climbs steadily and the fixed start swings: it fails.
    assert unstable.test({"random U(-0.1, 0.1)": steady, "fixed start": swinging})[0] is False
    assert unstable.test({"random U(-0.1, 0.1)": steady, "fixed start": steady})[0] is False


def test_fig5s_rises_fast_can_fail_where_every_run_peaks_near_1_against_the_stationary_opponent() -> None:
    fast = _check("fig5", "all rewards: the win probability rises fast")
    early = _figures([0.2, 0.6, 0.99, 0.1, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5])  # reaches 0.5 at 20% of training
    late = _figures([0.0, 0.1, 0.2, 0.99, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5])  # ... at 40%
    assert early["peak win first half"] == late["peak win first half"] == 0.99
    assert fast.test({"all rewards": early, "match reward only": late})[0] is True
    # Negative controls: slower than the match reward alone, or as fast, fails.
    assert fast.test({"all rewards": late, "match reward only": early})[0] is False
    assert fast.test({"all rewards": early, "match reward only": early})[0] is False


def _algo(name: str, win: list[float], scale: float = 1.0) -> Run:
    """A Fig. 4 run of `name`: 2M steps (full scale), or scaled down by `scale`, one row per tenth."""
    steps = int(2_000_000 * scale)
    rows = _rows(win)
    for k, r in enumerate(rows):
        r["step"] = str(steps * (k + 1) // len(rows))
    overrides = {"learner.algorithm": name}
    data = {"scenario": {"stage": [{"steps": steps}], "run": {"overrides": overrides, "steps_scale": scale}}}
    return Run(name, Path(name), "fig4", status="complete", data=data, rows=rows)


def test_a_shortened_run_is_not_judged_on_where_training_ends_nor_compared_with_a_full_scale_one() -> None:
    fig4 = next(c for c in C.CURVES if c.key == "fig4")

    def results(*runs: Run) -> dict[str, tuple[str, str]]:
        return {c["text"]: (c["result"], c["piste"]) for c in judge_curves(fig4, list(runs))["checks"]}

    ppo, td3 = [0.5] * 10, [0.95] * 10
    short = results(_algo("PPO", ppo), _algo("TD3", td3, scale=0.25))
    assert short["TD3: converges to about 100%"][0] == "not judged"
    assert short["TD3: less stable than PPO mid-training"][0] == "not judged"
    assert "not a comparator" in short["TD3: less stable than PPO mid-training"][1]
    # PPO's rivals are those of its scale: with only a shortened one, there is none to compare with.
    assert short["PPO: the most stable mid-training"][0] == "cannot judge"
    # Negative control: the same curves at full scale are judged (and TD3's final win of 0.95 passes).
    full = results(_algo("PPO", ppo), _algo("TD3", td3))
    assert full["TD3: converges to about 100%"][0] == "pass"
    assert full["TD3: less stable than PPO mid-training"][0] in ("pass", "fail")
    assert full["PPO: the most stable mid-training"][0] in ("pass", "fail")
    # Two runs of one scale are compared with each other, a third of the other scale left out, by name.
    three = results(_algo("PPO", ppo), _algo("A2C", td3), _algo("TD3", td3, scale=0.25))
    assert three["PPO: the most stable mid-training"][1].endswith("(TD3 left out: shortened)")


def test_a_check_resting_on_a_single_metrics_row_says_so() -> None:
    fig4 = next(c for c in C.CURVES if c.key == "fig4")
    # Ten rows: the final 10% of training is one row, the last; twenty rows: two.
    one = judge_curves(fig4, [_algo("PPO", [0.95] * 10)])["checks"][0]
    two = judge_curves(fig4, [_algo("PPO", [0.95] * 20)])["checks"][0]
    assert one["result"] == two["result"] == "pass"
    assert one["piste"].endswith("(rests on a single metrics row: PPO final win)")
    assert "single metrics row" not in two["piste"]


def test_table_3s_protocol_is_the_authors_test_mode_with_its_accumulating_start_noise() -> None:
    # Their test mode sets enable_random=True (main.py 367-394): not "both from the fixed start".
    p = C.TABLE3.protocol
    assert "both from the fixed start" not in p and "enable_random=True" in p and "in place" in p
    assert "does not follow their accumulating start noise" in p
    assert C.TABLE2.protocol and "does not say" in C.TABLE2.protocol


def _ppo(name: str, hp: dict[str, float]) -> Run:
    learner = {"algorithm": "PPO", "device": "cpu", "learning_rate": 0.0003, "hyperparameters": hp}
    return Run(name, Path(name), "fig", status="complete", data={"scenario": {"stage": [], "learner": learner}})


def test_a_figure_whose_runs_train_an_algorithm_unlike_every_other_run_of_it_is_flagged() -> None:
    from studies.paper.learners import trained_differently

    fig4 = [_ppo("f0", {}), _ppo("f1", {})]
    flagged = trained_differently(fig4, [*fig4, _ppo("a", {"n_steps": 256}), _ppo("b", {"n_steps": 256})])
    assert flagged == [
        "PPO: this figure's runs (`f0`, `f1`) train with `n_steps = 2048`, every other PPO run on this page (2 runs) "
        "with `n_steps = 256`: its curves are not PPO as the other figures train it."
    ]
    # Negative controls: SB3's default written out is no difference; one other run trained alike is enough.
    assert trained_differently(fig4, [*fig4, _ppo("a", {"n_steps": 2048, "gamma": 0.99})]) == []
    assert trained_differently(fig4, [*fig4, _ppo("a", {"n_steps": 256}), _ppo("b", {})]) == []
    assert trained_differently(fig4, fig4) == []  # no other run of PPO to compare with
    # A run of yet other settings among the others: the line names what sets the figure apart from
    # the settings most of them share, and only that.
    relu = _ppo("r", {"n_steps": 2048})
    relu.data["scenario"]["learner"]["activation"] = "relu"
    mixed = trained_differently(fig4, [*fig4, _ppo("a", {"n_steps": 256}), _ppo("b", {"n_steps": 256}), relu])
    assert mixed == [
        "PPO: this figure's runs (`f0`, `f1`) train with `n_steps = 2048`, every other PPO run on this page (3 runs) "
        "with `n_steps = 256` (2 of them; the others with other values): its curves are not PPO as the other "
        "figures train it."
    ]
