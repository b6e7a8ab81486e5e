"""One run folder as the results read it: what it planned and reached, its curves' summary figures,
its final evaluations and where it came from (command, commit, scenario and checkpoint hashes).

Nothing here writes; a run folder that is missing, unfinished or damaged is described (`status`),
never raised on, so one bad folder does not cost the others their results.
"""

from __future__ import annotations

import json
import math
import os
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from piste.files import read_rows
from piste.limits import MAX_STEPS
from piste.run_folder import LEARNER_OUTCOMES, RUN_JSON, RunFolder
from studies.paper.paths import relative_path

#: Fractions of the planned training length the figures are taken over (studies.paper.claims).
FINAL, EARLY, MID = (0.9, 1.0), (0.0, 0.25), (0.25, 0.75)
#: A run of at least this many planned steps, unscaled, is at the paper's scale: its final models are kept.
FULL_SCALE_STEPS = 2_000_000


@dataclass
class Run:
    name: str
    folder: Path
    claim: str
    status: str = "not run"  # "complete", "not run", "incomplete: ...", "unreadable: ..."
    data: dict[str, Any] = field(default_factory=dict)  # run.json
    rows: list[dict[str, str]] = field(default_factory=list)  # metrics.csv
    manifest: list[dict[str, Any]] = field(default_factory=list)  # checkpoints/manifest.json entries
    evaluations: dict[str, dict[str, Any]] = field(default_factory=dict)  # evaluation/NAME.json
    shown: str = ""  # how the results name its folder (as the manifest does, under the runs root)
    #: Set when the run stands for another scenario's grid cell (studies.paper.stand_in): that cell's
    #: overrides name its setting, and `stands_for` says which cell it is.
    setting_overrides: dict[str, Any] | None = None
    stands_for: str = ""
    periodic_note: str | None = None  # set by the page: its evaluations.csv missing from docs/results/
    runs_root: str | None = None  # the absolute runs root its command's paths are shown relative to
    stages: tuple[str, ...] | None = None  # set by `restrict`: the consecutive stages its curves are read from
    span: tuple[int, int] | None = None  # set by `restrict`: the run's steps (start, end] those stages took

    @property
    def complete(self) -> bool:
        return self.status == "complete"

    @property
    def scenario(self) -> dict[str, Any]:
        return self.data.get("scenario", {})

    @property
    def overrides(self) -> dict[str, Any]:
        if self.setting_overrides is not None:
            return self.setting_overrides
        return self.scenario.get("run", {}).get("overrides", {})

    @property
    def planned_steps(self) -> int:
        return sum(int(s["steps"]) for s in self.scenario.get("stage", []) if self._kept(s.get("name")))

    def _kept(self, stage: Any) -> bool:
        return self.stages is None or stage in self.stages

    def restrict(self, stages: tuple[str, ...]) -> None:
        """Reads the run as if it were these consecutive stages alone (Fig. 4's PPO is the Step 1 of a
        two-step run): their planned steps, their metrics rows with steps counted from the first one's
        start, and complete once each of them has its stage-end checkpoint."""
        if not self.data:
            return
        names = [st.get("name") for st in self.scenario["stage"]]
        unknown = [x for x in stages if x not in names]
        at = [names.index(x) for x in stages if x in names]
        if unknown or at != list(range(at[0], at[0] + len(at))):
            self.status = (
                f"cannot read stages {', '.join(stages)}: "
                + (f"no stage {unknown[0]!r} in its scenario" if unknown else "they are not consecutive")
                + f" (its stages: {', '.join(map(str, names))})"
            )
            self.data, self.rows = {}, []
            return
        self.stages = stages
        rows = [r for r in self.rows if r.get("stage") in stages]
        offset = int(rows[0]["step"]) - int(rows[0]["stage_step"]) if rows else 0
        self.rows = [{**r, "step": str(int(r["step"]) - offset)} for r in rows]
        self.span = (offset, int(rows[-1]["step"]) if rows else offset)  # in the whole run's steps
        ended = {e.get("stage") for e in self.manifest if e.get("kind") == "stage_end"}
        # Complete once its own stages ended: the final evaluations belong to the whole run.
        self.status = (
            "complete"
            if all(x in ended for x in stages)
            else f"incomplete: training reached step {self.reached_steps:,} of {self.planned_steps:,} of its stages {', '.join(stages)}"
        )

    @property
    def reached_steps(self) -> int:
        return int(self.rows[-1]["step"]) if self.rows else 0

    @property
    def steps_scale(self) -> float:
        """The run's `--steps-scale`."""
        return float(self.scenario.get("run", {}).get("steps_scale", 1.0))

    @property
    def full_scale(self) -> bool:
        """At the paper's scale: not scaled down, and 2M steps or more (every model of section 5)."""
        return self.steps_scale == 1.0 and self.planned_steps >= FULL_SCALE_STEPS

    @property
    def command(self) -> str:
        argv = self.data.get("argv")
        if not (isinstance(argv, list) and argv):
            return "not recorded in run.json"
        if self.runs_root is not None:  # no path of the machine that ran it (studies.paper.paths)
            argv = [relative_path(self._absolute(a), self.runs_root) if isinstance(a, str) else a for a in argv]
        return "piste " + shlex.join(argv)

    def _absolute(self, arg: str) -> str:
        """A command-line path as the run meant it: a run.json written by a portable piste keeps paths
        relative to the run folder (`.`, `..` for a grid cell's `--out`, `../scenarios/x.toml`); older
        ones kept them absolute."""
        if arg in (".", "..") or arg.startswith(("./", "../")):
            return os.path.normpath(os.path.join(os.path.abspath(self.folder), arg))
        return arg

    @property
    def commit(self) -> str:
        """piste's commit as run.json records it, and what it leaves unknown."""
        c = self.data.get("commit")
        if "commit" not in self.data:
            # run.json has carried the key (null outside a git checkout) since piste began recording it.
            return "not recorded: its run.json has no `commit`, so a piste from before runs recorded one started it"
        if not isinstance(c, str) or not c:
            return "not recorded: piste ran from outside a git checkout"
        if c.endswith("-dirty"):
            return (
                f"`{c}`: {c.removesuffix('-dirty')} with uncommitted changes to tracked files, so the exact "
                "source is not known"
            )
        return f"`{c}`"

    @property
    def scenario_sha256(self) -> str:
        return self.scenario.get("run", {}).get("source_sha256") or "not recorded"

    def final_checkpoints(self) -> list[dict[str, Any]]:
        """The models the results keep: the run's last checkpoint and the last of every stage a final
        evaluation names (`stage:NAME`, e.g. the Step-1 and Step-2 models of Table 3)."""
        if not self.manifest:
            return []
        if self.stages is not None:  # read as its stages alone: their last checkpoint is its final model
            last = self._last_of(self.stages[-1])
            return [last] if last is not None else []
        named = {
            ref.removeprefix("stage:")
            for ev in self.scenario.get("evaluation", [])
            for ref in (ev.get("a"), ev.get("b"))
            if isinstance(ref, str) and ref.startswith("stage:")
        }
        keep = [e for e in self.manifest if e.get("stage") in named and e is self._last_of(e.get("stage"))]
        if self.manifest[-1] not in keep:
            keep.append(self.manifest[-1])
        return keep

    def _last_of(self, stage: str | None) -> dict[str, Any] | None:
        return next((e for e in reversed(self.manifest) if e.get("stage") == stage), None)

    def wall_seconds(self) -> float | None:
        """Training wall time from times.csv: each process's last elapsed time, summed over resumes
        (elapsed starts again from zero in a resumed process), counted over its `span` alone where
        it is read as some of its stages; None where it is missing or damaged."""
        try:
            rows = read_rows(RunFolder(self.folder).times)
            total, last = 0.0, 0.0
            for r in rows:
                t = float(r["elapsed_s"])
                if not (math.isfinite(t) and t >= 0.0):
                    return None
                took = t - last if t >= last else t  # a resumed process counts from zero again
                last = t
                if self.span is None or self.span[0] < int(r["step"]) <= self.span[1]:
                    total += took
        except (OSError, ValueError, KeyError, TypeError):
            return None
        return total if rows else None

    def figures(self) -> dict[str, float]:
        """The summary figures of its curves that the claims' checks read (studies.paper.claims)."""
        return self._summary()[0]

    def figure_rows(self) -> dict[str, int]:
        """How many metrics rows each of `figures()` rests on (a peak or a first reach: one row, the one
        it is read from)."""
        return self._summary()[1]

    def _summary(self) -> tuple[dict[str, float], dict[str, int]]:
        # Stages end on whole rollouts, so a run can pass its planned length: fractions of what it ran.
        total = max(1, self.planned_steps, self.reached_steps if self.complete else 0)
        # A row before any episode of the run has finished has an empty window: no probabilities yet.
        pts = [(int(r["step"]) / total, r) for r in self.rows if int(r["episodes"] or 0) > 0]
        out: dict[str, float] = {}
        rows: dict[str, int] = {}

        def values(o: str, lo: float, hi: float) -> list[float]:
            return [_outcome(r, o) for x, r in pts if lo < x <= hi or (lo == 0.0 and x == 0.0)]

        def mean(name: str, o: str, span: tuple[float, float]) -> None:
            v = values(o, *span)
            out[name], rows[name] = (sum(v) / len(v) if v else float("nan")), len(v)

        for k in ("win", "lose", "draw", "foul", "foul by opponent", EITHER_FOUL, "timeout"):
            mean(f"final {k}", k, FINAL)
        mean("early win", "win", EARLY)
        mean("mid lose+foul", "lose+foul", MID)
        first_half = values("win", 0.0, 0.5)
        out["peak win first half"], rows["peak win first half"] = max(first_half, default=float("nan")), 1
        mid = values("win", *MID)
        # How much the win probability moves from one metrics row to the next mid-training, on average: a
        # jump at a stage switch counts once, where a running maximum's drawdown is set by it alone.
        out["mid win swing"] = (
            sum(abs(b - a) for a, b in zip(mid, mid[1:])) / (len(mid) - 1) if len(mid) > 1 else float("nan")
        )
        rows["mid win swing"] = len(mid)
        reached = next((x for x, r in pts if _outcome(r, "win") >= 0.5), None)
        # Never reached: every row says so.
        out["reach win 0.5"], rows["reach win 0.5"] = (1.1, len(pts)) if reached is None else (reached, 1)
        return out, rows


