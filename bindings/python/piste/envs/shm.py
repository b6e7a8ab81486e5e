"""`piste.connect`: a stable-baselines3 `VecEnv` served by a `piste serve` engine in another process,
through iceoryx2 shared memory (see docs/shm.md). The VecEnv itself is `piste.envs.shm.ShmVecEnv`
(module `piste.envs.shm_vec_env`).

`serve_and_connect` starts an engine process of its own first (a scenario's `shm` backend).

This module imports nothing heavy: `connect` attaches to the engine first and imports
stable-baselines3 (and torch, which it imports) only once an engine has answered, so a `connect` to
an engine that is not there raises `piste.EngineGone` within its `timeout`, even in a fresh process.
"""

from __future__ import annotations

import os
import sys
from typing import TYPE_CHECKING, Any

from piste import _native
from piste.errors import ConfigError, EngineGone, PeerGone, PisteError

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


def engine_command() -> list[str]:
    """How to start an engine process: $PISTE_ENGINE when set (an engine command of your own), else
    this interpreter running `piste.serve`, which is what the installed `piste-engine` runs."""
    env = os.environ.get("PISTE_ENGINE")
    return [env] if env else [sys.executable, "-m", "piste.serve"]


def serve_and_connect(
    *,
    rules: str,
    n_envs: int,
    threads: int,
    seed: int,
    params: dict[str, float],
    random_init: float,
    max_episode_steps: int | None,
    side: str = "left",
    opponent: str = "stationary",
    timeout: float = 60.0,
    rules_seed: int | None = None,
):
    """Starts a private engine process for one learner and connects to it: the `shm` backend of a
    scenario. Closing the returned VecEnv stops the engine. The engine exits by itself if this
    process dies (`--on-learner-death exit`), so nothing is left running."""
    import subprocess
    import tempfile
    import uuid

    name = f"run-{os.getpid()}-{uuid.uuid4().hex[:12]}"
    a = [
        *engine_command(),
        "--rules",
        str(rules),
        "--name",
        name,
        "--n-envs",
        str(n_envs),
        "--threads",
        str(threads),
        "--seed",
        str(seed),
        "--left",
        "learner" if side == "left" else opponent,
        "--right",
        "learner" if side == "right" else opponent,
        "--random-init",
        repr(float(random_init)),
        "--attach-timeout",
        str(timeout),
        "--on-learner-death",
        "exit",
    ]
    for k, v in params.items():
        a += ["--set", f"{k}={float(v)!r}"]
    if max_episode_steps:
        a += ["--max-episode-steps", str(max_episode_steps)]
    if rules_seed is not None:
        a += ["--rules-seed", str(rules_seed)]
    # The engine's own messages (attach, detach) are not the run's output; they are kept aside and
    # shown only if the engine fails to come up.
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(a, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log)
    try:
        env = connect(name, side=side, timeout=timeout)
    except BaseException as e:
        proc.terminate()
        proc.wait(10)
        log.seek(0)
        said = log.read().decode(errors="replace").strip()
        if said and isinstance(e, PisteError):
            raise type(e)(f"{e}\nthe engine said:\n{said}") from None
        raise
    finally:
        log.close()
    env.own_engine(proc)
    return env
