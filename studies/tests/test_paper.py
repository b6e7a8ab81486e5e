"""`piste results` end to end at a tiny scale: shortened copies of every paper scenario are run, and
the results command turns their folders into docs/results/ and results.md; a missing or unfinished
run gives an explicit "not run" line, never a verdict. The verdict rules themselves are checked on
made-up curves, with negative controls."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from piste.files import sha256_file
from studies.tests import ROOT, run_piste

# A shortened copy of each paper scenario: the same file with every stage 256 steps long (two
# rollouts of 8 envs x 16 steps), one checkpoint and one evaluation per stage, a few evaluation
# episodes, small networks, no clips rendered during the runs (the results' own clip step is tested).
SHORT = {  # scenario -> (run folder, cell or None for every cell)
    "two_step.toml": ("two_step_s0", None),
    "paper/step1_vs_step2.toml": ("step1_vs_step2", None),
    "paper/algorithms.toml": ("algorithms_c0", 0),
    "paper/auxiliary_rewards.toml": ("auxiliary_rewards", None),
    "paper/match_rewards.toml": ("match_rewards", 0),
    "paper/random_init.toml": ("random_init", 0),
}
STAGE_STEPS = 256


def _shorten(src: Path) -> str:
    from piste.training.scenario import dumps

    raw = tomllib.loads(src.read_text())
    for st in raw["stage"]:
        st["steps"] = st["checkpoint_every"] = STAGE_STEPS
        if "eval_every" in st:
            st["eval_every"], st["eval_episodes"] = STAGE_STEPS, 2
        if isinstance(st["opponent"], dict) and st["opponent"].get("kind") == "self":
            st["opponent"]["refresh_every"] = STAGE_STEPS // 2
    for ev in raw.get("evaluation", []) + raw.get("cross_evaluation", []):
        ev["episodes"] = 4
    # Only algorithms.toml's cell 0 (PPO, seed 0) runs here; the hyperparameters below are PPO's.
    if "learner.algorithm" in raw.get("grid", {}):
        raw["grid"] = {"learner.algorithm": ["PPO"], "scenario.seed": [0, 1]}  # two cells: OUT/cell_000/
    raw["learner"]["hyperparameters"] = {
        **raw["learner"].get("hyperparameters", {}),
        "n_steps": 16,
        "batch_size": 64,
        "n_epochs": 2,
    }
    raw["learner"].update(policy_net=[16], value_net=[16])
    # Short matches, so that episodes end within the few steps of training (the grids set env.params).
    short = {"time_limit": 20, "extra_steps": 4}
    raw["env"]["params"] = {**raw["env"].get("params", {}), **short}
    if "env.params" in raw.get("grid", {}):
        raw["grid"]["env.params"] = [{**p, **short} for p in raw["grid"]["env.params"]]
    raw["metrics"] = {"every": 64, "window": 10}
    raw["report"] = {"clips_per_stage": 0, "replays_per_stage": 2}
    return dumps(raw)


MANIFEST = """
[[run]]
name = "two_step_s0"
folder = "two_step_s0"
claim = "table3"
evaluation = "step1_vs_step2"

[[run]]
name = "step1_vs_step2_s0"
folder = "step1_vs_step2"
claim = "table3"
evaluation = "table3_step1_vs_step2"

[[run]]
name = "algorithms_ppo_s0"
folder = "algorithms_c0/cell_000"
claim = "fig4"

[[run]]
name = "algorithms_sac_s0"
folder = "algorithms_c3/cell_003"
claim = "fig4"
{aux}
[[evaluation]]
name = "table2_s0"
file = "{table2}"
claim = "table2"

[[run]]
name = "match_reward_2_s0"
folder = "match_rewards/cell_000"
claim = "fig6"

