"""A run's checkpoints: SB3 `.zip` files written deterministically and atomically (`piste.files`), the
state a resumed run needs beside each (JSON, and .npy arrays for a replay buffer: data only, so a
resume runs no code from the folder; docs/checkpoints.md), and the versions a checkpoint records. The manifest that lists
them is `piste.run_folder.Manifest`.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from piste.errors import CheckpointError
from piste.files import ZIP_TIME, deterministic_zip, sha256_bytes, vouched_bytes, write_atomically


def save_model(model: Any, path: Path) -> str:
    """Saves an SB3 model to `path` deterministically and atomically; returns the file's sha256."""
    # The last observations SB3 keeps are views of the engine's buffers (read-only ones through shared
    # memory), and numpy pickles a view by another route than an array it owns: save owned copies, so
    # the bytes depend on the values only, whichever backend produced them.
    import numpy as np

    for attr in ("_last_obs", "_last_original_obs", "_last_episode_starts"):
        value = getattr(model, attr, None)
        if isinstance(value, np.ndarray):
            setattr(model, attr, np.array(value, copy=True))
    buf = io.BytesIO()
    with _plain_rate(model):
        model.save(buf)
    data = deterministic_zip(buf.getvalue())
    write_atomically(path, data)
    return sha256_bytes(data)


#: The resume state file beside each checkpoint (JSON), and an off-policy learner's replay buffer (.npy
#: arrays in a zip, read with allow_pickle=False).
STATE_SUFFIX = ".state.json"
REPLAY_SUFFIX = ".replay.npz"
STATE_FORMAT, STATE_VERSION = "piste-resume-state", 1
# What a replay buffer file holds: SB3's arrays (next_observations is absent with optimize_memory_usage)
# and its two counters.
_REPLAY_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


@contextmanager
def _plain_rate(model: Any) -> Iterator[None]:
    """While an SB3 model is saved, its learning rate is the rate of the moment as SB3's own constant
    schedule, so the checkpoint pickles no piste class (SB3's `PPO.load` needs no piste, and no module
    path of piste's is fixed by old checkpoints). DAC writes its schedule as JSON itself."""
    rate, schedule = getattr(model, "learning_rate", None), getattr(model, "lr_schedule", None)
    if type(model).__module__.startswith("piste.") or not callable(rate) or schedule is None:
        yield
        return
    # SB3's class, not its deprecated get_schedule_fn, which warns at every checkpoint.
    from stable_baselines3.common.utils import FloatSchedule

    now = float(schedule(model._current_progress_remaining))
    model.learning_rate, model.lr_schedule = now, FloatSchedule(now)
    try:
        yield
    finally:
        model.learning_rate, model.lr_schedule = rate, schedule


def save_state(state: dict[str, Any], path: Path) -> str:
    """Writes the resume state (JSON: numbers, strings, lists; `RunState.to_file`) atomically; returns
    its sha256."""
    doc = {"format": STATE_FORMAT, "version": STATE_VERSION, "state": state}
    data = (json.dumps(doc, separators=(",", ":")) + "\n").encode()
    write_atomically(path, data)
    return sha256_bytes(data)


def load_state(path: Path, sha256: str | None) -> dict[str, Any]:
    """The resume state, from bytes whose sha256 is the one the manifest recorded; JSON only (a file
    that is not the JSON piste writes is refused, never decoded otherwise)."""
    body = vouched_bytes(path, sha256, "state file")
    try:
        doc = json.loads(body)
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise CheckpointError(f"{path}: not a resume state piste writes (not JSON: {str(e)[:80]})") from None
    if not isinstance(doc, dict) or doc.get("format") != STATE_FORMAT or not isinstance(doc.get("state"), dict):
        raise CheckpointError(f"{path}: not a resume state piste writes (no `{STATE_FORMAT}` format)")
    if doc.get("version") != STATE_VERSION:
        raise CheckpointError(f"{path}: resume state version {doc.get('version')!r}; this piste reads {STATE_VERSION}")
    return doc["state"]


def replay_bytes(buffer: Any) -> bytes:
    """An SB3 replay buffer as a deterministic zip of .npy arrays (no pickle, no clock)."""
    import numpy as np

    arrays = {k: getattr(buffer, k) for k in _REPLAY_ARRAYS if getattr(buffer, k, None) is not None}
    arrays["pos"] = np.array(buffer.pos, np.int64)
    arrays["full"] = np.array(bool(buffer.full))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_STORED, allowZip64=True) as z:
        for name, a in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asarray(a, order="C"), allow_pickle=False)
            z.writestr(zipfile.ZipInfo(f"{name}.npy", date_time=ZIP_TIME), member.getvalue())
    return out.getvalue()


def load_replay(buffer: Any, body: bytes, path: Path) -> None:
    """Fills SB3's replay buffer `buffer` (made for the run's scenario) from `replay_bytes`' output:
    every array must have the buffer's own shape and dtype; nothing is unpickled."""
    import numpy as np

    try:
        with np.load(io.BytesIO(body), allow_pickle=False) as z:
            got = {k: z[k] for k in z.files}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as e:
        raise CheckpointError(f"{path}: not a replay buffer piste writes ({str(e)[:80]})") from None
    for k in _REPLAY_ARRAYS:
        want = getattr(buffer, k, None)
        if want is None:
            continue
        a = got.get(k)
        if a is None or a.shape != want.shape or a.dtype != want.dtype:
            shape = None if a is None else (a.shape, str(a.dtype))
            raise CheckpointError(
                f"{path}: `{k}` is {shape}; the run's replay buffer is {(want.shape, str(want.dtype))}"
            )
        want[...] = a
    pos, full = got.get("pos"), got.get("full")
    if pos is None or full is None or pos.shape != () or full.shape != () or not 0 <= int(pos) <= buffer.buffer_size:
        raise CheckpointError(f"{path}: the replay buffer's `pos` and `full` are missing or out of range")
    buffer.pos, buffer.full = int(pos), bool(full)


def versions() -> dict[str, str]:
    # Not `import mujoco`: its GL backend (OSMesa's LLVM) loaded before triton's LLVM crashes the
    # process when torch later imports triton; the wheel's version is in its metadata.
    from importlib.metadata import version

    import stable_baselines3
    import torch

    from piste import _native

    return {
        "piste": _native.VERSION,
        "mujoco": version("mujoco"),
        "mujoco_engine": _native.MUJOCO_VERSION,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }


def source_commit() -> str | None:
    """The git commit of the checkout piste runs from (with "-dirty" when it has uncommitted changes to
    tracked files), or None when piste is not run from a git checkout (an installed wheel)."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=30,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return head.stdout.strip() + ("-dirty" if dirty.returncode == 0 and dirty.stdout.strip() else "")
