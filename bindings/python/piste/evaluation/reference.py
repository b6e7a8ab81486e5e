"""The test protocol of the paper's reference code (its Tables 2 and 3), as an evaluation.

One env plays every episode in turn. A, the agent, plays on the left and samples its actions from
its policy's distribution; B plays on the right, deterministically. Once the env has taken more than
`drift_after` steps in all (50,000 in the reference's two-model test), every episode start adds
U(-0.5, 0.5) to each joint position and U(-0.1, 0.1) to each joint velocity of the start before it,
so the start drifts as a random walk across the episodes (`piste_sim::Drift`). Its loop resets an
episode once more than 500 steps have run, so an episode is cut after 501 steps: no timeout at 600
steps can happen. The counts are A's, in all and by blocks of 100 episodes (the drift grows with the
resets, so later blocks start further from the on-guard pose).

Guesses, since the published code counts no outcome: an episode cut after its decisive step, before
its extra steps ended, counts as decided (a counter-touch in the steps it did not play is lost); one
undecided at the cut counts as a timeout. The noise is drawn from piste's seeded per-episode streams,
not the reference's generator, so the walk is another sample of the same process.
"""

from __future__ import annotations

import os
from typing import Any

from piste import _native
from piste.errors import ConfigError, PisteError
from piste.evaluation import _for_a, engine_player, foul_as_loss, score
from piste.run_folder import A_OUTCOMES
from piste.words import plural

#: The reference test loop's noise half-widths and episode cut.
QPOS_NOISE = 0.5
QVEL_NOISE = 0.1
EPISODE_STEPS = 501
#: Steps the env takes before the drift starts, in the reference's test of one model against another.
DRIFT_AFTER = 50_000
#: Far above any evaluation's steps, far below the engine's 64-bit step counter.
MAX_DRIFT_AFTER = 10**12
BLOCK = 100


def evaluate_reference(
    a: str | os.PathLike[str],
    b: str | os.PathLike[str],
    *,
    rules: str = "foil_authors",
    episodes: int = 1000,
    seed: int = 0,
    params: dict[str, float] | None = None,
    drift_after: int = DRIFT_AFTER,
    block: int = BLOCK,
) -> dict[str, Any]:
    """A against B under the reference test protocol (module docstring): counts from A's view in
    all and per block of `block` episodes, with the protocol's facts. Raises ConfigError for a count
    out of range or a player that does not exist."""
    for name, v, lo, hi in (
        ("episodes", episodes, 1, None),
        ("block", block, 1, None),
        ("drift_after", drift_after, 0, MAX_DRIFT_AFTER),
    ):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ConfigError(f"{name} must be a whole number >= {lo}, not {v!r}")
        if hi is not None and v > hi:
            raise ConfigError(f"{name} = {v} is above the limit of {hi} steps")
    from piste.arguments import check_seed
    from piste.limits import MAX_EPISODES
    from piste.shipped import sport_path

    if episodes > MAX_EPISODES:
        raise ConfigError(f"episodes = {episodes} is above the limit of {MAX_EPISODES}")
    if check_seed(seed) is None:
        raise ConfigError("an evaluation needs a seed, a whole number in [0, 2**64)")
    rules_path = str(sport_path(rules))
    pa, pb = engine_player(a, sampled=True), engine_player(b)
    params = params or {}
    try:
        r = _native.simulate_matches(
            rules=rules_path,
            seed=seed,
            episodes=episodes,
            n_envs=1,
            threads=1,
            left=pa,
            right=pb,
            sets=[f"{k}={v!r}" for k, v in params.items()],
            random_init=0.0,
            sample=(True, False),
            drift=(QPOS_NOISE, QVEL_NOISE, drift_after),
            episode_cap=EPISODE_STEPS,
        )
    except PisteError as e:
        detail = str(e).strip().removeprefix("error: ")
        raise PisteError(f"evaluating {a} against {b} by the reference protocol failed: {detail}") from None
    per_episode = [_for_a(c, a_left=True) for c in r["outcomes"]]
    blocks = []
    for start in range(0, episodes, block):
        part = per_episode[start : start + block]
        counts = {k: part.count(k) for k in (*A_OUTCOMES, "physics_fault")}
        blocks.append(
            {
                "first": start,
                "episodes": len(part),
                "counts": counts,
                "foul_as_loss": foul_as_loss(counts),
                "score": score(counts, len(part)),
            }
        )
    counts = {k: per_episode.count(k) for k in A_OUTCOMES}
    counts["physics_fault"] = per_episode.count("physics_fault")
    return {
        "protocol": "reference",
        "a": os.fspath(a),
        "b": os.fspath(b),
        "a_engine": pa,
        "b_engine": pb,
        "episodes": episodes,
        "seed": seed,
        "rules": rules_path,
        "rules_sha256": r["rules_hash"],
        "params": params,
        "counts": counts,
        "foul_as_loss": foul_as_loss(counts),
        "score": score(counts, episodes),
        "mean_length": r["mean_length"],
        "blocks": blocks,
        "modes": {"a": r["modes"]["left"], "b": r["modes"]["right"]},
        "mode_notes": r["mode_notes"],
        "distinct_matches": r["distinct_matches"],
        "drift": {"qpos": QPOS_NOISE, "qvel": QVEL_NOISE, "after_steps": drift_after},
        "episode_steps": EPISODE_STEPS,
    }


def reference_table(r: dict[str, Any]) -> str:
    """`evaluate_reference`'s result as `piste eval --protocol reference` prints it: A's outcome shares
    in all, then one row per block (the drift grows from block to block)."""
    from piste.evaluation import distinct_line

    d = r["drift"]
    head = (
        f"{plural(r['episodes'], 'episode')} of {r['rules']} (rules sha256 {r['rules_sha256'][:16]}), seed {r['seed']}, "
        "by the reference test protocol, from A's view\n"
        f"A = {r['a']} (left, sampling)\nB = {r['b']} (right, deterministic)\n"
        f"one env; start noise U(+-{d['qpos']}) on positions, U(+-{d['qvel']}) on velocities, accumulating across "
        f"resets after {d['after_steps']} env steps; episodes cut after {r['episode_steps']} steps\n\n"
    )
    cols = ("win", "lose", "draw", "foul_by_a", "foul_by_b", "foul_by_both", "timeout", "physics_fault")
    names = ("win", "lose", "draw", "foul by A", "foul by B", "foul by both", "timeout", "fault")
    widths = [8, 8, 8, 10, 10, 13, 8, 8, 8]

    def row(label: str, counts: dict[str, int], n: int, s: float) -> str:
        cells = [f"{100.0 * counts.get(k, 0) / max(1, n):6.2f}%" for k in cols] + [f"{s:.3f}"]
        return f"{label:<18}" + "".join(f"{c:>{w}}" for c, w in zip(cells, widths)) + "\n"

    text = head + f"{'episodes':<18}" + "".join(f"{h:>{w}}" for h, w in zip((*names, "score"), widths)) + "\n"
    text += row(f"all {r['episodes']}", r["counts"], r["episodes"], r["score"])
    for b in r["blocks"]:
        text += row(f"{b['first']}-{b['first'] + b['episodes'] - 1}", b["counts"], b["episodes"], b["score"])
    tail = "\nscore of A (foul counts as loss; draw, timeout and a physics fault 1/2)\n"
    return text + tail + f"mean length {r['mean_length']:.1f} steps\n" + distinct_line(r)
