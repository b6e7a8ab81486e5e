"""Videos of replays (`piste replay render`, `piste.media.video`): frame counts and sizes, frames that change
where the fencers move and nowhere else, the scoring box's lights, in-process and shared-memory
replays rendering identically, and bad input refused with nothing left behind."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import uuid
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

import piste
from conftest import run_piste
from piste.errors import ConfigError, PisteError, PisteIOError, ReplayError
from piste.media import video

ROOT = Path(__file__).resolve().parent.parent
FOIL = str(ROOT / "rules" / "sports" / "foil.rules")
# Decided by the time limit at step 50, then foil's extra steps: exactly 60 steps when nothing else happens.
SIXTY = {"time_limit": 50, "extra_steps": 10}
SIZE = (160, 120)

pytestmark = pytest.mark.timeout(300)


def _actions(t: int) -> np.ndarray:
    """Left's arm sweeps to and fro, its slides still, so the match reaches its time limit."""
    a = np.zeros((1, 10), np.float32)
    a[0, 2:] = 0.8 * np.sin(0.15 * t + np.arange(8))
    return a


def _record(path: Path, opponent: str, *, moving: bool = True, seed: int = 4) -> None:
    env = piste.make_vec_env(1, 1, rules=FOIL, opponent=opponent, seed=seed, params=SIXTY)
    env.record_next_episode(0, path)
    env.reset()
    for t in range(1000):
        _, _, done, _ = env.step(_actions(t) if moving else np.zeros((1, 10), np.float32))
        if done[0]:
            break
    env.close()
    assert path.is_file()


