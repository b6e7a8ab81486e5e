"""A run's checkpoints: SB3 `.zip` files written deterministically and atomically, the state a resumed
run needs beside each, and the manifest that lists only what was written completely.

Determinism: SB3's `save` stamps every zip entry with the wall-clock time and the `data` member with
`start_time`. `save_model` re-packs SB3's zip with fixed entry times (1980-01-01), fixed permissions
and compression, and `start_time` set to 0 and memory addresses in the readable descriptions set to 0x0, so the same weights and state give the same bytes; the
result is still a zip that `PPO.load` (etc.) reads. The `.pth` members torch writes are already
deterministic.

Atomicity: every file is written to a temporary file in its own folder, flushed, fsynced, then renamed
over its name (`write_atomically`); the manifest is rewritten the same way *after* the files it lists,
so a kill -9 at any point leaves the manifest naming only complete files.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import pickle
import re
import tempfile
import zipfile
from pathlib import Path
from typing import Any

from piste.errors import PisteIOError

MANIFEST = "manifest.json"
MANIFEST_FORMAT = "piste-run-manifest"
MANIFEST_VERSION = 1
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
_ADDRESS = re.compile(rb" at 0x[0-9a-fA-F]+")


def _umask() -> int:
    """The process's umask, read without setting it (setting it, even briefly, would race with
    files other threads create)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return 0o022


def write_atomically(path: Path, data: bytes) -> None:
    """Writes `data` to `path`: a temporary file in the same folder, fsynced, renamed, folder fsynced."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # mkstemp makes the file 0600; the result gets the permissions any new file would get.
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    try:
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def sha256_bytes(b: bytes) -> str:
    return hashlib.sha256(b).hexdigest()


def sha256_file(path: str | os.PathLike[str]) -> str:
    """A file's sha256 in hex, read in blocks (piste's one file digest); PisteIOError (an OSError)
    names the file if it cannot be read."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError as e:
        raise PisteIOError(f"{path}: {e.strerror or e}") from e
    return h.hexdigest()


def deterministic_zip(sb3_zip: bytes) -> bytes:
    """SB3's zip re-packed without wall-clock times (entry times fixed, `data.start_time` = 0)."""
    src = zipfile.ZipFile(io.BytesIO(sb3_zip))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            body = src.read(info.filename)
            if info.filename == "data":
                data = json.loads(body)
                data["start_time"] = 0
                # The readable descriptions beside each pickled object hold memory addresses
                # ("<function f at 0x7f...>"); SB3 loads only the ":serialized:" member.
                body = _ADDRESS.sub(b" at 0x0", json.dumps(data, indent=4).encode())
            zi = zipfile.ZipInfo(info.filename, date_time=_ZIP_TIME)
            zi.compress_type = zipfile.ZIP_DEFLATED
            zi.external_attr = 0o644 << 16
            zi.create_system = 3
            dst.writestr(zi, body, compress_type=zipfile.ZIP_DEFLATED, compresslevel=6)
    return out.getvalue()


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
    from piste.training.resume import vouched_bytes

    return pickle.loads(vouched_bytes(path, sha256, "state file"))


def versions() -> dict[str, str]:
    # Not `import mujoco`: its GL backend (OSMesa's LLVM) loaded before triton's LLVM crashes the
    # process when torch later imports triton; the wheel's version is in its metadata.
    from importlib.metadata import version

    import stable_baselines3
    import torch

    import piste

    return {
        "piste": piste.__version__,
        "mujoco": version("mujoco"),
        "mujoco_engine": piste.MUJOCO_VERSION,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }


class Manifest:
    """`checkpoints/manifest.json`: every complete checkpoint, in order."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / MANIFEST
        self.entries: list[dict[str, Any]] = []
        if self.path.exists():
            try:
                doc = json.loads(self.path.read_text())
            except (OSError, json.JSONDecodeError) as e:
                raise PisteIOError(f"{self.path}: unreadable manifest: {e}") from e
            self.entries = list(doc.get("checkpoints", []))

    def add(self, entry: dict[str, Any]) -> None:
        self.entries.append(entry)
        doc = {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, "checkpoints": self.entries}
        write_atomically(self.path, (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode())

    def last_complete(self) -> dict[str, Any] | None:
        """The newest entry whose files exist with the recorded sha256 (a kill -9 cannot leave a
        half-written file under its name, but a file could still be lost or altered)."""
        for e in reversed(self.entries):
            model = self.folder / e["file"]
            state = self.folder / e["state_file"]
            try:
                if sha256_file(model) == e["sha256"] and sha256_file(state) == e["state_sha256"]:
                    return e
            except OSError:
                continue
        return None

    def find(self, stage: str) -> dict[str, Any] | None:
        """The stage's final checkpoint."""
        for e in self.entries:
            if e["stage"] == stage and e["kind"] == "stage_end":
                return e
        return None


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
