"""What piste ships beside its code, found by name: the sports' rule files (`foil`, `epee`,
`sabre`, `foil_bout`) and the scenario files (`quickstart`, `two_step`, `paper/algorithms`, ...).

Their one copy lives in the repository's `rules/sports/` and `scenarios/`; the package reaches them
through the links `piste/data/sports` and `piste/data/scenarios`, which the wheel carries as plain folders
(so an installed piste and the repository's editable install read the same files).
"""

from __future__ import annotations

import os
from pathlib import Path

from piste.errors import ConfigError, did_you_mean


def _folder(name: str) -> Path:
    return Path(__file__).parent / "data" / name


def _shipped_sports() -> tuple[str, ...]:
    """The rule files beside the package, by name: foil (the default) first, then the others sorted."""
    folder = _folder("sports")
    names = [p.stem for p in folder.glob("*.rules")] if folder.is_dir() else []
    return tuple(sorted(names, key=lambda n: (n != "foil", n)))


SPORTS = _shipped_sports()


def sport_path(rules: str | os.PathLike[str]) -> Path:
    """A rule file's path: `rules` itself when it names a file, else the shipped sport of that name."""
    p = Path(rules)
    if p.is_file():
        return p
    name = str(rules)
    if p.is_dir():
        raise ConfigError(f"{name} is a folder, not a rule file")
    if name in SPORTS:
        found = _folder("sports") / f"{name}.rules"
        if not found.is_file():
            raise ConfigError(
                f"piste's rule files were not found beside the package ({found.parent}); pass a rule file's path instead"
            )
        return found
    if p.suffix == ".rules" or os.sep in name:
        raise ConfigError(f"rule file {name} does not exist")
    raise ConfigError(
        f"unknown sport `{name}`{did_you_mean(name, SPORTS)} (piste ships {', '.join(SPORTS)}, or pass a rule file's path)"
    )


def scenarios() -> list[str]:
    """The names of the shipped scenarios (`quickstart`, `paper/algorithms`, ...), sorted."""
    root = _folder("scenarios")
    return sorted(p.relative_to(root).with_suffix("").as_posix() for p in root.rglob("*.toml"))


def scenario_path(scenario: str | os.PathLike[str]) -> Path:
    """A scenario file's path: `scenario` itself when it is a file or ends in `.toml` (reading it
    says what is wrong with it), else the shipped scenario of that name (`quickstart` is the
    package's `data/scenarios/quickstart.toml`)."""
    p = Path(scenario)
    if p.is_file() or p.suffix == ".toml":
        return p
    shipped = scenarios()
    name = p.as_posix()
    if name in shipped:
        return _folder("scenarios") / f"{name}.toml"
    raise ConfigError(
        f"no scenario file {str(scenario)!r} and no shipped scenario of that name{did_you_mean(name, shipped)} "
        f"(piste ships {', '.join(shipped)}; a file's name ends in .toml)"
    )
