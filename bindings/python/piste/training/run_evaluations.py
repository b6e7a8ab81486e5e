"""A run's matches outside training: the periodic evaluations of a stage (rows of evaluations.csv), the
replays recorded at each stage's end, and the final evaluations (evaluation/NAME.json)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from piste.files import append_rows, write_atomically
from piste.players.resolve import BUILT_IN
from piste.run_folder import A_OUTCOMES, DISTINCT_MATCHES, EVALUATIONS_COLUMNS, Manifest, RunFolder
from piste.seeds import derive_seed
from piste.training.stage_players import StagePlayers


def evaluation_record(r: dict[str, Any], folder: Path) -> dict[str, Any]:
    """An evaluation's result as a run or grid folder keeps it: the commit that played it, and no
    absolute path of the machine (a shipped sport by name, every file relative to `folder`)."""
    from piste.training.checkpoints import source_commit
    from piste.training.run_setup import portable

    return {**portable(r, folder), "commit": source_commit()}


def replays_per_stage(data: dict[str, Any]) -> int:
    # Runs resumed from a run.json written before [report] existed record the default.
    return int(data.get("report", {}).get("replays_per_stage", 2))


class RunEvaluations:
    def __init__(self, data: dict[str, Any], out: Path, players: StagePlayers) -> None:
        self.data, self.out, self.players = data, out, players
        self.folder = RunFolder(out)

    def play(self, a: str, b: str, episodes: int, seed: int, **record: Any) -> dict[str, Any]:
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

    def stage_replays(self, si: int, stage: dict[str, Any], zpath: Path, opponents: list[str]) -> None:
        """Records the stage's final model against the stage's opponent into replays/NN_STAGE/."""
        n = replays_per_stage(self.data)
        if n == 0:
            return
        opp = stage["opponent"]
        actor = self.players.actor
        if isinstance(opp, dict) and opp["kind"] == "pool":
            best = max(m["weight"] for m in opp["members"])
            ref = next(m["opponent"] for m in opp["members"] if m["weight"] == best)
            b, label = actor(ref, zpath), ref
        elif isinstance(opp, dict):
            b = opponents[0]  # the self opponent now: the last refresh, or what the stage started with
            label = f"self ({b if b in BUILT_IN else Path(b).stem})"
        else:
            b, label = opponents[0], opp
        a = actor("learner", zpath)
        folder = self.folder.stage_replays(si, stage["name"])
        # Half the matches with the learner on the left (the first, for an odd count), half on the right.
        self.play(
            a,
            b,
            n,
            derive_seed(self.data["scenario"]["seed"], "replays", si),
            record=folder,
            record_count=n - n // 2,
            names=(f"learner ({zpath.name})", label),
        )

    def periodic(self, stage: dict[str, Any], zpath: Path, step: int, pos: int) -> None:
        """The stage's checkpoint `zpath` against each of `eval_against`: rows of evaluations.csv."""
        a = self.players.actor("learner", zpath)
        rows = []
        for ref in stage["eval_against"]:
            b = self.players.actor(ref, zpath)
            seed = derive_seed(self.data["scenario"]["seed"], "eval", step, ref)
            r = self.play(a, b, stage["eval_episodes"], seed)
            rows.append(
                {
                    "step": step,
                    "stage": stage["name"],
                    "stage_step": pos,
                    "a": zpath.name,
                    "b": ref,
                    "episodes": r["episodes"],
                    "seed": seed,
                    **{k: r["counts"][k] for k in A_OUTCOMES},
                    "score": f"{r['score']:.6f}",
                    "rules_sha256": r["rules_sha256"],
                    DISTINCT_MATCHES: r["distinct_matches"],
                }
            )
        columns: tuple[str, ...] = EVALUATIONS_COLUMNS
        # A run begun before the column existed keeps its header (its CSV stays one table).
        csv = self.folder.evaluations
        header = ""
        if csv.exists():
            with csv.open(encoding="utf-8") as f:
                header = f.readline()
        if not header or DISTINCT_MATCHES in header:
            columns = (*columns, DISTINCT_MATCHES)
        append_rows(csv, [{k: row[k] for k in columns} for row in rows], columns)

    def final(self, manifest: Manifest, ckdir: Path) -> list[dict[str, Any]]:
        """The scenario's [[evaluation]]s with the run's last checkpoint as `learner`."""
        from piste.evaluation import table

        final_zip = ckdir / manifest.entries[-1]["file"]
        out = []
        texts = []
        for ev in self.data["evaluation"]:
            sample = ev.get("sample", "none")
            a = self.players.actor(ev["a"], final_zip, sample in ("a", "both"))
            b = self.players.actor(ev["b"], final_zip, sample in ("b", "both"))
            n = replays_per_stage(self.data)
            record: dict[str, Any] = {}
            if n:
                record = {
                    "record": self.folder.final_replays(ev["name"]),
                    "record_count": n,
                    "names": (ev["a"], ev["b"]),
                }
            if sample != "none":
                record["sample"] = sample
            r = self.play(a, b, ev["episodes"], ev["seed"], **record)
            r["a"], r["b"] = ev["a"], ev["b"]
            r["name"] = ev["name"]
            if n:
                # relative to the run folder
                r["replays"]["folder"] = self.folder.final_replays(ev["name"]).relative_to(self.out).as_posix()
            kept = evaluation_record(r, self.out)
            write_atomically(self.folder.evaluation_json(ev["name"]), (json.dumps(kept, indent=2) + "\n").encode())
            texts.append(f"## {ev['name']}\n\n{table(r)}")
            out.append(r)
        if texts:
            write_atomically(self.folder.evaluation_text, ("\n".join(texts)).encode())
        return out
