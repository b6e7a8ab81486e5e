"""The arguments every piste interface shares (rules, params, side, opponent), checked once, in the
user's terms, before the native engine sees them."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Mapping
from typing import Any, Union

import numpy as np
from gymnasium import spaces

from piste import _native
from piste.errors import ConfigError
from piste.limits import MAX_RANDOM_INIT, MAX_TIMEOUT_S
from piste.players.resolve import BUILT_IN
from piste.shipped import sport_path

SIDES = ("left", "right")

#: A batch policy: observations (N, obs_size) float32 -> actions (N, action_size), the sport's sizes
#: (fencing's: 60 and 10).
BatchPolicy = Callable[[np.ndarray], np.ndarray]
#: Who plays the other side: a built-in opponent's name (or whatever else the engine resolves from a
#: string, such as a checkpoint's path), or a Python callable.
Opponent = Union[str, "os.PathLike[str]", BatchPolicy]
Params = Mapping[str, float] | Iterable[tuple[str, float]] | None


#: One player's control limits per motor, (lows, highs), as the engine reports them
#: (`Engine.action_bounds`, `Arena.action_bounds`, `ShmClient.action_bounds`).
Bounds = tuple[list[float], list[float]]


def action_space(bounds: Bounds) -> spaces.Box:
    """One float32 control per motor of the sport's player, each within its motor's control range
    (fencing: 10 in [-2, 2]; sumo: 8 in [-1, 1]); the engine clamps values outside it."""
    low, high = (np.asarray(b, np.float32) for b in bounds)
    return spaces.Box(low, high, low.shape, np.float32)


def observation_space(size: int) -> spaces.Box:
    """`size` unbounded float32 features (the sport's `Engine.obs_size`; fencing: 60), in the
    player's own frame (docs/observation.md)."""
    return spaces.Box(-np.inf, np.inf, (size,), np.float32)


def rules_path(rules: str | os.PathLike[str]) -> str:
    return str(sport_path(rules))


def params_list(params: Params) -> list[tuple[str, float]]:
    """Parameter overrides as (name, value) pairs, from a mapping or a sequence of pairs."""
    if params is None:
        return []
    items = params.items() if isinstance(params, Mapping) else params
    out = []
    for item in items:
        try:
            name, value = item
        except (TypeError, ValueError):
            raise ConfigError(
                f"params must be a mapping of name to number or (name, value) pairs, not {item!r}"
            ) from None
        if not isinstance(name, str):
            raise ConfigError(f"a parameter's name is a string, not {name!r}")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"parameter `{name}` must be a number, not {value!r}") from None
        if not math.isfinite(v):
            raise ConfigError(f"parameter `{name}` must be finite, not {value!r}")
        out.append((name, v))
    return out


def check_side(side: str) -> int:
    """The index of a side in the engine's arrays (0 left, 1 right)."""
    if side not in SIDES:
        raise ConfigError(f'side must be "left" or "right", not {side!r}')
    return SIDES.index(side)


def engine_name(opponent: Opponent) -> str:
    """What the engine is told plays a side: "learner" for a Python callable, else the opponent's name."""
    if isinstance(opponent, (str, os.PathLike)):
        # An SB3 .zip becomes its exported actor file (exported once, again only when the zip changes).
        from piste.players.resolve import resolve_opponent

        return resolve_opponent(opponent)
    if callable(opponent):
        return "learner"
    raise ConfigError(
        f"an opponent is a built-in opponent's name ({', '.join(BUILT_IN)}), a checkpoint's "
        f"path, or a callable from observations (N, obs_size) to actions (N, action_size); not {opponent!r}"
    )


def random_init_value(random_init: float) -> float:
    try:
        r = float(random_init)
    except (TypeError, ValueError):
        raise ConfigError(f"random_init must be a number, not {random_init!r}") from None
    if not (r >= 0.0 and math.isfinite(r)):
        raise ConfigError(f"random_init must be a finite number >= 0, not {random_init!r}")
    if r > MAX_RANDOM_INIT:
        raise ConfigError(
            f"random_init = {random_init!r} is above the limit of {MAX_RANDOM_INIT} (start noise on joint states)"
        )
    return r


def check_timeout(name: str, seconds: Any) -> float:
    """A wait in seconds as the engine takes it: finite, >= 0 and at most MAX_TIMEOUT_S."""
    try:
        t = float(seconds)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number of seconds, not {seconds!r}") from None
    if not (t >= 0.0 and math.isfinite(t)):
        raise ConfigError(f"{name} must be a finite number of seconds >= 0, not {seconds!r}")
    if t > MAX_TIMEOUT_S:
        raise ConfigError(f"{name} = {seconds!r} is above the limit of {MAX_TIMEOUT_S:g} seconds")
    return t


def optional_timeout(name: str, seconds: Any) -> float | None:
    """As `check_timeout`; None waits as long as the engine lives."""
    return None if seconds is None else check_timeout(name, seconds)


def check_seed(seed: Any, what: str = "a seed") -> int | None:
    """A seed as the engine takes it: None, or a whole number in [0, 2**64)."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise ConfigError(f"{what} is a whole number in [0, 2**64), not {seed!r}")
    return int(seed)


#: Each count's ceiling, far above real use (the engine's own for envs and threads).
BOUNDS = {"n_envs": _native.MAX_ENVS, "threads": _native.MAX_THREADS, "max_episode_steps": 10**9, "ring": 64}


def positive_int(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ConfigError(f"{name} must be a whole number >= 1, not {value!r}")
    bound = BOUNDS.get(name)
    if bound is not None and value > bound:
        raise ConfigError(f"{name} = {value} is above the limit of {bound}")
    return int(value)


def optional_steps(value: int | None) -> int | None:
    return None if value is None else positive_int("max_episode_steps", value)
