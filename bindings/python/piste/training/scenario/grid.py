"""A scenario's grid: the cells that the product of its axes makes, each a set of key-path overrides."""

from __future__ import annotations

import itertools
import math
from typing import Any

from piste.training.scenario.checker import Checker
from piste.training.scenario.schema import SCHEMA, TOP, describe


def set_path(data: dict[str, Any], key: str, value: Any) -> None:
    """Sets `a.b.c` (or `stage.0.steps`) in `data`; a table value merges into the table there."""
    parts = key.split(".")
    node: Any = data
    for p in parts[:-1]:
        if isinstance(node, list):
            node = node[int(p)]
        else:
            node = node.setdefault(p, {})
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    elif isinstance(value, dict) and isinstance(node.get(last), dict):
        node[last] = {**node[last], **value}
    else:
        node[last] = value


def cells(ck: Checker, grid: Any) -> list[dict[str, Any]]:
    if not grid:
        return [{}]
    if not isinstance(grid, dict):
        ck.add(("grid",), f"expected a table of key path = [values], not {describe(grid)}")
        return [{}]
    axes = []
    for key, values in grid.items():
        head = key.split(".")[0]
        if head not in TOP or head == "grid":
            ck.unknown(("grid", key), [f"{s}.{k}" for s in SCHEMA for k in SCHEMA[s]])
            continue
        parts = key.split(".")
        if head in SCHEMA and TOP[head] == "table" and len(parts) > 1 and parts[1] not in SCHEMA[head]:
            ck.unknown(("grid", key), [f"{head}.{k}" for k in SCHEMA[head]])
            continue
        if not isinstance(values, list) or not values:
            ck.add(("grid", key), f"expected a non-empty list of values, not {describe(values)}")
            continue
        axes.append([(key, v) for v in values])
    from piste.limits import MAX_CELLS

    n = math.prod(len(a) for a in axes)
    if n > MAX_CELLS:
        # Counted before the cells are made: a product of a few long axes exhausts memory.
        ck.add(("grid",), f"the grid has {n} cells; the limit is {MAX_CELLS}")
        return [{}]
    return [dict(c) for c in itertools.product(*axes)] if axes else [{}]
