"""`report.html`: one static page that shows a run folder (or a tournament folder) to a person.

`write_report(run_dir)` reads what `piste run` (or `piste tournament`) left in the folder and writes
`run_dir/report.html`: the scenario and versions, the outcome curves, the final evaluation tables in
the paper's layout, the periodic evaluations, Elo ratings, and the rendered clips. The page opens
from disk: no server, no network (no CDN, no web fonts, no scripts; the CSS is inline), and every
link is relative to the folder, so the folder can be copied or archived whole.

Every section is there only when its files are; a missing file is said plainly, and a damaged one
(JSON or CSV that does not parse, a PNG that is not one) drops its section with a note naming the
file and the problem, never an exception. The page is deterministic: the same folder gives the same
bytes (listings are sorted, and nothing about the moment it was written goes in).
"""

from __future__ import annotations

import csv
import html
import io
import json
import re
import shlex
import struct
import tomllib
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any
from urllib.parse import quote

from piste.checkpoints import write_atomically
from piste.errors import ConfigError, PisteIOError

REPORT = "report.html"
VIDEO = (".mp4", ".webm")
IMAGE = (".gif", ".png", ".apng", ".webp")
#: The paper's columns (Tables 2 and 3), and their keys in `counts` and `foul_as_loss`.
TABLE_COLUMNS = (("win", "win"), ("lose", "lose"), ("draw", "draw"), ("foul by A", "foul_by_a"),
                 ("foul by B", "foul_by_b"), ("foul by both", "foul_by_both"), ("timeout", "timeout"))
EVAL_CSV_COLUMNS = ("step", "stage", "a", "b", "episodes", "win", "lose", "draw", "foul_by_a", "foul_by_b",
                    "foul_by_both", "timeout", "score")
METRIC_COLUMNS = ("win", "lose", "draw", "foul_by_learner", "foul_by_opponent", "foul_by_both", "timeout")

CSS = """
:root { color-scheme: light; }
body { font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif;
       color: #1d232b; background: #fbfbfc; margin: 0; }
main { max-width: 1180px; margin: 0 auto; padding: 24px 28px 64px; }
h1 { font-size: 1.7em; margin: 0.2em 0 0.1em; }
h2 { font-size: 1.3em; margin: 2em 0 0.3em; padding-bottom: 0.2em; border-bottom: 2px solid #d5dbe3; }
h3 { font-size: 1.05em; margin: 1.4em 0 0.3em; }
p.what { color: #4a5563; margin: 0.2em 0 0.8em; }
p.lede { font-size: 1.05em; margin: 0.2em 0 1em; }
.note { background: #fff6e0; border-left: 4px solid #e0a100; padding: 6px 12px; margin: 8px 0; }
.missing { color: #5b6470; font-style: italic; }
table { border-collapse: collapse; margin: 6px 0 12px; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid #d5dbe3; padding: 3px 9px; text-align: right; }
th { background: #eef1f5; font-weight: 600; }
.scroll { overflow-x: auto; }
table.wide { font-size: 0.87em; }
table.wide th, table.wide td { padding: 3px 6px; }
td.l, th.l { text-align: left; }
table.facts td, table.facts th { text-align: left; vertical-align: top; }
table.facts th { width: 11em; }
code, pre { font-family: ui-monospace, "SFMono-Regular", Menlo, Consolas, "Liberation Mono", monospace; font-size: 0.9em; }
pre { background: #f0f2f5; border: 1px solid #d5dbe3; padding: 10px 12px; overflow: auto; max-height: 32em; }
details summary { cursor: pointer; color: #2a5db0; }
figure { margin: 10px 0 22px; }
figure img, figure video { max-width: 100%; height: auto; border: 1px solid #d5dbe3; background: #fff; }
figure video { width: 100%; }
figcaption { color: #4a5563; font-size: 0.92em; }
.grid { display: flex; flex-wrap: wrap; gap: 18px; }
.grid figure { flex: 1 1 480px; margin: 0; }
a { color: #2a5db0; }
ul.files { columns: 2; }
"""


class _Damaged(Exception):
    """A file that exists but cannot be used; the message says why."""


def _esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _href(rel: str) -> str:
    """A relative link, URL-quoted and escaped for an attribute."""
    return _esc(quote(rel, safe="/"))


