"""The piste actor file: a checkpoint's policy as the engine evaluates it, with no Python per step. The
format is documented in docs/checkpoints.md; its reader is `sim/src/actor/` (`network.rs`: versions 1, 2
and 4; `options.rs`: version 3, options actors). This module is the format's one Python side: its
constants, the bytes of a file, and the header a file is recognised by. What goes into a file comes from
`piste.players.checkpoint_reader` (an SB3 checkpoint) or `piste.dac.export` (a DAC one), put together by
`piste.players.actor.export_actor`.

Layout of a network file (versions 1, 2 and 4): the magic tag, the version and the metadata's length
(u32 each), the metadata (JSON), observation size, action size and op count (u32 each), the ops (a u8
tag, then a dense layer's sizes and float32 weights or an activation's float32 arguments), the output
mode (u8), the action bounds (float32), for version 4 the action distribution, then the SHA-256 of every
byte before it. An options file (version 3) has the same header, then observation size, action size,
option count K (u32 each) and the option choice (u8), then 2 + 2K networks, each a u32 length and a
complete network file, then the SHA-256.
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
from pathlib import Path
from typing import Any

import numpy as np

from piste import _native
from piste.errors import CheckpointError, PisteIOError

MAGIC = b"PISTEACT"
#: The version `export_actor` writes for an SB3 checkpoint: the engine's (`piste_sim::ACTOR_FORMAT_VERSION`).
FORMAT_VERSION: int = _native.ACTOR_FORMAT_VERSION
# Version 2 has version 1's layout; the engine evaluates it in float32, version 1 in float64. Version 4
# is version 2 followed by the policy's action distribution (what a sampled player draws from).
READ_VERSIONS = (1, 2, 4)
#: The layout of the networks inside an options (DAC) file: unchanged, so their bytes do not move.
NETWORK_FORMAT_VERSION = 2
#: Options (DAC) actors, read by sim/src/actor/options.rs.
OPTIONS_FORMAT_VERSION = 3
#: An actor file's name ending (`name.zip` -> `name.piste-actor`): the engine's.
SUFFIX: str = _native.ACTOR_SUFFIX
MAX_METADATA_BYTES = 64 << 10

# Layer tags and output modes, as sim/src/actor/network.rs reads them.
DENSE, TANH, RELU, LEAKY_RELU, ELU, SIGMOID, SILU, CLAMP = range(1, 9)
CLIP, UNSCALE = 1, 2
# How an options actor chooses its option, as sim/src/actor/options.rs reads it.
OPTIONS_DETERMINISTIC, OPTIONS_SAMPLED = 1, 2

#: A network's layers in order: (tag, (weights, bias)) for a dense layer, (tag, arguments) otherwise.
Ops = list[tuple[int, tuple[Any, ...]]]


def default_actor_path(zip_path: str | os.PathLike[str]) -> Path:
    """Where `export_actor` writes by default: beside the checkpoint, `name.zip` -> `name.piste-actor`."""
    p = Path(zip_path)
    return p.with_name(p.stem + SUFFIX) if p.suffix == ".zip" else p.with_name(p.name + SUFFIX)


def read_actor_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The provenance block of an actor file (algorithm, source checkpoint's sha256, versions).

    Reads only the header; the engine checks the whole file (and its checksum) when it loads it.

    Raises:
        CheckpointError: the file is not an actor file of this format version.
        PisteIOError: the file cannot be read.
    """
    p = Path(path)
    try:
        with open(p, "rb") as f:
            head = f.read(16)
            if len(head) < 16 or head[:8] != MAGIC:
                raise CheckpointError(f"{p}: not a piste actor file (it does not start with {MAGIC!r})")
            version, length = struct.unpack("<II", head[8:16])
            if version not in (*READ_VERSIONS, OPTIONS_FORMAT_VERSION):
                raise CheckpointError(
                    f"{p}: actor format version {version}; this piste reads versions 1, 2 and 4 (and 3, options actors)"
                )
            if length > MAX_METADATA_BYTES:
                raise CheckpointError(f"{p}: metadata of {length} bytes; at most {MAX_METADATA_BYTES} are allowed")
            raw = f.read(length)
    except OSError as e:
        raise PisteIOError(f"{p}: {e.strerror or e}") from e
    if len(raw) != length:
        raise CheckpointError(f"{p}: truncated inside its metadata")
    try:
        meta = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CheckpointError(f"{p}: the metadata is not valid JSON: {e}") from None
    if not isinstance(meta, dict):
        raise CheckpointError(f"{p}: the metadata is not a JSON object")
    return meta


