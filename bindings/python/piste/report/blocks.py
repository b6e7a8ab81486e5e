"""The pieces a report page is made of, as data: paragraphs, tables, figures, lists.

Sections build a flat list of blocks; `page.html.j2` turns each kind into HTML and escapes every
text on the way (autoescape), so no section writes markup and nothing read from a run folder can
inject any. Inline text is a tuple of spans: plain strings, `Link`s, `Code` and `Bold`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Link:
    """A link relative to the folder (URL-quoted by the template); shows `rel` unless `text` is given."""

    rel: str
    text: str | None = None


@dataclass(frozen=True)
class Code:
    text: str


@dataclass(frozen=True)
class Bold:
    text: str


Span = str | Link | Code | Bold
Spans = tuple[Span, ...]


def spans(x: Span | Iterable[Span] | int | float) -> Spans:
    """A cell or paragraph as spans: a single value becomes a one-span tuple (numbers as text)."""
    if isinstance(x, (str, Link, Code, Bold)):
        return (x,)
    if isinstance(x, (int, float)):
        return (str(x),)
    return tuple(x)


@dataclass(frozen=True)
class Para:
    cls: str  # "note", "missing", "what", "lede" or "" for a plain paragraph
    text: Spans
    kind: str = "para"


@dataclass(frozen=True)
class Heading:
    level: int
    text: str
    kind: str = "heading"


@dataclass(frozen=True)
class Table:
    head: tuple[Spans, ...] | None
    rows: tuple[tuple[Spans, ...], ...]
    left: int = 0  # the first `left` columns are left-aligned
    cls: str = ""
    kind: str = "table"


@dataclass(frozen=True)
class Image:
    rel: str
    alt: str
    width: int
    height: int
    caption: Spans
    linked: bool = True  # the image links to its file
    kind: str = "image"


@dataclass(frozen=True)
class Video:
    rel: str
    title: str
    mime: str
    caption: Spans
    kind: str = "video"


@dataclass(frozen=True)
class Bullets:
    items: tuple[Spans, ...]
    cls: str = ""
    kind: str = "bullets"


@dataclass(frozen=True)
class Details:
    summary: str
    text: str
    kind: str = "details"


@dataclass(frozen=True)
class Open:
    """Opens a `<section id=...>` (with its heading and what-it-shows line), a `<header>`, or a grid
    of figures (`<div class="grid">`); `Close` ends the innermost."""

    tag: str
    anchor: str = ""
    kind: str = "open"


@dataclass(frozen=True)
class Close:
    tag: str
    kind: str = "close"


Block = Para | Heading | Table | Image | Video | Bullets | Details | Open | Close


def note(text: str) -> Para:
    return Para("note", (text,))


def missing(text: str) -> Para:
    return Para("missing", (text,))


def what(*text: Span) -> Para:
    return Para("what", tuple(text))


def table(head: Iterable[Any] | None, rows: Iterable[Iterable[Any]], left: int = 0, cls: str = "") -> Table:
    return Table(
        None if head is None else tuple(spans(h) for h in head),
        tuple(tuple(spans(c) for c in r) for r in rows),
        left,
        cls,
    )


@dataclass
class Page:
    """The blocks of one page, and the section guard that keeps a page whole when one section fails."""

    root: Path
    blocks: list[Block] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.root.resolve().name  # also for "."

    def add(self, *blocks: Block) -> None:
        self.blocks.extend(blocks)

    def exists(self, rel: str) -> bool:
        return (self.root / rel).is_file()

    def guarded(self, what_: str, fn: Callable[..., Any], *args: Any) -> Any:
        """Runs one section; if it fails in a way its checks did not foresee, the page keeps the other
        sections and says which one is missing and why (a report never crashes on its input)."""
        mark = len(self.blocks)
        try:
            return fn(*args)
        except Exception as e:  # noqa: BLE001 - shown in the page instead
            del self.blocks[mark:]
            self.add(note(f"{what_} could not be shown: {type(e).__name__}: {e}"))
            return None

    def section(self, anchor: str, title: str, what_: str) -> None:
        self.add(Open("section", anchor), Heading(2, title), what(what_))

    def end(self) -> None:
        self.add(Close("section"))
