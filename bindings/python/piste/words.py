"""Counts in sentences: `plural(1, "episode")` is "1 episode", `plural(2, "episode")` "2 episodes".

Every message and table that puts a count before a noun goes through it, so none says "1 episodes"
(tests/test_plurals.py runs them at a count of 1)."""

from __future__ import annotations


def plural(n: int, word: str, many: str | None = None, *, fmt: str = "") -> str:
    """`n` and `word`, in its plural (`many`, default `word` + "s") unless `n` is 1; `fmt` formats `n`
    (e.g. "," for thousands)."""
    return f"{n:{fmt}} {word if n == 1 else (many or word + 's')}"
