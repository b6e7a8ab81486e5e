"""Checkpoint opponents: a stable-baselines3 checkpoint's deterministic actor, exported once into a piste
actor file that the Rust engine evaluates itself (no Python per step). The format is documented in
docs/checkpoints.md; the reader is `sim/src/actor.rs`.

    >>> from piste.players.actor import export_actor, resolve_opponent
    >>> export_actor("runs/ppo_foil.zip")                 # -> runs/ppo_foil.piste-actor
    >>> resolve_opponent("runs/ppo_foil.zip")             # exported into the cache once per zip
    '/home/me/.cache/piste/actors/<sha256>/v4/ppo_foil.piste-actor'
    >>> resolve_opponent("lunge")                         # built-in names pass through
    'lunge'

Supported: PPO, A2C, SAC and TD3 (and DDPG, which is TD3's code) with Box observations through SB3's
FlattenExtractor and Box actions; MLPs of Linear layers with Tanh, ReLU, LeakyReLU, ELU, Sigmoid, SiLU,
ReLU6 or Hardtanh activations (whatever `net_arch` and `activation_fn` the model was built with). The
deterministic action is what `model.predict(obs, deterministic=True)` returns. Observation
normalisation done outside the policy (VecNormalize) is not part of the checkpoint and is not exported.
DAC checkpoints (piste.dac) export to options actor files, format version 3 (`piste.dac.export`).
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from piste.errors import CheckpointError, PisteError, PisteIOError
from piste.players.checkpoint_reader import DENSE, READERS, read_checkpoint
from piste.training.algorithms import ALGORITHMS  # noqa: F401 (the old import path of the list)
from piste.training.checkpoints import sha256_file as _sha256
from piste.training.checkpoints import write_atomically

MAGIC = b"PISTEACT"
# Version 2 has version 1's layout; the engine evaluates it in float32, version 1 in float64. Version
# 4 is version 2 followed by the policy's action distribution (what a sampled player draws from).
FORMAT_VERSION = 4
READ_VERSIONS = (1, 2, 4)
#: The layout of the networks inside an options (DAC) file: unchanged, so their bytes do not move.
NETWORK_FORMAT_VERSION = 2
# Options (DAC) actors: piste.dac.export writes them, sim/src/options_actor.rs reads them.
OPTIONS_FORMAT_VERSION = 3
SUFFIX = ".piste-actor"
MAX_METADATA_BYTES = 64 << 10


def _sb3_version(_src: Path) -> str:
    """The installed stable-baselines3's version (read from its metadata: nothing is imported)."""
    from importlib.metadata import version

    return version("stable_baselines3")


def _torch_version() -> str:
    import torch

    return str(torch.__version__)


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


def _jsonable(v: Any) -> Any:
    return json.loads(json.dumps(v, default=str))


def _distribution_bytes(distribution: tuple[Any, ...] | None, act_dim: int) -> bytes:
    """Version 4's distribution section (its layout in sim/src/distribution.rs)."""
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


def _encode(
    ops: list[tuple[int, tuple[Any, ...]]],
    obs_dim: int,
    low: np.ndarray,
    high: np.ndarray,
    output: int,
    meta: dict[str, Any],
    *,
    version: int = NETWORK_FORMAT_VERSION,
    distribution: tuple[Any, ...] | None = None,
) -> bytes:
    meta_bytes = json.dumps(meta, sort_keys=True, separators=(",", ":")).encode("utf-8")
    if len(meta_bytes) > MAX_METADATA_BYTES:
        raise CheckpointError(f"the metadata is {len(meta_bytes)} bytes; at most {MAX_METADATA_BYTES} fit")
    act_dim = low.shape[0]
    parts = [
        MAGIC,
        struct.pack("<II", version, len(meta_bytes)),
        meta_bytes,
        struct.pack("<III", obs_dim, act_dim, len(ops)),
    ]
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


def export_paths(zip_path: str | os.PathLike[str], out_path: str | os.PathLike[str] | None) -> tuple[Path, Path]:
    """The checkpoint to read and the actor file to write, checked before anything is read: the
    checkpoint exists, and the target is new or an actor file (never the checkpoint itself)."""
    src = Path(zip_path)
    if not src.is_file():
        raise PisteIOError(f"{src}: no such checkpoint file")
    out = Path(out_path) if out_path is not None else default_actor_path(src)
    if out.exists() and (out.resolve() == src.resolve() or not is_actor_file(out)):
        raise PisteIOError(f"{out}: refusing to overwrite it: it is not a piste actor file")
    if not out.parent.is_dir():
        raise PisteIOError(f"{out.parent}: no such folder")
    return src, out


