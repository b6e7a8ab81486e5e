"""An SB3 checkpoint of a run loaded for `--resume` without unpickling anything it holds.

SB3's `load` unpickles every `data` entry it finds as `{":serialized:": ...}` (cloudpickle), so a
crafted run folder would run code on resume. Here `data` is read as JSON through piste's checkpoint
reader (`piste.players.checkpoint_reader.read_data`, size-capped) and every pickled entry is replaced
before SB3 sees the zip: SB3 gets a copy whose `data` holds no pickle at all, and `custom_objects`
with piste's own value for each replaced key (SB3 uses a custom object instead of decoding the
entry). The weights (`policy.pth`, `policy.optimizer.pth`, `pytorch_variables.pth`) SB3 reads with
`torch.load(weights_only=True)`: tensors only.

Where each replaced value comes from (`SOURCES`):
- "scenario": the value a learner made from the run's scenario holds (spaces, policy class and
  keyword arguments, buffer classes, clip ranges, `train_freq`): what the pickle held, as the
  scenario given to `--resume` is refused unless it means the same as the run's;
- "schedule": the runner's learning-rate schedule (piste drives it, so it is never read back);
- "reset": None (the last observations: every segment starts by resetting its envs);
- "state": the resume state file, which keeps these as JSON (`ep_info_buffer`, `ep_success_buffer`).
A pickled entry under any other key is refused, naming it.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from piste.errors import CheckpointError
from piste.files import ZIP_TIME
from piste.players.checkpoint_reader import MAX_POLICY_BYTES, read_data

#: Each key SB3 pickles into `data`, and where piste takes its value from instead.
SOURCES: dict[str, str] = {
    "policy_class": "scenario",
    "policy_kwargs": "scenario",
    "observation_space": "scenario",
    "action_space": "scenario",
    "rollout_buffer_class": "scenario",
    "rollout_buffer_kwargs": "scenario",
    "replay_buffer_class": "scenario",
    "replay_buffer_kwargs": "scenario",
    "train_freq": "scenario",
    "clip_range": "scenario",
    "clip_range_vf": "scenario",
    "action_noise": "scenario",
    "target_entropy": "scenario",
    "learning_rate": "schedule",
    "lr_schedule": "schedule",
    "_last_obs": "reset",
    "_last_episode_starts": "reset",
    "_last_original_obs": "reset",
    "ep_info_buffer": "state",
    "ep_success_buffer": "state",
}
#: The keys the resume state file keeps for SB3 (values SB3 pickles but piste cannot derive).
STATE_KEYS = tuple(k for k, v in SOURCES.items() if v == "state")


def _pickled(value: Any) -> bool:
    return isinstance(value, dict) and ":serialized:" in value


def episode_buffers(model: Any) -> dict[str, list[dict[str, Any]]]:
    """The model's episode-info buffers as JSON values, for the resume state file."""
    out: dict[str, list[dict[str, Any]]] = {}
    for key in STATE_KEYS:
        buf = getattr(model, key, None)
        if buf is not None:
            out[key] = [dict(e) if isinstance(e, dict) else e for e in buf]
    return out


def action_rng(model: Any) -> dict[str, Any] | None:
    """The state of the model's action space's generator (None: never seeded), for the state file:
    SB3 pickles the space with it, and samples it before `learning_starts`."""
    rng = getattr(model.action_space, "_np_random", None)
    return None if rng is None else rng.bit_generator.state


def set_action_rng(model: Any, state: dict[str, Any] | None, path: Path) -> None:
    """Puts back what `action_rng` saved (SB3's load reseeded the space from the model's seed)."""
    if state is None:
        return
    try:
        model.action_space.np_random.bit_generator.state = state
    except (TypeError, ValueError, KeyError) as e:
        raise CheckpointError(f"{path}: the resume state's `action_rng` is not a generator state ({e})") from None


def _buffer(path: Path, key: str, entries: Any, maxlen: int) -> deque[Any]:
    """A buffer from the state file, checked to hold what SB3 puts there (dicts of numbers, or flags)."""

    def number(v: Any) -> bool:
        return isinstance(v, (int, float))

    if not isinstance(entries, list) or not all(
        (isinstance(e, dict) and all(isinstance(k, str) and number(v) for k, v in e.items())) or isinstance(e, bool)
        for e in entries
    ):
        raise CheckpointError(f"{path}: the resume state's `{key}` is not a list of episode records")
    return deque(entries[-maxlen:] if maxlen else entries, maxlen=maxlen)


def _without_pickles(body: bytes, data: dict[str, Any], path: Path) -> bytes:
    """The zip with its `data` member rewritten: every pickled entry set to null."""
    clean = {k: (None if _pickled(v) else v) for k, v in data.items()}
    src = zipfile.ZipFile(io.BytesIO(body))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            if info.file_size > MAX_POLICY_BYTES:
                raise CheckpointError(
                    f"{path}: `{info.filename}` is {info.file_size} bytes unpacked; at most {MAX_POLICY_BYTES} are read"
                )
            if info.filename == "data":
                dst.writestr(zipfile.ZipInfo("data", date_time=ZIP_TIME), json.dumps(clean))
            else:
                dst.writestr(info, src.read(info.filename))
    return out.getvalue()


def load_sb3(
    cls: Any,
    body: bytes,
    path: Path,
    *,
    env: Any,
    device: str,
    reference: Callable[[], Any],
    rate: Any,
    buffers: dict[str, Any] | None,
) -> Any:
    """The SB3 model of checkpoint bytes `body` (read from `path`), nothing in it unpickled.
    `reference()` builds a learner from the run's scenario (for the "scenario" values), `rate` is the
    runner's schedule, `buffers` the state file's episode buffers."""
    data = read_data(body, path)
    pickled = [k for k, v in data.items() if _pickled(v)]
    unknown = [k for k in pickled if k not in SOURCES]
    if unknown:
        raise CheckpointError(
            f"{path}: the checkpoint's data holds `{unknown[0]}` as a pickle, which piste does not read "
            "(--resume unpickles nothing from a run folder; see docs/checkpoints.md)"
        )
    custom: dict[str, Any] = {"learning_rate": rate, "lr_schedule": rate}
    ref = None
    for k in pickled:
        source = SOURCES[k]
        if source == "scenario":
            ref = ref if ref is not None else reference()
            if not hasattr(ref, k):
                raise CheckpointError(f"{path}: the checkpoint's data holds `{k}`, which this algorithm does not have")
            custom[k] = getattr(ref, k)
        elif source == "reset":
            custom[k] = None
        elif source == "state":
            entries = (buffers or {}).get(k)
            window = data.get("_stats_window_size")
            maxlen = window if isinstance(window, int) and not isinstance(window, bool) and window > 0 else 100
            custom[k] = None if entries is None else _buffer(path, k, entries, maxlen)
    try:
        return cls.load(io.BytesIO(_without_pickles(body, data, path)), env=env, device=device, custom_objects=custom)
    except (ValueError, TypeError, KeyError, AttributeError, AssertionError, RuntimeError, zipfile.BadZipFile) as e:
        # Readable entries of the wrong kind (a checkpoint altered by hand): the learner cannot be rebuilt.
        first = str(e).strip().splitlines()[0][:200] if str(e).strip() else type(e).__name__
        raise CheckpointError(
            f"{path}: stable-baselines3 cannot rebuild the learner from this checkpoint ({first})"
        ) from None
