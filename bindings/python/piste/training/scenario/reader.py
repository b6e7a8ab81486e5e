"""Reading a scenario file: bounded, parsed by `tomllib`, checked in one pass over every grid cell, and
scaled by `--steps-scale`; every problem is collected and reported together."""

from __future__ import annotations

import copy
import hashlib
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from piste.training.scenario import grid
from piste.training.scenario.checker import Checker, tables
from piste.training.scenario.error import ScenarioError
from piste.training.scenario.fill import check_name, fill
from piste.training.scenario.positions import KeyLines
from piste.training.scenario.schema import (
    MAX_FILE_BYTES,
    MAX_KEYS,
    MIN_SCALED_WINDOW,
    SCALED,
    SCALED_HYPERPARAMETERS,
)


@dataclass
class Scenario:
    """A checked scenario: `data` holds every key with its default filled in (one grid cell)."""

    path: Path
    data: dict[str, Any]
    cells: list[dict[str, Any]] = field(default_factory=list)  # the grid's overrides, one per cell
    cell: int | None = None
    #: What --steps-scale changed: (key path, before, after) for each count.
    scaled: list[tuple[str, int, int]] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.data["scenario"]["name"]

    @property
    def seed(self) -> int:
        return self.data["scenario"]["seed"]

    @property
    def stages(self) -> list[dict[str, Any]]:
        return self.data["stage"]


def load(
    path: str | os.PathLike[str], *, seed: int | None = None, steps_scale: float = 1.0, cell: int | None = None
) -> Scenario:
    """Reads and checks a scenario file; raises `ScenarioError` listing every problem.

    Args:
        path: the TOML file.
        seed: overrides `scenario.seed`.
        steps_scale: multiplies every step and episode count (never below 1).
        cell: which grid cell (default the first; `Scenario.cells` lists them all).
    """
    p = Path(path)
    if p.is_dir():
        raise ScenarioError(p, [f"{p}: a folder, not a scenario file"])
    try:
        with open(p, "rb") as f:
            body = f.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise ScenarioError(p, [f"{p}: cannot read it: {e.strerror or e}"]) from None
    if len(body) > MAX_FILE_BYTES:
        raise ScenarioError(p, [f"{p}: larger than the limit of {MAX_FILE_BYTES} bytes for a scenario file"])
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(p, [f"{p}: not UTF-8 text: {e}"]) from None
    keys = text.count("=")
    if keys > MAX_KEYS:
        raise ScenarioError(p, [f"{p}: {keys} `=` signs; the limit is {MAX_KEYS} keys in a scenario file"])
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"line (\d+)", str(e))
        raise ScenarioError(p, [f"{p}:{m.group(1) if m else '?'}: not valid TOML: {e}"]) from None
    except RecursionError:
        raise ScenarioError(p, [f"{p}: tables or arrays nested too deeply to read"]) from None
    if not (steps_scale > 0 and math.isfinite(steps_scale)):
        raise ScenarioError(p, [f"--steps-scale must be a finite number > 0, not {steps_scale}"])
    try:
        return _check(p, text, raw, seed, steps_scale, cell)
    except RecursionError:
        # Values nested deeper than Python's stack (tomllib itself reads a few hundred levels).
        raise ScenarioError(p, [f"{p}: tables or arrays nested too deeply to check"]) from None


