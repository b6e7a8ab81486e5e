"""`--steps-scale F`: every step and episode count of a scenario multiplied by F, and, below 1, the
floor that keeps a shortened run's curves from being empty.

A stage is cut into segments (between two checkpoints, periodic evaluations or self-play refreshes),
and each segment starts every env on a new episode, so an episode ends only inside one segment.
Scaled alone, the quickstart's first stage at 0.01 keeps 2,000 steps, 250 per env, in 4 segments of
62: not one episode of 630 steps ends, and the run's curves and report are empty. So below 1:

- every period (`checkpoint_every`, `eval_every`, `opponent.refresh_every`) keeps at least
  `n_envs` x the longest episode, so that a segment holds a whole episode in each env;
- every stage keeps at least the steps for the metrics window's episodes (at most
  MIN_SCALED_WINDOW) to end in it even if every one lasts that longest, counted over its segments
  as the run's plan cuts them.

Neither ever exceeds the scenario's own count, and `--no-floor` (`load(steps_floor=False)`) scales
the counts alone, for a smoke test. The longest episode is measured once: the engine plays two
stationary fencers (nobody decides, the time limit ends it) under the scenario's rules and params,
or `env.max_episode_steps` where that is shorter.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from piste.training.scenario.schema import MIN_SCALED_WINDOW, SCALED, SCALED_HYPERPARAMETERS

#: Step periods of a stage that the floor keeps to a whole episode in every env.
PERIODS = ("checkpoint_every", "eval_every")


@dataclass(frozen=True)
class StageFloor:
    """What one stage of a scaled run was kept at: `steps`, so that `window` episodes of at most
    `episode_steps` end in it across `n_envs` envs and its `segments`."""

    index: int
    name: str
    steps: int
    segments: int
    n_envs: int
    episode_steps: int
    window: int


def scaled_count(v: int, f: float) -> int:
    """A count times `f`, never below 1 (0 stays 0: off)."""
    return 0 if v == 0 else max(1, round(v * f))


def longest_episode(env: dict[str, Any]) -> int:
    """The steps of an episode nobody decides under `env`'s rules and params (two stationary fencers
    until the time limit ends it), or `max_episode_steps` where shorter."""
    from piste import _native

    params = list(env.get("params", {}).items())
    cap = int(env["max_episode_steps"]) if env.get("max_episode_steps") else None
    e = _native.Engine(
        env["rules"], 1, 1, params, 0.0, "stationary", "stationary", cap, rules_seed=env.get("rules_seed")
    )
    e.reset(seed=0)
    steps = 0
    while True:  # the engine's step cap ends any episode
        steps += 1
        if e.views(e.step())["dones"][0]:
            return steps


def _segment_lengths(stage: dict[str, Any], rollout: int) -> list[int]:
    """The lengths of the stage's segments, as the run's plan cuts them (in whole rollouts)."""
    from piste.training.plan import make_plan

    ends = make_plan([{**stage, "learner": "same"}], rollout)[0].ends
    return [b - a for a, b in zip([0, *ends], ends)]


def _guaranteed(stage: dict[str, Any], rollout: int, n: int, length: int) -> int:
    """The episodes that end in `stage` even if each lasts `length` steps: each segment holds whole
    episodes only, `n` envs side by side."""
    return sum(n * (d // (n * length)) for d in _segment_lengths(stage, rollout))


def _floor_stage(stage: dict[str, Any], own: int, rollout: int, unit: int, n: int, length: int, window: int) -> int:
    """The fewest steps, from the stage's scaled count up to its own, in which `window` episodes end,
    grown by `unit` (one episode in every env, in whole rollouts)."""
    steps = max(stage["steps"], min(own, unit * -(-window // n)))
    while steps < own and _guaranteed({**stage, "steps": steps}, rollout, n, length) < window:
        steps = min(own, steps + unit)
    return steps


def _rollout(data: dict[str, Any]) -> int:
    """Steps per rollout of the scaled learner (every env's share): segments end on its multiples."""
    from piste.errors import ConfigError
    from piste.training.plan import rollout_size

    n = int(data["env"]["n_envs"])
    try:
        return rollout_size(data["learner"]["algorithm"], n, data["learner"]["hyperparameters"])
    except ConfigError:
        return n  # refused where the run is planned, with its own message


def scale(data: dict[str, Any], f: float, floor: bool = True) -> tuple[list[tuple[str, int, int]], list[StageFloor]]:
    """Applies --steps-scale `f` to `data` in place; returns each count it changed as (where, before,
    after) and the stages the floor kept longer than `f` alone (none when `floor` is False)."""
    changed: list[tuple[str, int, int]] = []
    floors: list[StageFloor] = []
    if f == 1.0:
        return changed, floors
    floored = floor and f < 1.0
    n = int(data["env"]["n_envs"])
    length = longest_episode(data["env"]) if floored else 0
    # The window's episodes, at most MIN_SCALED_WINDOW of them: enough for the curves to show
    # something, without making a run scaled by 0.5 longer than half the scenario.
    window = min(MIN_SCALED_WINDOW, data["metrics"]["window"])

    def put(where: str, table: dict[str, Any], k: str, v: int, into: list[tuple[str, int, int]] = changed) -> None:
        if v != table[k]:
            into.append((f"{where}{k}", table[k], v))
            table[k] = v

    # The hyperparameters first (the rollout depends on n_steps), listed last.
    hp = data["learner"]["hyperparameters"]
    hp_changed: list[tuple[str, int, int]] = []
    for k in SCALED_HYPERPARAMETERS:
        if isinstance(hp.get(k), int) and not isinstance(hp.get(k), bool):
            v = max(2 if k != "learning_starts" else 0, round(hp[k] * f))
            put("learner.hyperparameters.", hp, k, v, hp_changed)
    rollout = _rollout(data)
    # One episode in every env, in whole rollouts, so that no segment's end is rounded below it.
    unit = -(-n * length // rollout) * rollout

    def period(v: int) -> int:
        """A segment holds a whole episode in every env (never more than the scenario's own period)."""
        return max(scaled_count(v, f), min(v, unit)) if floored and v else scaled_count(v, f)

    for section, keys in SCALED.items():
        items = data[section] if isinstance(data[section], list) else [data[section]]
        for i, item in enumerate(items):
            where = f"{section}[{i}]." if isinstance(data[section], list) else f"{section}."  # as errors name keys
            own, start = item.get("steps", 0), len(changed)
            for k in keys:
                if k in item:
                    v = period(item[k]) if section == "stage" and k in PERIODS else scaled_count(item[k], f)
                    if section == "metrics" and k == "window":
                        v = max(v, min(item[k], MIN_SCALED_WINDOW))
                    put(where, item, k, v)
            if section != "stage":
                continue
            opp = item.get("opponent")
            if isinstance(opp, dict) and opp.get("kind") == "self":
                put(f"{where}opponent.", opp, "refresh_every", period(opp["refresh_every"]))
            if floored and own > 0:
                kept = _floor_stage(item, own, rollout, unit, n, length, window)
                if kept > item["steps"]:
                    # Listed once, from the scenario's count, where the stage's list begins.
                    changed[:] = [c for c in changed if c[0] != f"{where}steps"]
                    if kept != own:
                        changed.insert(start, (f"{where}steps", own, kept))
                    item["steps"] = kept
                    segments = len(_segment_lengths(item, rollout))
                    floors.append(StageFloor(i, item["name"], kept, segments, n, length, window))
    return changed + hp_changed, floors


def summary(f: float, changed: list[tuple[str, int, int]], floors: list[StageFloor], floor: bool = True) -> str | None:
    """What --steps-scale changed (with the floor unless `floor` is False), for the start of a run
    (None at scale 1)."""
    if f == 1.0:
        return None
    head = (
        f"--steps-scale {f:g}: a shortened run, for trying things out (its curves and tables are not the "
        f"scenario's); every step and episode count is scaled, never below 1, and metrics.window keeps at "
        f"least {MIN_SCALED_WINDOW} episodes"
    )
    if f < 1.0 and floor:
        head += "; each period keeps a whole episode in every env, each stage its metrics window's episodes"
    lines = [head + ":", *(f"  {k}: {a:,} -> {b:,}" for k, a, b in changed)]
    for fl in floors:
        lines.append(
            f"stage[{fl.index}] ({fl.name}) keeps {fl.steps:,} steps: the metrics window's {fl.window} episodes "
            f"end in it even if each lasts {fl.episode_steps} steps (an undecided episode's length), "
            f"{fl.n_envs} envs side by side, in {fl.segments} segment{'s' if fl.segments != 1 else ''} "
            "(a checkpoint, evaluation or refresh starts every env on a new episode)"
        )
    if floors:
        lines.append("(--no-floor: every count scaled alone, a smoke test whose curves may stay empty)")
    return "\n".join(lines)