[[run]]
name = "init_fixed_s0"
folder = "random_init/cell_000"
claim = "fig7"
"""
AUX = "".join(f'\n[[run]]\nname = "aux_{k}"\nfolder = "{{auxdir}}/cell_{k:03d}"\nclaim = "fig5"\n' for k in range(3))
TABLE2 = "table2_without_against_with_opponent_penalty.json"
CLAIMS = ("Fig. 4", "Fig. 5", "Fig. 6", "Fig. 7", "Table 2", "Table 3")
VERDICT = re.compile(r"^Verdict: (reproduced|partly reproduced|not reproduced)$")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny runs, in two interpreters (two cores), each importing torch once for its share."""
    root = tmp_path_factory.mktemp("paper_runs")
    jobs: list[list[list[str]]] = [[], []]
    for k, (rel, (folder, cell)) in enumerate(SHORT.items()):
        copy = root / "scenarios" / rel
        copy.parent.mkdir(parents=True, exist_ok=True)
        copy.write_text(_shorten(ROOT / "scenarios" / rel))
        jobs[k % 2].append(
            [
                "run",
                str(copy),
                "--out",
                str(root / folder),
                "--no-progress",
                *(["--cell", str(cell)] if cell is not None else []),
            ]
        )
    # run.json records sys.argv, so each run sets it as the command line would.
    code = (
        "import json, sys\nfrom piste.cli import main\ncodes = []\nfor a in json.loads(sys.argv[1]):\n"
        "    sys.argv = ['piste', *a]\n    codes.append(main(a))\nsys.exit(max(codes))"
    )
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code, json.dumps(j)],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for j in jobs
    ]
    for p, j in zip(procs, jobs):
        out, err = p.communicate(timeout=900)
        assert p.returncode == 0, f"{j}:\n{out}\n{err[-4000:]}"
    return root


def _manifest(path: Path, auxdir: str = "auxiliary_rewards") -> Path:
    path.write_text(MANIFEST.format(aux=AUX.format(auxdir=auxdir), table2=f"{auxdir}/{TABLE2}"))
    return path


def _sections(md: str) -> dict[str, str]:
    parts = re.split(r"^## ", md, flags=re.M)
    return {t: p for t in CLAIMS for p in parts if p.startswith(t)}


