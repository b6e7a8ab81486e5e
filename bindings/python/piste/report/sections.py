"""The sections of a run's (or a tournament's) report, each built from the folder's files as blocks.

Every section is there only when its files are; a missing file is said plainly, and a damaged one
drops its part with a note naming the file and the problem.
"""

from __future__ import annotations

import csv
import io
import json
import re
import shlex
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from piste.evaluation import shown_mode, shown_outcomes
from piste.report.blocks import (
    Bold,
    Bullets,
    Close,
    Code,
    Details,
    Heading,
    Image,
    Link,
    Open,
    Page,
    Para,
    Span,
    Video,
    missing,
    note,
    table,
    what,
)
from piste.report.files import Damaged, files, image_size, num, pct, read_csv, read_json, read_text
from piste.run_folder import (
    A_OUTCOMES,
    CHECKPOINTS,
    CLIPS,
    EVALUATION,
    EVALUATION_TEXT,
    EVALUATIONS,
    LEARNER_OUTCOMES,
    MANIFEST,
    METRICS,
    PLOTS,
    REPLAYS,
    RUN_JSON,
    SCENARIO,
    TENSORBOARD,
    TIMES,
)
from piste.words import plural

VIDEO = (".mp4", ".webm")
IMAGE = (".gif", ".png", ".apng", ".webp")
#: The paper's columns (Tables 2 and 3), and their keys in `counts` and `foul_as_loss` (A's outcomes).
TABLE_COLUMNS = tuple(
    zip(("win", "lose", "draw", "foul by A", "foul by B", "foul by both", "timeout"), A_OUTCOMES, strict=True)
)
#: The columns of evaluations.csv the report reads.
EVAL_CSV_COLUMNS = ("step", "stage", "a", "b", "episodes", *A_OUTCOMES, "score")
#: The outcome columns of metrics.csv.
METRIC_COLUMNS = LEARNER_OUTCOMES
#: The files a run (or tournament) folder links to, when there.
RUN_FILES = (
    SCENARIO,
    RUN_JSON,
    METRICS,
    EVALUATIONS,
    EVALUATION_TEXT,
    TIMES,
    f"{CHECKPOINTS}/{MANIFEST}",
    "cross_table.csv",
    "ratings.csv",
    "tournament.json",
)


def figure(root: Path, rel: str, alt: str, caption: str) -> Image | Para:
    """A figure with the image at its own size (scaled down to fit), or a note when it is damaged."""
    try:
        w, h = image_size(root / rel)
    except Damaged as e:
        return note(f"{rel}: {e}; not shown")
    return Image(rel, alt, w, h, (caption, " (", Link(rel), ")"))


def stage_label(stem: str) -> str:
    """`00_vs_stationary` -> `stage 0, vs_stationary`; `00_vs_stationary-2` (a stage's second clip)
    -> `stage 0, vs_stationary, match 2`; `final_evaluation_0` -> `final evaluation evaluation_0`;
    anything else stays as it is."""
    m = re.fullmatch(r"(\d+)_(.+?)(?:-(\d+))?", stem)
    if m:
        return f"stage {int(m.group(1))}, {m.group(2)}" + (f", match {m.group(3)}" if m.group(3) else "")
    if stem.startswith("final_") and len(stem) > len("final_"):
        return f"final evaluation {stem[len('final_') :]}"
    return stem


def _json_object(p: Page, rel: str) -> dict[str, Any]:
    r = read_json(p.root / rel)
    if not isinstance(r, dict):
        raise Damaged("not a JSON object")
    return r


def _sub(d: dict[str, Any], key: str) -> dict[str, Any]:
    v = d.get(key)
    return v if isinstance(v, dict) else {}


