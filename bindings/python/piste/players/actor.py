"""Checkpoint opponents: a checkpoint's actor exported once into a piste actor file (`piste.actor_file`)
that the Rust engine evaluates itself (no Python per step). The format is documented in
docs/checkpoints.md; its reader is `sim/src/actor/`.

    >>> from piste.players.actor import export_actor
    >>> from piste.players.resolve import resolve_opponent
    >>> export_actor("runs/ppo_foil.zip")                 # -> runs/ppo_foil.piste-actor
    >>> resolve_opponent("runs/ppo_foil.zip")             # exported into the cache once per zip
    '/home/me/.cache/piste/actors/<sha256>/v4/ppo_foil.piste-actor'
    >>> resolve_opponent("lunge")                         # built-in names pass through
    'lunge'

Supported: PPO, A2C, SAC and TD3 (and DDPG, which is TD3's code) with Box observations through SB3's
FlattenExtractor and Box actions; MLPs of Linear layers with Tanh, ReLU, LeakyReLU, ELU, Sigmoid, SiLU,
ReLU6 or Hardtanh activations (whatever `net_arch` and `activation_fn` the model was built with), read by
`piste.players.checkpoint_reader`. The deterministic action is what `model.predict(obs,
deterministic=True)` returns. Observation normalisation done outside the policy (VecNormalize) is not part
of the checkpoint and is not exported. DAC checkpoints (piste.dac) export to options actor files, format
version 3, their networks built by `piste.dac.export`.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from piste import _native
from piste.actor_file import (
    FORMAT_VERSION,
    OPTIONS_FORMAT_VERSION,
    default_actor_path,
    format_version,
    is_actor_file,
    network_bytes,
    options_bytes,
)
from piste.errors import CheckpointError, PisteError, PisteIOError
from piste.files import sha256_file, write_atomically
from piste.players.checkpoint_reader import READERS, read_checkpoint
from piste.training.algorithms import BY_NAME


def _sb3_version() -> str:
    """The installed stable-baselines3's version (read from its metadata: nothing is imported)."""
    from importlib.metadata import version

    return version("stable_baselines3")


def _torch_version() -> str:
    import torch

    return str(torch.__version__)


def _jsonable(v: Any) -> Any:
    return json.loads(json.dumps(v, default=str))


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


def _provenance(algorithm: str, src: Path, sha: str) -> dict[str, Any]:
    """The metadata every actor file starts with: what it was exported from, and by which versions."""
    return {
        "format": "piste-actor",
        "algorithm": algorithm,
        "source": src.name,
        "source_sha256": sha,
        "sb3_version": _sb3_version(),
        "torch_version": _torch_version(),
        "piste_version": _native.VERSION,
    }


def player_record(sport: str) -> dict[str, Any]:
    """The player record of `sport` (a shipped sport's name or a rule file) an actor file carries: the
    model its players' bodies are, that model's sha256, and one player's observation and action sizes.
    The engine refuses a file whose record names another model than the sport it is asked to play."""
    from piste.shipped import sport_path

    return dict(_native.Arena(str(sport_path(sport))).player)


def _player_entry(src: Path, sport: str | None, obs: int, act: int) -> dict[str, Any]:
    """The metadata's `player` entry for a network of `obs` observations and `act` actions: the record
    of `sport`, which must have those sizes. Without `sport`, a fencer's record where the sizes are a
    fencer's, and none otherwise (such a file is refused by its sizes wherever it is given a side)."""
    player = player_record(sport or "foil")
    if (obs, act) == (player["obs_size"], player["action_size"]):
        return {"player": player}
    if sport is None:
        return {}
    raise CheckpointError(
        f"{src}: the network maps {obs} observations to {act} actions; a {sport} player "
        f"(the {player['model']} model) has {player['obs_size']} observations and {player['action_size']} "
        "controls: pass sport= the sport it was trained for"
    )


def _network_actor(src: Path, sha: str, algorithm: str | None, sport: str | None) -> tuple[bytes, int, int]:
    """An SB3 checkpoint's actor file (the engine's format version), with its observation and action sizes."""
    # Never SB3's `load`: it unpickles the checkpoint's data, which runs whatever code it holds.
    spec = read_checkpoint(src, algorithm)
    meta = {
        **_provenance(spec.algorithm, src, sha),
        **_player_entry(src, sport, spec.obs_dim, len(spec.low)),
        "observation_space": spec.observation_space,
        "action_space": spec.action_space,
        "deterministic": True,
        "distribution": "none" if spec.distribution is None else spec.distribution[0],
        **_jsonable(spec.facts),
    }
    ops, obs_dim, low, high, output = spec.ops, spec.obs_dim, spec.low, spec.high, spec.output
    data = network_bytes(ops, obs_dim, low, high, output, meta, version=FORMAT_VERSION, distribution=spec.distribution)
    return data, obs_dim, len(low)


