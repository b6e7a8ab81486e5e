"""piste: a deterministic physics arena for two-player competitive sports, for reinforcement learning.

The first sport is foil fencing. The rules of a sport are a text file (see docs/rules.md); the engine is
written in Rust and runs inside this process.

The interfaces that need Gymnasium, PettingZoo or stable-baselines3 (and so torch) load on first use,
so `import piste` and the `piste` command stay quick.
"""

from __future__ import annotations

import importlib
from typing import Any

import gymnasium as _gym

from piste._native import MUJOCO_VERSION
from piste._native import VERSION as __version__
from piste.errors import (
    ActionError,
    CheckpointError,
    ConfigError,
    EngineGone,
    ModelError,
    PeerGone,
    PisteError,
    PisteIOError,
    ReplayError,
    RulesError,
    RulesWarning,
)
from piste.shipped import SPORTS, sport_path

# Bumped whenever a change could change learning results. The env plays whatever sport its rules say.
ENV_ID = "piste/Match-v0"
if ENV_ID not in _gym.registry:
    _gym.register(ENV_ID, entry_point="piste.envs.single:from_gym")

_LAZY = {
    "Arena": "piste.envs.arena",
    "PisteEnv": "piste.envs.single",
    "PisteParallelEnv": "piste.envs.parallel",
    "parallel_env": "piste.envs.parallel",
    "PisteVecEnv": "piste.envs.vector",
    "make_vec_env": "piste.envs.vector",
    "export_actor": "piste.players.actor",
    "connect": "piste.envs.shm",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'piste' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "ENV_ID",
    "MUJOCO_VERSION",
    "SPORTS",
    "ActionError",
    "Arena",
    "CheckpointError",
    "ConfigError",
    "EngineGone",
    "ModelError",
    "PisteEnv",
    "PeerGone",
    "PisteError",
    "PisteIOError",
    "PisteParallelEnv",
    "PisteVecEnv",
    "ReplayError",
    "RulesError",
    "RulesWarning",
    "__version__",
    "export_actor",
    "make_vec_env",
    "parallel_env",
    "sport_path",
]
