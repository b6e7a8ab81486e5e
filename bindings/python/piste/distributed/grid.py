"""A scenario's grid on Ray: each cell a Ray task that writes its own run folder, exactly as
`piste run SCENARIO --cell K` writes it on one machine (it is the same `Runner` doing the same work).

Folders land on a path every node shares (the driver's working directory and `--out` must mean the
same folder on every node: an NFS or similar mount); the driver reads the cells' progress and
outcomes from there. Each task asks Ray for `env.threads + 1` CPUs (the engine's threads and the
learner), so Ray never places more cells on a node than it declares CPUs for (an embedded instance
declares at least the largest cell's, `piste.distributed.cluster.embedded_cpus`).

Faults: a task whose worker process or node dies is retried by Ray (`max_retries`); the retry takes
the cell folder's lock (`piste.training.runlock`) and continues from the last committed checkpoint with the
`--resume` logic, so the folder ends byte-identical to an uninterrupted run. A cell that raises (a
bad value of its own) is not retried: it fails once, with its error, and the other cells go on.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from piste.distributed.cluster import check_fits, session
from piste.errors import ConfigError, PisteError
from piste.report.grid import write_grid_report
from piste.run_folder import RunFolder, cell_folder
from piste.training.runlock import LOCK_NAME
from piste.words import plural

#: How often Ray re-runs a cell whose worker or node died (a bad value is never retried).
MAX_RETRIES = 3
#: How long a retry waits for the lock of a previous attempt whose process has not yet gone.
LOCK_WAIT_S = 30.0


@dataclass
class CellOutcome:
    cell: int
    folder: Path
    status: str = "pending"  # done, failed
    retried: bool = False
    resumed_from: int | None = None  # the step the cell (re)started from, when it did not start at 0
    error: str | None = None
    host: str | None = None
    seconds: float | None = None
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    report: str | None = None


@dataclass
class GridResult:
    """What `run_grid` did: one `CellOutcome` per cell run, and the grid's report (if any)."""

    out: Path
    cells: list[CellOutcome]
    report: Path | None = None
    cross: list[dict[str, Any]] = field(default_factory=list)

    @property
    def status(self) -> dict[int, str]:
        """Each cell's outcome as the grid's report shows it."""
        return {
            c.cell: c.status + (" (retried)" if c.retried else "") + (f": {c.error}" if c.error else "")
            for c in self.cells
        }

    @property
    def ok(self) -> bool:
        return all(c.status == "done" for c in self.cells)

    def summary(self) -> str:
        done = sum(c.status == "done" for c in self.cells)
        failed = [c for c in self.cells if c.status == "failed"]
        retried = [c for c in self.cells if c.retried]
        lines = [
            f"grid: {done} done, {len(failed)} failed, {len(retried)} retried, of {plural(len(self.cells), 'cell')}"
        ]
        for c in self.cells:
            extra = ""
            if c.retried:
                extra = f", retried (resumed from step {c.resumed_from or 0})"
            where = f" on {c.host}" if c.host else ""
            took = f" in {c.seconds:.1f} s" if c.seconds is not None else ""
            lines.append(f"  cell {c.cell}: {c.status}{where}{took}{extra}" + (f": {c.error}" if c.error else ""))
        return "\n".join(lines)


def _last_step(folder: Path) -> int | None:
    """The step of the folder's last complete checkpoint; None without run.json (nothing started)."""
    run = RunFolder(folder)
    if not run.run_json.exists():
        return None
    try:
        entries = run.manifest().entries
        return int(entries[-1]["step"]) if entries else 0
    except (OSError, ValueError, KeyError, IndexError, TypeError):
        return 0


def _unstarted(folder: Path) -> set[str]:
    """What `Runner` lays down before run.json: a retry of an attempt that died in between may clear them."""
    run = RunFolder(folder)
    return {LOCK_NAME, run.scenario.name, *(d.name for d in run.subfolders()[1:])}


def _clear_unstarted(folder: Path) -> None:
    if not folder.is_dir() or RunFolder(folder).run_json.exists():
        return
    entries = list(folder.iterdir())
    if any(e.name not in _unstarted(folder) or (e.is_dir() and any(e.iterdir())) for e in entries):
        return  # something else is there: the Runner refuses it, naming the folder
    for e in entries:
        if e.name != LOCK_NAME:
            e.rmdir() if e.is_dir() else e.unlink()


def run_cell(
    scenario: str,
    seed: int | None,
    steps_scale: float,
    cell: int,
    folder: str,
    cwd: str,
    at_submit: int | None,
    argv: list[str],
    steps_floor: bool = True,
) -> dict[str, Any]:
    """One cell, in whatever process runs it (a Ray worker); the same work as `piste run --cell`."""
    from piste.training.runlock import RunFolderLocked
    from piste.training.runner import Runner
    from piste.training.scenario import load

    t0 = time.monotonic()
    if os.path.isdir(cwd):
        os.chdir(cwd)  # relative paths mean what they meant to the driver (a shared file system)
    if not os.path.exists(scenario):
        raise ConfigError(
            f"{scenario}: not found on node {socket.gethostname()}; --ray needs the scenario and "
            "--out on a path every node shares (docs/distributed.md)"
        )
    out = Path(folder)
    sc = load(scenario, seed=seed, steps_scale=steps_scale, cell=cell, steps_floor=steps_floor)
    deadline = time.monotonic() + LOCK_WAIT_S
    while True:
        _clear_unstarted(out)
        now = _last_step(out)
        try:
            result = Runner(sc, out, progress=False, resume=now is not None, argv=argv).execute()
            break
        except RunFolderLocked:
            # A previous attempt on a dying node may hold it for a moment; a live rival keeps it.
            if time.monotonic() > deadline:
                raise
            time.sleep(1.0)
    return {
        "cell": cell,
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "seconds": time.monotonic() - t0,
        "retried": now != at_submit,
        "resumed_from": now,
        "evaluations": result["evaluations"],
        "report": result["report"],
    }


