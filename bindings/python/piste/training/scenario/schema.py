"""The keys a scenario file may hold: each key's kind (what values it takes) and its default.

`SCHEMA` is the single source of the keys, their kinds and their defaults; docs/scenarios.md documents
every one. A kind checks a value and returns it (converted) or records a problem and returns None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from piste.errors import did_you_mean
from piste.training.algorithms import ALGORITHMS

if TYPE_CHECKING:
    from piste.training.scenario.checker import Checker

#: A key without a default: the file must give it.
REQUIRED: Any = object()
#: Far above any real scenario (a few kilobytes, a few hundred keys): a file past them is refused
#: before it is parsed.
MAX_FILE_BYTES = 1 << 20
MAX_KEYS = 20_000


def describe(v: Any) -> str:
    """A value as a message names it: its TOML kind and (the start of) its text."""
    kind = {
        bool: "a boolean",
        int: "a whole number",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "a table",
    }.get(type(v), type(v).__name__)
    text = repr(v)
    return f"{kind} ({text if len(text) < 40 else text[:37] + '...'})"


def _finite_number(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)


class Kind(Protocol):
    def check(self, ck: Checker, path: tuple, v: Any) -> Any: ...


@dataclass(frozen=True)
class _Simple:
    """A kind that either accepts a value as it is or names what it expected."""

    expected: str
    accepts: Any  # Callable[[Any], bool]

    def check(self, ck: Checker, path: tuple, v: Any) -> Any:
        if self.accepts(v):
            return v
        ck.add(path, f"expected {self.expected}, not {describe(v)}")
        return None


class _Count:
    """A whole number >= 0 (steps, episodes, envs)."""

    def check(self, ck: Checker, path: tuple, v: Any) -> Any:
        if isinstance(v, bool) or not isinstance(v, int):
            ck.add(path, f"expected a whole number, not {describe(v)}")
            return None
        if v < 0:
            ck.add(path, f"expected a number >= 0, not {v}")
            return None
        return v


class _Number:
    def check(self, ck: Checker, path: tuple, v: Any) -> Any:
        if not _finite_number(v):
            ck.add(path, f"expected a finite number, not {describe(v)}")
            return None
        return float(v)


class _Names:
    """A list of strings; one string stands for a list of one."""

    def check(self, ck: Checker, path: tuple, v: Any) -> Any:
        if isinstance(v, str):
            v = [v]
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            ck.add(path, f"expected a list of strings, not {describe(v)}")
            return None
        return v


class _Params:
    """A table of rule-file parameter = number."""

    def check(self, ck: Checker, path: tuple, v: Any) -> Any:
        if not isinstance(v, dict):
            ck.add(path, f"expected a table of parameter = number, not {describe(v)}")
            return None
        out = {}
        for k, x in v.items():
            if _finite_number(x):
                out[k] = float(x)
            else:
                ck.add(path + (k,), f"expected a finite number, not {describe(x)}")
        return out


@dataclass(frozen=True)
class Choice:
    """One of a few names."""

    names: tuple[str, ...]

    def check(self, ck: Checker, path: tuple, v: Any) -> Any:
        listed = ", ".join(map(repr, self.names))
        if not isinstance(v, str):
            ck.add(path, f"expected one of {listed}, not {describe(v)}")
            return None
        if v not in self.names:
            ck.add(path, f"{v!r} is not one of {listed}{did_you_mean(v, self.names, cutoff=0.5)}")
            return None
        return v


class _RatePoints:
    """A learning-rate schedule's points: [[fraction, rate], ...], fractions from 0 to 1 in increasing
    order, rates finite and > 0."""

    def check(self, ck: Checker, path: tuple, v: Any) -> Any:
        if not isinstance(v, list) or not v or len(v) > 1000:
            ck.add(path, f"expected a list of 1 to 1000 [fraction, rate] pairs, not {describe(v)}")
            return None
        out: list[list[float]] = []
        for i, pair in enumerate(v):
            if not (isinstance(pair, list) and len(pair) == 2 and all(_finite_number(x) for x in pair)):
                ck.add(path + (i,), f"expected a [fraction, rate] pair of numbers, not {describe(pair)}")
                return None
            f, r = float(pair[0]), float(pair[1])
            if not 0.0 <= f <= 1.0:
                ck.add(path + (i,), f"the fraction of training {f} is not between 0 and 1")
                return None
            if out and f <= out[-1][0]:
                ck.add(path + (i,), f"the fractions must increase: {f} comes after {out[-1][0]}")
                return None
            if r <= 0.0:
                ck.add(path + (i,), f"a learning rate must be > 0, not {r}")
                return None
            out.append([f, r])
        return out


class Opponent:
    """A stage's opponent: checked in `fill` once every stage's name is known."""

    def check(self, ck: Checker, path: tuple, v: Any) -> Any:
        return v


STR: Kind = _Simple("a string", lambda v: isinstance(v, str))
TABLE: Kind = _Simple("a table", lambda v: isinstance(v, dict))
WIDTHS: Kind = _Simple(
    "a list of layer widths (whole numbers >= 1)",
    lambda v: isinstance(v, list) and all(isinstance(x, int) and not isinstance(x, bool) and x > 0 for x in v),
)
COUNT: Kind = _Count()
NUMBER: Kind = _Number()
NAMES: Kind = _Names()
PARAMS: Kind = _Params()
RATE_POINTS: Kind = _RatePoints()
OPPONENT: Kind = Opponent()
SAMPLE = Choice(("none", "a", "b", "both"))


@dataclass(frozen=True)
class Key:
    kind: Kind
    #: REQUIRED: the file must give it; None: absent unless given.
    default: Any


SCHEMA: dict[str, dict[str, Key]] = {
    "scenario": {
        "name": Key(STR, None),  # default: the file's stem
        "description": Key(STR, ""),
        "reproduces": Key(STR, ""),
        "seed": Key(COUNT, 0),
    },
    "env": {
        "rules": Key(STR, "foil"),
        "params": Key(PARAMS, {}),
        "n_envs": Key(COUNT, 8),
        "threads": Key(COUNT, 1),
        "backend": Key(Choice(("inproc", "shm")), "inproc"),
        "random_init": Key(NUMBER, 0.0),
        "max_episode_steps": Key(COUNT, 0),
        # The seed of the rule file's own draws, apart from the scenario's (absent unless given).
        "rules_seed": Key(COUNT, None),
    },
    "learner": {
        "algorithm": Key(Choice(ALGORITHMS), "PPO"),
        "device": Key(Choice(("cpu", "cuda", "auto")), "cpu"),
        "policy_net": Key(WIDTHS, None),  # default: Table 1 for the algorithm
        "value_net": Key(WIDTHS, None),
        "activation": Key(Choice(("tanh", "relu")), None),
        "learning_rate": Key(NUMBER, None),
        "lr_schedule": Key(Choice(("constant", "linear", "piecewise")), "constant"),
        "lr_final": Key(NUMBER, 0.0),
        # `piecewise`: the rate through these [fraction, rate] points (absent unless given).
        "lr_points": Key(RATE_POINTS, None),
        "lr_interpolation": Key(Choice(("linear", "exponential")), None),
        # Held for blocks of this many learner steps (0 or absent: updated at every rollout end).
        "lr_every": Key(COUNT, None),
        # The learner steps that fraction 1 stands for (0 or absent: the learner's life).
        "lr_horizon": Key(COUNT, None),
        "hyperparameters": Key(TABLE, {}),
    },
    "metrics": {
        "window": Key(COUNT, 100),
        "every": Key(COUNT, 10_000),
    },
    "report": {
        # Replays recorded at each stage's end (learner against the stage's opponent), and of the
        # first matches of each half of every final evaluation; 0: none. Not scaled by --steps-scale.
        "replays_per_stage": Key(COUNT, 2),
        # Video clips rendered from a stage's replays (at most replays_per_stage; default 1, 0 when
        # replays_per_stage is 0).
        "clips_per_stage": Key(COUNT, 1),
    },
    "stage": {
        "name": Key(STR, REQUIRED),
        "steps": Key(COUNT, REQUIRED),
        "opponent": Key(OPPONENT, REQUIRED),
        "learner": Key(Choice(("continue", "fresh")), "continue"),
        "checkpoint_every": Key(COUNT, 0),
        "eval_every": Key(COUNT, 0),
        "eval_episodes": Key(COUNT, 100),
        "eval_against": Key(NAMES, ["stationary"]),
    },
    "evaluation": {
        "name": Key(STR, None),
        "a": Key(STR, "learner"),
        "b": Key(STR, "stationary"),
        "episodes": Key(COUNT, 200),
        "seed": Key(COUNT, None),  # default: the scenario's seed
        # Who samples its actions from its policy's distribution (absent: "none", both deterministic).
        "sample": Key(SAMPLE, None),
    },
    "cross_evaluation": {
        "name": Key(STR, None),
        "a": Key(COUNT, REQUIRED),
        "b": Key(COUNT, REQUIRED),
        "episodes": Key(COUNT, 200),
        "sample": Key(SAMPLE, None),
    },
}
#: The file's top level: each section is one table, a list of tables ([[stage]]), or the grid.
TOP = {
    "scenario": "table",
    "env": "table",
    "learner": "table",
    "metrics": "table",
    "report": "table",
    "stage": "list",
    "evaluation": "list",
    "cross_evaluation": "list",
    "grid": "grid",
}
OPPONENT_KEYS = {"kind": None, "refresh_every": 100_000, "start": "learner", "members": None}
MEMBER_KEYS = ("opponent", "weight")
#: Step counts that `--steps-scale` multiplies (episode counts too).
SCALED = {
    "stage": ("steps", "checkpoint_every", "eval_every", "eval_episodes"),
    "evaluation": ("episodes",),
    "cross_evaluation": ("episodes",),
    "metrics": ("every", "window"),
    "learner": ("lr_every", "lr_horizon"),
}
#: The fewest episodes `--steps-scale` leaves in `metrics.window` (a scenario's own smaller window
#: stays): a window of 2 episodes makes the outcome curves square waves between 0, 0.5 and 1.
MIN_SCALED_WINDOW = 10
#: Hyperparameters that count steps: `--steps-scale` scales them with every other step count.
SCALED_HYPERPARAMETERS = ("n_steps", "learning_starts")  # batch_size: clamped to the rollout
