"""Where a run stands at a checkpoint: what `--resume` continues from (pickled into the checkpoint's
state file; the keys and their order are the file's format)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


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

    @classmethod
    def start(cls, window: dict[str, Any], every: int) -> RunState:
        """A run at its first step."""
        return cls(0, 0, 0, 0, 0, window, None, None, None, None, every)

    @classmethod
    def from_file(cls, d: dict[str, Any]) -> RunState:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})

    def to_file(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        if d["replay"] is None:
            del d["replay"]  # on-policy learners' state files have no such key
        return d
