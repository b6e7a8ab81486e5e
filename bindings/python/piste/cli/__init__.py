"""The `piste` command. Subcommands that run the engine are carried out in Rust (piste._native);
this module parses arguments, resolves sport names to rule files and prints."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from piste import _native
from piste.cli import argtypes
from piste.cli import media as cli_media
from piste.cli import results as cli_results
from piste.cli import scenarios as cli_scenarios
from piste.errors import PisteError
from piste.players.resolve import BUILT_IN
from piste.shipped import SPORTS, sport_path

OPPONENTS = BUILT_IN  # the engine's list (piste.players.resolve)
#: The built-in players written for one kind of sport (the engine refuses them on another).
SCRIPTED_FOR = "lunge and retreat play fencing, pusher sumo"


def _emit(result: tuple[str, str, int]) -> int:
    stdout, stderr, code = result
    if stdout:
        sys.stdout.write(stdout)
    if stderr:
        sys.stderr.write(stderr)
    return code


_rules = argtypes.rules_file


def _checked_file(value: str) -> Path:
    """`rules check` and `rules run`: a shipped sport's name is its rule file; any other value is a
    path, whose problems the rules checker reports as diagnostics."""
    return sport_path(value) if value in SPORTS and not Path(value).is_file() else Path(value)


def _opponent(value: str) -> str:
    """A built-in opponent's name, an actor file, or an SB3 `.zip` checkpoint (exported on first use)."""
    from piste.players.resolve import resolve_opponent

    try:
        return resolve_opponent(value)
    except PisteError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _parser() -> argparse.ArgumentParser:
    p = argtypes.Parser(prog="piste", description="A deterministic physics arena for two-player sports.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    rules = sub.add_parser("rules", help="check a rule file, or run its referee on scripted events")
    rsub = rules.add_subparsers(dest="rules_command", required=True, metavar="ACTION")
    check = rsub.add_parser("check", help="print a rule file's summary, or every diagnostic")
    check.add_argument("file", type=_checked_file, help=f"a rule file or one of {', '.join(SPORTS)}")
    run = rsub.add_parser("run", help="run the referee alone on an event list")
    run.add_argument("file", type=_checked_file, help=f"a rule file or one of {', '.join(SPORTS)}")
    run.add_argument(
        "--events", type=Path, required=True, help='JSON list: [{"step": 12, "event": "touch", "agent": "left"}, ...]'
    )
    run.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="overrides a rule parameter, as often as needed (`--set time_limit=500`)",
    )
    run.add_argument("--json", action="store_true", help="print the referee's trace as JSON instead of text")
    run.add_argument("--seed", type=argtypes.seed, default=0, help="the seed of the rules' draws (random(), coin())")

    sim = sub.add_parser(
        "simulate",
        help="play seeded matches between built-in or checkpoint opponents",
        description="Seeded matches between two built-in or checkpoint opponents. " + cli_scenarios.EXPORTS,
    )
    sim.add_argument("--rules", type=_rules, default="foil", help=f"a rule file or one of {', '.join(SPORTS)}")
    sim.add_argument("--seed", type=argtypes.seed, default=0, help="match k is seeded by (seed, k)")
    sim.add_argument("--rules-seed", type=argtypes.seed, metavar="SEED", help=argtypes.RULES_SEED_HELP)
    sim.add_argument("--episodes", type=argtypes.episodes, default=10, help="matches to play")
    sim.add_argument("--n-envs", type=argtypes.n_envs, default=1, help=argtypes.BATCH)
    sim.add_argument("--threads", type=argtypes.threads, default=1, help=argtypes.THREADS)
    who = f"one of {', '.join(OPPONENTS)} ({SCRIPTED_FOR}), an actor file, or an SB3 .zip checkpoint"
    sim.add_argument("--left", type=_opponent, default="random", help=who)
    sim.add_argument("--right", type=_opponent, default="random", help=who)
    sim.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE", help=argtypes.SET)
    sim.add_argument("--random-init", type=argtypes.random_init, default=0.0, help=argtypes.RANDOM_INIT)
    sim.add_argument(
        "--record",
        type=Path,
        metavar="DIR",
        help="write a replay of every match into DIR (DIR/match_KKKKKK.replay; default: no replays)",
    )
    sim.add_argument(
        "--record-count",
        type=argtypes.record_count,
        metavar="N",
        help="with --record: keep only matches 0 .. N-1 (which ones does not depend on --n-envs or --threads; "
        "default: every match)",
    )
    sim.add_argument(
        "--sample",
        choices=("none", "left", "right", "both"),
        default="none",
        help="which side samples its actions from its policy's distribution (default none: deterministic)",
    )
    sim.add_argument("--json", action="store_true", help="print the counts as JSON instead of the table")

    replay = sub.add_parser("replay", help="work with replay files")
    rpsub = replay.add_subparsers(dest="replay_command", required=True, metavar="ACTION")
    verify = rpsub.add_parser("verify", help="re-simulate a replay and compare its state hashes")
    verify.add_argument("file", type=Path, help="a replay file (.replay)")
    verify.add_argument("--rules", type=Path, help="the rule file (default: the path the replay recorded)")
    cli_media.add_render_parser(rpsub)

    sub.add_parser(
        "demo",
        help="three seeded foil matchups of the built-in opponents and their outcome tables (no training: `piste run quickstart` trains)",
    )
    from piste import serve

    serve.add_parser(sub)
    cli_scenarios.add_parsers(sub)
    cli_media.add_parsers(sub, _rules)
    cli_results.add_parser(sub)
    return p


def demo() -> int:
    """Seeded foil matches between the built-in opponents, with their outcome tables."""
    foil = str(sport_path("foil"))
    print("piste demo: seeded foil matches in the Rust engine (each table from left's view)\n")
    code = 0
    for left, right, episodes in (("lunge", "stationary", 20), ("random", "random", 20), ("lunge", "retreat", 10)):
        code |= _emit(_native.simulate(foil, 7, episodes, 4, 2, left, right, [], None, False, 0.1))
        print()
    return code


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "rules":
        if args.rules_command == "check":
            return _emit(_native.rules_check(str(args.file)))
        return _emit(_native.rules_run(str(args.file), str(args.events), args.sets, args.json, args.seed))
    if args.command == "simulate":
        record = str(args.record) if args.record else None
        return _emit(
            _native.simulate(
                str(args.rules),
                args.seed,
                args.episodes,
                args.n_envs,
                args.threads,
                args.left,
                args.right,
                args.sets,
                record,
                args.json,
                args.random_init,
                record_count=args.record_count,
                sample=(args.sample in ("left", "both"), args.sample in ("right", "both")),
                rules_seed=args.rules_seed,
            )
        )
    if args.command == "replay":
        if args.replay_command == "render":
            return cli_media.render(args)
        try:
            from piste.media.video import rules_for

            rules = rules_for(args.file, args.rules)
        except PisteError:
            rules = None  # replay_verify reports what is wrong with the file
        return _emit(_native.replay_verify(str(args.file), rules))
    if args.command == "demo":
        return demo()
    if args.command == "serve":
        from piste import serve

        return serve.main(args)
    if args.command == "watch":
        return cli_media.watch(args)
    if args.command == "report":
        return cli_media.report(args)
    if args.command == "results":
        return cli_results.main(args)
    if args.command in cli_scenarios.COMMANDS:
        return cli_scenarios.main(args)
    return 2
