"""DAC checkpoints: an SB3-style zip (SB3's own members, so SB3 tools list and inspect it) plus
`dac.json`, a readable description of everything a load needs besides the weights. Loading reads only
`dac.json` (JSON) and `policy.pth` / `policy.optimizer.pth` (`torch.load(weights_only=True)`): nothing is
unpickled, so a checkpoint from elsewhere cannot run code. This module reads and writes the files;
`piste.dac.DAC.load` builds the model from what `read_dac_file` read, as SB3's `load` does.

`dac.json` (keys): `format` ("piste-dac"), `version` (1), `algorithm` ("DAC"), `hyperparameters`
(the constructor's numbers), `learning_rate` (`{"kind": "two_stage", ...}` or `{"kind": "constant",
"value": x}`), `policy` (`net_arch`, `activation_fn`, `num_options`, `obs_clip`, `adam_eps`),
`observation_space` / `action_space` (`shape`, `dtype`, `low`, `high` as lists; infinities as JSON's
`Infinity`), `num_timesteps`, `n_updates`, `n_envs`.
"""

from __future__ import annotations

import io
import json
import math
import os
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from piste.errors import CheckpointError, PisteIOError
from piste.files import ZIP_TIME, deterministic_zip, read_member, write_atomically
from piste.limits import MAX_ENVS, MAX_PARAMETERS, MAX_STEPS

MEMBER = "dac.json"
FORMAT, VERSION = "piste-dac", 1
MAX_CHECKPOINT_BYTES = 1 << 30
#: `dac.json` unpacked: piste writes about 3 KB (an observation of MAX_SPACE bounds takes under 1 MB).
MAX_JSON_BYTES = 4 << 20
#: A space's size, a body's depth and width, the options: far past the authors' (60, 10, (64, 64), 4).
MAX_SPACE, MAX_LAYERS, MAX_WIDTH, MAX_OPTIONS = 8192, 16, 8192, 64
#: Passes over each rollout (the authors make 5; each pass is a full one).
MAX_EPOCHS = 10_000
#: SB3 seeds numpy with the model's seed, and numpy takes [0, 2**32).
SEED_LIMIT = 2**32
#: The step and update counters: 64-bit, as SB3's logger and piste's run files count them.
MAX_COUNT = 2**63 - 1
F32_MAX = float(np.finfo(np.float32).max)
#: The least positive learning rate (float32's smallest normal number): a schedule divides by its rates.
F32_TINY = float(np.finfo(np.float32).tiny)
HYPERPARAMETERS = (
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "clip_range",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "num_options",
    "seed",
)


def _space(s: Any) -> dict[str, Any]:
    return {
        "shape": [int(v) for v in s.shape],
        "dtype": str(s.dtype),
        "low": np.asarray(s.low, np.float64).ravel().tolist(),
        "high": np.asarray(s.high, np.float64).ravel().tolist(),
    }


def _lr(model: Any) -> dict[str, Any]:
    lr = model.learning_rate
    if hasattr(lr, "describe"):
        return lr.describe()
    if isinstance(lr, (int, float)):
        return {"kind": "constant", "value": float(lr)}
    return {
        "kind": "constant",
        "value": float(model.lr_schedule(1.0)),
        "note": "a callable schedule, saved as its first value",
    }


def describe(model: Any) -> dict[str, Any]:
    pol = model.policy
    return {
        "format": FORMAT,
        "version": VERSION,
        "algorithm": "DAC",
        "hyperparameters": {k: getattr(model, k) for k in HYPERPARAMETERS},
        "learning_rate": _lr(model),
        "policy": {
            "net_arch": list(pol.net_arch),
            "activation_fn": pol.activation_fn.__name__,
            "num_options": pol.num_options,
            "obs_clip": pol.obs_clip,
            "adam_eps": pol.adam_eps,
        },
        "observation_space": _space(model.observation_space),
        "action_space": _space(model.action_space),
        "num_timesteps": int(model.num_timesteps),
        "n_updates": int(model._n_updates),
        "n_envs": int(model.n_envs),
    }


