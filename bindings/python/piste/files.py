"""Files piste writes and reads back: atomic writes, the one file digest, reads of bytes a manifest vouches
for, SB3 zips made deterministic, bounded reads of zip members, and the append-only CSV tables of a run.

Atomicity: a file is written to a temporary file in its own folder, flushed, fsynced, then renamed over its
name (`write_atomically`), so a kill -9 at any point leaves either the old file or the new one; what such a
kill leaves behind is a `.NAME.*.tmp` file, which `remove_leftovers` clears.

Determinism: SB3's `save` stamps every zip entry with the wall-clock time and the `data` member with
`start_time`. `deterministic_zip` re-packs SB3's zip with fixed entry times (1980-01-01), fixed permissions
and compression, `start_time` set to 0 and the memory addresses in the readable descriptions set to 0x0, so
the same weights and state give the same bytes; the result is still a zip that `PPO.load` (etc.) reads. The
`.pth` members torch writes are already deterministic.
"""

from __future__ import annotations

import csv
import glob
import hashlib
import io
import json
import os
import re
import tempfile
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from piste.errors import CheckpointError, PisteIOError

#: The time of every entry of a zip piste writes (the earliest a zip can hold).
ZIP_TIME = (1980, 1, 1, 0, 0, 0)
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


def remove_leftovers(folder: Path) -> list[str]:
    """Removes the temporary files an atomic write killed mid-way leaves (`.NAME.*.tmp`); a resume
    starts by clearing them. Returns what it removed."""
    removed = []
    for p in glob.glob(str(Path(folder) / ".*.tmp")):
        try:
            os.unlink(p)
            removed.append(p)
        except OSError:
            pass
    return removed


def sha256_bytes(b: bytes) -> str:
    """The sha256 of `b` in hex (what `sha256_file` gives for a file holding `b`)."""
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


def vouched_bytes(path: Path, sha256: str | None, what: str) -> bytes:
    """The bytes of `path` when their sha256 is the one recorded for it; else PisteIOError. Loaders
    that unpickle (SB3's, the state file's) read only these bytes, never the path again."""
    if not sha256:
        raise PisteIOError(
            f"{path}: no sha256 is recorded for this {what}; piste loads it only when its run's manifest vouches for it"
        )
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise PisteIOError(f"{path}: {e.strerror or e}") from None
    if sha256_bytes(data) != sha256:
        raise PisteIOError(
            f"{path}: this {what} is not the file the run's manifest recorded (its sha256 differs); "
            "piste will not load it"
        )
    return data


def vouched_stream(path: Path, sha256: str | None, what: str) -> io.BytesIO:
    """`vouched_bytes` as a file object, for loaders that take one."""
    return io.BytesIO(vouched_bytes(path, sha256, what))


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
            zi = zipfile.ZipInfo(info.filename, date_time=ZIP_TIME)
            zi.compress_type = zipfile.ZIP_DEFLATED
            zi.external_attr = 0o644 << 16
            zi.create_system = 3
            dst.writestr(zi, body, compress_type=zipfile.ZIP_DEFLATED, compresslevel=6)
    return out.getvalue()


def read_member(z: zipfile.ZipFile, name: str, cap: int, where: str) -> bytes:
    """The unpacked bytes of the zip member `name`, at most `cap` of them: refused when its header says
    more (before anything is unpacked), and when it unpacks to more all the same (a header can lie), so a
    small zip that inflates to gigabytes costs `cap` bytes of memory at most.

    Raises:
        KeyError: no member `name` (the caller says what that means).
        CheckpointError: larger than `cap`, or it cannot be unpacked (CRC, truncation, an unknown method).
    """
    info = z.getinfo(name)
    if info.file_size > cap:
        raise CheckpointError(f"{where}: `{name}` is {info.file_size} bytes unpacked; at most {cap} are read")
    try:
        with z.open(info) as f:
            body = f.read(cap + 1)
    except (zipfile.BadZipFile, OSError, EOFError, NotImplementedError, RuntimeError, ValueError) as e:
        raise CheckpointError(f"{where}: `{name}` cannot be unpacked: {e}") from None
    if len(body) > cap:
        raise CheckpointError(f"{where}: `{name}` unpacks to more than {cap} bytes")
    return body


def append_rows(path: str | os.PathLike[str], rows: Iterable[Mapping[str, Any]], columns: tuple[str, ...]) -> None:
    """Appends rows to a CSV file (writing the header first if the file is new), flushed and synced."""
    new = not os.path.exists(path) or os.path.getsize(path) == 0
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    if new:
        w.writeheader()
    for r in rows:
        w.writerow(r)
    with open(path, "a", encoding="utf-8") as f:
        f.write(buf.getvalue())
        f.flush()
        os.fsync(f.fileno())


def read_rows(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """The rows of a CSV file with a header, as dicts of strings."""
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))
