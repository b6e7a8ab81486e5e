"""`report.html` of a grid: one page over the cells of a scenario grid (`OUT/cell_KKK/`).

The paper's figures compare cells, so the page puts each final evaluation's outcome table of every
cell side by side (one column per cell, the grid values heading it), then the grid's
`[[cross_evaluation]]`s (one cell's final checkpoint against another's), and links each cell's own
report. It reads only the files (`run.json`, `evaluation/NAME.json`, the grid's `NAME.json` of each
cross evaluation), opens from disk like a cell's report, and is deterministic: the same folders give the same bytes. A cell that has not
finished (or failed) is shown as such, never an exception; so is a damaged file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from piste.errors import PisteIOError
from piste.evaluation import shown_outcomes
from piste.files import write_atomically
from piste.report.blocks import Block, Bold, Heading, Link, missing, note, table, what
from piste.report.files import pct
from piste.report.html import render_page
from piste.report.sections import TABLE_COLUMNS
from piste.run_folder import REPORT, RunFolder, cell_folder
from piste.words import plural


def _label(overrides: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in overrides.items()) or "(no overrides)"


def _evaluation(f: Path) -> dict[str, Any] | str:
    """An evaluation's JSON, or why it cannot be read (a string)."""
    try:
        r = json.loads(f.read_text(encoding="utf-8"))
        int(r["episodes"]), r["counts"], r["foul_as_loss"], float(r["score"]), shown_outcomes(r)
        return r
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        return f"{f.name} cannot be read: {e}"


def _evaluations(folder: Path) -> dict[str, dict[str, Any] | str]:
    """A cell's final evaluations by name, or why one cannot be read (a string)."""
    return {f.stem: _evaluation(f) for f in sorted(RunFolder(folder).evaluation.glob("*.json"))}


def _outcomes(head: list[str], results: list[dict[str, Any] | str]) -> list[Block]:
    """The two outcome tables (normal scoring, a foul as a loss) with one column per result ("-" for
    one that is missing or damaged); a row per outcome the sport can give or that occurred, and for a
    sport without fouls (sumo) the first table only, with the score."""
    blocks: list[Block] = []
    shown = {k for r in results if isinstance(r, dict) for k in shown_outcomes(r)}
    tables = [("normal scoring", "counts")]
    if not shown or any(k.startswith("foul_") for k in shown):
        tables.append(("foul counts as loss", "foul_as_loss"))
    for title, key in tables:
        body: list[list[Any]] = []
        for col, field in TABLE_COLUMNS:
            if (shown and field not in shown) or (key == "foul_as_loss" and field.startswith("foul_by")):
                continue
            body.append(
                [col, *(pct(float(r[key][field]), int(r["episodes"])) if isinstance(r, dict) else "-" for r in results)]
            )
        if key == tables[-1][1]:
            body.append(
                [
                    Bold("score of A"),
                    *(Bold(f"{float(r['score']):.4f}") if isinstance(r, dict) else "-" for r in results),
                ]
            )
        blocks += [Heading(3, title), table(["", *head], body, left=1, cls="wide")]
    return blocks


def render_grid_report(
    out: Path,
    cells: list[dict[str, Any]],
    name: str,
    status: dict[int, str] | None = None,
    cross: list[dict[str, Any]] | None = None,
) -> str:
    """The page for the grid whose cell overrides are `cells` (in order), run into `out`; `cross`, the
    scenario's `[[cross_evaluation]]` tables (name, a, b, episodes, sample)."""
    out = Path(out)
    status = status or {}
    blocks: list[Block] = [
        Heading(1, f"piste grid: {name}"),
        what(
            f"{plural(len(cells), 'cell')}, each a run folder with its own report; the final evaluations of every "
            "cell side by side below (from A's view, a foul counted as a loss in the second table)."
        ),
    ]
    rows, evals = [], []
    for k, overrides in enumerate(cells):
        folder = cell_folder(out, k, len(cells))
        rel = folder.relative_to(out).as_posix() if folder != out else "."
        done = (folder / REPORT).is_file()
        state = status.get(k) or ("done" if done else "not finished")
        rows.append([Link(f"{rel}/{REPORT}", f"cell {k}") if done else f"cell {k}", _label(overrides), state])
        evals.append(_evaluations(folder) if done else {})
    blocks += [Heading(2, "Cells"), table(["cell", "grid values", "outcome"], rows, left=3)]
    names = sorted({n for e in evals for n in e})
    for ev in names:
        blocks.append(Heading(2, f"Final evaluation {ev}"))
        first = next((e[ev] for e in evals if isinstance(e.get(ev), dict)), None)
        if isinstance(first, dict):
            blocks.append(
                what(
                    f"A = {first.get('a')}, B = {first.get('b')}; {plural(int(first.get('episodes') or 0), 'episode')} per cell"
                )
            )
        blocks += _outcomes([f"cell {k}" for k in range(len(cells))], [e.get(ev, "") for e in evals])
        blocks += [note(f"cell {k}: {e[ev]}") for k, e in enumerate(evals) if isinstance(e.get(ev), str)]
    if not names:
        blocks.append(missing("No cell has a final evaluation yet."))
    for cx in cross or []:
        blocks += [
            Heading(2, f"Cross evaluation {cx['name']}"),
            what(
                f"The final checkpoint of cell {cx['a']} (A) against that of cell {cx['b']} (B), {cx['episodes']} "
                f"episodes, half with each on the left ([[cross_evaluation]], written to {cx['name']}.json)"
                + (f"; sampling: {cx['sample']}" if cx.get("sample", "none") != "none" else "")
                + "."
            ),
        ]
        f = out / f"{cx['name']}.json"
        if not f.is_file():
            blocks.append(
                missing(f"Not run: `piste run` of the whole grid runs it once cells {cx['a']} and {cx['b']} are done.")
            )
            continue
        r = _evaluation(f)
        blocks += _outcomes([f"cell {cx['a']} against cell {cx['b']}"], [r])
        if isinstance(r, str):
            blocks.append(note(r))
    return render_page(f"piste grid: {name}", blocks)


def write_grid_report(
    out: Path,
    cells: list[dict[str, Any]],
    name: str,
    status: dict[int, str] | None = None,
    cross: list[dict[str, Any]] | None = None,
) -> Path:
    """Writes `out/report.html` for the grid (atomically) and returns its path."""
    path = Path(out) / REPORT
    try:
        write_atomically(path, render_grid_report(out, cells, name, status, cross).encode("utf-8"))
    except OSError as e:
        raise PisteIOError(f"{path}: cannot write the grid's report ({e.strerror or e})") from e
    return path