def save_dac(model: Any, path: Any, exclude: Any = None, include: Any = None) -> None:
    """SB3's zip with `dac.json` added, re-packed deterministically (`piste.files.deterministic_zip`):
    the same weights and state give the same bytes. `path`: a file name (".zip" added when missing, as
    SB3 does) or a writable binary file object."""
    buf = io.BytesIO()
    model._sb3_save(buf, exclude=exclude, include=include)
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(buf.getvalue())) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            dst.writestr(info.filename, src.read(info.filename))
        dst.writestr(zipfile.ZipInfo(MEMBER, date_time=ZIP_TIME), json.dumps(describe(model), indent=2, sort_keys=True))
    data = deterministic_zip(out.getvalue())
    if hasattr(path, "write"):
        path.write(data)
        return
    p = Path(path)
    if p.suffix != ".zip":
        p = p.with_suffix(".zip")
    try:
        write_atomically(p, data)
    except OSError as e:
        raise PisteIOError(f"{p}: {e.strerror or e}") from e


def is_dac_checkpoint(path: str | os.PathLike[str]) -> bool:
    """Whether `path` is a zip holding a `dac.json` member (what the checkpoint loader dispatches on)."""
    try:
        with zipfile.ZipFile(path) as z:
            return MEMBER in z.namelist()
    except (OSError, zipfile.BadZipFile, ValueError):
        return False


def _open(path: Any) -> tuple[zipfile.ZipFile, str]:
    """The checkpoint as an open zip (its members unread), and the name errors give it."""
    if hasattr(path, "read"):
        where = "<file object>"
        raw = path.read(MAX_CHECKPOINT_BYTES + 1)
        if len(raw) > MAX_CHECKPOINT_BYTES:
            raise CheckpointError(
                f"{where}: more than {MAX_CHECKPOINT_BYTES} bytes, more than a DAC checkpoint may hold"
            )
        source: Any = io.BytesIO(raw)
    else:
        p = Path(path)
        if not p.exists() and p.suffix != ".zip" and p.with_suffix(".zip").exists():
            p = p.with_suffix(".zip")
        where = source = str(p)
        try:
            size = p.stat().st_size
        except OSError as e:
            raise PisteIOError(f"{p}: {e.strerror or e}") from e
        if size > MAX_CHECKPOINT_BYTES:
            raise CheckpointError(f"{p}: {size} bytes is more than a DAC checkpoint may hold ({MAX_CHECKPOINT_BYTES})")
    try:
        return zipfile.ZipFile(source), where
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError) as e:
        raise CheckpointError(f"{where}: not a readable zip checkpoint ({e})") from None
    except OSError as e:
        raise PisteIOError(f"{where}: {e.strerror or e}") from e


def _need(cond: bool, where: str, what: str) -> None:
    if not cond:
        raise CheckpointError(f"{where}: {MEMBER}: {what}")


def _shown(v: Any) -> str:
    """A JSON value as an error shows it: a number of hundreds of digits is shortened."""
    r = repr(v)
    return r if len(r) <= 40 else f"{r[:20]}...({len(r)} characters)"


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(
    d: dict[str, Any],
    key: str,
    where: str,
    kind: type = float,
    low: float | None = None,
    high: float | None = None,
    what: str = "",
) -> Any:
    """`d[key]`, a finite number (a whole one for `kind` int) in [low, high]. Compared before any
    conversion: JSON's integers have no size, and 10**400 overflows a float."""
    v: Any = d.get(key)  # a JSON value
    ok = _is_number(v) and (isinstance(v, int) or math.isfinite(v))
    if kind is int:
        ok = ok and (isinstance(v, int) or float(v).is_integer())
    else:
        ok = ok and abs(v) <= sys.float_info.max
    _need(ok, where, f"`{key}` must be a finite {'integer' if kind is int else 'number'}, not {_shown(v)}")
    if low is not None:
        _need(v >= low, where, f"`{key}` = {_shown(v)} is below its least value, {low}")
    if high is not None:
        _need(v <= high, where, f"`{key}` = {_shown(v)} is above the limit of {high}{what}")
    return kind(v)


def _bound(x: Any) -> bool:
    """A space's bound: a number within float32's range (a larger one would silently become
    infinite), or an infinity."""
    if not _is_number(x):
        return False
    if isinstance(x, float) and math.isinf(x):
        return True
    return abs(x) <= F32_MAX  # False for NaN; exact for integers of any size


