"""`piste tournament`: a round robin between players (checkpoints and built-in anchors), the cross table
of scores, and Elo ratings fitted to the outcomes.

Every pairing plays `episodes` matches, half with each on the left (`piste.evaluation.evaluate`).
A score counts a win 1, a draw, a timeout or a foul by both 1/2, a loss 0, and a foul as a loss for
the fencer who committed it (the paper's Table 3 rule); it is computed from the engine's verdicts,
never from rewards. Ratings are the maximum-likelihood Bradley-Terry strengths on the Elo scale
(400 * log10), with one virtual draw of each player against a player of the field's mean strength so
that a perfect score stays finite, and shifted so the field's mean rating is 1000.

With `sampled` (players as given), those players draw their actions from their policy's distribution
in every pairing (`piste.evaluation.evaluate`'s sample modes); every pairing reports how many distinct
matches its episodes were (`distinct_matches`).

With `record=DIR`, pairing i against j (numbered from 1 as in the printed cross table) keeps the
replays of its first `record_count` matches of each half in DIR/II_vs_JJ/ (as `piste eval --record`:
a_left/, a_right/, index.json, with player i as A), and DIR/index.json lists every pairing's folder.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable
from pathlib import Path, PurePath
from typing import Any

from piste.errors import ConfigError, PisteIOError
from piste.evaluation import check_record_count, evaluate, make_folder
from piste.files import write_atomically
from piste.run_folder import CHECKPOINTS
from piste.seeds import pairing_seed
from piste.words import plural


def elo(scores: list[list[float | None]], games: list[list[int]], iterations: int = 2000) -> list[float]:
    """Bradley-Terry strengths by the MM algorithm (Hunter 2004), on the Elo scale, mean 1000."""
    n = len(scores)
    gamma = [1.0] * n
    for _ in range(iterations):
        new = []
        for i in range(n):
            wins = 0.5  # the virtual draw against the mean player
            denom = 1.0 / (gamma[i] + 1.0)
            for j in range(n):
                if i != j and games[i][j]:
                    s = scores[i][j]
                    assert s is not None  # a pairing that was played has a score
                    wins += s * games[i][j]
                    denom += games[i][j] / (gamma[i] + gamma[j])
            new.append(wins / denom)
        g = math.exp(sum(math.log(x) for x in new) / n)
        new = [x / g for x in new]
        done = max(abs(a - b) for a, b in zip(new, gamma)) < 1e-12
        gamma = new
        if done:
            break
    r = [400.0 * math.log10(x) for x in gamma]
    mean = sum(r) / n
    return [1000.0 + x - mean for x in r]


def short_labels(players: list[str]) -> list[str]:
    """One short, unique label per player, for tables and figures (the full names go in a legend).

    A file is named by its stem; where stems collide (three seeds' `01_self_play_000002015232.zip`),
    by as many of its folders as tell them apart, a run's `checkpoints/` folder left out
    (`quickstart_s0/01_self_play_000002015232`). A built-in player keeps its name; a name given twice
    is numbered, so no two labels are ever equal."""
    paths = [PurePath(p) for p in players]
    parts = [[*(x for x in q.parent.parts if x not in (CHECKPOINTS, ".")), q.stem or p] for q, p in zip(paths, players)]
    depth = [1] * len(players)
    while True:
        labels = ["/".join(c[-d:]) for c, d in zip(parts, depth)]
        seen = [i for i, lab in enumerate(labels) if labels.count(lab) > 1 and depth[i] < len(parts[i])]
        if not seen:
            break
        for i in seen:
            depth[i] += 1
    return [lab if labels.count(lab) == 1 else f"{lab} ({i + 1})" for i, lab in enumerate(labels)]


def pairing_folder(i: int, j: int) -> str:
    """The replay folder of pairing i against j (0-based indices; named from 1, as the cross table)."""
    return f"{i + 1:02d}_vs_{j + 1:02d}"


def run_tournament(
    players: list[str],
    rules: str,
    episodes: int,
    seed: int,
    out: Path,
    *,
    record: Path | None = None,
    record_count: int = 2,
    map_pairings: Callable[[list[dict[str, Any]]], list[dict[str, Any]]] | None = None,
    sampled: list[str] | None = None,
) -> dict[str, Any]:
    """The round robin. `map_pairings` evaluates a list of `evaluate` keyword sets, one per pairing, in
    order (default: one after the other here; `piste.distributed` runs them as Ray tasks). `sampled`:
    the players (as given) that sample their actions (default none)."""
    if len(players) < 2:
        raise ConfigError("a tournament needs at least two players")
    sampled = list(dict.fromkeys(sampled or []))
    unknown = [p for p in sampled if p not in players]
    if unknown:
        raise ConfigError(f"sampled players {unknown} are not in the tournament ({', '.join(players)})")

    def sample(i: int, j: int) -> str:
        si, sj = players[i] in sampled, players[j] in sampled
        return "both" if si and sj else "a" if si else "b" if sj else "none"

    n = len(players)
    if record is not None:
        # Checked before any match is played, so a bad folder fails at once.
        record_count = check_record_count(record_count)
        record = make_folder(Path(record))
    pairings_index = []
    scores: list[list[float | None]] = [[None] * n for _ in range(n)]
    games = [[0] * n for _ in range(n)]
    results = []
    rules_hash: str | None = None
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    jobs: list[dict[str, Any]] = [
        {
            "a": players[i],
            "b": players[j],
            "rules": rules,
            "episodes": episodes,
            "seed": pairing_seed(seed, i, j),
            "record": None if record is None else record / pairing_folder(i, j),
            "record_count": record_count,
            **({"sample": sample(i, j)} if sampled else {}),
        }
        for i, j in pairs
    ]
    done = [evaluate(**k) for k in jobs] if map_pairings is None else map_pairings(jobs)
    for (i, j), job, r in zip(pairs, jobs, done):
        folder = job["record"]
        if rules_hash is None:
            rules_hash = r["rules_sha256"]
        assert r["rules_sha256"] == rules_hash
        scores[i][j] = r["score"]
        scores[j][i] = 1.0 - r["score"]
        games[i][j] = games[j][i] = episodes
        results.append(
            {
                "a": players[i],
                "b": players[j],
                "counts": r["counts"],
                "score": r["score"],
                "halves": r["halves"],
                "distinct_matches": r["distinct_matches"],
                "modes": r["modes"],
                "mode_notes": r["mode_notes"],
            }
        )
        if folder is not None:
            results[-1]["replays"] = str(folder)
            pairings_index.append(
                {
                    "folder": pairing_folder(i, j),
                    "a": players[i],
                    "b": players[j],
                    "seed": pairing_seed(seed, i, j),
                    "files": r["replays"]["files"],
                }
            )
    if record is not None:
        doc = {
            "players": players,
            "episodes_per_pairing": episodes,
            "seed": seed,
            "rules": rules,
            "record_count": record_count,
            "pairings": pairings_index,
        }
        try:
            write_atomically(record / "index.json", (json.dumps(doc, indent=2) + "\n").encode())
        except OSError as e:
            raise PisteIOError(f"{record / 'index.json'}: cannot write it: {e.strerror or e}") from None
    ratings = elo(scores, games)
    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["player", *players])
    for i, p in enumerate(players):
        w.writerow([p, *("" if s is None else f"{s:.4f}" for s in scores[i])])
    write_atomically(out / "cross_table.csv", buf.getvalue().encode())
    order = sorted(range(n), key=lambda i: -ratings[i])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["rank", "player", "elo", "mean_score", "rules_sha256"])
    for rank, i in enumerate(order, 1):
        mean = sum(s for s in scores[i] if s is not None) / (n - 1)
        w.writerow([rank, players[i], f"{ratings[i]:.1f}", f"{mean:.4f}", rules_hash])
    write_atomically(out / "ratings.csv", buf.getvalue().encode())
    doc = {
        "players": players,
        "episodes_per_pairing": episodes,
        "seed": seed,
        "rules": rules,
        "rules_sha256": rules_hash,
        "scores": scores,
        "ratings": dict(zip(players, ratings)),
        "pairings": results,
        "sampled": sampled,
    }
    write_atomically(out / "tournament.json", (json.dumps(doc, indent=2) + "\n").encode())
    from piste.media.plots import plot_cross_table

    labels = short_labels(players)
    plot_cross_table(labels, scores, ratings, out / "tournament.png", full=players)
    width = max(len(x) for x in labels)
    assert rules_hash is not None  # a round robin has at least one pairing
    lines = [
        f"round robin of {plural(n, 'player')}, {plural(episodes, 'episode')} per pairing, rules sha256 {rules_hash[:16]}",
        "",
    ]
    lines.append("score of the row's player against the column's (1 = won every match, 0 = lost every one):")
    lines.append(f"{'':<{width}}  " + " ".join(f"{k:>6}" for k in range(1, n + 1)))
    for i, x in enumerate(labels):
        lines.append(
            f"{x:<{width}}  " + " ".join("     -" if s is None else f"{s:6.2f}" for s in scores[i]) + f"   ({i + 1})"
        )
    if labels != players:
        lines += ["", "players:"]
        lines += [f"  ({i + 1}) {x:<{width}}  {p}" for i, (x, p) in enumerate(zip(labels, players))]
    lines += ["", f"distinct matches per pairing (of {plural(episodes, 'episode')}; distinct final states):"]
    lines += ["  " + ", ".join(f"{i + 1} v {j + 1}: {r['distinct_matches']}" for (i, j), r in zip(pairs, results))]
    lines += [f"sampling its actions: {', '.join(sampled) if sampled else 'no player (all deterministic)'}"]
    notes = list(dict.fromkeys(x for r in results for x in r["mode_notes"]))
    lines += [f"note: {x}" for x in notes]
    lines += ["", "rank  elo     player"]
    lines += [f"{k:>4}  {ratings[i]:6.1f}  {labels[i]}" for k, i in enumerate(order, 1)]
    lines += ["", f"written: {out}/cross_table.csv, ratings.csv, tournament.json, tournament.png"]
    if record is not None:
        lines += [f"replays: {record}/II_vs_JJ/ for each pairing, listed in {record}/index.json"]
    lines += [""]
    doc["text"] = "\n".join(lines)
    return doc
