"""The run-folder lock: one process at a time writes a run folder (the folder holding `run.json`).

The lock is an advisory `flock` on `FOLDER/.lock`, so it dies with its process however the process
ends (kill -9 included) and never needs clearing by hand. While held, the file names its holder
(host, pid, when); it is emptied on a clean release, so a finished run folder holds the same bytes
wherever and however it was written. A second process (a second `piste run --resume`, a Ray retry
while the first attempt still lives) is refused with `RunFolderLocked`, naming the holder.

`flock` is per open file, so two locks on one folder inside one process exclude each other too.
On NFS, Linux maps `flock` onto the server's byte-range locks; on file systems without locks the
acquire fails with a message rather than running unprotected.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from pathlib import Path
from typing import Any

from piste.errors import PisteError, PisteIOError

#: The lock file's name inside a run folder (a folder holding only it counts as empty).
LOCK_NAME = ".lock"


class RunFolderLocked(PisteError, BlockingIOError):
    """Another process holds the run folder's lock; `holder` is what it wrote (host, pid, since)."""

    def __init__(self, folder: Path, holder: dict[str, Any]) -> None:
        self.folder, self.holder = folder, holder
        who = (
            f"pid {holder['pid']} on host {holder.get('host', '?')}"
            if "pid" in holder
            else "another process (it has not written its pid yet)"
        )
        since = f" since {holder['since']}" if "since" in holder else ""
        super().__init__(
            f"{folder}: the run folder is in use by {who}{since}; wait for it to end or stop "
            "that process (the lock goes with it), then --resume"
        )


def holder(folder: Path) -> dict[str, Any]:
    """What the lock file of `folder` says (empty when no one wrote it, or it is unreadable)."""
    try:
        text = (Path(folder) / LOCK_NAME).read_text()
        doc = json.loads(text) if text.strip() else {}
        return doc if isinstance(doc, dict) else {}
    except (OSError, ValueError):
        return {}


class RunLock:
    """`with RunLock(folder):` holds the folder's lock; raises `RunFolderLocked` if another has it."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.fd: int | None = None

    def acquire(self) -> RunLock:
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise PisteIOError(f"{self.path}: cannot create the run folder's lock file: {e.strerror or e}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            # The holder writes its pid just after locking; give it a moment to do so.
            h = holder(self.folder)
            for _ in range(20):
                if h:
                    break
                time.sleep(0.05)
                h = holder(self.folder)
            raise RunFolderLocked(self.folder, h) from None
        except OSError as e:
            os.close(fd)
            raise PisteIOError(
                f"{self.path}: cannot lock the run folder ({e.strerror or e}); its file system does not support locks"
            ) from None
        doc = {
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(doc) + "\n").encode(), 0)
        self.fd = fd
        return self

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.ftruncate(self.fd, 0)
        finally:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *_exc: object) -> None:
        self.release()
