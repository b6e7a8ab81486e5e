"""piste.parallel_env: PettingZoo's own API and seed tests, lockstep, and one policy for both sides."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import piste
from _helpers import SHORT


def test_pettingzoo_parallel_api_test_without_warnings() -> None:
    env = piste.parallel_env(random_init=0.05)
    with warnings.catch_warnings():
        # The API test reports most problems as warnings; here each one fails the test.
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=1000)


def test_pettingzoo_parallel_seed_test() -> None:
    parallel_seed_test(lambda: piste.parallel_env(random_init=0.1), num_cycles=200)


def test_seed_test_catches_an_unseeded_env() -> None:
    # The seed test passes above because the episodes depend on the seed alone: an env that ignored
    # it (a fresh entropy seed per reset) fails.
    class Unseeded(piste.PisteParallelEnv):
        def reset(self, seed=None, options=None):
            return super().reset(
                seed=None if seed is None else int(np.random.SeedSequence().entropy % 2**63), options=options
            )

    with pytest.raises(AssertionError):
        parallel_seed_test(lambda: Unseeded(random_init=0.1), num_cycles=20)


def test_agents_end_together_and_each_has_its_own_reward() -> None:
    env = piste.parallel_env(params=SHORT)
    obs, infos = env.reset(seed=0)
    assert env.agents == ["left", "right"] and set(obs) == {"left", "right"}
    steps = 0
    while env.agents:
        obs, rewards, term, trunc, infos = env.step(
            {"left": np.full(10, 0.5, np.float32), "right": np.zeros(10, np.float32)}
        )
        steps += 1
        assert infos["left"]["opponent"] == "learner" and infos["right"]["opponent"] == "learner"
        for a in ("left", "right"):
            shaped = sum(infos[a][f"reward_{n}"] for n in env.engine.term_names)
            if not term[a]:
                assert rewards[a] == pytest.approx(shaped, abs=1e-5)
    assert steps == 10 and all(term.values()) and not any(trunc.values())
    # energy is each fencer's own: the right fencer sent zeros
    assert infos["right"]["reward_energy"] == 0 and infos["left"]["reward_energy"] < 0
    with pytest.raises(piste.ConfigError, match="reset"):
        env.step({"left": np.zeros(10, np.float32), "right": np.zeros(10, np.float32)})


def test_one_policy_plays_both_sides_of_a_mirrored_start() -> None:
    env = piste.parallel_env()
    obs, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs["left"], obs["right"])
    a = np.linspace(-1.5, 1.5, 10, dtype=np.float32)
    for _ in range(20):
        obs, rewards, *_ = env.step({"left": a, "right": a})
    np.testing.assert_allclose(obs["left"], obs["right"], atol=1e-4)
    assert rewards["left"] == pytest.approx(rewards["right"], abs=1e-4)


def test_both_actions_are_required_and_only_those() -> None:
    env = piste.parallel_env()
    env.reset(seed=0)
    with pytest.raises(piste.ActionError, match="lockstep"):
        env.step({"left": np.zeros(10, np.float32)})
    with pytest.raises(piste.ConfigError, match="centre"):
        env.step({"left": np.zeros(10, np.float32), "right": np.zeros(10, np.float32), "centre": np.zeros(10)})
    with pytest.raises(piste.ActionError):
        env.step({"left": np.zeros(9, np.float32), "right": np.zeros(10, np.float32)})
