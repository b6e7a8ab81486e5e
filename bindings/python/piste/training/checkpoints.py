"""A run's checkpoints: SB3 `.zip` files written deterministically and atomically (`piste.files`), the
state a resumed run needs beside each, and the versions a checkpoint records. The manifest that lists
them is `piste.run_folder.Manifest`.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path
from typing import Any

from piste.files import deterministic_zip, sha256_bytes, vouched_bytes, write_atomically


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
    model.save(buf)
    data = deterministic_zip(buf.getvalue())
    write_atomically(path, data)
    return sha256_bytes(data)


def save_state(state: dict[str, Any], path: Path) -> str:
    """Pickles the resume state (RNG states, the runner's position, metrics window) atomically."""
    buf = io.BytesIO()
    p = pickle.Pickler(buf, protocol=4)
    # No memo: an object referenced twice is written twice, so the bytes depend on the values only,
    # not on which of them happen to be the same object (which differs after a resume).
    p.fast = True
    p.dump(state)
    data = buf.getvalue()
    write_atomically(path, data)
    return sha256_bytes(data)


def load_state(path: Path, sha256: str | None) -> dict[str, Any]:
    """The resume state; unpickled only from bytes whose sha256 is the one the manifest recorded."""
    return pickle.loads(vouched_bytes(path, sha256, "state file"))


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