def export_actor(
    zip_path: str | os.PathLike[str], out_path: str | os.PathLike[str] | None = None, *, algorithm: str | None = None
) -> Path:
    """Exports the deterministic actor of an SB3 checkpoint into a piste actor file.

    Arguments:
        zip_path: a `.zip` saved by PPO, A2C, SAC or TD3 (`model.save`).
        out_path: where to write; default beside the checkpoint, `name.zip` -> `name.piste-actor`. An
            existing actor file there is replaced (atomically); any other existing file is left alone.
        algorithm: "PPO", "A2C", "SAC", "TD3" or "DDPG"; default: read from the checkpoint.

    Returns:
        The path written.

    Raises:
        CheckpointError: not an SB3 checkpoint, or a policy the format cannot represent.
        PisteIOError: the checkpoint cannot be read, or the target is not an actor file or the checkpoint.
    """
    src, out = export_paths(zip_path, out_path)
    if algorithm is not None and algorithm.upper() not in (*READERS, "DAC"):
        raise CheckpointError(f"algorithm {algorithm!r} is not one of {', '.join(sorted((*READERS, 'DAC')))}")
    from piste.dac.io import is_dac_checkpoint

    if (algorithm or "").upper() == "DAC" or (algorithm is None and is_dac_checkpoint(src)):
        from piste.dac.export import export_dac  # an options actor file (format version 3)

        return export_dac(src, out)
    sha = _sha256(src)
    # Never SB3's `load`: it unpickles the checkpoint's data, which runs whatever code it holds.
    spec = read_checkpoint(src, algorithm)

    import piste

    meta = {
        "format": "piste-actor",
        "algorithm": spec.algorithm,
        "source": src.name,
        "source_sha256": sha,
        "sb3_version": _sb3_version(src),
        "torch_version": _torch_version(),
        "piste_version": piste.__version__,
        "observation_space": spec.observation_space,
        "action_space": spec.action_space,
        "deterministic": True,
        "distribution": "none" if spec.distribution is None else spec.distribution[0],
        **_jsonable(spec.facts),
    }
    ops, obs_dim, low, high, output = spec.ops, spec.obs_dim, spec.low, spec.high, spec.output
    data = _encode(ops, obs_dim, low, high, output, meta, version=FORMAT_VERSION, distribution=spec.distribution)
    from piste import _native

    if (obs_dim, len(low)) == (_native.OBS_SIZE, _native.ACTION_SIZE):
        _probe_bytes(data, out, src)  # another shape is no fencer's: the engine refuses it as an opponent
    try:
        write_atomically(out, data)
    except OSError as e:
        raise PisteIOError(f"{out}: {e.strerror or e}") from e
    return out


def _probe_observations() -> np.ndarray:
    """Fixed observations an actor is tried on before it plays: zeros, and seeded normal draws at the
    scales piste's observations take."""
    from piste import _native

    rng = np.random.default_rng(0)
    rows = [np.zeros((1, _native.OBS_SIZE))] + [rng.normal(0.0, s, (8, _native.OBS_SIZE)) for s in (1.0, 5.0)]
    return np.concatenate(rows).astype(np.float32)


def _format_version(path: str | os.PathLike[str]) -> int | None:
    """The format version in an actor file's header, or None when it has none."""
    try:
        with open(path, "rb") as f:
            head = f.read(12)
    except OSError:
        return None
    return struct.unpack("<I", head[8:12])[0] if len(head) == 12 and head[:8] == MAGIC else None


def probe_actor(path: str | os.PathLike[str], name: str | None = None) -> None:
    """Refuses an actor whose weights are finite but whose actions are not (NaN or infinite for a
    probe observation): in a match it would turn every episode into a physics fault, silently.

    Raises:
        CheckpointError: the actor produced NaN (or infinity), or the file is not a valid actor file.
    """
    from piste import _native

    obs = _probe_observations()
    if _format_version(path) == OPTIONS_FORMAT_VERSION:
        # An options (DAC) actor: every check its reader makes, then each probe row as an episode's start.
        acts, _ = _native.options_actor_run(os.fspath(path), obs, np.ones(len(obs), dtype=bool))
    else:
        _native.actor_info(os.fspath(path))  # every check the engine makes, its message naming the file
        acts = _native.actor_act(os.fspath(path), obs)
    if not np.all(np.isfinite(acts)):
        row = int(np.flatnonzero(~np.all(np.isfinite(acts), axis=1))[0])
        raise CheckpointError(
            f"{name or path}: actor produced NaN or infinity for probe observation {row} "
            "(its weights are finite but its outputs overflow); it cannot play"
        )


def _probe_bytes(data: bytes, out: Path, src: Path) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".probe", dir=out.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        probe_actor(tmp, name=f"{src} (exported)")
    finally:
        try:
            os.unlink(tmp)
        except OSError:
            pass


