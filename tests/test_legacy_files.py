"""Files recorded by an earlier piste (tests/fixtures/legacy, made at commit 76a38a1) still verify,
render and resume: a change to the rule language or the shipped sports must not orphan a user's
replays and run folders."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from conftest import ROOT, run_piste

LEGACY = ROOT / "tests" / "fixtures" / "legacy"
MADE_IN = "/work/wt/rules"
REPLAYS = sorted(LEGACY.glob("rep_*/match_000000.replay"))


def test_the_fixtures_are_there() -> None:
    names = {p.parent.name for p in REPLAYS}
    assert names == {"rep_foil", "rep_epee", "rep_sabre", "rep_foil_bout", "rep_checkpoint", "rep_foil_cards"}, names


@pytest.mark.parametrize("replay", REPLAYS, ids=lambda p: p.parent.name)
def test_an_old_replay_still_verifies(replay: Path) -> None:
    proc = run_piste("replay", "verify", str(replay))
    assert proc.returncode == 0 and proc.stdout.startswith("identical"), proc.stdout + proc.stderr


def test_an_old_replay_still_renders(tmp_path: Path) -> None:
    out = tmp_path / "clip.gif"
    proc = run_piste(
        "replay",
        "render",
        str(LEGACY / "rep_sabre" / "match_000000.replay"),
        "--out",
        str(out),
        "--size",
        "64x48",
        "--max-steps",
        "20",
    )
    assert proc.returncode == 0 and out.stat().st_size > 0, proc.stdout + proc.stderr


def _legacy_run(tmp_path: Path) -> Path:
    run = tmp_path / "run_stopped"
    shutil.copytree(LEGACY / "run_stopped", run)
    # The folder names the checkout it was made in; a resume reads the rule file by that path, so point
    # it at this checkout (a run folder moved to another machine is a separate matter).
    for name in ("run.json", "scenario.toml"):
        f = run / name
        f.write_text(f.read_text().replace(MADE_IN, str(ROOT)))
    return run


def test_an_old_run_folder_is_refused_without_trust(tmp_path: Path) -> None:
    # Its state files are pickles: reading them would run whatever code they hold.
    run = _legacy_run(tmp_path)

    def files() -> dict[Path, bytes]:
        # The run lock's file is the one thing a refused resume leaves (empty, as after any run).
        return {p.relative_to(run): p.read_bytes() for p in run.rglob("*") if p.is_file() and p.name != ".lock"}

    before = files()
    proc = run_piste("run", str(LEGACY / "legacy.toml"), "--out", str(run), "--resume", "--no-progress")
    assert proc.returncode != 0
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "format 1" in lines[0] and "--trust-folder" in lines[0], proc.stderr
    assert files() == before


def test_an_old_run_folder_still_resumes_when_trusted(tmp_path: Path) -> None:
    run = _legacy_run(tmp_path)
    proc = run_piste(
        "run", str(LEGACY / "legacy.toml"), "--out", str(run), "--resume", "--trust-folder", "--no-progress"
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (run / "evaluations.csv").exists()
    assert sorted((run / "checkpoints").glob("02_pool_*.zip")), "the run did not reach its last stage"
    # Rewritten into the data-only format: no pickled state is left, and it resumes untrusted now.
    assert not list((run / "checkpoints").glob("*.state"))
    assert json.loads((run / "run.json").read_text())["format"] == 2
    again = run_piste("run", str(LEGACY / "legacy.toml"), "--out", str(run), "--resume", "--no-progress")
    assert again.returncode == 0, again.stdout + again.stderr
