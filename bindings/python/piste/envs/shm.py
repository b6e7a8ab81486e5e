"""`piste.connect`: a stable-baselines3 `VecEnv` served by a `piste serve` engine in another process,
through iceoryx2 shared memory (see docs/shm.md). The VecEnv itself is `piste.envs.shm.ShmVecEnv`
(module `piste.envs.shm_vec_env`).

This module imports nothing heavy: `connect` attaches to the engine first and imports
stable-baselines3 (and torch, which it imports) only once an engine has answered, so a `connect` to
an engine that is not there raises `piste.EngineGone` within its `timeout`, even in a fresh process.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from piste import _native
from piste.errors import ConfigError, EngineGone, PeerGone

if TYPE_CHECKING:
    from piste.envs.shm_vec_env import ShmVecEnv

__all__ = ["ShmVecEnv", "connect", "EngineGone", "PeerGone"]


def __getattr__(name: str) -> Any:
    if name == "ShmVecEnv":
        from piste.envs.shm_vec_env import ShmVecEnv

        return ShmVecEnv
    raise AttributeError(f"module 'piste.envs.shm' has no attribute {name!r}")


def connect(
    name: str, side: str = "left", timeout: float = 10.0, ring: int = 3, step_timeout: float | None = None
) -> ShmVecEnv:
    """Attaches to the `piste serve --name NAME` engine as the learner of `side`.

    Args:
        name: the engine's name (`--name`).
        side: "left" or "right"; the engine must have been started with that side played by a learner.
        timeout: seconds to wait for the engine to answer (it may still be starting), at most 1e6. Once
            it has, the first `connect` of a process also imports stable-baselines3, which is not counted.
        ring: results kept alive at once (1 to 4): an array returned by step t is valid until step t + ring.
        step_timeout: seconds a reset or step may wait for the engine, at most 1e6 (None: as long as the
            engine lives; with two learners, that includes waiting for the other one).

    Raises:
        ConfigError: a bad side or timeout.
        EngineGone: no engine of that name answered, or it stopped or died later.
    """
    if side not in ("left", "right"):
        raise ConfigError(f'side must be "left" or "right", not {side!r}')
    from piste.arguments import check_timeout, optional_timeout

    timeout = check_timeout("timeout", timeout)
    step_timeout = optional_timeout("step_timeout", step_timeout)
    client = _native.ShmClient(name, side, timeout, ring)
    try:
        from piste.envs.shm_vec_env import ShmVecEnv

        return ShmVecEnv(name, side, timeout, ring, step_timeout, client=client)
    except BaseException:
        client.close()
        raise