def _box(d: Any, key: str, where: str) -> Any:
    from gymnasium import spaces

    _need(isinstance(d, dict), where, f"`{key}` must be an object")
    shape = d.get("shape")
    _need(
        isinstance(shape, list) and len(shape) == 1 and isinstance(shape[0], int) and 1 <= shape[0] <= MAX_SPACE,
        where,
        f"`{key}.shape` must be [n] with 1 <= n <= {MAX_SPACE}, not {_shown(shape)}",
    )
    low, high = d.get("low"), d.get("high")
    ok = all(isinstance(v, list) and len(v) == shape[0] and all(_bound(x) for x in v) for v in (low, high))
    _need(
        ok,
        where,
        f"`{key}.low` and `.high` must be lists of {shape[0]} numbers, each an infinity or within "
        f"float32's range (at most {F32_MAX:.4g} in size)",
    )
    _need(d.get("dtype") == "float32", where, f"`{key}.dtype` must be float32, not {_shown(d.get('dtype'))}")
    lo, hi = np.asarray(low, np.float64).astype(np.float32), np.asarray(high, np.float64).astype(np.float32)
    _need(bool(np.all(lo <= hi)), where, f"`{key}` has empty bounds (a low above its high)")
    return spaces.Box(lo, hi, (shape[0],), np.float32)


def _json(raw: bytes, where: str) -> dict[str, Any]:
    try:
        meta = json.loads(raw.decode("utf-8"))
    except RecursionError:
        raise CheckpointError(
            f"{where}: {MEMBER} nests deeper than Python's JSON reader goes (about {sys.getrecursionlimit()} "
            "levels; piste's nests 3)"
        ) from None
    except (UnicodeDecodeError, ValueError) as e:  # ValueError: JSONDecodeError, and integers past 4300 digits
        raise CheckpointError(f"{where}: {MEMBER} is not valid JSON: {e}") from None
    _need(isinstance(meta, dict), where, "not a JSON object")
    _need(meta.get("format") == FORMAT, where, f"`format` is {_shown(meta.get('format'))}, not {FORMAT!r}")
    _need(
        meta.get("version") == VERSION,
        where,
        f"version {_shown(meta.get('version'))}; this piste reads version {VERSION}",
    )
    for section in ("hyperparameters", "policy", "learning_rate"):
        _need(isinstance(meta.get(section), dict), where, f"`{section}` must be an object")
    return meta


def _weights(z: zipfile.ZipFile, member: str, cap: int, where: str) -> Any:
    """A `.pth` member through `torch.load(weights_only=True)`, at most `cap` bytes of it unpacked."""
    import torch

    raw = read_member(z, member, cap, where)
    try:
        return torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 (torch raises UnpicklingError, RuntimeError, EOFError, ... for bad bytes)
        raise CheckpointError(f"{where}: {member} cannot be read as weights only ({type(e).__name__}: {e})") from None


def _fit(weights: Any, shapes: dict[str, tuple[int, ...]], where: str) -> None:
    """The weights name every entry of the network `dac.json` describes, each with its shape."""
    import torch

    _need(
        isinstance(weights, dict) and all(isinstance(v, torch.Tensor) for v in weights.values()),
        where,
        "policy.pth is not a dict of tensors",
    )
    missing, extra = [k for k in shapes if k not in weights], [k for k in weights if k not in shapes]
    if missing or extra:
        raise CheckpointError(
            f"{where}: the weights do not fit the network {MEMBER} describes: policy.pth lacks "
            f"{_shown(missing[:3])} and has {_shown(extra[:3])} besides"
        )
    for name, shape in shapes.items():
        if tuple(weights[name].shape) != shape:
            raise CheckpointError(
                f"{where}: the weights do not fit the network {MEMBER} describes: policy.pth's `{name}` is "
                f"{tuple(weights[name].shape)}, the network's is {shape}"
            )


