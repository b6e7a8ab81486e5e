"""Reading a scenario file: bounded, parsed by `tomllib`, checked in one pass over every grid cell, and
scaled by `--steps-scale` (`scale.py`); every problem is collected and reported together."""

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
from piste.training.scenario.scale import StageFloor, scale, summary
from piste.training.scenario.schema import MAX_FILE_BYTES, MAX_KEYS
from piste.words import plural


@dataclass
class Scenario:
    """A checked scenario: `data` holds every key with its default filled in (one grid cell)."""

    path: Path
    data: dict[str, Any]
    cells: list[dict[str, Any]] = field(default_factory=list)  # the grid's overrides, one per cell
    cell: int | None = None
    #: What --steps-scale changed: (key path, before, after) for each count.
    scaled: list[tuple[str, int, int]] = field(default_factory=list)
    #: The stages the floor of a scaled run kept longer than --steps-scale alone would (`scale.py`).
    floors: list[StageFloor] = field(default_factory=list)
    #: False: loaded with `steps_floor=False` (`--no-floor`).
    steps_floor: bool = True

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
    path: str | os.PathLike[str],
    *,
    seed: int | None = None,
    steps_scale: float = 1.0,
    cell: int | None = None,
    steps_floor: bool = True,
) -> Scenario:
    """Reads and checks a scenario file; raises `ScenarioError` listing every problem.

    Args:
        path: the TOML file.
        seed: overrides `scenario.seed`.
        steps_scale: multiplies every step and episode count (never below 1); below 1, a stage keeps
            at least the steps for the metrics window's episodes to end (the stage floor,
            `piste.training.scenario.scale`), its periods scaled with it.
        cell: which grid cell (default the first; `Scenario.cells` lists them all).
        steps_floor: False drops the stage floor (`piste run --no-floor`: a smoke test, whose curves
            may stay empty).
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
        return _check(p, text, raw, seed, steps_scale, cell, steps_floor)
    except RecursionError:
        # Values nested deeper than Python's stack (tomllib itself reads a few hundred levels).
        raise ScenarioError(p, [f"{p}: tables or arrays nested too deeply to check"]) from None


def _check(
    p: Path, text: str, raw: dict[str, Any], seed: int | None, steps_scale: float, cell: int | None, steps_floor: bool
) -> Scenario:
    lines = KeyLines(text)
    ck = Checker(p, lines)
    cells = grid.cells(ck, raw.get("grid"))
    if ck.problems:
        raise ScenarioError(p, [m for _, m in sorted(ck.problems, key=lambda x: x[0])])
    index = 0 if cell is None else cell
    if not 0 <= index < len(cells):
        raise ScenarioError(p, [f"{p}: grid cell {index} does not exist (the grid has {plural(len(cells), 'cell')})"])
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
    scaled, floors = scale(data, steps_scale, steps_floor)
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
    return Scenario(path=p, data=data, cells=cells, cell=index, scaled=scaled, floors=floors, steps_floor=steps_floor)


def scaled_summary(sc: Scenario) -> str | None:
    """What --steps-scale changed in `sc`, for the start of a run (None at scale 1)."""
    return summary(sc.data["run"]["steps_scale"], sc.scaled, sc.floors, sc.steps_floor)
