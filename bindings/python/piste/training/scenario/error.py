"""The one error a scenario file's problems raise."""

from __future__ import annotations

from pathlib import Path

from piste.errors import ConfigError


class ScenarioError(ConfigError):
    """A scenario file with problems; the message lists every one, with file, line and key path."""

    def __init__(self, path: Path | str, problems: list[str]) -> None:
        self.path = str(path)
        self.problems = problems
        n = len(problems)
        head = f"{path}: {n} problem{'s' if n != 1 else ''}; nothing was run and nothing was written"
        super().__init__("\n".join([head, *(f"  {p}" for p in problems)]))
