"""A scenario's grid run on one machine: its cells in order, each a run folder of its own (`cell_KKK/`, or the
folder itself for a one-cell scenario), their final checkpoints, and the `[[cross_evaluation]]`s between
cells once they have run. `piste run` prints what these return; `piste run --ray` runs the same cells as
Ray tasks (`piste.distributed.grid`) and then the same cross evaluations.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from piste.evaluation import evaluate, table
from piste.files import write_atomically
from piste.run_folder import RunFolder, cell_folder
from piste.training.run_evaluations import evaluation_record
from piste.training.runner import Runner
from piste.training.scenario import Scenario, load


@dataclass
class Cell:
    """One cell of a grid, to run into `folder` (loaded with its overrides when it runs)."""

    index: int
    overrides: dict[str, Any]
    folder: Path
    resume: bool
    source: str | os.PathLike[str]
    seed: int | None
    steps_scale: float
    loaded: Scenario | None = None
    #: --trust-folder: a run folder of the pickled format 1 may be resumed (`piste.training.trusted`)
    trust_folder: bool = False
    #: False under --no-floor: a scaled stage keeps no floor of steps (`scenario.load`)
    steps_floor: bool = True

    def scenario(self) -> Scenario:
        if self.loaded is None or self.loaded.cell != self.index:
            self.loaded = load(
                self.source, seed=self.seed, steps_scale=self.steps_scale, cell=self.index, steps_floor=self.steps_floor
            )
        return self.loaded

    def run(self, *, progress: bool) -> dict[str, Any]:
        """Trains and evaluates the cell (`piste.training.runner.Runner.execute`)."""
        return Runner(
            self.scenario(), self.folder, progress=progress, resume=self.resume, trust_folder=self.trust_folder
        ).execute()


def cells(
    source: str | os.PathLike[str],
    sc: Scenario,
    out: Path,
    *,
    seed: int | None,
    steps_scale: float,
    only: int | None,
    resume: bool,
    trust_folder: bool = False,
    steps_floor: bool = True,
) -> list[Cell]:
    """The cells `piste run` runs into `out`: `only` (`--cell`), or every cell of the grid. `sc` is the
    scenario loaded for `only` (or its first cell). Resuming a grid, a cell that never began starts now."""
    n = len(sc.cells)
    indices = [only] if only is not None else list(range(n))
    out = Path(out)
    found = []
    for c in indices:
        folder = cell_folder(out, c, n)
        found.append(
            Cell(
                c,
                sc.cells[c],
                folder,
                resume and (len(indices) == 1 or RunFolder(folder).run_json.exists()),
                source,
                seed,
                steps_scale,
                sc if c == sc.cell else None,
                trust_folder,
                steps_floor,
            )
        )
    return found


def nothing_to_resume(grid: list[Cell]) -> bool:
    """Whether a grid of several cells is resumed though none of its cells began."""
    return len(grid) > 1 and not any(RunFolder(c.folder).run_json.exists() for c in grid)


def cross_evaluations(sc: Scenario, out: Path, finals: dict[int, Path]) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """The scenario's `[[cross_evaluation]]`s between cells whose final checkpoints are in `finals`,
    written as `out/NAME.json` and `out/NAME.txt`; returns each evaluation with its result."""
    done = []
    for cx in sc.data.get("cross_evaluation", []):
        if cx["a"] in finals and cx["b"] in finals:
            e = sc.data["env"]
            r = evaluate(
                str(finals[cx["a"]]),
                str(finals[cx["b"]]),
                e["rules"],
                cx["episodes"],
                sc.seed,
                params=e["params"],
                random_init=e["random_init"],
                n_envs=e["n_envs"],
                threads=e["threads"],
                **({"sample": cx["sample"]} if cx.get("sample", "none") != "none" else {}),
            )
            kept = evaluation_record(r, Path(out))
            write_atomically(Path(out) / f"{cx['name']}.json", (json.dumps(kept, indent=2) + "\n").encode())
            write_atomically(Path(out) / f"{cx['name']}.txt", table(r).encode())
            done.append((cx, r))
    return done
