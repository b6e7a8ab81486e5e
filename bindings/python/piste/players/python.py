"""Opponents written in Python: a callable from a batch of observations (N, obs_size) to actions
(N, action_size), the sport's sizes as its engine reports them (fencing: 60 and 10).

The engine runs such a side as a learner; before each step the interface calls the callable once per
distinct callable with the observations of the envs it plays (the opponent side's observations from
the previous step or reset, in the opponent's own frame) and passes the actions in. Changes of
opponent, named or Python, take effect at each env's next reset, exactly as in the engine.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from piste import _native
from piste.arguments import BatchPolicy, Opponent, engine_name
from piste.errors import ActionError


def callable_name(policy: BatchPolicy) -> str:
    """The name a Python opponent gets in every step's info: `python:` and its own name."""
    name = getattr(policy, "name", None)
    if not isinstance(name, str):
        name = getattr(policy, "__qualname__", None) or type(policy).__qualname__
    return f"python:{name}"


class OpponentTable:
    """Who plays one side of each env: a callable (run here) or None (run inside the engine).

    Args:
        engine: the native engine.
        side: the side the opponents play, "left" or "right".
        opponent: who plays it in every env at the start.
    """

    def __init__(self, engine: _native.Engine, side: str, opponent: Opponent) -> None:
        self._engine = engine
        self._side = side
        self._index = 0 if side == "left" else 1
        n = engine.n_envs
        first = opponent if callable(opponent) and not isinstance(opponent, str) else None
        self._current: list[BatchPolicy | None] = [first] * n
        self._pending: dict[int, BatchPolicy | None] = {}
        # How many envs a Python callable plays now: a step with none skips the per-env work.
        self._n_python = n if first is not None else 0
        # Rows of envs the engine plays are ignored by it; one buffer serves every step.
        self._size = engine.action_size
        self._actions = np.zeros((n, self._size), np.float64)

    def set(self, opponent: Opponent, envs: Sequence[int]) -> None:
        """Who plays from each of `envs`' next reset on."""
        name = engine_name(opponent)
        for e in envs:
            self._engine.set_opponent(self._side, name, e)
        for e in envs:
            self._pending[e] = None if name != "learner" else opponent  # type: ignore[assignment]

    def started(self, envs: Sequence[int] | np.ndarray) -> None:
        """`envs` began a new episode: their pending changes apply now (the engine's did too)."""
        if not self._pending:
            return
        for e in envs:
            e = int(e)
            if e in self._pending:
                new = self._pending.pop(e)
                self._n_python += (new is not None) - (self._current[e] is not None)
                self._current[e] = new

    @property
    def any_python(self) -> bool:
        return self._n_python > 0

    def name(self, env: int) -> str:
        p = self._current[env]
        return self._engine.opponent_name(self._side, env) if p is None else callable_name(p)

    def actions(self, obs: np.ndarray) -> np.ndarray | None:
        """This step's actions for the Python-played envs, from `obs` (n, 2, obs_size) of the last step or
        reset; None when the engine plays every env."""
        if not self._n_python:
            return None
        mine = obs[:, self._index]
        groups: dict[int, tuple[BatchPolicy, list[int]]] = {}
        for e, p in enumerate(self._current):
            if p is not None:
                groups.setdefault(id(p), (p, []))[1].append(e)
        n = len(self._current)
        for policy, envs in groups.values():
            # The whole batch is passed as the engine's own view (no copy) when one callable plays it all.
            batch = mine if len(envs) == n else mine[envs]
            a = np.asarray(policy(batch))
            if a.shape != (len(envs), self._size):
                raise ActionError(
                    f"the Python opponent {callable_name(policy)} must return actions of shape "
                    f"({len(envs)}, {self._size}) for observations {batch.shape}; it returned {a.shape}"
                )
            if not np.issubdtype(a.dtype, np.floating) and not np.issubdtype(a.dtype, np.integer):
                raise ActionError(
                    f"the Python opponent {callable_name(policy)} returned {a.dtype} actions, not numbers"
                )
            if len(envs) == n:
                self._actions[...] = a
            else:
                self._actions[envs] = a
        return self._actions

    def label_infos(self, infos: list[dict]) -> None:
        """Writes the Python opponents' names into the step's infos (the engine calls them "learner")."""
        if not self._n_python:
            return
        for e, p in enumerate(self._current):
            if p is not None:
                infos[e]["opponent"] = callable_name(p)
