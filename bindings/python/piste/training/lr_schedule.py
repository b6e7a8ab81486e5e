"""The learning-rate schedule of a run's learner, driven by the runner (`advance` at every rollout end).
Checkpoints do not hold it: `checkpoints.save_model` writes the rate of the moment as a plain SB3
schedule, and a resume rebuilds it from the scenario (`safe_load`)."""

from __future__ import annotations


class LRSchedule:
    """The learning rate from the learner's own progress (steps done / steps it will train), set by
    the runner at every rollout end; SB3's progress argument is ignored since SB3 only sees one
    segment at a time.

    `piecewise` runs through `points` ([fraction, rate] pairs; before the first and after the last,
    their rates), linearly or exponentially (geometrically) between two points. With `every`, the rate
    is held for blocks of that many learner steps, each at the fraction of the block's end, as a
    training loop that sets the rate once per `learn` call of `every` steps does; `horizon` is the
    number of learner steps that fraction 1 stands for (default: the learner's life)."""

    def __init__(
        self,
        start: float,
        end: float,
        kind: str,
        points: list[list[float]] | None = None,
        interpolation: str | None = None,
        every: int | None = None,
        horizon: int | None = None,
    ) -> None:
        self.start, self.end, self.kind = start, end, kind
        self.fraction = 0.0
        if kind == "piecewise":
            self.points = points or [[0.0, start]]
            self.interpolation = interpolation or "linear"
            self.every = every or 0
            self.horizon = horizon or 0
            self.steps = 0
            self.life = 0

    def __call__(self, _progress_remaining: float) -> float:
        if self.kind == "constant":
            return self.start
        if self.kind == "piecewise":
            return self._piecewise()
        return self.start + (self.end - self.start) * min(1.0, max(0.0, self.fraction))

    def advance(self, steps: int, life: int) -> None:
        """Called at every rollout end with the learner's steps so far and its life."""
        self.fraction = steps / max(1, life)
        if self.kind == "piecewise":
            self.steps, self.life = steps, life

    def _piecewise(self) -> float:
        horizon = self.horizon or self.life
        if self.every:
            # The block holding the rollout just collected (its last step), at the block's end.
            block = max(0, self.steps - 1) // self.every
            f = (block + 1) * self.every / max(1, horizon)
        else:
            f = self.steps / max(1, horizon)
        return rate_at(self.points, self.interpolation, f)


def rate_at(points: list[list[float]], interpolation: str, f: float) -> float:
    """The rate at fraction `f` of `points`, held flat outside them."""
    if f <= points[0][0]:
        return points[0][1]
    for (f0, r0), (f1, r1) in zip(points, points[1:]):
        if f <= f1:
            t = (f - f0) / (f1 - f0)
            if interpolation == "exponential":
                return float(r0 * (r1 / r0) ** t)
            return r0 + (r1 - r0) * t
    return points[-1][1]
