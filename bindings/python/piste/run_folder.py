"""A run folder, named once: every file and folder `piste run` writes into it, the columns of its CSV files,
and the manifest of its checkpoints. The runner writes through `RunFolder`; the report, the command line,
the distributed runner and the results study read through it, so a name or a column has one home (as
`ipc/src/protocol.rs` declares the shared-memory payloads once).

    run.json              the run's facts: format, resolved scenario, versions, argv, commit
    scenario.toml         the resolved scenario
    metrics.csv           `METRICS_COLUMNS`: the outcome rates, a row every `[metrics] every` steps (no clock)
    times.csv             `TIMES_COLUMNS`: the wall time at each metrics row (the only file with a clock)
    evaluations.csv       `EVALUATIONS_COLUMNS` (and `distinct_matches`): the periodic evaluations
    evaluation/NAME.json  the final evaluations, and all of them as text in evaluation.txt
    checkpoints/          the SB3 zips, their state files and `manifest.json` (`Manifest`)
    opponents/            the actor files of the checkpoints that play
    plots/  replays/  clips/  tb/  report.html

A grid's cells are run folders of their own, `cell_KKK/` inside the grid's folder (`cell_folder`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from piste import _native
from piste.errors import PisteIOError
from piste.files import sha256_file, write_atomically

#: run.json's `format`: what a resume accepts. 2: the resume state is data only (JSON, .npy); 1 kept it
#: as pickles, and only `--trust-folder` resumes it (`piste.training.trusted`).
RUN_FORMAT = 2
RUN_JSON = "run.json"
SCENARIO = "scenario.toml"
METRICS = "metrics.csv"
TIMES = "times.csv"
EVALUATIONS = "evaluations.csv"
EVALUATION_TEXT = "evaluation.txt"
REPORT = "report.html"
CHECKPOINTS = "checkpoints"
MANIFEST = "manifest.json"
OPPONENTS = "opponents"
PLOTS = "plots"
EVALUATION = "evaluation"
REPLAYS = "replays"
CLIPS = "clips"
TENSORBOARD = "tb"

#: Outcomes from the learner's view, in table order: the engine's `SIDE_OUTCOMES` (but the physics
#: fault) with `foul_by_self` named for the learner.
LEARNER_OUTCOMES: tuple[str, ...] = tuple(
    "foul_by_learner" if o == "foul_by_self" else o for o in _native.SIDE_OUTCOMES[:-1]
)
#: Outcomes from player A's view (an evaluation's counts): the same, a foul by A or by B.
A_OUTCOMES: tuple[str, ...] = tuple(
    {"foul_by_self": "foul_by_a", "foul_by_opponent": "foul_by_b"}.get(o, o) for o in _native.SIDE_OUTCOMES[:-1]
)
METRICS_COLUMNS = ("step", "stage", "stage_step", "episodes", *LEARNER_OUTCOMES, "mean_length", "mean_return")
TIMES_COLUMNS = ("step", "elapsed_s", "steps_per_s")
EVALUATIONS_COLUMNS = (
    "step",
    "stage",
    "stage_step",
    "a",
    "b",
    "episodes",
    "seed",
    *A_OUTCOMES,
    "score",
    "rules_sha256",
)
#: The column evaluations.csv gained later: a run begun before it keeps its header without it.
DISTINCT_MATCHES = "distinct_matches"

MANIFEST_FORMAT = "piste-run-manifest"
MANIFEST_VERSION = 1


class Manifest:
    """`checkpoints/manifest.json`: every complete checkpoint, in order. It is rewritten (atomically)
    *after* the files it lists, so a kill -9 at any point leaves it naming only complete files."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / MANIFEST
        self.entries: list[dict[str, Any]] = []
        if self.path.exists():
            try:
                doc = json.loads(self.path.read_text())
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
                raise PisteIOError(f"{self.path}: unreadable manifest: {e}") from e
            except RecursionError:
                raise PisteIOError(f"{self.path}: unreadable manifest: nested too deeply to read") from None
            self.entries = _entries(self.path, doc)

    def add(self, entry: dict[str, Any]) -> None:
        self.entries.append(entry)
        doc = {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, "checkpoints": self.entries}
        write_atomically(self.path, (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode())

    def last_complete(self) -> dict[str, Any] | None:
        """The newest entry whose files exist with the recorded sha256 (a kill -9 cannot leave a
        half-written file under its name, but a file could still be lost or altered)."""
        for e in reversed(self.entries):
            model = self.folder / e["file"]
            state = self.folder / e["state_file"]
            try:
                if sha256_file(model) == e["sha256"] and sha256_file(state) == e["state_sha256"]:
                    return e
            except OSError:
                continue
        return None

    def find(self, stage: str) -> dict[str, Any] | None:
        """The stage's final checkpoint."""
        for e in self.entries:
            if e["stage"] == stage and e["kind"] == "stage_end":
                return e
        return None


def _entries(path: Path, doc: Any) -> list[dict[str, Any]]:
    """A manifest's entries, each checked to be one piste writes (what its readers rely on)."""
    entries = doc.get("checkpoints", []) if isinstance(doc, dict) else None
    if not isinstance(entries, list):
        raise PisteIOError(f"{path}: unreadable manifest: `checkpoints` is not a list")
    for i, e in enumerate(entries):
        index = e.get("stage_index") if isinstance(e, dict) else None
        if (
            not isinstance(e, dict)
            or not isinstance(e.get("file"), str)
            or not (index is None or (isinstance(index, int) and not isinstance(index, bool)))
            or not all(e.get(k) is None or isinstance(e[k], str) for k in ("kind", "stage", "sha256"))
        ):
            raise PisteIOError(f"{path}: unreadable manifest: checkpoint {i} is not an entry piste writes")
    return list(entries)


class RunFolder:
    """The paths of one run folder (nothing is read or made until asked)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    @property
    def run_json(self) -> Path:
        return self.root / RUN_JSON

    @property
    def scenario(self) -> Path:
        return self.root / SCENARIO

    @property
    def metrics(self) -> Path:
        return self.root / METRICS

    @property
    def times(self) -> Path:
        return self.root / TIMES

    @property
    def evaluations(self) -> Path:
        return self.root / EVALUATIONS

    @property
    def evaluation_text(self) -> Path:
        return self.root / EVALUATION_TEXT

    @property
    def checkpoints(self) -> Path:
        return self.root / CHECKPOINTS

    @property
    def opponents(self) -> Path:
        return self.root / OPPONENTS

    @property
    def plots(self) -> Path:
        return self.root / PLOTS

    @property
    def evaluation(self) -> Path:
        """The folder of the final evaluations' JSON files."""
        return self.root / EVALUATION

    @property
    def replays(self) -> Path:
        return self.root / REPLAYS

    @property
    def clips(self) -> Path:
        return self.root / CLIPS

    @property
    def tensorboard(self) -> Path:
        return self.root / TENSORBOARD

    def subfolders(self) -> tuple[Path, ...]:
        """The folders a run lays down before it trains (the folder itself first)."""
        return (self.root, self.checkpoints, self.opponents, self.plots, self.evaluation)

    def evaluation_json(self, name: str) -> Path:
        return self.evaluation / f"{name}.json"

    def stage_replays(self, stage_index: int, stage: str) -> Path:
        return self.replays / f"{stage_index:02d}_{stage}"

    def final_replays(self, evaluation: str) -> Path:
        return self.replays / "final" / evaluation

    def stage_plot(self, stage_index: int, stage: str) -> Path:
        return self.plots / f"{stage_index:02d}_{stage}.png"

    @property
    def metrics_plot(self) -> Path:
        return self.plots / "metrics.png"

    def manifest(self) -> Manifest:
        return Manifest(self.checkpoints)

    def final_checkpoint(self) -> Path:
        """The run's last checkpoint (PisteIOError when its manifest lists none)."""
        entries = self.manifest().entries
        if not entries or not isinstance(entries[-1], dict) or not isinstance(entries[-1].get("file"), str):
            raise PisteIOError(f"{self.checkpoints / MANIFEST}: no checkpoint is listed")
        return self.checkpoints / entries[-1]["file"]


def cell_folder(out: str | Path, cell: int, cells: int) -> Path:
    """Where a grid cell's run folder is: `out` itself for a one-cell scenario, else `out/cell_KKK`."""
    return Path(out) if cells == 1 else Path(out) / f"cell_{cell:03d}"
