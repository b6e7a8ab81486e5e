"""A DAC checkpoint as a piste options actor file (version 3 of the actor format, docs/checkpoints.md;
the reader is `sim/src/options_actor.rs`): the engine then plays it as an opponent, keeping each env's
option and drawing it afresh at every episode start.

Layout: the version-1 header fields (magic, version 3, metadata), then observation size, action size,
option count K (u32 each) and the option choice (u8: 1 deterministic, 2 sampled), then 2 + 2K networks,
each a u32 length and a complete version-1 actor file: the observation normaliser (a diagonal dense
layer `x * scale + shift`, clipped to [-clip, clip]), the master policy's logits, per option its
termination (ending in a sigmoid) and per option its mean action (tanh, unscaled to the action
bounds); then the SHA-256 of every byte before it.
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
from pathlib import Path
from typing import Any

import numpy as np

from piste.errors import CheckpointError, PisteIOError
from piste.files import write_atomically
from piste.players.actor import MAGIC, MAX_METADATA_BYTES, _encode, _sha256, export_paths
from piste.players.checkpoint_reader import CLIP as _CLIP
from piste.players.checkpoint_reader import DENSE, ELU, LEAKY_RELU, RELU, SIGMOID, SILU, TANH
from piste.players.checkpoint_reader import UNSCALE as _UNSCALE

OPTIONS_FORMAT_VERSION = 3
_DETERMINISTIC, _SAMPLED = 1, 2
_BIG = 1e30  # "unbounded" for logits, within float32 and the reader's finiteness check


def _layers(module: Any, where: str) -> list[tuple[int, tuple[Any, ...]]]:
    """The actor-format ops of one of the policy's bodies (built by piste.dac from its own weights, so
    only the layer types piste.dac itself creates appear): Linear layers and element-wise activations."""
    from torch import nn

    kind = type(module)
    if kind is nn.Sequential:
        return [op for i, child in enumerate(module) for op in _layers(child, f"{where}[{i}]")]
    if kind is nn.Linear:
        w = module.weight.detach().cpu().numpy()
        b = module.bias.detach().cpu().numpy() if module.bias is not None else np.zeros(w.shape[0])
        return [(DENSE, (w, b))]
    simple = {nn.Tanh: TANH, nn.ReLU: RELU, nn.Sigmoid: SIGMOID, nn.SiLU: SILU}
    if kind in simple:
        return [(simple[kind], ())]
    if kind is nn.LeakyReLU:
        return [(LEAKY_RELU, (module.negative_slope,))]
    if kind is nn.ELU:
        return [(ELU, (module.alpha,))]
    if kind in (nn.Identity, nn.Flatten):
        return []
    raise CheckpointError(
        f"{where} is a {kind.__module__}.{kind.__name__}, which the piste actor format cannot represent"
    )


def _network(
    ops: list[tuple[int, tuple[Any, ...]]], n_in: int, low: np.ndarray, high: np.ndarray, output: int, name: str
) -> bytes:
    return _encode(ops, n_in, np.asarray(low, np.float32), np.asarray(high, np.float32), output, {"network": name})


def options_actor_bytes(model: Any, meta: dict[str, Any], *, deterministic: bool = True) -> bytes:
    """The options actor file of a loaded DAC model."""
    pol = model.policy
    n_obs = int(np.prod(pol.observation_space.shape))
    n_act = int(np.prod(pol.action_space.shape))
    k = pol.num_options
    scale = pol.obs_scale.detach().cpu().numpy().astype(np.float32)
    shift = pol.obs_shift.detach().cpu().numpy().astype(np.float32)
    c = np.full(n_obs, pol.obs_clip, np.float32)
    nets = [_network([(DENSE, (np.diag(scale), shift))], n_obs, -c, c, _CLIP, "normaliser")]
    big = np.full(k, _BIG, np.float32)
    nets.append(_network(_layers(pol.master, "master"), n_obs, -big, big, _CLIP, "master"))
    for o in range(k):
        ops = [*_layers(pol.option_beta[o], f"option_beta[{o}]"), (SIGMOID, ())]
        nets.append(_network(ops, n_obs, np.zeros(1), np.ones(1), _CLIP, f"termination {o}"))
    low, high = np.asarray(pol.action_space.low, np.float32), np.asarray(pol.action_space.high, np.float32)
    for o in range(k):
        ops = [*_layers(pol.option_pi[o], f"option_pi[{o}]"), (TANH, ())]
        nets.append(_network(ops, n_obs, low, high, _UNSCALE, f"option {o}"))
    meta_bytes = json.dumps(meta, sort_keys=True, separators=(",", ":")).encode("utf-8")
    if len(meta_bytes) > MAX_METADATA_BYTES:
        raise CheckpointError(f"the metadata is {len(meta_bytes)} bytes; at most {MAX_METADATA_BYTES} fit")
    parts = [
        MAGIC,
        struct.pack("<II", OPTIONS_FORMAT_VERSION, len(meta_bytes)),
        meta_bytes,
        struct.pack("<IIIB", n_obs, n_act, k, _DETERMINISTIC if deterministic else _SAMPLED),
    ]
    for n in nets:
        parts += [struct.pack("<I", len(n)), n]
    body = b"".join(parts)
    return body + hashlib.sha256(body).digest()


def export_dac(
    zip_path: str | os.PathLike[str], out_path: str | os.PathLike[str] | None = None, *, deterministic: bool = True
) -> Path:
    """Exports a DAC checkpoint into an options actor file.

    Arguments:
        zip_path: a checkpoint saved by `piste.dac.DAC.save`.
        out_path: default beside the checkpoint, `name.zip` -> `name.piste-actor`. An existing actor
            file there is replaced (atomically); any other existing file is left alone.
        deterministic: True: the engine plays as `predict(deterministic=True)` (argmax option,
            termination where beta >= 0.5); False: it draws the terminations and the master's choices
            from its seeded per-episode policy stream. Either way the action is the option's mean.

    Raises:
        CheckpointError: not a readable DAC checkpoint. PisteIOError: unreadable, or a target that is
        not an actor file.
    """
    from piste.dac.algorithm import load_dac

    src, out = export_paths(zip_path, out_path)
    sha = _sha256(src)
    model = load_dac(src, device="cpu")

    import stable_baselines3
    import torch

    import piste

    pol = model.policy
    meta = {
        "format": "piste-actor",
        "algorithm": "DAC",
        "source": src.name,
        "source_sha256": sha,
        "sb3_version": stable_baselines3.__version__,
        "torch_version": torch.__version__,
        "piste_version": piste.__version__,
        "policy_class": type(pol).__name__,
        "net_arch": list(pol.net_arch),
        "activation_fn": pol.activation_fn.__name__,
        "num_options": pol.num_options,
        "observation_space": str(pol.observation_space),
        "action_space": str(pol.action_space),
        "deterministic": bool(deterministic),
        "squash_output": False,
        "use_sde": False,
    }
    data = options_actor_bytes(model, meta, deterministic=deterministic)
    try:
        write_atomically(out, data)
    except OSError as e:
        raise PisteIOError(f"{out}: {e.strerror or e}") from e
    return out
