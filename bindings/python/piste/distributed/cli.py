"""`piste run SCENARIO --ray [ADDRESS]`: the grid's cells as Ray tasks, printed as `piste run` prints
them, then a summary of cells done / failed / retried. Exit 0 when every cell is done, 1 otherwise."""

from __future__ import annotations

import argparse
import json
import sys

from piste.errors import PisteError


def run(args: argparse.Namespace) -> int:
    from piste.cli.scenarios import cross_evaluations
    from piste.distributed.grid import run_grid
    from piste.evaluation import table
    from piste.training.runner import default_out
    from piste.training.scenario import load
    from piste.training.scenario.reader import scaled_summary

    if args.resume and args.out is None:
        print("error: --resume needs --out, the run folder to continue", file=sys.stderr)
        return 2
    sc = load(args.scenario, seed=args.seed, steps_scale=args.steps_scale, cell=args.cell)
    if (scaled := scaled_summary(sc)) is not None:
        print(scaled, file=sys.stderr)
    out = args.out or default_out(sc)
    res = run_grid(
        args.scenario,
        out,
        address=args.ray or None,
        seed=args.seed,
        steps_scale=args.steps_scale,
        cells=None if args.cell is None else [args.cell],
        resume=args.resume,
        progress=not args.no_progress,
    )
    finals = {}
    for c in res.cells:
        if c.status != "done":
            continue
        for r in c.evaluations:
            print(f"## {r['name']} ({c.folder})\n")
            print(table(r))
        print(f"report: {c.report} (opens in a browser, from disk)\n")
        try:
            last = json.loads((c.folder / "checkpoints" / "manifest.json").read_text())["checkpoints"][-1]
        except (OSError, ValueError, KeyError, IndexError) as e:
            raise PisteError(f"{c.folder}: the cell is done but its manifest cannot be read ({e})") from None
        finals[c.cell] = c.folder / "checkpoints" / last["file"]
    cross_evaluations(sc, out, finals)
    if res.report is not None and sc.data.get("cross_evaluation"):
        from piste.report.grid import write_grid_report

        res.report = write_grid_report(out, sc.cells, sc.name, res.status, cross=sc.data["cross_evaluation"])
    print(res.summary(), file=sys.stderr)
    if res.report is not None:
        print(f"grid report: {res.report}", file=sys.stderr)
    print(f"run folder: {out}", file=sys.stderr)
    return 0 if res.ok else 1
