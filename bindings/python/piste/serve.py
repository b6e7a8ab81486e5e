"""`piste serve`: start the `piste-engine` binary, which serves a batch of matches to learners in
other processes through iceoryx2 shared memory (see docs/shm.md and `piste.connect`)."""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path

from piste import argtypes

from piste.errors import PisteError


def engine_binary() -> str:
    """The `piste-engine` binary: $PISTE_ENGINE, else the repository's target/release (an editable
    install, as `make setup` leaves it), else `piste-engine` on PATH."""
    env = os.environ.get("PISTE_ENGINE")
    if env:
        return env
    repo = Path(__file__).resolve().parents[3] / "target" / "release" / "piste-engine"
    if repo.is_file():
        return str(repo)
    found = shutil.which("piste-engine")
    if found:
        return found
    raise PisteError("the piste-engine binary was not found: run `make setup`, or set PISTE_ENGINE to its path")


def add_parser(sub: argparse._SubParsersAction, rules_type, sports: str) -> None:  # noqa: ANN001 (an argparse type)
    s = sub.add_parser("serve", help="serve a batch to learners in other processes through shared memory (docs/shm.md)")
    s.add_argument("--rules", type=rules_type, default="foil", help=f"a rule file or one of {sports}")
    s.add_argument("--n-envs", type=argtypes.positive_int, default=1)
    s.add_argument("--threads", type=argtypes.positive_int, default=1)
    s.add_argument("--name", required=True, help="the name learners connect to: piste.connect(NAME)")
    s.add_argument("--seed", type=argtypes.seed, default=0)
    s.add_argument("--left", default="learner", help="learner, a built-in opponent or an actor file")
    s.add_argument("--right", default="stationary", help="learner, a built-in opponent or an actor file")
    s.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE")
    s.add_argument("--random-init", type=argtypes.non_negative_float, default=0.0)
    s.add_argument("--max-episode-steps", type=argtypes.positive_int)
    s.add_argument("--attach-timeout", type=argtypes.non_negative_float, default=60.0, help="seconds to wait for each learner side's first learner")
    s.add_argument("--on-learner-death", choices=("wait", "exit"), default="wait")
    s.add_argument("--record", type=Path, metavar="DIR",
                   help="keep replays of the first episodes in DIR (env{i}_{k}.replay; each env's next episode, in turn)")
    s.add_argument("--record-count", type=argtypes.positive_int, default=1, metavar="N",
                   help="how many episodes to record with --record (default 1)")


def serve_and_connect(*, rules: str, n_envs: int, threads: int, seed: int, params: dict[str, float],
                      random_init: float, max_episode_steps: int | None, side: str = "left",
                      opponent: str = "stationary", timeout: float = 60.0):  # noqa: ANN201 (a ShmVecEnv)
    """Starts a private `piste-engine` for one learner and connects to it: the `shm` backend of a
    scenario. Closing the returned VecEnv stops the engine. The engine exits by itself if this
    process dies (`--on-learner-death exit`), so nothing is left running."""
    import subprocess
    import uuid

    from piste.shm import connect

    name = f"run-{os.getpid()}-{uuid.uuid4().hex[:12]}"
    a = [engine_binary(), "--rules", str(rules), "--name", name, "--n-envs", str(n_envs), "--threads", str(threads),
         "--seed", str(seed), "--left", "learner" if side == "left" else opponent,
         "--right", "learner" if side == "right" else opponent, "--random-init", repr(float(random_init)),
         "--attach-timeout", str(timeout), "--on-learner-death", "exit"]
    for k, v in params.items():
        a += ["--set", f"{k}={float(v)!r}"]
    if max_episode_steps:
        a += ["--max-episode-steps", str(max_episode_steps)]
    import tempfile

    # The engine's own messages (attach, detach) are not the run's output; they are kept aside and
    # shown only if the engine fails to come up.
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(a, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log)
    try:
        env = connect(name, side=side, timeout=timeout)
    except BaseException as e:
        proc.terminate()
        proc.wait(10)
        log.seek(0)
        said = log.read().decode(errors="replace").strip()
        if said and isinstance(e, PisteError):
            raise type(e)(f"{e}\nthe engine said:\n{said}") from None
        raise
    finally:
        log.close()
    env.own_engine(proc)
    return env


def argv(args: argparse.Namespace) -> list[str]:
    a = [engine_binary(), "--rules", str(args.rules), "--n-envs", str(args.n_envs), "--threads", str(args.threads),
         "--name", args.name, "--seed", str(args.seed), "--left", args.left, "--right", args.right,
         "--random-init", str(args.random_init), "--attach-timeout", str(args.attach_timeout),
         "--on-learner-death", args.on_learner_death]
    for s in args.sets:
        a += ["--set", s]
    if args.max_episode_steps:
        a += ["--max-episode-steps", str(args.max_episode_steps)]
    if getattr(args, "record", None) is not None:
        a += ["--record", str(args.record), "--record-count", str(args.record_count)]
    return a


def main(args: argparse.Namespace) -> int:
    try:
        a = argv(args)
    except PisteError as e:
        sys.stderr.write(f"error: {e}\n")
        return 2
    # The engine replaces this process, so SIGINT and SIGTERM reach it directly.
    sys.stdout.flush()
    sys.stderr.flush()
    os.execv(a[0], a)
    return 2  # not reached
