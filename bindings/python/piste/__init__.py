"""piste: a deterministic physics arena for two-player competitive sports, for reinforcement learning.

The first sport is foil fencing. The rules of a sport are a text file (see docs/rules.md); the engine is
written in Rust and runs inside this process.
"""

from piste._native import MUJOCO_VERSION, VERSION as __version__
from piste.errors import ActionError, ConfigError, PisteError, PisteIOError, ReplayError, RulesError
from piste.sports import SPORTS, sport_path

__all__ = [
    "MUJOCO_VERSION",
    "SPORTS",
    "ActionError",
    "ConfigError",
    "PisteError",
    "PisteIOError",
    "ReplayError",
    "RulesError",
    "__version__",
    "sport_path",
]