@pytest.fixture(scope="module")
def built(runs: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str, str]:
    docs = tmp_path_factory.mktemp("docs")
    proc = run_piste(
        "results",
        "--manifest",
        str(_manifest(docs.parent / "runs.toml")),
        "--runs",
        str(runs),
        "--docs",
        str(docs),
        "--clips",
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return docs, (docs / "results.md").read_text(), proc.stdout


def test_every_claim_gets_a_verdict_or_an_explicit_not_run_line(built: tuple[Path, str, str]) -> None:
    _, md, _ = built
    sections = _sections(md)
    assert set(sections) == set(CLAIMS)
    for title, text in sections.items():
        verdicts = [x for x in text.splitlines() if x.startswith("Verdict:")]
        not_run = [x for x in text.splitlines() if x.startswith("Not run:")]
        assert len(verdicts) + len(not_run) >= 1, title
        assert all(VERDICT.match(v) for v in verdicts), (title, verdicts)
        assert len(verdicts) <= 1, title
    # Fig. 7 had only its fixed-start cell run: every check needs the random start, so no verdict.
    assert (
        "Verdict:" not in sections["Fig. 7"] and "Not run: no complete run of random U(-0.1, 0.1)" in sections["Fig. 7"]
    )
    # Fig. 4 had PPO, shortened, but not SAC (its folder does not exist): PPO's final win is not judged
    # on a shortened run, PPO's "most stable" has no rival, SAC's checks are not run: no verdict.
    assert "Verdict:" not in sections["Fig. 4"] and "| not judged |" in sections["Fig. 4"]
    assert "| not run |" in sections["Fig. 4"]
    assert "Not run: no complete run of SAC, A2C, TD3, DAC; no verdict." in sections["Fig. 4"]
    # Every table claim whose runs finished is judged, with both of Table 3's rows.
    assert VERDICT.match(next(x for x in sections["Table 3"].splitlines() if x.startswith("Verdict")))
    assert "| Include foul in lose | piste (" in sections["Table 3"]
    assert "| w/o opponent penalty | piste (" in sections["Table 2"]


def test_each_run_folder_keeps_the_small_artefacts_and_hashes_the_rest(
    built: tuple[Path, str, str], runs: Path
) -> None:
    docs, md, _ = built
    for name, folder in (("two_step_s0", runs / "two_step_s0"), ("aux_1", runs / "auxiliary_rewards" / "cell_001")):
        d = docs / "results" / name
        for f in ("metrics.csv", "times.csv", "scenario.toml", "run.json", "manifest.json", "artefacts.json"):
            assert (d / f).is_file(), f
        assert (d / "metrics.csv").read_bytes() == (folder / "metrics.csv").read_bytes()
        evals = sorted((d / "evaluation").glob("*.json"))
        assert evals and all(json.loads(e.read_text())["episodes"] >= 1 for e in evals)
        listing = json.loads((d / "artefacts.json").read_text())
        files = {x["file"]: x for x in listing["files"]}
        zips = [f for f in files if f.startswith("checkpoints/") and f.endswith(".zip")]
        # A shortened run is not full scale: its checkpoints are hashed, none copied; replays never are.
        assert zips and all(files[z]["copied"] is None and len(files[z]["sha256"]) == 64 for z in zips)
        assert not (d / "checkpoints").exists() and not (d / "replays").exists()
        assert any(f.startswith("replays/") and files[f]["copied"] is None for f in files)
        # results.md names the command, the commit, the scenario's and the final checkpoint's sha256.
        run = json.loads((folder / "run.json").read_text())
        final = json.loads((folder / "checkpoints" / "manifest.json").read_text())["checkpoints"][-1]
        assert run["commit"] and re.fullmatch(r"[0-9a-f]{40}(-dirty)?", run["commit"])
        assert run["commit"] in md and run["scenario"]["run"]["source_sha256"] in md and final["sha256"] in md
        # ... with the run's paths relative to the runs root, here and in the copies: no machine path.
        # (run.json keeps the scenario relative to the run folder; the page shows it under the runs root.)
        assert not os.path.isabs(run["argv"][1]) and "`piste run runs/scenarios/" in md
        for copy in ("run.json", "scenario.toml", *(f"evaluation/{e.name}" for e in evals)):
            assert str(runs) not in (d / copy).read_text(), copy
            # Its own sha256 where rewriting changed it; the run folder's where the copy is the file.
            entry = files[copy.replace("manifest.json", "checkpoints/manifest.json")]
            assert sha256_file(d / copy) == entry.get("copy_sha256", entry["sha256"]), copy
        assert listing["folder"].startswith("runs/")
    # A figure's runs table says of a shortened run that it is one, beside the steps it had.
    assert re.search(r"^\| `aux_1` \| [^|]+ \| complete, shortened \| 512 of 512 \|", md, re.M)


def test_the_figures_are_pngs_in_the_paper_layout(built: tuple[Path, str, str]) -> None:
    docs, md, _ = built
    for key in ("fig4", "fig5", "fig6", "fig7"):
        png = docs / "results" / f"{key}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"](results/{key}.png)" in md


def test_the_clip_step_writes_gifs_or_says_in_one_line_why_not(built: tuple[Path, str, str]) -> None:
    docs, _, out = built
    lines = [x for x in out.splitlines() if x.startswith("two_step_s0: ") and ("clip" in x)]
    assert lines
    for x in lines:
        assert re.match(r"two_step_s0: (wrote .*\.gif: |no clip of |clips skipped: )", x), x
        if " wrote " in x:
            gif = Path(x.split("wrote ", 1)[1].split(":", 1)[0])
            assert gif.read_bytes()[:6] == b"GIF89a"


