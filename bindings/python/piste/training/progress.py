"""What a run reports while it trains: the outcomes of finished episodes into the metrics window, a
metrics.csv row every `[metrics] every` steps (and times.csv beside it), TensorBoard scalars, the
progress bar, and for a pool opponent a new draw at every rollout end."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from piste.files import append_rows
from piste.run_folder import LEARNER_OUTCOMES, METRICS_COLUMNS, TIMES_COLUMNS, RunFolder
from piste.training import metrics as M

if TYPE_CHECKING:
    from piste.training.lr_schedule import LRSchedule
    from piste.training.run_state import RunState


class MetricRows:
    """metrics.csv rows, written at each checkpoint (so the file's length is part of its state), and
    times.csv, the wall time at each row (the only file with a clock in it)."""

    def __init__(self, out: Path, window: M.Window, every: int, shown: tuple[str, ...] = LEARNER_OUTCOMES) -> None:
        folder = RunFolder(out)
        self.shown = shown  # the outcomes the progress bar shows
        self.metrics_csv = folder.metrics
        self.times_csv = folder.times
        self.window = window
        self.every = every
        self.pending: list[dict[str, Any]] = []
        self.t0 = time.monotonic()
        self.steps_this_process = 0

    def due(self, state: RunState, step: int, stage: str, stage_pos: int) -> None:
        """A row when training has passed the next multiple of `every`. One row, however many multiples
        a rollout passed (`every` below the rollout's size): the window is only known at its end, so
        further rows would repeat it."""
        if step >= state.next_row:
            self.pending.append(self.window.row(step, stage, stage_pos))
            state.next_row += self.every * ((step - state.next_row) // self.every + 1)
            elapsed = time.monotonic() - self.t0
            append_rows(
                self.times_csv,
                [
                    {
                        "step": step,
                        "elapsed_s": f"{elapsed:.3f}",
                        "steps_per_s": f"{self.steps_this_process / max(elapsed, 1e-9):.1f}",
                    }
                ],
                TIMES_COLUMNS,
            )

    def flush(self) -> None:
        if self.pending:
            append_rows(self.metrics_csv, self.pending, METRICS_COLUMNS)
            self.pending = []


def bar_postfix(rates: dict[str, float], episodes: int, shown: tuple[str, ...] = LEARNER_OUTCOMES) -> str:
    """The progress bar's outcome shares over the metrics window (`episodes` in it), from the
    learner's view: those in `shown` (the sport's, `metrics.sport_outcomes`) and any other that
    occurred. Each foul figure is named by who fouled, as the metrics.csv columns are. An empty
    window says so rather than showing shares of nothing as zeros."""
    if not episodes:
        return "no episode has ended yet"
    parts, after_foul = [], False
    for k in LEARNER_OUTCOMES:
        if k not in shown and not rates.get(k):
            after_foul = False
            continue
        label = k.replace("_", " ")
        # Consecutive foul figures read as one phrase: "foul by learner 0.30 by opponent 0.25".
        foul = label.startswith("foul ")
        parts.append(f"{label.removeprefix('foul ') if foul and after_foul else label} {rates.get(k, 0.0):.2f}")
        after_foul = foul
    return " ".join(parts)


def rollout_callback(
    stage: dict[str, Any],
    pos: int,
    state: RunState,
    pool_rng: np.random.Generator,
    *,
    rows: MetricRows,
    side: str,
    schedule: LRSchedule,
    life: int,
    bar: Any,
    pool_draw: Callable[[dict[str, Any], np.random.Generator], list[str]],
    env: Any,
) -> Any:
    """The SB3 callback of one segment that starts at stage step `pos`: the learner's outcomes go into
    `rows` (from the view of `side`), `schedule` advances over the learner's `life`, `bar` (a tqdm bar
    or None) shows progress, and for a pool opponent `pool_draw` picks who plays each env of `env` next."""
    from stable_baselines3.common.callbacks import BaseCallback

    class _Cb(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.start = self.last = 0
            self.opponents: list[str] | None = None

        def _on_training_start(self) -> None:
            self.start = self.last = self.model.num_timesteps

        def _on_step(self) -> bool:
            dones = self.locals["dones"]
            if dones.any():
                infos = self.locals["infos"]
                for e in np.flatnonzero(dones):
                    info = infos[e]
                    ep = info.get("episode", {})
                    rows.window.add(M.classify(info, side), int(ep.get("l", 0)), float(ep.get("r", 0.0)))
            return True

        def _on_rollout_end(self) -> None:
            done = self.model.num_timesteps - self.last
            self.last = self.model.num_timesteps
            trained = self.model.num_timesteps - self.start
            schedule.advance(state.learner_steps + trained, life)
            rows.due(state, state.step + trained, stage["name"], pos + trained)
            rates = rows.window.rates()
            for k, v in rates.items():
                self.logger.record(f"piste/{k}", v)
            rows.steps_this_process += done
            if bar is not None:
                bar.set_description(f"{stage['name']}", refresh=False)
                bar.set_postfix_str(bar_postfix(rates, len(rows.window.episodes), rows.shown), refresh=False)
                bar.update(done)
            opp = stage["opponent"]
            if isinstance(opp, dict) and opp["kind"] == "pool":
                self.opponents = pool_draw(stage, pool_rng)
                for e, name in enumerate(self.opponents):
                    env.set_opponent(name, env=e)

    return _Cb()
