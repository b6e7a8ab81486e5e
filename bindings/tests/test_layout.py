"""Every interface takes its observation and action sizes from the sport's engine (fencing's 60 and
10), and a size mismatch is a PisteError that names both sizes."""

from __future__ import annotations

import numpy as np
import pytest

import piste
from piste import _native
from piste.errors import ActionError, CheckpointError, PisteError

FOIL = str(piste.sport_path("foil"))


@pytest.mark.parametrize("sport", ["foil", "epee", "sabre", "foil_bout"])
def test_the_engine_reports_its_sports_sizes_and_every_space_is_built_from_them(sport: str) -> None:
    engine = _native.Engine(str(piste.sport_path(sport)), 2, 1, [], 0.0, "learner", "stationary")
    assert (engine.obs_size, engine.action_size) == (60, 10)
    assert engine.views(0)["obs"].shape == (2, 2, engine.obs_size)
    assert _native.Arena(str(piste.sport_path(sport))).action_size == engine.action_size
    env = piste.PisteEnv(rules=sport)
    assert env.observation_space.shape == (env.engine.obs_size,)
    assert env.action_space.shape == (env.engine.action_size,)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (60,)
    vec = piste.make_vec_env(2, 1, rules=sport)
    assert vec.observation_space.shape == (60,) and vec.action_space.shape == (10,)
    par = piste.parallel_env(rules=sport)
    assert all(par.action_space(a).shape == (10,) for a in par.possible_agents)
    for e in (env, vec, par):
        e.close()


def test_an_action_of_another_size_names_both_sizes() -> None:
    env = piste.PisteEnv(rules="foil")
    env.reset(seed=0)
    with pytest.raises(ActionError, match=r"shape \(10,\); got \(8,\)"):
        env.step(np.zeros(8, np.float32))
    engine = env.engine
    with pytest.raises(ActionError, match=r"shape \(1, 10\); got \[1, 8\]"):
        engine.step(np.zeros((1, 8)), np.zeros((1, 10)))
    with pytest.raises(ActionError, match="must hold 10 values, not 8"):
        _native.Arena(FOIL).step_controls(np.zeros(8), np.zeros(10))


def test_a_python_opponent_returning_another_size_is_a_piste_error_naming_both() -> None:
    env = piste.PisteEnv(rules="foil", opponent=lambda obs: np.zeros((len(obs), 8)))
    env.reset(seed=0)
    with pytest.raises(ActionError, match=r"must return actions of shape \(1, 10\) .* it returned \(1, 8\)") as e:
        env.step(np.zeros(10, np.float32))
    assert isinstance(e.value, PisteError)


def test_an_actor_file_of_another_size_is_refused_when_it_is_given_a_side(tmp_path) -> None:
    from piste.actor_file import CLIP, DENSE, network_bytes

    path = tmp_path / "small.piste-actor"
    ops = [(DENSE, (np.ones((2, 3), np.float32), np.zeros(2, np.float32)))]
    path.write_bytes(network_bytes(ops, 3, -np.ones(2), np.ones(2), CLIP, {"format": "piste-actor"}))
    assert _native.actor_sizes(str(path)) == (3, 2)
    with pytest.raises(CheckpointError, match="3 observations to 2 actions; a foil player has 60 observations and 10"):
        _native.Engine(FOIL, 1, 1, [], 0.0, "learner", str(path))
    engine = _native.Engine(FOIL, 1, 1, [], 0.0, "learner", "stationary")
    with pytest.raises(CheckpointError, match="a foil player has 60 observations and 10 controls"):
        engine.set_opponent("right", str(path))
    with pytest.raises(CheckpointError, match="built-in opponent"):
        _native.actor_sizes("lunge")