def _link(rel: str, text: str | None = None) -> str:
    return f'<a href="{_href(rel)}">{_esc(rel if text is None else text)}</a>'


def _note(text: str) -> str:
    return f'<p class="note">{_esc(text)}</p>'


def _missing(text: str) -> str:
    return f'<p class="missing">{_esc(text)}</p>'


def _what(text: str) -> str:
    return f'<p class="what">{_esc(text)}</p>'


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise _Damaged(f"not UTF-8 text ({e.reason} at byte {e.start})") from None
    except OSError as e:
        raise _Damaged(f"cannot be read ({e.strerror or e})") from None


def _read_json(path: Path) -> Any:
    try:
        return json.loads(_read_text(path))
    except json.JSONDecodeError as e:
        raise _Damaged(f"not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from None


def _read_csv(path: Path, required: Iterable[str]) -> list[dict[str, str]]:
    text = _read_text(path)
    try:
        reader = csv.DictReader(io.StringIO(text, newline=""), strict=True)
        header = reader.fieldnames or []
        missing = [c for c in required if c not in header]
        if missing:
            raise _Damaged(f"no column {', '.join(repr(c) for c in missing)} in its header")
        rows = []
        for row in reader:
            if None in row or any(v is None for v in row.values()):
                raise _Damaged(f"line {reader.line_num} does not have the header's {len(header)} fields")
            rows.append(row)
        return rows
    except csv.Error as e:
        raise _Damaged(f"not valid CSV ({e})") from None


def _num(row: dict[str, str], key: str, kind: Callable[[str], Any] = float) -> Any:
    try:
        return kind(row[key])
    except (KeyError, TypeError, ValueError):
        raise _Damaged(f"{key} = {row.get(key)!r} is not a number") from None


def _image_size(path: Path) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR or a GIF's logical screen; _Damaged for anything else."""
    try:
        with path.open("rb") as f:
            head = f.read(32)
    except OSError as e:
        raise _Damaged(f"cannot be read ({e.strerror or e})") from None
    if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR" and len(head) >= 24:
        w, h = struct.unpack(">II", head[16:24])
    elif head[:6] in (b"GIF87a", b"GIF89a") and len(head) >= 10:
        w, h = struct.unpack("<HH", head[6:10])
    else:
        raise _Damaged("not a PNG or GIF image (bad header)")
    if not (0 < w < 1 << 16 and 0 < h < 1 << 16):
        raise _Damaged(f"an image of {w}x{h} pixels")
    return w, h


def _img(root: Path, rel: str, alt: str, caption: str) -> str:
    """A figure with the image at its own size (scaled down to fit), or a note when it is damaged."""
    try:
        w, h = _image_size(root / rel)
    except _Damaged as e:
        return _note(f"{rel}: {e}; not shown")
    return (f'<figure><a href="{_href(rel)}"><img src="{_href(rel)}" alt="{_esc(alt)}" width="{w}" height="{h}"></a>'
            f"<figcaption>{_esc(caption)} ({_link(rel)})</figcaption></figure>")


def _pct(x: float, n: float) -> str:
    return f"{100.0 * x / n:.2f}%" if n else "n/a"


def _table(head: list[str] | None, rows: list[list[str]], left: int = 0, cls: str = "") -> str:
    """An HTML table (no header row when `head` is None); cells are already-escaped HTML; the first
    `left` columns are left-aligned."""
    def cells(tag: str, row: list[str]) -> str:
        lft = ' class="l"'
        return "".join(f"<{tag}{lft if k < left else ''}>{c}</{tag}>" for k, c in enumerate(row))

    c = f' class="{cls}"' if cls else ""
    body = "".join(f"<tr>{cells('td', r)}</tr>" for r in rows)
    thead = f"<thead><tr>{cells('th', head)}</tr></thead>" if head is not None else ""
    return f'<div class="scroll"><table{c}>{thead}<tbody>{body}</tbody></table></div>'


def _stage_label(stem: str) -> str:
    """`00_vs_stationary` -> `stage 0, vs_stationary`; `00_vs_stationary-2` (a stage's second clip)
    -> `stage 0, vs_stationary, match 2`; `final_evaluation_0` -> `final evaluation evaluation_0`;
    anything else stays as it is."""
    m = re.fullmatch(r"(\d+)_(.+?)(?:-(\d+))?", stem)
    if m:
        return f"stage {int(m.group(1))}, {m.group(2)}" + (f", match {m.group(3)}" if m.group(3) else "")
    if stem.startswith("final_") and len(stem) > len("final_"):
        return f"final evaluation {stem[len('final_'):]}"
    return stem


def _files(folder: Path) -> list[Path]:
    try:
        return sorted((p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")), key=lambda p: p.name)
    except OSError:
        return []


class _Page:
    def __init__(self, root: Path) -> None:
        self.root = root
        self.name = root.resolve().name  # also for "."
        self.parts: list[str] = []

    def add(self, *html_parts: str) -> None:
        self.parts.extend(html_parts)

    def exists(self, rel: str) -> bool:
        return (self.root / rel).is_file()

    def guarded(self, what: str, fn: Callable[..., Any], *args: Any) -> Any:
        """Runs one section; if it fails in a way the checks above did not foresee, the page keeps the
        other sections and says which one is missing and why (a report never crashes on its input)."""
        mark = len(self.parts)
        try:
            return fn(*args)
        except Exception as e:  # noqa: BLE001 - shown in the page instead
            del self.parts[mark:]
            self.add(_note(f"{what} could not be shown: {type(e).__name__}: {e}"))
            return None

    def section(self, anchor: str, title: str, what: str) -> None:
        self.add(f'<section id="{_esc(anchor)}"><h2>{_esc(title)}</h2>', _what(what))

    def end(self) -> None:
        self.add("</section>")


# ---- the sections ---------------------------------------------------------------------------------

def _header(p: _Page, kind: str) -> dict[str, Any]:
    """The title, the description and the facts; returns the scenario (resolved) when there is one."""
    run: dict[str, Any] = {}
    notes = []
    scenario: dict[str, Any] = {}
    if p.exists("run.json"):
        try:
            run = _read_json(p.root / "run.json")
            if not isinstance(run, dict):
                raise _Damaged("not a JSON object")
            scenario = sc if isinstance(sc := run.get("scenario"), dict) else {}
        except _Damaged as e:
            notes.append(f"run.json: {e}; the facts below come from scenario.toml alone")
            run = {}
    toml_text = None
    if p.exists("scenario.toml"):
        try:
            toml_text = _read_text(p.root / "scenario.toml")
            if not scenario:
                scenario = tomllib.loads(toml_text)
        except _Damaged as e:
            notes.append(f"scenario.toml: {e}")
        except tomllib.TOMLDecodeError as e:
            notes.append(f"scenario.toml: not valid TOML ({e})")
    meta = scenario.get("scenario", {}) if isinstance(scenario.get("scenario"), dict) else {}
    tour = None
    if kind == "tournament" and p.exists("tournament.json"):
        try:
            tour = _read_json(p.root / "tournament.json")
            if not isinstance(tour, dict):
                raise _Damaged("not a JSON object")
        except _Damaged as e:
            notes.append(f"tournament.json: {e}")
            tour = None

    if kind == "tournament":
        title = f"piste tournament: {p.name}"
        lede = "A round robin: every pair of players fenced the same number of matches, half on each side."
    else:
        title = f"piste run: {meta.get('name') or p.name}"
        lede = str(meta.get("description") or "")
    p.add(f"<header><h1>{_esc(title)}</h1>")
    if lede:
        p.add(f'<p class="lede">{_esc(lede)}</p>')
    p.add(_what("This page shows what is in this folder; every file it names is linked relative to the folder, "
                "and it needs no server or network."))
    p.add(*(_note(n) for n in notes))

    facts: list[tuple[str, str]] = []
    if kind == "run":
        facts.append(("folder", _esc(p.name)))
        if meta.get("reproduces"):
            facts.append(("reproduces", _esc(meta["reproduces"])))
        if "seed" in meta:
            facts.append(("seed", _esc(meta["seed"])))
        env = scenario.get("env", {}) if isinstance(scenario.get("env"), dict) else {}
        if env.get("rules"):
            facts.append(("rules", f"<code>{_esc(env['rules'])}</code>"))
        if env.get("rules_sha256"):
            facts.append(("rules sha256", f"<code>{_esc(env['rules_sha256'])}</code>"))
        if isinstance(env.get("params"), dict) and env["params"]:
            facts.append(("rule overrides", _esc(", ".join(f"{k} = {v}" for k, v in env["params"].items()))))
        learner = scenario.get("learner", {}) if isinstance(scenario.get("learner"), dict) else {}
        if learner.get("algorithm"):
            facts.append(("learner", _esc(f"{learner['algorithm']} on {learner.get('device', '?')}")))
        rs = scenario.get("run", {}) if isinstance(scenario.get("run"), dict) else {}
        if rs.get("steps_scale") not in (None, 1, 1.0):
            facts.append(("steps scale", _esc(rs["steps_scale"])))
    elif tour is not None:
        for key, label in (("episodes_per_pairing", "episodes per pairing"), ("seed", "seed"), ("rules", "rules"),
                           ("rules_sha256", "rules sha256")):
            if key in tour:
                facts.append((label, f"<code>{_esc(tour[key])}</code>" if key.startswith("rules") else _esc(tour[key])))
        if isinstance(tour.get("players"), list):
            facts.append(("players", _esc(", ".join(map(str, tour["players"])))))
    versions = run.get("versions")
    if isinstance(versions, dict):
        facts.append(("versions", _esc(", ".join(f"{k} {v}" for k, v in versions.items()))))
    if "format" in run:
        facts.append(("run folder format", _esc(run["format"])))
    if isinstance(run.get("argv"), list):
        facts.append(("command", f"<code>{_esc(shlex.join(['piste', *map(str, run['argv'])]))}</code>"))
    if facts:
        p.add(_table(None, [[f"<b>{k}</b>", v] for k, v in facts], left=2, cls="facts"))

    stages = scenario.get("stage") if isinstance(scenario.get("stage"), list) else []
    if stages and all(isinstance(s, dict) for s in stages):
        rows = []
        for k, s in enumerate(stages):
            opp = s.get("opponent")
            opp = opp if isinstance(opp, str) else json.dumps(opp, sort_keys=True)
            rows.append([_esc(k), _esc(s.get("name", "")), _esc(s.get("steps", "")), _esc(opp)])
        p.add("<h3>Stages</h3>", _what("The training stages in order: the learner's steps in each, and whom it fenced."),
              _table(["#", "stage", "steps", "opponent"], rows, left=4))

    links = [rel for rel in ("scenario.toml", "run.json", "metrics.csv", "evaluations.csv", "evaluation.txt", "times.csv",
                             "checkpoints/manifest.json", "cross_table.csv", "ratings.csv", "tournament.json")
             if p.exists(rel)]
    if (p.root / "tb").is_dir():
        links.append("tb/")
    if links:
        p.add("<h3>Files</h3>", '<ul class="files">', *(f"<li>{_link(r)}</li>" for r in links), "</ul>")
        if "tb/" in links:
            p.add(_what("tb/ holds TensorBoard logs: tensorboard --logdir tb"))
    if toml_text is not None:
        p.add("<details><summary>The resolved scenario (scenario.toml): every key with the value this run used</summary>",
              f"<pre>{_esc(toml_text)}</pre></details>")
    elif kind == "run":
        p.add(_missing("scenario.toml is missing, so the resolved scenario cannot be shown."))
    p.add("</header>")
    return scenario


def _curves(p: _Page) -> None:
    p.section("curves", "Outcomes during training",
              "How often the learner won, lost, drew, fouled, was fouled or timed out, over a rolling window of its "
              "most recent training episodes, against training steps (as in the paper's Figs. 4-7).")
    plots = [f for f in _files(p.root / "plots") if f.suffix.lower() == ".png"]
    if not plots:
        p.add(_missing("No plots were drawn (plots/ holds no PNG files); they are drawn at the end of each stage."))
    else:
        main = [f for f in plots if f.name == "metrics.png"]
        rest = [f for f in plots if f.name != "metrics.png"]
        for f in main:
            p.add(_img(p.root, f"plots/{f.name}", "outcome probabilities against training steps, the whole run",
                       "The whole run"))
        if rest:
            p.add("<h3>At the end of each stage</h3>", '<div class="grid">')
            for f in rest:
                label = _stage_label(f.stem)
                p.add(_img(p.root, f"plots/{f.name}", f"outcome probabilities up to the end of {label}",
                           f"After {label}"))
            p.add("</div>")
    if p.exists("metrics.csv"):
        try:
            rows = _read_csv(p.root / "metrics.csv", ("step", "stage", "episodes", *METRIC_COLUMNS))
            last: dict[str, dict[str, str]] = {}
            for r in rows:
                last[r["stage"]] = r
            if last:
                table = []
                for stage, r in last.items():
                    table.append([_esc(stage), _esc(_num(r, "step", int)), _esc(_num(r, "episodes", int)),
                                  *(_esc(_pct(_num(r, c), 1)) for c in METRIC_COLUMNS)])
                p.add("<h3>Rates at the end of each stage</h3>",
                      _what("The last row of metrics.csv in each stage: the rates over the window of most recent "
                            "episodes (episodes is how many finished episodes that window held)."),
                      _table(["stage", "step", "episodes", "win", "lose", "draw", "foul by learner",
                              "foul by opponent", "foul by both", "timeout"], table, left=1))
            else:
                p.add(_missing("metrics.csv has no rows yet."))
        except _Damaged as e:
            p.add(_note(f"metrics.csv: {e}; its table is not shown"))
    else:
        p.add(_missing("metrics.csv is missing."))
    p.end()


def _evaluation_table(r: dict[str, Any]) -> str:
    """One final evaluation in the paper's layout (Tables 2 and 3), from A's view."""
    if not isinstance(r, dict):
        raise _Damaged("not a JSON object")
    try:
        n = int(r["episodes"])
        c, f = r["counts"], r["foul_as_loss"]
        normal = [_esc(_pct(float(c[k]), n)) for _, k in TABLE_COLUMNS]
        as_loss = [_esc(_pct(float(f[k]), n)) if k in f else "n/a" for _, k in TABLE_COLUMNS]
        score, length = float(r["score"]), float(r["mean_length"])
        a, b = str(r["a"]), str(r["b"])
    except KeyError as e:
        raise _Damaged(f"no key {e}") from None
    except (TypeError, ValueError) as e:
        raise _Damaged(f"a value of the wrong type ({e})") from None
    if n < 1:
        raise _Damaged(f"episodes = {n}")
    if not 0.0 <= score <= 1.0:
        raise _Damaged(f"score = {score}, outside [0, 1]")
    name = str(r.get("name", ""))
    out = [f"<h3>{_esc(name)}: {_esc(a)} against {_esc(b)}</h3>"]
    sides = ""
    halves = r.get("halves")
    if isinstance(halves, list) and halves and isinstance(halves[0], dict) and isinstance(halves[0].get("episodes"), int):
        sides = f", A on the left in {halves[0]['episodes']} and on the right in {n - halves[0]['episodes']}"
    facts = f"A = {a}, B = {b}; {n} episodes{sides}; seed {r.get('seed', '?')}"
    out.append(_what(facts))
    out.append(_table(["scoring", *(h for h, _ in TABLE_COLUMNS)],
                      [["normal", *normal], ["foul counts as loss", *as_loss]], left=1))
    extra = f"Score of A: <b>{score:.4f}</b> (win 1, draw or timeout 1/2, loss 0; a foul counts as a loss). " \
            f"Mean length: {length:.1f} steps."
    if isinstance(c, dict) and c.get("physics_fault"):
        extra += f" Physics faults: {_esc(c['physics_fault'])}."
    out.append(f"<p>{extra}</p>")
    return "".join(out)


def _load_evaluations(p: _Page) -> tuple[list[tuple[str, dict[str, Any]]], list[str]]:
    """The final evaluations that parse (by file name), and a note for each that does not."""
    good, notes = [], []
    for f in _files(p.root / "evaluation"):
        if f.suffix != ".json":
            continue
        rel = f"evaluation/{f.name}"
        try:
            r = _read_json(f)
            _evaluation_table(r)  # validates
            good.append((rel, r))
        except _Damaged as e:
            notes.append(f"{rel}: {e}; this evaluation is not shown")
    return good, notes


def _evaluations(p: _Page, evals: list[tuple[str, dict[str, Any]]], notes: list[str]) -> None:
    p.section("evaluation", "Final evaluations",
              "At the end of the run, player A (the final model, \"learner\") fenced each opponent B of the "
              "scenario's [[evaluation]] list for a fixed number of seeded matches, half on each side; the shares "
              "of each outcome are from A's view, first by the rules' own verdicts, then with a foul counted as a "
              "loss for whoever committed it (the paper's Tables 2 and 3).")
    p.add(*(_note(n) for n in notes))
    if evals:
        for rel, r in evals:
            p.add(_evaluation_table(r), f'<p class="what">From {_link(rel)}.</p>')
    elif not notes:
        p.add(_missing("No final evaluations were written (evaluation/ holds no JSON files): the run may not "
                       "have finished, or its scenario has no [[evaluation]]."))
    p.end()

    p.section("periodic", "Evaluations during training",
              "Every eval_every steps of a stage, the checkpoint of that moment fenced the stage's eval_against "
              "opponents; shares are from the checkpoint's view (A), score as above.")
    if not p.exists("evaluations.csv"):
        p.add(_missing("evaluations.csv is missing."))
    else:
        try:
            rows = _read_csv(p.root / "evaluations.csv", EVAL_CSV_COLUMNS)
            table = []
            for r in rows:
                n = _num(r, "episodes", int)
                table.append([_esc(_num(r, "step", int)), _esc(r["stage"]), _esc(r["a"]), _esc(r["b"]), _esc(n),
                              *(_esc(_pct(_num(r, k), n)) for _, k in TABLE_COLUMNS),
                              _esc(f"{_num(r, 'score'):.3f}")])
            if table:
                p.add(_table(["step", "stage", "checkpoint (A)", "opponent (B)", "episodes",
                              *(h for h, _ in TABLE_COLUMNS), "score"], table, left=4, cls="wide"))
            else:
                p.add(_missing("No periodic evaluations: no stage of this scenario sets eval_every."))
        except _Damaged as e:
            p.add(_note(f"evaluations.csv: {e}; its table is not shown"))
    p.end()


def _ratings(p: _Page, evals: list[tuple[str, dict[str, Any]]]) -> None:
    from piste.tournament import elo

    p.section("ratings", "Ratings",
              "Elo ratings: a difference of 400 points means the stronger player's expected score is 10 times the "
              "weaker's; the field's mean is 1000.")
    if p.exists("ratings.csv"):
        try:
            rows = _read_csv(p.root / "ratings.csv", ("rank", "player", "elo", "mean_score"))
            table = [[_esc(_num(r, "rank", int)), _esc(r["player"]), _esc(f"{_num(r, 'elo'):.1f}"),
                      _esc(f"{_num(r, 'mean_score'):.3f}")] for r in rows]
            p.add(_what("From ratings.csv: fitted by piste tournament to every pairing of the round robin "
                        "(maximum-likelihood Bradley-Terry strengths on the Elo scale, with one virtual draw "
                        "per player so that a perfect score stays finite)."),
                  _table(["rank", "player", "Elo", "mean score"], table, left=2))
        except _Damaged as e:
            p.add(_note(f"ratings.csv: {e}; the ratings are not shown"))
        if p.exists("cross_table.csv"):
            _cross_table(p)
        if p.exists("tournament.png"):
            p.add(_img(p.root, "tournament.png", "cross table of scores and Elo ratings", "The cross table and ratings"))
        p.end()
        return
    if not evals:
        p.add(_missing("No ratings: there is no ratings.csv (from piste tournament) and no final evaluation to "
                       "compute them from."))
        p.end()
        return
    players: list[str] = []
    won: dict[tuple[int, int], float] = {}
    games: dict[tuple[int, int], int] = {}
    for _, r in evals:
        a, b = str(r["a"]), str(r["b"])
        if a == b:
            continue
        for x in (a, b):
            if x not in players:
                players.append(x)
        i, j = players.index(a), players.index(b)
        n = int(r["episodes"])
        won[i, j] = won.get((i, j), 0.0) + float(r["score"]) * n
        won[j, i] = won.get((j, i), 0.0) + (1.0 - float(r["score"])) * n
        games[i, j] = games[j, i] = games.get((i, j), 0) + n
    if len(players) < 2:
        p.add(_missing("No ratings: the final evaluations have fewer than two distinct players."))
        p.end()
        return
    k = len(players)
    scores: list[list[float | None]] = [[None] * k for _ in range(k)]
    g = [[0] * k for _ in range(k)]
    for (i, j), n in games.items():
        scores[i][j], g[i][j] = won[i, j] / n, n
    ratings = elo(scores, g)
    order = sorted(range(k), key=lambda i: (-ratings[i], players[i]))
    table = []
    for rank, i in enumerate(order, 1):
        played = sum(g[i])
        mean = sum(won.get((i, j), 0.0) for j in range(k)) / played if played else 0.0
        table.append([_esc(rank), _esc(players[i]), _esc(f"{ratings[i]:.1f}"), _esc(played), _esc(f"{mean:.3f}")])
    p.add(_what("Computed for this page from the final evaluations' scores with piste.tournament.elo "
                "(maximum-likelihood Bradley-Terry strengths on the Elo scale, one virtual draw per player so that "
                "a perfect score stays finite). Each opponent played only the learner, never the other opponents, "
                "so an opponent's rating says only how it did against the learner; with few episodes these "
                "numbers are rough. piste tournament gives a full round robin."),
          _table(["rank", "player", "Elo", "episodes", "mean score"], table, left=2))
    p.end()


def _cross_table(p: _Page) -> None:
    try:
        text = _read_text(p.root / "cross_table.csv")
        rows = list(csv.reader(io.StringIO(text, newline=""), strict=True))
        if not rows or not rows[0] or rows[0][0] != "player":
            raise _Damaged("its first column is not 'player'")
        head = rows[0]
        for k, r in enumerate(rows[1:], 2):
            if len(r) != len(head):
                raise _Damaged(f"line {k} has {len(r)} fields where the header has {len(head)}")
            for v in r[1:]:
                if v:
                    try:
                        float(v)
                    except ValueError:
                        raise _Damaged(f"line {k}: {v!r} is not a number") from None
        p.add("<h3>Cross table</h3>",
              _what("The score of the row's player against the column's player (1 = won every match)."),
              _table(["player", *(_esc(h) for h in head[1:])],
                     [[_esc(r[0]), *(_esc(v) if v else "&ndash;" for v in r[1:])] for r in rows[1:]], left=1))
    except (_Damaged, csv.Error) as e:
        p.add(_note(f"cross_table.csv: {e}; the cross table is not shown"))


def _clips(p: _Page) -> None:
    p.section("clips", "Clips",
              "Matches recorded during the run and rendered to video, one per stage (the learner against that stage's "
              "opponent); the replay files re-simulate them exactly.")
    folder = p.root / "clips"
    if not folder.is_dir():
        p.add(_missing("No clips were rendered for this run (there is no clips/ folder)."))
    else:
        files = _files(folder)
        shown = [f for f in files if f.suffix.lower() in VIDEO + IMAGE]
        if shown:
            p.add('<div class="grid">')
        else:
            p.add(_missing("No clips were rendered for this run (clips/ holds no video or GIF files)."))
        for f in shown:
            rel = f"clips/{f.name}"
            label = _stage_label(f.stem)
            replay = _replay_folder(p.root, f.stem)
            caption = f"{_esc(label[:1].upper() + label[1:])} ({_link(rel)})"
            if replay:
                caption += f"; its recorded matches: {_link(replay)}"
            if f.suffix.lower() in VIDEO:
                typ = "video/mp4" if f.suffix.lower() == ".mp4" else "video/webm"
                p.add(f'<figure><video src="{_href(rel)}" controls muted loop playsinline preload="auto" '
                      f'title="{_esc(label)}"><source src="{_href(rel)}" type="{typ}">'
                      f'This browser cannot play the video; open {_link(rel)} directly.</video>'
                      f"<figcaption>{caption}</figcaption></figure>")
            else:
                try:
                    w, h = _image_size(f)
                    p.add(f'<figure><img src="{_href(rel)}" alt="{_esc("animation of " + label)}" width="{w}" '
                          f'height="{h}"><figcaption>{caption}</figcaption></figure>')
                except _Damaged as e:
                    p.add(_note(f"{rel}: {e}; not shown"))
        if shown:
            p.add("</div>")
        other = [f for f in files if f not in shown]
        if other:
            p.add(_what("Other files in clips/:"), "<ul>", *(f"<li>{_link('clips/' + f.name)}</li>" for f in other), "</ul>")
    _replays(p)
    p.end()


def _replay_folder(root: Path, stem: str) -> str | None:
    """The replay folder of a clip: replays/<stem>/, or replays/final/<name>/ for a clip named final_<name>."""
    cands = [f"replays/{stem}", f"replays/{re.sub(r'-[0-9]+$', '', stem)}"]
    if stem.startswith("final_"):
        cands.append(f"replays/final/{stem[len('final_'):]}")
    return next((c + "/" for c in cands if (root / c).is_dir()), None)


def _replays(p: _Page) -> None:
    """The recorded matches: one row per replay folder (a folder with an index.json, or else any
    folder holding .replay files), with its players and the outcomes from A's view."""
    folder = p.root / "replays"
    if not folder.is_dir():
        return
    dirs = sorted((x for x in folder.rglob("*") if x.is_dir()), key=lambda x: x.as_posix())
    groups = [d for d in dirs if (d / "index.json").is_file()]
    rows, notes = [], []
    for d in dirs:
        rel = d.relative_to(p.root).as_posix() + "/"
        if d in groups:
            try:
                index = _read_json(d / "index.json")
                if not isinstance(index, dict) or not isinstance(index.get("replays"), list):
                    raise _Damaged("no list of replays in it")
                outcomes: dict[str, int] = {}
                for m in index["replays"]:
                    o = str(m.get("outcome_for_a", "?")) if isinstance(m, dict) else "?"
                    outcomes[o] = outcomes.get(o, 0) + 1
                text = ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items()))
                rows.append([_link(rel), _esc(index.get("a", "")), _esc(index.get("b", "")), _esc(text),
                             _link(rel + "index.json", "index.json"), _esc(len(index["replays"]))])
            except _Damaged as e:
                notes.append(f"{rel}index.json: {e}")
                rows.append([_link(rel), "", "", "", "", _esc(len(list(d.rglob("*.replay"))))])
        elif not any(g in d.parents for g in groups):
            here = [f for f in _files(d) if f.suffix == ".replay"]
            if here:
                rows.append([_link(rel), "", "", "", "", _esc(len(here))])
    p.add("<h3>Recorded matches</h3>",
          _what("Replay files: the seed, the rules and every action of a match, so that piste re-simulates it bit for "
                "bit (piste replay verify FILE checks one). A is the first player named, as in the tables above."))
    p.add(*(_note(n) for n in notes))
    if rows:
        p.add(_table(["folder", "A", "B", "outcomes for A", "index", "replays"], rows, left=5))
    else:
        p.add(_missing("replays/ holds no .replay files."))


# ---- the page -------------------------------------------------------------------------------------

def render_report(run_dir: Path) -> str:
    """The HTML of `run_dir`'s report (what `write_report` writes)."""
    root = _check_dir(run_dir)
    is_run = any((root / f).is_file() for f in ("run.json", "scenario.toml", "metrics.csv"))
    is_tournament = any((root / f).is_file() for f in ("ratings.csv", "cross_table.csv", "tournament.json"))
    kind = "run" if is_run or not is_tournament else "tournament"
    p = _Page(root)
    scenario = p.guarded("the header", _header, p, kind) or {}
    meta = scenario.get("scenario")
    name = meta.get("name") if isinstance(meta, dict) else None
    if kind == "run":
        if not is_run:
            p.add(_note(f"{p.name} holds none of the files of a piste run (run.json, scenario.toml, metrics.csv) "
                        "or of a piste tournament (ratings.csv, cross_table.csv, tournament.json)."))
        evals, notes = p.guarded("the final evaluations", _load_evaluations, p) or ([], [])
        p.guarded("the outcome curves", _curves, p)
        p.guarded("the evaluations", _evaluations, p, evals, notes)
        p.guarded("the ratings", _ratings, p, evals)
        p.guarded("the clips", _clips, p)
    else:
        p.guarded("the ratings", _ratings, p, [])
    title = f"piste {kind}: {name or p.name}"
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
            "<meta name=\"generator\" content=\"piste report\">\n"
            f"<title>{_esc(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n"
            + "\n".join(p.parts) + "\n</main>\n</body>\n</html>\n")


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