#: A foul by either fencer (the learner's, the opponent's or both at once): what the paper's curves call
#: "foul" (the authors' fencer.py 588 counts any foul outcome), where piste's own `foul` is the learner's.
EITHER_FOUL = "foul (either fencer)"


def _outcome(r: dict[str, str], o: str) -> float:
    if o == EITHER_FOUL:
        return float(r["foul_by_learner"]) + float(r["foul_by_opponent"]) + float(r["foul_by_both"])
    if o == "foul":
        return float(r["foul_by_learner"])
    if o == "foul by opponent":
        return float(r["foul_by_opponent"])
    if o == "lose+foul":
        return float(r["lose"]) + float(r["foul_by_learner"])
    return float(r[o])


class _Damaged(ValueError):
    """A file of a run folder that reads but does not hold what piste writes there."""


def _whole(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check_run_json(data: Any) -> None:
    """Refuses a run.json whose parts the results read are not what piste writes."""
    if not isinstance(data, dict):
        raise _Damaged(f"expected a JSON object, not {type(data).__name__}")
    sc = data.get("scenario")
    if not isinstance(sc, dict):
        raise _Damaged("`scenario` is not a table")
    stages = sc.get("stage")
    if not isinstance(stages, list) or not stages:
        raise _Damaged("`scenario.stage` is not a list of stages")
    for i, st in enumerate(stages):
        if not isinstance(st, dict) or not _whole(st.get("steps")) or not 0 <= st["steps"] <= MAX_STEPS:
            raise _Damaged(f"`scenario.stage[{i}]` has no whole number of steps in [0, {MAX_STEPS}]")
    evals = sc.get("evaluation", [])
    if not isinstance(evals, list) or not all(isinstance(ev, dict) and isinstance(ev.get("name"), str) for ev in evals):
        raise _Damaged("`scenario.evaluation` is not a list of evaluations, each with a name")
    env = sc.get("env", {})
    params = env.get("params", {}) if isinstance(env, dict) else None
    if not isinstance(params, dict) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in params.values()
    ):
        raise _Damaged("`scenario.env` is not a table with a table of numbers as its params")
    run = sc.get("run", {})
    if not isinstance(run, dict) or not isinstance(run.get("overrides", {}), dict):
        raise _Damaged("`scenario.run` is not a table with a table of overrides")
    scale = run.get("steps_scale", 1.0)
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not (math.isfinite(scale) and scale > 0):
        raise _Damaged("`scenario.run.steps_scale` is not a finite number > 0")
    argv = data.get("argv")
    if argv is not None and not (isinstance(argv, list) and all(isinstance(a, str) for a in argv)):
        raise _Damaged("`argv` is not a list of strings")
    if data.get("commit") is not None and not isinstance(data["commit"], str):
        raise _Damaged("`commit` is not a string")
    if run.get("source_sha256") is not None and not isinstance(run["source_sha256"], str):
        raise _Damaged("`scenario.run.source_sha256` is not a string")


