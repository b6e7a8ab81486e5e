"""`piste run SCENARIO`: trains and evaluates as a scenario file says, reproducibly.

The run is cut into *segments* at every checkpoint (the `checkpoint_every`, `eval_every` and `self`
refresh points of a stage, and its end, each rounded up to a rollout boundary). Each segment starts
by resetting every env with a seed derived from (scenario seed, segment index), so what a segment
does depends only on the checkpoint before it: that is how `--resume` continues bit for bit without
a snapshot of the engine's in-flight episodes (the engine has none yet from Python). The price: the
episodes in progress at a checkpoint are abandoned there (not counted in the metrics).

A checkpoint holds the SB3 `.zip` (deterministic, loadable by `PPO.load` etc.) and a state file with
everything else continuing needs: the torch, numpy and Python RNG states, the runner's position,
the metrics window, who plays the other side next, the lengths of the CSV files written so far, and
for off-policy learners the replay buffer (kept for the latest checkpoint only).

Run folder: scenario.toml (resolved), run.json, metrics.csv (no wall-clock column), times.csv,
evaluations.csv, checkpoints/ (zips, state files, manifest.json), opponents/ (actor files),
evaluation/ (end-of-run tables, JSON), plots/ (PNG per stage end), tb/ (TensorBoard), replays/,
clips/ (MP4s of the stages' first replays) and report.html (the run on one page, `piste.report`).

Replays (`[report] replays_per_stage = R`, 0: none): at each stage's end the stage's final model plays
R matches against the stage's opponent (a fixed player as it is; for `self` the self opponent as it
stands at the stage's end; for a pool its heaviest member, the first of equals), seeded by
`derive_seed(seed, "replays", stage index)`, recorded into replays/NN_STAGE/ (a_left/, a_right/,
index.json, as `piste eval --record`); each final evaluation keeps its first R matches of each half in
replays/final/NAME/. They are recorded before the stage-end checkpoint is committed (so a run killed
in between redoes them on `--resume`), by the engine alone: no generator of the training is drawn
from, and the RNG states are restored after the checkpoint work in any case.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import random
import sys
import time
from pathlib import Path
from typing import Any, overload

import numpy as np

from piste.errors import ConfigError, PisteError, PisteIOError
from piste.training import metrics as M
from piste.training.checkpoints import (
    Manifest,
    load_state,
    save_model,
    save_state,
    source_commit,
    versions,
    write_atomically,
)
from piste.training.runlock import LOCK_NAME, RunLock
from piste.training.scenario import BUILT_IN, ON_POLICY, Scenario, algorithm_class, dumps

RUN_FORMAT = 1


def derive_seed(seed: int, *parts: Any) -> int:
    """A 32-bit seed from the scenario seed and labels (stable across processes and machines)."""
    h = hashlib.sha256(repr((seed, *parts)).encode()).digest()
    return int.from_bytes(h[:4], "little")


class LRSchedule:
    """The learning rate from the learner's own progress (steps done / steps it will train), set by
    the runner at every rollout end; SB3's progress argument is ignored since SB3 only sees one
    segment at a time."""

    def __init__(self, start: float, end: float, kind: str) -> None:
        self.start, self.end, self.kind = start, end, kind
        self.fraction = 0.0

    def __call__(self, _progress_remaining: float) -> float:
        if self.kind == "constant":
            return self.start
        return self.start + (self.end - self.start) * min(1.0, max(0.0, self.fraction))


def rng_state() -> dict[str, Any]:
    import torch

    return {
        "torch": torch.get_rng_state().numpy().tobytes(),
        "numpy": np.random.get_state(),
        "random": random.getstate(),
    }


def set_rng_state(s: dict[str, Any]) -> None:
    import torch

    torch.set_rng_state(torch.from_numpy(np.frombuffer(s["torch"], dtype=np.uint8).copy()))
    np.random.set_state(s["numpy"])
    random.setstate(s["random"])


def _file_len(p: Path) -> int:
    return p.stat().st_size if p.exists() else 0


def _truncate(p: Path, n: int) -> None:
    if p.exists():
        with open(p, "r+b") as f:
            f.truncate(n)
            f.flush()
            os.fsync(f.fileno())


class Runner:
    """One scenario run (one grid cell) in folder `out`."""

    def __init__(
        self,
        scenario: Scenario,
        out: Path,
        *,
        progress: bool = True,
        resume: bool = False,
        argv: list[str] | None = None,
    ) -> None:
        self.sc = scenario
        # The command line run.json records (a cell run elsewhere, as a Ray task, records its driver's).
        self.argv = sys.argv[1:] if argv is None else list(argv)
        self.data = scenario.data
        self.out = Path(out)
        self.progress = progress
        self.resume = resume
        self.ckdir = self.out / "checkpoints"
        self.oppdir = self.out / "opponents"
        self.metrics_csv = self.out / "metrics.csv"
        self.evals_csv = self.out / "evaluations.csv"
        self.times_csv = self.out / "times.csv"
        self.algo = self.data["learner"]["algorithm"]
        self.side = "left"
        # Set when the run starts: a PisteVecEnv or a ShmVecEnv, and an SB3 algorithm of any kind.
        self.env: Any = None
        self.model: Any = None
        self.bar: Any = None  # a tqdm bar while a run with progress shown trains
        self.t0 = time.monotonic()
        self.steps_this_process = 0

    # ---- setup ---------------------------------------------------------------------------------

    def _prepare_folder(self) -> dict[str, Any] | None:
        """Creates the run folder (or, resuming, checks it); returns the checkpoint to resume from."""
        if self.out.exists() and not self.out.is_dir():
            raise ConfigError(f"{self.out}: --out names a file, not a folder; choose a folder for the run")
        if self.resume:
            from piste.training.resume import check_same_scenario, read_run_json, remove_leftovers

            saved = read_run_json(self.out, RUN_FORMAT)
            # Refused unless the scenario given now means the same (seed, steps scale, every value).
            rules = check_same_scenario(self.out, self.data, saved["scenario"])
            self.data = saved["scenario"]
            if rules is not None:
                self.data["env"]["rules"] = rules  # the run's own rules, found at another place
            self.algo = self.data["learner"]["algorithm"]
            for d in (self.out, self.ckdir, self.oppdir, self.out / "plots", self.out / "evaluation"):
                # A folder copied without its empty subfolders (git, some sync tools) resumes too.
                d.mkdir(parents=True, exist_ok=True)
                remove_leftovers(d)
            entry = Manifest(self.ckdir).last_complete()
            self._resume_entry = entry
            return entry
        try:
            if self.out.exists() and any(f.name != LOCK_NAME for f in self.out.iterdir()):
                raise ConfigError(
                    f"{self.out}: the folder exists and is not empty; choose another --out, or --resume it"
                )
            for d in (self.out, self.ckdir, self.oppdir, self.out / "plots", self.out / "evaluation"):
                d.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise PisteIOError(f"{e.filename or self.out}: cannot create the run folder: {e.strerror or e}") from None
        write_atomically(self.out / "scenario.toml", dumps(self.data).encode())
        run = {
            "format": RUN_FORMAT,
            "scenario": self.data,
            "versions": versions(),
            "argv": self.argv,
            "commit": source_commit(),
        }
        write_atomically(self.out / "run.json", (json.dumps(run, indent=2) + "\n").encode())
        return None

    def _make_env(self) -> Any:
        import piste

        e = self.data["env"]
        if e["backend"] == "shm":
            from piste.serve import serve_and_connect

            return serve_and_connect(
                rules=e["rules"],
                n_envs=e["n_envs"],
                threads=e["threads"],
                seed=derive_seed(self.data["scenario"]["seed"], "env"),
                params=e["params"],
                random_init=e["random_init"],
                max_episode_steps=e["max_episode_steps"] or None,
                side=self.side,
                opponent="stationary",
            )
        return piste.make_vec_env(
            e["n_envs"],
            e["threads"],
            rules=e["rules"],
            side=self.side,
            opponent="stationary",
            seed=derive_seed(self.data["scenario"]["seed"], "env"),
            params=e["params"],
            random_init=e["random_init"],
            max_episode_steps=e["max_episode_steps"] or None,
        )

    def _hyperparameters(self) -> dict[str, Any]:
        hp = dict(self.data["learner"]["hyperparameters"])
        n = self.data["env"]["n_envs"]
        if self.algo in ("PPO", "DAC"):
            steps = hp.get("n_steps", 2048)
            hp["batch_size"] = min(hp.get("batch_size", 64), steps * n)
        if isinstance(hp.get("train_freq"), list):
            hp["train_freq"] = tuple(hp["train_freq"])
        return hp

    def rollout_size(self) -> int:
        n = self.data["env"]["n_envs"]
        hp = self.data["learner"]["hyperparameters"]
        if self.algo in ("PPO", "DAC"):
            return hp.get("n_steps", 2048) * n
        if self.algo == "A2C":
            return hp.get("n_steps", 5) * n
        tf = hp.get("train_freq", 1)
        if isinstance(tf, (list, tuple)):
            if len(tf) != 2 or tf[1] != "step":
                raise ConfigError('train_freq must count steps ([n, "step"]) so checkpoints fall on rollout boundaries')
            tf = tf[0]
        return int(tf) * n

    def _new_model(self, stage_index: int) -> Any:
        from torch import nn

        L = self.data["learner"]
        act = {"tanh": nn.Tanh, "relu": nn.ReLU}[L["activation"]]
        if self.algo in ON_POLICY:
            arch: Any = {"pi": list(L["policy_net"]), "vf": list(L["value_net"])}
        else:
            arch = {"pi": list(L["policy_net"]), "qf": list(L["value_net"])}
        if self.algo == "DAC":
            arch = list(L["policy_net"])  # every DAC body (master, critic, options) has this shape
        model = algorithm_class(self.algo)(
            "MlpPolicy",
            self.env,
            learning_rate=self._rate(),
            policy_kwargs={"net_arch": arch, "activation_fn": act},
            seed=derive_seed(self.data["scenario"]["seed"], "learner", stage_index),
            device=L["device"],
            verbose=0,
            **self._hyperparameters(),
        )
        self._set_logger(model)
        return model

    def _set_logger(self, model: Any) -> None:
        from stable_baselines3.common.logger import configure

        model.set_logger(configure(str(self.out / "tb"), ["tensorboard"]))

    def _rate(self) -> Any:
        """The learning rate handed to the algorithm: the runner's schedule, or for DAC with a constant
        schedule the DAC authors' two-stage one scaled to start at `learning_rate`, driven by the same progress."""
        L = self.data["learner"]
        if self.algo == "DAC" and L["lr_schedule"] == "constant":
            from piste.dac import TwoStageLR

            lr = self.schedule.start
            return TwoStageLR(lr, lr * 1e-3 / 3e-4, lr * 5e-5 / 3e-4, driver=self.schedule)
        return self.schedule

    def _load_model(self, path: Path) -> Any:
        rate = self._rate()
        custom = {"learning_rate": rate, "lr_schedule": rate}
        device = self.data["learner"]["device"]
        if self.algo == "DAC":
            # DAC's own loader reads JSON and weights only (no unpickling).
            model = algorithm_class(self.algo).load(path, env=self.env, device=device, custom_objects=custom)
        else:
            from piste.training.resume import vouched_stream

            # SB3's loader unpickles: it gets only the bytes whose sha256 the run's manifest recorded.
            sha = next((e.get("sha256") for e in reversed(self.manifest.entries) if e.get("file") == path.name), None)
            model = algorithm_class(self.algo).load(
                vouched_stream(path, sha, "checkpoint"), env=self.env, device=device, custom_objects=custom
            )
        # SB3 rebuilds the schedule from learning_rate; keep ours so the runner drives it.
        from stable_baselines3.common.utils import FloatSchedule

        model.learning_rate = rate
        model.lr_schedule = FloatSchedule(rate)
        self._set_logger(model)
        return model

    # ---- plan ------------------------------------------------------------------------------------

    def plan(self) -> list[dict[str, Any]]:
        """Each stage's rounded length and segment ends (stage-relative steps)."""
        r = self.rollout_size()

        def up(x: int) -> int:
            return max(r, math.ceil(x / r) * r)

        out = []
        for s in self.data["stage"]:
            length = up(s["steps"])
            ends = {length}
            intervals = [s["checkpoint_every"], s["eval_every"]]
            if isinstance(s["opponent"], dict) and s["opponent"]["kind"] == "self":
                intervals.append(s["opponent"]["refresh_every"])
            for every in intervals:
                if every:
                    k = 1
                    while k * every < length:
                        ends.add(up(k * every))
                        k += 1
            refresh: set[int] = set()
            if isinstance(s["opponent"], dict) and s["opponent"]["kind"] == "self":
                every = s["opponent"]["refresh_every"]
                refresh = {up(k * every) for k in range(1, math.ceil(length / every)) if up(k * every) < length}
            evals: set[int] = set()
            if s["eval_every"]:
                evals = {up(k * s["eval_every"]) for k in range(1, math.ceil(length / s["eval_every"]) + 1)} | {length}
            out.append(
                {
                    "name": s["name"],
                    "length": length,
                    "ends": sorted(e for e in ends if e <= length),
                    "refresh": refresh,
                    "evals": {e for e in evals if e <= length},
                }
            )
        # The learner's lifetime (for a linear schedule): from a fresh stage to the next fresh one.
        life = 0
        for i in range(len(out) - 1, -1, -1):
            life += out[i]["length"]
            out[i]["life_left"] = life
            if self.data["stage"][i]["learner"] == "fresh":
                life = 0
        return out

    # ---- opponents ---------------------------------------------------------------------------------

    def _stage_zip(self, name: str) -> Path:
        e = self.manifest.find(name)
        if e is None:
            raise PisteError(f"stage `{name}` has no final checkpoint in {self.ckdir}")
        return self.ckdir / e["file"]

    def _actor(self, ref: str, current_zip: Path | None = None, sampled: bool = False) -> str:
        """The engine name of a player reference (exporting checkpoints to actor files once; for a
        sampled player, again when the file predates actor files with action distributions)."""
        if ref in BUILT_IN:
            return ref
        # Exporting loads the checkpoint with SB3, which reseeds the global generators: keep them.
        saved = rng_state()
        try:
            return self._export(ref, current_zip, sampled)
        finally:
            set_rng_state(saved)

    def _export(self, ref: str, current_zip: Path | None, sampled: bool = False) -> str:
        from piste.players.actor import export_actor

        if ref == "learner":
            assert current_zip is not None
            src = current_zip
        elif ref.startswith("stage:"):
            src = self._stage_zip(ref[len("stage:") :])
        else:
            from piste.players.actor import resolve_opponent

            return resolve_opponent(ref, cache_dir=self.oppdir, sampled=sampled)
        out = self.oppdir / (src.stem + ".piste-actor")
        from piste.players.actor import FORMAT_VERSION, _format_version

        if sampled and out.exists() and _format_version(out) in (1, 2):
            # Exported before actor files held the distribution: kept for deterministic play.
            out = self.oppdir / f"v{FORMAT_VERSION}" / out.name
            out.parent.mkdir(exist_ok=True)
        if not out.exists():
            export_actor(src, out, algorithm=self.algo if src.parent == self.ckdir else None)
        return str(out)

    def _stage_opponents(
        self, stage: dict[str, Any], latest_zip: Path | None, self_actor: str | None
    ) -> tuple[list[str], str | None]:
        """Who plays each env at the start of a stage (and the `self` opponent's actor, if any)."""
        n = self.data["env"]["n_envs"]
        opp = stage["opponent"]
        if isinstance(opp, str):
            return [self._actor(opp)] * n, None
        if opp["kind"] == "self":
            if opp["start"] == "learner":
                if latest_zip is None:
                    return ["stationary"] * n, None  # a fresh first learner has no checkpoint yet
                actor = self._actor("learner", latest_zip)
            else:
                actor = self._actor(opp["start"])
            return [actor] * n, actor
        return self._pool_draw(
            stage, np.random.default_rng(derive_seed(self.data["scenario"]["seed"], "pool", stage["name"]))
        ), None

    def _pool_draw(self, stage: dict[str, Any], rng: np.random.Generator) -> list[str]:
        members = stage["opponent"]["members"]
        w = np.array([m["weight"] for m in members], dtype=np.float64)
        picks = rng.choice(len(members), size=self.data["env"]["n_envs"], p=w / w.sum())
        return [self._actor(members[int(i)]["opponent"]) for i in picks]

    # ---- the run -----------------------------------------------------------------------------------

    def execute(self) -> dict[str, Any]:
        """Runs (or resumes) the cell, holding the run folder's lock throughout (`piste.training.runlock`)."""
        if self.resume and not (self.out / "run.json").exists():
            raise ConfigError(f"{self.out}: nothing to resume (no run.json)")
        if not self.resume:
            from piste.evaluation import make_folder

            if self.out.exists() and any(f.name != LOCK_NAME for f in self.out.iterdir()):
                raise ConfigError(
                    f"{self.out}: the folder exists and is not empty; choose another --out, or --resume it"
                )
            make_folder(self.out, "the run")
        with RunLock(self.out):
            return self._execute()

    def _execute(self) -> dict[str, Any]:
        import torch

        # One torch thread: the engine and SB3 share the cores, and a fixed count keeps the float
        # reductions (and so the checkpoints) the same from run to run.
        torch.set_num_threads(1)
        entry = self._prepare_folder()
        self.manifest = Manifest(self.ckdir)
        plan = self.plan()
        self.plan_ = plan
        L = self.data["learner"]
        self.schedule = LRSchedule(L["learning_rate"], L["lr_final"], L["lr_schedule"])
        self.env = self._make_env()
        # The same for both backends: the rule file's hash as the engine computed it, and the hash of
        # the model text this piste generates for the rules' sport.
        self.rules_hash = self.env.engine.rules_hash if hasattr(self.env, "engine") else self.env.meta["rules_hash"]
        from piste import _native

        self.model_hash = hashlib.sha256(_native.Arena(self.data["env"]["rules"]).xml.encode()).hexdigest()
        total = sum(p["length"] for p in plan)
        state: dict[str, Any]
        if entry is None:
            if self.resume:
                print(f"{self.out}: no complete checkpoint yet; starting from the beginning", file=sys.stderr)
                self._reset_outputs()
            state = {
                "step": 0,
                "stage_index": 0,
                "stage_pos": 0,
                "segment": 0,
                "learner_steps": 0,
                "window": M.Window(self.data["metrics"]["window"]).state(),
                "opponents": None,
                "self_actor": None,
                "latest_zip": None,
                "rng": None,
                "next_row": self.data["metrics"]["every"],
            }
        else:
            state = load_state(self.ckdir / entry["state_file"], entry.get("state_sha256"))
            _truncate(self.metrics_csv, state["metrics_bytes"])
            _truncate(self.evals_csv, state["evals_bytes"])
        self.window = M.Window.from_state(state["window"])
        if self.progress:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                initial=state["step"],
                unit="step",
                unit_scale=True,
                dynamic_ncols=True,
                file=sys.stderr,
                smoothing=0.1,
            )
        try:
            self._train(plan, state)
        finally:
            if self.bar is not None:
                self.bar.close()
            # The shm backend's engine process stops with its VecEnv.
            self.env.close()
        results = self._final_evaluations()
        return {"out": str(self.out), "steps": total, "evaluations": results, "report": self._report()}

    def _report(self) -> str:
        """Renders the clips of the stages' replays (`[report] clips_per_stage`) and writes report.html.
        A clip that cannot be rendered is a warning, not a failed run: the report says it is missing."""
        from piste.media.clips import render_clips
        from piste.report import write_report

        n = int(self.data.get("report", {}).get("clips_per_stage", 1))
        if n:
            if self.progress:
                print(f"rendering up to {n} clip(s) per stage into {self.out / 'clips'}", file=sys.stderr)
            for line in render_clips(self.out, per_stage=n):
                if line.startswith("could not"):
                    print(f"warning: {line}", file=sys.stderr)
        return str(write_report(self.out))

    def _reset_outputs(self) -> None:
        for p in (self.metrics_csv, self.evals_csv):
            _truncate(p, 0)

    def _train(self, plan: list[dict[str, Any]], state: dict[str, Any]) -> None:
        from piste.media.plots import plot_metrics

        n = self.data["env"]["n_envs"]
        seed = self.data["scenario"]["seed"]
        latest_zip = Path(self._abs(state["latest_zip"])) if state["latest_zip"] else None
        resuming = state["rng"] is not None
        if resuming:
            assert latest_zip is not None  # a resumed run has saved its model
            self.model = self._load_model(latest_zip)
            self._load_replay(state)
            set_rng_state(state["rng"])
        for si in range(state["stage_index"], len(plan)):
            stage = self.data["stage"][si]
            p = plan[si]
            start_pos = state["stage_pos"] if si == state["stage_index"] else 0
            if start_pos == 0:
                if stage["learner"] == "fresh" or self.model is None:
                    self.model = self._new_model(si)
                    state["learner_steps"] = 0
                opponents, self_actor = self._stage_opponents(stage, latest_zip, None)
            else:
                opponents = [self._abs(o) for o in state["opponents"]]
                self_actor = self._abs(state["self_actor"])
            self.stage_name = stage["name"]
            self.learner_life = state["learner_steps"] + p["life_left"] - start_pos
            pos = start_pos
            for end in p["ends"]:
                if end <= pos:
                    continue
                segment = state["segment"]
                for e, name in enumerate(opponents):
                    self.env.set_opponent(name, env=e)
                self.env.seed(derive_seed(seed, "segment", segment))
                obs = self.env.reset()
                self.model._last_obs = obs
                self.model._last_episode_starts = np.ones((n,), dtype=bool)
                if hasattr(self.model, "_last_original_obs"):
                    self.model._last_original_obs = None
                cb = self._callback(stage, si, pos, state, np.random.default_rng(derive_seed(seed, "pool", segment)))
                self.model.learn(
                    end - pos, reset_num_timesteps=False, callback=cb, progress_bar=False, tb_log_name=stage["name"]
                )
                state["learner_steps"] += end - pos
                state["step"] += end - pos
                pos = end
                state["segment"] = segment + 1
                # RNG states right after training; the checkpoint work below must not change them.
                rng = rng_state()
                kind = "stage_end" if end == p["length"] else "periodic"
                name = f"{si:02d}_{stage['name']}_{state['step']:012d}"
                zpath = self.ckdir / f"{name}.zip"
                sha = save_model(self.model, zpath)
                latest_zip = zpath
                opp = stage["opponent"]
                if pos in p["refresh"]:
                    # `self`: the opponent takes the checkpoint just saved, from every env's next episode.
                    self_actor = self._actor("learner", zpath)
                    opponents = [self_actor] * n
                if isinstance(opp, dict) and opp["kind"] == "pool":
                    opponents = cb.opponents
                if pos in p["evals"]:
                    self._periodic_eval(stage, zpath, state["step"], pos)
                if end == p["length"]:
                    self._stage_replays(si, stage, zpath, opponents)
                self._flush_rows(state, force=True)
                set_rng_state(rng)
                nxt_stage, nxt_pos = (si, pos) if end < p["length"] else (si + 1, 0)
                st = {
                    "step": state["step"],
                    "stage_index": nxt_stage,
                    "stage_pos": nxt_pos,
                    "segment": state["segment"],
                    "learner_steps": state["learner_steps"],
                    "window": self.window.state(),
                    "opponents": [self._rel(o) for o in opponents] if end < p["length"] else None,
                    "self_actor": self._rel(self_actor),
                    "latest_zip": self._rel(str(zpath)),
                    "rng": rng,
                    "next_row": state["next_row"],
                    "metrics_bytes": _file_len(self.metrics_csv),
                    "evals_bytes": _file_len(self.evals_csv),
                }
                replay = None
                if self.algo not in ON_POLICY:
                    replay = self.ckdir / f"{name}.replay.pkl"
                    buf = io.BytesIO()
                    self.model.save_replay_buffer(buf)
                    write_atomically(replay, buf.getvalue())
                    st["replay"] = replay.name
                    replay_sha = hashlib.sha256(buf.getvalue()).hexdigest()
                spath = self.ckdir / f"{name}.state"
                ssha = save_state(st, spath)
                self.manifest.add(
                    {
                        "file": zpath.name,
                        "sha256": sha,
                        "state_file": spath.name,
                        "state_sha256": ssha,
                        "step": state["step"],
                        "stage": stage["name"],
                        "stage_index": si,
                        "stage_step": pos,
                        "kind": kind,
                        "algorithm": self.algo,
                        "rules_sha256": self.rules_hash,
                        "model_sha256": self.model_hash,
                        "versions": versions(),
                        **({"replay_sha256": replay_sha} if replay is not None else {}),
                    }
                )
                if replay is not None:
                    for old in self.ckdir.glob("*.replay.pkl"):
                        if old != replay:
                            old.unlink()
                state.update(st)
            plot_metrics(
                self.metrics_csv,
                self.out / "plots" / f"{si:02d}_{stage['name']}.png",
                title=f"{self.data['scenario']['name']} after stage {stage['name']}",
            )
            plot_metrics(self.metrics_csv, self.out / "plots" / "metrics.png", title=self.data["scenario"]["name"])

    def _rel(self, p: str | None) -> str | None:
        """A path inside the run folder as `run:RELATIVE` (state files do not depend on where the run is)."""
        if p is None or p in BUILT_IN:
            return p
        try:
            return "run:" + Path(p).resolve().relative_to(self.out.resolve()).as_posix()
        except ValueError:
            return p

    @overload
    def _abs(self, p: str) -> str: ...
    @overload
    def _abs(self, p: None) -> None: ...
    def _abs(self, p: str | None) -> str | None:
        return str(self.out / p[4:]) if p is not None and p.startswith("run:") else p

    def _load_replay(self, state: dict[str, Any]) -> None:
        if state.get("replay"):
            from piste.training.resume import vouched_stream

            entry = getattr(self, "_resume_entry", None) or {}
            self.model.load_replay_buffer(
                vouched_stream(self.ckdir / state["replay"], entry.get("replay_sha256"), "replay buffer")
            )

    # ---- metrics --------------------------------------------------------------------------------

    def _callback(
        self, stage: dict[str, Any], si: int, pos: int, state: dict[str, Any], pool_rng: np.random.Generator
    ) -> Any:
        from stable_baselines3.common.callbacks import BaseCallback

        runner = self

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
                        runner.window.add(M.classify(info, runner.side), int(ep.get("l", 0)), float(ep.get("r", 0.0)))
                return True

            def _on_rollout_end(self) -> None:
                done = self.model.num_timesteps - self.last
                self.last = self.model.num_timesteps
                stage_pos = pos + (self.model.num_timesteps - self.start)
                state["step_live"] = state["step"] + (self.model.num_timesteps - self.start)
                runner.schedule.fraction = (state["learner_steps"] + self.model.num_timesteps - self.start) / max(
                    1, runner.learner_life
                )
                runner._row(state, stage_pos)
                rates = runner.window.rates()
                for k, v in rates.items():
                    self.logger.record(f"piste/{k}", v)
                runner.steps_this_process += done
                if runner.bar is not None:
                    runner.bar.set_description(f"{stage['name']}", refresh=False)
                    runner.bar.set_postfix_str(
                        f"win {rates['win']:.2f} lose {rates['lose']:.2f} draw {rates['draw']:.2f} "
                        f"foul {rates['foul_by_learner']:.2f}/{rates['foul_by_opponent']:.2f}/{rates['foul_by_both']:.2f} "
                        f"timeout {rates['timeout']:.2f}",
                        refresh=False,
                    )
                    runner.bar.update(done)
                opp = stage["opponent"]
                if isinstance(opp, dict) and opp["kind"] == "pool":
                    self.opponents = runner._pool_draw(stage, pool_rng)
                    for e, name in enumerate(self.opponents):
                        runner.env.set_opponent(name, env=e)

        self._pending_rows: list[dict[str, Any]] = getattr(self, "_pending_rows", [])
        return _Cb()

    def _row(self, state: dict[str, Any], stage_pos: int) -> None:
        step = state["step_live"]
        while step >= state["next_row"]:
            self._pending_rows.append(self.window.row(step, self.stage_name, stage_pos))
            state["next_row"] += self.data["metrics"]["every"]
            elapsed = time.monotonic() - self.t0
            M.append_rows(
                self.times_csv,
                [
                    {
                        "step": step,
                        "elapsed_s": f"{elapsed:.3f}",
                        "steps_per_s": f"{self.steps_this_process / max(elapsed, 1e-9):.1f}",
                    }
                ],
                ("step", "elapsed_s", "steps_per_s"),
            )

    def _flush_rows(self, state: dict[str, Any], force: bool = False) -> None:
        if self._pending_rows:
            M.append_rows(self.metrics_csv, self._pending_rows)
            self._pending_rows = []

    # ---- evaluation -------------------------------------------------------------------------------

    def _eval(self, a: str, b: str, episodes: int, seed: int, **record: Any) -> dict[str, Any]:
        from piste.evaluation import evaluate

        e = self.data["env"]
        return evaluate(
            a,
            b,
            e["rules"],
            episodes,
            seed,
            params=e["params"],
            random_init=e["random_init"],
            n_envs=e["n_envs"],
            threads=e["threads"],
            **record,
        )

    def replays_per_stage(self) -> int:
        # Runs resumed from a run.json written before [report] existed record the default.
        return int(self.data.get("report", {}).get("replays_per_stage", 2))

    def _stage_replays(self, si: int, stage: dict[str, Any], zpath: Path, opponents: list[str]) -> None:
        """Records the stage's final model against the stage's opponent into replays/NN_STAGE/."""
        n = self.replays_per_stage()
        if n == 0:
            return
        opp = stage["opponent"]
        if isinstance(opp, dict) and opp["kind"] == "pool":
            best = max(m["weight"] for m in opp["members"])
            ref = next(m["opponent"] for m in opp["members"] if m["weight"] == best)
            b, label = self._actor(ref, zpath), ref
        elif isinstance(opp, dict):
            b = opponents[0]  # the self opponent now: the last refresh, or what the stage started with
            label = f"self ({b if b in BUILT_IN else Path(b).stem})"
        else:
            b, label = opponents[0], opp
        a = self._actor("learner", zpath)
        folder = self.out / "replays" / f"{si:02d}_{stage['name']}"
        # Half the matches with the learner on the left (the first, for an odd count), half on the right.
        self._eval(
            a,
            b,
            n,
            derive_seed(self.data["scenario"]["seed"], "replays", si),
            record=folder,
            record_count=n - n // 2,
            names=(f"learner ({zpath.name})", label),
        )

    EVAL_COLUMNS = (
        "step",
        "stage",
        "stage_step",
        "a",
        "b",
        "episodes",
        "seed",
        *("win", "lose", "draw", "foul_by_a", "foul_by_b", "foul_by_both", "timeout"),
        "score",
        "rules_sha256",
    )

    def _periodic_eval(self, stage: dict[str, Any], zpath: Path, step: int, pos: int) -> None:
        a = self._actor("learner", zpath)
        rows = []
        for ref in stage["eval_against"]:
            b = self._actor(ref, zpath)
            seed = derive_seed(self.data["scenario"]["seed"], "eval", step, ref)
            r = self._eval(a, b, stage["eval_episodes"], seed)
            rows.append(
                {
                    "step": step,
                    "stage": stage["name"],
                    "stage_step": pos,
                    "a": zpath.name,
                    "b": ref,
                    "episodes": r["episodes"],
                    "seed": seed,
                    **{
                        k: r["counts"][k]
                        for k in ("win", "lose", "draw", "foul_by_a", "foul_by_b", "foul_by_both", "timeout")
                    },
                    "score": f"{r['score']:.6f}",
                    "rules_sha256": r["rules_sha256"],
                    "distinct_matches": r["distinct_matches"],
                }
            )
        columns: tuple[str, ...] = self.EVAL_COLUMNS
        # A run begun before the column existed keeps its header (its CSV stays one table).
        header = ""
        if self.evals_csv.exists():
            with self.evals_csv.open(encoding="utf-8") as f:
                header = f.readline()
        if not header or "distinct_matches" in header:
            columns = (*columns, "distinct_matches")
        M.append_rows(self.evals_csv, [{k: row[k] for k in columns} for row in rows], columns)

    def _final_evaluations(self) -> list[dict[str, Any]]:
        from piste.evaluation import table

        last = self.manifest.entries[-1]
        final_zip = self.ckdir / last["file"]
        out = []
        texts = []
        for ev in self.data["evaluation"]:
            sample = ev.get("sample", "none")
            a = self._actor(ev["a"], final_zip, sample in ("a", "both"))
            b = self._actor(ev["b"], final_zip, sample in ("b", "both"))
            n = self.replays_per_stage()
            record: dict[str, Any] = {}
            if n:
                record = {
                    "record": self.out / "replays" / "final" / ev["name"],
                    "record_count": n,
                    "names": (ev["a"], ev["b"]),
                }
            if sample != "none":
                record["sample"] = sample
            r = self._eval(a, b, ev["episodes"], ev["seed"], **record)
            r["a"], r["b"] = ev["a"], ev["b"]
            r["name"] = ev["name"]
            if n:
                r["replays"]["folder"] = f"replays/final/{ev['name']}"  # relative to the run folder
            write_atomically(self.out / "evaluation" / f"{ev['name']}.json", (json.dumps(r, indent=2) + "\n").encode())
            texts.append(f"## {ev['name']}\n\n{table(r)}")
            out.append(r)
        if texts:
            write_atomically(self.out / "evaluation.txt", ("\n".join(texts)).encode())
        return out


def default_out(scenario: Scenario) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{scenario.name}-{stamp}"
    out, k = base, 1
    while out.exists():
        out = Path(f"{base}-{k}")
        k += 1
    return out
