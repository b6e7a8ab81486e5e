"""piste.make_vec_env: the SB3 VecEnv contract, zero copy through the buffer ring, determinism, PPO."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

import piste
from _helpers import SHORT

torch.set_num_threads(1)


def addr(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


def random_actions(n: int, steps: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-2, 2, (steps, n, 10)).astype(np.float32)


# ---- the VecEnv contract ---------------------------------------------------------------------------


def test_is_an_sb3_vecenv_with_the_spaces() -> None:
    env = piste.make_vec_env(3, 1)
    assert isinstance(env, VecEnv) and env.num_envs == 3
    assert env.observation_space.shape == (60,) and env.action_space.shape == (10,)
    obs = env.reset()
    assert isinstance(obs, np.ndarray)
    assert obs.shape == (3, 60) and obs.dtype == np.float32
    obs, rewards, dones, infos = env.step(np.zeros((3, 10), np.float32))
    assert isinstance(obs, np.ndarray)
    assert rewards.shape == (3,) and rewards.dtype == np.float32
    assert dones.shape == (3,) and dones.dtype == np.bool_
    assert len(infos) == 3 and all(i["opponent"] == "stationary" for i in infos)


def test_episode_ends_carry_terminal_observation_and_episode() -> None:
    env = piste.make_vec_env(2, 1, seed=0, params=SHORT, random_init=0.1)
    env.reset()
    prev_obs = np.zeros(0)
    for t in range(1, 11):
        obs, rewards, dones, infos = env.step(np.full((2, 10), 0.3, np.float32))
        assert isinstance(obs, np.ndarray)
        if t < 10:
            assert not dones.any()
            assert all("terminal_observation" not in i for i in infos)
            prev_obs = obs.copy()
    assert dones.all()
    for e, info in enumerate(infos):
        term = info["terminal_observation"]
        assert term.flags.owndata and term.shape == (60,)
        # the final observation is one step on from the previous one (time feature 10/10), and the
        # returned observation is the next episode's first (time feature 0)
        assert term[20] == pytest.approx(1.0) and obs[e, 20] == 0.0 and prev_obs[e, 20] == pytest.approx(0.9)
        assert info["TimeLimit.truncated"] is False
        assert info["episode"]["l"] == 10
        np.testing.assert_array_equal(term, env.engine.views(env._slot)["final_obs"][e, 0])


def test_max_episode_steps_is_a_time_limit_truncation() -> None:
    env = piste.make_vec_env(2, 1, seed=0, max_episode_steps=4)
    env.reset()
    for _ in range(4):
        _, _, dones, infos = env.step(np.zeros((2, 10), np.float32))
    assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)


def test_get_attr_set_attr_env_method_env_is_wrapped_seed() -> None:
    env = piste.make_vec_env(3, 1, opponent="lunge", params=SHORT)
    assert env.get_attr("opponent") == ["lunge"] * 3
    assert env.get_attr("render_mode", indices=[1]) == [None]
    assert env.has_attr("side") and not env.has_attr("no_such_thing")
    env.set_attr("opponent", "retreat", indices=[2])
    assert env.env_method("state_hash", indices=0) == [env.state_hashes()[0]]
    env.env_method("set_opponent", "random", indices=[0])
    assert env.seed(5) == [5, 5, 5]
    env.reset()
    assert env.get_attr("opponent") == ["random", "lunge", "retreat"]
    assert env.env_is_wrapped(Monitor) == [True] * 3
    assert env.env_is_wrapped(VecEnvWrapper) == [False] * 3
    with pytest.raises(AttributeError):
        env.set_attr("side", "right")
    env.close()
    with pytest.raises(piste.ConfigError, match="closed"):
        env.step(np.zeros((3, 10), np.float32))


def test_seed_then_reset_repeats_and_plain_reset_moves_on() -> None:
    env = piste.make_vec_env(2, 1, random_init=0.1)
    env.seed(11)
    a = env.reset().copy()
    env.seed(11)
    b = env.reset().copy()
    c = env.reset().copy()
    np.testing.assert_array_equal(a, b)
    # no step was taken: reset() starts the same, unplayed episodes again
    np.testing.assert_array_equal(b, c)
    env.step(np.zeros((2, 10), np.float32))
    d = env.reset().copy()
    assert not np.array_equal(d, a)


# ---- zero copy -------------------------------------------------------------------------------------


@pytest.mark.parametrize("ring", [2, 3, 5])
def test_arrays_are_views_cycling_through_the_ring(ring: int) -> None:
    env = piste.make_vec_env(4, 1, seed=0, ring=ring, opponent="random")
    first = env.reset()
    acts = random_actions(4, 6 * ring)
    obs_addr, rew_addr, done_addr, ids = [addr(first)], [], [], set[int]()
    for a in acts:
        obs, rewards, dones, _ = env.step(a)
        for x in (obs, rewards):
            assert not x.flags.owndata
        assert np.shares_memory(obs, env.engine.views(env._slot)["obs"])
        obs_addr.append(addr(obs))
        rew_addr.append(addr(rewards))
        done_addr.append(addr(dones))
        ids.update((id(obs), id(rewards), id(dones)))
    # exactly `ring` buffers, used in turn
    for seq in (obs_addr, rew_addr, done_addr):
        assert len(set(seq)) == ring
        assert all(seq[t] == seq[t + ring] for t in range(len(seq) - ring))
        assert all(seq[t] != seq[t + 1] for t in range(len(seq) - 1))
    # and the same array objects each time round: nothing is made per step
    assert len(ids) == 3 * ring


def test_an_array_stays_unchanged_for_ring_minus_one_steps() -> None:
    ring = 3
    env = piste.make_vec_env(2, 1, seed=0, ring=ring, opponent="random")
    env.reset()
    acts = random_actions(2, 10)
    held, _, _, _ = env.step(acts[0])
    snapshot = held.copy()
    for t in range(1, ring):
        env.step(acts[t])
        np.testing.assert_array_equal(held, snapshot)
    env.step(acts[ring])
    # step 0 + ring rewrote it, as documented
    assert not np.array_equal(held, snapshot)


def numpy_bytes_during(steps, run) -> int:
    """Bytes of numpy array data allocated and still alive after `run(steps)`."""
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot()
        kept = run(steps)
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    dom = tracemalloc.DomainFilter(True, np.lib.tracemalloc_domain)
    diff = after.filter_traces([dom]).compare_to(before.filter_traces([dom]), "filename")
    del kept
    return sum(max(d.size_diff, 0) for d in diff)


def test_the_step_path_allocates_no_arrays() -> None:
    n = 64
    env = piste.make_vec_env(n, 1, seed=0)
    env.reset()
    action = np.zeros((n, 10), np.float32)

    def plain(steps: int) -> list:
        # Every result is kept alive, so an array made per step would show in the snapshot.
        return [env.step(action)[:3] for _ in range(steps)]

    def copying(steps: int) -> list:
        return [env.step(action)[0].copy() for _ in range(steps)]

    env.step(action)
    assert numpy_bytes_during(50, plain) == 0
    # The measure sees a per-step copy of the observations (negative control).
    assert numpy_bytes_during(50, copying) >= 50 * n * 60 * 4


# ---- determinism -----------------------------------------------------------------------------------


def hashes_of_run(threads: int, seed: int = 3, n: int = 5, steps: int = 40) -> list[list[int]]:
    env = piste.make_vec_env(
        n, threads, seed=seed, opponent="random", random_init=0.1, params={"time_limit": 15, "extra_steps": 2}
    )
    env.reset()
    out = [env.state_hashes()]
    for a in random_actions(n, steps, seed=1):
        env.step(a)
        out.append(env.state_hashes())
    return out


def test_same_seed_and_actions_give_the_same_hashes_in_two_runs_and_on_two_threads() -> None:
    one = hashes_of_run(threads=1)
    assert one == hashes_of_run(threads=1)
    assert one == hashes_of_run(threads=2)
    assert one != hashes_of_run(threads=1, seed=4)
    assert all(len(set(h)) == len(h) for h in one), "each env plays its own episode"


# ---- stable-baselines3 -----------------------------------------------------------------------------


class Recorder(VecEnvWrapper):
    """Passes the engine's arrays through unchanged and keeps copies of what each call returned."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.obs: list[np.ndarray] = []
        self.rewards: list[np.ndarray] = []
        self.dones: list[np.ndarray] = []

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        assert isinstance(obs, np.ndarray)
        self.obs.append(obs.copy())
        return obs

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        assert isinstance(obs, np.ndarray)
        self.obs.append(obs.copy())
        self.rewards.append(rewards.copy())
        self.dones.append(dones.copy())
        return obs, rewards, dones, infos


