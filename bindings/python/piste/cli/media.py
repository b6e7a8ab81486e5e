"""`piste replay render`, `piste watch` and `piste report`: seeing matches on the command line."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from piste.cli import argtypes
from piste.errors import PisteError
from piste.run_folder import RunFolder
from piste.words import plural


def _size(value: str) -> tuple[int, int]:
    from piste.media.video import parse_size

    try:
        return parse_size(value)
    except PisteError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_render_parser(rpsub: argparse._SubParsersAction) -> None:
    from piste.envs.render import CAMERAS
    from piste.media.video import DEFAULT_FPS

    r = rpsub.add_parser(
        "render",
        help="re-simulate a replay (hashes checked) and write it as a GIF or MP4 video",
        description="Re-simulates the replay, checking its state hashes on the way, and writes one frame per step "
        "(plus the start pose) with a scoring-box overlay: each fencer's touch light (left red, right "
        "green) and foul light (yellow), the referee's state, the clock and the score. Headless: "
        "rendering goes through OSMesa where there is no display. Nothing is written unless the "
        "replay re-simulates identically; an existing file is kept unless --force is given.",
    )
    r.add_argument("file", type=Path, help="a replay file (.replay)")
    r.add_argument("--out", type=Path, required=True, help="the video: FILE.gif or FILE.mp4")
    r.add_argument(
        "--camera",
        choices=CAMERAS,
        default="side",
        help="side (along the piste), top (from above) or follow (a side view tracking both players)",
    )
    r.add_argument(
        "--size", type=_size, default=(640, 480), metavar="WxH", help="frame size in pixels (default 640x480)"
    )
    r.add_argument(
        "--fps", type=_fps, default=DEFAULT_FPS, help=f"frames per second (default {DEFAULT_FPS}: real time)"
    )
    r.add_argument(
        "--max-steps",
        type=argtypes.video_steps,
        metavar="N",
        help="stop the video after N steps (default: the whole replay)",
    )
    r.add_argument("--rules", type=Path, help="the rule file (default: the path the replay recorded)")
    r.add_argument("--force", action="store_true", help="replace --out if it exists")


def _fps(value: str) -> int:
    from piste.media.video import check_fps

    n = argtypes.positive_int(value)
    try:
        check_fps(n)
    except PisteError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return n


def add_parsers(sub: argparse._SubParsersAction, rules_type) -> None:
    w = sub.add_parser(
        "watch",
        help="a live match in MuJoCo's viewer window (where there is a display)",
        description="Plays A (left) against B (right) in MuJoCo's interactive viewer, in real time, one episode "
        "after another until the window is closed or --episodes are played. A and B are built-in "
        "opponents or checkpoints (SB3 .zip or actor files). Without a display it says so: record "
        "matches with `piste simulate --record DIR` or `piste eval --record DIR` and render them "
        "with `piste replay render`.",
    )
    w.add_argument("a", help="left: a built-in opponent or a checkpoint")
    w.add_argument("b", nargs="?", default="stationary", help="right (default stationary)")
    w.add_argument("--rules", type=rules_type, default="foil", help="a rule file or a sport's name")
    w.add_argument("--seed", type=argtypes.seed, default=0, help="match k is seeded by (seed, k)")
    w.add_argument(
        "--episodes",
        type=argtypes.episodes,
        metavar="N",
        help="stop after N episodes (default: play until the window closes)",
    )
    w.add_argument(
        "--speed",
        type=argtypes.speed,
        default=1.0,
        help=f"playback speed, {argtypes.MIN_SPEED} to {argtypes.MAX_SPEED} (1 = real time)",
    )
    w.add_argument(
        "--random-init",
        type=argtypes.random_init,
        default=0.1,
        help="start noise U(-r, r) on joint states, so episodes differ (default 0.1)",
    )

    rep = sub.add_parser(
        "report",
        help="write report.html in a run or tournament folder",
        description="Writes RUN/report.html: the scenario, the outcome curves, the evaluation tables, the ratings and "
        "the rendered clips, as one static page that opens from disk. Clips missing for the replays of "
        "a scenario run are rendered first (at most --clips per stage).",
    )
    rep.add_argument("folder", type=Path, help="a run folder (from piste run) or a tournament folder")
    rep.add_argument(
        "--clips",
        type=argtypes.clips,
        metavar="N",
        help="clips per stage (default: the scenario's [report] clips_per_stage)",
    )


def render(args: argparse.Namespace) -> int:
    from piste.media.video import render_replay

    try:
        r = render_replay(
            args.file,
            args.out,
            camera=args.camera,
            size=args.size,
            fps=args.fps,
            rules=args.rules,
            overwrite=args.force,
            max_steps=args.max_steps,
        )
    except PisteError as e:
        sys.stderr.write(f"error: {e}\n")
        return 2
    w, h = r["size"]
    print(
        f"wrote {r['path']}: {plural(r['frames'], 'frame')} of {w}x{h} at {r['fps']} fps, camera {r['camera']} "
        f"(the replay's {plural(r['steps'], 'step')} re-simulated, hashes identical)"
    )
    return 0


def _rules_arg(path: Path) -> str:
    """A rule file as `--rules` takes it back: a shipped sport by its name, any other file by its path."""
    from piste.shipped import sport_path

    try:
        if sport_path(path.stem) == path:
            return path.stem
    except PisteError:
        pass
    return shlex.quote(str(path))


def watch(args: argparse.Namespace) -> int:
    from piste.envs.render import has_display

    if not has_display():
        sys.stderr.write(
            "error: piste watch opens MuJoCo's viewer window, and there is no display here (DISPLAY and "
            "WAYLAND_DISPLAY are unset).\nOn a headless machine, record matches and render them to video:\n"
            f"  piste simulate --rules {_rules_arg(args.rules)} --left {args.a} --right {args.b} --episodes 1 "
            "--record matches/\n"
            "  piste replay render matches/match_000000.replay --out match.mp4\n"
        )
        return 2
    try:
        return _watch(args)
    except PisteError as e:
        sys.stderr.write(f"error: {e}\n")
        return 2


def _watch(args: argparse.Namespace) -> int:
    from piste import _native
    from piste.envs.render import RENDER_FPS, MatchRenderer
    from piste.evaluation import engine_player

    left, right = engine_player(args.a), engine_player(args.b)
    engine = _native.Engine(str(args.rules), 1, 1, [], args.random_init, left, right)
    engine.reset(args.seed)
    view = MatchRenderer(engine.model_xml, "human")
    period = 1.0 / (RENDER_FPS * args.speed)
    labels = f"{args.a} (left)\n{args.b} (right)\nstate\nstep\nepisode"
    episodes, step, score, state = 0, 0, (0, 0), "-"
    try:
        view.render(engine.qpos(0))
        next_frame = time.monotonic()
        while view.is_open():
            slot = engine.step()
            step += 1
            info = engine.infos(slot, "left")[0]
            score, state = info["score"], info["state"]
            view.caption(labels, f"{score[0]}\n{score[1]}\n{state}\n{step}\n{episodes + 1}")
            view.render(engine.qpos(0))
            if engine.views(slot)["terminated"][0]:
                episodes += 1
                winner = info["winner"] or "nobody"
                print(
                    f"episode {episodes}: {info['state']} ({info['cause']}), won by {winner}, score "
                    f"{score[0]}-{score[1]}, {plural(step, 'step')}",
                    flush=True,
                )
                step = 0
                if args.episodes and episodes >= args.episodes:
                    break
            next_frame += period
            time.sleep(max(0.0, next_frame - time.monotonic()))
    finally:
        view.close()
    return 0


def report(args: argparse.Namespace) -> int:
    from piste.report import write_report

    try:
        if RunFolder(args.folder).scenario.is_file():
            from piste.media.clips import render_clips

            for line in render_clips(args.folder, per_stage=args.clips):
                # As `piste run` tells them: a clip that cannot be rendered is a warning, on stderr.
                if line.startswith("could not"):
                    print(f"warning: {line}", file=sys.stderr)
                else:
                    print(line)
        path = write_report(args.folder)
    except PisteError as e:
        sys.stderr.write(f"error: {e}\n")
        return 2
    print(f"wrote {path}")
    return 0