def header(p: Page, kind: str) -> dict[str, Any]:
    """The title, the description and the facts; returns the scenario (resolved) when there is one."""
    run: dict[str, Any] = {}
    notes = []
    scenario: dict[str, Any] = {}
    if p.exists(RUN_JSON):
        try:
            run = _json_object(p, RUN_JSON)
            scenario = _sub(run, "scenario")
        except Damaged as e:
            notes.append(f"{RUN_JSON}: {e}; the facts below come from {SCENARIO} alone")
            run = {}
    toml_text = None
    if p.exists(SCENARIO):
        try:
            toml_text = read_text(p.root / SCENARIO)
            if not scenario:
                scenario = tomllib.loads(toml_text)
        except Damaged as e:
            notes.append(f"scenario.toml: {e}")
        except tomllib.TOMLDecodeError as e:
            notes.append(f"scenario.toml: not valid TOML ({e})")
    meta = _sub(scenario, "scenario")
    tour = None
    if kind == "tournament" and p.exists("tournament.json"):
        try:
            tour = _json_object(p, "tournament.json")
        except Damaged as e:
            notes.append(f"tournament.json: {e}")

    if kind == "tournament":
        title = f"piste tournament: {p.name}"
        lede = "A round robin: every pair of players fenced the same number of matches, half on each side."
    else:
        title = f"piste run: {meta.get('name') or p.name}"
        lede = str(meta.get("description") or "")
    p.add(Open("header"), Heading(1, title))
    if lede:
        p.add(Para("lede", (lede,)))
    p.add(
        what(
            "This page shows what is in this folder; every file it names is linked relative to the folder, "
            "and it needs no server or network."
        )
    )
    p.add(*(note(n) for n in notes))

    facts: list[tuple[str, Span]] = []
    if kind == "run":
        facts.append(("folder", p.name))
        if meta.get("reproduces"):
            facts.append(("reproduces", str(meta["reproduces"])))
        if "seed" in meta:
            facts.append(("seed", str(meta["seed"])))
        env = _sub(scenario, "env")
        if env.get("rules"):
            facts.append(("rules", Code(str(env["rules"]))))
        if env.get("rules_sha256"):
            facts.append(("rules sha256", Code(str(env["rules_sha256"]))))
        if isinstance(env.get("params"), dict) and env["params"]:
            facts.append(("rule overrides", ", ".join(f"{k} = {v}" for k, v in env["params"].items())))
        learner = _sub(scenario, "learner")
        if learner.get("algorithm"):
            facts.append(("learner", f"{learner['algorithm']} on {learner.get('device', '?')}"))
        rs = _sub(scenario, "run")
        if rs.get("steps_scale") not in (None, 1, 1.0):
            facts.append(("steps scale", str(rs["steps_scale"])))
    elif tour is not None:
        for key, label in (
            ("episodes_per_pairing", "episodes per pairing"),
            ("seed", "seed"),
            ("rules", "rules"),
            ("rules_sha256", "rules sha256"),
        ):
            if key in tour:
                facts.append((label, Code(str(tour[key])) if key.startswith("rules") else str(tour[key])))
        if isinstance(tour.get("players"), list):
            facts.append(("players", ", ".join(map(str, tour["players"]))))
    versions = run.get("versions")
    if isinstance(versions, dict):
        facts.append(("versions", ", ".join(f"{k} {v}" for k, v in versions.items())))
    if "format" in run:
        facts.append(("run folder format", str(run["format"])))
    if isinstance(run.get("argv"), list):
        facts.append(("command", Code(shlex.join(["piste", *map(str, run["argv"])]))))
    if facts:
        p.add(table(None, [[Bold(k), v] for k, v in facts], left=2, cls="facts"))

    stages = scenario.get("stage") if isinstance(scenario.get("stage"), list) else []
    if stages and all(isinstance(s, dict) for s in stages):
        rows = []
        for k, s in enumerate(stages):
            opp = s.get("opponent")
            opp = opp if isinstance(opp, str) else json.dumps(opp, sort_keys=True)
            rows.append([str(k), str(s.get("name", "")), str(s.get("steps", "")), opp])
        p.add(
            Heading(3, "Stages"),
            what("The training stages in order: the learner's steps in each, and whom it fenced."),
            table(["#", "stage", "steps", "opponent"], rows, left=4),
        )

    links = [rel for rel in RUN_FILES if p.exists(rel)]
    if (p.root / TENSORBOARD).is_dir():
        links.append("tb/")
    if links:
        p.add(Heading(3, "Files"), Bullets(tuple((Link(r),) for r in links), cls="files"))
        if "tb/" in links:
            p.add(what("tb/ holds TensorBoard logs: tensorboard --logdir tb"))
    if toml_text is not None:
        p.add(Details("The resolved scenario (scenario.toml): every key with the value this run used", toml_text))
    elif kind == "run":
        p.add(missing("scenario.toml is missing, so the resolved scenario cannot be shown."))
    p.add(Close("header"))
    return scenario


def sport_outcomes(evals: list[tuple[str, dict[str, Any]]]) -> tuple[str, ...]:
    """The outcomes (`A_OUTCOMES` names) the run's sport can give, as its final evaluations record them
    (`possible`; sumo's bouts have no fouls or timeouts); every outcome for a run whose evaluations
    predate the record or that has none."""
    seen = [r["possible"] for _, r in evals if isinstance(r.get("possible"), list)]
    return tuple(k for k in A_OUTCOMES if any(k in s for s in seen)) if seen else A_OUTCOMES


