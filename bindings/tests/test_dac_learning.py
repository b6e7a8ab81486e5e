"""DAC learns: on a small task where options help (a point on a line that must reach goals announced
in its observation, alternating between the two ends) it beats a random policy by a wide margin; on
foil against the stationary opponent a tiny-budget run trains end to end; two seeded runs give the
same checkpoint bytes."""

from __future__ import annotations

import hashlib
import io

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv

import piste
from piste.dac import DAC

th.set_num_threads(1)  # as piste's runner does: small networks, and no oversubscription in CI


class AlternatingGoals(gym.Env):
    """x in [-1, 1] moves by 0.1 a per step (a in [-1, 1]). The goal is one end of the line, shown in
    the observation (x, goal); reaching it scores 1 and the goal moves to the other end. Reward: the
    distance gained towards the goal, plus 1 per goal reached. 100 steps an episode."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.x, self.goal, self.t, self.goals = 0.0, float(self.np_random.choice([-1.0, 1.0])), 0, 0
        return self._obs(), {}

    def _obs(self) -> np.ndarray:
        return np.array([self.x, self.goal], np.float32)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        before = abs(self.goal - self.x)
        self.x = float(np.clip(self.x + 0.1 * float(np.clip(action[0], -1, 1)), -1.0, 1.0))
        reward = before - abs(self.goal - self.x)
        if abs(self.goal - self.x) < 0.05:
            reward += 1.0
            self.goals += 1
            self.goal = -self.goal
        self.t += 1
        return self._obs(), reward, False, self.t >= 100, {"goals": self.goals}


def goals_per_episode(act, episodes: int = 20, seed: int = 123) -> float:
    env, total = AlternatingGoals(), 0
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        state, start, done = None, np.ones(1, bool), False
        while not done:
            a, state = act(obs, state, start)
            start = np.zeros(1, bool)
            obs, _, term, trunc, info = env.step(np.asarray(a, np.float32).reshape(-1))
            done = term or trunc
        total += info["goals"]
    return total / episodes


def test_dac_learns_the_alternating_goals_far_beyond_a_random_policy() -> None:
    # The authors' 4 options and PPO settings, with smaller bodies and rollouts to fit a CI budget.
    vec = DummyVecEnv([AlternatingGoals for _ in range(4)])
    model = DAC(
        "MlpPolicy",
        vec,
        n_steps=128,
        batch_size=128,
        n_epochs=4,
        learning_rate=1e-3,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
    )
    model.set_logger(configure(None, []))
    model.learn(10_240)
    rng = np.random.default_rng(0)
    random = goals_per_episode(lambda o, s, st: (rng.uniform(-1, 1, 1).astype(np.float32), s))
    trained = goals_per_episode(lambda o, s, st: model.predict(o[None], state=s, episode_start=st, deterministic=True))
    # A straight run to the first goal is 10 steps and each next one 20: about 5 per episode at best.
    assert random < 0.5, random
    assert trained >= 3.5, (trained, random)
    stats = model._option_stats
    assert sum(stats[f"options/usage_{k}"] for k in range(4)) == pytest.approx(1.0)
    assert stats["options/mean_duration"] >= 1.0 and 0.0 <= stats["options/termination_rate"] <= 1.0


def test_an_untrained_dac_does_not_solve_the_task() -> None:
    """The negative control of the test above: the same measure on an untrained DAC stays near random."""
    vec = DummyVecEnv([AlternatingGoals])
    model = DAC("MlpPolicy", vec, seed=0, device="cpu")
    got = goals_per_episode(lambda o, s, st: model.predict(o[None], state=s, episode_start=st, deterministic=True))
    assert got < 1.0, got


def _foil_run(seed: int, steps: int = 256) -> tuple[DAC, bytes]:
    env = piste.make_vec_env(2, 1, rules="foil", opponent="stationary", seed=seed)
    try:
        model = DAC("MlpPolicy", env, n_steps=64, seed=seed, device="cpu")
        model.set_logger(configure(None, []))
        model.learn(steps)
        buf = io.BytesIO()
        model.save(buf)
        return model, buf.getvalue()
    finally:
        env.close()


def test_a_tiny_dac_run_on_foil_against_the_stationary_opponent_trains_and_is_seeded() -> None:
    model, a = _foil_run(0)
    assert model.num_timesteps == 256
    assert model.policy.obs_count.item() > 256  # the normaliser saw every collected step
    _, b = _foil_run(0)
    _, c = _foil_run(1)
    assert hashlib.sha256(a).hexdigest() == hashlib.sha256(b).hexdigest()
    assert hashlib.sha256(a).hexdigest() != hashlib.sha256(c).hexdigest()  # the seed matters


def test_tensorboard_gets_the_usual_keys_and_the_option_statistics(tmp_path) -> None:
    env = piste.make_vec_env(2, 1, rules="foil", opponent="stationary", seed=0)
    try:
        model = DAC("MlpPolicy", env, n_steps=32, seed=0, device="cpu")
        logger = configure(str(tmp_path), ["csv"])
        model.set_logger(logger)
        model.learn(128)
    finally:
        env.close()
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    for key in (
        "time/fps",
        "train/policy_loss_hat",
        "train/policy_loss_bar",
        "train/value_loss_hat",
        "train/entropy_bar",
        "train/learning_rate",
        "options/usage_0",
        "options/usage_3",
        "options/mean_duration",
        "options/termination_rate",
        "options/switch_rate",
    ):
        assert key in header, (key, header)
