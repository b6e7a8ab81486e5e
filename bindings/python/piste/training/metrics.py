"""Episode outcomes from a fencer's view, and the rolling-window probabilities of `metrics.csv`.

Outcomes come from the engine's one classifier: each terminal state of a rule file declares its
outcome (`outcome win`, `outcome draw`, `outcome foul`, `outcome timeout`; see docs/rules.md), and
every finished episode's info carries it as `info["outcome"]`, from that fencer's view (one of
`piste._native.SIDE_OUTCOMES`). Nothing here reads reward signs or cause names. An episode cut short
by a step limit from outside the rules (no verdict) counts as a timeout. The outcomes' names, as
metrics.csv's columns, are `piste.run_folder.LEARNER_OUTCOMES`.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any

from piste import _native
from piste.run_folder import LEARNER_OUTCOMES

FAULT = _native.SIDE_OUTCOMES[-1]
_BY_ENGINE_NAME = dict(zip(_native.SIDE_OUTCOMES, (*LEARNER_OUTCOMES, FAULT)))


def sport_outcomes(rules: str) -> tuple[str, ...]:
    """The outcomes (`LEARNER_OUTCOMES` names) the terminal states of the rule file `rules` can give,
    in table order: what the progress bar shows (sumo's bouts have no fouls or timeouts)."""
    from piste.arguments import rules_path

    engine = _native.Engine(rules_path(rules), 1, 1, [], 0.0, "stationary", "stationary")
    return tuple(_BY_ENGINE_NAME[o] for o in engine.outcomes)


def classify(info: Mapping[str, Any], side: str) -> str:
    """The outcome of a finished episode from the view of the fencer whose info this is (`side`, "left"
    or "right", is that fencer: the engine already gave the info from its view)."""
    outcome = info.get("outcome")
    if outcome is None:
        return "timeout"
    return _BY_ENGINE_NAME[outcome]


class Window:
    """The last `size` episodes: outcome, length, return."""

    def __init__(self, size: int) -> None:
        self.size = max(1, size)
        self.episodes: deque[tuple[str, int, float]] = deque(maxlen=self.size)
        self.total = 0

    def add(self, outcome: str, length: int, ret: float) -> None:
        self.episodes.append((outcome, length, ret))
        self.total += 1

    def rates(self) -> dict[str, float]:
        n = len(self.episodes)
        out = {k: 0.0 for k in LEARNER_OUTCOMES}
        if n == 0:
            return out
        for o, _, _ in self.episodes:
            if o in out:
                out[o] += 1.0
        return {k: v / n for k, v in out.items()}

    def row(self, step: int, stage: str, stage_step: int) -> dict[str, Any]:
        n = len(self.episodes)
        rates = self.rates()
        return {
            "step": step,
            "stage": stage,
            "stage_step": stage_step,
            "episodes": self.total,
            **{k: f"{rates[k]:.6f}" for k in LEARNER_OUTCOMES},
            "mean_length": f"{sum(e[1] for e in self.episodes) / n:.3f}" if n else "",
            "mean_return": f"{sum(e[2] for e in self.episodes) / n:.6f}" if n else "",
        }

    def state(self) -> dict[str, Any]:
        return {"size": self.size, "episodes": list(self.episodes), "total": self.total}

    @classmethod
    def from_state(cls, s: dict[str, Any]) -> Window:
        w = cls(s["size"])
        w.episodes.extend(tuple(e) for e in s["episodes"])
        w.total = s["total"]
        return w