def _shown(possible: tuple[str, ...], rows: list[dict[str, Any]], key: Callable[[str], str]) -> list[int]:
    """Indices into `A_OUTCOMES` of the columns a table of `rows` shows (`key` names an outcome's
    column): the sport's, and any other whose value is not zero in some row."""

    def nonzero(v: Any) -> bool:
        try:
            return float(v) != 0.0
        except (TypeError, ValueError):
            return v not in (None, "")

    return [i for i, k in enumerate(A_OUTCOMES) if k in possible or any(nonzero(r.get(key(k))) for r in rows)]


def curves(p: Page, evals: list[tuple[str, dict[str, Any]]] | None = None) -> None:
    p.section(
        "curves",
        "Outcomes during training",
        "How often each outcome of the learner's training episodes happened, over a rolling window of its "
        "most recent training episodes, against training steps (as in the paper's Figs. 4-7).",
    )
    plots = [f for f in files(p.root / PLOTS) if f.suffix.lower() == ".png"]
    if not plots:
        p.add(missing("No plots were drawn (plots/ holds no PNG files); they are drawn at the end of each stage."))
    else:
        for f in plots:
            if f.name == "metrics.png":
                p.add(
                    figure(
                        p.root,
                        f"plots/{f.name}",
                        "outcome probabilities against training steps, the whole run",
                        "The whole run",
                    )
                )
        rest = [f for f in plots if f.name != "metrics.png"]
        if rest:
            p.add(Heading(3, "At the end of each stage"), Open("grid"))
            for f in rest:
                label = stage_label(f.stem)
                p.add(
                    figure(
                        p.root, f"plots/{f.name}", f"outcome probabilities up to the end of {label}", f"After {label}"
                    )
                )
            p.add(Close("grid"))
    if not p.exists(METRICS):
        p.add(missing("metrics.csv is missing."))
    else:
        try:
            rows = read_csv(p.root / METRICS, ("step", "stage", "episodes", *METRIC_COLUMNS))
            last = {r["stage"]: r for r in rows}
            if last:
                learner = dict(zip(A_OUTCOMES, METRIC_COLUMNS))
                shown = _shown(sport_outcomes(evals or []), list(last.values()), lambda k: learner[k])
                body = [
                    [
                        stage,
                        str(num(r, "step", int)),
                        str(num(r, "episodes", int)),
                        *(pct(num(r, METRIC_COLUMNS[i]), 1) for i in shown),
                    ]
                    for stage, r in last.items()
                ]
                p.add(
                    Heading(3, "Rates at the end of each stage"),
                    what(
                        "The last row of metrics.csv in each stage: the rates over the window of most recent "
                        "episodes (episodes is how many finished episodes that window held)."
                    ),
                    table(
                        ["stage", "step", "episodes", *(METRIC_COLUMNS[i].replace("_", " ") for i in shown)],
                        body,
                        left=1,
                    ),
                )
            else:
                p.add(missing("metrics.csv has no rows yet."))
        except Damaged as e:
            p.add(note(f"metrics.csv: {e}; its table is not shown"))
    p.end()