def _options_actor(src: Path, sha: str, sampled_options: bool, sport: str | None) -> bytes:
    """A DAC checkpoint's options actor file (format version 3)."""
    from piste.dac.algorithm import load_dac_policy
    from piste.dac.export import options_spec

    # The policy alone: an export builds no algorithm and no rollout buffer (which the file sizes).
    spec = options_spec(load_dac_policy(src, device="cpu"))
    meta = {
        **_provenance("DAC", src, sha),
        **_player_entry(src, sport, spec.obs_dim, spec.act_dim),
        **spec.facts,
        "observation_space": spec.observation_space,
        "action_space": spec.action_space,
        "deterministic": not sampled_options,
    }
    return options_bytes(
        meta, spec.obs_dim, spec.act_dim, spec.num_options, spec.networks, deterministic=not sampled_options
    )


def export_actor(
    zip_path: str | os.PathLike[str],
    out_path: str | os.PathLike[str] | None = None,
    *,
    algorithm: str | None = None,
    sampled_options: bool = False,
    sport: str | None = None,
) -> Path:
    """Exports the actor of a checkpoint into a piste actor file: an SB3 checkpoint's deterministic
    actor (with its action distribution, for sampled play), or a DAC checkpoint's options actor.

    Arguments:
        zip_path: a `.zip` saved by PPO, A2C, SAC or TD3 (`model.save`), or by `piste.dac.DAC.save`.
        out_path: where to write; default beside the checkpoint, `name.zip` -> `name.piste-actor`. An
            existing actor file there is replaced (atomically); any other existing file is left alone.
        algorithm: "PPO", "A2C", "SAC", "TD3", "DDPG" or "DAC"; default: read from the checkpoint.
        sampled_options: a DAC checkpoint only. False (the default): the engine plays as
            `predict(deterministic=True)` (argmax option, termination where beta >= 0.5); True: it draws
            the terminations and the master's choices from its seeded per-episode policy stream. Either
            way the action is the option's mean.
        sport: the sport the checkpoint was trained to play (a shipped sport's name or a rule file);
            the file records its player model (`player`, docs/checkpoints.md), so the engine refuses it
            for a sport of other players, and a network of other sizes than that sport's is refused
            here. Default: a network of a fencer's sizes records the fencer (every shipped fencing
            sport's players: foil, épée, sabre and their variants alike); one of other sizes records
            no player, and is refused by its sizes wherever it is given a side.

    Returns:
        The path written.

    Raises:
        CheckpointError: not a checkpoint piste reads, a policy the format cannot represent, or a
            network whose sizes are not a player's of the `sport` named.
        PisteIOError: the checkpoint cannot be read, or the target is not an actor file or the checkpoint.
    """
    src, out = export_paths(zip_path, out_path)
    options = tuple(a.name for a in BY_NAME.values() if a.actor == "options")
    name = None if algorithm is None else algorithm.upper()
    if name is not None and name not in (*READERS, *options):
        raise CheckpointError(f"algorithm {algorithm!r} is not one of {', '.join(sorted((*READERS, *options)))}")
    from piste.dac.io import is_dac_checkpoint

    sha = sha256_file(src)
    if name in options or (name is None and is_dac_checkpoint(src)):
        data = _options_actor(src, sha, sampled_options, sport)
    else:
        data, _, _ = _network_actor(src, sha, algorithm, sport)
        # Probed on observations of its own size: which sport it fits is checked when it is given a side.
        _probe_bytes(data, out, src)
    try:
        write_atomically(out, data)
    except OSError as e:
        raise PisteIOError(f"{out}: {e.strerror or e}") from e
    return out


def _probe_observations(size: int) -> np.ndarray:
    """Fixed observations of `size` values (the actor's observation size) an actor is tried on
    before it plays: zeros, and seeded normal draws at the scales piste's observations take."""
    rng = np.random.default_rng(0)
    rows = [np.zeros((1, size))] + [rng.normal(0.0, s, (8, size)) for s in (1.0, 5.0)]
    return np.concatenate(rows).astype(np.float32)


def probe_actor(path: str | os.PathLike[str], name: str | None = None) -> None:
    """Refuses an actor whose weights are finite but whose actions are not (NaN or infinite for a
    probe observation): in a match it would turn every episode into a physics fault, silently.

    Raises:
        CheckpointError: the actor produced NaN (or infinity), or the file is not a valid actor file.
    """
    obs_size, _ = _native.actor_sizes(os.fspath(path))
    obs = _probe_observations(obs_size)
    if format_version(path) == OPTIONS_FORMAT_VERSION:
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
    calls it.

    Raises:
        CheckpointError, PisteIOError: as `export_actor`; PisteIOError also for a cache folder that
            cannot be created or written.
    """
    p = Path(zip_path)
    if not p.is_file():
        raise PisteIOError(f"{p}: no such checkpoint file")
    sha = sha256_file(p)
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
        if _fresh(out, sha) and not (sampled and format_version(out) in (1, 2)):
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
