"""A run's plan: each stage's length rounded up to whole rollouts, and the steps inside it where a
segment ends (a checkpoint), the self-play opponent is refreshed, and a periodic evaluation runs."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from piste.errors import ConfigError
from piste.training.algorithms import BY_NAME


@dataclass
class StagePlan:
    name: str
    length: int  # steps, a whole number of rollouts
    ends: list[int]  # stage-relative steps where a segment ends, ascending, the last is `length`
    refresh: set[int]  # where a `self` opponent takes the checkpoint just saved
    evals: set[int]  # where the stage's periodic evaluations run
    life_left: int = 0  # steps the stage's learner trains from this stage's start to its last stage


def rollout_size(algorithm: str, n_envs: int, hyperparameters: dict[str, Any]) -> int:
    """Steps per rollout (every env's share): checkpoints fall on rollout boundaries."""
    a = BY_NAME[algorithm]
    steps = hyperparameters.get(a.rollout, a.default(a.rollout))
    if isinstance(steps, (list, tuple)):  # train_freq as [n, "step"] or [n, "episode"]
        if len(steps) != 2 or steps[1] != "step":
            raise ConfigError('train_freq must count steps ([n, "step"]) so checkpoints fall on rollout boundaries')
        steps = steps[0]
    return int(steps) * n_envs


def _self_play(stage: dict[str, Any]) -> bool:
    return isinstance(stage["opponent"], dict) and stage["opponent"]["kind"] == "self"


def make_plan(stages: list[dict[str, Any]], rollout: int) -> list[StagePlan]:
    """Each stage's rounded length and segment ends (stage-relative steps)."""

    def up(x: int) -> int:
        return max(rollout, math.ceil(x / rollout) * rollout)

    out = []
    for s in stages:
        length = up(s["steps"])
        ends = {length}
        intervals = [s["checkpoint_every"], s["eval_every"]]
        if _self_play(s):
            intervals.append(s["opponent"]["refresh_every"])
        for every in intervals:
            if every:
                k = 1
                while k * every < length:
                    ends.add(up(k * every))
                    k += 1
        refresh: set[int] = set()
        if _self_play(s):
            every = s["opponent"]["refresh_every"]
            refresh = {up(k * every) for k in range(1, math.ceil(length / every)) if up(k * every) < length}
        evals: set[int] = set()
        if s["eval_every"]:
            evals = {up(k * s["eval_every"]) for k in range(1, math.ceil(length / s["eval_every"]) + 1)} | {length}
        out.append(
            StagePlan(
                name=s["name"],
                length=length,
                ends=sorted(e for e in ends if e <= length),
                refresh=refresh,
                evals={e for e in evals if e <= length},
            )
        )
    # The learner's lifetime (for a linear schedule): from a fresh stage to the next fresh one.
    life = 0
    for i in range(len(out) - 1, -1, -1):
        life += out[i].length
        out[i].life_left = life
        if stages[i]["learner"] == "fresh":
            life = 0
    return out
