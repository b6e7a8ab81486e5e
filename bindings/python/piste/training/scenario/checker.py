"""Collects a scenario file's problems, each with its file, line and key path, and checks tables of
keys against the schema."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from piste.errors import did_you_mean
from piste.training.scenario.positions import KeyLines, key_path
from piste.training.scenario.schema import REQUIRED, SCHEMA, Kind, describe


class Checker:
    def __init__(self, path: Path, lines: KeyLines) -> None:
        self.path = path
        self.lines = lines
        self.problems: list[tuple[int, str]] = []

    def add(self, path: tuple, message: str, line_path: tuple | None = None) -> None:
        line = self.lines.line(line_path if line_path is not None else path)
        where = f"{self.path}:{line}" if line else f"{self.path}"
        self.problems.append((line or 0, f"{where}: {key_path(path)}: {message}"))

    def unknown(self, path: tuple, known: list[str]) -> None:
        key = str(path[-1])
        hint = did_you_mean(key, known) or f" (known keys: {', '.join(sorted(known))})"
        self.add(path, f"unknown key `{key}`{hint}")

    def value(self, path: tuple, kind: Kind, v: Any) -> Any:
        """`v` checked against `kind`; returns it (converted) or None after recording a problem."""
        return kind.check(self, path, v)

    def sorted_messages(self) -> list[str]:
        return [m for _, m in sorted(self.problems, key=lambda x: x[0])]


def table(ck: Checker, section: str, raw: Any, path: tuple) -> dict[str, Any]:
    """One table of `section` checked key by key, with every default filled in."""
    schema = SCHEMA[section]
    if not isinstance(raw, dict):
        ck.add(path, f"expected a table, not {describe(raw)}")
        raw = {}
    out: dict[str, Any] = {}
    for k, v in raw.items():
        if k not in schema:
            ck.unknown(path + (k,), list(schema))
            continue
        got = ck.value(path + (k,), schema[k].kind, v)
        if got is not None:
            out[k] = got
    for k, key in schema.items():
        if k in out:
            continue
        if key.default is REQUIRED:
            if k not in raw:
                ck.add(path, f"missing key `{k}`")
        elif key.default is not None:
            out[k] = copy.deepcopy(key.default)
    return out


def tables(ck: Checker, section: str, raw: Any, path: tuple) -> list[dict[str, Any]]:
    """A list of tables ([[section]]); one table stands for a list of one."""
    if isinstance(raw, dict):
        raw = [raw]
    if not isinstance(raw, list):
        ck.add(path, f"expected a list of tables ([[{section}]]), not {describe(raw)}")
        return []
    return [table(ck, section, r, path + (i,)) for i, r in enumerate(raw)]
