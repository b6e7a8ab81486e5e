"""The engine as its own process (`piste serve`) and `piste.envs.shm.connect`, end to end. Every test has a
watchdog (pytest-timeout) and every engine or learner process is killed when its test ends."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from piste import _native
from piste.envs.shm import connect
from piste.errors import ActionError, EngineGone, PisteError

ROOT = Path(__file__).resolve().parent.parent
FOIL = str(ROOT / "rules" / "sports" / "foil.rules")

pytestmark = pytest.mark.timeout(90)


def _name(tag: str) -> str:
    return f"py-{tag}-{uuid.uuid4().hex[:8]}"


class Procs:
    """Processes started by a test, killed at its end."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen] = []

    def serve(self, name: str, *args: str, rules: str = FOIL) -> subprocess.Popen:
        p = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "piste.cli",
                "serve",
                "--rules",
                rules,
                "--name",
                name,
                "--attach-timeout",
                "30",
                *args,
            ],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.procs.append(p)
        return p

    def python(self, code: str) -> subprocess.Popen:
        p = subprocess.Popen(
            [sys.executable, "-c", textwrap.dedent(code)],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.procs.append(p)
        return p

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture
def procs():
    ps = Procs()
    yield ps
    ps.close()


def _actions(seed: int, step: int, n: int, side: int) -> np.ndarray:
    return np.random.default_rng([seed, step, side]).uniform(-2.5, 2.5, size=(n, 10)).astype(np.float32)


LEARNER = """
import sys, time, numpy as np
from piste.envs.shm import connect
name, side, n, steps, slow = sys.argv[1] if len(sys.argv) > 1 else {name!r}, {side!r}, {n}, {steps}, {slow}
env = connect({name!r}, side={side!r}, timeout=20)
env.seed(11)
env.reset()
s = 0 if side == "left" else 1
for t in range(1, steps + 1):
    if slow:
        time.sleep(0.01)
    a = np.random.default_rng([11, t, s]).uniform(-2.5, 2.5, size=(n, 10)).astype(np.float32)
    env.step(a)
print(",".join(str(h) for h in env.state_hashes()))
"""


def test_two_learner_processes_in_lockstep_match_in_process_self_play(procs):
    name, n, steps = _name("lockstep"), 2, 80
    procs.serve(name, "--n-envs", str(n), "--threads", "2", "--left", "learner", "--right", "learner")
    left = procs.python(LEARNER.format(name=name, side="left", n=n, steps=steps, slow=False))
    right = procs.python(LEARNER.format(name=name, side="right", n=n, steps=steps, slow=True))
    out_l, err_l = left.communicate(timeout=60)
    out_r, err_r = right.communicate(timeout=60)
    assert left.returncode == 0, err_l
    assert right.returncode == 0, err_r
    engine = _native.Engine(FOIL, n, 1, [], 0.0, "learner", "learner")
    engine.reset(11)
    for t in range(1, steps + 1):
        engine.step(_actions(11, t, n, 0), _actions(11, t, n, 1))
    expected = ",".join(str(h) for h in engine.state_hashes())
    assert out_l.strip() == expected
    assert out_r.strip() == expected


def test_connected_vec_env_matches_the_in_process_vec_env(procs):
    import piste

    name, n = _name("vec"), 3
    procs.serve(name, "--n-envs", str(n), "--threads", "2", "--right", "lunge")
    env = connect(name, timeout=20)
    local = piste.make_vec_env(n, 1, rules="foil", opponent="lunge", seed=4)
    # The sizes come from the served sport through the engine's meta, as the in-process engine's do.
    assert (env._client.obs_size, env._client.action_size) == (local.engine.obs_size, local.engine.action_size)
    assert (env._client.obs_size, env._client.action_size) == (60, 10)
    assert env._client.action_bounds == local.engine.action_bounds == ([-2.0] * 10, [2.0] * 10)
    assert env.observation_space == local.observation_space and env.action_space == local.action_space
    env.seed(4)
    assert np.array_equal(env.reset(), local.reset())
    for t in range(40):
        a = _actions(4, t, n, 0)
        o1, r1, d1, i1 = env.step(a)
        o2, r2, d2, i2 = local.step(a)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
        assert i1[0]["state"] == i2[0]["state"]
    assert env.state_hashes() == local.state_hashes()
    assert not env.reset().flags.writeable  # views of the engine's memory
    env.close()


def test_a_served_sport_s_action_space_is_its_motors_control_ranges(procs):
    import piste

    name = _name("sumo")
    procs.serve(name, "--n-envs", "2", "--right", "random", rules=str(ROOT / "rules" / "sports" / "sumo.rules"))
    env = connect(name, timeout=20)
    local = piste.make_vec_env(2, 1, rules="sumo", opponent="random")
    # An ant's 8 motors in [-1, 1], carried by the engine's meta, not fencing's 10 in [-2, 2].
    assert env._client.action_bounds == ([-1.0] * 8, [1.0] * 8)
    assert (env.meta["action_low"], env.meta["action_high"]) == env._client.action_bounds
    assert env.action_space == local.action_space and repr(env.action_space) == "Box(-1.0, 1.0, (8,), float32)"
    assert env.observation_space == local.observation_space
    env.seed(3)
    local.seed(3)
    assert np.array_equal(env.reset(), local.reset())
    a = np.random.default_rng(3).uniform(-1, 1, size=(2, 8)).astype(np.float32)
    assert np.array_equal(env.step(a)[0], local.step(a)[0])
    env.close()
    local.close()


def test_both_vec_envs_answer_sb3s_per_env_calls_alike(procs):
    """get_attr, set_attr, env_method and env_is_wrapped go through one base for both VecEnvs."""
    from stable_baselines3.common.monitor import Monitor

    import piste

    name, n = _name("attrs"), 2
    procs.serve(name, "--n-envs", str(n), "--right", "lunge")
    envs = [connect(name, timeout=20), piste.make_vec_env(n, 1, rules="foil", opponent="lunge", seed=1)]
    for env in envs:
        env.reset()
        assert env.get_attr("opponent") == ["lunge"] * n and env.get_attr("side") == ["left"] * n
        assert env.get_attr("render_mode", indices=[1]) == [None]
        assert env.env_method("state_hash", indices=1) == [env.state_hashes()[1]]
        env.set_attr("opponent", "retreat", indices=[0])
        env.env_method("set_opponent", "random", indices=1)
        assert env.get_attr("opponent") == ["lunge"] * n  # from each env's next reset on
        env.reset()
        assert env.get_attr("opponent") == ["retreat", "random"]
        assert env.env_is_wrapped(Monitor) == [True] * n
        with pytest.raises(AttributeError, match="no attribute or method `speed`"):
            env.get_attr("speed")
        with pytest.raises(AttributeError, match="one settable attribute"):
            env.set_attr("side", "right")
    with pytest.raises(PisteError, match="--record"):
        envs[0].env_method("record_next_episode", "x.replay", indices=0)
    for env in envs:
        env.close()


# The views are read-only on purpose (the engine's memory); the policy only reads them.
@pytest.mark.filterwarnings("ignore:The given NumPy array is not writable")
def test_a_torch_policy_acts_on_connected_observations_as_on_in_process_ones(procs):
    # SB3 hands the observation arrays to torch without a copy (th.as_tensor), and torch's CPU matmul
    # rounds differently for an input that is not 16-byte aligned: a connected env whose views were
    # 8-aligned gave a policy other actions than the in-process env, and training drifted apart.
    import torch

    import piste

    name, n = _name("policy"), 2
    procs.serve(name, "--n-envs", str(n))
    env = connect(name, timeout=20)
    local = piste.make_vec_env(n, 1, rules="foil", seed=9)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(0)
        net = torch.nn.Sequential(torch.nn.Linear(60, 16), torch.nn.Tanh(), torch.nn.Linear(16, 10))
        env.seed(9)
        o1, o2 = env.reset(), local.reset()
        for t in range(30):
            assert o1.ctypes.data % 64 == 0, f"step {t}: observations at {o1.ctypes.data:#x}"
            assert np.array_equal(o1, o2)
            with torch.no_grad():
                a1 = net(torch.as_tensor(o1)).numpy().copy()
                a2 = net(torch.as_tensor(o2)).numpy().copy()
            assert np.array_equal(a1, a2), f"step {t}: the same policy acted differently on the same observations"
            o1, o2 = env.step(a1)[0], local.step(a2)[0]
    finally:
        torch.set_num_threads(threads)
    env.close()


def test_malformed_actions_are_refused_and_step_nothing(procs):
    name = _name("bad")
    procs.serve(name, "--n-envs", "2")
    env = connect(name, timeout=20)
    env.reset()
    before = env.state_hashes()
    bad = np.zeros((2, 10), np.float32)
    bad[1, 3] = np.nan
    with pytest.raises(ActionError, match="finite"):
        env.step(bad)
    bad[1, 3] = np.inf
    with pytest.raises(ActionError, match="finite"):
        env.step(bad)
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros((3, 10), np.float32))
    with pytest.raises(ActionError):
        env.step(np.zeros((2, 10), np.int64))
    assert env.state_hashes() == before
    env.step(np.full((2, 10), 9.0, np.float32))  # out of range: clamped, as in-process
    assert env.state_hashes() != before


