"""Replays kept by `piste eval --record`, `piste tournament --record` and scenario runs: how many, where,
what index.json says about them, that each re-simulates identically (`piste replay verify`), that bad
counts and unwritable folders are clear errors, and that recording changes no training result."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from conftest import run_piste

# Two short stages (a fixed opponent, then self-play) and a pool, in as few steps as a run can have.
SMALL = """
[scenario]
name = "small"
seed = 3

[env]
n_envs = 2
params = { time_limit = 60, extra_steps = 5 }

[learner]
policy_net = [8]
value_net = [8]
hyperparameters = { n_steps = 32, batch_size = 64, n_epochs = 1 }

[metrics]
every = 64
window = 10

[report]
replays_per_stage = REPLAYS

[[stage]]
name = "fixed"
steps = 128
opponent = "lunge"
checkpoint_every = 64

[[stage]]
name = "self"
steps = 128
opponent = { kind = "self", refresh_every = 64 }

[[stage]]
name = "mix"
steps = 64
opponent = { kind = "pool", members = [{ opponent = "random", weight = 1.0 }, { opponent = "stage:fixed", weight = 3.0 }] }

[[evaluation]]
name = "final_vs_stationary"
b = "stationary"
episodes = 4
"""


def verify(path: Path) -> None:
    proc = run_piste("replay", "verify", str(path))
    assert proc.returncode == 0 and proc.stdout.startswith("identical"), f"{path}: {proc.stdout}{proc.stderr}"


def replay_files(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.replay"))


def digest(folder: Path, pattern: str) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.glob(pattern))
        if p.is_file()
    }


def assert_clean_error(proc, *needles: str) -> None:
    assert proc.returncode != 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    for n in needles:
        assert n in proc.stderr, f"{n!r} not in:\n{proc.stderr}"


# ---- piste eval --------------------------------------------------------------------------------------


def test_eval_record_keeps_n_replays_per_half_that_verify(tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    proc = run_piste(
        "eval",
        "lunge",
        "random",
        "--episodes",
        "7",
        "--seed",
        "4",
        "--record",
        str(rec),
        "--record-count",
        "3",
        "--json",
        check=True,
    )
    r = json.loads(proc.stdout)
    assert replay_files(rec) == [f"{h}/match_{k:06d}.replay" for h in ("a_left", "a_right") for k in range(3)]
    for f in replay_files(rec):
        verify(rec / f)
    index = json.loads((rec / "index.json").read_text())
    assert (index["a"], index["b"], index["episodes"], index["seed"], index["record_count"]) == (
        "lunge",
        "random",
        7,
        4,
        3,
    )
    assert index["rules_sha256"] == r["rules_sha256"] and r["replays"]["files"] == [x["file"] for x in index["replays"]]
    for x in index["replays"]:
        left = x["a_side"] == "left"
        assert (x["left"], x["right"]) == (("lunge", "random") if left else ("random", "lunge"))
        assert (x["left_engine"], x["right_engine"]) == (x["left"], x["right"])
        assert x["seed"] == (4 if left else 5) and x["file"] == f"a_{x['a_side']}/match_{x['match']:06d}.replay"
        assert x["length"] > 0 and x["outcome_for_a"] in r["counts"]
    # The recorded matches are the evaluation's own: their outcomes are among its counts.
    seen: dict[str, int] = {}
    for x in index["replays"]:
        seen[x["outcome_for_a"]] = seen.get(x["outcome_for_a"], 0) + 1
    assert all(r["counts"][k] >= v for k, v in seen.items())


def test_eval_record_defaults_to_two_per_half_and_does_not_depend_on_envs(tmp_path: Path) -> None:
    from piste.evaluation import evaluate

    a = evaluate("lunge", "retreat", "foil", 5, 9, record=tmp_path / "a", n_envs=1, threads=1)
    b = evaluate("lunge", "retreat", "foil", 5, 9, record=tmp_path / "b", n_envs=4, threads=2)
    assert replay_files(tmp_path / "a") == [
        f"{h}/match_{k:06d}.replay" for h in ("a_left", "a_right") for k in range(2)
    ]
    assert digest(tmp_path / "a", "**/*") == digest(tmp_path / "b", "**/*")  # index.json included
    assert a["counts"] == b["counts"]
    plain = evaluate("lunge", "retreat", "foil", 5, 9)
    assert plain["counts"] == a["counts"] and "replays" not in plain


@pytest.mark.parametrize("count", ["0", "-1"])
def test_eval_record_count_below_one_is_a_clear_error(tmp_path: Path, count: str) -> None:
    proc = run_piste(
        "eval", "lunge", "random", "--episodes", "2", "--record", str(tmp_path / "r"), "--record-count", count
    )
    assert_clean_error(proc, "--record-count", ">= 1")
    assert not (tmp_path / "r").exists()


def test_eval_record_count_without_record_is_a_clear_error() -> None:
    assert_clean_error(run_piste("eval", "lunge", "random", "--episodes", "2", "--record-count", "1"), "needs --record")


def test_evaluate_refuses_a_bad_record_count(tmp_path: Path) -> None:
    from piste.errors import ConfigError
    from piste.evaluation import evaluate

    with pytest.raises(ConfigError, match="record count"):
        evaluate("lunge", "random", "foil", 2, 0, record=tmp_path / "r", record_count=0)


def test_eval_record_into_a_path_under_a_file_is_a_clear_error(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    target = blocker / "replays"
    proc = run_piste("eval", "lunge", "random", "--episodes", "2", "--record", str(target))
    assert_clean_error(proc, str(target), f"{blocker} is a file")
    assert proc.stdout == ""  # failed before any match was played or printed
    assert_clean_error(run_piste("eval", "lunge", "random", "--episodes", "2", "--record", str(blocker)), str(blocker))

    from piste.errors import PisteIOError
    from piste.evaluation import evaluate

    with pytest.raises(PisteIOError, match="is a file"):
        evaluate("lunge", "random", "foil", 2, 0, record=target)


# ---- piste tournament --------------------------------------------------------------------------------


def test_tournament_record_keeps_replays_of_every_pairing(tmp_path: Path) -> None:
    rec = tmp_path / "rec"
    run_piste(
        "tournament",
        "lunge",
        "--anchors",
        "stationary,retreat",
        "--episodes",
        "3",
        "--out",
        str(tmp_path / "t"),
        "--record",
        str(rec),
        "--record-count",
        "1",
        check=True,
    )
    index = json.loads((rec / "index.json").read_text())
    assert [p["folder"] for p in index["pairings"]] == ["01_vs_02", "01_vs_03", "02_vs_03"]
    assert [(p["a"], p["b"]) for p in index["pairings"]] == [
        ("lunge", "stationary"),
        ("lunge", "retreat"),
        ("stationary", "retreat"),
    ]
    for p in index["pairings"]:
        assert replay_files(rec / p["folder"]) == ["a_left/match_000000.replay", "a_right/match_000000.replay"]
        assert p["files"] == replay_files(rec / p["folder"])
        pair = json.loads((rec / p["folder"] / "index.json").read_text())
        assert (pair["a"], pair["b"], pair["seed"]) == (p["a"], p["b"], p["seed"])
    verify(rec / "01_vs_02" / "a_left" / "match_000000.replay")
    verify(rec / "02_vs_03" / "a_right" / "match_000000.replay")
    doc = json.loads((tmp_path / "t" / "tournament.json").read_text())
    assert all("replays" in p for p in doc["pairings"])


def test_tournament_record_errors_are_clear(tmp_path: Path) -> None:
    blocker = tmp_path / "f"
    blocker.write_text("")
    base = ["tournament", "lunge", "--anchors", "stationary", "--episodes", "2", "--out", str(tmp_path / "t")]
    assert_clean_error(run_piste(*base, "--record", str(blocker / "r")), str(blocker / "r"))
    assert not (tmp_path / "t").exists()  # nothing was played or written
    assert_clean_error(run_piste(*base, "--record", str(tmp_path / "r"), "--record-count", "0"), "--record-count")


# ---- scenario runs -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("small")
    for n in (0, 3):
        (d / f"small_{n}.toml").write_text(SMALL.replace("REPLAYS", str(n)))
    return d


@pytest.fixture(scope="module")
def small_run(small: Path) -> Path:
    out = small / "run_3"
    run_piste("run", str(small / "small_3.toml"), "--out", str(out), "--no-progress", check=True)
    return out


def test_a_scenario_run_keeps_replays_of_every_stage_and_final_evaluation(small_run: Path) -> None:
    rep = small_run / "replays"
    assert sorted(p.name for p in rep.iterdir()) == ["00_fixed", "01_self", "02_mix", "final"]
    # replays_per_stage = 3: the learner on the left in the first two, on the right in the third.
    for stage in ("00_fixed", "01_self", "02_mix"):
        assert replay_files(rep / stage) == [
            "a_left/match_000000.replay",
            "a_left/match_000001.replay",
            "a_right/match_000000.replay",
        ], stage
    # The final evaluation (4 episodes: 2 per half) keeps its first 3 per half, so all of them.
    final = rep / "final" / "final_vs_stationary"
    assert replay_files(final) == [f"{h}/match_{k:06d}.replay" for h in ("a_left", "a_right") for k in range(2)]
    for f in sorted(rep.rglob("*.replay")):
        verify(f)
    seed = json.loads((small_run / "run.json").read_text())["scenario"]["scenario"]["seed"]
    from piste.seeds import derive_seed

    idx = {s: json.loads((rep / s / "index.json").read_text()) for s in ("00_fixed", "01_self", "02_mix")}
    assert [idx[s]["seed"] for s in idx] == [derive_seed(seed, "replays", i) for i in range(3)]
    assert idx["00_fixed"]["b"] == "lunge"
    assert idx["01_self"]["b"].startswith("self (01_self_")  # the self opponent at the stage's end
    assert idx["02_mix"]["b"] == "stage:fixed"  # the pool's heaviest member
    for s, ix in idx.items():
        assert ix["a"].startswith(f"learner ({s}_") and ix["a_engine"].startswith("../../opponents/")
    ev = json.loads((small_run / "evaluation" / "final_vs_stationary.json").read_text())
    assert ev["replays"]["folder"] == "replays/final/final_vs_stationary"
    assert json.loads((final / "index.json").read_text())["a"] == "learner"
    resolved = (small_run / "scenario.toml").read_text()
    assert "[report]" in resolved and "replays_per_stage = 3" in resolved and "clips_per_stage = 1" in resolved


def test_recording_changes_no_training_result(small: Path, small_run: Path) -> None:
    out = small / "run_0"
    run_piste("run", str(small / "small_0.toml"), "--out", str(out), "--no-progress", check=True)
    assert not (out / "replays").exists()
    for pattern in ("checkpoints/*.zip", "checkpoints/*.state.json", "metrics.csv", "evaluations.csv"):
        assert digest(out, pattern) == digest(small_run, pattern), pattern
    a = json.loads((out / "evaluation" / "final_vs_stationary.json").read_text())
    b = json.loads((small_run / "evaluation" / "final_vs_stationary.json").read_text())
    assert a["counts"] == b["counts"] and "replays" not in a


def test_two_runs_of_a_scenario_write_the_same_replays(small: Path, small_run: Path) -> None:
    out = small / "run_3_again"
    run_piste("run", str(small / "small_3.toml"), "--out", str(out), "--no-progress", check=True)
    assert digest(out, "replays/**/*") == digest(small_run, "replays/**/*")
    assert len(digest(small_run, "replays/**/*")) == 3 * 4 + 5  # 3 stages x (3 replays + index), final 4 + index


@pytest.mark.parametrize(
    ("report", "where", "what"),
    [
        ("replays_per_stage = -1", "report.replays_per_stage", "expected a number >= 0"),
        ('replays_per_stage = "two"', "report.replays_per_stage", "expected a whole number"),
        ("clips_per_stage = 1.5", "report.clips_per_stage", "expected a whole number"),
        ("replays_per_stage = 1\nclips_per_stage = 2", "report.clips_per_stage", "only 1 replays per stage"),
        ("replay_per_stage = 2", "report.replay_per_stage", "did you mean `replays_per_stage`?"),
    ],
)
def test_bad_report_keys_are_listed_with_file_line_and_key(tmp_path: Path, report: str, where: str, what: str) -> None:
    from piste.training.scenario import ScenarioError, load

    p = tmp_path / "s.toml"
    p.write_text(f'[report]\n{report}\n\n[[stage]]\nname = "a"\nsteps = 10\nopponent = "random"\n')
    with pytest.raises(ScenarioError) as e:
        load(p)
    line = next(i for i, t in enumerate(p.read_text().splitlines(), 1) if t.startswith(where.split(".")[1]))
    assert any(f"{p}:{line}: {where}" in m and what in m for m in e.value.problems), str(e.value)


def test_report_defaults() -> None:
    from conftest import ROOT
    from piste.training.scenario import load

    sc = load(ROOT / "scenarios" / "quickstart.toml")
    assert sc.data["report"] == {"replays_per_stage": 2, "clips_per_stage": 1}


def test_eval_record_keeps_the_replays_of_an_earlier_evaluation(tmp_path):
    rec = tmp_path / "r"
    run_piste("eval", "lunge", "random", "--episodes", "2", "--record", str(rec), check=True)
    before = {p: p.read_bytes() for p in rec.rglob("*") if p.is_file()}
    proc = run_piste("eval", "lunge", "stationary", "--episodes", "2", "--record", str(rec))
    assert proc.returncode != 0 and "earlier evaluation" in proc.stderr and "Traceback" not in proc.stderr
    assert {p: p.read_bytes() for p in rec.rglob("*") if p.is_file()} == before