def _error_text(e: BaseException) -> str:
    """The cell's own error as one line (the exception a Ray task raised, not Ray's wrapper)."""
    cause = getattr(e, "cause", None)
    if isinstance(cause, BaseException):
        e = cause
    text = str(e).strip().splitlines()
    msg = text[0] if text else ""
    return f"{type(e).__name__}: {msg}" if not isinstance(e, PisteError) else msg


def _steps_done(folder: Path) -> int:
    """The cell's step from the last row of times.csv (written as the cell trains)."""
    try:
        with open(RunFolder(folder).times, "rb") as f:
            f.seek(max(0, os.fstat(f.fileno()).st_size - 200))
            last = f.read().decode(errors="replace").strip().splitlines()[-1]
        return int(last.split(",")[0])
    except (OSError, ValueError, IndexError):
        return 0


def run_grid(
    scenario: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    address: str | None = None,
    seed: int | None = None,
    steps_scale: float = 1.0,
    cells: list[int] | None = None,
    resume: bool = False,
    progress: bool = True,
    argv: list[str] | None = None,
    steps_floor: bool = True,
) -> GridResult:
    """Runs the grid's cells (default: all) as Ray tasks into `out` (see the module docstring).

    `address`: None starts and stops an embedded Ray instance; "auto" or "HOST:PORT" joins a cluster.
    `resume`: continue every cell folder from its last checkpoint (a cell never started starts).
    `steps_floor`: False drops a scaled stage's floor of steps, as `piste run --no-floor` does.
    Raises ConfigError before anything runs when a cell folder is in the way or a cell needs more
    CPUs than any node has; a cell that fails is reported in the result, not raised.
    """
    from piste.training.runner import Runner
    from piste.training.scenario import load

    scenario, out = os.fspath(scenario), Path(out)
    sc = load(scenario, seed=seed, steps_scale=steps_scale, steps_floor=steps_floor)
    n = len(sc.cells)
    todo = list(range(n)) if cells is None else list(cells)
    for c in todo:
        if not 0 <= c < n:
            raise ConfigError(f"{scenario}: grid cell {c} does not exist (the grid has {plural(n, 'cell')})")
    scs = {
        c: sc if c == sc.cell else load(scenario, seed=seed, steps_scale=steps_scale, cell=c, steps_floor=steps_floor)
        for c in todo
    }
    outcomes = {c: CellOutcome(c, cell_folder(out, c, n)) for c in todo}
    for o in outcomes.values():
        if not resume and o.folder.exists() and any(f.name != LOCK_NAME for f in o.folder.iterdir()):
            raise ConfigError(f"{o.folder}: the folder exists and is not empty; choose another --out, or --resume it")
    needs = {c: int(scs[c].data["env"]["threads"]) + 1 for c in todo}
    totals = {c: sum(p.length for p in Runner(scs[c], outcomes[c].folder).plan()) for c in todo}
    argv = sys.argv[1:] if argv is None else argv
    with session(address, largest_task=max(needs.values(), default=1)) as ray:
        check_fits(ray, {f"cell {c}": k for c, k in needs.items()})
        task = ray.remote(run_cell)
        refs = {}
        for c in todo:
            o = outcomes[c]
            refs[
                task.options(
                    num_cpus=needs[c], max_retries=MAX_RETRIES, retry_exceptions=False, name=f"piste cell {c}"
                ).remote(
                    scenario, seed, steps_scale, c, str(o.folder), os.getcwd(), _last_step(o.folder), argv, steps_floor
                )
            ] = c
        _collect(ray, refs, outcomes, totals, progress)
    result = GridResult(out, [outcomes[c] for c in todo])
    if n > 1 and cells is None:
        # `piste run --ray` writes it again once the grid's cross evaluations have run.
        result.report = write_grid_report(out, sc.cells, sc.name, result.status)
    return result


def _collect(
    ray: Any, refs: dict[Any, int], outcomes: dict[int, CellOutcome], totals: dict[int, int], progress: bool
) -> None:
    """Waits for every cell, with one progress display for the grid (cells done, steps per second
    over the cluster, time left), read from the cells' folders."""
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=sum(totals.values()),
            unit="step",
            unit_scale=True,
            dynamic_ncols=True,
            file=sys.stderr,
            smoothing=0.1,
            desc=f"grid 0/{len(refs)} cells",
        )
    pending = list(refs)
    finished = 0
    shown = 0
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1, timeout=1.0)
            for ref in ready:
                o = outcomes[refs[ref]]
                try:
                    r = ray.get(ref)
                    o.status, o.retried, o.resumed_from = "done", r["retried"], r["resumed_from"]
                    o.host, o.seconds, o.evaluations, o.report = r["host"], r["seconds"], r["evaluations"], r["report"]
                except Exception as e:  # noqa: BLE001 (any error of a cell is that cell's outcome)
                    o.status, o.error = "failed", _error_text(e)
                finished += 1
            if bar is not None:
                now = sum(
                    totals[c] if outcomes[c].status == "done" else min(totals[c], _steps_done(outcomes[c].folder))
                    for c in outcomes
                )
                failed = sum(o.status == "failed" for o in outcomes.values())
                bar.set_description(
                    f"grid {finished - failed}/{len(refs)} cells" + (f", {failed} failed" if failed else ""),
                    refresh=False,
                )
                bar.update(max(0, now - shown))
                shown = max(shown, now)
    finally:
        if bar is not None:
            bar.close()