class OneBuffer(VecEnvWrapper):
    """A deliberately wrong VecEnv: every call returns the same observation buffer (a ring of one)."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.buf = np.zeros((venv.num_envs, 60), np.float32)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        assert isinstance(obs, np.ndarray)
        self.buf[...] = obs
        return self.buf

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.buf[...] = obs
        return self.buf, rewards, dones, infos


class BufferAtRolloutEnd(BaseCallback):
    """Copies PPO's rollout buffer when the rollout is complete (training later reshapes it)."""

    def __init__(self) -> None:
        super().__init__()
        self.buffers: list[dict[str, np.ndarray]] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        b = self.model.rollout_buffer  # type: ignore[attr-defined]  # the model is PPO, an on-policy one
        self.buffers.append({k: getattr(b, k).copy() for k in ("observations", "rewards", "episode_starts")})


def rollout_mismatches(buf: dict[str, np.ndarray], rec: Recorder) -> list[str]:
    """Where PPO's rollout buffer differs from what the env returned, step by step."""
    bad = []
    for t in range(len(buf["observations"])):
        if not np.array_equal(buf["observations"][t], rec.obs[t]):
            bad.append(f"observations[{t}]")
        if not np.array_equal(buf["rewards"][t], rec.rewards[t]):
            bad.append(f"rewards[{t}]")
        starts = np.ones(rec.dones[0].shape) if t == 0 else rec.dones[t - 1]
        if not np.array_equal(buf["episode_starts"][t], starts):
            bad.append(f"episode_starts[{t}]")
    return bad


