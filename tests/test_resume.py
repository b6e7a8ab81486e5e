"""A run killed with SIGKILL and resumed gives the uninterrupted run's files, bit for bit, for the
learners whose resume state differs from PPO's (tests/test_scenarios.py has PPO's): SAC, whose replay
buffer is saved as .npy arrays beside the latest checkpoint, and DAC, whose checkpoints are its own."""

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

SCENARIO = """
[scenario]
name = "resume_{algorithm}"
seed = 4

[env]
n_envs = 2
params = {{ time_limit = 60, extra_steps = 5 }}

[learner]
algorithm = "{algorithm}"
policy_net = [8]
value_net = [8]
hyperparameters = {hyperparameters}

[metrics]
every = 64
window = 10

[report]
clips_per_stage = 0
replays_per_stage = 0

[[stage]]
name = "only"
steps = 512
opponent = "stationary"
checkpoint_every = 64
"""
HYPERPARAMETERS = {
    "SAC": "{ learning_starts = 64, batch_size = 32, buffer_size = 1000, train_freq = 16, gradient_steps = 2 }",
    "DAC": "{ n_steps = 32, batch_size = 64, n_epochs = 1 }",
}


def digests(run: Path) -> dict[str, str]:
    ck = run / "checkpoints"
    files = sorted(ck.glob("*.zip")) + sorted(ck.glob("*.state.json")) + sorted(ck.glob("*.replay.npz"))
    files += [run / "metrics.csv", run / "evaluations.csv"]
    return {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in files if f.exists()}


@pytest.mark.parametrize("algorithm", ["SAC", "DAC"])
def test_a_killed_run_resumes_to_the_uninterrupted_runs_bits(algorithm: str, tmp_path: Path) -> None:
    sc = tmp_path / "s.toml"
    sc.write_text(SCENARIO.format(algorithm=algorithm, hyperparameters=HYPERPARAMETERS[algorithm]))
    whole = tmp_path / "whole"
    run_piste("run", str(sc), "--out", str(whole), "--no-progress", check=True)
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-m", "piste.cli", "run", str(sc), "--out", str(out), "--no-progress"],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    manifest = out / "checkpoints" / "manifest.json"
    killed = False
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                done = len(json.loads(manifest.read_text() or "{}").get("checkpoints", []))
            except (OSError, json.JSONDecodeError):
                done = 0
            if done >= 3:
                os.kill(proc.pid, signal.SIGKILL)
                killed = True
                break
            time.sleep(0.02)
    finally:
        if proc.poll() is None and not killed:
            proc.kill()
        proc.wait(timeout=60)
    assert killed, "the run ended before it could be killed; the test needs a longer scenario"
    assert len(json.loads(manifest.read_text())["checkpoints"]) < 8
    res = run_piste("run", str(sc), "--out", str(out), "--resume", "--no-progress")
    assert res.returncode == 0, res.stderr[-3000:]
    assert digests(out) == digests(whole)
