"""Videos of replays (`piste replay render`): a replay is re-simulated in the engine with every stored
state hash checked, each frame is drawn with MuJoCo's renderer (headless through OSMesa, see
`piste.envs.render`), a scoring-box overlay is painted on it, and the frames are written as a GIF or an
H.264 MP4.

A video has one frame per engine step plus the start pose: a replay of T steps gives T + 1 frames,
shown at 20 frames per second by default, which is real time (one step is 0.05 s).

Nothing is written until the replay has re-simulated identically: a missing, truncated, altered or
foreign replay, one recorded with other rules, an unknown camera or an output that cannot be written
raises a `piste.PisteError` and leaves no file behind. The video is written to a temporary file
beside the target and renamed over it at the end, and an existing file is only replaced when asked.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from piste import _native
from piste.envs.render import MatchRenderer, check_camera
from piste.errors import ConfigError, PisteError, PisteIOError, ReplayError

FORMATS = (".gif", ".mp4")
DEFAULT_SIZE = (640, 480)
MAX_SIDE = 4096
DEFAULT_FPS = 20

# The scoring box's colours: the left fencer's light red and the right's green, as on a fencing
# scoring box; a foul light is yellow.
TOUCH_RGB = ((220, 30, 30), (30, 200, 60))
FOUL_RGB = (250, 210, 40)
OFF_RGB = (70, 70, 70)


@dataclass(frozen=True)
class Playback:
    """A replay re-simulated: its header, the model, and per frame the joint positions and the
    scoring box (`piste._native.replay_playback`)."""

    path: Path
    header: dict[str, Any]
    model_xml: str
    agents: tuple[str, str]
    qpos: np.ndarray
    boards: list[dict[str, Any]]
    #: The replay's steps (all re-simulated, even when fewer frames were kept).
    steps: int

    @property
    def frames(self) -> int:
        return len(self.boards)


def rules_for(path: str | os.PathLike[str], rules: str | os.PathLike[str] | None = None) -> str | None:
    """The rule file to re-simulate a replay with: `rules` when given; else the path the replay
    recorded, or, when no file is there any more (a run folder moved to another machine), the
    shipped sport of that file name. The engine checks the file's hash against the recorded one
    either way, so a fallback can never re-simulate with other rules."""
    if rules is not None:
        return os.fspath(rules)
    from piste.shipped import SPORTS, sport_path

    recorded = Path(json.loads(_native.replay_header(os.fspath(path)))["rules_path"])
    if not recorded.is_file() and recorded.suffix == ".rules" and recorded.stem in SPORTS:
        return str(sport_path(recorded.stem))
    return None


def load_playback(
    path: str | os.PathLike[str], rules: str | os.PathLike[str] | None = None, max_frames: int | None = None
) -> Playback:
    """Re-simulates the replay at `path`, keeping the first `max_frames` frames (all by default);
    raises ReplayError (or PisteIOError) when it cannot be read or does not re-simulate identically,
    to its last step."""
    p = Path(path)
    if not p.is_file():
        if p.exists():
            raise ReplayError(f"{p}: not a file")
        raise ReplayError(f"{p}: no such replay file")
    d = _native.replay_playback(str(p), rules_for(p, rules), max_frames)
    header = json.loads(d["header"])
    return Playback(p, header, d["model_xml"], tuple(d["agents"]), d["qpos"], d["boards"], d["steps"])


def parse_size(value: str) -> tuple[int, int]:
    """`WxH`, each side from 16 to 4096 pixels."""
    parts = value.lower().split("x")
    try:
        w, h = (int(x) for x in parts)
    except ValueError:
        raise ConfigError(f"size {value!r}: expected WIDTHxHEIGHT in pixels, such as 640x480") from None
    check_size((w, h))
    return w, h


def check_size(size: Sequence[int]) -> None:
    w, h = size
    if not (16 <= w <= MAX_SIDE and 16 <= h <= MAX_SIDE):
        raise ConfigError(f"size {w}x{h}: each side must be from 16 to {MAX_SIDE} pixels")


def check_output(out: Path, size: Sequence[int], overwrite: bool) -> str:
    """The output's format (".gif" or ".mp4"), after checking that it can be written."""
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise ConfigError(
            f"{out}: the video format comes from the file name; use .gif or .mp4, not {out.suffix or 'no suffix'!r}"
        )
    if suffix == ".mp4" and (size[0] % 2 or size[1] % 2):
        raise ConfigError(
            f"{out}: an MP4 (H.264, 4:2:0 colour) needs an even width and height, not {size[0]}x{size[1]}"
        )
    if out.is_dir():
        raise ConfigError(f"{out} is a folder; give a file name ending in .gif or .mp4")
    if out.exists() and not overwrite:
        raise ConfigError(f"{out} exists; pass --force (overwrite=True) to replace it")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise PisteIOError(f"{out}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PisteIOError(f"{out}: the folder {parent} cannot be written")
    return suffix


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # a Pillow without FreeType
        return ImageFont.load_default()


def draw_board(frame: np.ndarray, board: dict[str, Any], agents: Sequence[str]) -> np.ndarray:
    """The frame with the scoring box painted along its top: each fencer's light and score at its
    side, the referee's state and the clock in the middle."""
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    band = max(18, h // 9)
    # Only the band is drawn by Pillow and copied back: the scene below it is left as rendered.
    img = Image.new("RGB", (w, band + 1), (15, 15, 20))
    d = ImageDraw.Draw(img)
    font = _font(max(8, min(band * 5 // 11, w // 36)))
    pad = max(2, band // 8)
    lamp = band - 2 * pad
    inner = [0.0, float(w)]  # the room left between the two fencers' blocks
    for side in (0, 1):
        on_touch, on_foul = board["touch"][side], board["foul"][side]
        x0 = pad if side == 0 else w - pad - 2 * lamp - pad
        d.rectangle((x0, pad, x0 + lamp, pad + lamp), fill=TOUCH_RGB[side] if on_touch else OFF_RGB)
        d.rectangle((x0 + lamp + pad, pad, x0 + 2 * lamp + pad, pad + lamp), fill=FOUL_RGB if on_foul else OFF_RGB)
        label = f"{agents[side]} {board['score'][side]}"
        tw = d.textlength(label, font=font)
        tx = x0 + 2 * lamp + 3 * pad if side == 0 else x0 - 2 * pad - tw
        d.text((tx, band / 2), label, fill=(240, 240, 240), font=font, anchor="lm")
        inner[side] = tx + tw + 2 * pad if side == 0 else tx - 2 * pad
    # The middle says as much as fits: state, clock, step, end.
    parts = [board["state"], f"{board['seconds']:.2f} s", f"step {board['step']}"] + (
        ["end"] if board.get("done") else []
    )
    while parts:
        middle = "  ".join(parts)
        if d.textlength(middle, font=font) <= inner[1] - inner[0] or len(parts) == 1:
            break
        parts.pop()
    d.text(((inner[0] + inner[1]) / 2, band / 2), middle, fill=(240, 240, 240), font=font, anchor="mm")
    out = np.array(frame[..., :3], copy=True)
    out[: band + 1] = np.asarray(img)[: min(band + 1, h)]
    return out


def frames(
    playback: Playback, camera: str = "side", size: Sequence[int] = DEFAULT_SIZE, max_frames: int | None = None
) -> Iterator[np.ndarray]:
    """The video's frames, (height, width, 3) uint8, overlay included."""
    check_size(size)
    r = MatchRenderer(playback.model_xml, "rgb_array", size[0], size[1], camera)
    try:
        n = playback.frames if max_frames is None else min(max_frames, playback.frames)
        for k in range(n):
            frame = r.render(playback.qpos[k])
            assert frame is not None  # rgb_array mode always draws one
            yield draw_board(frame, playback.boards[k], playback.agents)
    finally:
        r.close()


def _open_writer(out: Path, tmp: Path, suffix: str, fps: int):
    from piste.extras import require

    require("video", "imageio.v2")  # MissingExtra, naming the extra, rather than an ImportError
    try:
        return _writer(tmp, suffix, fps)
    except Exception as e:  # imageio and ffmpeg fail with several types
        raise PisteIOError(f"{out}: cannot start writing the video: {e}") from e


def _die_with_parent() -> None:
    """In the ffmpeg child, before exec: its own process group (as imageio_ffmpeg does, so a Ctrl-C
    reaches piste first) and SIGKILL when piste dies, even by SIGKILL (Linux's PR_SET_PDEATHSIG):
    otherwise ffmpeg would go on writing the temporary file after piste is gone."""
    os.setpgrp()
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass  # not Linux: the child ends when its stdin closes


def _child_kwargs(prevent_sigint: bool = False) -> dict[str, Any]:
    kw = _IMAGEIO_POPEN_KWARGS(prevent_sigint=prevent_sigint)
    if sys.platform.startswith("linux"):
        kw["preexec_fn"] = _die_with_parent
    return kw


_IMAGEIO_POPEN_KWARGS: Any = None


def _writer(tmp: Path, suffix: str, fps: int):
    global _IMAGEIO_POPEN_KWARGS
    import imageio.v2 as iio
    import imageio_ffmpeg._io as ffmpeg_io

    if _IMAGEIO_POPEN_KWARGS is None:
        # imageio_ffmpeg starts ffmpeg with these keyword arguments; piste adds the parent-death signal.
        _IMAGEIO_POPEN_KWARGS = ffmpeg_io._popen_kwargs
        ffmpeg_io._popen_kwargs = _child_kwargs

    if suffix == ".gif":
        # GIF delays are whole hundredths of a second; loop forever.
        return iio.get_writer(tmp, format="GIF", mode="I", duration=round(1000 / fps), loop=0)
    return iio.get_writer(
        tmp,
        format="FFMPEG",
        fps=fps,
        codec="libx264",
        pixelformat="yuv420p",
        macro_block_size=1,
        ffmpeg_log_level="error",
        output_params=["-movflags", "+faststart"],
    )


def check_fps(fps: int) -> None:
    if not (isinstance(fps, int) and 1 <= fps <= 50):
        raise ConfigError(
            f"fps {fps!r}: at least 1 and at most 50 frames per second (GIF delays are hundredths of a second)"
        )


def write_video(
    images: Iterator[np.ndarray], out: Path, fps: int, *, overwrite: bool = False, size: Sequence[int] = DEFAULT_SIZE
) -> int:
    """Writes the frames to `out` (.gif or .mp4) atomically; returns the number of frames."""
    check_fps(fps)
    suffix = check_output(out, size, overwrite)
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}{suffix}")
    restore = _terminate_as_exit()
    try:
        # Made first, by piste, so a folder that cannot take a file fails here, before any frame.
        try:
            tmp.open("xb").close()
        except OSError as e:
            raise PisteIOError(f"{out}: cannot write there: {e.strerror or e}") from None
        w = _open_writer(out, tmp, suffix, fps)
        n = 0
        try:
            for image in images:
                try:
                    w.append_data(image)
                except Exception as e:  # imageio and ffmpeg fail with several types
                    raise PisteIOError(f"{out}: writing frame {n} failed: {e}") from e
                n += 1
        except BaseException:
            try:
                w.close()
            except Exception:  # noqa: BLE001 (the first failure is the one to report)
                pass
            raise
        try:
            w.close()
        except Exception as e:
            raise PisteIOError(f"{out}: finishing the video failed: {e}") from e
        os.replace(tmp, out)
    except PisteError:
        raise
    except OSError as e:
        raise PisteIOError(f"{out}: cannot write: {e.strerror or e}") from e
    finally:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        restore()
    return n


def _terminate_as_exit() -> Callable[[], None]:
    """While a video is written, SIGTERM unwinds like an exit (so the temporary file is removed and
    the ffmpeg child closed); returns what puts the previous handler back. Only the main thread can
    set handlers; elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def on_term(signum: int, _frame: Any) -> None:
        raise SystemExit(128 + signum)

    try:
        previous = signal.signal(signal.SIGTERM, on_term)
    except (ValueError, OSError):
        return lambda: None
    if previous not in (signal.SIG_DFL, None):
        signal.signal(signal.SIGTERM, previous)  # someone else's handler: leave it in charge
        return lambda: None

    def restore() -> None:
        signal.signal(signal.SIGTERM, previous)

    return restore


def render_replay(
    replay: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    camera: str = "side",
    size: Sequence[int] = DEFAULT_SIZE,
    fps: int = DEFAULT_FPS,
    rules: str | os.PathLike[str] | None = None,
    overwrite: bool = False,
    max_steps: int | None = None,
) -> dict[str, Any]:
    """Re-simulates `replay` and writes its video to `out` (.gif or .mp4).

    `max_steps` cuts the video after that many steps (a short clip). Returns what was written: the
    path, frames, size, fps, camera and the replay's steps. Everything is checked before a file is
    made: the camera, the size, the output's folder and format, and the replay's re-simulation.
    """
    out = Path(out)
    check_camera(camera)
    check_fps(fps)
    check_size(size)
    check_output(out, size, overwrite)
    if max_steps is not None and max_steps < 0:
        raise ConfigError(f"max_steps must be >= 0, not {max_steps}")
    pb = load_playback(replay, rules, None if max_steps is None else max_steps + 1)
    n = write_video(frames(pb, camera, size), out, fps, overwrite=overwrite, size=size)
    return {"path": str(out), "frames": n, "size": list(size), "fps": fps, "camera": camera, "steps": pb.steps}