def evaluation_table(r: Any) -> list[Any]:
    """One final evaluation in the paper's layout (Tables 2 and 3), from A's view."""
    if not isinstance(r, dict):
        raise Damaged("not a JSON object")
    try:
        n = int(r["episodes"])
        c, f = r["counts"], r["foul_as_loss"]
        columns = [(h, k) for h, k in TABLE_COLUMNS if k in shown_outcomes(r)]
        normal = [pct(float(c[k]), n) for _, k in columns]
        as_loss = [pct(float(f[k]), n) if k in f else "n/a" for _, k in columns]
        score, length = float(r["score"]), float(r["mean_length"])
        a, b = str(r["a"]), str(r["b"])
    except KeyError as e:
        raise Damaged(f"no key {e}") from None
    except (TypeError, ValueError, AttributeError) as e:
        raise Damaged(f"a value of the wrong type ({e})") from None
    if n < 1:
        raise Damaged(f"episodes = {n}")
    if not 0.0 <= score <= 1.0:
        raise Damaged(f"score = {score}, outside [0, 1]")
    sides = ""
    halves = r.get("halves")
    if (
        isinstance(halves, list)
        and halves
        and isinstance(halves[0], dict)
        and isinstance(halves[0].get("episodes"), int)
    ):
        sides = f", A on the left in {halves[0]['episodes']} and on the right in {n - halves[0]['episodes']}"
    fouls = any(k.startswith("foul_") for _, k in columns)
    extra: list[Span] = [
        "Score of A: ",
        Bold(f"{score:.4f}"),
        f" (win 1, {'draw or timeout' if 'timeout' in dict(columns).values() else 'draw'} 1/2, loss 0"
        f"{'; a foul counts as a loss' if fouls else ''}). Mean length: {length:.1f} steps.",
    ]
    if isinstance(c, dict) and c.get("physics_fault"):
        extra.append(f" Physics faults: {c['physics_fault']}.")
    if isinstance(r.get("distinct_matches"), int):
        modes: dict[str, Any] = r["modes"] if isinstance(r.get("modes"), dict) else {}
        extra += [
            " Distinct matches: ",
            Bold(str(r["distinct_matches"])),
            f" of {plural(n, 'episode')} (distinct final states).",
            f" Actions: A {shown_mode(r.get('a'), modes.get('a'))}, B {shown_mode(r.get('b'), modes.get('b'))}.",
        ]
    return [
        Heading(3, f"{r.get('name', '')}: {a} against {b}"),
        what(f"A = {a}, B = {b}; {plural(n, 'episode')}{sides}; seed {r.get('seed', '?')}"),
        table(
            ["scoring", *(h for h, _ in columns)],
            [["normal", *normal], *([["foul counts as loss", *as_loss]] if fouls else [])],
            left=1,
        ),
        Para("", tuple(extra)),
    ]


def load_evaluations(p: Page) -> tuple[list[tuple[str, dict[str, Any]]], list[str]]:
    """The final evaluations that parse (by file name), and a note for each that does not."""
    good, notes = [], []
    for f in files(p.root / EVALUATION):
        if f.suffix != ".json":
            continue
        rel = f"evaluation/{f.name}"
        try:
            r = read_json(f)
            evaluation_table(r)  # validates
            good.append((rel, r))
        except Damaged as e:
            notes.append(f"{rel}: {e}; this evaluation is not shown")
    return good, notes


def evaluations(p: Page, evals: list[tuple[str, dict[str, Any]]], notes: list[str]) -> None:
    p.section(
        "evaluation",
        "Final evaluations",
        'At the end of the run, player A (the final model, "learner") played each opponent B of the '
        "scenario's [[evaluation]] list for a fixed number of seeded matches, half on each side; the shares "
        "of each outcome are from A's view, first by the rules' own verdicts, then, in a sport with fouls, "
        "with a foul counted as a loss for whoever committed it (the paper's Tables 2 and 3).",
    )
    p.add(*(note(n) for n in notes))
    if evals:
        for rel, r in evals:
            p.add(*evaluation_table(r), what("From ", Link(rel), "."))
    elif not notes:
        p.add(
            missing(
                "No final evaluations were written (evaluation/ holds no JSON files): the run may not "
                "have finished, or its scenario has no [[evaluation]]."
            )
        )
    p.end()

    p.section(
        "periodic",
        "Evaluations during training",
        "Every eval_every steps of a stage, the checkpoint of that moment played the stage's eval_against "
        "opponents; shares are from the checkpoint's view (A), score as above.",
    )
    if not p.exists(EVALUATIONS):
        p.add(missing("evaluations.csv is missing."))
    else:
        try:
            rows = read_csv(p.root / EVALUATIONS, EVAL_CSV_COLUMNS)
            # Runs begun before the column existed have no distinct-match counts.
            distinct = bool(rows) and "distinct_matches" in rows[0]
            body = []
            columns = [TABLE_COLUMNS[i] for i in _shown(sport_outcomes(evals), rows, lambda k: k)]
            for r in rows:
                n = num(r, "episodes", int)
                body.append(
                    [
                        str(num(r, "step", int)),
                        r["stage"],
                        r["a"],
                        r["b"],
                        str(n),
                        *(pct(num(r, k), n) for _, k in columns),
                        f"{num(r, 'score'):.3f}",
                        *([r["distinct_matches"] or "?"] if distinct else []),
                    ]
                )
            if body:
                p.add(
                    table(
                        [
                            "step",
                            "stage",
                            "checkpoint (A)",
                            "opponent (B)",
                            "episodes",
                            *(h for h, _ in columns),
                            "score",
                            *(["distinct matches"] if distinct else []),
                        ],
                        body,
                        left=4,
                        cls="wide",
                    )
                )
            else:
                p.add(missing("No periodic evaluations: no stage of this scenario sets eval_every."))
        except Damaged as e:
            p.add(note(f"evaluations.csv: {e}; its table is not shown"))
    p.end()


