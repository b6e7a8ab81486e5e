"""Scenario files and `piste run`, `piste eval`, `piste tournament` end to end: every shipped scenario
runs at a tiny scale, bad files get one message listing every problem, runs are bit-reproducible,
and a run killed with SIGKILL resumes to the same checkpoints."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, run_piste

#: Shipped scenarios another test file already runs at a tiny scale with these checks, so the suite
#: trains each once.
RUN_ELSEWHERE = {ROOT / "scenarios" / "sumo" / "ppo_self_play.toml": "tests/test_sumo_scenario.py"}
SCENARIOS = [p for p in sorted((ROOT / "scenarios").rglob("*.toml")) if p not in RUN_ELSEWHERE]

TINY = """
[scenario]
name = "tiny"
seed = 5

[env]
n_envs = 2
params = { time_limit = 100, extra_steps = 10 }

[learner]
policy_net = [16]
value_net = [16]
hyperparameters = { n_steps = 64, batch_size = 64, n_epochs = 2 }

[metrics]
every = 128
window = 20

# Clips and the report are tested in test_report.py and test_video.py; these runs test training.
[report]
clips_per_stage = 0

[[stage]]
name = "warmup"
steps = 768
opponent = "stationary"
checkpoint_every = 256

[[stage]]
name = "selfplay"
steps = 768
opponent = { kind = "self", refresh_every = 256 }
eval_every = 384
eval_episodes = 4
eval_against = ["stationary", "stage:warmup"]

[[stage]]
name = "pool"
steps = 512
opponent = { kind = "pool", members = [{ opponent = "stage:warmup", weight = 1.0 }, { opponent = "random", weight = 2.0 }] }
checkpoint_every = 256

