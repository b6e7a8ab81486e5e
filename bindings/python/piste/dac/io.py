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
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from piste.errors import CheckpointError, PisteIOError
from piste.files import ZIP_TIME, deterministic_zip, write_atomically

MEMBER = "dac.json"
FORMAT, VERSION = "piste-dac", 1
MAX_CHECKPOINT_BYTES = 1 << 30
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


def _read_bytes(path: Any) -> tuple[bytes, str]:
    if hasattr(path, "read"):
        return path.read(), "<file object>"
    p = Path(path)
    if not p.exists() and p.suffix != ".zip" and p.with_suffix(".zip").exists():
        p = p.with_suffix(".zip")
    try:
        if p.stat().st_size > MAX_CHECKPOINT_BYTES:
            raise CheckpointError(f"{p}: {p.stat().st_size} bytes is more than a DAC checkpoint may hold")
        return p.read_bytes(), str(p)
    except OSError as e:
        raise PisteIOError(f"{p}: {e.strerror or e}") from e


def _need(cond: bool, where: str, what: str) -> None:
    if not cond:
        raise CheckpointError(f"{where}: {MEMBER}: {what}")


def _number(d: dict[str, Any], key: str, where: str, kind: type = float) -> Any:
    v: Any = d.get(key)  # a JSON value
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and (kind is float or float(v).is_integer())
    _need(ok and np.isfinite(v), where, f"`{key}` must be a finite {'integer' if kind is int else 'number'}, not {v!r}")
    return kind(v)


def _box(d: Any, key: str, where: str) -> Any:
    from gymnasium import spaces

    _need(isinstance(d, dict), where, f"`{key}` must be an object")
    shape = d.get("shape")
    _need(
        isinstance(shape, list) and len(shape) == 1 and isinstance(shape[0], int) and 1 <= shape[0] <= 8192,
        where,
        f"`{key}.shape` must be [n] with 1 <= n <= 8192, not {shape!r}",
    )
    low, high = d.get("low"), d.get("high")
    ok = all(
        isinstance(v, list)
        and len(v) == shape[0]
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        for v in (low, high)
    )
    _need(ok, where, f"`{key}.low` and `.high` must be lists of {shape[0]} numbers")
    _need(d.get("dtype") == "float32", where, f"`{key}.dtype` must be float32, not {d.get('dtype')!r}")
    lo, hi = np.asarray(low, np.float32), np.asarray(high, np.float32)
    _need(
        not (np.isnan(lo).any() or np.isnan(hi).any()) and bool(np.all(lo <= hi)),
        where,
        f"`{key}` has empty or NaN bounds",
    )
    return spaces.Box(lo, hi, (shape[0],), np.float32)