def is_actor_file(path: str | os.PathLike[str]) -> bool:
    """Whether `path` is a regular file starting with the actor magic tag."""
    p = Path(path)
    try:
        if not p.is_file():
            return False
        with open(p, "rb") as f:
            return f.read(len(MAGIC)) == MAGIC
    except OSError:
        return False


def format_version(path: str | os.PathLike[str]) -> int | None:
    """The format version in an actor file's header, or None when it has none."""
    try:
        with open(path, "rb") as f:
            head = f.read(12)
    except OSError:
        return None
    return struct.unpack("<I", head[8:12])[0] if len(head) == 12 and head[:8] == MAGIC else None


def _header(version: int, meta: dict[str, Any]) -> list[bytes]:
    meta_bytes = json.dumps(meta, sort_keys=True, separators=(",", ":")).encode("utf-8")
    if len(meta_bytes) > MAX_METADATA_BYTES:
        raise CheckpointError(f"the metadata is {len(meta_bytes)} bytes; at most {MAX_METADATA_BYTES} fit")
    return [MAGIC, struct.pack("<II", version, len(meta_bytes)), meta_bytes]


def _distribution_bytes(distribution: tuple[Any, ...] | None, act_dim: int) -> bytes:
    """Version 4's distribution section (its layout in sim/src/actor/distribution.rs)."""
    if distribution is None:
        return struct.pack("<B", 0)
    if distribution[0] == "gaussian":
        log_std = np.asarray(distribution[1], dtype="<f4")
        if log_std.shape != (act_dim,):
            raise CheckpointError(f"log_std has shape {log_std.shape} for {act_dim} actions")
        return struct.pack("<B", 1) + log_std.tobytes()
    _, latent_ops, (w, b), (lo, hi) = distribution
    if w.shape[0] != act_dim:
        raise CheckpointError(f"the log_std head outputs {w.shape[0]} values for {act_dim} actions")
    return (
        struct.pack("<BIII", 2, latent_ops, w.shape[1], w.shape[0])
        + np.ascontiguousarray(w, dtype="<f4").tobytes()
        + np.ascontiguousarray(b, dtype="<f4").tobytes()
        + struct.pack("<ff", lo, hi)
    )


def network_bytes(
    ops: Ops,
    obs_dim: int,
    low: np.ndarray,
    high: np.ndarray,
    output: int,
    meta: dict[str, Any],
    *,
    version: int = NETWORK_FORMAT_VERSION,
    distribution: tuple[Any, ...] | None = None,
) -> bytes:
    """A network file: `ops` from `obs_dim` inputs to the actions in [`low`, `high`] (`output`: CLIP or
    UNSCALE), with `meta` as its metadata and, from version 4, the action `distribution`."""
    act_dim = low.shape[0]
    parts = [*_header(version, meta), struct.pack("<III", obs_dim, act_dim, len(ops))]
    width = obs_dim
    for tag, args in ops:
        parts.append(struct.pack("<B", tag))
        if tag == DENSE:
            w, b = args
            if w.shape[1] != width:
                raise CheckpointError(f"a Linear layer takes {w.shape[1]} inputs but receives {width}")
            parts.append(struct.pack("<II", w.shape[1], w.shape[0]))
            parts.append(np.ascontiguousarray(w, dtype="<f4").tobytes())  # row-major (out, in)
            parts.append(np.ascontiguousarray(b, dtype="<f4").tobytes())
            width = w.shape[0]
        else:
            parts.append(np.asarray(args, dtype="<f4").tobytes())
    if width != act_dim:
        raise CheckpointError(f"the actor outputs {width} values but the action space has {act_dim}")
    parts.append(struct.pack("<B", output))
    parts.append(np.ascontiguousarray(low, dtype="<f4").tobytes())
    parts.append(np.ascontiguousarray(high, dtype="<f4").tobytes())
    if version >= 4:
        parts.append(_distribution_bytes(distribution, act_dim))
    body = b"".join(parts)
    return body + hashlib.sha256(body).digest()


def options_bytes(
    meta: dict[str, Any], obs_dim: int, act_dim: int, num_options: int, networks: list[bytes], *, deterministic: bool
) -> bytes:
    """An options file: `networks` are the normaliser, the master, the K terminations and the K options,
    in that order, each a network file (`network_bytes`)."""
    choice = OPTIONS_DETERMINISTIC if deterministic else OPTIONS_SAMPLED
    parts = [*_header(OPTIONS_FORMAT_VERSION, meta), struct.pack("<IIIB", obs_dim, act_dim, num_options, choice)]
    for n in networks:
        parts += [struct.pack("<I", len(n)), n]
    body = b"".join(parts)
    return body + hashlib.sha256(body).digest()
