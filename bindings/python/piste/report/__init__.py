"""`report.html`: one static page that shows a run folder (or a tournament folder, or a grid) to a person.

`write_report(run_dir)` reads what `piste run` (or `piste tournament`) left in the folder and writes
`run_dir/report.html`: the scenario and versions, the outcome curves, the final evaluation tables in
the paper's layout, the periodic evaluations, Elo ratings, and the rendered clips. The page opens
from disk: no server, no network (no CDN, no web fonts, no scripts; the CSS is inline), and every
link is relative to the folder, so the folder can be copied or archived whole.

Every section is there only when its files are; a missing file is said plainly, and a damaged one
(JSON or CSV that does not parse, a PNG that is not one) drops its section with a note naming the
file and the problem, never an exception. The page is deterministic: the same folder gives the same
bytes (listings are sorted, and nothing about the moment it was written goes in).

The modules: `files` reads the folder's files, `sections` turns them into blocks (`blocks`), and
`html` renders the blocks through the Jinja2 template `templates/page.html.j2`; `grid` is the page
over a scenario grid's cells.
"""

from __future__ import annotations

from pathlib import Path

from piste.errors import ConfigError, PisteIOError
from piste.files import write_atomically
from piste.report import sections
from piste.report.blocks import Page, note
from piste.report.html import render_page
from piste.report.sections import EVAL_CSV_COLUMNS, METRIC_COLUMNS, TABLE_COLUMNS
from piste.run_folder import METRICS, REPORT, RUN_JSON, SCENARIO

__all__ = ["EVAL_CSV_COLUMNS", "METRIC_COLUMNS", "REPORT", "TABLE_COLUMNS", "render_report", "write_report"]


def render_report(run_dir: Path) -> str:
    """The HTML of `run_dir`'s report (what `write_report` writes)."""
    root = _check_dir(run_dir)
    is_run = any((root / f).is_file() for f in (RUN_JSON, SCENARIO, METRICS))
    is_tournament = any((root / f).is_file() for f in ("ratings.csv", "cross_table.csv", "tournament.json"))
    kind = "run" if is_run or not is_tournament else "tournament"
    p = Page(root)
    scenario = p.guarded("the header", sections.header, p, kind) or {}
    meta = scenario.get("scenario")
    name = meta.get("name") if isinstance(meta, dict) else None
    if kind == "run":
        if not is_run:
            p.add(
                note(
                    f"{p.name} holds none of the files of a piste run (run.json, scenario.toml, metrics.csv) "
                    "or of a piste tournament (ratings.csv, cross_table.csv, tournament.json)."
                )
            )
        evals, notes = p.guarded("the final evaluations", sections.load_evaluations, p) or ([], [])
        p.guarded("the outcome curves", sections.curves, p, evals)
        p.guarded("the evaluations", sections.evaluations, p, evals, notes)
        p.guarded("the ratings", sections.ratings, p, evals)
        p.guarded("the clips", sections.clips, p)
    else:
        p.guarded("the ratings", sections.ratings, p, [])
    return render_page(f"piste {kind}: {name or p.name}", p.blocks)


def _check_dir(run_dir: Path) -> Path:
    root = Path(run_dir)
    if not root.exists():
        raise ConfigError(f"{root}: no such folder; give the folder `piste run` or `piste tournament` wrote")
    if not root.is_dir():
        raise ConfigError(f"{root}: not a folder; give the folder `piste run` or `piste tournament` wrote")
    return root


def write_report(run_dir: Path) -> Path:
    """Writes `run_dir/report.html` (atomically) and returns its path.

    Raises ConfigError when `run_dir` is not an existing folder, PisteIOError when the page cannot
    be written there. Damaged or missing files in the folder never raise: the page says what is wrong.
    """
    text = render_report(run_dir)
    out = Path(run_dir) / REPORT
    try:
        write_atomically(out, text.encode("utf-8"))
    except OSError as e:
        raise PisteIOError(f"{out}: cannot write the report ({e.strerror or e})") from e
    return out
