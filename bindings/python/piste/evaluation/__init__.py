"""`piste eval A B`: seeded matches between two players, counted from A's view, in the paper's Table 2
and Table 3 format.

A and B are built-in opponents or checkpoints (SB3 `.zip`, exported once to a piste actor file that
the engine plays itself, or an actor file). A plays left in the first half of the episodes and right
in the second, so neither side's advantage leans the result. Outcomes come from the engine's verdict
(`piste simulate --json`), never from reward signs.

"Foul counts as a loss" (Table 3): a foul by A is a loss for A, a foul by B a win for A, a foul by both
a draw.

Replays (`record=DIR`): the first `record_count` matches of each half are kept, as the engine's
PISTERPL files that `piste replay verify` re-simulates bit for bit:

    DIR/a_left/match_000000.replay ...    A on the left (the first half)
    DIR/a_right/match_000000.replay ...   A on the right (the second half)
    DIR/index.json                        every replay file: who played left and right (as given and
                                          as the engine played them), seed, match index, outcome,
                                          length, final state hash

Which matches are kept depends on the match index only (match k of a half is seeded by (that half's
seed, k)), never on `n_envs` or `threads`, so the same call writes the same bytes.

Sampling (`sample`): "none" (the default) plays both players deterministically; "a", "b" or "both"
make that player draw its actions from its policy's distribution inside the engine (SB3's
`predict(deterministic=False)`), from a stream seeded per (half's seed, match, side), so the same
call plays the same matches bit for bit. A player with no distribution (a built-in opponent, TD3,
DDPG) plays as always; `modes` and `mode_notes` in the result say so. `distinct_matches` counts the
episodes' distinct final states: deterministic players from a fixed start play one match per side
again and again, and the count shows it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from piste import _native
from piste.errors import ConfigError, PisteError, PisteIOError
from piste.players.resolve import BUILT_IN, resolve_opponent
from piste.run_folder import A_OUTCOMES
from piste.seeds import half_seed
from piste.words import plural

#: Who samples its actions: neither player, A, B, or both.
SAMPLE_MODES = ("none", "a", "b", "both")
#: The replay folders of the two halves, under `record`.
HALF_FOLDERS = ("a_left", "a_right")
INDEX_FORMAT = 1


def engine_player(ref: str | os.PathLike[str], sampled: bool = False) -> str:
    """What the engine is given for a player: a built-in name, or an actor file's path (for a sampled
    player, one that holds the action distribution when the checkpoint has one)."""
    return resolve_opponent(ref, sampled=sampled)


def check_sample(sample: Any) -> str:
    """A sampling mode (`SAMPLE_MODES`), or ConfigError naming the choices."""
    if sample not in SAMPLE_MODES:
        raise ConfigError(f"sample must be one of {', '.join(SAMPLE_MODES)} (who samples its actions), not {sample!r}")
    return str(sample)


def _simulate(
    rules: str,
    seed: int,
    episodes: int,
    left: str,
    right: str,
    params: dict[str, float],
    random_init: float,
    n_envs: int,
    threads: int,
    record: Path | None = None,
    record_count: int | None = None,
    sample: tuple[bool, bool] = (False, False),
) -> dict[str, Any]:
    sets = [f"{k}={v!r}" for k, v in params.items()]
    try:
        return _native.simulate_matches(
            rules=rules,
            seed=seed,
            episodes=episodes,
            n_envs=min(n_envs, episodes),
            threads=threads,
            left=left,
            right=right,
            sets=sets,
            random_init=random_init,
            record=None if record is None else str(record),
            record_count=record_count if record is not None else None,
            sample=(bool(sample[0]), bool(sample[1])),
        )
    except PisteError as e:
        # The caller prints its own "error: "; the engine's message says what went wrong.
        detail = str(e).strip().removeprefix("error: ")
        raise PisteError(f"evaluating {left} against {right} failed: {detail}") from None


def make_folder(path: Path, what: str = "replays") -> Path:
    """Creates `path` (and its parents) for writing, or raises PisteIOError naming it."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise PisteIOError(f"{path}: cannot write {what} there: it exists and is not a folder") from None
    except OSError as e:
        blocker = next((p for p in path.parents if p.exists()), None)
        why = (
            f"{blocker} is a file, not a folder"
            if blocker is not None and not blocker.is_dir()
            else e.strerror or str(e)
        )
        raise PisteIOError(f"{path}: cannot create the folder for {what}: {why}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise PisteIOError(f"{path}: cannot write {what} there: the folder is not writable")
    return path


def check_record_count(record_count: Any) -> int:
    if isinstance(record_count, bool) or not isinstance(record_count, int) or record_count < 1:
        raise ConfigError(f"the record count (replays kept per half) must be a whole number >= 1, not {record_count!r}")
    return record_count


def _index_player(engine: str, folder: Path) -> str:
    """An engine player for index.json: a built-in name, or an actor file relative to the index's
    folder (so a run folder can move, and two runs of one scenario write the same index)."""
    if engine in BUILT_IN or not Path(engine).is_absolute():
        return engine
    return os.path.relpath(engine, folder.resolve())


def _for_a(category: str, a_left: bool) -> str:
    """An outcome from left's view (the engine's category) as seen by A (evaluate's count names)."""
    if category in ("win", "lose"):
        return category if a_left else {"win": "lose", "lose": "win"}[category]
    if category == "foul_by_left":
        return "foul_by_a" if a_left else "foul_by_b"
    if category == "foul_by_right":
        return "foul_by_b" if a_left else "foul_by_a"
    return category


def evaluate(
    a: str,
    b: str,
    rules: str,
    episodes: int,
    seed: int,
    *,
    params: dict[str, float] | None = None,
    random_init: float = 0.0,
    n_envs: int = 8,
    threads: int = 1,
    record: Path | None = None,
    record_count: int = 2,
    names: tuple[str, str] | None = None,
    map_halves: Any = None,
    sample: str = "none",
) -> dict[str, Any]:
    """Counts of every outcome from A's view over `episodes` matches (A left in the first half).

    With `record`, replays of the first `record_count` matches of each half go to `record/a_left/`
    and `record/a_right/`, listed in `record/index.json` (see the module docstring); `names` is how
    A and B are named there and in the result (default: as given). `map_halves` runs the halves'
    engine calls (a list of `_simulate` keyword sets, in order; default: here, one after the other).
    `sample` ("none", "a", "b", "both"): which players sample their actions (see the module docstring).

    Returns a JSON-able dict: counts, shares, foul_as_loss counts, episodes, mean_length, rules_sha256,
    seed, the players as given and as the engine played them, sample, modes (each player's: sampled
    or deterministic), mode_notes, distinct_matches, and with `record` a `replays` entry (the folder
    and its files).

    Raises:
        ConfigError: episodes < 1, record_count < 1, random_init outside [0, 100], an unknown sample mode,
            or a player that does not exist.
        PisteIOError: `record` cannot be created or written.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"episodes must be a whole number >= 1, not {episodes!r}")
    from piste.limits import MAX_EPISODES

    if episodes > MAX_EPISODES:
        raise ConfigError(f"episodes = {episodes} is above the limit of {MAX_EPISODES}")
    from piste.arguments import check_seed, random_init_value

    if seed is None or check_seed(seed) is None:
        raise ConfigError("an evaluation needs a seed, a whole number in [0, 2**64)")
    random_init_value(random_init)  # checked here; the result records it as given
    if record is not None:
        record_count = check_record_count(record_count)
        record = make_folder(Path(record))
    from piste.shipped import sport_path

    rules = str(sport_path(rules))
    sample = check_sample(sample)
    sa, sb = sample in ("a", "both"), sample in ("b", "both")
    pa, pb = engine_player(a, sa), engine_player(b, sb)
    name_a, name_b = names if names is not None else (os.fspath(a), os.fspath(b))
    params = params or {}
    replays: list[dict[str, Any]] = []
    first = episodes - episodes // 2
    counts = dict.fromkeys(A_OUTCOMES, 0)
    counts["physics_fault"] = 0
    lengths = 0.0
    hashes = set()
    halves = []
    specs = []
    for half, (n, left, right, a_left) in enumerate(((first, pa, pb, True), (episodes - first, pb, pa, False))):
        if n:
            specs.append(
                (half, n, left, right, a_left, None if record is None else make_folder(record / HALF_FOLDERS[half]))
            )
    finals: set[str] = set()
    possible: set[str] = set()
    modes: dict[str, str] = {}
    notes: list[str] = []
    # Each half is a seeded chunk of its own: where it runs cannot change which seed plays which match.
    jobs: list[dict[str, Any]] = [
        {
            "rules": rules,
            "seed": half_seed(seed, half),
            "episodes": n,
            "left": left,
            "right": right,
            "params": params,
            "random_init": random_init,
            "n_envs": n_envs,
            "threads": threads,
            "record": folder,
            "record_count": record_count,
            "sample": (sa, sb) if a_left else (sb, sa),
        }
        for half, n, left, right, a_left, folder in specs
    ]
    runs = [_simulate(**j) for j in jobs] if map_halves is None else map_halves(jobs)
    for (half, n, left, right, a_left, _folder), r in zip(specs, runs):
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
        finals.update(r["final_state_hashes"])
        possible.update(x for name in r["possible"] for x in _A_VIEW.get(name, (name,)))
        modes.setdefault("a", r["modes"][me])
        modes.setdefault("b", r["modes"][them])
        notes += [x for x in r["mode_notes"] if x not in notes]
        halves.append(
            {
                "a_side": me,
                "episodes": n,
                "seed": half_seed(seed, half),
                "state_hash": r["state_hash"],
                "distinct_matches": r["distinct_matches"],
            }
        )
        for m in r.get("recorded", []):
            assert record is not None  # matches are recorded only into a record folder
            replays.append(
                {
                    "file": f"{HALF_FOLDERS[half]}/{m['file']}",
                    "a_side": me,
                    "left": name_a if a_left else name_b,
                    "right": name_b if a_left else name_a,
                    "left_engine": _index_player(left, record),
                    "right_engine": _index_player(right, record),
                    "seed": half_seed(seed, half),
                    "match": m["match"],
                    "outcome": m["category"],
                    "outcome_for_a": _for_a(m["category"], a_left),
                    "length": m["length"],
                    "state_hash": m["state_hash"],
                }
            )
    assert len(hashes) == 1
    result = {
        "a": name_a,
        "b": name_b,
        "a_engine": pa,
        "b_engine": pb,
        "episodes": episodes,
        "seed": seed,
        "rules": rules,
        "rules_sha256": hashes.pop(),
        "params": params,
        "random_init": random_init,
        "counts": counts,
        "possible": [k for k in A_OUTCOMES if k in possible],
        "foul_as_loss": foul_as_loss(counts),
        "score": score(counts, episodes),
        "mean_length": lengths / episodes,
        "halves": halves,
        "sample": sample,
        "modes": modes,
        "mode_notes": notes,
        "distinct_matches": len(finals),
    }
    if record is not None:
        index = {
            "format": INDEX_FORMAT,
            "a": name_a,
            "b": name_b,
            "a_engine": _index_player(pa, record),
            "b_engine": _index_player(pb, record),
            "rules": rules,
            "rules_sha256": result["rules_sha256"],
            "params": params,
            "random_init": random_init,
            "episodes": episodes,
            "seed": seed,
            "record_count": record_count,
            "replays": replays,
            "sample": sample,
            "modes": modes,
        }
        from piste.files import write_atomically

        try:
            write_atomically(record / "index.json", (json.dumps(index, indent=2) + "\n").encode())
        except OSError as e:
            raise PisteIOError(f"{record / 'index.json'}: cannot write it: {e.strerror or e}") from None
        result["replays"] = {"folder": str(record), "index": "index.json", "files": [x["file"] for x in replays]}
    return result


#: A left-view category's names from A's view, over the halves where A plays either side.
_A_VIEW = {
    "win": ("win", "lose"),
    "lose": ("win", "lose"),
    "foul_by_left": ("foul_by_a", "foul_by_b"),
    "foul_by_right": ("foul_by_a", "foul_by_b"),
}


def shown_outcomes(r: dict[str, Any]) -> list[str]:
    """The outcomes (`A_OUTCOMES` names) a table of the result `r` shows: those its sport's rules can
    give (sumo's bouts have no fouls or timeouts) and any other that occurred. A result written before
    piste recorded the sport's outcomes shows all."""
    possible = r.get("possible", A_OUTCOMES)
    return [k for k in A_OUTCOMES if k in possible or r["counts"].get(k)]


def scoring(r: dict[str, Any]) -> str:
    """How A's score counts the outcomes its table shows."""
    shown = shown_outcomes(r)
    fouls = "foul counts as loss; " if any(k.startswith("foul_") for k in shown) else ""
    return fouls + ("draw and timeout 1/2" if "timeout" in shown else "draw 1/2")


def foul_as_loss(counts: dict[str, int]) -> dict[str, int]:
    """A's counts with a foul scored as a loss for its fencer (a foul by both as a draw): the second
    scoring of the paper's tables."""
    return {
        "win": counts["win"] + counts["foul_by_b"],
        "lose": counts["lose"] + counts["foul_by_a"],
        "draw": counts["draw"] + counts["foul_by_both"],
        "timeout": counts["timeout"],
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

    head = (
        f"{plural(n, 'episode')} of {r['rules']} (rules sha256 {r['rules_sha256'][:16]}), seed {r['seed']}, from A's view\n"
        f"A = {r['a']}\nB = {r['b']}\n"
        f"(A left in {plural(r['halves'][0]['episodes'], 'episode')}, right in {n - r['halves'][0]['episodes']})\n\n"
    )
    labels = dict(zip(A_OUTCOMES, ("win", "lose", "draw", "foul by A", "foul by B", "foul by both", "timeout")))
    widths = dict(zip(A_OUTCOMES, (8, 8, 8, 10, 10, 13, 8)))
    shown = shown_outcomes(r)
    line = f"{'scoring':<22}" + "".join(f"{labels[k]:>{widths[k]}}" for k in shown) + "\n"
    row1 = f"{'normal':<22}" + "".join(f"{pct(c[k]):>{widths[k]}}" for k in shown) + "\n"
    row2 = ""
    if any(k.startswith("foul_") for k in shown):
        fl = {k: pct(f[k]) if k in f else "n/a" for k in shown}
        row2 = f"{'foul counts as loss':<22}" + "".join(f"{fl[k]:>{widths[k]}}" for k in shown) + "\n"
    tail = f"\nscore of A ({scoring(r)}): {r['score']:.4f}\nmean length {r['mean_length']:.1f} steps\n"
    tail += distinct_line(r)
    if c.get("physics_fault"):
        tail += f"physics faults: {c['physics_fault']}\n"
    return head + line + row1 + row2 + tail


def shown_mode(player: Any, mode: Any) -> str:
    """A player's mode as a table says it: the built-in `random` draws its actions (seeded), so it is
    not called deterministic; results written before modes existed were deterministic. As the
    engine's `piste simulate` table."""
    return "random (seeded)" if player == "random" else str(mode or "deterministic")


def distinct_line(r: dict[str, Any]) -> str:
    """The table's lines on how many matches its episodes were, and who sampled (results written
    before sampling existed have neither: nothing is printed for them)."""
    if "distinct_matches" not in r:
        return ""
    n = r["episodes"]
    modes = r.get("modes", {})
    text = (
        f"distinct matches: {r['distinct_matches']} of {plural(n, 'episode')} (distinct final states)\n"
        f"actions: A {shown_mode(r['a'], modes.get('a'))}, B {shown_mode(r['b'], modes.get('b'))}\n"
    )
    return text + "".join(f"note: {x}\n" for x in r.get("mode_notes", []))
