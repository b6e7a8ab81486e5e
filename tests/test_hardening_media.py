"""Replays and videos under hostile use: a forged replay's named rule file is never quoted back, a
render killed by SIGTERM leaves no temporary file, a render killed by SIGKILL takes its ffmpeg child
with it, and no binding turns a user's input into a Rust panic."""

from __future__ import annotations

import json
import re
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import piste
from conftest import ROOT, run_piste

FOIL = str(ROOT / "rules" / "sports" / "foil.rules")
pytestmark = pytest.mark.timeout(300)


def _fnv(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


@pytest.fixture(scope="module")
def replay(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "m.replay"
    env = piste.make_vec_env(1, 1, rules=FOIL, opponent="lunge", seed=3, params={"time_limit": 600})
    env.record_next_episode(0, path)
    env.reset()
    for _ in range(5000):
        if env.step(np.zeros((1, 10), np.float32))[2][0]:
            break
    env.close()
    return path


def _forge(replay: Path, out: Path, rules_path: str | None = None, **header_values: object) -> Path:
    """The replay with another `rules_path` (or other header values) and a recomputed (valid) checksum."""
    b = replay.read_bytes()
    (n,) = struct.unpack("<I", b[12:16])
    header = json.loads(b[16 : 16 + n])
    if rules_path is not None:
        header["rules_path"] = rules_path
    header.update(header_values)
    h = json.dumps(header).encode()
    body = b[:12] + struct.pack("<I", len(h)) + h + b[16 + n : -8]
    out.write_bytes(body + struct.pack("<Q", _fnv(body)))
    return out


def test_the_forged_replay_is_a_valid_file(replay: Path, tmp_path: Path) -> None:
    """Negative control: the forgery keeps the checksum valid, so only the rule file can refuse it."""
    same = _forge(replay, tmp_path / "same.replay", json.loads(piste._native.replay_header(str(replay)))["rules_path"])
    assert run_piste("replay", "verify", str(same)).returncode == 0


@pytest.mark.parametrize("target", ["secret.rules", "secret.txt"])
def test_a_forged_replay_never_quotes_the_file_it_names(replay: Path, tmp_path: Path, target: str) -> None:
    secret = tmp_path / target
    secret.write_text("TOP-SECRET-LINE: not a rule file\n")
    forged = _forge(replay, tmp_path / "forged.replay", str(secret))
    for args in (
        ["replay", "verify", str(forged)],
        ["replay", "render", str(forged), "--out", str(tmp_path / "o.gif")],
    ):
        p = run_piste(*args)
        assert p.returncode in (1, 2), p.stderr
        assert "TOP-SECRET" not in p.stdout + p.stderr
        assert "forged.replay" in p.stderr and "--rules" in p.stderr
    assert not (tmp_path / "o.gif").exists()


def test_a_replay_whose_start_noise_is_past_the_limit_is_refused(replay: Path, tmp_path: Path) -> None:
    # 1e308 made the noise's width infinite: a panic in the engine's reset, before the bound.
    forged = _forge(replay, tmp_path / "wide.replay", random_init=1e308)
    for args in (
        ["replay", "verify", str(forged)],
        ["replay", "render", str(forged), "--out", str(tmp_path / "o.gif")],
    ):
        p = run_piste(*args)
        assert p.returncode in (1, 2), p.stderr
        assert "random_init must be a number from 0 to 100" in p.stderr, p.stderr
        assert "panic" not in (p.stdout + p.stderr).lower()


def test_rules_run_fails_on_an_infinite_match_reward(tmp_path: Path) -> None:
    rules = tmp_path / "inf.rules"
    rules.write_text(
        "agents left, right\nmodel foil\nparam big = 1e308\nevent ev = when step >= 3\npriority ev\n"
        "initial state idle { on ev -> done }\n"
        "terminal state done { winner none  cause c  outcome draw  reward both big * big }\n"
    )
    events = tmp_path / "none.json"
    events.write_text("[]")
    for extra in ([], ["--json"]):
        p = run_piste("rules", "run", str(rules), "--events", str(events), *extra)
        assert p.returncode == 2, p.stdout + p.stderr
        assert "the match reward of state `done` is inf for left at step 3" in p.stderr
        assert "null" not in p.stdout and "inf" not in p.stdout


def _render(replay: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "piste.cli", "replay", "render", str(replay), "--out", str(out), "--size", "640x480"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_tmp(folder: Path, proc: subprocess.Popen) -> list[Path]:
    for _ in range(600):
        tmp = [p for p in folder.iterdir() if ".tmp" in p.name]
        if tmp and tmp[0].stat().st_size > 0:
            return tmp
        if proc.poll() is not None:
            assert proc.stderr is not None
            pytest.fail(f"the render ended before it wrote anything: {proc.stderr.read()[-500:]}")
        time.sleep(0.05)
    pytest.fail("no temporary video appeared")


def _ffmpeg_children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                cmd = (d / "cmdline").read_bytes()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid == pid and b"ffmpeg" in cmd:
                out.append(int(d.name))
    return out


def test_a_render_stopped_by_sigterm_leaves_no_temporary_file(replay: Path, tmp_path: Path) -> None:
    out = tmp_path / "v.mp4"
    proc = _render(replay, out)
    _wait_for_tmp(tmp_path, proc)
    proc.send_signal(signal.SIGTERM)
    proc.wait(30)
    assert proc.returncode != 0
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_render_killed_by_sigkill_takes_its_ffmpeg_child_with_it(replay: Path, tmp_path: Path) -> None:
    out = tmp_path / "v.mp4"
    proc = _render(replay, out)
    tmp = _wait_for_tmp(tmp_path, proc)
    children = _ffmpeg_children(proc.pid)
    assert children, "the render runs ffmpeg as its child"
    proc.kill()
    proc.wait(30)
    for _ in range(100):
        alive = [
            c
            for c in children
            if Path(f"/proc/{c}").exists()
            and "Z" not in Path(f"/proc/{c}/stat").read_text().rsplit(")", 1)[1].split()[0]
        ]
        if not alive:
            break
        time.sleep(0.05)
    assert not alive, f"ffmpeg {alive} outlived the render"
    size = tmp[0].stat().st_size
    time.sleep(0.5)
    assert tmp[0].stat().st_size == size  # nothing goes on writing it


# Where an `unwrap`/`expect` in the bindings is an invariant of piste's own making (a buffer it sized,
# a header it serializes), not something a user's input can reach. Any other one fails this test:
# user-reachable failures are errors (PyResult), never panics that reach Python as PanicException.
INVARIANTS = {
    "sized n x act_dim",
    "env index below n_envs",
    "buffer sized at construction",
    "sized",
    "one qpos row per frame",
    "a replay header always serializes",
    "4 bytes",
}


def test_no_binding_can_panic_on_user_input() -> None:
    found = []
    for f in sorted((ROOT / "bindings" / "src").glob("*.rs")):
        for i, line in enumerate(f.read_text().splitlines(), 1):
            if line.strip().startswith("//"):
                continue
            if ".unwrap()" in line or "panic!(" in line or "unreachable!(" in line:
                found.append(f"{f.name}:{i}: {line.strip()}")
            for msg in re.findall(r'\.expect\("([^"]*)"\)', line):
                if msg not in INVARIANTS:
                    found.append(f"{f.name}:{i}: expect({msg!r})")
    assert not found, "user-reachable panics in the bindings:\n" + "\n".join(found)
