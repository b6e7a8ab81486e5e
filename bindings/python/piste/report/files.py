"""Reading a run folder's files for the report: each problem becomes `Damaged` with the reason, so a
section can say plainly what is wrong with a file instead of failing."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import PIL.Image


class Damaged(Exception):
    """A file that exists but cannot be used; the message says why."""


def read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise Damaged(f"not UTF-8 text ({e.reason} at byte {e.start})") from None
    except OSError as e:
        raise Damaged(f"cannot be read ({e.strerror or e})") from None


def read_json(path: Path) -> Any:
    try:
        return json.loads(read_text(path))
    except json.JSONDecodeError as e:
        raise Damaged(f"not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from None


def read_csv(path: Path, required: Iterable[str]) -> list[dict[str, str]]:
    text = read_text(path)
    try:
        reader = csv.DictReader(io.StringIO(text, newline=""), strict=True)
        header = reader.fieldnames or []
        absent = [c for c in required if c not in header]
        if absent:
            raise Damaged(f"no column {', '.join(repr(c) for c in absent)} in its header")
        rows = []
        for row in reader:
            if None in row or any(v is None for v in row.values()):
                raise Damaged(f"line {reader.line_num} does not have the header's {len(header)} fields")
            rows.append(row)
        return rows
    except csv.Error as e:
        raise Damaged(f"not valid CSV ({e})") from None


def num(row: dict[str, str], key: str, kind: Callable[[str], Any] = float) -> Any:
    try:
        return kind(row[key])
    except (KeyError, TypeError, ValueError):
        raise Damaged(f"{key} = {row.get(key)!r} is not a number") from None


def image_size(path: Path) -> tuple[int, int]:
    """(width, height) of a PNG or GIF, from its header (Pillow reads no pixels for this); Damaged for
    anything else."""
    try:
        with PIL.Image.open(path) as im:
            fmt, (w, h) = im.format, im.size
    except FileNotFoundError as e:
        raise Damaged(f"cannot be read ({e.strerror or e})") from None
    except (OSError, ValueError, PIL.Image.DecompressionBombError):
        # Pillow's UnidentifiedImageError is an OSError: the header is not an image's
        raise Damaged("not a PNG or GIF image (bad header)") from None
    if fmt not in ("PNG", "GIF"):
        raise Damaged(f"not a PNG or GIF image (a {fmt} image)")
    if not (0 < w < 1 << 16 and 0 < h < 1 << 16):
        raise Damaged(f"an image of {w}x{h} pixels")
    return w, h


def files(folder: Path) -> list[Path]:
    """The folder's visible files by name; none when it cannot be listed."""
    try:
        return sorted((p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")), key=lambda p: p.name)
    except OSError:
        return []


def pct(x: float, n: float) -> str:
    return f"{100.0 * x / n:.2f}%" if n else "n/a"
