"""The paper's study against damaged run folders and results manifests: a damaged file is described in the
run's status, never raised on, and a manifest's folder may not leave the runs root."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

# A run folder as `piste results` reads it: the smallest that is complete.
RUN_JSON = {
    "format": 1,
    "argv": ["run", "s.toml"],
    "commit": "abc",
    "scenario": {
        "scenario": {"name": "s", "seed": 0},
        "env": {"params": {}},
        "stage": [{"name": "one", "steps": 100}],
        "evaluation": [{"name": "final", "a": "learner", "b": "stationary"}],
        "run": {"steps_scale": 1.0, "overrides": {}},
    },
}
METRICS_HEAD = "step,stage,stage_step,episodes,win,lose,draw,foul_by_learner,foul_by_opponent,foul_by_both,timeout"
EVAL_JSON = {"episodes": 2, "counts": {}, "foul_as_loss": {}}
MANIFEST_JSON = {"checkpoints": [{"file": "00_one_100.zip", "kind": "stage_end", "stage": "one", "stage_index": 0}]}


def _run_folder(root: Path, damage: str) -> Path:
    import copy

    folder = root / "run"
    for d in ("checkpoints", "evaluation"):
        (folder / d).mkdir(parents=True)
    run = copy.deepcopy(RUN_JSON)
    manifest: object = copy.deepcopy(MANIFEST_JSON)
    ev: dict[str, object] = dict(EVAL_JSON)
    row = {"step": "100", "episodes": "3", "win": "0.5", "lose": "0.5", "elapsed_s": "12.5"}
    text = None
    if damage == "run.json = []":
        text = "[]"
    elif damage == "nested 100000 deep":
        text = "[" * 100_000 + "]" * 100_000
    elif damage == "stage = abc":
        run["scenario"]["stage"] = "abc"  # type: ignore[index]
    elif damage == "steps = lots":
        run["scenario"]["stage"][0]["steps"] = "lots"  # type: ignore[index]
    elif damage == "evaluation without name":
        del run["scenario"]["evaluation"][0]["name"]  # type: ignore[index]
    elif damage == "checkpoints = x":
        manifest = {"checkpoints": "x"}
    elif damage == "checkpoints = [1, 2, 3]":
        manifest = {"checkpoints": [1, 2, 3]}
    elif damage == "elapsed_s = abc":
        row["elapsed_s"] = "abc"
    elif damage == "win = inf":
        row["win"] = "inf"
    elif damage == "step 10**26":
        row["step"] = str(10**26)
    (folder / "run.json").write_text(text if text is not None else json.dumps(run))
    (folder / "checkpoints" / "manifest.json").write_text(json.dumps(manifest))
    (folder / "evaluation" / "final.json").write_text(json.dumps(ev))
    values = [row.get(k, "0") for k in METRICS_HEAD.split(",")]
    values[1] = "one"
    (folder / "metrics.csv").write_text(METRICS_HEAD + "\n" + ",".join(values) + "\n")
    (folder / "times.csv").write_text(f"step,elapsed_s\n100,{row['elapsed_s']}\n")
    return folder


DAMAGES = [
    "run.json = []",
    "nested 100000 deep",
    "stage = abc",
    "steps = lots",
    "evaluation without name",
    "checkpoints = x",
    "checkpoints = [1, 2, 3]",
    "win = inf",
    "step 10**26",
]


def _described(folder: Path) -> Any:
    """What `piste results` reads of a run folder, through every part of a run it shows."""
    from studies.paper.runs import read_run

    run = read_run("r", folder, "fig4")
    shown = [run.planned_steps, run.reached_steps, run.steps_scale, run.overrides, run.command, run.commit]
    shown += [run.wall_seconds(), run.final_checkpoints(), run.scenario_sha256, run.full_scale]
    if run.complete:
        shown.append(run.figures())
    return run


def test_the_damage_free_run_folder_is_complete(tmp_path: Path) -> None:
    run = _described(_run_folder(tmp_path, "none"))
    assert run.status == "complete" and run.wall_seconds() == 12.5 and run.reached_steps == 100


@pytest.mark.parametrize("damage", DAMAGES)
def test_a_damaged_run_folder_is_described_never_raised_on(damage: str, tmp_path: Path) -> None:
    run = _described(_run_folder(tmp_path, damage))
    assert run.status.startswith("unreadable: "), run.status
    assert "\n" not in run.status and len(run.status) < 400, run.status
    assert not run.data and not run.rows and not run.manifest


def test_damaged_wall_times_are_not_recorded_rather_than_raised_on(tmp_path: Path) -> None:
    run = _described(_run_folder(tmp_path, "elapsed_s = abc"))
    assert run.status == "complete" and run.wall_seconds() is None


@pytest.mark.parametrize("folder", ["../outside", "/abs/run", "a/../../b"])
def test_a_results_manifest_folder_may_not_leave_the_runs_root(folder: str, tmp_path: Path) -> None:
    from piste.errors import ConfigError
    from studies.paper.manifest import load_manifest

    m = tmp_path / "runs.toml"
    m.write_text(f'[[run]]\nname = "r"\nfolder = "{folder}"\nclaim = "fig4"\n')
    with pytest.raises(ConfigError, match=rf"folder '{folder}' leaves the runs root"):
        load_manifest(m, tmp_path / "runs")
    m.write_text('[[run]]\nname = "r"\nfolder = "a/cell_000"\nclaim = "fig4"\n')
    assert load_manifest(m, tmp_path / "runs")[0].path == tmp_path / "runs" / "a" / "cell_000"
