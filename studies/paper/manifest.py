"""The results manifest (docs/results/runs.toml): which run folder produces which claim.

[[run]]                         # one per run folder (a grid cell's folder is its cell_KKK/)
name = "two_step_s0"            # its folder under docs/results/
folder = "two_step_s0"          # relative to the runs root (`piste results --runs DIR`)
claim = "table3"                # one of studies.paper.claims.RUN_CLAIMS
evaluation = "step1_vs_step2"   # a table's run: which of its final evaluations is the table
view = "a"                      # optional: the table from A's view (default) or B's ("b")
stages = ["step1_vs_stationary", "step1_self_play"]  # optional: the curves of these stages only
row = 0                         # authors_attribution only: the row of the claim it is
stands_for = "paper/match_rewards"  # optional, with cell: the run is also that scenario's cell
cell = 2                        # (studies.paper.stand_in checks that their training is the same)

[[evaluation]]                  # a table that is not inside one run folder (Table 2's cross evaluation)
name = "table2_s0"
file = "auxiliary_rewards/table2_without_against_with_opponent_penalty.json"
claim = "table2"                # one of studies.paper.claims.EVALUATION_CLAIMS
command = "piste run scenarios/paper/auxiliary_rewards.toml --out runs/auxiliary_rewards"
view = "b"                      # optional, as above; row too
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from piste.errors import ConfigError
from studies.paper.claims import ATTRIBUTION, EVALUATION_CLAIMS, RUN_CLAIMS

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_KEYS = {
    "run": {"name", "folder", "claim", "evaluation", "stands_for", "cell", "view", "stages", "row"},
    "evaluation": {"name", "file", "claim", "command", "view", "row"},
}
_NEEDED = {"run": ("name", "folder", "claim"), "evaluation": ("name", "file", "claim")}


@dataclass(frozen=True)
class Entry:
    kind: str  # "run" or "evaluation"
    name: str
    path: Path  # the run folder or the evaluation file, resolved against the runs root
    claim: str
    evaluation: str | None = None
    command: str | None = None
    shown: str = ""  # the path as the manifest gives it, under the runs root: RUNS/FOLDER
    stands_for: str | None = None  # a shipped scenario whose grid cell `cell` trains what this run trained
    cell: int | None = None
    view: str = "a"  # whose view a table reads its counts from: A's or B's ("b": A and B swapped)
    stages: tuple[str, ...] | None = None  # the run's curves restricted to these stages
    row: int | None = None  # the attribution row it is


def load_manifest(path: Path, runs_root: Path) -> list[Entry]:
    """The manifest's entries, every problem of the file named in one error."""
    try:
        raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as e:
        raise ConfigError(f"{path}: cannot read the results manifest ({e.strerror or e})") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not TOML: {e}") from None
    problems = [f"unknown table [{k}] (expected [[run]] or [[evaluation]])" for k in raw if k not in _KEYS]
    entries: list[Entry] = []
    names: set[str] = set()
    for kind in ("run", "evaluation"):
        items = raw.get(kind, [])
        if not isinstance(items, list):
            problems.append(f"{kind}: expected an array of tables [[{kind}]]")
            continue
        for i, item in enumerate(items):
            where = f"[[{kind}]] #{i + 1}"
            if not isinstance(item, dict):
                problems.append(f"{where}: expected a table")
                continue
            bad = sorted(set(item) - _KEYS[kind])
            if bad:
                problems.append(f"{where}: unknown key {bad[0]!r} (known: {', '.join(sorted(_KEYS[kind]))})")
            lacking = [k for k in _NEEDED[kind] if not isinstance(item.get(k), str) or not item[k]]
            if lacking:
                problems.append(f"{where}: needs {', '.join(lacking)} (text)")
                continue
            name, claim = item["name"], item["claim"]
            if not _NAME.match(name):
                problems.append(f"{where}: name {name!r} must be a plain folder name (letters, digits, _ . -)")
            if name in names:
                problems.append(f"{where}: name {name!r} is used twice")
            names.add(name)
            allowed = EVALUATION_CLAIMS if kind == "evaluation" else RUN_CLAIMS
            if claim not in allowed:
                problems.append(f"{where}: claim {claim!r} is not one of {', '.join(allowed)}")
            tabled = claim in EVALUATION_CLAIMS
            if kind == "run" and tabled and not isinstance(item.get("evaluation"), str):
                problems.append(f"{where}: a {claim} run needs evaluation = the name of its final evaluation")
            view = item.get("view", "a")
            if view not in ("a", "b") or (view == "b" and not tabled):
                problems.append(f'{where}: view must be "a" or "b", and only for a table\'s entry, not {view!r}')
            stages = item.get("stages")
            if stages is not None and not (
                isinstance(stages, list) and stages and all(isinstance(x, str) and x for x in stages)
            ):
                problems.append(f"{where}: stages must be a list of the run's stage names")
            row = item.get("row")
            if (row is None) == (claim == ATTRIBUTION.key) or (
                row is not None
                and (isinstance(row, bool) or not isinstance(row, int) or not 0 <= row < len(ATTRIBUTION.rows))
            ):
                problems.append(
                    f"{where}: row goes with claim {ATTRIBUTION.key!r} alone, a whole number in [0, {len(ATTRIBUTION.rows) - 1}]"
                )
            stands_for, cell = item.get("stands_for"), item.get("cell")
            if (stands_for is None) != (cell is None):
                problems.append(f"{where}: stands_for and cell go together (a shipped scenario and its grid cell)")
            elif stands_for is not None and (
                not isinstance(stands_for, str) or not isinstance(cell, int) or isinstance(cell, bool) or cell < 0
            ):
                problems.append(
                    f"{where}: stands_for must be a shipped scenario's name (or a scenario file) and cell a whole number >= 0"
                )
            key = "folder" if kind == "run" else "file"
            rel = item[key]
            if Path(rel).is_absolute() or ".." in Path(rel).parts:
                problems.append(f"{where}: {key} {rel!r} leaves the runs root (give a path inside it, without `..`)")
                continue
            entries.append(
                Entry(
                    kind,
                    name,
                    runs_root / rel,
                    claim,
                    item.get("evaluation"),
                    item.get("command"),
                    f"RUNS/{rel}",
                    stands_for if isinstance(stands_for, str) else None,
                    cell if isinstance(cell, int) else None,
                    view if view in ("a", "b") else "a",
                    tuple(stages) if isinstance(stages, list) else None,
                    row if isinstance(row, int) else None,
                )
            )
    if problems:
        raise ConfigError(f"{path}: " + "; ".join(problems))
    return entries


def first_names(entries: list[Entry]) -> dict[Path, str]:
    """Each evaluation file's first entry: several entries naming one file share one copy of it in
    docs/results/, under that entry's name."""
    out: dict[Path, str] = {}
    for e in entries:
        if e.kind == "evaluation":
            out.setdefault(e.path, e.name)
    return out