def one_rollout(venv: VecEnv, n_steps: int = 24) -> dict[str, np.ndarray]:
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=48, n_epochs=1, seed=0, device="cpu")
    cb = BufferAtRolloutEnd()
    model.learn(total_timesteps=n_steps * venv.num_envs, callback=cb)
    assert len(cb.buffers) == 1 and cb.buffers[0]["observations"].shape == (n_steps, venv.num_envs, 60)
    return cb.buffers[0]


@pytest.mark.parametrize("ring", [2, 3])
def test_ppo_rollout_buffer_holds_exactly_what_the_engine_returned(ring: int) -> None:
    # Short episodes, so dones and automatic resets fall inside the rollout.
    rec = Recorder(piste.make_vec_env(4, 1, seed=0, opponent="random", random_init=0.1, params=SHORT, ring=ring))
    model = one_rollout(rec)
    assert any(d.any() for d in rec.dones)
    assert rollout_mismatches(model, rec) == []


def test_the_rollout_check_catches_a_reused_buffer() -> None:
    inner = piste.make_vec_env(4, 1, seed=0, opponent="random", random_init=0.1, params=SHORT)
    rec = Recorder(OneBuffer(inner))
    model = one_rollout(rec)
    bad = rollout_mismatches(model, rec)
    assert any(b.startswith("observations") for b in bad), bad


class Keys(KVWriter):
    def __init__(self) -> None:
        self.seen: dict[str, float] = {}

    def write(self, key_values, key_excluded, step=0) -> None:
        self.seen.update({k: v for k, v in key_values.items() if isinstance(v, (int, float))})


def test_ppo_learns_a_few_thousand_steps_and_logs_ep_rew_mean() -> None:
    env = piste.make_vec_env(
        8, 2, seed=0, opponent="lunge", random_init=0.05, params={"time_limit": 60, "extra_steps": 5}
    )
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=128, n_epochs=2, seed=0, device="cpu")
    keys = Keys()
    model.set_logger(Logger(folder=None, output_formats=[keys]))
    model.learn(total_timesteps=4096)
    assert model.num_timesteps >= 4096
    assert "rollout/ep_rew_mean" in keys.seen and np.isfinite(keys.seen["rollout/ep_rew_mean"])
    assert "rollout/ep_len_mean" in keys.seen and 1 <= keys.seen["rollout/ep_len_mean"] <= 65
    action, _ = model.predict(env.reset(), deterministic=True)
    assert action.shape == (8, 10)
