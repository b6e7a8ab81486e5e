"""A DAC model's networks as an options actor file holds them (version 3 of the actor format,
`piste.actor_file`; the reader is `sim/src/actor/options.rs`): the engine then plays it as an opponent,
keeping each env's option and drawing it afresh at every episode start. `piste.players.actor.export_actor`
writes the file; this module builds what only DAC knows.

The 2 + 2K networks, each a complete network file: the observation normaliser (a diagonal dense layer
`x * scale + shift`, clipped to [-clip, clip]), the master policy's logits, per option its termination
(ending in a sigmoid) and per option its mean action (tanh, unscaled to the action bounds).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from piste.actor_file import CLIP, DENSE, ELU, LEAKY_RELU, RELU, SIGMOID, SILU, TANH, UNSCALE, Ops, network_bytes
from piste.errors import CheckpointError

_BIG = 1e30  # "unbounded" for logits, within float32 and the reader's finiteness check


@dataclass
class OptionsSpec:
    """What an options actor file holds of a DAC model."""

    obs_dim: int
    act_dim: int
    num_options: int
    #: The normaliser, the master, the K terminations, the K options: network files, in that order.
    networks: list[bytes]
    observation_space: str
    action_space: str
    #: The policy's facts for the file's metadata.
    facts: dict[str, Any]


def _layers(module: Any, where: str) -> Ops:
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


def _network(ops: Ops, n_in: int, low: np.ndarray, high: np.ndarray, output: int, name: str) -> bytes:
    return network_bytes(
        ops, n_in, np.asarray(low, np.float32), np.asarray(high, np.float32), output, {"network": name}
    )


def options_spec(pol: Any) -> OptionsSpec:
    """The networks and facts of a loaded DAC policy (`piste.dac.algorithm.load_dac_policy`, or a
    model's `.policy`)."""
    n_obs = int(np.prod(pol.observation_space.shape))
    n_act = int(np.prod(pol.action_space.shape))
    k = pol.num_options
    scale = pol.obs_scale.detach().cpu().numpy().astype(np.float32)
    shift = pol.obs_shift.detach().cpu().numpy().astype(np.float32)
    c = np.full(n_obs, pol.obs_clip, np.float32)
    nets = [_network([(DENSE, (np.diag(scale), shift))], n_obs, -c, c, CLIP, "normaliser")]
    big = np.full(k, _BIG, np.float32)
    nets.append(_network(_layers(pol.master, "master"), n_obs, -big, big, CLIP, "master"))
    for o in range(k):
        ops = [*_layers(pol.option_beta[o], f"option_beta[{o}]"), (SIGMOID, ())]
        nets.append(_network(ops, n_obs, np.zeros(1), np.ones(1), CLIP, f"termination {o}"))
    low, high = np.asarray(pol.action_space.low, np.float32), np.asarray(pol.action_space.high, np.float32)
    for o in range(k):
        ops = [*_layers(pol.option_pi[o], f"option_pi[{o}]"), (TANH, ())]
        nets.append(_network(ops, n_obs, low, high, UNSCALE, f"option {o}"))
    facts = {
        "policy_class": type(pol).__name__,
        "net_arch": list(pol.net_arch),
        "activation_fn": pol.activation_fn.__name__,
        "num_options": pol.num_options,
        "squash_output": False,
        "use_sde": False,
    }
    return OptionsSpec(n_obs, n_act, k, nets, str(pol.observation_space), str(pol.action_space), facts)
