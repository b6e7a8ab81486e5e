"""Who plays the learner in each env of a stage: a built-in opponent, a checkpoint exported once to an
actor file in the run's `opponents/` folder, the learner's own latest checkpoint (self-play), or
members drawn from a weighted pool."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from piste.actor_file import FORMAT_VERSION, default_actor_path, format_version
from piste.errors import PisteError
from piste.players.actor import export_actor
from piste.players.resolve import BUILT_IN, resolve_opponent
from piste.run_folder import Manifest
from piste.seeds import derive_seed
from piste.training.generators import generators_kept


class StagePlayers:
    def __init__(self, data: dict[str, Any], ckdir: Path, oppdir: Path, manifest: Manifest) -> None:
        self.data = data
        self.algo: str = data["learner"]["algorithm"]
        self.n_envs: int = data["env"]["n_envs"]
        self.ckdir, self.oppdir, self.manifest = ckdir, oppdir, manifest

    def stage_zip(self, name: str) -> Path:
        e = self.manifest.find(name)
        if e is None:
            raise PisteError(f"stage `{name}` has no final checkpoint in {self.ckdir}")
        return self.ckdir / e["file"]

    def actor(self, ref: str, current_zip: Path | None = None, sampled: bool = False) -> str:
        """The engine name of a player reference (exporting checkpoints to actor files once; for a
        sampled player, again when the file predates actor files with action distributions)."""
        if ref in BUILT_IN:
            return ref
        # Exporting loads the checkpoint with SB3, which reseeds the global generators: keep them.
        with generators_kept():
            return self._export(ref, current_zip, sampled)

    def _export(self, ref: str, current_zip: Path | None, sampled: bool) -> str:
        if ref == "learner":
            assert current_zip is not None
            src = current_zip
        elif ref.startswith("stage:"):
            src = self.stage_zip(ref[len("stage:") :])
        else:
            return resolve_opponent(ref, cache_dir=self.oppdir, sampled=sampled)
        out = self.oppdir / default_actor_path(src).name
        if sampled and out.exists() and format_version(out) in (1, 2):
            # Exported before actor files held the distribution: kept for deterministic play.
            out = self.oppdir / f"v{FORMAT_VERSION}" / out.name
            out.parent.mkdir(exist_ok=True)
        if not out.exists():
            # The run's sport names the player record (a sumo learner is an ant, not a fencer).
            algorithm = self.algo if src.parent == self.ckdir else None
            export_actor(src, out, algorithm=algorithm, sport=self.data["env"]["rules"])
        return str(out)

    def at_stage_start(self, stage: dict[str, Any], latest_zip: Path | None) -> tuple[list[str], str | None]:
        """Who plays each env at the start of a stage (and the `self` opponent's actor, if any)."""
        n = self.n_envs
        opp = stage["opponent"]
        if isinstance(opp, str):
            return [self.actor(opp)] * n, None
        if opp["kind"] == "self":
            if opp["start"] == "learner":
                if latest_zip is None:
                    return ["stationary"] * n, None  # a fresh first learner has no checkpoint yet
                actor = self.actor("learner", latest_zip)
            else:
                actor = self.actor(opp["start"])
            return [actor] * n, actor
        return self.pool_draw(
            stage, np.random.default_rng(derive_seed(self.data["scenario"]["seed"], "pool", stage["name"]))
        ), None

    def pool_draw(self, stage: dict[str, Any], rng: np.random.Generator) -> list[str]:
        """One pool member per env, drawn by weight."""
        members = stage["opponent"]["members"]
        w = np.array([m["weight"] for m in members], dtype=np.float64)
        picks = rng.choice(len(members), size=self.n_envs, p=w / w.sum())
        return [self.actor(members[int(i)]["opponent"]) for i in picks]
