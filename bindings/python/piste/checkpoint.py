"""Checkpoint opponents: a stable-baselines3 checkpoint's deterministic actor, exported once into a piste
actor file that the Rust engine evaluates itself (no Python per step). The format is documented in
docs/checkpoints.md; the reader is `sim/src/actor.rs`.

    >>> from piste.checkpoint import export_actor, resolve_opponent
    >>> export_actor("runs/ppo_foil.zip")                 # -> runs/ppo_foil.piste-actor
    >>> resolve_opponent("runs/ppo_foil.zip")             # exports only if the zip changed
    'runs/ppo_foil.piste-actor'
    >>> resolve_opponent("lunge")                         # built-in names pass through
    'lunge'

Supported: PPO, A2C, SAC and TD3 (and DDPG, which is TD3's code) with Box observations through SB3's
FlattenExtractor and Box actions; MLPs of Linear layers with Tanh, ReLU, LeakyReLU, ELU, Sigmoid, SiLU,
ReLU6 or Hardtanh activations (whatever `net_arch` and `activation_fn` the model was built with). The
deterministic action is what `model.predict(obs, deterministic=True)` returns. Observation
normalisation done outside the policy (VecNormalize) is not part of the checkpoint and is not exported.
DAC checkpoints (piste.dac) export to options actor files, format version 2 (`piste.dac.export`).
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from piste.checkpoints import write_atomically
from piste.errors import CheckpointError, PisteIOError

MAGIC = b"PISTEACT"
FORMAT_VERSION = 1
OPTIONS_FORMAT_VERSION = 2  # options (DAC) actors: piste.dac.export, sim/src/options_actor.rs
SUFFIX = ".piste-actor"
MAX_METADATA_BYTES = 64 << 10

# Layer tags and output modes, as sim/src/actor.rs reads them.
_DENSE, _TANH, _RELU, _LEAKY_RELU, _ELU, _SIGMOID, _SILU, _CLAMP = range(1, 9)
_CLIP, _UNSCALE = 1, 2

# The names of opponents the engine resolves itself, besides files.
_NOT_FILES = frozenset(("learner", "stationary", "random", "lunge", "retreat"))

ALGORITHMS = ("PPO", "A2C", "SAC", "TD3", "DDPG")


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
            if version not in (FORMAT_VERSION, OPTIONS_FORMAT_VERSION):
                raise CheckpointError(f"{p}: actor format version {version}; this piste reads version {FORMAT_VERSION}")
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


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError as e:
        raise PisteIOError(f"{path}: {e.strerror or e}") from e
    return h.hexdigest()


def _detect_algorithm(zip_path: Path) -> str:
    """The algorithm that saved a checkpoint, from its `data` member (SB3 does not record it by name)."""
    try:
        with zipfile.ZipFile(zip_path) as z:
            data = json.loads(z.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CheckpointError(f"{zip_path}: not a stable-baselines3 checkpoint ({e})") from None
    module = str(data.get("policy_class", {}).get("__module__", ""))
    if module.startswith("stable_baselines3.sac."):
        return "SAC"
    if module.startswith("stable_baselines3.td3."):
        return "TD3"  # DDPG saves TD3's policy and loads as TD3
    if module.startswith("stable_baselines3.common.") and "n_steps" in data:
        # PPO and A2C share ActorCriticPolicy; only PPO has a clip range.
        return "PPO" if "clip_range" in data else "A2C"
    raise CheckpointError(
        f"{zip_path}: cannot tell which algorithm saved it (policy from {module or 'an unknown module'}); "
        f"pass algorithm= one of {', '.join(ALGORITHMS)}"
    )


def _load(zip_path: Path, algorithm: str) -> Any:
    import stable_baselines3 as sb3

    cls = getattr(sb3, algorithm)
    # Schedules are pickled functions that may not unpickle in another Python; the actor needs none.
    custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0, "clip_range_vf": None}
    try:
        return cls.load(zip_path, device="cpu", custom_objects=custom)
    except Exception as e:  # SB3 raises many kinds (KeyError, RuntimeError, ...) for a bad checkpoint
        raise CheckpointError(f"{zip_path}: stable-baselines3 could not load it as {algorithm}: {e}") from e


def _layers(module: Any, where: str) -> list[tuple[int, tuple[Any, ...]]]:
    """The piste ops of a torch module: Linear layers and element-wise activations, in order."""
    from torch import nn

    ops: list[tuple[int, tuple[Any, ...]]] = []
    kind = type(module)
    # Exact types: a subclass may override forward, and then it is not the function written here.
    if kind is nn.Sequential:
        for i, child in enumerate(module):
            ops += _layers(child, f"{where}[{i}]")
    elif kind is nn.Linear:
        w = module.weight.detach().cpu().numpy()
        b = module.bias.detach().cpu().numpy() if module.bias is not None else np.zeros(w.shape[0])
        ops.append((_DENSE, (w, b)))
    elif kind is nn.Tanh:
        ops.append((_TANH, ()))
    elif kind is nn.ReLU:
        ops.append((_RELU, ()))
    elif kind is nn.LeakyReLU:
        ops.append((_LEAKY_RELU, (module.negative_slope,)))
    elif kind is nn.ELU:
        ops.append((_ELU, (module.alpha,)))
    elif kind is nn.Sigmoid:
        ops.append((_SIGMOID, ()))
    elif kind is nn.SiLU:
        ops.append((_SILU, ()))
    elif kind in (nn.Hardtanh, nn.ReLU6):
        ops.append((_CLAMP, (module.min_val, module.max_val)))
    elif kind in (nn.Identity, nn.Flatten, nn.Dropout):
        pass  # the identity on a flat observation in eval mode (predict sets eval mode)
    else:
        raise CheckpointError(
            f"{where} is a {kind.__module__}.{kind.__name__}, which the piste actor format cannot represent "
            "(supported: Linear, Tanh, ReLU, LeakyReLU, ELU, Sigmoid, SiLU, ReLU6, Hardtanh)"
        )
    return ops


def _check_extractor(policy: Any, extractor: Any, source: Path) -> None:
    from gymnasium import spaces
    from stable_baselines3.common.preprocessing import is_image_space
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if type(extractor) is not FlattenExtractor:
        raise CheckpointError(
            f"{source}: the policy uses the features extractor {type(extractor).__name__}; "
            "the piste actor format supports SB3's FlattenExtractor (the default for Box observations)"
        )
    obs_space = policy.observation_space
    if not isinstance(obs_space, spaces.Box):
        raise CheckpointError(f"{source}: observations are {obs_space}; the piste actor format needs a Box")
    if policy.normalize_images and is_image_space(obs_space, check_channels=False):
        raise CheckpointError(f"{source}: an image observation space ({obs_space}); piste observations are vectors")


def _actor_ops(model: Any, algorithm: str, source: Path) -> tuple[list[tuple[int, tuple[Any, ...]]], dict[str, Any]]:
    """The deterministic actor of `model` as piste ops, and facts about it for the metadata."""
    from stable_baselines3.common.distributions import (
        DiagGaussianDistribution,
        SquashedDiagGaussianDistribution,
        StateDependentNoiseDistribution,
    )

    policy = model.policy
    facts: dict[str, Any] = {"policy_class": type(policy).__name__, "squash_output": bool(policy.squash_output)}
    if algorithm in ("PPO", "A2C"):
        dist = policy.action_dist
        if type(dist) not in (DiagGaussianDistribution, StateDependentNoiseDistribution):
            raise CheckpointError(f"{source}: the action distribution is {type(dist).__name__}; piste needs Box actions")
        _check_extractor(policy, policy.pi_features_extractor, source)
        # predict: mean of the Gaussian = action_net(latent_pi); gSDE with squash_output adds tanh.
        ops = _layers(policy.mlp_extractor.policy_net, "mlp_extractor.policy_net") + _layers(policy.action_net, "action_net")
        if isinstance(dist, StateDependentNoiseDistribution) and dist.bijector is not None:
            ops.append((_TANH, ()))
        facts.update(net_arch=_jsonable(policy.net_arch), activation_fn=policy.activation_fn.__name__, use_sde=bool(policy.use_sde))
    elif algorithm == "SAC":
        actor = policy.actor
        _check_extractor(actor, actor.features_extractor, source)
        dist = actor.action_dist
        if type(dist) not in (SquashedDiagGaussianDistribution, StateDependentNoiseDistribution):
            raise CheckpointError(f"{source}: SAC actor distribution {type(dist).__name__} is not supported")
        # predict: tanh(mu(latent_pi(features))), gSDE's clip_mean being a Hardtanh inside mu.
        ops = _layers(actor.latent_pi, "actor.latent_pi") + _layers(actor.mu, "actor.mu") + [(_TANH, ())]
        facts.update(net_arch=_jsonable(actor.net_arch), activation_fn=actor.activation_fn.__name__, use_sde=bool(actor.use_sde))
    elif algorithm in ("TD3", "DDPG"):
        actor = policy.actor
        _check_extractor(actor, actor.features_extractor, source)
        # predict: mu(features), whose last module is the Tanh of create_mlp(squash_output=True).
        ops = _layers(actor.mu, "actor.mu")
        facts.update(net_arch=_jsonable(actor.net_arch), activation_fn=actor.activation_fn.__name__)
    else:
        raise CheckpointError(f"{source}: algorithm {algorithm!r} is not one of {', '.join(ALGORITHMS)}")
    return ops, facts


def _jsonable(v: Any) -> Any:
    return json.loads(json.dumps(v, default=str))


def _encode(ops: list[tuple[int, tuple[Any, ...]]], obs_dim: int, low: np.ndarray, high: np.ndarray, output: int, meta: dict[str, Any]) -> bytes:
    meta_bytes = json.dumps(meta, sort_keys=True, separators=(",", ":")).encode("utf-8")
    if len(meta_bytes) > MAX_METADATA_BYTES:
        raise CheckpointError(f"the metadata is {len(meta_bytes)} bytes; at most {MAX_METADATA_BYTES} fit")
    act_dim = low.shape[0]
    parts = [MAGIC, struct.pack("<II", FORMAT_VERSION, len(meta_bytes)), meta_bytes, struct.pack("<III", obs_dim, act_dim, len(ops))]
    width = obs_dim
    for tag, args in ops:
        parts.append(struct.pack("<B", tag))
        if tag == _DENSE:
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
    body = b"".join(parts)
    return body + hashlib.sha256(body).digest()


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
    src = Path(zip_path)
    if not src.is_file():
        raise PisteIOError(f"{src}: no such checkpoint file")
    out = Path(out_path) if out_path is not None else default_actor_path(src)
    if out.exists() and (out.resolve() == src.resolve() or not is_actor_file(out)):
        raise PisteIOError(f"{out}: refusing to overwrite it: it is not a piste actor file")
    if not out.parent.is_dir():
        raise PisteIOError(f"{out.parent}: no such folder")
    if algorithm is not None and algorithm.upper() not in (*ALGORITHMS, "DAC"):
        raise CheckpointError(f"algorithm {algorithm!r} is not one of {', '.join(ALGORITHMS)}")
    from piste.dac.io import is_dac_checkpoint

    if (algorithm or "").upper() == "DAC" or (algorithm is None and is_dac_checkpoint(src)):
        from piste.dac.export import export_dac  # an options actor file (format version 2)

        return export_dac(src, out)
    sha = _sha256(src)
    algo = algorithm.upper() if algorithm else _detect_algorithm(src)
    model = _load(src, algo)
    ops, facts = _actor_ops(model, algo, src)

    from gymnasium import spaces

    space = model.policy.action_space
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise CheckpointError(f"{src}: the action space is {space}; piste needs a one-dimensional Box")
    low, high = np.asarray(space.low, np.float32), np.asarray(space.high, np.float32)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise CheckpointError(f"{src}: the action space {space} is unbounded; SB3's clip and scale need finite bounds")
    obs_dim = int(np.prod(model.policy.observation_space.shape))

    import stable_baselines3
    import torch

    import piste

    meta = {
        "format": "piste-actor",
        "algorithm": algo,
        "source": src.name,
        "source_sha256": sha,
        "sb3_version": stable_baselines3.__version__,
        "torch_version": torch.__version__,
        "piste_version": piste.__version__,
        "observation_space": str(model.policy.observation_space),
        "action_space": str(space),
        "deterministic": True,
        **facts,
    }
    output = _UNSCALE if model.policy.squash_output else _CLIP
    data = _encode(ops, obs_dim, low, high, output, meta)
    try:
        write_atomically(out, data)
    except OSError as e:
        raise PisteIOError(f"{out}: {e.strerror or e}") from e
    return out


def resolve_opponent(spec: str | os.PathLike[str], *, cache_dir: str | os.PathLike[str] | None = None) -> str:
    """What the engine should be given for an opponent named by a user.

    Built-in names ("stationary", "random", "lunge", "retreat", "learner") and actor files come back
    unchanged. A `.zip` checkpoint is exported to its actor file (beside it, or under `cache_dir` when
    given or when its folder is not writable), only when that file is missing or was exported from
    different checkpoint bytes (the sha256 in its header); the actor file's path is returned.

    Raises:
        CheckpointError, PisteIOError: as `export_actor`.
    """
    s = os.fspath(spec)
    if s in _NOT_FILES:
        return s
    p = Path(s)
    if p.suffix != ".zip" or is_actor_file(p):
        return s  # the engine loads actor files and reports unknown names itself
    if not p.is_file():
        raise PisteIOError(f"{p}: no such checkpoint file")
    sha = _sha256(p)
    candidates = []
    if cache_dir is None:
        candidates.append(default_actor_path(p))
    base = Path(cache_dir) if cache_dir is not None else _default_cache()
    candidates.append(base / sha[:16] / default_actor_path(p).name)
    for out in candidates:
        if _fresh(out, sha):
            return str(out)
    last: Exception | None = None
    for out in candidates:
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            if not os.access(out.parent, os.W_OK):
                raise PisteIOError(f"{out.parent}: not writable")
            return str(export_actor(p, out))
        except PisteIOError as e:
            last = e
    assert last is not None
    raise last


def _fresh(out: Path, sha: str) -> bool:
    if not is_actor_file(out):
        return False
    try:
        meta = read_actor_metadata(out)
    except (CheckpointError, PisteIOError):
        return False
    return meta.get("source_sha256") == sha


def _default_cache() -> Path:
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(root) / "piste" / "actors"
