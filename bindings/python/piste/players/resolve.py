"""Who plays a side, as a user names it: the one place a name becomes what the engine plays.

The built-in opponents are the engine's own list (Rust `piste_sim::BUILT_IN_POLICIES`), read from
the native module; unknown names are refused with the engine's own message.
"""

from __future__ import annotations

import os
from pathlib import Path

from piste import _native
from piste.actor_file import is_actor_file
from piste.players.actor import actor_for_checkpoint, probe_actor

#: The built-in opponents, as the engine names them: stationary, random, lunge, retreat, pusher.
BUILT_IN: tuple[str, ...] = tuple(_native.BUILT_IN_OPPONENTS)
#: The side a learner (Python) plays.
LEARNER = "learner"


def resolve_opponent(
    spec: str | os.PathLike[str], *, cache_dir: str | os.PathLike[str] | None = None, sampled: bool = False
) -> str:
    """What the engine is given for a player named by a user.

    A built-in name and `"learner"` come back unchanged, as does an actor file's path. A `.zip`
    stable-baselines3 checkpoint is exported to its actor file in piste's cache (keyed by the
    checkpoint's sha256 and the actor format version; `$PISTE_CACHE_DIR`, else
    `$XDG_CACHE_HOME/piste` or `~/.cache/piste`), or under `cache_dir` when given, never beside the
    checkpoint, only when that file is missing or was exported from different checkpoint bytes; the
    actor file's path is returned. With `sampled` (a player that samples its actions) an actor file
    exported before files held the action distribution (format version 1 or 2) is exported again.

    Raises:
        ConfigError: an unknown name (the engine's message, listing the built-in opponents).
        CheckpointError, PisteIOError: a checkpoint or actor file that cannot be used, as
            `piste.players.actor.export_actor` and the engine say.
    """
    s = os.fspath(spec)
    if s in BUILT_IN or s == LEARNER:
        return s
    p = Path(s)
    if is_actor_file(p):
        probe_actor(p)  # refuses an actor whose outputs are NaN before it plays
        return s
    if p.suffix == ".zip":
        return actor_for_checkpoint(p, cache_dir=cache_dir, sampled=sampled)
    _native.check_opponent(s)
    return s