def read_dac(path: Any) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any] | None]:
    """The checkpoint's `dac.json` (checked), its policy weights and its optimizer state, read without
    unpickling. The function piste's checkpoint loader dispatches DAC checkpoints to.

    Raises:
        CheckpointError: not a DAC checkpoint, or a damaged or inconsistent one.
        PisteIOError: the file cannot be read.
    """
    import torch

    raw, where = _read_bytes(path)
    try:
        z = zipfile.ZipFile(io.BytesIO(raw))
        names = set(z.namelist())
        _need(MEMBER in names, where, "missing: not a DAC checkpoint (saved by piste.dac.DAC.save)")
        _need("policy.pth" in names, where, "the checkpoint has no policy.pth (its weights)")
        meta_raw = z.read(MEMBER)
        pth = z.read("policy.pth")
        opt = z.read("policy.optimizer.pth") if "policy.optimizer.pth" in names else None
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError, KeyError) as e:
        raise CheckpointError(f"{where}: not a readable zip checkpoint ({e})") from None
    except OSError as e:  # a CRC or decompression failure inside the zip
        raise CheckpointError(f"{where}: a damaged zip checkpoint ({e})") from None
    try:
        meta = json.loads(meta_raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CheckpointError(f"{where}: {MEMBER} is not valid JSON: {e}") from None
    _need(isinstance(meta, dict), where, "not a JSON object")
    _need(meta.get("format") == FORMAT, where, f"`format` is {meta.get('format')!r}, not {FORMAT!r}")
    _need(meta.get("version") == VERSION, where, f"version {meta.get('version')!r}; this piste reads version {VERSION}")
    for section in ("hyperparameters", "policy", "learning_rate"):
        _need(isinstance(meta.get(section), dict), where, f"`{section}` must be an object")
    try:
        weights = torch.load(io.BytesIO(pth), map_location="cpu", weights_only=True)
        optim = torch.load(io.BytesIO(opt), map_location="cpu", weights_only=True) if opt is not None else None
    except Exception as e:  # noqa: BLE001 (torch raises UnpicklingError, RuntimeError, EOFError, ... for bad bytes)
        raise CheckpointError(f"{where}: policy.pth cannot be read as weights only ({type(e).__name__}: {e})") from None
    _need(
        isinstance(weights, dict) and all(isinstance(v, torch.Tensor) for v in weights.values()),
        where,
        "policy.pth is not a dict of tensors",
    )
    return meta, weights, optim


@dataclass
class DACFile:
    """A DAC checkpoint as read and checked: everything `piste.dac.DAC.load` builds a model from."""

    where: str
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
    n_envs: Any
    num_timesteps: int
    n_updates: int
    weights: dict[str, Any]
    optimizer: dict[str, Any] | None


def read_dac_file(path: Any) -> DACFile:
    """`read_dac`, with every value a model is built from checked (`DAC.load` builds it).

    Raises:
        CheckpointError, PisteIOError: as `read_dac`, and values out of their ranges.
    """
    from piste.dac.policy import ACTIVATIONS

    meta, weights, optim = read_dac(path)
    where = str(path) if not hasattr(path, "read") else "<file object>"
    hp, pk, lr = meta["hyperparameters"], meta["policy"], meta["learning_rate"]
    ints = ("n_steps", "batch_size", "n_epochs", "num_options")
    kwargs = {k: _number(hp, k, where, int if k in ints else float) for k in HYPERPARAMETERS if k != "seed"}
    seed = hp.get("seed")
    _need(
        seed is None or (isinstance(seed, int) and not isinstance(seed, bool)),
        where,
        "`seed` must be an integer or null",
    )
    arch = pk.get("net_arch")
    _need(
        isinstance(arch, list) and 0 < len(arch) <= 16 and all(isinstance(w, int) and 0 < w <= 8192 for w in arch),
        where,
        f"`policy.net_arch` must be a list of layer widths, not {arch!r}",
    )
    _need(
        pk.get("activation_fn") in ACTIVATIONS, where, f"`policy.activation_fn` must be one of {', '.join(ACTIVATIONS)}"
    )
    _need(1 <= kwargs["num_options"] <= 64, where, "`num_options` must be 1 to 64")
    if lr.get("kind") == "two_stage":
        rate = {"kind": "two_stage", **{k: _number(lr, k, where) for k in ("start", "peak", "end", "warmup")}}
    else:
        _need(
            lr.get("kind") == "constant",
            where,
            f"`learning_rate.kind` must be two_stage or constant, not {lr.get('kind')!r}",
        )
        rate = {"kind": "constant", "value": _number(lr, "value", where)}
    obs_space = _box(meta.get("observation_space"), "observation_space", where)
    box = _box(meta.get("action_space"), "action_space", where)
    _need(bool(np.all(np.isfinite(box.low)) and np.all(np.isfinite(box.high))), where, "`action_space` must be bounded")
    return DACFile(
        where=where,
        hyperparameters=kwargs,
        seed=seed,
        learning_rate=rate,
        policy_kwargs={
            "net_arch": arch,
            "activation_fn": pk["activation_fn"],
            "obs_clip": _number(pk, "obs_clip", where),
            "adam_eps": _number(pk, "adam_eps", where),
        },
        observation_space=obs_space,
        action_space=box,
        n_envs=meta.get("n_envs", 1),
        num_timesteps=_number(meta, "num_timesteps", where, int),
        n_updates=_number(meta, "n_updates", where, int),
        weights=weights,
        optimizer=optim,
    )
