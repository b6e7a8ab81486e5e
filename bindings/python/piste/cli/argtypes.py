"""Argument types shared by the `piste` subcommands: each turns a command-line value into a checked
number or says, in argparse's words, what is wrong with it.

Every whole-number option has a ceiling, said in its error: the engine takes 64-bit counts, and a
value past them would otherwise fail inside the native call instead of here, with one message for
any size."""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from piste import limits
from piste.errors import did_you_mean

#: The help of the options every command that plays matches shares, in one wording.
SET = "overrides a rule parameter, as often as needed (`--set time_limit=500`)"
BATCH = "matches played at once in one batch (the results do not depend on it)"
THREADS = "threads stepping the batch (the results do not depend on it)"
RANDOM_INIT = "start noise U(-r, r) on joint states"

_DIGITS = re.compile(r"\s*[+-]?\d+\s*")


def _shown(value: str) -> str:
    """The value as an error message shows it: a number of thousands of digits is shortened."""
    v = value.strip()
    return v if len(v) <= 40 else f"{v[:20]}...({len(v)} digits)"


def _whole(value: str) -> int | None:
    """The whole number `value` says, or None when it has more digits than Python converts (far past
    any ceiling)."""
    try:
        return int(value)
    except ValueError:
        if _DIGITS.fullmatch(value):
            return None
        raise argparse.ArgumentTypeError(f"expected a whole number, not {_shown(value)!r}") from None


def _below(value: str, n: int | None, minimum: int) -> bool:
    """Whether `value` is below `minimum` (one too long to convert is, when it is negative)."""
    return value.strip().startswith("-") if n is None else n < minimum


def count(minimum: int, limit: int, what: str) -> Callable[[str], int]:
    """A type for whole numbers in [minimum, limit]; `what` names what the limit counts."""

    def parse(value: str) -> int:
        n = _whole(value)
        if _below(value, n, minimum):
            raise argparse.ArgumentTypeError(f"expected a number >= {minimum}, not {_shown(value)}")
        if n is None or n > limit:
            raise argparse.ArgumentTypeError(f"{_shown(value)} is above the limit of {limit} {what}")
        return n

    parse.__name__ = f"whole number in [{minimum}, {limit}]"
    parse.limit = limit  # type: ignore[attr-defined]  # read by the tests that check every option
    return parse


#: A count of something unbounded in itself (a step, an index): the largest the engine's 64-bit
#: counts hold.
WHOLE_LIMIT = 2**63 - 1
non_negative_int = count(0, WHOLE_LIMIT, "(a 64-bit count)")
positive_int = count(1, WHOLE_LIMIT, "(a 64-bit count)")
episodes = count(1, limits.MAX_EPISODES, "episodes")
n_envs = count(1, limits.MAX_ENVS, "envs per batch")
threads = count(1, limits.MAX_THREADS, "threads")
max_episode_steps = count(1, limits.MAX_EPISODE_STEPS, "steps")
#: Replays kept: no more than the matches played.
record_count = count(1, limits.MAX_EPISODES, "matches")
#: A grid cell's index: the grid has at most MAX_CELLS cells.
cell = count(0, limits.MAX_CELLS - 1, "(a grid has at most 1000 cells)")
#: Video frames: no replay is longer than the engine's step limit.
video_steps = count(0, limits.MAX_EPISODE_STEPS, "steps")
clips = count(0, limits.MAX_REPLAYS, "clips per stage")
#: `piste eval --protocol reference`: steps before its start noise begins, episodes per block.
drift_after = count(0, 10**12, "steps")
block = count(1, limits.MAX_EPISODES, "episodes")


def seed(value: str) -> int:
    n = _whole(value)
    if _below(value, n, 0):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, not {_shown(value)}")
    if n is None or n >= 2**64:
        raise argparse.ArgumentTypeError(f"a seed is below 2**64, not {_shown(value)}")
    return n


seed.limit = 2**64 - 1  # type: ignore[attr-defined]

