"""Shared by the interface tests: short episodes and warning capture."""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator

#: Episodes of about 10 steps: the time limit decides at step 10 and nothing waits after it.
SHORT = {"time_limit": 10, "extra_steps": 0}


@contextlib.contextmanager
def only_warnings(*expected: str) -> Iterator[list[str]]:
    """Fails on any warning whose text holds none of `expected`, and on an expected one that never
    came (so the filter is not what makes the check pass). Yields the messages seen."""
    seen: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield seen
    seen.extend(str(w.message) for w in caught)
    unexpected = [m for m in seen if not any(e in m for e in expected)]
    assert not unexpected, f"unexpected warnings: {unexpected}"
    for e in expected:
        assert any(e in m for m in seen), f"expected a warning holding {e!r}; got {seen}"


def headless_env() -> dict[str, str]:
    """This process's environment without a display and with no GL backend chosen."""
    import os

    return {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL")}


@contextlib.contextmanager
def virtual_display() -> Iterator[str]:
    """A fresh Xvfb display (":N") for the block; Xvfb is installed by `make setup`."""
    import shutil
    import subprocess
    import time
    from pathlib import Path

    if not shutil.which("Xvfb"):
        raise AssertionError("Xvfb is missing: `make setup` installs it (xvfb)")
    n = next(
        n
        for n in range(150, 400)
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists()
    )
    xvfb = subprocess.Popen(
        ["Xvfb", f":{n}", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 20
        while not Path(f"/tmp/.X11-unix/X{n}").exists():
            assert time.monotonic() < deadline and xvfb.poll() is None, "Xvfb did not start"
            time.sleep(0.1)
        yield f":{n}"
    finally:
        xvfb.kill()
        xvfb.wait()
