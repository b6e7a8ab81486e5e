"""The page's "The authors' protocol" section: its manifest keys (a table read from B's view, a run
read as some of its stages, an attribution row), each with negative controls, and the section's
"not run" lines when none of its runs exist."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from piste.errors import ConfigError
from piste.run_folder import LEARNER_OUTCOMES
from studies.authors import reference_env
from studies.paper import claims as C
from studies.paper.build import judge_attribution, judge_table
from studies.paper.manifest import load_manifest
from studies.paper.runs import Run


def _evaluation(win: int, lose: int, draw: int, foul_a: int, foul_b: int, both: int = 0) -> dict[str, Any]:
    counts = {
        "win": win,
        "lose": lose,
        "draw": draw,
        "foul_by_a": foul_a,
        "foul_by_b": foul_b,
        "foul_by_both": both,
        "timeout": 0,
    }
    return {
        "episodes": sum(counts.values()),
        "seed": 0,
        "a": "step2.zip",
        "b": "step1.zip",
        "modes": {"a": "sampled", "b": "deterministic"},
        "counts": counts,
        "foul_as_loss": reference_env.foul_as_loss(counts),
        "distinct_matches": 50,
    }


def test_a_table_from_bs_view_swaps_the_players_wins_and_fouls() -> None:
    r = _evaluation(win=30, lose=50, draw=5, foul_a=10, foul_b=5)
    s = C.swapped(r)
    assert (s["a"], s["b"]) == ("step1.zip", "step2.zip")
    assert s["modes"] == {"a": "deterministic", "b": "sampled"}
    assert s["counts"]["win"] == 50 and s["counts"]["lose"] == 30
    assert s["counts"]["foul_by_a"] == 5 and s["counts"]["foul_by_b"] == 10
    assert s["foul_as_loss"] == {"win": 60, "lose": 35, "draw": 5, "timeout": 0}
    assert r["counts"]["win"] == 30, "the evaluation itself is left as it was"
    # Table 3's claim (Step 1 loses more than it wins, fouls as losses) depends on whose view is read.
    assert C.TABLE3.holds(C.table_rows(C.TABLE3, r)) and not C.TABLE3.holds(C.table_rows(C.TABLE3, s))


def _manifest(tmp_path: Path, body: str) -> Path:
    m = tmp_path / "runs.toml"
    m.write_text(body)
    return m


def test_the_manifest_takes_view_stages_and_row_and_refuses_them_out_of_place(tmp_path: Path) -> None:
    good = _manifest(
        tmp_path,
        '[[run]]\nname = "f"\nfolder = "r"\nclaim = "authors_fig4"\nstages = ["a", "b"]\n\n'
        '[[evaluation]]\nname = "t"\nfile = "t.json"\nclaim = "authors_table3"\nview = "b"\n\n'
        '[[run]]\nname = "x"\nfolder = "r"\nclaim = "authors_attribution"\nevaluation = "e"\nrow = 3\n',
    )
    f, t, x = (next(e for e in load_manifest(good, tmp_path) if e.name == n) for n in "ftx")
    assert f.stages == ("a", "b") and f.view == "a" and t.view == "b" and x.row == 3
    bad = _manifest(
        tmp_path,
        '[[run]]\nname = "f"\nfolder = "r"\nclaim = "fig4"\nview = "b"\nstages = []\n\n'
        '[[evaluation]]\nname = "t"\nfile = "t.json"\nclaim = "authors_table3"\nview = "c"\nrow = 1\n\n'
        '[[run]]\nname = "x"\nfolder = "r"\nclaim = "authors_attribution"\nevaluation = "e"\n\n'
        '[[run]]\nname = "y"\nfolder = "r"\nclaim = "authors_attribution"\nevaluation = "e"\nrow = 9\n\n'
        '[[evaluation]]\nname = "z"\nfile = "z.json"\nclaim = "authors_fig4"\n',
    )
    with pytest.raises(ConfigError) as e:
        load_manifest(bad, tmp_path)
    msg = str(e.value)
    assert msg.count("view must be") == 2, msg  # a curve's entry, and "c"
    assert "stages must be a list" in msg
    assert msg.count("row goes with claim 'authors_attribution' alone") == 3, msg  # t's row, x lacks one, y's 9
    assert "claim 'authors_fig4' is not one of" in msg  # a curve has no evaluation file


def _stage_rows(stages: list[tuple[str, int, float]]) -> list[dict[str, str]]:
    """metrics.csv rows, 4 per stage of `steps` steps, the given win probability in each stage."""
    rows, at = [], 0
    for name, steps, win in stages:
        for k in range(1, 5):
            r = dict.fromkeys(LEARNER_OUTCOMES, "0.0")
            r.update(step=str(at + steps * k // 4), stage=name, stage_step=str(steps * k // 4), episodes="10")
            r.update(win=str(win), draw=str(1 - win))
            rows.append(r)
        at += steps
    return rows


def _two_step_run(ended: list[str]) -> Run:
    plan = [("s1", 500_000, 0.2), ("s2", 1_600_000, 0.95), ("s3", 500_000, 0.1), ("s4", 1_600_000, 0.1)]
    data = {"scenario": {"stage": [{"name": n, "steps": s} for n, s, _ in plan], "run": {}}}
    manifest = [{"kind": "stage_end", "stage": n, "file": f"{n}.zip"} for n in ended]
    return Run(
        "r", Path("r"), "authors_fig4", status="incomplete: x", data=data, rows=_stage_rows(plan), manifest=manifest
    )


def test_a_run_read_as_its_first_stages_is_judged_on_them_alone() -> None:
    fig4 = C.AUTHORS_FIG4
    whole = _two_step_run(["s1", "s2"])
    assert whole.planned_steps == 4_200_000
    step1 = _two_step_run(["s1", "s2"])
    step1.restrict(("s1", "s2"))
    assert step1.complete and step1.planned_steps == 2_100_000 and step1.reached_steps == 2_100_000
    assert step1.final_checkpoints() == [{"kind": "stage_end", "stage": "s2", "file": "s2.zip"}]
    j = judge_curves_of(fig4, step1)
    assert j["verdict"] == "reproduced", j["checks"]  # Step 1 ends at 0.95
    # Negative controls: the whole run ends in Step 2's 0.1, and Step 1 unfinished gives no verdict.
    whole.status = "complete"
    assert judge_curves_of(fig4, whole)["verdict"] == "not reproduced"
    unfinished = _two_step_run(["s1"])
    unfinished.restrict(("s1", "s2"))
    assert not unfinished.complete and "of its stages s1, s2" in unfinished.status
    assert judge_curves_of(fig4, unfinished)["verdict"] is None


def test_a_run_read_as_some_of_its_stages_counts_their_wall_time_alone(tmp_path: Path) -> None:
    # Steps 100-200 in one process, 300-400 after a resume: Step 1 is (0, 200], Step 2 (200, 400].
    (tmp_path / "times.csv").write_text(
        "step,elapsed_s,steps_per_s\n100,10.0,10\n200,30.0,5\n300,7.0,14\n400,11.0,25\n"
    )
    run = Run("r", tmp_path, "authors_fig4", status="complete", data={"scenario": {"stage": []}})
    assert run.wall_seconds() == 41.0
    run.span = (0, 200)
    assert run.wall_seconds() == 30.0
    run.span = (200, 400)
    assert run.wall_seconds() == 11.0


def test_a_reference_protocol_tables_start_noise_and_physics_faults_are_stated() -> None:
    from studies.paper.build import _eval_facts

    r = _evaluation(60, 30, 5, 3, 2)
    assert _eval_facts(r)["start_noise"] == "none (the fixed start)" and _eval_facts(r)["physics_faults"] == 0
    r["drift"] = {"qpos": 0.5, "qvel": 0.1, "after_steps": 50_000}
    r["counts"]["physics_fault"] = 7
    facts = _eval_facts(r)
    assert facts["start_noise"].startswith("U(-0.5, 0.5) on joint positions and U(-0.1, 0.1) on velocities")
    assert "50,000th step" in facts["start_noise"] and facts["physics_faults"] == 7


def test_stages_that_are_not_the_runs_or_not_consecutive_are_described_not_read() -> None:
    for stages, says in ((("s1", "s3"), "not consecutive"), (("s1", "step9"), "no stage 'step9'")):
        run = _two_step_run(["s1", "s2", "s3"])
        run.restrict(stages)
        assert says in run.status and not run.data and not run.rows


def judge_curves_of(claim: C.CurveClaim, run: Run) -> dict[str, Any]:
    from studies.paper.build import judge_curves

    return judge_curves(claim, [run])


def test_the_attribution_table_names_the_difference_that_changes_the_claim() -> None:
    holds = _evaluation(win=30, lose=40, draw=5, foul_a=20, foul_b=5)  # Step 1 loses more: the claim holds
    fails = _evaluation(win=60, lose=20, draw=5, foul_a=5, foul_b=10)
    j = judge_attribution(
        C.ATTRIBUTION,
        {0: ("row0", fails, "complete", {}), 2: ("row2", holds, "complete", {}), 3: ("row3", holds, "complete", {})},
    )
    assert [r["holds"] for r in j["rows"]] == [False, None, True, True, None, None]
    assert j["rows"][1]["status"].startswith("not run")
    # Row 1 is not run, so the change is not pinned on row 2: only neighbouring rows that ran are compared,
    # and the verdict says that the claim does change somewhere between rows 0 and 2.
    assert "which difference changes it is not measured yet" in j["verdict"] and "2 of 3 rows run" in j["verdict"]
    same = judge_attribution(C.ATTRIBUTION, {0: ("a", holds, "complete", {}), 5: ("b", holds, "complete", {})})
    assert "no difference run changes it" in same["verdict"]
    j = judge_attribution(C.ATTRIBUTION, {2: ("a", fails, "complete", {}), 3: ("b", holds, "complete", {})})
    assert C.ATTRIBUTION.rows[3][0] in j["verdict"] and "holds there and failed on the row before" in j["verdict"]
    assert "no other row has run" in judge_attribution(C.ATTRIBUTION, {0: ("a", fails, "complete", {})})["verdict"]
    assert judge_attribution(C.ATTRIBUTION, {})["verdict"] is None


def test_the_reference_envs_counts_are_in_pistes_layout() -> None:
    c = reference_env.counts(["win", "undecided", "foul_by_agent", "foul_by_both", "foul_by_opponent", "lose"])
    assert c == {"win": 1, "lose": 1, "draw": 0, "foul_by_a": 1, "foul_by_b": 1, "foul_by_both": 1, "timeout": 1}
    r = _evaluation(**{"win": 1, "lose": 1, "draw": 0, "foul_a": 1, "foul_b": 1, "both": 1})
    j = judge_table(C.AUTHORS_ENV_TABLE3, [("env", C.swapped(r), "complete", {})])
    assert j["pooled_episodes"] == 5 and j["verdict"] is not None


def test_results_refuses_both_ways_of_reading_docs_at_once(tmp_path: Path) -> None:
    from studies.tests import run_piste

    proc = run_piste("results", "--from-docs", "--missing-from-docs", "--docs", str(tmp_path / "docs"))
    assert proc.returncode == 1 and "give one" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "docs").exists()