@pytest.fixture(scope="module")
def replays(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("replays")
    out = {"moving": d / "moving.replay", "still": d / "still.replay"}
    _record(out["moving"], "random")
    _record(out["still"], "stationary", moving=False)
    return out


def _band(h: int) -> int:
    return max(18, h // 9)


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_a_60_step_replay_renders_to_a_gif_and_an_mp4(replays, tmp_path):
    pb = video.load_playback(replays["moving"])
    assert pb.frames == 61, "60 steps and the start pose"
    assert [b["step"] for b in pb.boards] == list(range(61))
    for name in ("m.gif", "m.mp4"):
        r = video.render_replay(replays["moving"], tmp_path / name, size=SIZE)
        assert (r["frames"], r["steps"]) == (61, 60)
        frames = iio.imread(tmp_path / name, index=None)
        assert frames.shape[:3] == (61, 120, 160), name
        below = frames[:, _band(120) :, :, :3].astype(int)
        # The fencers move: the scene below the scoring box changes across the match.
        assert np.abs(below[0] - below[30]).mean() > 0.5, name
        assert np.abs(below[30] - below[60]).mean() > 0.5, name
    r = video.render_replay(replays["moving"], tmp_path / "short.gif", size=SIZE, max_steps=10)
    assert (r["frames"], r["steps"]) == (11, 60)
    assert iio.imread(tmp_path / "short.gif", index=None).shape[0] == 11
    assert _listing(tmp_path) == ["m.gif", "m.mp4", "short.gif"], "no temporary files left"
    proc = run_piste(
        "replay",
        "render",
        str(replays["moving"]),
        "--out",
        str(tmp_path / "cli.gif"),
        "--size",
        "160x120",
        "--camera",
        "top",
        "--fps",
        "10",
    )
    assert proc.returncode == 0, proc.stderr
    assert "61 frames of 160x120 at 10 fps, camera top" in proc.stdout
    assert iio.imread(tmp_path / "cli.gif", index=None).shape[0] == 61


def test_frames_change_where_the_fencers_move_and_nowhere_else(replays):
    moving = np.stack(list(video.frames(video.load_playback(replays["moving"]), "side", SIZE)))
    still = np.stack(list(video.frames(video.load_playback(replays["still"]), "side", SIZE)))
    b = _band(SIZE[1])
    # Nobody moves: the scene is the same picture from the first frame to the last; only the clock changes.
    assert np.array_equal(still[0, b:], still[-1, b:])
    assert not np.array_equal(still[0, :b], still[-1, :b])
    changed = np.any(moving[0, b:] != moving[-1, b:], axis=-1)
    assert changed.sum() > 50
    # What changed is where the fencers are: the outer columns (floor and sky beyond them) stay.
    assert not changed[:, :8].any() and not changed[:, -8:].any()
    for camera in ("top", "follow"):
        f = np.stack(list(video.frames(video.load_playback(replays["moving"]), camera, SIZE, max_frames=31)))
        assert f.shape == (31, 120, 160, 3) and np.any(f[0, b:] != f[30, b:]), camera


def _lamp(frame: np.ndarray, side: int, foul: bool) -> np.ndarray:
    """The colour at the centre of a lamp of the scoring box (layout of `video.draw_board`)."""
    h, w = frame.shape[:2]
    band = _band(h)
    pad = max(2, band // 8)
    lamp = band - 2 * pad
    x0 = pad if side == 0 else w - pad - 2 * lamp - pad
    x = x0 + lamp // 2 + (lamp + pad if foul else 0)
    return frame[pad + lamp // 2, x]


def test_the_scoring_box_lights_the_touch_and_names_the_state(tmp_path):
    proc = run_piste(
        "simulate", "--left", "lunge", "--right", "stationary", "--episodes", "1", "--record", str(tmp_path)
    )
    assert proc.returncode == 0, proc.stderr
    pb = video.load_playback(tmp_path / "match_000000.replay")
    last = pb.boards[-1]
    assert (last["state"], last["touch"], last["foul"], last["score"], last["done"]) == (
        "hit(left)",
        [True, False],
        [False, False],
        [1, 0],
        True,
    )
    assert pb.boards[0]["touch"] == [False, False] and pb.boards[0]["state"] == "idle"
    frames = list(video.frames(pb, "side", (320, 240)))
    assert tuple(_lamp(frames[0], 0, False)) == video.OFF_RGB
    assert tuple(_lamp(frames[-1], 0, False)) == video.TOUCH_RGB[0]
    assert tuple(_lamp(frames[-1], 1, False)) == video.OFF_RGB
    assert tuple(_lamp(frames[-1], 1, True)) == video.OFF_RGB


def test_in_process_and_shared_memory_replays_render_identically(tmp_path):
    local = tmp_path / "local.replay"
    _record(local, "random", seed=9)
    name = f"video-{uuid.uuid4().hex[:8]}"
    rec = tmp_path / "shm"
    sets = [x for k, v in SIXTY.items() for x in ("--set", f"{k}={v}")]
    engine = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "piste.cli",
            "serve",
            "--rules",
            FOIL,
            "--name",
            name,
            "--right",
            "random",
            "--attach-timeout",
            "30",
            "--record",
            str(rec),
            "--record-count",
            "1",
            *sets,
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        env = piste.connect(name, timeout=20)
        env.seed(9)
        env.reset()
        for t in range(1000):
            _, _, done, _ = env.step(_actions(t))
            if done[0]:
                break
        env.close()
    finally:
        engine.terminate()
        engine.wait(10)
    remote = rec / "env000_000.replay"
    assert remote.is_file(), _listing(rec)
    a, b = video.load_playback(local), video.load_playback(remote)
    assert a.frames == b.frames == 61
    fa = np.stack(list(video.frames(a, "side", SIZE)))
    fb = np.stack(list(video.frames(b, "side", SIZE)))
    assert np.array_equal(fa, fb)
    video.render_replay(local, tmp_path / "a.mp4", size=SIZE)
    video.render_replay(remote, tmp_path / "b.mp4", size=SIZE)
    assert np.array_equal(iio.imread(tmp_path / "a.mp4", index=None), iio.imread(tmp_path / "b.mp4", index=None))


def _fnv1a(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for byte in data:
        h = ((h ^ byte) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def _tampered(src: Path, dst: Path) -> None:
    """The replay with one control changed and its checksum made right again: it reads, but does not
    re-simulate to its stored hashes."""
    data = bytearray(src.read_bytes())
    header_len = struct.unpack_from("<I", data, 12)[0]
    first = 16 + header_len + 4 + 8 * 12  # step 12, left's first control
    struct.pack_into("<d", data, first, struct.unpack_from("<d", data, first)[0] + 0.5)
    body = bytes(data[:-8])
    dst.write_bytes(body + struct.pack("<Q", _fnv1a(body)))


def test_bad_input_gets_a_clear_error_and_leaves_no_file(replays, tmp_path):
    good = replays["moving"]
    out = tmp_path / "out"
    out.mkdir()
    truncated = tmp_path / "truncated.replay"
    truncated.write_bytes(good.read_bytes()[:300])
    foreign = tmp_path / "foreign.replay"
    foreign.write_bytes(b"GIF89a" + os.urandom(200))
    damaged = tmp_path / "damaged.replay"
    data = bytearray(good.read_bytes())
    data[len(data) // 2] ^= 0xFF
    damaged.write_bytes(bytes(data))
    tampered = tmp_path / "tampered.replay"
    _tampered(good, tampered)
    other_rules = tmp_path / "epee_as_foil.rules"
    other_rules.write_text(Path(FOIL).read_text() + "\n# changed\n")
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    cases = [
        (tmp_path / "missing.replay", out / "v.gif", {}, ReplayError, "no such replay file"),
        (truncated, out / "v.gif", {}, ReplayError, "truncated"),
        (foreign, out / "v.mp4", {}, ReplayError, "not a piste replay"),
        (damaged, out / "v.gif", {}, ReplayError, "checksum mismatch"),
        (tampered, out / "v.mp4", {}, ReplayError, "does not re-simulate identically: at step"),
        # A short clip still re-simulates and checks the whole replay.
        (tampered, out / "v.gif", {"max_steps": 5}, ReplayError, "does not re-simulate identically"),
        (good, out / "v.gif", {"rules": other_rules}, ReplayError, "recorded with rules of hash"),
        (good, out / "v.gif", {"camera": "behind"}, ConfigError, "unknown camera 'behind'"),
        (good, out / "v.avi", {}, ConfigError, "use .gif or .mp4"),
        (good, out / "v.mp4", {"size": (161, 120)}, ConfigError, "even width and height"),
        (good, out / "v.gif", {"size": (8, 8)}, ConfigError, "from 16 to"),
        (good, blocker / "v.gif", {}, PisteIOError, "does not exist"),
        (good, tmp_path / "no" / "such" / "v.gif", {}, PisteIOError, "does not exist"),
        # sysfs takes no new files, even from root.
        (good, Path("/sys/piste-video.gif"), {}, PisteIOError, "cannot write there"),
    ]
    for replay, target, kw, error, words in cases:
        kw = {"size": SIZE, **kw}
        with pytest.raises(error, match=words) as e:
            video.render_replay(replay, target, **kw)
        assert isinstance(e.value, PisteError)
        assert not target.exists(), (replay, target)
        assert _listing(out) == [], (replay, kw)


@pytest.mark.parametrize("name", ["v.gif", "v.mp4"])
def test_a_render_that_fails_midway_leaves_no_file(tmp_path, name):
    def broken():
        for k in range(3):
            yield np.full((120, 160, 3), 40 * k, np.uint8)
        raise ConfigError("the renderer went away")

    with pytest.raises(ConfigError, match="went away"):
        video.write_video(broken(), tmp_path / name, 20, size=SIZE)
    assert _listing(tmp_path) == []
    with pytest.raises(PisteIOError, match="writing frame 1 failed"):
        video.write_video(iter([np.zeros((120, 160, 3), np.uint8), "not a frame"]), tmp_path / name, 20, size=SIZE)
    assert _listing(tmp_path) == []


def test_an_existing_video_is_kept_unless_forced(replays, tmp_path):
    target = tmp_path / "v.gif"
    target.write_bytes(b"the user's file")
    proc = run_piste("replay", "render", str(replays["moving"]), "--out", str(target), "--size", "160x120")
    assert proc.returncode == 2 and "exists; pass --force" in proc.stderr and "Traceback" not in proc.stderr
    assert target.read_bytes() == b"the user's file"
    proc = run_piste("replay", "render", str(replays["moving"]), "--out", str(target), "--size", "160x120", "--force")
    assert proc.returncode == 0, proc.stderr
    assert iio.imread(target, index=None).shape[0] == 61


@pytest.mark.parametrize(
    "args, words",
    [
        (["--camera", "behind"], "invalid choice: 'behind'"),
        (["--size", "640by480"], "expected WIDTHxHEIGHT"),
        (["--size", "0x480"], "from 16 to"),
        (["--fps", "0"], "expected a number >= 1"),
        (["--fps", "500"], "at most 50"),
    ],
)
def test_bad_command_line_values_are_refused(replays, tmp_path, args, words):
    proc = run_piste("replay", "render", str(replays["moving"]), "--out", str(tmp_path / "v.gif"), *args)
    assert proc.returncode == 2 and words in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "v.gif").exists()


def test_watch_without_a_display_says_so_and_points_to_replay_render():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run(
        [sys.executable, "-m", "piste.cli", "watch", "lunge", "stationary"],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
        cwd=ROOT,
    )
    assert proc.returncode == 2
    assert "no display" in proc.stderr and "piste replay render" in proc.stderr and "Traceback" not in proc.stderr


def _free_display() -> int:
    for n in range(90, 200):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            return n
    raise AssertionError("no free X display number")


def watch_on_a_display(args: list[str], model: str, timeout: float) -> tuple[bool, str]:
    """Runs `piste watch ARGS` on a fresh Xvfb display and waits for it to end: whether a MuJoCo viewer
    window of `model` (the MJCF's model name) appeared, and what the command printed. Fails the test if
    the command fails."""
    import shutil
    import time

    if not (shutil.which("Xvfb") and shutil.which("xwininfo")):
        pytest.fail("Xvfb and xwininfo are missing: `make setup` installs them (xvfb, x11-utils)")
    n = _free_display()
    xvfb = subprocess.Popen(
        ["Xvfb", f":{n}", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "WAYLAND_DISPLAY")}
    env["DISPLAY"] = f":{n}"
    watch = None
    try:
        deadline = time.monotonic() + 20
        while not Path(f"/tmp/.X11-unix/X{n}").exists():
            assert time.monotonic() < deadline and xvfb.poll() is None, "Xvfb did not start"
            time.sleep(0.1)
        watch = subprocess.Popen(
            [sys.executable, "-m", "piste.cli", "watch", *args],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        seen = False
        while watch.poll() is None and not seen:
            tree = subprocess.run(["xwininfo", "-root", "-tree"], capture_output=True, text=True, env=env).stdout
            seen = f"MuJoCo : {model}" in tree
            time.sleep(0.2)
        out, err = watch.communicate(timeout=timeout)
        assert watch.returncode == 0, err
        return seen, out
    finally:
        for p in (watch, xvfb):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()


def test_watch_opens_the_viewer_window_on_a_display():
    # One deterministic lunge episode (68 steps), in real time: about 3.4 s with the window open.
    seen, out = watch_on_a_display(
        ["lunge", "stationary", "--episodes", "1", "--random-init", "0"], "piste-foil", timeout=60
    )
    assert seen, "no MuJoCo viewer window appeared"
    assert "episode 1: hit(left) (touch), won by left, score 1-0, 68 steps" in out, out


def test_a_replay_whose_rule_file_moved_falls_back_to_the_shipped_sport_by_hash(tmp_path):
    import shutil

    moved = tmp_path / "elsewhere"
    moved.mkdir()
    shutil.copy(FOIL, moved / "foil.rules")
    changed = tmp_path / "changed"
    changed.mkdir()
    (changed / "foil.rules").write_text(
        Path(FOIL).read_text().replace("param counter_window = 30", "param counter_window = 31")
    )
    for folder in (moved, changed):
        run_piste(
            "simulate",
            "--rules",
            str(folder / "foil.rules"),
            "--left",
            "lunge",
            "--right",
            "stationary",
            "--episodes",
            "1",
            "--record",
            str(folder / "r"),
            check=True,
        )
        (folder / "foil.rules").unlink()
    # The same text as the shipped foil: its hash matches, so the shipped file re-simulates it.
    ok = moved / "r" / "match_000000.replay"
    assert run_piste("replay", "verify", str(ok)).stdout.startswith("identical")
    assert video.render_replay(ok, tmp_path / "ok.gif", size=SIZE, max_steps=5)["frames"] == 6
    # Other rules under the same name: the fallback is refused by the hash, and nothing is written.
    bad = changed / "r" / "match_000000.replay"
    with pytest.raises(ReplayError, match="recorded with rules of hash"):
        video.render_replay(bad, tmp_path / "bad.gif", size=SIZE)
    assert not (tmp_path / "bad.gif").exists()
    proc = run_piste("replay", "verify", str(bad))
    assert proc.returncode == 2 and "recorded with rules of hash" in proc.stderr
