"""The results manifest (docs/results/runs.toml): which run folder produces which claim.

[[run]]                         # one per run folder (a grid cell's folder is its cell_KKK/)
name = "two_step_s0"            # its folder under docs/results/
folder = "two_step_s0"          # relative to the runs root (`piste results --runs DIR`)
claim = "table3"                # fig4, fig5, fig6, fig7 or table3
evaluation = "step1_vs_step2"   # table3 only: which of its final evaluations is the table
stands_for = "paper/match_rewards"  # optional, with cell: the run is also that scenario's cell
cell = 2                        # (studies.paper.stand_in checks that their training is the same)

[[evaluation]]                  # a table that is not inside one run folder (Table 2's cross evaluation)
name = "table2_s0"
file = "auxiliary_rewards/table2_without_against_with_opponent_penalty.json"
claim = "table2"
command = "piste run scenarios/paper/auxiliary_rewards.toml --out runs/auxiliary_rewards"
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from piste.errors import ConfigError
from studies.paper.claims import CLAIM_KEYS

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_KEYS = {
    "run": {"name", "folder", "claim", "evaluation", "stands_for", "cell"},
    "evaluation": {"name", "file", "claim", "command"},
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
            allowed = ("table2", "table3") if kind == "evaluation" else tuple(k for k in CLAIM_KEYS if k != "table2")
            if claim not in allowed:
                problems.append(f"{where}: claim {claim!r} is not one of {', '.join(allowed)}")
            if kind == "run" and claim == "table3" and not isinstance(item.get("evaluation"), str):
                problems.append(f"{where}: a table3 run needs evaluation = the name of its final evaluation")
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
                )
            )
    if problems:
        raise ConfigError(f"{path}: " + "; ".join(problems))
    return entries