def actor_for_checkpoint(
    zip_path: str | os.PathLike[str], *, cache_dir: str | os.PathLike[str] | None = None, sampled: bool = False
) -> str:
    """The actor file of an SB3 `.zip` checkpoint, exported only when missing or stale.

    Without `cache_dir`, the export lives in piste's cache (`cached_actor_path`: keyed by the
    checkpoint's sha256 and the actor format version), never beside the checkpoint: its folder may be
    someone else's (a published model, a read-only share, a git checkout). With `cache_dir` (a run
    folder's opponents/), under a folder there named by the checkpoint's hash. With `sampled`, a file
    exported before actor files held the action distribution (versions 1 and 2) is stale too (a
    deterministic player keeps it: its matches do not move). `piste.players.resolve.resolve_opponent`
    (also importable from here) calls it.

    Raises:
        CheckpointError, PisteIOError: as `export_actor`; PisteIOError also for a cache folder that
            cannot be created or written.
    """
    p = Path(zip_path)
    if not p.is_file():
        raise PisteIOError(f"{p}: no such checkpoint file")
    sha = _sha256(p)
    candidates = []
    if cache_dir is None:
        candidates.append(cached_actor_path(p, sha))
    else:
        base = Path(cache_dir)
        candidates.append(base / sha[:16] / default_actor_path(p).name)
        if sampled:
            # An older export stays as it is (deterministic play keeps its exact matches); the export
            # with the distribution goes beside it, in a folder named for the format version.
            candidates.append(base / sha[:16] / f"v{FORMAT_VERSION}" / default_actor_path(p).name)
    for out in candidates:
        if _fresh(out, sha) and not (sampled and _format_version(out) in (1, 2)):
            return str(out)
    last: Exception | None = None
    for out in candidates:
        if sampled and _fresh(out, sha):
            continue  # a fresh older export: never replaced
        try:
            try:
                out.parent.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise PisteIOError(
                    f"{out.parent}: cannot create it: {e.strerror or e}{_cache_hint(cache_dir)}"
                ) from None
            if not os.access(out.parent, os.W_OK):
                raise PisteIOError(f"{out.parent}: not writable{_cache_hint(cache_dir)}")
            try:
                return str(export_actor(p, out))
            except PisteError:
                # A refused checkpoint leaves no folders of its own behind.
                _remove_empty(out.parent, Path(cache_dir) if cache_dir is not None else cache_root() / "actors")
                raise
        except PisteIOError as e:
            last = e
    assert last is not None
    raise last


def _remove_empty(folder: Path, stop: Path) -> None:
    """Removes `folder` and its parents below `stop` while they are empty."""
    while folder != stop and stop in folder.parents:
        try:
            folder.rmdir()
        except OSError:  # not empty (or gone): what is left there is not ours to remove
            return
        folder = folder.parent


def _cache_hint(cache_dir: str | os.PathLike[str] | None) -> str:
    return f" (piste's cache of exported actors: set {CACHE_ENV} to a writable folder)" if cache_dir is None else ""


def _fresh(out: Path, sha: str) -> bool:
    """Whether `out` is a whole, undamaged actor file exported from checkpoint bytes of `sha`: the
    engine's full check (checksum included), so a damaged cached file is exported again."""
    from piste import _native

    if not is_actor_file(out):
        return False
    try:
        meta = _native.actor_info(str(out))["metadata"]
    except (PisteError, OSError):
        return False
    return isinstance(meta, dict) and meta.get("source_sha256") == sha


#: The environment variable that moves piste's cache (default `$XDG_CACHE_HOME/piste`, else `~/.cache/piste`).
CACHE_ENV = "PISTE_CACHE_DIR"


def cache_root() -> Path:
    """The folder piste keeps what it derives from a user's files in: $PISTE_CACHE_DIR, else
    $XDG_CACHE_HOME/piste (an absolute one, as the XDG spec says), else ~/.cache/piste."""
    own = os.environ.get(CACHE_ENV)
    if own:
        return Path(own)
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    root = xdg if os.path.isabs(xdg) else os.path.join(os.path.expanduser("~"), ".cache")
    return Path(root) / "piste"


def cached_actor_path(zip_path: str | os.PathLike[str], sha: str) -> Path:
    """Where the export of a checkpoint whose bytes hash to `sha` lives in the cache:
    `CACHE/actors/SHA256/vN/NAME.piste-actor` (N: the actor format version piste writes), so a
    changed checkpoint or a new format never reuses an old file."""
    return cache_root() / "actors" / sha / f"v{FORMAT_VERSION}" / default_actor_path(zip_path).name


from piste.players.resolve import resolve_opponent  # noqa: E402, F401 (the old import path; it calls back into this module lazily)
