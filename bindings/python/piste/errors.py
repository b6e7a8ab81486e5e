"""piste's exceptions. Every error piste raises derives from `PisteError`; each kind also derives from
the built-in exception a Python user would catch for it (ValueError for bad input, OSError for files),
so `except ValueError` keeps working in code that does not know piste."""

from __future__ import annotations

from collections.abc import Iterable


class PisteError(Exception):
    """The root of every error piste raises."""


class RulesError(PisteError, ValueError):
    """A rule file or a parameter override is wrong; the message holds every diagnostic."""


class ActionError(PisteError, ValueError):
    """An action array of the wrong shape or dtype, or holding NaN or infinity."""


class ReplayError(PisteError, ValueError):
    """A replay file that cannot be read, or that does not match its rules."""


class ConfigError(PisteError, ValueError):
    """A bad argument: an unknown opponent or sport, a zero-sized batch, a bad setting."""


class CheckpointError(ConfigError):
    """A checkpoint opponent that cannot be used: an actor file that is truncated, altered or not an
    actor file at all, or an SB3 checkpoint whose policy the exporter cannot represent."""


class ModelError(PisteError, ValueError):
    """A sport's model file that MuJoCo cannot load or that breaks the model-file contract
    (`piste.model_file`); the message names every element at fault."""


class PisteIOError(PisteError, OSError):
    """Reading or writing a file failed."""


class EngineGone(PisteError, ConnectionError):
    """The `piste serve` engine a learner is attached to stopped or died (or never answered):
    raised within about a second instead of waiting forever."""


class RulesWarning(UserWarning):
    """A rule file that plays but may not mean what it says: a contact its model never reports, so
    that part of its event never fires (the message holds the file, line and caret)."""


class PeerGone(PisteError, ConnectionError):
    """With two learners in lockstep, the other side's learner died or left (the message names the
    side and its pid): nothing was stepped, the engine keeps the batch and waits for a new learner on
    that side, and the same call made again waits for it."""


def did_you_mean(name: str, known: Iterable[str], cutoff: float = 0.6) -> str:
    """`; did you mean `X`?` for the known name closest to a misspelt `name`, or "" when none is close.

    The one spelling of the suggestion every interface gives (the command line, the envs, the scenario
    checker), so a typo reads the same wherever it is made; closeness is difflib's ratio, at least `cutoff`."""
    import difflib

    near = difflib.get_close_matches(name, list(known), n=1, cutoff=cutoff)
    return f"; did you mean `{near[0]}`?" if near else ""
