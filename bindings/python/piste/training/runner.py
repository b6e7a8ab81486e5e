"""`piste run SCENARIO`: trains and evaluates as a scenario file says, reproducibly.

The run is cut into *segments* at every checkpoint (the `checkpoint_every`, `eval_every` and `self`
refresh points of a stage, and its end, each rounded up to a rollout boundary). Each segment starts
by resetting every env with a seed derived from (scenario seed, segment index), so what a segment
does depends only on the checkpoint before it: that is how `--resume` continues bit for bit without
a snapshot of the engine's in-flight episodes (the engine has none yet from Python). The price: the
episodes in progress at a checkpoint are abandoned there (not counted in the metrics).

A checkpoint holds the SB3 `.zip` (deterministic, loadable by `PPO.load` etc.) and a state file (JSON)
with everything else continuing needs: the torch, numpy and Python RNG states, the runner's position,
the metrics window, who plays the other side next, the lengths of the CSV files written so far, SB3's
episode-info buffers, and for off-policy learners the replay buffer (.npy arrays, kept for the latest
checkpoint only). A resume reads these as data and the zip without unpickling (`safe_load`).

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
import sys
from pathlib import Path
from typing import Any, overload

import numpy as np

from piste.errors import ConfigError
from piste.files import vouched_bytes, write_atomically
from piste.players.resolve import BUILT_IN
from piste.run_folder import RunFolder
from piste.seeds import derive_seed
from piste.training import metrics as M
from piste.training import run_setup
from piste.training.algorithms import BY_NAME
from piste.training.checkpoints import (
    REPLAY_SUFFIX,
    STATE_SUFFIX,
    load_replay,
    load_state,
    replay_bytes,
    save_model,
    save_state,
    versions,
)
from piste.training.generators import rng_state, set_rng_state
from piste.training.learner import Learners
from piste.training.lr_schedule import LRSchedule
from piste.training.plan import StagePlan, make_plan, rollout_size
from piste.training.progress import MetricRows, rollout_callback
from piste.training.run_evaluations import RunEvaluations
from piste.training.run_setup import file_len, truncate
from piste.training.run_state import RunState
from piste.training.runlock import RunLock
from piste.training.safe_load import action_rng, episode_buffers, set_action_rng
from piste.training.scenario import Scenario
from piste.training.stage_players import StagePlayers
from piste.words import plural

__all__ = ["Runner"]


class Runner:
    """One scenario run (one grid cell) in folder `out`: the loop over stages and segments; the folder,
    the learner, the players, the evaluations and the metrics each have their own module."""

    def __init__(
        self,
        scenario: Scenario,
        out: Path,
        *,
        progress: bool = True,
        resume: bool = False,
        argv: list[str] | None = None,
        trust_folder: bool = False,
    ) -> None:
        self.sc = scenario
        # The command line run.json records (a cell run elsewhere, as a Ray task, records its driver's).
        self.argv = sys.argv[1:] if argv is None else list(argv)
        self.data = scenario.data
        self.out = Path(out)
        self.progress = progress
        self.resume = resume
        self.trust_folder = trust_folder
        self.folder = RunFolder(self.out)
        self.ckdir = self.folder.checkpoints
        self.oppdir = self.folder.opponents
        self.metrics_csv = self.folder.metrics
        self.evals_csv = self.folder.evaluations
        self.algo = self.data["learner"]["algorithm"]
        self.side = "left"
        # Set when the run starts: a PisteVecEnv or a ShmVecEnv, and an SB3 algorithm of any kind.
        self.env: Any = None
        self.model: Any = None
        self.bar: Any = None  # a tqdm bar while a run with progress shown trains
        self._resume_entry: dict[str, Any] | None = None

    def rollout_size(self) -> int:
        return rollout_size(self.algo, self.data["env"]["n_envs"], self.data["learner"]["hyperparameters"])

    def plan(self) -> list[StagePlan]:
        """Each stage's rounded length and segment ends (stage-relative steps)."""
        return make_plan(self.data["stage"], self.rollout_size())

    def execute(self) -> dict[str, Any]:
        """Runs (or resumes) the cell, holding the run folder's lock throughout (`piste.training.runlock`)."""
        run_setup.refuse_not_folder(self.out)
        if self.resume and not self.folder.run_json.exists():
            raise ConfigError(f"{self.out}: nothing to resume (no run.json)")
        if not self.resume:
            from piste.evaluation import make_folder

            run_setup.refuse_nonempty(self.out)
            make_folder(self.out, "the run")
        with RunLock(self.out):
            return self._execute()

    # ---- setup ---------------------------------------------------------------------------------

    def _open_folder(self) -> dict[str, Any] | None:
        """Creates the run folder (or, resuming, checks it); returns the checkpoint to resume from."""
        if not self.resume:
            run_setup.create(self.out, self.data, self.argv)
            return None
        self.data, entry = run_setup.open_for_resume(self.out, self.data, trust_folder=self.trust_folder)
        self.algo = self.data["learner"]["algorithm"]
        self._resume_entry = entry
        return entry

    def _make_env(self) -> Any:
        e = self.data["env"]
        common = {
            "rules": e["rules"],
            "side": self.side,
            "opponent": "stationary",
            "seed": derive_seed(self.data["scenario"]["seed"], "env"),
            "params": e["params"],
            "random_init": e["random_init"],
            "max_episode_steps": e["max_episode_steps"] or None,
        }
        if e.get("rules_seed") is not None:
            common["rules_seed"] = e["rules_seed"]
        if e["backend"] == "shm":
            from piste.envs.shm import serve_and_connect

            return serve_and_connect(n_envs=e["n_envs"], threads=e["threads"], **common)
        from piste.envs.vector import make_vec_env

        return make_vec_env(e["n_envs"], e["threads"], **common)

    def _execute(self) -> dict[str, Any]:
        import torch

        # One torch thread: the engine and SB3 share the cores, and a fixed count keeps the float
        # reductions (and so the checkpoints) the same from run to run.
        torch.set_num_threads(1)
        entry = self._open_folder()
        self.manifest = self.folder.manifest()
        L = self.data["learner"]
        schedule = LRSchedule(
            L["learning_rate"],
            L["lr_final"],
            L["lr_schedule"],
            L.get("lr_points"),
            L.get("lr_interpolation"),
            L.get("lr_every"),
            L.get("lr_horizon"),
        )
        self.learners = Learners(self.data, self.out, schedule)
        self.players = StagePlayers(self.data, self.ckdir, self.oppdir, self.manifest)
        self.evaluations = RunEvaluations(self.data, self.out, self.players)
        plan = self.plan()
        self.env = self._make_env()
        # The same for both backends: the rule file's hash as the engine computed it, and the hash of
        # the model text this piste generates for the rules' sport.
        self.rules_hash = self.env.engine.rules_hash if hasattr(self.env, "engine") else self.env.meta["rules_hash"]
        from piste import _native

        self.model_hash = hashlib.sha256(_native.Arena(self.data["env"]["rules"]).xml.encode()).hexdigest()
        total = sum(p.length for p in plan)
        every = self.data["metrics"]["every"]
        if entry is None:
            if self.resume:
                print(f"{self.out}: no complete checkpoint yet; starting from the beginning", file=sys.stderr)
                for p in (self.metrics_csv, self.evals_csv):
                    truncate(p, 0)
            state = RunState.start(M.Window(self.data["metrics"]["window"]).state(), every)
        else:
            spath = self.ckdir / entry["state_file"]
            state = RunState.from_file(load_state(spath, entry.get("state_sha256")), spath)
            truncate(self.metrics_csv, state.metrics_bytes)
            truncate(self.evals_csv, state.evals_bytes)
        self.rows = MetricRows(
            self.out, M.Window.from_state(state.window), every, M.sport_outcomes(self.data["env"]["rules"])
        )
        if self.progress:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                initial=state.step,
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
        results = self.evaluations.final(self.manifest, self.ckdir)
        return {"out": str(self.out), "steps": total, "evaluations": results, "report": self._report()}

    def _report(self) -> str:
        """Renders the clips of the stages' replays (`[report] clips_per_stage`) and writes report.html.
        A clip that cannot be rendered is a warning, not a failed run: the report says it is missing."""
        from piste.media.clips import render_clips
        from piste.report import write_report

        n = int(self.data.get("report", {}).get("clips_per_stage", 1))
        if n:
            if self.progress:
                print(f"rendering up to {plural(n, 'clip')} per stage into {self.folder.clips}", file=sys.stderr)
            for line in render_clips(self.out, per_stage=n):
                if line.startswith("could not"):
                    print(f"warning: {line}", file=sys.stderr)
        return str(write_report(self.out))

    # ---- the run -----------------------------------------------------------------------------------

    def _load_learner(self, path: Path, buffers: dict[str, Any] | None) -> Any:
        sha = next((e.get("sha256") for e in reversed(self.manifest.entries) if e.get("file") == path.name), None)
        return self.learners.load(path, self.env, sha, buffers)

    def _train(self, plan: list[StagePlan], state: RunState) -> None:
        from piste.media.plots import plot_metrics

        seed = self.data["scenario"]["seed"]
        latest_zip = Path(self._abs(state.latest_zip)) if state.latest_zip else None
        if state.rng is not None:  # resuming
            assert latest_zip is not None  # a resumed run has saved its model
            self.model = self._load_learner(latest_zip, state.buffers)
            set_action_rng(self.model, state.action_rng, self.ckdir / self._resume_entry_state())
            self._load_replay(state)
            set_rng_state(state.rng)
        for si in range(state.stage_index, len(plan)):
            stage = self.data["stage"][si]
            p = plan[si]
            start_pos = state.stage_pos if si == state.stage_index else 0
            if start_pos == 0:
                if stage["learner"] == "fresh" or self.model is None:
                    self.model = self.learners.new(self.env, si)
                    state.learner_steps = 0
                opponents, self_actor = self.players.at_stage_start(stage, latest_zip)
            else:
                assert state.opponents is not None  # saved for every mid-stage checkpoint
                opponents = [self._abs(o) for o in state.opponents]
                self_actor = self._abs(state.self_actor)
            # The steps the learner trains in all (its learning-rate schedule's horizon).
            life = state.learner_steps + p.life_left - start_pos
            pos = start_pos
            for end in p.ends:
                if end <= pos:
                    continue
                segment = state.segment
                for e, name in enumerate(opponents):
                    self.env.set_opponent(name, env=e)
                self.env.seed(derive_seed(seed, "segment", segment))
                # The learner forgets its last observation, so learn() starts by resetting every env
                # with the segment's seed: a segment depends only on the checkpoint before it.
                self.model.set_env(self.env, force_reset=True)
                pool_rng = np.random.default_rng(derive_seed(seed, "pool", segment))
                cb = rollout_callback(
                    stage,
                    pos,
                    state,
                    pool_rng,
                    rows=self.rows,
                    side=self.side,
                    schedule=self.learners.schedule,
                    life=life,
                    bar=self.bar,
                    pool_draw=self.players.pool_draw,
                    env=self.env,
                )
                self.model.learn(
                    end - pos, reset_num_timesteps=False, callback=cb, progress_bar=False, tb_log_name=stage["name"]
                )
                state.learner_steps += end - pos
                state.step += end - pos
                pos = end
                state.segment = segment + 1
                # RNG states right after training; the checkpoint work below must not change them.
                rng = rng_state()
                kind = "stage_end" if end == p.length else "periodic"
                name = f"{si:02d}_{stage['name']}_{state.step:012d}"
                zpath = self.ckdir / f"{name}.zip"
                sha = save_model(self.model, zpath)
                latest_zip = zpath
                opp = stage["opponent"]
                if pos in p.refresh:
                    # `self`: the opponent takes the checkpoint just saved, from every env's next episode.
                    self_actor = self.players.actor("learner", zpath)
                    opponents = [self_actor] * len(opponents)
                if isinstance(opp, dict) and opp["kind"] == "pool":
                    assert cb.opponents is not None  # drawn at every rollout end
                    opponents = cb.opponents
                if pos in p.evals:
                    self.evaluations.periodic(stage, zpath, state.step, pos)
                if end == p.length:
                    self.evaluations.stage_replays(si, stage, zpath, opponents)
                self.rows.flush()
                set_rng_state(rng)
                nxt_stage, nxt_pos = (si, pos) if end < p.length else (si + 1, 0)
                st = RunState(
                    step=state.step,
                    stage_index=nxt_stage,
                    stage_pos=nxt_pos,
                    segment=state.segment,
                    learner_steps=state.learner_steps,
                    window=self.rows.window.state(),
                    opponents=[o for o in map(self._rel, opponents) if o is not None] if end < p.length else None,
                    self_actor=self._rel(self_actor),
                    latest_zip=self._rel(str(zpath)),
                    rng=rng,
                    next_row=state.next_row,
                    metrics_bytes=file_len(self.metrics_csv),
                    evals_bytes=file_len(self.evals_csv),
                    buffers=None if self.algo == "DAC" else episode_buffers(self.model),
                    action_rng=action_rng(self.model),
                )
                replay = None
                if BY_NAME[self.algo].buffer == "replay":
                    replay = self.ckdir / f"{name}{REPLAY_SUFFIX}"
                    body = replay_bytes(self.model.replay_buffer)
                    write_atomically(replay, body)
                    st.replay = replay.name
                    replay_sha = hashlib.sha256(body).hexdigest()
                spath = self.ckdir / f"{name}{STATE_SUFFIX}"
                ssha = save_state(st.to_file(), spath)
                self.manifest.add(
                    {
                        "file": zpath.name,
                        "sha256": sha,
                        "state_file": spath.name,
                        "state_sha256": ssha,
                        "step": state.step,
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
                    for old in self.ckdir.glob(f"*{REPLAY_SUFFIX}"):
                        if old != replay:
                            old.unlink()
                state = st
            plot_metrics(
                self.metrics_csv,
                self.folder.stage_plot(si, stage["name"]),
                title=f"{self.data['scenario']['name']} after stage {stage['name']}",
                shown=self.rows.shown,
            )
            plot_metrics(
                self.metrics_csv, self.folder.metrics_plot, title=self.data["scenario"]["name"], shown=self.rows.shown
            )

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

    def _resume_entry_state(self) -> str:
        return str((self._resume_entry or {}).get("state_file", "state file"))

    def _load_replay(self, state: RunState) -> None:
        if state.replay:
            entry = self._resume_entry or {}
            path = self.ckdir / state.replay
            load_replay(
                self.model.replay_buffer, vouched_bytes(path, entry.get("replay_sha256"), "replay buffer"), path
            )