def ratings(p: Page, evals: list[tuple[str, dict[str, Any]]]) -> None:
    from piste.evaluation.tournament import elo, short_labels

    p.section(
        "ratings",
        "Ratings",
        "Elo ratings: a difference of 400 points means the stronger player's expected score is 10 times the "
        "weaker's; the field's mean is 1000.",
    )
    if p.exists("ratings.csv"):
        try:
            rows = read_csv(p.root / "ratings.csv", ("rank", "player", "elo", "mean_score"))
            labels = short_labels([r["player"] for r in rows])
            body = [
                [str(num(r, "rank", int)), x, f"{num(r, 'elo'):.1f}", f"{num(r, 'mean_score'):.3f}"]
                for r, x in zip(rows, labels)
            ]
            p.add(
                what(
                    "From ratings.csv: fitted by piste tournament to every pairing of the round robin "
                    "(maximum-likelihood Bradley-Terry strengths on the Elo scale, with one virtual draw "
                    "per player so that a perfect score stays finite)."
                ),
                table(["rank", "player", "Elo", "mean score"], body, left=2),
            )
        except Damaged as e:
            p.add(note(f"ratings.csv: {e}; the ratings are not shown"))
        if p.exists("cross_table.csv"):
            cross_table(p)
        if p.exists("tournament.png"):
            p.add(
                figure(p.root, "tournament.png", "cross table of scores and Elo ratings", "The cross table and ratings")
            )
        p.end()
        return
    if not evals:
        p.add(
            missing(
                "No ratings: there is no ratings.csv (from piste tournament) and no final evaluation to "
                "compute them from."
            )
        )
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
        p.add(missing("No ratings: the final evaluations have fewer than two distinct players."))
        p.end()
        return
    k = len(players)
    scores: list[list[float | None]] = [[None] * k for _ in range(k)]
    g = [[0] * k for _ in range(k)]
    for (i, j), n in games.items():
        scores[i][j], g[i][j] = won[i, j] / n, n
    fitted = elo(scores, g)
    order = sorted(range(k), key=lambda i: (-fitted[i], players[i]))
    body = []
    for rank, i in enumerate(order, 1):
        played = sum(g[i])
        mean = sum(won.get((i, j), 0.0) for j in range(k)) / played if played else 0.0
        body.append([str(rank), players[i], f"{fitted[i]:.1f}", str(played), f"{mean:.3f}"])
    p.add(
        what(
            "Computed for this page from the final evaluations' scores with piste.evaluation.tournament.elo "
            "(maximum-likelihood Bradley-Terry strengths on the Elo scale, one virtual draw per player so that "
            "a perfect score stays finite). Each opponent played only the learner, never the other opponents, "
            "so an opponent's rating says only how it did against the learner; with few episodes these "
            "numbers are rough. piste tournament gives a full round robin."
        ),
        table(["rank", "player", "Elo", "episodes", "mean score"], body, left=2),
    )
    p.end()


def cross_table(p: Page) -> None:
    try:
        rows = list(csv.reader(io.StringIO(read_text(p.root / "cross_table.csv"), newline=""), strict=True))
        if not rows or not rows[0] or rows[0][0] != "player":
            raise Damaged("its first column is not 'player'")
        head = rows[0]
        for k, r in enumerate(rows[1:], 2):
            if len(r) != len(head):
                raise Damaged(f"line {k} has {len(r)} fields where the header has {len(head)}")
            for v in r[1:]:
                if v:
                    try:
                        float(v)
                    except ValueError:
                        raise Damaged(f"line {k}: {v!r} is not a number") from None
        from piste.evaluation.tournament import short_labels

        players = [r[0] for r in rows[1:]]
        labels = short_labels(players)
        p.add(
            Heading(3, "Cross table"),
            what(
                "The score of the row's player against the column's player (1 = won every match, 0 = lost "
                "every one); the columns are numbered as the rows."
            ),
            table(
                ["player", *(str(k) for k in range(1, len(head)))],
                [[f"({k}) {x}", *(v or "\u2013" for v in r[1:])] for k, (x, r) in enumerate(zip(labels, rows[1:]), 1)],
                left=1,
            ),
        )
        if labels != players:
            p.add(
                what("The players' full names (files as given to piste tournament):"),
                table(
                    ["#", "player", "full name"],
                    [[str(k), x, f] for k, (x, f) in enumerate(zip(labels, players), 1)],
                    left=2,
                ),
            )
    except (Damaged, csv.Error) as e:
        p.add(note(f"cross_table.csv: {e}; the cross table is not shown"))


