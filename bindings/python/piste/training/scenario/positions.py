"""The line of every key of a scenario file, for messages of the form `file:line: key: problem`.

`tomllib` reports no positions, so the native module reads them with the `toml` crate's span-keeping
parser (`piste._native.toml_key_lines`).
"""

from __future__ import annotations


class KeyLines:
    """The line of every key path in a TOML text: paths are tuples such as `("stage", 1, "opponent",
    "members", 0, "weight")`; a path not written in the file resolves to its nearest written ancestor."""

    def __init__(self, text: str) -> None:
        from piste import _native

        self.lines: dict[tuple, int] = {tuple(path): line for path, line in _native.toml_key_lines(text)}

    def line(self, path: tuple) -> int | None:
        p = tuple(path)
        while p:
            if p in self.lines:
                return self.lines[p]
            p = p[:-1]
        return None


def key_path(path: tuple) -> str:
    """A key path as a reader writes it: `stage[1].opponent.members[0]`."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out
