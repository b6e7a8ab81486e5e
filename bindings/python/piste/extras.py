"""piste's optional parts, each behind a pip extra (`pip install 'piste[video]'`): the one place
that says which module comes with which extra, and the one error when it is missing."""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

from piste.errors import PisteError

#: extra -> (what it is for, the modules it brings).
EXTRAS: dict[str, tuple[str, tuple[str, ...]]] = {
    "video": ("MP4 and GIF files (a run's clips, `piste replay render`)", ("imageio", "imageio_ffmpeg")),
    "ray": ("the distributed runner", ("ray",)),
}


class MissingExtra(PisteError, ImportError):
    """An optional part of piste whose extra is not installed; the message names the extra."""


def missing(extra: str) -> str | None:
    """None when every module of `extra` is importable, else the one line that says what to install."""
    what, modules = EXTRAS[extra]
    absent = [m for m in modules if importlib.util.find_spec(m) is None]
    if not absent:
        return None
    return (
        f"{what} need piste's `{extra}` extra, which is not installed (no module {absent[0]!r}): "
        f"pip install 'piste[{extra}]'"
    )


def require(extra: str, module: str | None = None) -> ModuleType:
    """Imports `module` (default: the extra's first module), or raises MissingExtra naming the extra."""
    name = module or EXTRAS[extra][1][0]
    line = missing(extra)
    if line is not None:
        raise MissingExtra(line)
    try:
        return importlib.import_module(name)
    except ImportError as e:
        raise MissingExtra(
            f"{EXTRAS[extra][0]} need piste's `{extra}` extra, and importing {name} failed ({e}): "
            f"pip install 'piste[{extra}]'"
        ) from e