def _fit_optimizer(optim: Any, shapes: dict[str, tuple[int, ...]], where: str) -> None:
    """Adam's state names parameters by their index in the policy's order (the state dict's, buffers
    left out); each moment it holds has its parameter's shape, or the first step after loading fails."""
    import torch

    params = [(n, s) for n, s in shapes.items() if not n.startswith(("act_", "obs_"))]
    state: Any = optim.get("state") if isinstance(optim, dict) else None
    _need(
        isinstance(state, dict) and isinstance(optim.get("param_groups"), list),
        where,
        "policy.optimizer.pth is not an optimizer's state dict (no `state` and `param_groups`)",
    )
    for i, moments in state.items():
        _need(
            isinstance(i, int) and 0 <= i < len(params) and isinstance(moments, dict),
            where,
            f"policy.optimizer.pth holds a state for parameter {_shown(i)}; the network has {len(params)}",
        )
        name, shape = params[i]
        for k, v in moments.items():
            if isinstance(v, torch.Tensor) and v.dim() > 0 and tuple(v.shape) != shape:
                raise CheckpointError(
                    f"{where}: the optimizer's state does not fit the network {MEMBER} describes: its `{k}` "
                    f"for `{name}` is {tuple(v.shape)}, the parameter's is {shape}"
                )


def read_dac(path: Any) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any] | None]:
    """The checkpoint's `dac.json`, its policy weights and its optimizer state, read without unpickling
    and checked as `read_dac_file` checks them.

    Raises:
        CheckpointError: not a DAC checkpoint, or a damaged or inconsistent one.
        PisteIOError: the file cannot be read.
    """
    f = read_dac_file(path)
    return f.meta, f.weights, f.optimizer


@dataclass
class DACFile:
    """A DAC checkpoint as read and checked: everything `piste.dac.DAC.load` builds a model from."""

    where: str
    meta: dict[str, Any]
    #: The constructor's numbers (`HYPERPARAMETERS` but the seed) and the seed.
    hyperparameters: dict[str, Any]
    seed: int | None
    #: {"kind": "two_stage", "start", "peak", "end", "warmup"} or {"kind": "constant", "value"}, numbers checked.
    learning_rate: dict[str, Any]
    #: net_arch, activation_fn, obs_clip, adam_eps.
    policy_kwargs: dict[str, Any]
    observation_space: Any
    action_space: Any
    #: As the file says (`DAC.load` uses the env's count when it is given one).
    n_envs: int
    num_timesteps: int
    n_updates: int
    weights: dict[str, Any]
    optimizer: dict[str, Any] | None


def _hyperparameters(hp: dict[str, Any], where: str) -> dict[str, Any]:
    ranges: dict[str, tuple[type, float | None, float | None, str]] = {
        "n_steps": (int, 1, MAX_STEPS, " steps"),
        "batch_size": (int, 1, MAX_STEPS, " steps"),
        "n_epochs": (int, 1, MAX_EPOCHS, " epochs"),
        "num_options": (int, 1, MAX_OPTIONS, " options"),
    }
    return {k: _number(hp, k, where, *ranges.get(k, (float, None, None, ""))) for k in HYPERPARAMETERS if k != "seed"}


def _learning_rate(lr: dict[str, Any], where: str) -> dict[str, Any]:
    """The schedule's numbers, each where `TwoStageLR` and Adam take it (positive rates, a warm-up
    fraction below 1: the second stage divides by what is left of it)."""
    if lr.get("kind") == "two_stage":
        rates = {k: _number(lr, k, where, float, F32_TINY) for k in ("start", "peak", "end")}
        warmup = _number(lr, "warmup", where, float, 0.0)
        _need(warmup < 1.0, where, f"`warmup` = {warmup} must be below 1 (a fraction of the training)")
        return {"kind": "two_stage", **rates, "warmup": warmup}
    _need(
        lr.get("kind") == "constant",
        where,
        f"`learning_rate.kind` must be two_stage or constant, not {_shown(lr.get('kind'))}",
    )
    return {"kind": "constant", "value": _number(lr, "value", where, float, 0.0)}


