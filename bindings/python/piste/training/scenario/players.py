"""References to players in a scenario: a stage's opponent, an evaluation's sides, a pool's members."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from piste.errors import did_you_mean
from piste.players.resolve import BUILT_IN
from piste.training.scenario.checker import Checker
from piste.training.scenario.schema import COUNT, MEMBER_KEYS, NUMBER, OPPONENT_KEYS, describe


def find_file(ref: str, base: Path) -> Path | None:
    p = Path(ref).expanduser()
    for cand in [p] if p.is_absolute() else [base / p, Path.cwd() / p]:
        if cand.is_file():
            return cand.resolve()
    return None


def _looks_like_path(ref: str) -> bool:
    return "/" in ref or ref.endswith((".zip", ".piste-actor"))


def _dac_problem(path: Path) -> str | None:
    """What is wrong with a DAC checkpoint, read and checked as its export will read it (every value,
    the sizes, the weights' shapes; nothing built), so a bad one stops the run before anything is
    written; None for a good one or another kind of file."""
    from piste.dac.io import is_dac_checkpoint, read_dac_file
    from piste.errors import PisteError

    if not is_dac_checkpoint(path):
        return None
    try:
        read_dac_file(path)
    except PisteError as e:
        return str(e)
    return None


def check_reference(
    ck: Checker, ref: Any, path: tuple, earlier: list[str], later: list[str], base: Path, allow_self: bool
) -> Any:
    """A reference to a player: a built-in opponent, `stage:NAME` (that stage's final checkpoint),
    `learner` (the learner now), `self`, or a checkpoint file. Returns it resolved, or None."""
    if not isinstance(ref, str):
        ck.add(path, f"expected a player reference (a string), not {describe(ref)}")
        return None
    if ref in BUILT_IN or ref == "learner" or (allow_self and ref == "self"):
        return ref
    if ref.startswith("stage:"):
        name = ref[len("stage:") :]
        if name in earlier:
            return ref
        if name in later:
            ck.add(path, f"stage `{name}` has not run yet at this point; a stage can only use stages before it")
        else:
            stages = earlier + later
            # The suggestion names the reference as written, `stage:NAME`, closeness judged on the names.
            hint = did_you_mean(name, stages, cutoff=0.5).replace("`", "`stage:", 1)
            hint = hint or (f" (stages: {', '.join(stages)})" if stages else "")
            ck.add(path, f"no stage named `{name}`{hint}")
        return None
    if _looks_like_path(ref):
        found = find_file(ref, base)
        if found is None:
            ck.add(path, f"checkpoint file {ref!r} not found (looked beside the scenario file and in {Path.cwd()})")
            return None
        problem = _dac_problem(found)
        if problem is not None:
            ck.add(path, problem)
            return None
        return str(found)
    known = list(BUILT_IN) + ["learner"] + (["self"] if allow_self else [])
    ck.add(
        path,
        f"unknown player {ref!r}{did_you_mean(ref, known, cutoff=0.5)} (a built-in opponent {', '.join(BUILT_IN)}, `stage:NAME`, "
        f"`learner`, `self`, or a checkpoint file)",
    )
    return None


def opponent(ck: Checker, raw: Any, path: tuple, earlier: list[str], later: list[str], base: Path) -> Any:
    if isinstance(raw, str):
        if raw == "self":
            return {"kind": "self", "refresh_every": OPPONENT_KEYS["refresh_every"], "start": "learner"}
        ref = check_reference(ck, raw, path, earlier, later, base, allow_self=False)
        if ref == "learner":
            ck.add(path, "the learner cannot be its own fixed opponent; use `self` for self-play")
            return None
        return ref
    if not isinstance(raw, dict):
        ck.add(path, f"expected a player reference or a table with `kind`, not {describe(raw)}")
        return None
    for k in raw:
        if k not in OPPONENT_KEYS:
            ck.unknown(path + (k,), list(OPPONENT_KEYS))
    kind = raw.get("kind")
    if kind not in ("self", "pool"):
        ck.add(path + ("kind",), f'expected `kind = "self"` or `kind = "pool"`, not {describe(kind)}')
        return None
    if kind == "self":
        for k in ("members",):
            if k in raw:
                ck.add(path + (k,), '`members` belongs to `kind = "pool"`')
        every = ck.value(path + ("refresh_every",), COUNT, raw.get("refresh_every", OPPONENT_KEYS["refresh_every"]))
        if every == 0:
            ck.add(path + ("refresh_every",), "expected a number of steps >= 1")
        start = check_reference(ck, raw.get("start", "learner"), path + ("start",), earlier, later, base, False)
        return {"kind": "self", "refresh_every": every, "start": start}
    for k in ("refresh_every", "start"):
        if k in raw:
            ck.add(path + (k,), f'`{k}` belongs to `kind = "self"`')
    members = raw.get("members")
    if not isinstance(members, list) or not members:
        ck.add(path + ("members",), 'a pool needs `members = [{ opponent = "...", weight = 1.0 }, ...]`')
        return None
    out = []
    for i, m in enumerate(members):
        mp = path + ("members", i)
        if not isinstance(m, dict):
            ck.add(mp, f"expected a table {{ opponent = ..., weight = ... }}, not {describe(m)}")
            continue
        for k in m:
            if k not in MEMBER_KEYS:
                ck.unknown(mp + (k,), list(MEMBER_KEYS))
        ref = check_reference(ck, m.get("opponent"), mp + ("opponent",), earlier, later, base, False)
        w = ck.value(mp + ("weight",), NUMBER, m.get("weight", 1.0))
        if w is not None and w <= 0:
            ck.add(mp + ("weight",), f"expected a weight > 0, not {w}")
        if ref == "learner":
            ck.add(mp + ("opponent",), "a pool member is a fixed player, not `learner`")
        out.append({"opponent": ref, "weight": w})
    return {"kind": "pool", "members": out}
