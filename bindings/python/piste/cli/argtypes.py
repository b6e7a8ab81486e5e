"""Argument types shared by the `piste` subcommands: each turns a command-line value into a checked
number or says, in argparse's words, what is wrong with it."""

from __future__ import annotations

import argparse
import math
from pathlib import Path


def non_negative_int(value: str) -> int:
    n = _whole(value)
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, not {n}")
    return n


def _whole(value: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, not {value!r}") from None


def positive_int(value: str) -> int:
    n = _whole(value)
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, not {n}")
    return n


def seed(value: str) -> int:
    n = non_negative_int(value)
    if n >= 2**64:
        raise argparse.ArgumentTypeError(f"a seed is below 2**64, not {n}")
    return n


def _finite(value: str) -> float:
    try:
        f = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not {value!r}") from None
    return f


def non_negative_float(value: str) -> float:
    f = _finite(value)
    if not (f >= 0.0 and math.isfinite(f)):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, not {value}")
    return f


def positive_float(value: str) -> float:
    f = _finite(value)
    if not (f > 0.0 and math.isfinite(f)):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, not {value}")
    return f


def rules_file(value: str) -> Path:
    """A rule file's path, or the name of a shipped sport (its file in the package)."""
    from piste.errors import PisteError
    from piste.sports import sport_path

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
