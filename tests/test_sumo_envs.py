"""Sumo through every Python interface: each builds its action space from the sport's model (an ant's
8 motors, each with control range [-1, 1]), not from fencing's [-2, 2]; the checkers of gymnasium,
stable-baselines3 and PettingZoo pass; fencing's spaces are what they were."""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import piste
from piste import _native

SUMO = spaces.Box(-1.0, 1.0, (8,), np.float32)
FENCING = spaces.Box(-2.0, 2.0, (10,), np.float32)
# What gymnasium says of any piste observation space (unbounded); an action space in [-1, 1] draws no
# advice, where fencing's [-2, 2] draws "we recommend using a symmetric and normalized space".
UNBOUNDED = ("Box observation space minimum value is -infinity", "Box observation space maximum value is infinity")


@contextmanager
def warned() -> Iterator[list[str]]:
    """Every warning's text, in the list it yields, once the block ends."""
    seen: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield seen
    seen.extend(str(w.message) for w in caught)


def same_box(space: spaces.Space, want: spaces.Box) -> bool:
    """Equal bounds, shape and dtype, and printed alike (the repr a checkpoint records)."""
    return space == want and repr(space) == repr(want) and space.dtype == np.float32


def test_the_engine_reports_each_motor_s_control_range() -> None:
    for sport, (lo, hi, n) in {"sumo": (-1.0, 1.0, 8), "foil": (-2.0, 2.0, 10)}.items():
        path = str(piste.sport_path(sport))
        engine = _native.Engine(path, 1, 1, [], 0.0, "learner", "stationary")
        assert engine.action_bounds == ([lo] * n, [hi] * n)
        assert _native.Arena(path).action_bounds == engine.action_bounds
        assert piste.Arena(sport).action_bounds == engine.action_bounds


def test_gymnasium_make_sumo_has_the_ants_action_space_and_passes_check_env() -> None:
    env = gym.make("piste/Match-v0", rules="sumo", opponent="random")
    assert same_box(env.action_space, SUMO)
    assert isinstance(env.unwrapped, piste.PisteEnv)
    assert env.observation_space.shape == (env.unwrapped.engine.obs_size,)
    with warned() as seen:
        check_env(env.unwrapped, skip_render_check=True)
    # The two observation notes and nothing else (no note on the action space).
    assert len(seen) == len(UNBOUNDED) and all(any(u in m for m in seen) for u in UNBOUNDED), seen
    env.close()


def test_sb3_check_env_passes_on_sumo_without_the_normalisation_advice() -> None:
    env = piste.PisteEnv(rules="sumo", opponent="random")
    with warned() as seen:
        sb3_check_env(env, warn=True)
    assert not [m for m in seen if "normalized" in m], seen
    env.close()


def test_an_action_within_the_ant_s_range_steps_and_one_of_fencing_s_size_is_refused() -> None:
    env = piste.PisteEnv(rules="sumo")
    env.reset(seed=0)
    obs, *_ = env.step(env.action_space.sample())
    assert obs.shape == env.observation_space.shape
    with pytest.raises(piste.ActionError, match=r"\(8,\)"):
        env.step(np.zeros(10, np.float32))
    env.close()


def test_the_parallel_env_and_the_vec_env_have_the_same_space() -> None:
    par = piste.parallel_env(rules="sumo")
    assert all(same_box(par.action_space(a), SUMO) for a in par.possible_agents)
    assert all(same_box(par.action_spaces[a], SUMO) for a in par.possible_agents)
    vec = piste.make_vec_env(2, 1, rules="sumo")
    assert same_box(vec.action_space, SUMO)
    assert vec.observation_space == par.observation_space("left")
    vec.reset()
    obs, *_ = vec.step(np.stack([vec.action_space.sample() for _ in range(2)]))
    assert obs.shape == (2, *vec.observation_space.shape)
    for e in (par, vec):
        e.close()


def test_pettingzoo_parallel_api_test_passes_on_sumo() -> None:
    env = piste.parallel_env(rules="sumo", random_init=0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=200)


@pytest.mark.parametrize("sport", ["foil", "epee", "sabre", "foil_bout"])
def test_fencing_s_spaces_are_unchanged(sport: str) -> None:
    env = piste.PisteEnv(rules=sport)
    par = piste.parallel_env(rules=sport)
    vec = piste.make_vec_env(2, 1, rules=sport)
    assert same_box(env.action_space, FENCING) and same_box(vec.action_space, FENCING)
    assert all(same_box(par.action_space(a), FENCING) for a in par.possible_agents)
    assert repr(env.action_space) == "Box(-2.0, 2.0, (10,), float32)"
    for e in (env, par, vec):
        e.close()