def _check(p: Path, text: str, raw: dict[str, Any], seed: int | None, steps_scale: float, cell: int | None) -> Scenario:
    lines = KeyLines(text)
    ck = Checker(p, lines)
    cells = grid.cells(ck, raw.get("grid"))
    if ck.problems:
        raise ScenarioError(p, [m for _, m in sorted(ck.problems, key=lambda x: x[0])])
    index = 0 if cell is None else cell
    if not 0 <= index < len(cells):
        raise ScenarioError(p, [f"{p}: grid cell {index} does not exist (the grid has {len(cells)} cells)"])
    problems: list[tuple[int, str]] = []
    data = None
    # Every cell is checked, so a value that is wrong in one cell only is found too.
    for i, overrides in enumerate(cells):
        cell_raw = copy.deepcopy(raw)
        cell_raw.pop("grid", None)
        for key, value in overrides.items():
            try:
                grid.set_path(cell_raw, key, value)
            except (IndexError, ValueError, TypeError, AttributeError):
                ck.add(("grid", key), "this key path does not exist in the scenario")
        cck = Checker(p, lines)
        d = fill(cck, cell_raw, p, seed)
        for line, msg in cck.problems:
            if overrides:
                msg += f" (grid cell {i})"
            if (line, msg.replace(f" (grid cell {i})", "")) not in [
                (a, b.split(" (grid cell")[0]) for a, b in problems
            ]:
                problems.append((line, msg))
        if i == index:
            data = d
    problems += ck.problems
    cross = tables(ck, "cross_evaluation", raw.get("cross_evaluation", []), ("cross_evaluation",))
    for i, cx in enumerate(cross):
        for side in ("a", "b"):
            if side in cx and cx[side] >= len(cells):
                ck.add(
                    ("cross_evaluation", i, side), f"grid cell {cx[side]} does not exist (the grid has {len(cells)})"
                )
        if "name" in cx:
            check_name(ck, ("cross_evaluation", i, "name"), cx["name"], "a cross evaluation's name")
        cx.setdefault("name", f"cross_{i}")
    problems += [x for x in ck.problems if x not in problems]
    if problems:
        raise ScenarioError(p, [m for _, m in sorted(problems, key=lambda x: x[0])])
    assert data is not None
    data["cross_evaluation"] = cross
    scaled = _scale(data, steps_scale)
    # Bounds after scaling: --steps-scale can carry a count past its ceiling.
    from piste.limits import check_scenario

    bck = Checker(p, lines)
    check_scenario(data, bck.add, len(cells))
    if bck.problems:
        suffix = f" (with --steps-scale {steps_scale})" if steps_scale != 1.0 else ""
        raise ScenarioError(p, [m + suffix for _, m in sorted(bck.problems, key=lambda x: x[0])])
    data["run"] = {
        "steps_scale": steps_scale,
        "cell": index,
        "cells": len(cells),
        "overrides": {k: v for k, v in cells[index].items()},
        "source": str(p.resolve()),
        "source_sha256": hashlib.sha256(text.encode()).hexdigest(),
    }
    return Scenario(path=p, data=data, cells=cells, cell=index, scaled=scaled)


def _scale(data: dict[str, Any], f: float) -> list[tuple[str, int, int]]:
    """Applies --steps-scale `f`; returns each count it changed as (where, before, after)."""
    changed: list[tuple[str, int, int]] = []
    if f == 1.0:
        return changed

    def s(v: int) -> int:
        return 0 if v == 0 else max(1, round(v * f))

    def put(where: str, table: dict[str, Any], k: str, v: int) -> None:
        if v != table[k]:
            changed.append((f"{where}{k}", table[k], v))
            table[k] = v

    for section, keys in SCALED.items():
        items = data[section] if isinstance(data[section], list) else [data[section]]
        for i, item in enumerate(items):
            where = f"{section}[{i}]." if isinstance(data[section], list) else f"{section}."  # as errors name keys
            for k in keys:
                if k in item:
                    v = s(item[k])
                    if section == "metrics" and k == "window":
                        v = max(v, min(item[k], MIN_SCALED_WINDOW))
                    put(where, item, k, v)
            opp = item.get("opponent") if section == "stage" else None
            if isinstance(opp, dict) and opp.get("kind") == "self":
                put(f"{where}opponent.", opp, "refresh_every", s(opp["refresh_every"]))
    hp = data["learner"]["hyperparameters"]
    for k in SCALED_HYPERPARAMETERS:
        if isinstance(hp.get(k), int) and not isinstance(hp.get(k), bool):
            put("learner.hyperparameters.", hp, k, max(2 if k != "learning_starts" else 0, round(hp[k] * f)))
    return changed


def scaled_summary(sc: Scenario) -> str | None:
    """What --steps-scale changed in `sc`, for the start of a run (None at scale 1)."""
    f = sc.data["run"]["steps_scale"]
    if f == 1.0:
        return None
    head = (
        f"--steps-scale {f:g}: a shortened run, for trying things out (its curves and tables are not the "
        f"scenario's); every step and episode count is scaled, never below 1, and metrics.window keeps at "
        f"least {MIN_SCALED_WINDOW} episodes:"
    )
    return "\n".join([head, *(f"  {k}: {a:,} -> {b:,}" for k, a, b in sc.scaled)])