def test_sigkill_of_a_learner_is_noticed_within_2_s(procs):
    name = _name("kill")
    engine = procs.serve(name, "--on-learner-death", "exit")
    learner = procs.python(f"""
        import time
        from piste.envs.shm import connect
        env = connect({name!r}, timeout=20)
        env.reset()
        print("ready", flush=True)
        time.sleep(60)
    """)
    assert learner.stdout.readline().strip() == "ready"
    learner.kill()
    start = time.monotonic()
    engine.wait(10)
    assert time.monotonic() - start < 2.0
    assert engine.returncode == 4
    assert "died" in engine.stderr.read()


def test_a_new_learner_resumes_a_running_batch_at_the_same_step(procs):
    name = _name("rejoin")
    procs.serve(name, "--n-envs", "2")
    learner = procs.python(f"""
        import numpy as np
        from piste.envs.shm import connect
        env = connect({name!r}, timeout=20)
        env.reset()
        for _ in range(5):
            env.step(np.zeros((2, 10), np.float32))
        print(",".join(map(str, env.state_hashes())), flush=True)
        import time; time.sleep(60)
    """)
    hashes = learner.stdout.readline().strip()
    learner.kill()
    learner.wait()
    env = connect(name, timeout=20)
    obs = env.reset()  # joins: resets nothing
    assert ",".join(map(str, env.state_hashes())) == hashes
    assert obs.shape == (2, 60)
    env.step(np.zeros((2, 10), np.float32))  # step 6
    assert ",".join(map(str, env.state_hashes())) != hashes


