"""`piste eval A B`: seeded matches between two players, counted from A's view, in the paper's Table 2
and Table 3 format.

A and B are built-in opponents or checkpoints (SB3 `.zip`, exported once to a piste actor file that
the engine plays itself, or an actor file). A plays left in the first half of the episodes and right
in the second, so neither side's advantage leans the result. Outcomes come from the engine's verdict
(`piste simulate --json`), never from reward signs.

"Foul counts as a loss" (Table 3): a foul by A is a loss for A, a foul by B a win for A, a foul by both
a draw.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from piste import _native
from piste.errors import ConfigError, PisteError

OUTCOMES = ("win", "lose", "draw", "foul_by_a", "foul_by_b", "foul_by_both", "timeout")
BUILT_IN = tuple(_native.BUILT_IN_OPPONENTS) if hasattr(_native, "BUILT_IN_OPPONENTS") else (
    "stationary", "random", "lunge", "retreat")


def engine_player(ref: str | os.PathLike[str]) -> str:
    """What the engine is given for a player: a built-in name, or an actor file's path."""
    s = os.fspath(ref)
    if s in BUILT_IN:
        return s
    if not Path(s).is_file():
        raise ConfigError(f"{s!r} is neither a built-in opponent ({', '.join(BUILT_IN)}) nor a checkpoint file")
    from piste.checkpoint import resolve_opponent

    return resolve_opponent(s)


def _simulate(rules: str, seed: int, episodes: int, left: str, right: str, params: dict[str, float],
              random_init: float, n_envs: int, threads: int) -> dict[str, Any]:
    sets = [f"{k}={v!r}" for k, v in params.items()]
    out, err, code = _native.simulate(rules, seed, episodes, min(n_envs, episodes), threads, left, right, sets,
                                      None, True, random_init)
    if code != 0:
        raise PisteError(f"evaluating {left} against {right} failed: {err.strip() or out.strip()}")
    return json.loads(out)


def evaluate(a: str, b: str, rules: str, episodes: int, seed: int, *, params: dict[str, float] | None = None,
             random_init: float = 0.0, n_envs: int = 8, threads: int = 1) -> dict[str, Any]:
    """Counts of every outcome from A's view over `episodes` matches (A left in the first half).

    Returns a JSON-able dict: counts, shares, foul_as_loss counts, episodes, mean_length, rules_sha256,
    seed, and the players as given and as the engine played them.
    """
    if episodes < 1:
        raise ConfigError(f"episodes must be >= 1, not {episodes}")
    from piste.sports import sport_path

    rules = str(sport_path(rules))
    pa, pb = engine_player(a), engine_player(b)
    params = params or {}
    first = episodes - episodes // 2
    counts = dict.fromkeys(OUTCOMES, 0)
    counts["physics_fault"] = 0
    lengths = 0.0
    hashes = set()
    halves = []
    for half, (n, left, right, a_left) in enumerate(((first, pa, pb, True), (episodes - first, pb, pa, False))):
        if n == 0:
            continue
        r = _simulate(rules, seed + half, n, left, right, params, random_init, n_envs, threads)
        c = r["counts"]
        hashes.add(r["rules_hash"])
        me, them = ("left", "right") if a_left else ("right", "left")
        counts["win"] += c["win"] if a_left else c["lose"]
        counts["lose"] += c["lose"] if a_left else c["win"]
        counts["draw"] += c["draw"]
        counts["foul_by_a"] += c[f"foul_by_{me}"]
        counts["foul_by_b"] += c[f"foul_by_{them}"]
        counts["foul_by_both"] += c["foul_by_both"]
        counts["timeout"] += c["timeout"]
        counts["physics_fault"] += c.get("physics_fault", 0)
        lengths += r["mean_length"] * n
        halves.append({"a_side": me, "episodes": n, "seed": seed + half, "state_hash": r["state_hash"]})
    assert len(hashes) == 1
    foul_as_loss = {
        "win": counts["win"] + counts["foul_by_b"],
        "lose": counts["lose"] + counts["foul_by_a"],
        "draw": counts["draw"] + counts["foul_by_both"],
        "timeout": counts["timeout"],
    }
    return {
        "a": os.fspath(a), "b": os.fspath(b), "a_engine": pa, "b_engine": pb,
        "episodes": episodes, "seed": seed, "rules": rules, "rules_sha256": hashes.pop(),
        "params": params, "random_init": random_init,
        "counts": counts, "foul_as_loss": foul_as_loss,
        "score": score(counts, episodes),
        "mean_length": lengths / episodes, "halves": halves,
    }


def score(counts: dict[str, int], episodes: int) -> float:
    """A's score in [0, 1] with fouls counted as losses: win 1, draw or timeout 1/2, loss 0."""
    w = counts["win"] + counts["foul_by_b"]
    d = counts["draw"] + counts["foul_by_both"] + counts["timeout"] + counts.get("physics_fault", 0)
    return (w + 0.5 * d) / max(1, episodes)


def table(r: dict[str, Any]) -> str:
    """The paper's Table 2 and 3 layout, from A's view."""
    n = r["episodes"]
    c, f = r["counts"], r["foul_as_loss"]

    def pct(x: int) -> str:
        return f"{100.0 * x / n:6.2f}%"

    head = (f"{n} episodes of {r['rules']} (rules sha256 {r['rules_sha256'][:16]}), seed {r['seed']}, from A's view\n"
            f"A = {r['a']}\nB = {r['b']}\n"
            f"(A left in {r['halves'][0]['episodes']} episodes, right in {n - r['halves'][0]['episodes']})\n\n")
    cols = ["win", "lose", "draw", "foul by A", "foul by B", "foul by both", "timeout"]
    w = [8, 8, 8, 10, 10, 13, 8]
    line = f"{'scoring':<22}" + "".join(f"{h:>{x}}" for h, x in zip(cols, w)) + "\n"
    normal = [c["win"], c["lose"], c["draw"], c["foul_by_a"], c["foul_by_b"], c["foul_by_both"], c["timeout"]]
    row1 = f"{'normal':<22}" + "".join(f"{pct(v):>{x}}" for v, x in zip(normal, w)) + "\n"
    fl = [pct(f["win"]), pct(f["lose"]), pct(f["draw"]), "n/a", "n/a", "n/a", pct(f["timeout"])]
    row2 = f"{'foul counts as loss':<22}" + "".join(f"{v:>{x}}" for v, x in zip(fl, w)) + "\n"
    tail = f"\nscore of A (foul counts as loss; draw and timeout 1/2): {r['score']:.4f}\nmean length {r['mean_length']:.1f} steps\n"
    if c.get("physics_fault"):
        tail += f"physics faults: {c['physics_fault']}\n"
    return head + line + row1 + row2 + tail
