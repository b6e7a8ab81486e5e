"""Opponents: built-in names and Python callables, changes that wait for the next reset, and every
step's info naming who played."""

from __future__ import annotations

import numpy as np
import pytest

import piste
from _helpers import SHORT

ZERO = np.zeros((2, 10), np.float32)


def lunge_like(obs: np.ndarray) -> np.ndarray:
    """A Python opponent: push forward along the piste and extend the arm."""
    a = np.zeros((len(obs), 10), np.float32)
    a[:, 1] = 2.0
    a[:, 3] = 1.0
    return a


def test_a_change_waits_for_each_envs_next_reset() -> None:
    env = piste.make_vec_env(2, 1, seed=0, opponent="stationary", params=SHORT)
    ref = piste.make_vec_env(2, 1, seed=0, opponent="stationary", params=SHORT)
    env.reset()
    ref.reset()
    for t in range(1, 11):
        if t == 4:
            env.set_opponent("lunge")
        _, _, dones, infos = env.step(ZERO)
        ref.step(ZERO)
        # mid-episode nothing changed: same opponent named, same physics as the run without a change
        assert [i["opponent"] for i in infos] == ["stationary", "stationary"], t
        assert env.state_hashes() == ref.state_hashes() or dones.all()
    assert dones.all()
    assert env.get_attr("opponent") == ["lunge", "lunge"]
    _, _, _, infos = env.step(ZERO)
    assert [i["opponent"] for i in infos] == ["lunge", "lunge"]


def test_a_change_for_one_env_leaves_the_others() -> None:
    env = piste.make_vec_env(3, 1, seed=0, opponent="stationary", params=SHORT)
    env.reset()
    env.set_opponent("retreat", env=1)
    env.reset()
    _, _, _, infos = env.step(np.zeros((3, 10), np.float32))
    assert [i["opponent"] for i in infos] == ["stationary", "retreat", "stationary"]


def test_a_python_callable_is_called_per_step_with_the_batch() -> None:
    calls: list[tuple[int, ...]] = []

    def policy(obs: np.ndarray) -> np.ndarray:
        calls.append(obs.shape)
        return lunge_like(obs)

    env = piste.make_vec_env(3, 1, seed=0, opponent=policy, params={"time_limit": 40})
    env.reset()
    for _ in range(5):
        _, _, _, infos = env.step(np.zeros((3, 10), np.float32))
    assert calls == [(3, 60)] * 5
    assert {i["opponent"] for i in infos} == {
        "python:test_a_python_callable_is_called_per_step_with_the_batch.<locals>.policy"
    }


def test_a_python_opponent_plays_as_the_same_built_in_would() -> None:
    # The opponent's own observation goes in, its actions drive the other fencer: a callable that
    # replays what the engine's `stationary` does (zeros) gives the same bits; a moving one does not.
    stationary = piste.make_vec_env(2, 1, seed=1, opponent="stationary", random_init=0.1)
    python_zero = piste.make_vec_env(2, 1, seed=1, opponent=lambda o: np.zeros((len(o), 10)), random_init=0.1)
    python_move = piste.make_vec_env(2, 1, seed=1, opponent=lunge_like, random_init=0.1)
    for e in (stationary, python_zero, python_move):
        e.reset()
        for _ in range(20):
            e.step(ZERO)
    assert stationary.state_hashes() == python_zero.state_hashes()
    assert stationary.state_hashes() != python_move.state_hashes()


def test_the_callable_sees_the_opponents_own_frame() -> None:
    seen: list[np.ndarray] = []

    def spy(obs: np.ndarray) -> np.ndarray:
        seen.append(obs.copy())
        return np.zeros((len(obs), 10))

    env = piste.PisteEnv(opponent=spy, side="left", random_init=0.1)
    env.reset(seed=2)
    env.step(np.zeros(10, np.float32))
    env.step(np.zeros(10, np.float32))
    # the second call saw the right fencer's observation of the first step, not the left's
    previous = env.engine.views((env._slot - 1) % env.engine.ring)["obs"][0]
    np.testing.assert_array_equal(seen[1][0], previous[1])
    assert not np.array_equal(previous[0], previous[1])
    assert seen[0].shape == (1, 60) and not np.array_equal(seen[0], seen[1])


def test_switching_between_python_and_built_in_opponents_at_resets() -> None:
    env = piste.PisteEnv(opponent="stationary", params=SHORT)
    env.reset(seed=0)
    env.set_opponent(lunge_like)
    _, _, _, _, info = env.step(np.zeros(10, np.float32))
    assert info["opponent"] == "stationary"
    _, info = env.reset()
    assert info["opponent"] == "python:lunge_like" == env.opponent
    _, _, _, _, info = env.step(np.zeros(10, np.float32))
    assert info["opponent"] == "python:lunge_like"
    env.set_opponent("retreat")
    _, _, _, _, info = env.step(np.zeros(10, np.float32))
    assert info["opponent"] == "python:lunge_like"
    env.reset()
    _, _, _, _, info = env.step(np.zeros(10, np.float32))
    assert info["opponent"] == "retreat"


def test_the_terminal_step_names_who_played_it() -> None:
    # The engine resets a finished env within the step and applies a pending change there; the
    # episode's last info still names the opponent that played the episode.
    env = piste.make_vec_env(1, 1, seed=0, opponent="stationary", params=SHORT)
    py = piste.make_vec_env(1, 1, seed=0, opponent=lunge_like, params=SHORT)
    for e, new in ((env, "random"), (py, "lunge")):
        e.reset()
        first = e.get_attr("opponent")[0]
        e.set_opponent(new)
        for _ in range(10):
            _, _, dones, infos = e.step(np.zeros((1, 10), np.float32))
            assert infos[0]["opponent"] == first
        assert dones[0]
        _, _, _, infos = e.step(np.zeros((1, 10), np.float32))
        assert infos[0]["opponent"] == new


def test_a_python_opponent_returning_the_wrong_shape_is_an_action_error() -> None:
    env = piste.make_vec_env(2, 1, seed=0, opponent=lambda o: np.zeros((1, 10)))
    env.reset()
    with pytest.raises(piste.ActionError, match=r"\(2, 10\)"):
        env.step(ZERO)
    bad = piste.make_vec_env(2, 1, seed=0, opponent=lambda o: np.full((2, 10), np.nan))
    bad.reset()
    with pytest.raises(piste.ActionError, match="finite"):
        bad.step(ZERO)