[[evaluation]]
a = "learner"
b = "stationary"
episodes = 4
"""


def piste_proc(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "piste.cli", *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def digests(run: Path) -> dict[str, str]:
    files = sorted((run / "checkpoints").glob("*.zip")) + sorted((run / "checkpoints").glob("*.state.json"))
    out = {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in files}
    out["metrics.csv"] = hashlib.sha256((run / "metrics.csv").read_bytes()).hexdigest()
    out["evaluations.csv"] = hashlib.sha256((run / "evaluations.csv").read_bytes()).hexdigest()
    # The replays of every stage's end and of the final evaluations, their index.json files included.
    for f in sorted((run / "replays").rglob("*")):
        if f.is_file():
            out[f.relative_to(run).as_posix()] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("tiny")
    p = d / "tiny.toml"
    p.write_text(TINY)
    return p


@pytest.fixture(scope="module")
def tiny_run(tiny: Path) -> Path:
    out = tiny.parent / "run_a"
    proc = run_piste("run", str(tiny), "--out", str(out), "--no-progress", check=True)
    # Kept beside the folder (not in it) for the test of what the run prints last.
    (tiny.parent / "run_a.stdout").write_text(proc.stdout)
    (tiny.parent / "run_a.stderr").write_text(proc.stderr)
    return out


def _tiny_scale(path: Path) -> float:
    from piste.training.scenario import load

    sc = load(path)
    total = sum(s["steps"] for s in sc.stages)
    return min(1.0, 600 / total)


@pytest.mark.parametrize("path", SCENARIOS, ids=[str(p.relative_to(ROOT / "scenarios")) for p in SCENARIOS])
def test_every_shipped_scenario_runs_at_a_tiny_scale(path: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    _run_tiny(path, out)


def test_the_scenarios_run_elsewhere_are_shipped_and_named_by_their_tests() -> None:
    for path, test in RUN_ELSEWHERE.items():
        assert path.is_file() and str(path.relative_to(ROOT)) in (ROOT / test).read_text(), (path, test)


def _run_tiny(path: Path, out: Path) -> Path:
    """Runs the shipped scenario `path` into `out` at a tiny scale and checks what every run writes;
    returns the (first cell's) run folder."""
    proc = run_piste(
        "run",
        str(path),
        "--out",
        str(out),
        "--steps-scale",
        f"{_tiny_scale(path):.8f}",
        "--no-floor",
        "--cell",
        "0",
        "--no-progress",
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    if (out / "cell_000").is_dir():
        out = out / "cell_000"
    manifest = json.loads((out / "checkpoints" / "manifest.json").read_text())
    assert manifest["checkpoints"] and all(c["rules_sha256"] for c in manifest["checkpoints"])
    assert (
        (out / "metrics.csv").exists() and (out / "scenario.toml").exists() and (out / "plots" / "metrics.png").exists()
    )
    learner = json.loads((out / "run.json").read_text())["scenario"]["learner"]
    if learner["lr_schedule"] == "piecewise":
        # Shrunk, the learner trains past its schedule's horizon: its optimizer ends at the last rate.
        last = sorted((out / "checkpoints").glob("*.zip"))[-1]
        assert _optimizer_rate(last) == pytest.approx(learner["lr_points"][-1][1])
    return out


def _optimizer_rate(checkpoint: Path) -> float:
    import io
    import zipfile

    import torch

    with zipfile.ZipFile(checkpoint) as z:
        state = torch.load(io.BytesIO(z.read("policy.optimizer.pth")), weights_only=True)
    return float(state["param_groups"][0]["lr"])


def test_the_run_folder_holds_what_the_issue_lists(tiny_run: Path) -> None:
    for name in (
        "scenario.toml",
        "run.json",
        "metrics.csv",
        "times.csv",
        "evaluations.csv",
        "evaluation.txt",
        "checkpoints/manifest.json",
        "plots/metrics.png",
        "plots/00_warmup.png",
        "tb",
        "replays/00_warmup/index.json",
        "replays/02_pool/a_right",
        "replays/final/evaluation_0/index.json",
    ):
        assert (tiny_run / name).exists(), name
    header = (tiny_run / "metrics.csv").read_text().splitlines()[0].split(",")
    assert "win" in header and "foul_by_opponent" in header and "timeout" in header
    assert not any("time" in h and h != "timeout" for h in header), header  # no wall clock in metrics
    rows = (tiny_run / "metrics.csv").read_text().splitlines()[1:]
    assert rows and int(rows[-1].split(",")[3]) > 0, "episodes must have finished"
    m = json.loads((tiny_run / "checkpoints" / "manifest.json").read_text())["checkpoints"]
    assert [c["stage"] for c in m if c["kind"] == "stage_end"] == ["warmup", "selfplay", "pool"]
    for c in m:
        assert set(c["versions"]) >= {"piste", "mujoco", "stable_baselines3", "torch"}
        assert len(c["sha256"]) == 64 and len(c["model_sha256"]) == 64 and len(c["rules_sha256"]) == 64
    # The self-play opponent took checkpoints as actor files.
    assert list((tiny_run / "opponents").glob("*.piste-actor"))


def test_a_run_ends_with_a_line_per_final_table_and_what_to_open_next(tiny_run: Path) -> None:
    last = (tiny_run.parent / "run_a.stdout").read_text().rstrip("\n").splitlines()[-6:]
    r = json.loads((tiny_run / "evaluation" / "evaluation_0.json").read_text())
    assert last[0] == f"final evaluations of {tiny_run}:", last
    assert last[1].startswith(f"  evaluation_0: score of A {r['score']:.4f} "), last
    assert f"A wins {100.0 * r['counts']['win'] / r['episodes']:.1f}% of {r['episodes']} episodes" in last[1], last
    assert last[2] == "open next:", last
    opened = [line.split()[:2] for line in last[3:]]
    assert opened == [
        ["report:", str(tiny_run / "report.html")],
        ["tables:", str(tiny_run / "evaluation.txt")],
        ["folder:", str(tiny_run)],
    ], last
    assert all(Path(path).exists() for _, path in opened), last


def test_a_run_prints_no_library_deprecation_warning(tiny_run: Path) -> None:
    # SB3 warns once per call of its deprecated schedule functions: once per checkpoint of a run.
    err = (tiny_run.parent / "run_a.stderr").read_text()
    assert "deprecated" not in err and "Warning" not in err, err[-3000:]


def test_the_progress_bar_names_who_each_foul_figure_is_by() -> None:
    from piste.training.progress import bar_postfix

    rates = {"win": 0.1, "lose": 0.2, "draw": 0.0, "foul_by_learner": 0.3, "foul_by_opponent": 0.25}
    text = bar_postfix({**rates, "foul_by_both": 0.05, "timeout": 0.1}, 20)
    assert "foul by learner 0.30 by opponent 0.25 by both 0.05" in text, text
    # Before the first episode ends the window is empty: said so, not shown as shares of zero.
    assert (
        bar_postfix(dict.fromkeys(rates, 0.0) | {"foul_by_both": 0.0, "timeout": 0.0}, 0) == "no episode has ended yet"
    )


def test_checkpoints_load_with_sb3(tiny_run: Path) -> None:
    from stable_baselines3 import PPO

    last = sorted((tiny_run / "checkpoints").glob("*.zip"))[-1]
    model = PPO.load(last, device="cpu")
    assert model.num_timesteps > 0


def test_the_same_scenario_and_seed_give_the_same_bits(tiny: Path, tiny_run: Path) -> None:
    out = tiny.parent / "run_b"
    run_piste("run", str(tiny), "--out", str(out), "--no-progress", check=True)
    assert digests(out) == digests(tiny_run)


def test_a_run_killed_with_sigkill_resumes_to_the_same_bits(tiny: Path, tiny_run: Path) -> None:
    out = tiny.parent / "run_killed"
    proc = piste_proc("run", str(tiny), "--out", str(out), "--no-progress")
    manifest = out / "checkpoints" / "manifest.json"
    deadline = time.monotonic() + 240
    killed = False
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if manifest.exists() and len(json.loads(manifest.read_text() or "{}").get("checkpoints", [])) >= 3:
                os.kill(proc.pid, signal.SIGKILL)
                killed = True
                break
            time.sleep(0.05)
    finally:
        if proc.poll() is None and not killed:
            proc.kill()
        proc.wait(timeout=60)
    assert killed, "the run ended before it could be killed; the test needs a longer scenario"
    done = len(json.loads(manifest.read_text())["checkpoints"])
    assert done < len(json.loads((tiny_run / "checkpoints" / "manifest.json").read_text())["checkpoints"])
    res = run_piste("run", str(tiny), "--out", str(out), "--resume", "--no-progress")
    assert res.returncode == 0, res.stdout + res.stderr
    assert digests(out) == digests(tiny_run)


def test_a_bad_scenario_lists_every_problem_and_writes_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(
        "[scenario]\nseed = 1\n\n"
        '[env]\nrules = "nowhere.rules"\nn_envz = 4\n\n'
        '[learner]\nalgorithm = "PPO"\nhyperparameters = { n_stepz = 64 }\n\n'
        '[[stage]]\nname = "a"\nsteps = "many"\nopponnet = "stationary"\n\n'
        '[[stage]]\nname = "b"\nsteps = 100\nopponent = "stage:c"\n\n'
        '[[stage]]\nname = "c"\nsteps = 100\nopponent = "missing/model.zip"\n'
    )
    out = tmp_path / "out"
    proc = run_piste("run", str(bad), "--out", str(out))
    assert proc.returncode != 0
    msg = proc.stderr
    expected = [
        (f"{bad}:5: env.rules", "not found"),
        (f"{bad}:6: env.n_envz", "did you mean `n_envs`?"),
        (f"{bad}:10: learner.hyperparameters.n_stepz", "did you mean `n_steps`?"),
        (f"{bad}:14: stage[0].steps", "expected a whole number"),
        (f"{bad}:15: stage[0].opponnet", "did you mean `opponent`?"),
        (f"{bad}:12: stage[0]", "missing key `opponent`"),
        (f"{bad}:20: stage[1].opponent", "has not run yet"),
        (f"{bad}:25: stage[2].opponent", "not found"),
    ]
    for where, what in expected:
        assert any(where in line and what in line for line in msg.splitlines()), f"{where} ... {what}\n{msg}"
    assert "8 problems" in msg, msg
    assert not out.exists()


def test_a_stage_that_does_not_exist_gets_a_suggestion(tmp_path: Path) -> None:
    from piste.training.scenario import ScenarioError, load

    bad = tmp_path / "s.toml"
    bad.write_text(
        '[[stage]]\nname = "warmup"\nsteps = 10\nopponent = "random"\n\n'
        '[[stage]]\nname = "next"\nsteps = 10\nopponent = { kind = "pool", members = [\n'
        '  { opponent = "stage:warmpu", weight = 1 },\n  { opponent = "lunge", weight = -1 },\n] }\n'
    )
    with pytest.raises(ScenarioError) as e:
        load(bad)
    text = str(e.value)
    assert (
        f"{bad}:10: stage[1].opponent.members[0].opponent: no stage named `warmpu`; did you mean `stage:warmup`?"
        in text
    ), text
    assert f"{bad}:11: stage[1].opponent.members[1].weight: expected a weight > 0" in text, text


def test_resolved_scenario_fills_every_default(tiny_run: Path) -> None:
    import tomllib

    data = tomllib.loads((tiny_run / "scenario.toml").read_text())
    assert data["learner"]["learning_rate"] == 3e-4 and data["learner"]["activation"] == "tanh"
    assert data["stage"][0]["learner"] == "fresh" and data["stage"][1]["opponent"]["start"] == "learner"
    assert len(data["env"]["rules_sha256"]) == 64


def test_eval_json_counts_from_a_view_and_records_the_rules_hash() -> None:
    proc = run_piste("eval", "lunge", "stationary", "--episodes", "6", "--json", check=True)
    r = json.loads(proc.stdout)
    assert r["episodes"] == 6 and sum(v for k, v in r["counts"].items()) == 6
    assert r["counts"]["win"] == 6 and r["score"] == 1.0
    assert [h["a_side"] for h in r["halves"]] == ["left", "right"]
    assert len(r["rules_sha256"]) == 64
    table = run_piste("eval", "stationary", "lunge", "--episodes", "4", check=True).stdout
    assert "foul counts as loss" in table and "lose" in table


def test_tournament_writes_cross_table_ratings_and_png(tiny_run: Path, tmp_path: Path) -> None:
    last = sorted((tiny_run / "checkpoints").glob("*.zip"))[-1]
    out = tmp_path / "t"
    proc = run_piste(
        "tournament", str(last), "--anchors", "stationary,lunge", "--episodes", "4", "--out", str(out), check=True
    )
    assert "rank" in proc.stdout
    for name in ("cross_table.csv", "ratings.csv", "tournament.json", "tournament.png"):
        assert (out / name).exists(), name
    doc = json.loads((out / "tournament.json").read_text())
    assert abs(sum(doc["ratings"].values()) / 3 - 1000) < 1e-6


def test_tournament_players_whose_files_share_a_name_get_unique_labels(tiny_run: Path, tmp_path: Path) -> None:
    last = sorted((tiny_run / "checkpoints").glob("*.zip"))[-1]
    players = []
    for seed in ("s0", "s1"):  # two seeds' runs: the same checkpoint file name in each
        (tmp_path / seed / "checkpoints").mkdir(parents=True)
        players.append(tmp_path / seed / "checkpoints" / last.name)
        players[-1].write_bytes(last.read_bytes())
    out = tmp_path / "t"
    args = ("tournament", *map(str, players), "--anchors", "stationary", "--episodes", "2", "--out", str(out))
    text = run_piste(*args, check=True).stdout
    a, b = f"s0/{last.stem}", f"s1/{last.stem}"
    assert "score of the row's player against the column's" in text, text
    rows = [line for line in text.splitlines() if line.endswith(("(1)", "(2)", "(3)"))]
    assert [r.split()[0] for r in rows] == [a, b, "stationary"], text
    assert f"(1) {a}  {players[0]}" in text and f"(2) {b}  {players[1]}" in text, text
    assert str(players[0]) not in "\n".join(rows), "the table shows labels, the full paths are in the legend"
    page = (out / "report.html").read_text()
    cross = page[page.index("Cross table") :]
    assert f"(1) {a}" in cross and f"(2) {b}" in cross and str(players[1]) in cross, cross
    ratings = page[page.index('id="ratings"') : page.index("Cross table")]
    assert a in ratings and b in ratings and str(players[0]) not in ratings, ratings


def test_short_labels_tell_players_apart_with_as_few_folders_as_it_takes() -> None:
    from piste.evaluation.tournament import short_labels

    assert short_labels(["runs/a/checkpoints/x.zip", "runs/b/checkpoints/x.zip", "stationary"]) == [
        "a/x",
        "b/x",
        "stationary",
    ]
    assert short_labels(["g1/cell_000/x.zip", "g2/cell_000/x.zip", "y.zip"]) == [
        "g1/cell_000/x",
        "g2/cell_000/x",
        "y",
    ]
    assert short_labels(["lunge", "lunge"]) == ["lunge (1)", "lunge (2)"]


def test_outcomes_come_from_the_verdict() -> None:
    from piste.training.metrics import classify

    # The engine puts the outcome, from that fencer's view, in the info; metrics only renames the
    # fencer's own foul for its column and never reads the cause.
    assert classify({"outcome": "win", "cause": "anything"}, "left") == "win"
    assert classify({"outcome": "lose", "cause": "touch"}, "right") == "lose"
    assert classify({"outcome": "foul_by_self", "cause": "timeout"}, "left") == "foul_by_learner"
    assert classify({"outcome": "foul_by_opponent", "cause": "x"}, "right") == "foul_by_opponent"
    assert classify({"outcome": "foul_by_both"}, "left") == "foul_by_both"
    assert classify({"outcome": "draw", "cause": "foul"}, "left") == "draw"
    assert classify({"outcome": "physics_fault"}, "left") == "physics_fault"
    assert classify({"winner": None, "cause": None}, "left") == "timeout"


def test_elo_orders_players_by_score() -> None:
    from piste.evaluation.tournament import elo

    r = elo([[None, 0.9, 1.0], [0.1, None, 0.7], [0.0, 0.3, None]], [[0, 10, 10], [10, 0, 10], [10, 10, 0]])
    assert r[0] > r[1] > r[2] and abs(sum(r) / 3 - 1000) < 1e-9


def test_the_shm_backend_gives_the_same_bits_as_in_process(tiny: Path, tiny_run: Path) -> None:
    # The same scenario with the engine in its own process, reached through shared memory.
    shm = tiny.parent / "tiny_shm.toml"
    shm.write_text(TINY.replace("[env]\n", '[env]\nbackend = "shm"\n', 1))
    assert 'backend = "shm"' in shm.read_text()
    out = tiny.parent / "run_shm"
    run_piste("run", str(shm), "--out", str(out), "--no-progress", check=True)
    a, b = digests(out), digests(tiny_run)
    assert a["metrics.csv"] == b["metrics.csv"]
    assert a == b


GRID = """
[scenario]
name = "grid"
seed = 2
[env]
n_envs = 2
params = { time_limit = 60, extra_steps = 5 }
[learner]
policy_net = [8]
value_net = [8]
hyperparameters = { n_steps = 32, batch_size = 32, n_epochs = 1 }
[report]
replays_per_stage = 0
clips_per_stage = 0
[[stage]]
name = "only"
steps = 64
opponent = "stationary"
[[evaluation]]
episodes = 2
[grid]
"env.random_init" = [0.0, 0.05]
"""


def test_a_grid_resumed_before_its_later_cells_began_starts_them(tmp_path: Path) -> None:
    sc = tmp_path / "grid.toml"
    sc.write_text(GRID)
    out = tmp_path / "run"
    first = run_piste("run", str(sc), "--cell", "0", "--out", str(out), "--no-progress")
    assert first.returncode == 0, first.stderr[-3000:]
    assert (out / "cell_000" / "run.json").is_file() and not (out / "cell_001").exists()
    resumed = run_piste("run", str(sc), "--out", str(out), "--resume", "--no-progress")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert (out / "cell_001" / "evaluation" / "evaluation_0.json").is_file()
    # One cell, or a grid none of whose cells began, still needs a run to continue.
    for extra in (["--cell", "1"], []):
        alone = run_piste("run", str(sc), *extra, "--out", str(tmp_path / "none"), "--resume", "--no-progress")
        assert alone.returncode != 0 and "nothing to resume" in alone.stderr, alone.stderr


def test_a_grid_cell_whose_rule_file_is_a_grid_value_resumes(tmp_path: Path) -> None:
    # The cell's override names the file as the scenario spells it (relative to the scenario file).
    from piste.shipped import sport_path

    for name in ("a.rules", "b.rules"):
        (tmp_path / name).write_text(sport_path("foil").read_text())
    sc = tmp_path / "grid.toml"
    sc.write_text(GRID.replace('"env.random_init" = [0.0, 0.05]', '"env.rules" = ["a.rules", "b.rules"]'))
    out = tmp_path / "run"
    first = run_piste("run", str(sc), "--cell", "1", "--out", str(out), "--no-progress")
    assert first.returncode == 0, first.stderr[-3000:]
    resumed = run_piste("run", str(sc), "--cell", "1", "--out", str(out), "--resume", "--no-progress")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    # A different file as the grid value is still refused.
    edited = sport_path("foil").read_text().replace("param win_reward     = 10", "param win_reward     = 11")
    (tmp_path / "b.rules").write_text(edited)
    refused = run_piste("run", str(sc), "--cell", "1", "--out", str(out), "--resume", "--no-progress")
    assert refused.returncode != 0 and "--resume refused" in refused.stderr, refused.stderr[-3000:]


def test_a_grid_report_shows_its_cross_evaluations(tmp_path: Path) -> None:
    sc = tmp_path / "grid.toml"
    sc.write_text(GRID + '\n[[cross_evaluation]]\nname = "cross_0"\na = 0\nb = 1\nepisodes = 2\n')
    out = tmp_path / "run"
    proc = run_piste("run", str(sc), "--out", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.loads((out / "cross_0.json").read_text())
    assert not _absolute_paths(r) and "commit" in r  # a grid folder is portable too
    page = (out / "report.html").read_text()
    assert "Cross evaluation cross_0" in page, page
    cross = page[page.index("Cross evaluation cross_0") :]
    assert "The final checkpoint of cell 0 (A) against that of cell 1 (B), 2 episodes" in cross, cross
    assert "cell 0 against cell 1" in cross and f"<b>{r['score']:.4f}</b>" in cross, cross


def test_steps_scale_keeps_ten_episodes_in_the_metrics_window(tmp_path: Path) -> None:
    from piste.training.scenario import load

    assert load(ROOT / "scenarios" / "quickstart.toml", steps_scale=0.005).data["metrics"]["window"] == 10
    assert load(ROOT / "scenarios" / "quickstart.toml", steps_scale=0.5).data["metrics"]["window"] == 50
    small = tmp_path / "small.toml"
    small.write_text(GRID + "[metrics]\nwindow = 4\n")
    assert load(small, steps_scale=0.01).data["metrics"]["window"] == 4  # a window already small stays


def test_a_scaled_run_says_what_it_changed_at_its_start_and_in_help(tmp_path: Path) -> None:
    sc = tmp_path / "grid.toml"
    sc.write_text(GRID)
    proc = run_piste(
        "run", str(sc), "--cell", "0", "--steps-scale", "0.5", "--out", str(tmp_path / "r"), "--no-progress"
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stderr.splitlines()
    assert lines[0].startswith("--steps-scale 0.5: a shortened run"), proc.stderr
    assert "  metrics.window: 100 -> 50" in lines, proc.stderr
    assert "  learner.hyperparameters.n_steps: 32 -> 16" in lines, proc.stderr
    # The stage of 64 steps is shorter than the floor, so it keeps its own count, and says so.
    assert not any(x.startswith("  stage[0].steps") for x in lines), proc.stderr
    assert "stage[0] (only) keeps 64 steps: the metrics window's 10 episodes" in proc.stderr, proc.stderr
    alone = run_piste(
        "run",
        str(sc),
        "--cell",
        "0",
        "--steps-scale",
        "0.5",
        "--no-floor",
        "--out",
        str(tmp_path / "a"),
        "--no-progress",
    )
    assert "  stage[0].steps: 64 -> 32" in alone.stderr.splitlines() and "episodes end in it" not in alone.stderr
    unscaled = run_piste("run", str(sc), "--cell", "0", "--out", str(tmp_path / "u"), "--no-progress")
    assert "--steps-scale" not in unscaled.stderr, unscaled.stderr
    help_text = " ".join(run_piste("run", "--help", check=True).stdout.split())
    assert "metrics.window kept at 10 episodes or more" in help_text, help_text
    assert "the run starts by listing what it changed" in help_text, help_text
    assert "each stage keeps enough steps for the metrics window's episodes (10 at most) to end" in help_text, help_text
    assert "--no-floor with --steps-scale, no stage floor" in help_text, help_text


def test_a_rollout_longer_than_the_metrics_period_writes_one_row_not_copies(tmp_path: Path) -> None:
    # Rows are due at rollout ends: a rollout of 16,384 steps with `every = 2500` passes six multiples
    # at once, and the window is the same for all of them, so one row is written and the next is due at
    # the first multiple after it.
    from piste.files import read_rows
    from piste.training.metrics import Window
    from piste.training.progress import MetricRows
    from piste.training.run_state import RunState

    w = Window(10)
    rows = MetricRows(tmp_path, w, 2500)
    state = RunState.start(w.state(), 2500)
    for step in (16_384, 32_768, 34_000, 35_500):
        rows.due(state, step, "s", step)
    rows.flush()
    assert [int(r["step"]) for r in read_rows(tmp_path / "metrics.csv")] == [16_384, 32_768, 35_500]
    assert state.next_row == 37_500
    assert [int(r["step"]) for r in read_rows(tmp_path / "times.csv")] == [16_384, 32_768, 35_500]


def test_the_differences_of_two_configurations_name_each_key_path_and_both_values() -> None:
    from piste.training.resume import differences

    now = {"env": {"params": {"win_reward": 2.0}, "n_envs": 8}, "stage": [{"steps": 5}], "extra": 1}
    then = {"env": {"params": {"win_reward": 10.0}, "n_envs": 8}, "stage": [{"steps": 5}], "gone": True}
    assert differences(now, then) == [
        "env.params.win_reward is 2.0 now, 10.0 in the run",
        "extra is 1 now and absent in the run",
        "gone is absent now and true in the run",
    ]
    assert differences(now, then, ignored={("extra",), ("gone",)}, labels=("in A", "in B")) == [
        "env.params.win_reward is 2.0 in A, 10.0 in B"
    ]
    assert differences(then, then) == []


def _absolute_paths(value, where: str = "") -> list[str]:
    """Every string in a JSON value that is an absolute path, with where it is."""
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in _absolute_paths(v, f"{where}.{k}")]
    if isinstance(value, list):
        return [p for i, v in enumerate(value) for p in _absolute_paths(v, f"{where}[{i}]")]
    return [f"{where}: {value}"] if isinstance(value, str) and os.path.isabs(value) else []


def test_a_run_folder_names_no_path_of_the_machine_that_ran_it(tiny: Path, tiny_run: Path, tmp_path: Path) -> None:
    """run.json and scenario.toml keep a shipped sport by name and every other file relative to the run
    folder, so a folder moved (or committed) elsewhere is read, reported and resumed there."""
    import shutil

    run = json.loads((tiny_run / "run.json").read_text())
    assert not _absolute_paths(run), _absolute_paths(run)
    assert run["scenario"]["env"]["rules"] == "foil" and len(run["scenario"]["env"]["rules_sha256"]) == 64
    assert (tiny_run / run["scenario"]["run"]["source"]).resolve() == tiny.resolve()
    assert str(tiny.parent) not in (tiny_run / "scenario.toml").read_text()
    # The final evaluations too, each with the commit that played it.
    evaluations = sorted((tiny_run / "evaluation").glob("*.json"))
    assert evaluations
    for f in evaluations:
        ev = json.loads(f.read_text())
        assert not _absolute_paths(ev) and ev["rules"] == "foil" and "commit" in ev, f
    moved = tmp_path / "elsewhere" / "run"
    shutil.copytree(tiny_run, moved)
    res = run_piste("run", str(tiny), "--out", str(moved), "--resume", "--no-progress")
    assert res.returncode == 0, res.stdout + res.stderr
    assert run_piste("report", str(moved)).returncode == 0


def test_portable_paths_read_back_where_the_files_are(tmp_path: Path) -> None:
    from piste.shipped import sport_path
    from piste.training.run_setup import located, portable

    out = tmp_path / "runs" / "a"
    model = tmp_path / "models" / "m.zip"
    data = {
        "env": {"rules": str(sport_path("epee")), "n_envs": 2},
        "stage": [{"opponent": str(model), "eval_against": ["stationary", str(model), "stage:x"]}],
        "scenario": {"description": "see /abs/notes.toml"},
    }
    kept = portable(data, out)
    assert kept["env"]["rules"] == "epee"
    assert kept["stage"][0]["opponent"] == "../../models/m.zip"
    assert kept["stage"][0]["eval_against"] == ["stationary", "../../models/m.zip", "stage:x"]
    assert kept["scenario"]["description"] == "see /abs/notes.toml"
    assert located(kept, out) == data


def test_every_bad_parameter_override_is_listed_at_once(tmp_path: Path) -> None:
    """A misspelt parameter does not hide a non-whole `time_limit` in the same table until it is fixed."""
    from piste.training.scenario import ScenarioError, load

    bad = tmp_path / "s.toml"
    bad.write_text(
        "[env]\nparams = { w_enrgy = 1.0, time_limit = 3.5 }\n\n"
        '[[stage]]\nname = "a"\nsteps = 10\nopponent = "random"\n'
    )
    with pytest.raises(ScenarioError) as e:
        load(bad)
    text = str(e.value)
    assert "env.params.w_enrgy: unknown parameter `w_enrgy`; did you mean `w_energy`?" in text, text
    assert "env.params.time_limit: parameter `time_limit` counts steps, so it must be a whole number" in text, text


FLOORED = """
[scenario]
name = "floored"
seed = 3
[env]
n_envs = 2
params = { time_limit = 40, extra_steps = 5 }
[learner]
policy_net = [8]
value_net = [8]
hyperparameters = { n_steps = 200, batch_size = 32, n_epochs = 1 }
[metrics]
every = 2_000
[report]
replays_per_stage = 0
clips_per_stage = 0
[[stage]]
name = "first"
steps = 4_000
opponent = "stationary"
checkpoint_every = 2_000
[[stage]]
name = "second"
steps = 2_000
opponent = { kind = "self", refresh_every = 1_000 }
[[evaluation]]
episodes = 2
"""


def _episodes_per_stage(folder: Path) -> dict[str, int]:
    """Episodes that ended in each stage, from metrics.csv's running total."""
    import csv

    last: dict[str, int] = {}
    for row in csv.DictReader((folder / "metrics.csv").open()):
        last[row["stage"]] = int(row["episodes"])
    ends = list(last.values())
    return {s: n - (ends[i - 1] if i else 0) for i, (s, n) in enumerate(last.items())}


def test_a_scaled_stage_keeps_the_steps_for_a_window_of_episodes_to_end(tmp_path: Path) -> None:
    """At --steps-scale 0.01 the first stage of 4,000 steps would keep 40 (20 per env) in 2 segments
    (every segment starts each env on a new episode): no episode of 45 steps would end, and the curves
    and report would be empty. The floor keeps each period to a whole episode in every env (2 x 45,
    92 in rollouts of 4) and each stage to the steps in which 10 episodes end (5 segments of 92)."""
    from piste.training.scenario import load
    from piste.training.scenario.reader import scaled_summary

    p = tmp_path / "floored.toml"
    p.write_text(FLOORED)
    sc = load(p, steps_scale=0.01)
    assert [s["steps"] for s in sc.stages] == [460, 460]
    assert sc.stages[0]["checkpoint_every"] == 92 and sc.stages[1]["opponent"]["refresh_every"] == 92
    assert [(fl.index, fl.window, fl.episode_steps, fl.segments) for fl in sc.floors] == [
        (0, 10, 45, 5),
        (1, 10, 45, 5),
    ]
    summary = scaled_summary(sc)
    assert summary is not None and "  stage[0].steps: 4,000 -> 460" in summary.splitlines(), summary
    assert (
        "stage[0] (first) keeps 460 steps: the metrics window's 10 episodes end in it even if each lasts 45" in summary
    )
    # At 0.1 (rollouts of 40 steps), 5 episodes in each of 2 envs, in whole rollouts: 600 steps.
    assert [s["steps"] for s in load(p, steps_scale=0.1).stages] == [600, 600]
    # --no-floor scales alone; nothing changes unscaled, nor where the scaled counts are enough.
    alone = load(p, steps_scale=0.01, steps_floor=False)
    assert [s["steps"] for s in alone.stages] == [40, 20] and alone.floors == []
    assert "episodes end in it" not in (scaled_summary(alone) or "")
    assert load(p).scaled == [] and load(p).floors == []
    half = load(p, steps_scale=0.5)
    assert [s["steps"] for s in half.stages] == [2_000, 1_000] and half.floors == []
    # max_episode_steps, shorter than the time limit, is the longest an episode lasts.
    short = tmp_path / "short.toml"
    short.write_text(FLOORED.replace("n_envs = 2\n", "n_envs = 2\nmax_episode_steps = 10\n"))
    assert [fl.episode_steps for fl in load(short, steps_scale=0.01).floors] == [10, 10]

    floored, unfloored = tmp_path / "floored_run", tmp_path / "alone_run"
    proc = run_piste("run", str(p), "--steps-scale", "0.01", "--out", str(floored), "--no-progress")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "stage[0] (first) keeps 460 steps" in proc.stderr, proc.stderr
    assert all(n >= 10 for n in _episodes_per_stage(floored).values()), _episodes_per_stage(floored)
    # The negative control: without the floor, no episode ends in either stage.
    proc = run_piste("run", str(p), "--steps-scale", "0.01", "--no-floor", "--out", str(unfloored), "--no-progress")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "episodes end in it" not in proc.stderr, proc.stderr
    assert set(_episodes_per_stage(unfloored).values()) == {0}, _episodes_per_stage(unfloored)
