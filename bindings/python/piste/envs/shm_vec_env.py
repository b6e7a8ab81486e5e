"""`piste.envs.shm.ShmVecEnv`: the stable-baselines3 `VecEnv` that `piste.connect` returns, one side of
every match of a `piste serve` engine in another process (see docs/shm.md).

Observations, rewards and flags are read-only numpy views of the engine's shared-memory sample; actions
are written straight into a loaned sample. How long a returned array stays valid: the client keeps the
last `ring` results (default 3) alive, so the arrays of step t stay valid and unchanged until step
t + ring has been received (SB3 reads the previous step's arrays after the next step returns). Copy an
array to keep it longer. `terminal_observation` in an info is always a copy. After `close()` every
shared-memory resource of the learner is released; arrays still alive keep what they showed.

An engine that stops or dies raises `piste.EngineGone` within about a second; with two learners, the
other learner's death raises `piste.PeerGone`; nothing waits forever.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from piste import _native
from piste._config import action_space, check_seed, observation_space
from piste.envs.ownership import thread_bound
from piste.errors import ConfigError

__all__ = ["ShmVecEnv"]


@thread_bound
class ShmVecEnv(VecEnv):
    """One side of every match of a `piste serve` engine, played by this process.

    Spaces, rewards, episode ends and infos are those of `piste.make_vec_env`; with two learners
    (`--left learner --right learner`), each step happens once both sides' actions have arrived.

    Build it with `piste.connect`.
    """

    def __init__(
        self,
        name: str,
        side: str = "left",
        timeout: float = 10.0,
        ring: int = 3,
        step_timeout: float | None = None,
        client: _native.ShmClient | None = None,
    ) -> None:
        if side not in ("left", "right"):
            raise ConfigError(f'side must be "left" or "right", not {side!r}')
        self._client = client if client is not None else _native.ShmClient(name, side, timeout, ring)
        self.meta: dict[str, Any] = json.loads(self._client.meta_json)
        self.name = name
        self.side = side
        self._side = 0 if side == "left" else 1
        self.step_timeout = step_timeout
        self._request: int | None = None
        self._next_seed: int | None = None
        self._reset_done = False
        self._closed = False
        super().__init__(self.meta["n_envs"], observation_space(), action_space())

    @property
    def term_names(self) -> list[str]:
        return list(self.meta["term_names"])

    @property
    def players(self) -> tuple[str, str]:
        """Who plays (left, right): "learner" or the opponent's name as the engine was started."""
        return tuple(self.meta["players"])

    def state_hashes(self) -> list[int]:
        """Each env's state hash, as the in-process VecEnv's."""
        self._check_open()
        return self._client.state_hashes(self.step_timeout)

    def set_opponent(self, opponent: str, env: int | None = None) -> None:
        """Who plays the other side (a built-in opponent's name or an actor file), from each env's next
        reset on; only where the other side is not a learner."""
        self._check_open()
        self._client.set_opponent(str(opponent), env, self.step_timeout)

    # ---- VecEnv ----------------------------------------------------------------------------------

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        self._next_seed = seed = check_seed(seed)
        return [seed] * self.num_envs

    def reset(self) -> np.ndarray:
        """Every env starts episode 0 of the seed given to `seed()` (once), else its next episode; with
        two learners, both reset together. A learner that attached to a running batch gets the current
        observations and resets nothing."""
        self._check_open()
        seed, self._next_seed = self._next_seed, None
        self._client.reset(seed, self.step_timeout)
        self._reset_done = True
        self._request = None
        self.reset_infos = [{"opponent": self.players[1 - self._side]} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return self._client.views()["obs"]

    def step_async(self, actions: np.ndarray) -> None:
        self._check_open()
        if not self._reset_done:
            raise ConfigError("call reset() before step()")
        self._request = self._client.step_send(np.asarray(actions))

    def step_wait(self) -> VecEnvStepReturn:
        self._check_open()
        if self._request is None:
            raise ConfigError("step_wait() needs a step_async(actions) first")
        request, self._request = self._request, None
        self._client.step_recv(request, self.step_timeout)
        v = self._client.views()
        dones = np.logical_or(v["terminated"], v["truncated"])
        infos = self._client.infos()
        for e in np.flatnonzero(dones):
            infos[e]["terminal_observation"] = v["final_obs"][e].copy()
            infos[e]["TimeLimit.truncated"] = bool(v["truncated"][e]) and not bool(v["terminated"][e])
        return v["obs"], v["rewards"], dones, infos

    def own_engine(self, process) -> None:
        """Makes this VecEnv responsible for the engine process it is connected to: `close()` stops it."""
        self._engine_process = process

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._client.close()
            proc = getattr(self, "_engine_process", None)
            if proc is not None:
                proc.terminate()
                try:
                    proc.wait(10)
                except Exception:  # noqa: BLE001 (a stuck engine is killed rather than left behind)
                    proc.kill()
                    proc.wait(10)

    def _check_open(self) -> None:
        if self._closed:
            raise ConfigError("this VecEnv is closed")

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        values = {
            "render_mode": None,
            "side": self.side,
            "observation_space": self.observation_space,
            "action_space": self.action_space,
        }
        if attr_name not in values:
            raise AttributeError(f"a connected env has no attribute `{attr_name}`")
        return [values[attr_name] for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if attr_name != "opponent":
            raise AttributeError(f"a connected env has one settable attribute, `opponent`; not `{attr_name}`")
        for e in self._get_indices(indices):
            self.set_opponent(value, env=e)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        if method_name == "set_opponent":
            envs = list(self._get_indices(indices))
            for e in envs:
                self.set_opponent(*method_args, **{**method_kwargs, "env": e})
            return [None] * len(envs)
        raise AttributeError(f"a connected env has no method `{method_name}`")

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        # The engine reports `episode` in the infos as SB3's Monitor does.
        return [wrapper_class is Monitor for _ in self._get_indices(indices)]

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices
