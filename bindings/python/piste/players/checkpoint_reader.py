"""Reading a stable-baselines3 checkpoint without running anything it holds.

SB3's own `load` unpickles the values in the zip's `data` member (spaces, schedules, policy keyword
arguments), so a crafted checkpoint runs code when loaded. This reader takes only:

- the policy's weights from `policy.pth`, with `torch.load(weights_only=True)` (tensors only);
- from `data`, the readable parts SB3 writes beside every pickled value: the spaces' `_shape`,
  `dtype`, `low` and `high` reprs, `net_arch`, `use_sde`, `squash_output`, and `activation_fn` as a
  class repr matched against a whitelist. A `:serialized:` value is never decoded.

Layer shapes come from `policy.pth` itself; `data` only says which activation sits between them.
Every piste loader of `.zip` checkpoints (export to actor files, evaluation, tournaments, scenario
opponents, self-play) goes through `read_checkpoint`. Readers are chosen by algorithm name
(`READERS`); another algorithm plugs in with `register_reader`.
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from piste.actor_file import CLAMP, CLIP, DENSE, ELU, LEAKY_RELU, RELU, SIGMOID, SILU, TANH, UNSCALE
from piste.errors import CheckpointError, PisteIOError
from piste.files import read_member

# Far above any real checkpoint's size; a zip member claiming more is refused before it is read.
MAX_DATA_BYTES = 64 << 20
MAX_POLICY_BYTES = 1 << 30

# `activation_fn` as SB3 writes its readable repr -> (name, piste op with torch's default arguments).
ACTIVATIONS: dict[str, tuple[str, tuple[int, tuple[float, ...]]]] = {
    f"<class 'torch.nn.modules.activation.{name}'>": (name, op)
    for name, op in (
        ("Tanh", (TANH, ())),
        ("ReLU", (RELU, ())),
        ("LeakyReLU", (LEAKY_RELU, (0.01,))),
        ("ELU", (ELU, (1.0,))),
        ("Sigmoid", (SIGMOID, ())),
        ("SiLU", (SILU, ())),
        ("ReLU6", (CLAMP, (0.0, 6.0))),
        ("Hardtanh", (CLAMP, (-1.0, 1.0))),
    )
}
_FLATTEN = "<class 'stable_baselines3.common.torch_layers.FlattenExtractor'>"
_BOX = "<class 'gymnasium.spaces.box.Box'>"


@dataclass
class ActorSpec:
    """What an actor file needs: ops in order, the spaces' facts, the output mode, and provenance."""

    algorithm: str
    ops: list[tuple[int, tuple[Any, ...]]]
    obs_dim: int
    low: np.ndarray
    high: np.ndarray
    output: int
    observation_space: str
    action_space: str
    facts: dict[str, Any] = field(default_factory=dict)
    #: The action distribution a sampled player draws from (sim/src/actor/distribution.rs): None (TD3,
    #: DDPG, gSDE), ("gaussian", log_std) for PPO and A2C, or ("squashed_gaussian", latent op count,
    #: (log_std head's weight, bias), (min, max)) for SAC.
    distribution: tuple[Any, ...] | None = None


@dataclass
class Checkpoint:
    """A checkpoint's readable `data` entries and its policy weights (numpy arrays by state-dict key)."""

    path: Path
    data: dict[str, Any]
    weights: dict[str, np.ndarray]

    def readable(self, key: str, *, inside: str | None = None, default: Any = ...) -> Any:
        """A readable value of `data` (or of `data[inside]`); a missing one is refused, naming it."""
        where = self.data if inside is None else self.data.get(inside, {})
        name = key if inside is None else f"{inside}.{key}"
        if not isinstance(where, dict) or key not in where:
            if default is not ...:
                return default
            raise CheckpointError(
                f"{self.path}: the checkpoint's data has no readable `{name}`; piste reads only the readable parts of a checkpoint, never its pickled values"
            )
        return where[key]


Reader = Callable[[Checkpoint], ActorSpec]
READERS: dict[str, Reader] = {}


def register_reader(algorithm: str, reader: Reader) -> None:
    """Makes `read_checkpoint(..., algorithm=NAME)` use `reader` (called with the opened checkpoint)."""
    READERS[algorithm.upper()] = reader


def _member(z: zipfile.ZipFile, name: str, cap: int, path: Path) -> bytes:
    try:
        return read_member(z, name, cap, str(path))
    except KeyError:
        raise CheckpointError(f"{path}: not a stable-baselines3 checkpoint (no `{name}` in the zip)") from None


def open_checkpoint(path: str | Path) -> Checkpoint:
    """The readable `data` and the weights of `policy.pth`; nothing is unpickled.

    Raises:
        CheckpointError: not a zip, `data` is not JSON, or `policy.pth` holds anything but tensors.
        PisteIOError: the file cannot be read.
    """
    p = Path(path)
    try:
        with zipfile.ZipFile(p) as z:
            raw = _member(z, "data", MAX_DATA_BYTES, p)
            pth = _member(z, "policy.pth", MAX_POLICY_BYTES, p)
    except zipfile.BadZipFile as e:
        raise CheckpointError(f"{p}: not a stable-baselines3 checkpoint ({e})") from None
    except OSError as e:
        raise PisteIOError(f"{p}: {e.strerror or e}") from e
    data = _data_json(raw, p)
    import torch

    try:
        state = torch.load(io.BytesIO(pth), map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 (torch raises UnpicklingError, RuntimeError, ... for anything but plain tensors)
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise CheckpointError(f"{p}: policy.pth is not a plain state dict of tensors ({first})") from None
    if not isinstance(state, dict) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()
    ):
        raise CheckpointError(f"{p}: policy.pth is not a state dict of tensors")
    weights = {
        k: v.detach().to(torch.float64).numpy() if v.is_floating_point() else v.numpy() for k, v in state.items()
    }
    return Checkpoint(p, data, weights)


def _data_json(raw: bytes, p: Path) -> dict[str, Any]:
    try:
        data = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as e:
        raise CheckpointError(f"{p}: not a stable-baselines3 checkpoint (its data is not JSON: {e})") from None
    if not isinstance(data, dict):
        raise CheckpointError(f"{p}: not a stable-baselines3 checkpoint (its data is not a JSON object)")
    return data


def read_data(body: bytes, path: str | Path) -> dict[str, Any]:
    """The `data` member of an SB3 checkpoint's bytes as JSON, its size capped; nothing is decoded (a
    `:serialized:` value stays the text SB3 wrote). `path` only names the file in errors."""
    p = Path(path)
    try:
        with zipfile.ZipFile(io.BytesIO(body)) as z:
            raw = _member(z, "data", MAX_DATA_BYTES, p)
    except zipfile.BadZipFile as e:
        raise CheckpointError(f"{p}: not a stable-baselines3 checkpoint ({e})") from None
    return _data_json(raw, p)


def detect_algorithm(ck: Checkpoint) -> str:
    """The algorithm that saved a checkpoint, from readable entries of its `data` (SB3 does not record
    it by name)."""
    policy_class = ck.data.get("policy_class")
    module = str(policy_class.get("__module__", "")) if isinstance(policy_class, dict) else ""
    if module.startswith("stable_baselines3.sac."):
        return "SAC"
    if module.startswith("stable_baselines3.td3."):
        return "TD3"  # DDPG saves TD3's policy and loads as TD3
    if module.startswith("stable_baselines3.common.") and "n_steps" in ck.data:
        # PPO and A2C share ActorCriticPolicy; only PPO has a clip range.
        return "PPO" if "clip_range" in ck.data else "A2C"
    if not module and "policy_class" not in ck.data:
        raise CheckpointError(f"{ck.path}: not a stable-baselines3 checkpoint (its data has no `policy_class`)")
    raise CheckpointError(
        f"{ck.path}: cannot tell which algorithm saved it (policy from {module or 'an unknown module'}); "
        f"pass algorithm= one of {', '.join(sorted(READERS))}"
    )


def read_checkpoint(path: str | Path, algorithm: str | None = None) -> ActorSpec:
    """The deterministic actor of an SB3 checkpoint, read without unpickling anything.

    Raises:
        CheckpointError: not an SB3 checkpoint, a readable part missing (named), or a policy the piste
            actor format cannot represent.
        PisteIOError: the file cannot be read.
    """
    ck = open_checkpoint(path)
    algo = algorithm.upper() if algorithm else detect_algorithm(ck)
    reader = READERS.get(algo)
    if reader is None:
        raise CheckpointError(f"{ck.path}: algorithm {algorithm!r} is not one of {', '.join(sorted(READERS))}")
    return reader(ck)


# ---- readable parts ----------------------------------------------------------------------------

_NUMBER = re.compile(r"^[-+]?(inf|nan|\d+\.?\d*(e[-+]?\d+)?|\.\d+(e[-+]?\d+)?)$", re.IGNORECASE)


def _array(ck: Checkpoint, text: Any, name: str, n: int) -> np.ndarray:
    """A numpy array's str (`"[-1. -2.]"`, or one number for a uniform bound) as n float32 values."""
    if not isinstance(text, str) or "..." in text:
        raise CheckpointError(f"{ck.path}: the checkpoint's data has no readable `{name}` (got {str(text)[:60]!r})")
    items = text.replace("[", " ").replace("]", " ").split()
    if not items or not all(_NUMBER.match(t) for t in items):
        raise CheckpointError(f"{ck.path}: `{name}` is not a list of numbers: {text[:60]!r}")
    values = np.array([float(t) for t in items], np.float32)
    if len(values) == 1 and n > 1:
        values = np.full(n, values[0], np.float32)
    if len(values) != n:
        raise CheckpointError(f"{ck.path}: `{name}` has {len(values)} values for a space of {n}")
    return values


def _box(ck: Checkpoint, key: str) -> tuple[tuple[int, ...], str, dict[str, Any]]:
    space = ck.readable(key)
    if not isinstance(space, dict):
        raise CheckpointError(f"{ck.path}: the checkpoint's data has no readable `{key}`")
    kind = space.get(":type:")
    if kind != _BOX:
        raise CheckpointError(
            f"{ck.path}: {key} is {kind or 'of an unreadable type'}; the piste actor format needs a gymnasium Box"
        )
    shape = ck.readable("_shape", inside=key)
    dtype = ck.readable("dtype", inside=key)
    if not (isinstance(shape, list) and shape and all(isinstance(d, int) and 0 < d <= 1 << 20 for d in shape)):
        raise CheckpointError(f"{ck.path}: {key}._shape is not a list of positive sizes: {str(shape)[:60]}")
    if not isinstance(dtype, str):
        raise CheckpointError(f"{ck.path}: the checkpoint's data has no readable `{key}.dtype`")
    return tuple(shape), dtype, space


def _space_repr(shape: tuple[int, ...], dtype: str, low: np.ndarray, high: np.ndarray, space: dict[str, Any]) -> str:
    """As gymnasium prints a Box (`Box(-1.0, 1.0, (10,), float32)`), from the readable parts."""

    def one(v: np.ndarray, stored: Any) -> str:
        if isinstance(stored, str):
            return stored
        return str(v[0]) if np.all(v == v[0]) else str(v)

    return f"Box({one(low, space.get('low_repr'))}, {one(high, space.get('high_repr'))}, {shape}, {dtype})"


def _policy_kwargs(ck: Checkpoint) -> dict[str, Any]:
    kw = ck.readable("policy_kwargs", default={})
    if not isinstance(kw, dict):
        raise CheckpointError(f"{ck.path}: the checkpoint's data has no readable `policy_kwargs`")
    if ":serialized:" in kw and not any(not k.startswith(":") for k in kw):
        raise CheckpointError(f"{ck.path}: the checkpoint's data has no readable `policy_kwargs`")
    extractor = kw.get("features_extractor_class", _FLATTEN)
    if extractor != _FLATTEN:
        raise CheckpointError(
            f"{ck.path}: the policy uses the features extractor {extractor}; "
            "the piste actor format supports SB3's FlattenExtractor (the default for Box observations)"
        )
    return kw


def _activation(ck: Checkpoint, kw: dict[str, Any], default: str) -> tuple[str, tuple[int, tuple[float, ...]]]:
    text = kw.get("activation_fn", f"<class 'torch.nn.modules.activation.{default}'>")
    if text not in ACTIVATIONS:
        names = ", ".join(name for name, _ in ACTIVATIONS.values())
        raise CheckpointError(
            f"{ck.path}: the activation {text} is not one the piste actor format can represent (supported: {names})"
        )
    return ACTIVATIONS[text]


def _dense(ck: Checkpoint, prefix: str) -> tuple[int, tuple[Any, ...]]:
    w = ck.weights.get(f"{prefix}.weight")
    if w is None or w.ndim != 2:
        raise CheckpointError(f"{ck.path}: policy.pth has no Linear layer `{prefix}`")
    b = ck.weights.get(f"{prefix}.bias")
    b = np.zeros(w.shape[0]) if b is None else b
    if b.shape != (w.shape[0],):
        raise CheckpointError(f"{ck.path}: `{prefix}.bias` has shape {b.shape} for {w.shape[0]} outputs")
    return DENSE, (w, b)


def _mlp(
    ck: Checkpoint, prefix: str, act: tuple[int, tuple[float, ...]], *, last_linear: bool = False
) -> list[tuple[int, tuple[Any, ...]]]:
    """SB3's `create_mlp` Sequential under `prefix`: Linear layers at even indices, each followed by the
    activation (the last followed by nothing when `last_linear`, by the caller's op otherwise)."""
    pattern = re.compile(re.escape(prefix) + r"\.(\d+)\.(weight|bias)$")
    indices = sorted({int(m.group(1)) for k in ck.weights if (m := pattern.match(k))})
    if indices != list(range(0, 2 * len(indices), 2)):
        raise CheckpointError(f"{ck.path}: `{prefix}` holds layers {indices}, not SB3's Linear/activation MLP")
    ops: list[tuple[int, tuple[Any, ...]]] = []
    for n, i in enumerate(indices):
        ops.append(_dense(ck, f"{prefix}.{i}"))
        if not (last_linear and n == len(indices) - 1):
            ops.append(act)
    return ops


def _unexpected(ck: Checkpoint, prefixes: tuple[str, ...], used: tuple[str, ...]) -> None:
    """Refuses weights of the actor that this reader would not use (a layer it does not know)."""
    for k in ck.weights:
        if k.startswith(prefixes) and not k.startswith(used):
            raise CheckpointError(f"{ck.path}: policy.pth holds `{k}`, a layer the piste actor format cannot represent")


def _spaces(ck: Checkpoint) -> tuple[int, np.ndarray, np.ndarray, str, str]:
    oshape, odtype, ospace = _box(ck, "observation_space")
    if len(oshape) == 3 and odtype == "uint8":
        raise CheckpointError(f"{ck.path}: an image observation space {oshape}; piste observations are vectors")
    ashape, adtype, aspace = _box(ck, "action_space")
    if len(ashape) != 1:
        raise CheckpointError(f"{ck.path}: the action space has shape {ashape}; piste needs a one-dimensional Box")
    obs_dim = int(np.prod(oshape))
    low = _array(ck, ck.readable("low", inside="action_space"), "action_space.low", ashape[0])
    high = _array(ck, ck.readable("high", inside="action_space"), "action_space.high", ashape[0])
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise CheckpointError(f"{ck.path}: the action space is unbounded; SB3's clip and scale need finite bounds")
    olow = _array(ck, ck.readable("low", inside="observation_space"), "observation_space.low", obs_dim)
    ohigh = _array(ck, ck.readable("high", inside="observation_space"), "observation_space.high", obs_dim)
    return (
        obs_dim,
        low,
        high,
        _space_repr(oshape, odtype, olow, ohigh, ospace),
        _space_repr(ashape, adtype, low, high, aspace),
    )


def _spec(
    ck: Checkpoint, algo: str, ops: list[tuple[int, tuple[Any, ...]]], squash: bool, facts: dict[str, Any]
) -> ActorSpec:
    obs_dim, low, high, obs_repr, act_repr = _spaces(ck)
    return ActorSpec(algo, ops, obs_dim, low, high, UNSCALE if squash else CLIP, obs_repr, act_repr, facts)


def _flag(ck: Checkpoint, value: Any, name: str) -> bool:
    if not isinstance(value, bool):
        raise CheckpointError(f"{ck.path}: the checkpoint's data has no readable `{name}` (got {str(value)[:40]!r})")
    return value


def _hidden(ops: list[tuple[int, tuple[Any, ...]]]) -> list[int]:
    return [int(args[0].shape[0]) for tag, args in ops if tag == DENSE][:-1]


def _read_actor_critic(algo: str) -> Reader:
    def read(ck: Checkpoint) -> ActorSpec:
        kw = _policy_kwargs(ck)
        name, act = _activation(ck, kw, "Tanh")
        use_sde = _flag(ck, ck.readable("use_sde", default=False), "use_sde")
        squash = _flag(ck, kw.get("squash_output", False), "policy_kwargs.squash_output")
        # predict: mean of the Gaussian = action_net(policy_net(obs)); gSDE with squash_output adds tanh.
        ops = _mlp(ck, "mlp_extractor.policy_net", act) + [_dense(ck, "action_net")]
        _unexpected(
            ck,
            ("mlp_extractor.policy_net", "action_net", "features_extractor", "pi_features_extractor"),
            ("mlp_extractor.policy_net", "action_net"),
        )
        if use_sde and squash:
            ops.append((TANH, ()))
        facts = {
            "policy_class": "ActorCriticPolicy",
            "squash_output": squash,
            "net_arch": _hidden(ops),
            "activation_fn": name,
            "use_sde": use_sde,
        }
        spec = _spec(ck, algo, ops, squash, facts)
        log_std = ck.weights.get("log_std")
        # DiagGaussianDistribution: a state-independent log_std per action (gSDE's noise is not).
        if not use_sde and not squash and log_std is not None and log_std.shape == (len(spec.low),):
            spec.distribution = ("gaussian", log_std)
        return spec

    return read


def _read_sac(ck: Checkpoint) -> ActorSpec:
    kw = _policy_kwargs(ck)
    name, act = _activation(ck, kw, "ReLU")
    use_sde = _flag(ck, ck.readable("use_sde", default=False), "use_sde")
    latent = _mlp(ck, "actor.latent_pi", act)
    # With gSDE and clip_mean > 0, mu is Sequential(Linear, Hardtanh(-clip_mean, clip_mean)).
    clip = kw.get("clip_mean", 2.0)
    if not isinstance(clip, (int, float)) or isinstance(clip, bool) or not np.isfinite(clip):
        raise CheckpointError(f"{ck.path}: the checkpoint's data has no readable `policy_kwargs.clip_mean`")
    if use_sde and clip > 0:
        mu = [_dense(ck, "actor.mu.0"), (CLAMP, (-float(clip), float(clip)))]
        used: tuple[str, ...] = ("actor.latent_pi", "actor.mu.0.", "actor.log_std")
    else:
        mu = [_dense(ck, "actor.mu")]
        used = ("actor.latent_pi", "actor.mu.weight", "actor.mu.bias", "actor.log_std")
    _unexpected(ck, ("actor.",), used)
    ops = latent + mu + [(TANH, ())]
    facts = {
        "policy_class": "SACPolicy",
        "squash_output": True,
        "net_arch": _hidden(latent + mu),
        "activation_fn": name,
        "use_sde": use_sde,
    }
    spec = _spec(ck, "SAC", ops, True, facts)
    if not use_sde:
        # SquashedDiagGaussianDistribution: log_std = clamp(log_std(latent), LOG_STD_MIN, LOG_STD_MAX).
        _, (w, b) = _dense(ck, "actor.log_std")
        spec.distribution = ("squashed_gaussian", len(latent), (w, b), (-20.0, 2.0))
    return spec


def _read_td3(algo: str) -> Reader:
    def read(ck: Checkpoint) -> ActorSpec:
        kw = _policy_kwargs(ck)
        name, act = _activation(ck, kw, "ReLU")
        # predict: mu(features), create_mlp(..., squash_output=True): [Linear, act]* Linear, Tanh.
        ops = _mlp(ck, "actor.mu", act, last_linear=True) + [(TANH, ())]
        _unexpected(ck, ("actor.",), ("actor.mu.",))
        facts = {"policy_class": "TD3Policy", "squash_output": True, "net_arch": _hidden(ops), "activation_fn": name}
        return _spec(ck, algo, ops, True, facts)

    return read


for _algo in ("PPO", "A2C"):
    register_reader(_algo, _read_actor_critic(_algo))
register_reader("SAC", _read_sac)
for _algo in ("TD3", "DDPG"):
    register_reader(_algo, _read_td3(_algo))
