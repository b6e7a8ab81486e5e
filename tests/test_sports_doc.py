"""docs/sports.md's worked example is a sport that works: its model file and rule file, taken from the
page's code blocks and written to a fresh folder, pass `piste rules check`, play a short `piste simulate`
and step through `gymnasium.make` as the page shows; and the diagnostic the page prints for a misnamed part
is the one `piste rules check` gives. So the page cannot drift from what piste does."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

DOC = ROOT / "docs" / "sports.md"
TEXT = DOC.read_text()
#: The page's files: fenced blocks whose info string names one (```xml file=pushers.xml).
FILE_BLOCK = re.compile(r"^```\w+ file=(\S+)\n(.*?)^```", re.S | re.M)


def blocks(language: str) -> list[str]:
    return [m.group(1) for m in re.finditer(rf"^```{language}\n(.*?)^```", TEXT, re.S | re.M)]


def write_files(folder: Path) -> dict[str, str]:
    files = {m.group(1): m.group(2) for m in FILE_BLOCK.finditer(TEXT)}
    assert set(files) == {"pushers.xml", "pushers.rules"}, sorted(files)
    for name, text in files.items():
        (folder / name).write_text(text)
    return files


def piste(folder: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """`piste ARGS` run in `folder`, as a reader of the page runs it there."""
    return subprocess.run(
        [sys.executable, "-m", "piste.cli", *args], capture_output=True, text=True, timeout=300, cwd=folder
    )


@pytest.fixture
def sport(tmp_path: Path) -> Path:
    write_files(tmp_path)
    return tmp_path


def test_the_page_s_commands_run_on_its_files(sport: Path) -> None:
    (block,) = blocks("sh")
    commands = [line.split() for line in block.splitlines() if line.strip()]
    assert [c[:2] for c in commands] == [["piste", "rules"], ["piste", "simulate"]], commands
    for words in commands:
        proc = piste(sport, *words[1:])
        assert proc.returncode == 0, f"{' '.join(words)}:\n{proc.stdout}\n{proc.stderr}"
        assert "error" not in proc.stderr and "warning" not in proc.stderr, proc.stderr
    check = piste(sport, "rules", "check", "pushers.rules")
    assert "model: pushers.xml (the model file pushers.xml" in check.stdout, check.stdout
    simulated = piste(sport, *commands[1][1:])
    assert "4 episodes of pushers.rules" in simulated.stdout, simulated.stdout


def test_the_page_s_python_steps_the_sport(sport: Path) -> None:
    (code,) = blocks("python")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=sport)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_observation_and_action_follow_from_the_model(sport: Path) -> None:
    """nq + nv + 3 values and one control per actuator, as the page derives them, read here by MuJoCo."""
    import gymnasium
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(sport / "pushers.xml"))
    left = [j for j in range(m.njnt) if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j).startswith("left/")]
    motors = [a for a in range(m.nu) if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a).startswith("left/")]
    nq = sum({0: 7, 1: 4}.get(int(m.jnt_type[j]), 1) for j in left)
    nv = sum({0: 6, 1: 3}.get(int(m.jnt_type[j]), 1) for j in left)
    env = gymnasium.make("piste/Match-v0", rules=str(sport / "pushers.rules"))
    try:
        assert env.observation_space.shape == (nq + nv + 3,)
        assert isinstance(env.action_space, gymnasium.spaces.Box)
        assert env.action_space.shape == (len(motors),)
        assert list(env.action_space.low) == [m.actuator_ctrlrange[a][0] for a in motors]
    finally:
        env.close()


def test_the_page_s_diagnostic_is_the_one_rules_check_gives(tmp_path: Path) -> None:
    files = write_files(tmp_path)
    misnamed = files["pushers.xml"].replace('<body name="right/arm"', '<body name="arm"')
    assert misnamed != files["pushers.xml"]
    (tmp_path / "pushers.xml").write_text(misnamed)
    proc = piste(tmp_path, "rules", "check", "pushers.rules")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    shown = next(b for b in blocks("text") if b.startswith("error: model file"))
    assert proc.stderr == shown, proc.stderr
