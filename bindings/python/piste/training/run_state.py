"""Where a run stands at a checkpoint: what `--resume` continues from (the checkpoint's state file, JSON;
the keys and their order are the file's format). Every value is checked on reading: the file is data,
and data of the wrong shape is refused with the key it sits under."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from piste.errors import CheckpointError


@dataclass
class RunState:
    step: int  # training steps done by the whole run
    stage_index: int  # the stage to continue
    stage_pos: int  # steps done in that stage
    segment: int  # segments done by the whole run (each seeds its env reset)
    learner_steps: int  # steps the current learner has trained (its learning-rate progress)
    window: dict[str, Any]  # the metrics window (`metrics.Window.state()`)
    opponents: list[str] | None  # who plays each env next, mid-stage (`run:` paths)
    self_actor: str | None  # the self-play opponent's actor file
    latest_zip: str | None  # the learner's last checkpoint
    rng: dict[str, Any] | None  # the global generators right after training (`seeds.rng_state`)
    next_row: int  # the step of the next metrics row
    metrics_bytes: int = 0  # metrics.csv's length at the checkpoint (longer is cut back on resume)
    evals_bytes: int = 0  # evaluations.csv's length
    replay: str | None = None  # an off-policy learner's replay buffer file
    #: SB3's episode-info buffers (`piste.training.safe_load.STATE_KEYS`), which its zip holds only pickled
    buffers: dict[str, Any] | None = None
    #: the learner's action space's generator (SB3 samples it before `learning_starts`), a numpy
    #: bit generator's `state` table
    action_rng: dict[str, Any] | None = None

    @classmethod
    def start(cls, window: dict[str, Any], every: int) -> RunState:
        """A run at its first step."""
        return cls(0, 0, 0, 0, 0, window, None, None, None, None, every)

    @classmethod
    def from_file(cls, d: dict[str, Any], path: Path) -> RunState:
        """The state of a state file's `state` table, each value checked (CheckpointError names the key)."""
        ints = ("step", "stage_index", "stage_pos", "segment", "learner_steps", "next_row")
        for k in ints + ("metrics_bytes", "evals_bytes"):
            if k in d and not (isinstance(d[k], int) and not isinstance(d[k], bool) and d[k] >= 0):
                raise CheckpointError(f"{path}: the resume state's `{k}` is not a whole number >= 0")
        missing = [k for k in ints + ("window", "latest_zip", "rng") if k not in d]
        if missing:
            raise CheckpointError(f"{path}: the resume state has no `{missing[0]}`")
        for k in ("self_actor", "latest_zip", "replay"):
            if d.get(k) is not None and not isinstance(d[k], str):
                raise CheckpointError(f"{path}: the resume state's `{k}` is not a path")
        opp = d.get("opponents")
        if opp is not None and not (isinstance(opp, list) and all(isinstance(o, str) for o in opp)):
            raise CheckpointError(f"{path}: the resume state's `opponents` is not a list of paths")
        w = d["window"]
        if not (
            isinstance(w, dict)
            and isinstance(w.get("size"), int)
            and isinstance(w.get("total"), int)
            and isinstance(w.get("episodes"), list)
            and all(
                isinstance(e, list)
                and len(e) == 3
                and isinstance(e[0], str)
                and isinstance(e[1], int)
                and isinstance(e[2], (int, float))
                for e in w["episodes"]
            )
        ):
            raise CheckpointError(f"{path}: the resume state's `window` is not a metrics window")
        for k in ("buffers", "action_rng"):
            if d.get(k) is not None and not isinstance(d[k], dict):
                raise CheckpointError(f"{path}: the resume state's `{k}` is not a table")
        values = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        values["rng"] = None if d["rng"] is None else rng_from_json(d["rng"], path)
        return cls(**values)

    def to_file(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        for k in ("replay", "buffers", "action_rng"):
            if d[k] is None:
                del d[k]  # on-policy learners' state files have no replay, DAC's no buffers
        d["rng"] = None if self.rng is None else rng_to_json(self.rng)
        return d


def rng_to_json(s: dict[str, Any]) -> dict[str, Any]:
    """The generators' states (`generators.rng_state`) as JSON values."""
    kind, key, pos, has_gauss, cached = s["numpy"]
    version, internal, gauss_next = s["random"]
    return {
        "torch": s["torch"].hex(),
        "numpy": [kind, [int(v) for v in key], int(pos), int(has_gauss), float(cached)],
        "random": [version, list(internal), gauss_next],
    }


def rng_from_json(j: Any, path: Path) -> dict[str, Any]:
    """`rng_to_json`'s inverse, each part checked to be a state its generator takes."""
    import numpy as np

    def bad(part: str) -> CheckpointError:
        return CheckpointError(f"{path}: the resume state's `rng.{part}` is not a generator state piste writes")

    if not isinstance(j, dict):
        raise bad("")
    t = j.get("torch")
    if not isinstance(t, str) or len(t) > 1 << 16:
        raise bad("torch")
    try:
        torch_state = bytes.fromhex(t)
    except ValueError:
        raise bad("torch") from None
    n = j.get("numpy")
    if not (
        isinstance(n, list)
        and len(n) == 5
        and n[0] == "MT19937"
        and isinstance(n[1], list)
        and len(n[1]) == 624
        and all(isinstance(v, int) and 0 <= v < 1 << 32 for v in n[1])
        and all(isinstance(v, int) for v in n[2:4])
        and isinstance(n[4], (int, float))
    ):
        raise bad("numpy")
    r = j.get("random")
    if not (
        isinstance(r, list)
        and len(r) == 3
        and isinstance(r[0], int)
        and isinstance(r[1], list)
        and len(r[1]) == 625
        and all(isinstance(v, int) and 0 <= v < 1 << 32 for v in r[1])
        and (r[2] is None or isinstance(r[2], float))
    ):
        raise bad("random")
    return {
        "torch": torch_state,
        "numpy": (n[0], np.array(n[1], np.uint32), n[2], n[3], float(n[4])),
        "random": (r[0], tuple(r[1]), r[2]),
    }