def test_a_killed_engine_raises_engine_gone_within_5_s(procs):
    assert issubclass(EngineGone, PisteError)
    name = _name("gone")
    engine = procs.serve(name)
    env = connect(name, timeout=20)
    env.reset()
    engine.kill()
    engine.wait()
    start = time.monotonic()
    with pytest.raises(EngineGone):
        env.step(np.zeros((1, 10), np.float32))
    assert time.monotonic() - start < 5.0
    # A restarted engine of the same name works with no manual cleanup.
    procs.serve(name)
    env2 = connect(name, timeout=20)
    env2.reset()
    env2.step(np.zeros((1, 10), np.float32))
    with pytest.raises(EngineGone):
        connect(_name("nobody"), timeout=0.3)


def test_sigterm_stops_cleanly_and_leaves_no_shared_memory_files(procs):
    name = _name("term")
    engine = procs.serve(name)
    env = connect(name, timeout=20)
    env.reset()
    files = [f for f in os.listdir("/dev/shm") if f.startswith(f"piste_{name}_")]
    assert files
    for f in files:
        assert os.stat(f"/dev/shm/{f}").st_mode & 0o077 == 0, f
    engine.send_signal(signal.SIGTERM)
    assert engine.wait(10) == 0
    with pytest.raises(EngineGone, match="stopped"):
        env.step(np.zeros((1, 10), np.float32))
    env.close()
    del env
    import gc

    gc.collect()
    assert [f for f in os.listdir("/dev/shm") if f.startswith(f"piste_{name}_")] == []
