"""The sports piste ships, by name: `foil`, `epee`, `sabre`, `foil_bout`."""

from __future__ import annotations

import os
from pathlib import Path

from piste.errors import ConfigError

SPORTS = ("foil", "epee", "sabre", "foil_bout")


def _sports_dir() -> Path:
    here = Path(__file__).resolve().parent
    for candidate in (here / "sports", here.parent.parent.parent / "rules" / "sports"):
        if (candidate / "foil.rules").is_file():
            return candidate
    raise ConfigError("piste's rule files were not found beside the package; pass a rule file's path instead")


def sport_path(rules: str | os.PathLike[str]) -> Path:
    """A rule file's path: `rules` itself when it names a file, else the shipped sport of that name."""
    p = Path(rules)
    if p.is_file():
        return p
    name = str(rules)
    if p.is_dir():
        raise ConfigError(f"{name} is a folder, not a rule file")
    if name in SPORTS:
        return _sports_dir() / f"{name}.rules"
    if p.suffix == ".rules" or os.sep in name:
        raise ConfigError(f"rule file {name} does not exist")
    raise ConfigError(f"unknown sport `{name}`; piste ships {', '.join(SPORTS)}, or pass a rule file's path")
