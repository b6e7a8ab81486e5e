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
from collections.abc import Iterable
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from piste import _native
from piste.arguments import check_timeout, optional_timeout
from piste.envs.batch import BatchVecEnv
from piste.envs.ownership import thread_bound
from piste.errors import ConfigError

__all__ = ["ShmVecEnv"]


@thread_bound
class ShmVecEnv(BatchVecEnv):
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
        step_timeout = optional_timeout("step_timeout", step_timeout)
        if client is None:
            client = _native.ShmClient(name, side, check_timeout("timeout", timeout), ring)
        self._client = client
        self.meta: dict[str, Any] = json.loads(self._client.meta_json)
        self.name = name
        self.step_timeout = step_timeout
        self._request: int | None = None
        self._reset_done = False
        super().__init__(self.meta["n_envs"], side, self._client.obs_size, self._client.action_bounds)
        # who plays the other side, as this learner last set it (the engine applies it at each reset)
        self._opponent_names = [self.players[1 - self._side]] * self.num_envs
        self._pending: dict[int, str] = {}  # set, and played from the env's next reset on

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

    def set_opponent(self, opponent: str, env: int | Iterable[int] | None = None) -> None:
        """Who plays the other side (a built-in opponent's name or an actor file), from each env's next
        reset on; only where the other side is not a learner."""
        self._check_open()
        envs = [env] if env is None or isinstance(env, int) else list(env)
        for e in envs:
            self._client.set_opponent(str(opponent), e, self.step_timeout)
            for k in range(self.num_envs) if e is None else [e]:
                self._pending[k] = str(opponent)

    def opponent_of(self, env: int) -> str:
        return self._opponent_names[env]

    def _started(self, envs: Iterable[int]) -> None:
        """These envs began an episode: a newly set opponent plays from now on."""
        for e in envs:
            if int(e) in self._pending:
                self._opponent_names[int(e)] = self._pending.pop(int(e))

    def record_next_episode(self, env: int, path: object) -> None:
        raise ConfigError("a connected env does not record: the engine does (`piste serve --record FOLDER`)")

    # ---- VecEnv ----------------------------------------------------------------------------------

    def reset(self) -> np.ndarray:
        """Every env starts episode 0 of the seed given to `seed()` (once), else its next episode; with
        two learners, both reset together. A learner that attached to a running batch gets the current
        observations and resets nothing."""
        self._check_open()
        seed, self._next_seed = self._next_seed, None
        self._client.reset(seed, self.step_timeout)
        self._reset_done = True
        self._request = None
        self._started(range(self.num_envs))
        self.reset_infos = [{"opponent": self.opponent_of(e)} for e in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return self._client.views()["obs"]

    def step_async(self, actions: np.ndarray) -> None:
        self._check_open()
        if not self._reset_done:
            raise ConfigError("call reset() before step()")
        if self._request is not None:
            # Refused before anything is sent: the engine still counts one step in flight, so the
            # env stays usable (step_wait() receives the step already sent).
            raise ConfigError("step_async() was already called; call step_wait() before the next step_async()")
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
        ended = np.flatnonzero(dones)
        self._mark_ended(infos, ended, v["final_obs"], v["truncated"], v["terminated"])
        self._started(ended)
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