def read_dac_file(path: Any) -> DACFile:
    """A DAC checkpoint read and checked before anything is built from it: `dac.json` (at most
    `MAX_JSON_BYTES` unpacked) and every value in it within its range, the network it describes within
    `piste.limits.MAX_PARAMETERS` weights, and `policy.pth` (at most the bytes those weights take)
    holding exactly that network's entries and shapes. `DAC.load` builds the model from it.

    Raises:
        CheckpointError: not a DAC checkpoint, a damaged or inconsistent one, or values out of their ranges.
        PisteIOError: the file cannot be read.
    """
    from piste.dac.policy import ACTIVATIONS, state_shapes

    z, where = _open(path)
    with z:
        names = set(z.namelist())
        _need(MEMBER in names, where, "missing: not a DAC checkpoint (saved by piste.dac.DAC.save)")
        _need("policy.pth" in names, where, "the checkpoint has no policy.pth (its weights)")
        meta = _json(read_member(z, MEMBER, MAX_JSON_BYTES, where), where)
        hp, pk = meta["hyperparameters"], meta["policy"]
        kwargs = _hyperparameters(hp, where)
        seed = hp.get("seed")
        _need(
            seed is None or (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < SEED_LIMIT),
            where,
            f"`seed` must be null or an integer in [0, 2**32) (what SB3 seeds numpy with), not {_shown(seed)}",
        )
        arch = pk.get("net_arch")
        _need(
            isinstance(arch, list)
            and 0 < len(arch) <= MAX_LAYERS
            and all(isinstance(w, int) and not isinstance(w, bool) and 0 < w <= MAX_WIDTH for w in arch),
            where,
            f"`policy.net_arch` must be a list of 1 to {MAX_LAYERS} layer widths of 1 to {MAX_WIDTH}, "
            f"not {_shown(arch)}",
        )
        _need(
            isinstance(pk.get("activation_fn"), str) and pk["activation_fn"] in ACTIVATIONS,  # a list is unhashable
            where,
            f"`policy.activation_fn` must be one of {', '.join(ACTIVATIONS)}",
        )
        rate = _learning_rate(meta["learning_rate"], where)
        obs_space = _box(meta.get("observation_space"), "observation_space", where)
        box = _box(meta.get("action_space"), "action_space", where)
        _need(
            bool(np.all(np.isfinite(box.low)) and np.all(np.isfinite(box.high))),
            where,
            "`action_space` must be bounded",
        )
        policy_kwargs = {
            "net_arch": arch,
            "activation_fn": pk["activation_fn"],
            "obs_clip": _number(pk, "obs_clip", where, float, 0.0),
            "adam_eps": _number(pk, "adam_eps", where, float, 0.0),
        }
        n_envs = _number({"n_envs": 1, **meta}, "n_envs", where, int, 1, MAX_ENVS, " envs per batch")
        counters = {k: _number(meta, k, where, int, 0, MAX_COUNT) for k in ("num_timesteps", "n_updates")}
        # The network's size from dac.json alone, before policy.pth is unpacked or any module is built.
        n_obs, n_act, k = obs_space.shape[0], box.shape[0], kwargs["num_options"]
        shapes = state_shapes(n_obs, n_act, arch, k)
        n_weights = sum(math.prod(s) for s in shapes.values())
        _need(
            n_weights <= MAX_PARAMETERS,
            where,
            f"`policy` (net_arch {_shown(arch)}, {k} options, {n_obs} observations, {n_act} actions) has "
            f"{n_weights} weights; the limit is {MAX_PARAMETERS}",
        )
        # torch.save's zip: each tensor's bytes (float64 at most) and a few hundred bytes of names and headers.
        cap = 8 * n_weights + 4096 * len(shapes) + (1 << 20)
        weights = _weights(z, "policy.pth", cap, where)
        _fit(weights, shapes, where)
        # Adam's state: two moments per weight and a step count per tensor.
        optim = _weights(z, "policy.optimizer.pth", 3 * cap, where) if "policy.optimizer.pth" in names else None
        if optim is not None:
            _fit_optimizer(optim, shapes, where)
    return DACFile(
        where=where,
        meta=meta,
        hyperparameters=kwargs,
        seed=seed,
        learning_rate=rate,
        policy_kwargs=policy_kwargs,
        observation_space=obs_space,
        action_space=box,
        n_envs=n_envs,
        num_timesteps=counters["num_timesteps"],
        n_updates=counters["n_updates"],
        weights=weights,
        optimizer=optim,
    )
