"""Runs of one algorithm that a figure trains with other learner settings than every other run of that
algorithm on the page (Fig. 4's grid gives each algorithm SB3's defaults, the other figures set PPO's
rollout length): computed from the runs' resolved scenarios, so the page flags it where it holds and
nowhere else.
"""

from __future__ import annotations

import inspect
from typing import Any

from studies.paper.runs import Run


def _defaults(algorithm: str) -> dict[str, Any]:
    """SB3's defaults for `algorithm`'s constructor (none for an algorithm SB3 does not have)."""
    import stable_baselines3

    cls = getattr(stable_baselines3, algorithm, None)
    if cls is None:
        return {}
    return {k: p.default for k, p in inspect.signature(cls.__init__).parameters.items() if p.default is not p.empty}


def settings(run: Run, defaults: dict[str, Any], keys: set[str]) -> dict[str, Any]:
    """The learner as it trains: its table without the device, with each hyperparameter in `keys` that
    the run does not set taken at SB3's default (an explicit default is no difference)."""
    learner = dict(run.scenario.get("learner", {}))
    learner.pop("device", None)
    hp = {k: defaults.get(k) for k in keys} | dict(learner.pop("hyperparameters", None) or {})
    return learner | {f"hyperparameters.{k}": v for k, v in hp.items()}


def _shown(values: dict[str, Any]) -> str:
    def value(v: Any) -> str:
        return "not set" if v is None else str(v)

    return ", ".join(f"`{k.removeprefix('hyperparameters.')} = {value(v)}`" for k, v in sorted(values.items()))


def _most_common(settings: list[dict[str, Any]]) -> tuple[dict[str, Any], int]:
    """The settings most of `settings` share (the first such on a tie), and how many share them."""
    groups: list[tuple[dict[str, Any], int]] = []
    for s in settings:
        for i, (g, n) in enumerate(groups):
            if g == s:
                groups[i] = (g, n + 1)
                break
        else:
            groups.append((s, 1))
    return max(groups, key=lambda gn: gn[1])


def trained_differently(mine: list[Run], everyone: list[Run]) -> list[str]:
    """For each algorithm of `mine` (one claim's started runs): a line when every run of it elsewhere on
    the page (`everyone`, each folder once) trains with other learner settings than all of `mine`."""
    lines = []
    folders = {r.folder for r in mine}
    by_algo: dict[str, list[Run]] = {}
    for r in mine:
        if r.data:
            by_algo.setdefault(str(r.scenario.get("learner", {}).get("algorithm")), []).append(r)
    for algo, runs in by_algo.items():
        others = [
            r
            for r in everyone
            if r.data and r.folder not in folders and str(r.scenario.get("learner", {}).get("algorithm")) == algo
        ]
        if not others:
            continue
        keys = {k for r in runs + others for k in r.scenario.get("learner", {}).get("hyperparameters", {}) or {}}
        d = _defaults(algo)
        here = [settings(r, d, keys) for r in runs]
        there = [settings(r, d, keys) for r in others]
        if any(h == t for h in here for t in there):
            continue
        # Against the settings most other runs share: the keys where a run trained unlike the most
        # common setting (a few runs of yet other settings do not widen the line).
        common, sharing = _most_common(there)
        differ = {k for k in set(here[0]) | set(common) if here[0].get(k) != common.get(k)}
        lines.append(
            f"{algo}: this figure's runs ({', '.join(f'`{r.name}`' for r in runs)}) train with "
            f"{_shown({k: here[0].get(k) for k in differ})}, every other {algo} run on this page "
            f"({len(others)} runs) with {_shown({k: common.get(k) for k in differ})}"
            + ("" if sharing == len(there) else f" ({sharing} of them; the others with other values)")
            + f": its curves are not {algo} as the other figures train it."
        )
    return lines