def test_an_unfinished_or_missing_run_gives_not_run_never_a_verdict(runs: Path, tmp_path: Path) -> None:
    # Negative control: the same runs, but Table 2 and Fig. 5 point at a grid whose cells stopped
    # before their final evaluations, and Table 3's runs lack their final evaluation.
    broken = tmp_path / "runs"
    for name in ("two_step_s0", "step1_vs_step2", "auxiliary_rewards"):
        shutil.copytree(runs / name, broken / name)
    shutil.copytree(runs / "auxiliary_rewards", broken / "aux_cut")
    for cell in (broken / "aux_cut").glob("cell_*"):
        shutil.rmtree(cell / "evaluation")
        (cell / "evaluation").mkdir()
    (broken / "aux_cut" / TABLE2).unlink()
    for name in ("two_step_s0", "step1_vs_step2"):
        for f in (broken / name / "evaluation").glob("*.json"):
            f.unlink()
    docs = tmp_path / "docs"
    proc = run_piste(
        "results",
        "--manifest",
        str(_manifest(tmp_path / "runs.toml", "aux_cut")),
        "--runs",
        str(broken),
        "--docs",
        str(docs),
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    sections = _sections((docs / "results.md").read_text())
    for title in ("Fig. 4", "Fig. 5", "Fig. 6", "Fig. 7", "Table 2", "Table 3"):
        assert "Verdict:" not in sections[title], title
        assert re.search(r"^Not run: ", sections[title], re.M), title
    assert "incomplete: training done, final evaluations missing" in sections["Fig. 5"]
    assert "does not exist" in sections["Table 2"] and "incomplete" in sections["Table 3"]


def test_a_bad_manifest_is_one_error_naming_every_problem(tmp_path: Path) -> None:
    m = tmp_path / "runs.toml"
    m.write_text(
        '[[run]]\nname = "a/b"\nfolder = "x"\nclaim = "fig9"\n\n[[run]]\nname = "t"\nfolder = "y"\n'
        'claim = "table3"\ncolour = 1\n'
    )
    proc = run_piste("results", "--manifest", str(m), "--runs", str(tmp_path), "--docs", str(tmp_path / "docs"))
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    for bit in ("runs.toml", "'a/b'", "'fig9'", "unknown key 'colour'", "needs evaluation"):
        assert bit in proc.stderr, bit
    assert not (tmp_path / "docs").exists()


def test_a_characteristic_match_becomes_a_gif(tmp_path: Path) -> None:
    # The Table 3 evaluation's replays, stood in for by the stationary fencer (A) against the lunge
    # (B): A loses, which is the "Step-2 attack" kind; no self-play stage, so no double.
    run = tmp_path / "run"
    run_piste(
        "eval",
        "stationary",
        "lunge",
        "--episodes",
        "2",
        "--record",
        str(run / "replays" / "final" / "t3"),
        "--record-count",
        "1",
        check=True,
    )
    code = (
        "import sys\nfrom pathlib import Path\nfrom studies.paper.gifs import render_characteristic_clips\n"
        "print('\\n'.join(render_characteristic_clips(Path(sys.argv[1]), Path(sys.argv[2]), 't3')))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(run), str(tmp_path / "dest")],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    from piste.extras import missing

    if missing("video") is not None:  # without the extra: one line says so, nothing is written
        assert len(lines) == 1 and lines[0].startswith("clips skipped: ") and not (tmp_path / "dest").exists()
        return
    assert lines[0].startswith("wrote ") and "a Step-2 attack" in lines[0], lines
    assert (tmp_path / "dest" / "clips" / "step2_attack.gif").read_bytes()[:6] == b"GIF89a"
    assert lines[1].startswith("no clip of a Step-1 retreat") and lines[2].startswith("no clip of a self-play double")
    assert sorted(p.name for p in (tmp_path / "dest" / "clips").iterdir()) == ["step2_attack.gif"]


def test_the_notes_beside_the_manifest_explain_their_claim_only(runs: Path, tmp_path: Path) -> None:
    manifest = _manifest(tmp_path / "runs.toml")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "fig4.md").write_text("Both copies lunge at once: a double touch.\n")
    docs = tmp_path / "docs"
    args = ("results", "--manifest", str(manifest), "--runs", str(runs), "--docs", str(docs))
    proc = run_piste(*args)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    sections = _sections((docs / "results.md").read_text())
    assert "Both copies lunge at once" in sections["Fig. 4"] and "notes/fig4.md" in sections["Fig. 4"]
    assert all("Both copies lunge" not in text for title, text in sections.items() if title != "Fig. 4")
    # A notes file that is not text is one clear error naming it, and results.md is left as it was.
    before = (docs / "results.md").read_bytes()
    (tmp_path / "notes" / "table3.md").write_bytes(b"\xff\xfe not utf-8")
    proc = run_piste(*args)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr and "table3.md" in proc.stderr
    assert (docs / "results.md").read_bytes() == before


def test_a_run_stands_for_another_files_cell_only_when_their_training_is_the_same(runs: Path, tmp_path: Path) -> None:
    # The premise, measured: random_init's cell 0 and auxiliary_rewards' cell 2 are the default
    # setting at seed 0 in two files, and their runs wrote the same checkpoints, byte for byte.
    a, b = runs / "auxiliary_rewards" / "cell_002" / "checkpoints", runs / "random_init" / "cell_000" / "checkpoints"
    zips = sorted(p.name for p in a.glob("*.zip"))
    assert zips and zips == sorted(p.name for p in b.glob("*.zip"))
    assert all((a / z).read_bytes() == (b / z).read_bytes() for z in zips)
    scen = runs / "scenarios" / "paper"
    manifest = tmp_path / "runs.toml"
    manifest.write_text(
        AUX.format(auxdir="auxiliary_rewards")
        + f'\n[[run]]\nname = "init_fixed_s0"\nfolder = "auxiliary_rewards/cell_002"\nclaim = "fig7"\n'
        f'stands_for = "{scen / "random_init.toml"}"\ncell = 0\n'
        # A negative control: cell 0 of match_rewards pays +-2, not the default +-10.
        f'\n[[run]]\nname = "match_reward_2_s0"\nfolder = "auxiliary_rewards/cell_002"\nclaim = "fig6"\n'
        f'stands_for = "{scen / "match_rewards.toml"}"\ncell = 0\n'
    )
    docs = tmp_path / "docs"
    proc = run_piste("results", "--manifest", str(manifest), "--runs", str(runs), "--docs", str(docs))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    md = (docs / "results.md").read_text()
    sections = _sections(md)
    assert f"`init_fixed_s0`: stands for `{scen / 'random_init.toml'} cell 0`" in sections["Fig. 7"]
    assert "| `init_fixed_s0` | fixed start | complete, shortened |" in sections["Fig. 7"]
    refused = next(x for x in sections["Fig. 6"].splitlines() if x.startswith("| `match_reward_2_s0`"))
    assert "cannot stand for" in refused and "win_reward" in refused and "lose_reward" in refused, refused
    # One run, one artefact folder, under the first name that uses it; its compute counted once.
    assert (docs / "results" / "aux_2").is_dir()
    assert not (docs / "results" / "init_fixed_s0").exists() and not (docs / "results" / "match_reward_2_s0").exists()
    assert "the run of aux_2" in proc.stdout
    assert re.search(r"^3 run folders found \(3 complete\)", md, re.M), re.findall(r"^.*run folders found.*$", md, re.M)


def test_a_manifest_stand_in_needs_both_its_scenario_and_its_cell(tmp_path: Path) -> None:
    from piste.errors import ConfigError
    from studies.paper.manifest import load_manifest

    bad = tmp_path / "runs.toml"
    bad.write_text(
        '[[run]]\nname = "a"\nfolder = "x"\nclaim = "fig6"\nstands_for = "paper/match_rewards"\n'
        '\n[[run]]\nname = "b"\nfolder = "y"\nclaim = "fig6"\nstands_for = "paper/match_rewards"\ncell = -1\n'
    )
    with pytest.raises(ConfigError) as e:
        load_manifest(bad, tmp_path)
    assert "[[run]] #1: stands_for and cell go together" in str(e.value)
    assert (
        "[[run]] #2: stands_for must be a shipped scenario's name (or a scenario file) and cell a whole number >= 0"
        in str(e.value)
    )