#: `--rules-seed`'s help, the same in `simulate` and `serve`.
RULES_SEED_HELP = (
    "seed the rule file's own draws (random() in guards, rewards, timers) apart from --seed, which keeps "
    "the start noise and sampled players (default: the rules draw from --seed)"
)


def _finite(value: str) -> float:
    try:
        f = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not {_shown(value)!r}") from None
    return f


def non_negative_float(value: str) -> float:
    f = _finite(value)
    if not (f >= 0.0 and math.isfinite(f)):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, not {_shown(value)}")
    return f


def positive_float(value: str) -> float:
    f = _finite(value)
    if not (f > 0.0 and math.isfinite(f)):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, not {_shown(value)}")
    return f


def random_init(value: str) -> float:
    """Start noise U(-r, r) on joint states, at most the scenario check's bound."""
    f = non_negative_float(value)
    if f > limits.MAX_RANDOM_INIT:
        raise argparse.ArgumentTypeError(
            f"{_shown(value)} is above the limit of {limits.MAX_RANDOM_INIT} (start noise on joint states)"
        )
    return f


#: The playback speeds `piste watch` takes: a hundred times slower than real time (a frame every 1.7 s)
#: to a hundred times faster (past what a viewer draws); beyond, a frame waits for years or never.
MIN_SPEED, MAX_SPEED = 0.01, 100.0


def speed(value: str) -> float:
    """A playback speed in [MIN_SPEED, MAX_SPEED], 1 being real time."""
    f = _finite(value)
    if not MIN_SPEED <= f <= MAX_SPEED:  # NaN is refused too
        raise argparse.ArgumentTypeError(
            f"expected a playback speed in [{MIN_SPEED}, {MAX_SPEED}] (1 is real time), not {_shown(value)}"
        )
    return f


def seconds(value: str) -> float:
    """A wait in seconds, at most limits.MAX_TIMEOUT_S (beyond it the engine cannot count it)."""
    f = non_negative_float(value)
    if f > limits.MAX_TIMEOUT_S:
        raise argparse.ArgumentTypeError(f"{_shown(value)} is above the limit of {limits.MAX_TIMEOUT_S:g} seconds")
    return f


def rules_file(value: str) -> Path:
    """A rule file's path, or the name of a shipped sport (its file in the package)."""
    from piste.errors import PisteError
    from piste.shipped import sport_path

    try:
        return sport_path(value)
    except PisteError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def scenario_file(value: str) -> Path:
    """A scenario file's path, or the name of a shipped scenario (its file in the package)."""
    from piste.errors import PisteError
    from piste.shipped import scenario_path

    try:
        return scenario_path(value)
    except PisteError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


class DefaultsFormatter(argparse.HelpFormatter):
    """Every option's help line ends with its default: a value argparse holds is appended, as
    `(default: 10)`, unless the help already says what happens by default (an option whose default is
    "not given", None, must say it in words: `(default: a new folder under runs/)`)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default in (None, argparse.SUPPRESS) or isinstance(action.default, bool):
            return text
        if not action.option_strings and action.nargs not in ("?", "*"):
            return text  # a required positional has no default
        shown = ", ".join(map(str, action.default)) if isinstance(action.default, list) else action.default
        shown = str(shown).replace("%", "%%") or "none"
        return f"{text} (default: {shown})".lstrip()


class Parser(argparse.ArgumentParser):
    """argparse's parser, with piste's errors: a misspelt choice (a subcommand, `--sample lef`) gets a
    "did you mean", and a bad value prints one line and where the options are listed, not the usage
    block (which repeats every option and hides the line that matters). Its help states each
    option's default (`DefaultsFormatter`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)

    def _check_value(self, action: argparse.Action, value: object) -> None:
        choices = action.choices
        if choices is not None and value not in choices:
            names = [str(c) for c in choices]
            hint = did_you_mean(str(value), names, cutoff=0.5)
            raise argparse.ArgumentError(action, f"invalid choice: {value!r}{hint} (choose from {', '.join(names)})")

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n(`{self.prog} --help` lists the options and their defaults)\n")
