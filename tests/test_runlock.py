"""The run-folder lock: one process at a time writes a run folder; a second is refused naming the
holder's pid; the lock dies with its process (kill -9 included)."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT
from piste.training.runlock import LOCK_NAME, RunFolderLocked, RunLock, holder

SCENARIO = """
[scenario]
name = "locked"
seed = 3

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

[report]
clips_per_stage = 0
replays_per_stage = 0

[[stage]]
name = "warmup"
steps = 3072
opponent = "stationary"
checkpoint_every = 256

[[evaluation]]
a = "learner"
b = "stationary"
episodes = 2
"""


def test_a_second_lock_on_a_folder_is_refused_naming_the_holder(tmp_path: Path) -> None:
    with RunLock(tmp_path):
        assert holder(tmp_path)["pid"] == os.getpid()
        # flock is per open file: a second lock in the same process is refused as well.
        with pytest.raises(RunFolderLocked, match=f"in use by pid {os.getpid()} on host "):
            RunLock(tmp_path).acquire()
    # Released: the file is emptied (a finished folder holds the same bytes wherever it was written).
    assert (tmp_path / LOCK_NAME).read_bytes() == b""
    with RunLock(tmp_path):
        pass


def test_the_lock_dies_with_its_process(tmp_path: Path) -> None:
    code = (
        "import sys, time; from piste.training.runlock import RunLock; RunLock(sys.argv[1]).acquire(); "
        "print('held', flush=True); time.sleep(600)"
    )
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(RunFolderLocked, match=f"pid {proc.pid} "):
            RunLock(tmp_path).acquire()
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    with RunLock(tmp_path):  # no stale lock to clear by hand
        assert holder(tmp_path)["pid"] == os.getpid()


def _piste(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "piste.cli", *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _wait_for(pred, proc: subprocess.Popen[str], what: str, limit: float = 240) -> None:
    deadline = time.monotonic() + limit
    while not pred():
        assert proc.poll() is None, f"the run ended before {what}: {proc.communicate()}"
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def _checkpoints(out: Path) -> int:
    try:
        return len(json.loads((out / "checkpoints" / "manifest.json").read_text())["checkpoints"])
    except (OSError, ValueError, KeyError):
        return 0


def test_two_processes_on_one_run_folder_cannot_both_run(tmp_path: Path) -> None:
    sc = tmp_path / "s.toml"
    sc.write_text(SCENARIO)
    out = tmp_path / "run"
    first = _piste("run", str(sc), "--out", str(out), "--no-progress")
    try:
        _wait_for(lambda: (out / "run.json").exists(), first, "run.json was written")
        # A resume while the original run lives is refused, naming the original's pid.
        second = subprocess.run(
            [sys.executable, "-m", "piste.cli", "run", str(sc), "--out", str(out), "--resume", "--no-progress"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert second.returncode == 1, second.stdout + second.stderr
        assert f"in use by pid {first.pid} on host" in second.stderr
        assert "Traceback" not in second.stderr
        _wait_for(lambda: _checkpoints(out) >= 2, first, "two checkpoints were written")
    finally:
        os.kill(first.pid, signal.SIGKILL)
        first.wait()
    # Two resumes at once: one runs to the end, the other is refused naming the first's pid.
    a, b = (
        _piste("run", str(sc), "--out", str(out), "--resume", "--no-progress"),
        _piste("run", str(sc), "--out", str(out), "--resume", "--no-progress"),
    )
    (_, ae), (_, be) = a.communicate(timeout=300), b.communicate(timeout=300)
    codes = sorted([a.returncode, b.returncode])
    assert codes == [0, 1], (ae, be)
    winner, loser_err = (a, be) if a.returncode == 0 else (b, ae)
    assert f"in use by pid {winner.pid} on host" in loser_err
    # The folder is one run's: one metrics row per 128 steps, checkpoints at increasing steps.
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert [int(r["step"]) for r in rows] == list(range(128, 3072 + 1, 128))
    steps = [c["step"] for c in json.loads((out / "checkpoints" / "manifest.json").read_text())["checkpoints"]]
    assert steps == list(range(256, 3072 + 1, 256))