def clips(p: Page) -> None:
    p.section(
        "clips",
        "Clips",
        "Matches recorded during the run and rendered to video, one per stage (the learner against that stage's "
        "opponent); the replay files re-simulate them exactly.",
    )
    folder = p.root / CLIPS
    if not folder.is_dir():
        p.add(missing("No clips were rendered for this run (there is no clips/ folder)."))
    else:
        found = files(folder)
        shown = [f for f in found if f.suffix.lower() in VIDEO + IMAGE]
        if shown:
            p.add(Open("grid"))
        else:
            p.add(missing("No clips were rendered for this run (clips/ holds no video or GIF files)."))
        for f in shown:
            rel = f"clips/{f.name}"
            label = stage_label(f.stem)
            replay = replay_folder(p.root, f.stem)
            caption: list[Span] = [label[:1].upper() + label[1:], " (", Link(rel), ")"]
            if replay:
                caption += ["; its recorded matches: ", Link(replay)]
            if f.suffix.lower() in VIDEO:
                mime = "video/mp4" if f.suffix.lower() == ".mp4" else "video/webm"
                p.add(Video(rel, label, mime, tuple(caption)))
            else:
                try:
                    w, h = image_size(f)
                    p.add(Image(rel, "animation of " + label, w, h, tuple(caption), linked=False))
                except Damaged as e:
                    p.add(note(f"{rel}: {e}; not shown"))
        if shown:
            p.add(Close("grid"))
        other = [f for f in found if f not in shown]
        if other:
            p.add(what("Other files in clips/:"), Bullets(tuple((Link("clips/" + f.name),) for f in other)))
    replays(p)
    p.end()


def replay_folder(root: Path, stem: str) -> str | None:
    """The replay folder of a clip: replays/<stem>/, or replays/final/<name>/ for a clip named final_<name>."""
    cands = [f"replays/{stem}", f"replays/{re.sub(r'-[0-9]+$', '', stem)}"]
    if stem.startswith("final_"):
        cands.append(f"replays/final/{stem[len('final_') :]}")
    return next((c + "/" for c in cands if (root / c).is_dir()), None)


def replays(p: Page) -> None:
    """The recorded matches: one row per replay folder (a folder with an index.json, or else any
    folder holding .replay files), with its players and the outcomes from A's view."""
    folder = p.root / REPLAYS
    if not folder.is_dir():
        return
    dirs = sorted((x for x in folder.rglob("*") if x.is_dir()), key=lambda x: x.as_posix())
    groups = [d for d in dirs if (d / "index.json").is_file()]
    rows: list[list[Any]] = []
    notes = []
    for d in dirs:
        rel = d.relative_to(p.root).as_posix() + "/"
        if d in groups:
            try:
                index = read_json(d / "index.json")
                if not isinstance(index, dict) or not isinstance(index.get("replays"), list):
                    raise Damaged("no list of replays in it")
                outcomes: dict[str, int] = {}
                for m in index["replays"]:
                    o = str(m.get("outcome_for_a", "?")) if isinstance(m, dict) else "?"
                    outcomes[o] = outcomes.get(o, 0) + 1
                text = ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items()))
                rows.append(
                    [
                        Link(rel),
                        str(index.get("a", "")),
                        str(index.get("b", "")),
                        text,
                        Link(rel + "index.json", "index.json"),
                        str(len(index["replays"])),
                    ]
                )
            except Damaged as e:
                notes.append(f"{rel}index.json: {e}")
                rows.append([Link(rel), "", "", "", "", str(len(list(d.rglob("*.replay"))))])
        elif not any(g in d.parents for g in groups):
            here = [f for f in files(d) if f.suffix == ".replay"]
            if here:
                rows.append([Link(rel), "", "", "", "", str(len(here))])
    p.add(
        Heading(3, "Recorded matches"),
        what(
            "Replay files: the seed, the rules and every action of a match, so that piste re-simulates it bit for "
            "bit (piste replay verify FILE checks one). A is the first player named, as in the tables above."
        ),
    )
    p.add(*(note(n) for n in notes))
    if rows:
        p.add(table(["folder", "A", "B", "outcomes for A", "index", "replays"], rows, left=5))
    else:
        p.add(missing("replays/ holds no .replay files."))
