"""`piste run`, `piste eval` and `piste tournament`: the scenario runner and evaluations on the command line."""

from __future__ import annotations

import argparse
import functools
import json
import sys
from pathlib import Path
from typing import Any

from piste.cli import argtypes
from piste.errors import ConfigError, PisteError
from piste.run_folder import EVALUATION_TEXT, RunFolder
from piste.words import plural

COMMANDS = ("run", "eval", "tournament")
#: Where a .zip checkpoint's export goes: said in the help of every command that takes one.
EXPORTS = (
    "An SB3 .zip checkpoint is exported once to an actor file in piste's cache ($PISTE_CACHE_DIR, else "
    "$XDG_CACHE_HOME/piste or ~/.cache/piste; keyed by the checkpoint's sha256 and the actor format "
    "version), never beside the checkpoint."
)


def add_parsers(sub: argparse._SubParsersAction) -> None:
    from piste.training.scenario.schema import MIN_SCALED_WINDOW

    run = sub.add_parser("run", help="train and evaluate as a scenario file says (reproducibly)")
    run.add_argument(
        "scenario", type=argtypes.scenario_file, help="a scenario file, or a shipped scenario's name (quickstart, ...)"
    )
    run.add_argument("--out", type=Path, help="the run folder (default: a new one under runs/)")
    run.add_argument(
        "--seed", type=argtypes.seed, help="overrides the scenario's seed (default: the scenario's [scenario] seed)"
    )
    run.add_argument(
        "--steps-scale",
        type=argtypes.positive_float,
        default=1.0,
        help="multiplies every step and episode count (stage steps, checkpoint, evaluation and refresh periods, "
        "evaluation episodes, metrics.every and metrics.window, n_steps, learning_starts, lr_every, lr_horizon), "
        f"never below 1, metrics.window kept at {MIN_SCALED_WINDOW} episodes or more; below 1, each stage keeps "
        f"enough steps for the metrics window's episodes ({MIN_SCALED_WINDOW} at most) to end even at their time "
        "limit (n_envs x time_limit x (ceil(window / n_envs) + 1), never more than its own), its periods scaled "
        "with it: 0.01 "
        "for a quick try (a few minutes), whose results are not the scenario's; the run starts by listing what "
        "it changed (default 1)",
    )
    run.add_argument(
        "--no-floor",
        action="store_true",
        help="with --steps-scale, no stage floor: every count scaled alone, for a smoke test whose curves and "
        "report may stay empty (no episode need end)",
    )
    run.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its last complete checkpoint"
    )
    run.add_argument(
        "--trust-folder",
        action="store_true",
        help="with --resume: also resume a run folder of format 1, whose state an older piste kept as pickles "
        "(reading them runs any code they hold: only for a folder whose writer you trust); it is rewritten "
        "into the current, data-only format first. Without it such a folder is refused",
    )
    run.add_argument(
        "--cell", type=argtypes.cell, help="run only this cell of the scenario's grid (default: every cell)"
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument(
        "--ray",
        nargs="?",
        const="",
        metavar="ADDRESS",
        help="each grid cell a Ray task: an embedded instance without ADDRESS, or join `auto` / HOST:PORT "
        "(default: no Ray, the cells one after another here)",
    )

    ev = sub.add_parser(
        "eval",
        help="seeded matches between two players, from A's view (Tables 2 and 3)",
        description="Seeded matches between A and B, A on the left in the first half and on the right in the second; "
        "the outcome table from A's view. With --record DIR, replays of the first N matches of each half "
        "go to DIR/a_left/ and DIR/a_right/ (match_KKKKKK.replay, checked by `piste replay verify`), "
        "listed with players, seeds, outcomes and lengths in DIR/index.json. " + EXPORTS,
    )
    ev.add_argument("a", help="a checkpoint (.zip or actor file) or a built-in opponent")
    ev.add_argument("b", help="the other player, as A")
    ev.add_argument(
        "--rules", help="a rule file or a sport's name (default: foil; foil_authors with --protocol reference)"
    )
    ev.add_argument(
        "--protocol",
        choices=("piste", "reference"),
        default="piste",
        help="piste (default): the halves above, both deterministic unless --sample; reference: the paper's reference "
        "test loop (one env, A on the left sampling, B deterministic, start noise that accumulates across resets after "
        "--drift-after steps, episodes cut at 501 steps), counted in all and by blocks of --block episodes",
    )
    ev.add_argument(
        "--drift-after",
        type=argtypes.drift_after,
        default=50_000,
        metavar="STEPS",
        help="with --protocol reference: env steps before the start noise begins (default 50000)",
    )
    ev.add_argument(
        "--block",
        type=argtypes.block,
        default=100,
        metavar="N",
        help="with --protocol reference: episodes per block of the report (default 100)",
    )
    ev.add_argument("--episodes", type=argtypes.episodes, default=100, help="matches to play, half with A on each side")
    ev.add_argument("--seed", type=argtypes.seed, default=0, help="each half's match k is seeded from (seed, half, k)")
    ev.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE", help=argtypes.SET)
    ev.add_argument("--random-init", type=argtypes.random_init, default=0.0, help=argtypes.RANDOM_INIT)
    ev.add_argument("--n-envs", type=argtypes.n_envs, default=8, help=argtypes.BATCH)
    ev.add_argument("--threads", type=argtypes.threads, default=1, help=argtypes.THREADS)
    ev.add_argument(
        "--record",
        type=Path,
        metavar="DIR",
        help="keep replays of the first matches of each half: DIR/a_left/, DIR/a_right/, DIR/index.json "
        "(default: no replays)",
    )
    ev.add_argument(
        "--record-count",
        type=argtypes.record_count,
        metavar="N",
        help="with --record: matches kept per half (default 2)",
    )
    ev.add_argument(
        "--sample",
        choices=("none", "a", "b", "both"),
        default="none",
        help="which player samples its actions from its policy's distribution, seeded per match and side "
        "(default none: both deterministic; the paper's competition sampled the learner: a)",
    )
    ev.add_argument("--json", action="store_true", help="print the result as JSON instead of the table")
    ev.add_argument(
        "--ray",
        nargs="?",
        const="",
        metavar="ADDRESS",
        help="each half a Ray task: an embedded instance without ADDRESS, or join `auto` / HOST:PORT "
        "(default: no Ray, both halves here)",
    )

    t = sub.add_parser(
        "tournament",
        help="a round robin between checkpoints and anchors: cross table and Elo",
        description="Every pairing plays --episodes matches, half with each player on the left. With --record DIR, "
        "pairing I against J (numbered as in the printed cross table, from 1) keeps replays as "
        "`piste eval --record` does, in DIR/II_vs_JJ/; DIR/index.json lists the pairings' folders. " + EXPORTS,
    )
    t.add_argument("players", nargs="+", help="checkpoints (.zip or actor files) or built-in opponents")
    t.add_argument(
        "--anchors",
        default="stationary,random,lunge",
        help="built-in opponents added to the field, comma-separated ('' for none)",
    )
    t.add_argument("--rules", default="foil", help="a rule file or a sport's name")
    t.add_argument("--episodes", type=argtypes.episodes, default=40, help="episodes per pairing (half on each side)")
    t.add_argument("--seed", type=argtypes.seed, default=0, help="pairing I-J's matches are seeded from it")
    t.add_argument(
        "--out", type=Path, default=Path("tournament"), help="folder for cross_table.csv, ratings.csv, tournament.png"
    )
    t.add_argument(
        "--record",
        type=Path,
        metavar="DIR",
        help="keep replays of the first matches of each half of every pairing, in DIR/II_vs_JJ/ (default: no replays)",
    )
    t.add_argument(
        "--record-count",
        type=argtypes.record_count,
        metavar="N",
        help="with --record: matches kept per half of each pairing (default 2)",
    )
    t.add_argument(
        "--sample",
        default="none",
        metavar="none|all|I,J,...",
        help="players that sample their actions from their policy's distribution: none (default), all, "
        "or their numbers in the cross table (players first, then anchors, from 1)",
    )
    t.add_argument("--json", action="store_true", help="print the result as JSON instead of the tables")
    t.add_argument(
        "--ray",
        nargs="?",
        const="",
        metavar="ADDRESS",
        help="each pairing a Ray task: an embedded instance without ADDRESS, or join `auto` / HOST:PORT "
        "(default: no Ray, the pairings here)",
    )


def _record(args: argparse.Namespace) -> tuple[Path | None, int]:
    """--record and --record-count, checked together (a count without a folder is a mistake)."""
    if args.record_count is not None and args.record is None:
        raise ConfigError("--record-count needs --record DIR")
    if args.record is not None and (args.record / "index.json").exists():
        # The replays of an earlier evaluation are the user's; a new one would overwrite them.
        raise ConfigError(
            f"--record {args.record}: it holds the replays of an earlier evaluation (index.json); "
            "choose a new folder or remove that one"
        )
    return args.record, 2 if args.record_count is None else args.record_count


def sampled_players(text: str, players: list[str]) -> list[str]:
    """`--sample` of a tournament: none, all, or player numbers (from 1, as in the cross table)."""
    text = text.strip()
    if text == "none":
        return []
    if text == "all":
        return list(players)
    chosen = []
    for part in text.split(","):
        k = part.strip()
        if not k.isdigit() or not 1 <= int(k) <= len(players):
            raise ConfigError(
                f"--sample {text}: {k!r} is not a player number 1 to {len(players)} (or give none or all)"
            )
        chosen.append(players[int(k) - 1])
    return chosen


def _params(sets: list[str]) -> dict[str, float]:
    out = {}
    for s in sets:
        name, eq, value = s.partition("=")
        if not eq:
            raise PisteError(f"--set takes NAME=VALUE, not {s!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise PisteError(f"--set {name}: expected a number, not {value!r}") from None
    return out


def main(args: argparse.Namespace) -> int:
    try:
        if args.command == "run":
            return _run(args)
        if args.command == "eval":
            return _eval(args)
        return _tournament(args)
    except PisteError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1


def _run(args: argparse.Namespace) -> int:
    from piste.training.run_setup import default_out, refuse_not_folder
    from piste.training.scenario import load
    from piste.training.scenario.reader import scaled_summary

    if args.out is not None:
        refuse_not_folder(args.out)  # before a grid's cell folders are made inside it
    if args.resume and args.out is None:
        print("error: --resume needs --out, the run folder to continue", file=sys.stderr)
        return 2
    if args.trust_folder and (not args.resume or args.ray is not None):
        # Only a local resume reads (and rewrites) an old folder's pickles, once, where the user sees it.
        print(
            "error: --trust-folder goes with --resume and without --ray (resume an old grid's cells "
            "locally once, with --cell K, then on Ray)",
            file=sys.stderr,
        )
        return 2
    # A resumed run reads its own resolved scenario (run.json), not the file again.
    sc = load(
        args.scenario, seed=args.seed, steps_scale=args.steps_scale, cell=args.cell, steps_floor=not args.no_floor
    )
    if (scaled := scaled_summary(sc)) is not None:
        print(scaled, file=sys.stderr)
    out = args.out or default_out(sc)
    if args.ray is not None:
        return _run_on_ray(args, sc, out)
    return _run_cells(args, sc, out)


def _print_cell(folder: Path, evaluations: list[dict], report: str | None) -> None:
    from piste.evaluation import table

    for r in evaluations:
        print(f"## {r['name']} ({folder})\n")
        print(table(r))
    print("\n".join(closing_lines(folder, evaluations, report)) + "\n")


def closing_lines(folder: Path, evaluations: list[dict], report: str | None) -> list[str]:
    """A cell's last lines: one per final evaluation table (its name, A's score and win share, so the
    outcome is read without scrolling back), then what to open next, each by its path."""
    from piste.evaluation import scoring

    lines = [f"final evaluations of {folder}:"]
    for r in evaluations:
        win = 100.0 * r["counts"]["win"] / r["episodes"] if r["episodes"] else 0.0
        lines.append(
            f"  {r['name']}: score of A {r['score']:.4f} ({scoring(r)}), "
            f"A wins {win:.1f}% of {plural(r['episodes'], 'episode')} against {r['b']}"
        )
    if not evaluations:
        lines.append("  none (the scenario has no [[evaluation]])")
    lines.append("open next:")
    if report:
        lines.append(f"  report: {report} (plots, clips and tables; opens in a browser, from disk)")
    text = folder / EVALUATION_TEXT
    if text.is_file():
        lines.append(f"  tables: {text} (the final evaluation tables above, as text)")
    lines.append(f"  folder: {folder} (checkpoints/, metrics.csv, replays/)")
    return lines


def _print_cross_evaluations(sc, out: Path, finals: dict[int, Path]) -> None:
    """The scenario's `[[cross_evaluation]]`s between the cells in `finals`, run and printed."""
    from piste.evaluation import table
    from piste.training.cells import cross_evaluations

    for cx, r in cross_evaluations(sc, out, finals):
        print(f"## {cx['name']}: cell {cx['a']} against cell {cx['b']}\n")
        print(table(r))


def _run_cells(args: argparse.Namespace, sc, out: Path) -> int:
    from piste.training.cells import cells, nothing_to_resume

    grid = cells(
        args.scenario,
        sc,
        out,
        seed=args.seed,
        steps_scale=args.steps_scale,
        only=args.cell,
        resume=args.resume,
        trust_folder=args.trust_folder,
        steps_floor=not args.no_floor,
    )
    if args.resume and nothing_to_resume(grid):
        print(f"error: {out}: nothing to resume (no cell of the grid has a run.json)", file=sys.stderr)
        return 2
    finals: dict[int, Path] = {}
    for cell in grid:
        if len(sc.cells) > 1:
            print(f"grid cell {cell.index} of {len(sc.cells)}: {cell.overrides}", file=sys.stderr)
        result = cell.run(progress=not args.no_progress)
        _print_cell(cell.folder, result["evaluations"], result["report"])
        finals[cell.index] = RunFolder(cell.folder).final_checkpoint()
    _print_cross_evaluations(sc, out, finals)
    if len(sc.cells) > 1 and args.cell is None:
        from piste.report.grid import write_grid_report

        report = write_grid_report(out, sc.cells, sc.name, cross=sc.data.get("cross_evaluation", []))
        print(f"grid report: {report}", file=sys.stderr)
    print(f"run folder: {out}", file=sys.stderr)
    return 0


def _run_on_ray(args: argparse.Namespace, sc, out: Path) -> int:
    """`piste run SCENARIO --ray [ADDRESS]`: the grid's cells as Ray tasks (`piste.distributed.run_grid`),
    printed as `piste run` prints them, then a summary of cells done / failed / retried. Exit 0 when
    every cell is done, 1 otherwise."""
    from piste.distributed.grid import run_grid

    res = run_grid(
        args.scenario,
        out,
        address=args.ray or None,
        seed=args.seed,
        steps_scale=args.steps_scale,
        cells=None if args.cell is None else [args.cell],
        resume=args.resume,
        progress=not args.no_progress,
        steps_floor=not args.no_floor,
    )
    finals = {}
    for c in res.cells:
        if c.status != "done":
            continue
        _print_cell(c.folder, c.evaluations, c.report)
        try:
            finals[c.cell] = RunFolder(c.folder).final_checkpoint()
        except PisteError as e:
            raise PisteError(f"{c.folder}: the cell is done but its manifest cannot be read ({e})") from None
    _print_cross_evaluations(sc, out, finals)
    if res.report is not None and sc.data.get("cross_evaluation"):
        from piste.report.grid import write_grid_report

        res.report = write_grid_report(out, sc.cells, sc.name, res.status, cross=sc.data["cross_evaluation"])
    print(res.summary(), file=sys.stderr)
    if res.report is not None:
        print(f"grid report: {res.report}", file=sys.stderr)
    print(f"run folder: {out}", file=sys.stderr)
    return 0 if res.ok else 1


def _eval(args: argparse.Namespace) -> int:
    from piste.evaluation import evaluate, table

    if args.protocol == "reference":
        return _eval_reference(args)
    record, count = _record(args)
    run = evaluate
    if args.ray is not None:
        from piste.distributed import evaluate as on_ray  # the same call, its halves as Ray tasks

        run = functools.partial(on_ray, address=args.ray or None)
    r = run(
        args.a,
        args.b,
        args.rules or "foil",
        args.episodes,
        args.seed,
        params=_params(args.sets),
        random_init=args.random_init,
        n_envs=max(1, args.n_envs),
        threads=max(1, args.threads),
        record=record,
        record_count=count,
        sample=args.sample,
    )
    if args.json:
        print(_with_commit(r))
    else:
        print(table(r), end="")
        if record is not None:
            print(f"\nreplays: {len(r['replays']['files'])} in {record} (listed in {record / 'index.json'})")
    return 0


def _with_commit(r: dict[str, Any]) -> str:
    """An evaluation as `--json` prints it, with the commit of the piste that played it (None from a
    wheel), so a saved result says where it came from."""
    from piste.training.checkpoints import source_commit

    return json.dumps({**r, "commit": source_commit()}, indent=2, sort_keys=True)


def _eval_reference(args: argparse.Namespace) -> int:
    from piste.evaluation.reference import evaluate_reference, reference_table

    # The protocol fixes these: a value given for one would be silently ignored.
    fixed = {
        "--record": args.record is not None,
        "--ray": args.ray is not None,
        "--sample": args.sample != "none",
        "--random-init": args.random_init != 0.0,
    }
    given = [k for k, v in fixed.items() if v]
    if given:
        raise PisteError(
            f"--protocol reference fixes what {', '.join(given)} would set (one env, A sampling, its own start noise): "
            "drop it, or use --protocol piste"
        )
    r = evaluate_reference(
        args.a,
        args.b,
        rules=args.rules or "foil_authors",
        episodes=args.episodes,
        seed=args.seed,
        params=_params(args.sets),
        drift_after=args.drift_after,
        block=args.block,
    )
    print(_with_commit(r) if args.json else reference_table(r), end="\n" if args.json else "")
    return 0


def _tournament(args: argparse.Namespace) -> int:
    from piste.evaluation.tournament import run_tournament

    anchors = [a for a in args.anchors.split(",") if a.strip()]
    players = list(dict.fromkeys([*args.players, *anchors]))
    record, count = _record(args)
    run = run_tournament
    if args.ray is not None:
        from piste.distributed import tournament  # the same round robin, its pairings as Ray tasks

        run = functools.partial(tournament, address=args.ray or None)
    r = run(
        players,
        args.rules,
        args.episodes,
        args.seed,
        args.out,
        record=record,
        record_count=count,
        sampled=sampled_players(args.sample, players),
    )
    from piste.report import write_report

    report = write_report(args.out)
    if args.json:
        print(json.dumps(r, indent=2, sort_keys=True))
    else:
        print(r["text"], end="")
        print(f"report: {report} (opens in a browser, from disk)")
    return 0
