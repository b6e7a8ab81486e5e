"""`piste serve`: the engine as its own process, serving a batch of matches to learners in other
processes through iceoryx2 shared memory (see docs/shm.md and `piste.connect`).

The server is Rust (crate piste-ipc), compiled into `piste._native` and run in this process by
`_native.serve`, so an installed wheel serves without any binary to find. Its options are declared
once, by `add_arguments`; `piste serve`, the `piste-engine` command and `python -m piste.serve`
all parse them there.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from piste.cli import argtypes
from piste.errors import PisteError
from piste.shipped import SPORTS

DESCRIPTION = "serve a batch to learners in other processes through shared memory (docs/shm.md)"


def _player(value: str) -> str:
    """Who plays a side, checked (with a "did you mean") before the engine starts; a .zip is exported."""
    from piste.players.resolve import resolve_opponent

    try:
        return resolve_opponent(value)
    except PisteError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The engine server's options: the one place they are declared."""
    p.add_argument(
        "--rules", type=argtypes.rules_file, default="foil", help=f"a rule file or one of {', '.join(SPORTS)}"
    )
    p.add_argument("--n-envs", type=argtypes.n_envs, default=1, help="matches in the served batch")
    p.add_argument("--threads", type=argtypes.threads, default=1, help=argtypes.THREADS)
    p.add_argument("--name", required=True, help="the name learners connect to: piste.connect(NAME)")
    p.add_argument("--seed", type=argtypes.seed, default=0, help="the batch's seed (env i's episodes from (seed, i))")
    p.add_argument("--rules-seed", type=argtypes.seed, metavar="SEED", help=argtypes.RULES_SEED_HELP)
    who = "learner, a built-in opponent, an actor file or an SB3 .zip checkpoint"
    p.add_argument("--left", type=_player, default="learner", help=who)
    p.add_argument("--right", type=_player, default="stationary", help=who)
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE", help=argtypes.SET)
    p.add_argument("--random-init", type=argtypes.random_init, default=0.0, help=argtypes.RANDOM_INIT)
    p.add_argument(
        "--max-episode-steps",
        type=argtypes.max_episode_steps,
        help="truncate an episode after N steps (default: only the rules end it)",
    )
    p.add_argument(
        "--attach-timeout",
        type=argtypes.seconds,
        default=60.0,
        help="seconds to wait for each learner side's first learner (at most 1e6)",
    )
    p.add_argument(
        "--on-learner-death",
        choices=("wait", "exit"),
        default="wait",
        help="when a learner dies: wait for a new one, or stop the server",
    )
    p.add_argument(
        "--record",
        type=Path,
        metavar="DIR",
        help="keep replays of the first episodes in DIR (env{i}_{k}.replay; each env's next episode, in turn; "
        "default: no replays)",
    )
    p.add_argument(
        "--record-count",
        type=argtypes.record_count,
        default=1,
        metavar="N",
        help="how many episodes to record with --record (default 1)",
    )


def add_parser(sub: argparse._SubParsersAction, rules_type: object = None, sports: str | None = None) -> None:
    """`piste serve` under the `piste` command (`rules_type` and `sports` are no longer used: the
    options, their types and help come from `add_arguments`)."""
    add_arguments(sub.add_parser("serve", help=DESCRIPTION))


def engine_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The parsed options as `_native.serve` takes them."""
    return {
        "rules": str(args.rules),
        "name": args.name,
        "n_envs": args.n_envs,
        "threads": args.threads,
        "seed": args.seed,
        "left": args.left,
        "right": args.right,
        "sets": list(args.sets),
        "random_init": args.random_init,
        "max_episode_steps": args.max_episode_steps,
        "attach_timeout": args.attach_timeout,
        "on_learner_death": args.on_learner_death,
        "record": None if args.record is None else str(args.record),
        "record_count": args.record_count,
        "rules_seed": args.rules_seed,
    }


def engine_binary() -> str:
    """An executable that takes the engine's options: $PISTE_ENGINE, else the `piste-engine` command
    installed beside this interpreter, else `piste-engine` on PATH (prefer `piste.envs.shm.engine_command`)."""
    import shutil

    env = os.environ.get("PISTE_ENGINE")
    if env:
        return env
    beside = Path(sys.executable).parent / "piste-engine"
    if beside.is_file():
        return str(beside)
    found = shutil.which("piste-engine")
    if found:
        return found
    raise PisteError("the piste-engine command was not found beside this Python; use piste.envs.shm.engine_command()")


def main(args: argparse.Namespace) -> int:
    """Serves in this process until a signal (0), an attach timeout (3) or, with
    `--on-learner-death exit`, a learner's death (4); a setup error prints `error: ...` (1)."""
    from piste import _native

    sys.stdout.flush()
    sys.stderr.flush()
    try:
        return _native.serve(**engine_kwargs(args))
    except PisteError as e:
        sys.stderr.write(f"error: {e}\n")
        return 1


def engine_main(argv: list[str] | None = None) -> int:
    """The `piste-engine` command (and `python -m piste.serve`): `piste serve` by another name."""
    p = argtypes.Parser(prog="piste-engine", description=DESCRIPTION[0].upper() + DESCRIPTION[1:])
    add_arguments(p)
    return main(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(engine_main())
