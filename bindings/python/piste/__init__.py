"""piste: a deterministic physics arena for two-player competitive sports, for reinforcement learning.

The first sport is foil fencing. The rules of a sport are a text file (see docs/rules.md); the engine is
written in Rust and runs inside this process.
"""

from piste._native import MUJOCO_VERSION, VERSION as __version__
from piste.errors import ActionError, ConfigError, PisteError, PisteIOError, ReplayError, RulesError
from piste.sports import SPORTS, sport_path
from piste.arena import Arena
from piste.env import FoilEnv
from piste.parallel import PisteParallelEnv, parallel_env
from piste.vec_env import PisteVecEnv, make_vec_env

import gymnasium as _gym

# Bumped whenever a change could change learning results.
ENV_ID = "piste/Foil-v0"
if ENV_ID not in _gym.registry:
    _gym.register(ENV_ID, entry_point="piste.env:FoilEnv")

__all__ = [
    "ENV_ID",
    "MUJOCO_VERSION",
    "SPORTS",
    "ActionError",
    "Arena",
    "ConfigError",
    "FoilEnv",
    "PisteError",
    "PisteIOError",
    "PisteParallelEnv",
    "PisteVecEnv",
    "ReplayError",
    "RulesError",
    "__version__",
    "make_vec_env",
    "parallel_env",
    "sport_path",
]
