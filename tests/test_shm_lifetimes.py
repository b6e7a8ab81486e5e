"""What a learner leaves behind and how long it waits: `close()` releases every shared-memory file and
descriptor even while returned arrays live; a learner whose lockstep peer dies is told (`PeerGone`)
instead of waiting forever; `connect` to no engine returns within its timeout in a fresh process.
Every test has a watchdog, and every process a test starts is killed when it ends."""

from __future__ import annotations

import gc
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from test_shm import ROOT, Procs, _name

import piste
from piste.envs.shm import connect
from piste.errors import EngineGone, PeerGone, PisteError

pytestmark = pytest.mark.timeout(120)


@pytest.fixture
def procs():
    ps = Procs()
    yield ps
    ps.close()


def _shm_files(name: str) -> set[str]:
    return {f for f in os.listdir("/dev/shm") if f.startswith(f"piste_{name}_")}


def _fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def _wait_for_engine(engine: subprocess.Popen) -> None:
    """Returns once the engine has created its services and listens (its first line on stderr)."""
    assert engine.stderr is not None
    for line in engine.stderr:
        if "waiting for the" in line:
            return
    raise AssertionError(f"the engine exited ({engine.wait()}) before it listened")


def test_close_releases_every_shared_memory_file_and_descriptor_while_arrays_live(procs):
    name = _name("close")
    engine = procs.serve(name, "--n-envs", "2")
    _wait_for_engine(engine)
    files, fds = _shm_files(name), _fds()
    env = connect(name, timeout=20)
    assert len(_shm_files(name)) > len(files) and _fds() > fds  # the learner's own files and descriptors
    reset_obs = env.reset()
    obs, rewards, dones, _ = env.step(np.full((2, 10), 0.5, np.float32))
    kept = [reset_obs.copy(), obs.copy(), rewards.copy(), dones.copy()]
    env.close()
    gc.collect()
    assert _fds() == fds, "descriptors the closed learner left open"
    # The connections between the learner's ports and the engine's go once the engine drops its ends
    # too, which it does within its 0.2 s check; a few seconds are allowed on a busy machine.
    deadline = time.monotonic() + 10
    while _shm_files(name) != files and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _shm_files(name) == files, "files the closed learner left behind"
    # The arrays still read what they showed, read-only, at the same addresses SB3 was given.
    assert not obs.flags.writeable and obs.ctypes.data % 64 == 0
    for a, b in zip([reset_obs, obs, rewards, dones], kept):
        assert np.array_equal(a, b)
    # Another learner steps the batch on: the engine reuses its samples, the closed one's arrays keep theirs.
    other = connect(name, timeout=20)
    other.reset()
    for _ in range(12):
        other.step(np.full((2, 10), -1.0, np.float32))
    other.close()
    for a, b in zip([reset_obs, obs, rewards, dones], kept):
        assert np.array_equal(a, b)
    # The engine stops: nothing of either learner or of the engine stays in /dev/shm, arrays alive or not.
    engine.send_signal(signal.SIGTERM)
    assert engine.wait(10) == 0
    assert _shm_files(name) == set()
    assert np.array_equal(obs, kept[1])
    del reset_obs, obs, rewards, dones
    gc.collect()


SURVIVOR = """
import sys, numpy as np, piste
env = piste.connect({name!r}, side="left", timeout=20)
env.reset()
print("ready", flush=True)
a = np.zeros((1, 10), np.float32)
try:
    env.step(a)
    print("stepped: the peer's death went unnoticed", flush=True)
except piste.PisteError as e:
    print(type(e).__name__, "|", e, flush=True)
if {retry}:
    env.step(a)  # waits for the new right learner, then steps in lockstep with it
    print("resumed at step", env._client.step_count, flush=True)
"""

PEER = """
import time, numpy as np, piste
env = piste.connect({name!r}, side="right", timeout=20)
env.reset()
print("ready", flush=True)
for _ in range({steps}):
    env.step(np.zeros((1, 10), np.float32))
print("done", flush=True)
time.sleep(60)
"""


def _duel(procs: Procs, name: str, retry: bool) -> tuple[subprocess.Popen, subprocess.Popen]:
    left = procs.python(SURVIVOR.format(name=name, retry=retry))
    right = procs.python(PEER.format(name=name, steps=0))
    assert left.stdout is not None and right.stdout is not None
    assert right.stdout.readline().strip() == "ready"
    assert left.stdout.readline().strip() == "ready"
    return left, right


def test_the_survivor_of_a_duel_is_told_when_its_peer_dies_and_can_go_on_with_a_new_one(procs):
    assert issubclass(PeerGone, PisteError) and piste.PeerGone is PeerGone
    name = _name("peer")
    engine = procs.serve(name, "--left", "learner", "--right", "learner")  # --on-learner-death wait
    left, right = _duel(procs, name, retry=True)
    right.kill()
    told = left.stdout.readline()  # a hang here fails the test at its watchdog
    kind, _, message = told.partition(" | ")
    assert kind == "PeerGone", told
    assert "right learner" in message and f"pid {right.pid}" in message and "died" in message
    assert "nothing was stepped" in message
    assert engine.poll() is None, "in wait mode the engine keeps the batch"
    # A new right learner joins the running batch; the survivor's same step then goes through.
    procs.python(PEER.format(name=name, steps=1))
    out, err = left.communicate(timeout=30)
    assert left.returncode == 0, err
    assert out.strip() == "resumed at step 1"


def test_the_survivor_is_told_when_its_peer_closes(procs):
    name = _name("peerclose")
    procs.serve(name, "--left", "learner", "--right", "learner")
    left = procs.python(SURVIVOR.format(name=name, retry=False))
    right = procs.python(f"""
        import time, piste
        env = piste.connect({name!r}, side="right", timeout=20)
        env.reset()
        time.sleep(0.5)
        env.close()
        print("closed", flush=True)
        time.sleep(60)
    """)
    assert left.stdout.readline().strip() == "ready"
    assert right.stdout.readline().strip() == "closed"
    kind, _, message = left.stdout.readline().partition(" | ")
    assert kind == "PeerGone" and "right learner" in message and "left" in message


def test_in_exit_mode_the_survivor_is_told_the_engine_stopped_because_its_peer_died(procs):
    name = _name("peerexit")
    engine = procs.serve(name, "--left", "learner", "--right", "learner", "--on-learner-death", "exit")
    left, right = _duel(procs, name, retry=False)
    right.kill()
    kind, _, message = left.stdout.readline().partition(" | ")
    assert kind == "EngineGone" and "right learner" in message and "died" in message
    assert engine.wait(10) == 4
    assert issubclass(EngineGone, PisteError)


def test_connect_to_no_engine_returns_within_its_timeout_in_a_fresh_process():
    # The first connect of a process used to import stable-baselines3 and torch before it even looked
    # for the engine: seconds on top of `timeout` (8 s on a loaded machine for timeout=1).
    code = textwrap.dedent(f"""
        import sys, time, piste
        start = time.monotonic()
        try:
            piste.connect({_name("nobody")!r}, timeout=1.0)
        except piste.EngineGone as e:
            print(time.monotonic() - start, "stable_baselines3" in sys.modules, e)
    """)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    took, imported, message = out.stdout.split(" ", 2)
    assert imported == "False", "a connect to no engine imported stable-baselines3"
    assert "within 1 s" in message
    assert float(took) < 1.0 + 3.0  # generous: it returned instead of waiting on imports
