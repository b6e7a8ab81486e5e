"""`BatchVecEnv`: what piste's two stable-baselines3 VecEnvs share, the in-process one
(`piste.make_vec_env`) and the one served by an engine in another process (`piste.connect`).

Both play one side of a batch of matches. SB3's per-env plumbing (`get_attr`, `set_attr`,
`env_method`, `env_is_wrapped`, `seed`) goes through one handle per env, so the two answer the same
names the same way; a subclass says how to reach its engine (`opponent_of`, `set_opponent`,
`state_hashes`, `record_next_episode`) and steps it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from piste.arguments import Bounds, action_space, check_seed, check_side, observation_space
from piste.errors import ConfigError


class EnvHandle:
    """What `get_attr`, `set_attr` and `env_method` reach for one env of the batch."""

    def __init__(self, vec: BatchVecEnv, env: int) -> None:
        self._vec = vec
        self._env = env

    def __getattr__(self, name: str) -> Any:
        raise AttributeError(f"piste's envs have no attribute or method `{name}`")

    @property
    def opponent(self) -> str:
        return self._vec.opponent_of(self._env)

    @property
    def render_mode(self) -> None:
        return None

    @property
    def side(self) -> str:
        return self._vec.side

    @property
    def rules(self) -> str | None:
        return self._vec.rules

    @property
    def observation_space(self) -> Any:
        return self._vec.observation_space

    @property
    def action_space(self) -> Any:
        return self._vec.action_space

    def set_opponent(self, opponent: Any) -> None:
        self._vec.set_opponent(opponent, env=self._env)

    def state_hash(self) -> int:
        return self._vec.state_hashes()[self._env]

    def record_next_episode(self, path: str | os.PathLike[str]) -> None:
        self._vec.record_next_episode(self._env, path)


class BatchVecEnv(VecEnv):
    """One side of every match of a batch, as an SB3 VecEnv (see the module docs)."""

    #: the rule file the engine plays, where this process knows it
    rules: str | None = None

    def __init__(self, n_envs: int, side: str, obs_size: int, action_bounds: Bounds) -> None:
        """`obs_size` and `action_bounds` (each motor's control limits) are the sport's, as its engine
        reports them."""
        self._side = check_side(side)
        self.side = side
        self._next_seed: int | None = None
        self._closed = False
        super().__init__(n_envs, observation_space(obs_size), action_space(action_bounds))

    # ---- what a subclass provides ----------------------------------------------------------------

    def opponent_of(self, env: int) -> str:
        """The name of who plays the other side of env `env`."""
        raise NotImplementedError

    def set_opponent(self, opponent: Any, env: Any = None) -> None:
        raise NotImplementedError

    def state_hashes(self) -> list[int]:
        raise NotImplementedError

    def record_next_episode(self, env: int, path: str | os.PathLike[str]) -> None:
        raise NotImplementedError

    # ---- shared ----------------------------------------------------------------------------------

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """The seed of the next `reset()`: env k's episode i is then seeded by (seed, k, i)."""
        self._next_seed = seed = check_seed(seed)
        return [seed] * self.num_envs

    def _check_open(self) -> None:
        if self._closed:
            raise ConfigError("this VecEnv is closed")

    @staticmethod
    def _mark_ended(
        infos: list[dict[str, Any]], ended: np.ndarray, final: np.ndarray, truncated: np.ndarray, terminated: np.ndarray
    ) -> None:
        """SB3's keys in the infos of the envs whose episode ended this step (and reset within it)."""
        for e in ended:
            infos[e]["terminal_observation"] = final[e].copy()
            infos[e]["TimeLimit.truncated"] = bool(truncated[e]) and not bool(terminated[e])

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(EnvHandle(self, e), attr_name) for e in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if attr_name != "opponent":
            raise AttributeError(f"piste's envs have one settable attribute, `opponent`; not `{attr_name}`")
        self.set_opponent(value, env=list(self._get_indices(indices)))

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        return [
            getattr(EnvHandle(self, e), method_name)(*method_args, **method_kwargs) for e in self._get_indices(indices)
        ]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        # The engine reports `episode` in the infos as SB3's Monitor does (evaluate_policy relies on
        # it); there is no other wrapper.
        return [wrapper_class is Monitor for _ in self._get_indices(indices)]