def _check_rows(rows: list[dict[str, str]], stages: int) -> None:
    """Refuses metrics.csv rows whose step is past what any scenario may plan or whose outcome rates
    are not rates (a share of the window's episodes, in [0, 1])."""
    for n, r in enumerate(rows, start=2):
        step = int(r["step"])
        if not 0 <= step <= MAX_STEPS * stages:
            raise _Damaged(f"metrics.csv line {n}: step {r['step'][:30]} is outside [0, {MAX_STEPS * stages}]")
        int(r["episodes"] or 0)
        for k in LEARNER_OUTCOMES:
            v = float(r[k])
            if not 0.0 <= v <= 1.0:  # NaN fails this too
                raise _Damaged(f"metrics.csv line {n}: {k} = {r[k][:30]} is not a rate in [0, 1]")


def read_run(name: str, folder: Path, claim: str) -> Run:
    """The run in `folder`, with its status: complete only when every stage has its stage-end
    checkpoint and every final evaluation its table. A damaged folder is described in the status
    (`unreadable: ...`), never raised on, and none of its contents are kept."""
    run = Run(name, folder, claim)
    files = RunFolder(folder)
    if not files.run_json.is_file():
        run.status = "not run" if not folder.exists() else f"not run: {folder} has no {RUN_JSON}"
        return run
    try:
        data = json.loads(files.run_json.read_text(encoding="utf-8"))
        _check_run_json(data)
    except RecursionError:
        run.status = f"unreadable: {files.run_json} (nested too deeply to read)"
        return run
    except (OSError, ValueError, KeyError, TypeError) as e:
        run.status = f"unreadable: {files.run_json} ({e})"
        return run
    run.data = data
    try:
        run.rows = read_rows(files.metrics) if files.metrics.exists() else []
        if run.rows and None in run.rows[-1].values():
            run.rows.pop()  # a line a live run is writing now
        _check_rows(run.rows, len(run.scenario["stage"]))
        # Runs before one row per rollout end repeated a row for each multiple of `every` the rollout
        # passed: the copies would weigh that rollout more in every figure.
        run.rows = [r for i, r in enumerate(run.rows) if i == 0 or r != run.rows[i - 1]]
        run.manifest = files.manifest().entries
        for f in sorted(files.evaluation.glob("*.json")):
            r = json.loads(f.read_text(encoding="utf-8"))
            if not isinstance(r, dict):
                raise _Damaged(f"{f.name}: expected a JSON object")
            int(r["episodes"]), r["counts"], r["foul_as_loss"]
            run.evaluations[f.stem] = r
    except (OSError, ValueError, KeyError, TypeError, RecursionError) as e:
        what = "nested too deeply to read" if isinstance(e, RecursionError) else str(e)
        run.status = f"unreadable: {folder} ({what})"
        run.data, run.rows, run.manifest, run.evaluations = {}, [], [], {}
        return run
    stages = run.scenario["stage"]
    ended = {e.get("stage_index") for e in run.manifest if e.get("kind") == "stage_end"}
    missing_evals = [ev["name"] for ev in run.scenario.get("evaluation", []) if ev["name"] not in run.evaluations]
    if len(ended) < len(stages) or missing_evals:
        what = f"training reached step {run.reached_steps:,} of {run.planned_steps:,}"
        if len(ended) == len(stages):
            what = f"training done, final evaluations missing: {', '.join(missing_evals)}"
        run.status = f"incomplete: {what}"
        return run
    run.status = "complete"
    return run
