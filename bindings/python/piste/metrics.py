"""Episode outcomes from a fencer's view, and the rolling-window probabilities of `metrics.csv`.

Outcomes are classified from the referee's verdict in each finished episode's info (`winner`,
`cause`, `state`), never from reward signs, as `sim/src/tally.rs` does: a winner decides it; with
none, a cause naming a timeout is a timeout, a cause naming a foul is a foul by the fencer who owns
the terminal state (`foul(left)`) or by both (`double_foul`), any other cause is a draw. An episode
cut short by a step limit from outside the rules (no verdict) counts as a timeout.
"""

from __future__ import annotations

import csv
import io
import os
from collections import deque
from collections.abc import Iterable, Mapping
from typing import Any

#: Outcome names from the learner's (or player A's) view, in table order.
OUTCOMES = ("win", "lose", "draw", "foul_by_learner", "foul_by_opponent", "foul_by_both", "timeout")
FAULT = "physics_fault"
COLUMNS = ("step", "stage", "stage_step", "episodes", *OUTCOMES, "mean_length", "mean_return")


def classify(info: Mapping[str, Any], side: str) -> str:
    """The outcome of a finished episode from `side`'s view ("left" or "right")."""
    winner = info.get("winner")
    if winner is not None:
        return "win" if winner == side else "lose"
    cause = info.get("cause") or ""
    if cause == "physics_divergence":
        return FAULT
    if not cause or "timeout" in cause or "time_limit" in cause:
        return "timeout"
    if "foul" in cause:
        state = info.get("state") or ""
        owner = state[state.find("(") + 1:state.rfind(")")] if "(" in state else ""
        if owner == side:
            return "foul_by_learner"
        if owner in ("left", "right"):
            return "foul_by_opponent"
        return "foul_by_both"
    return "draw"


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
        out = {k: 0.0 for k in OUTCOMES}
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
            "step": step, "stage": stage, "stage_step": stage_step, "episodes": self.total,
            **{k: f"{rates[k]:.6f}" for k in OUTCOMES},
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


def append_rows(path: str | os.PathLike[str], rows: Iterable[Mapping[str, Any]], columns: tuple[str, ...] = COLUMNS) -> None:
    """Appends rows to a CSV file (writing the header first if the file is new), flushed and synced."""
    new = not os.path.exists(path) or os.path.getsize(path) == 0
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    if new:
        w.writeheader()
    for r in rows:
        w.writerow(r)
    with open(path, "a", encoding="utf-8") as f:
        f.write(buf.getvalue())
        f.flush()
        os.fsync(f.fileno())


def read_rows(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))
