"""A run that stands for a cell of another scenario file.

Several of the paper's figures share a setting: Fig. 5's "all rewards", Fig. 6's +-10 and Fig. 7's
fixed start are the same model (seed 0, the same env, learner and stages), written in three scenario
files. piste's training is deterministic and its seeds derive from the scenario's seed and fixed
labels only (never its name or cell), so those files train the same bits: one run serves all three.
The manifest says so with `stands_for` and `cell`, and `piste results` accepts it only when the
training-relevant part of the run's resolved scenario equals the cell's, key by key, with the rule
file's parameters compared as the match plays them (an override equal to the default is no change).
"""

from __future__ import annotations

import json
from typing import Any

from piste import _native
from piste.errors import PisteError
from piste.training.resume import differences

#: What decides a run's training; names, descriptions, evaluations and reports do not.
TRAINING_PARTS = ("env", "learner", "metrics", "stage")


def training(scenario: dict[str, Any], rules: str) -> dict[str, Any]:
    """The parts of a resolved scenario that decide what its training computes, with the rule file
    named by its bytes (sha256) and its parameters resolved against `rules` (that file's path)."""
    data = json.loads(json.dumps(scenario))  # run.json's round trip: tuples become lists
    out: dict[str, Any] = {k: data.get(k) for k in TRAINING_PARTS}
    out["seed"] = data.get("scenario", {}).get("seed")
    env = dict(out["env"] or {})
    env.pop("rules", None)
    params = env.get("params") or {}
    env["params"] = dict(_native.rules_params(rules, sorted((k, float(v)) for k, v in params.items())))
    out["env"] = env
    return out


def stand_in_problem(run_scenario: dict[str, Any], shipped: str, cell: int) -> tuple[str | None, dict[str, Any]]:
    """(why the run cannot stand for cell `cell` of the scenario `shipped`, or None; the cell's grid
    overrides, which name the setting the run stands for)."""
    from piste.shipped import scenario_path
    from piste.training.scenario import load

    try:
        sc = load(scenario_path(shipped), cell=cell)
    except PisteError as e:
        return f"cannot read {shipped} cell {cell}: {e}", {}
    overrides = sc.data.get("run", {}).get("overrides", {})
    rules = sc.data["env"]["rules"]
    want_sha = sc.data["env"].get("rules_sha256")
    have_sha = run_scenario.get("env", {}).get("rules_sha256")
    if want_sha != have_sha:
        return f"its rule file (sha256 {have_sha}) is not {shipped}'s ({want_sha})", overrides
    try:
        diffs = differences(
            training(sc.data, rules),
            training(run_scenario, rules),
            labels=(f"in {shipped} cell {cell}", "in the run"),
        )
    except PisteError as e:
        return f"cannot compare its parameters: {e}", overrides
    if diffs:
        return "its training differs from " + f"{shipped} cell {cell}'s: " + "; ".join(diffs[:4]), overrides
    return None, overrides
