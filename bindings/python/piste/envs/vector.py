"""`make_vec_env`: a stable-baselines3 `VecEnv` over the Rust engine's batch, handing out the engine's
own buffers (no copy per step).

How long a returned array stays valid: the engine writes each step (and each reset) into the next
slot of a fixed ring of `ring` buffer sets (default 3). The observations, rewards and dones returned
by step `t` are rewritten by step `t + ring`, and stay unchanged until then. SB3 keeps the previous
step's observations and dones (`_last_obs`, `_last_episode_starts`) and reads them after the next
step returns, which any ring of 2 or more keeps intact. Copy an array (`np.copy`) to keep it longer.
`terminal_observation` in an info is always a copy, owned by the caller.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from piste import _native
from piste.arguments import (
    Opponent,
    Params,
    check_seed,
    check_side,
    engine_name,
    optional_steps,
    params_list,
    positive_int,
    random_init_value,
    rules_path,
)
from piste.envs.batch import BatchVecEnv
from piste.envs.ownership import thread_bound
from piste.errors import ActionError, ConfigError
from piste.players.python import OpponentTable


@thread_bound
class PisteVecEnv(BatchVecEnv):
    """`n_envs` matches stepped together by the Rust engine, one fencer of each played by the learner.

    Observations `(n_envs, obs_size)` float32 (the sport's `engine.obs_size`; fencing: 60), rewards `(n_envs,)` float32 and dones `(n_envs,)` bool are
    views of engine-owned buffers (see the module docs for how long they stay valid); finished envs
    reset automatically within the step, with `terminal_observation` (a copy of the episode's last
    observation) and `TimeLimit.truncated` in their info, and `episode` = {"r", "l"} so SB3 logs
    `ep_rew_mean`. Env `k`'s episode `i` under seed `s` is seeded by (s, k, i): results do not depend
    on `threads`. Spaces, rewards and episode ends are those of `piste.PisteEnv`.

    Build it with `piste.make_vec_env`.
    """

    def __init__(
        self,
        n_envs: int,
        threads: int,
        rules: str | os.PathLike[str] = "foil",
        side: str = "left",
        opponent: Opponent = "stationary",
        seed: int | None = None,
        params: Params = None,
        random_init: float = 0.0,
        max_episode_steps: int | None = None,
        ring: int = 3,
        rules_seed: int | None = None,
    ) -> None:
        n_envs = positive_int("n_envs", n_envs)
        threads = positive_int("threads", threads)
        seed = check_seed(seed)  # refused now, not at the first reset()
        check_side(side)
        self.opponent_side = "right" if side == "left" else "left"
        names = {side: "learner", self.opponent_side: engine_name(opponent)}
        self.rules = rules_path(rules)
        self._engine = _native.Engine(
            self.rules,
            n_envs,
            threads,
            params_list(params),
            random_init_value(random_init),
            names["left"],
            names["right"],
            optional_steps(max_episode_steps),
            positive_int("ring", ring),
            rules_seed=check_seed(rules_seed, "rules_seed"),
        )
        super().__init__(n_envs, side, self._engine.obs_size, self._engine.action_bounds)
        self._opponents = OpponentTable(self._engine, self.opponent_side, opponent)
        s = self._side
        # Every array handed out is made here, once per slot; a step only picks the slot's arrays.
        self._views = [self._engine.views(k) for k in range(self._engine.ring)]
        self._obs = [v["obs"][:, s] for v in self._views]
        self._rewards = [v["rewards"][:, s] for v in self._views]
        # (the engine writes dones with the step: no numpy call per step makes them)
        self._dones = [v["dones"] for v in self._views]
        self._ends = [(v["final_obs"][:, s], v["truncated"], v["terminated"]) for v in self._views]
        self._both_obs = [v["obs"] for v in self._views]
        self._slot: int | None = None
        self._actions: np.ndarray | None = None
        self._next_seed = seed

    # ---- the engine ------------------------------------------------------------------------------

    @property
    def engine(self) -> _native.Engine:
        return self._engine

    @property
    def ring(self) -> int:
        """Slots in the buffer ring: an array returned by step t is rewritten by step t + ring."""
        return self._engine.ring

    @property
    def term_names(self) -> list[str]:
        return self._engine.term_names

    def state_hashes(self) -> list[int]:
        """Each env's state hash (a 64-bit digest of its whole dynamic state)."""
        return self._engine.state_hashes()

    def set_opponent(self, opponent: Opponent, env: int | Iterable[int] | None = None) -> None:
        """Who plays the other side, from each env's next reset on (never in mid-episode)."""
        envs = list(self._get_indices(env))
        for e in envs:
            if not 0 <= e < self.num_envs:
                raise ConfigError(f"env {e} out of range (n_envs = {self.num_envs})")
        self._opponents.set(opponent, envs)

    def opponent_of(self, env: int) -> str:
        return self._opponents.name(env)

    def opponents(self) -> list[str]:
        """The name of who plays the other side in each env now."""
        return [self._opponents.name(e) for e in range(self.num_envs)]

    def record_next_episode(self, env: int, path: str | os.PathLike[str]) -> None:
        """Records env `env`'s next episode into a replay file, written when that episode ends."""
        self._engine.record_next_episode(env, os.fspath(path))

    # ---- VecEnv ----------------------------------------------------------------------------------

    def reset(self) -> np.ndarray:
        """Every env starts episode 0 of the seed given to `seed()` or `make_vec_env` (once); without
        one, its next episode (the first time ever, of a seed drawn from entropy)."""
        self._check_open()
        seed = self._next_seed
        if seed is None and self._slot is None:
            seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0])
        self._next_seed = None
        self._slot = self._engine.reset(seed)
        self._opponents.started(range(self.num_envs))
        self.reset_infos = [{"opponent": self._opponents.name(e)} for e in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return self._obs[self._slot]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step(self, actions: np.ndarray) -> VecEnvStepReturn:
        """`step_async(actions)` then `step_wait()`, in one call (one thread check, not two)."""
        self._actions = actions
        return self._step()

    def step_wait(self) -> VecEnvStepReturn:
        return self._step()

    def _step(self) -> VecEnvStepReturn:
        self._check_open()
        if self._slot is None:
            raise ConfigError("call reset() before step()")
        if self._actions is None:
            raise ConfigError("step_wait() needs a step_async(actions) first")
        mine = self._actions
        if not isinstance(mine, np.ndarray):
            raise ActionError(
                f"actions must be a numpy array of shape ({self.num_envs}, {self._engine.action_size}), "
                f"not {type(mine).__name__}"
            )
        self._actions = None
        opponents, engine = self._opponents, self._engine
        theirs = opponents.actions(self._both_obs[self._slot])
        k = engine.step(mine, theirs) if self._side == 0 else engine.step(theirs, mine)
        self._slot = k
        dones = self._dones[k]
        infos = engine.infos(k, self.side)
        opponents.label_infos(infos)
        if engine.last_ended:
            ended = np.flatnonzero(dones)
            self._mark_ended(infos, ended, *self._ends[k])
            opponents.started(ended)
        return self._obs[k], self._rewards[k], dones, infos

    def close(self) -> None:
        self._closed = True


def make_vec_env(
    n_envs: int,
    threads: int = 1,
    rules: str | os.PathLike[str] = "foil",
    side: str = "left",
    opponent: Opponent = "stationary",
    seed: int | None = None,
    params: Params = None,
    random_init: float = 0.0,
    max_episode_steps: int | None = None,
    ring: int = 3,
    rules_seed: int | None = None,
) -> PisteVecEnv:
    """A stable-baselines3 VecEnv of `n_envs` matches stepped by the Rust engine on `threads` threads.

    Args:
        n_envs: matches in the batch.
        threads: engine threads (the GIL is released while they run); results do not depend on it.
        rules: a shipped sport's name or a rule file's path.
        side: the learner's side in every env, "left" or "right".
        opponent: who plays the other side: a built-in opponent's name, a checkpoint's path, or a
            Python callable from observations (n, obs_size) float32 to actions (n, action_size) (fencing:
            60 and 10), called once per step
            with the opponent side's observations of the previous step (an engine-owned view, valid as
            the returned observations are).
        seed: the seed of the first `reset()` (SB3's `seed()` sets the next one).
        params: overrides of the rule file's parameters, e.g. `{"time_limit": 300}`.
        random_init: start noise U(-r, r) on every joint position and velocity (0 <= r <= 100; N(0, r) on
            velocities where the rule file says `start velocity noise normal`, as sumo's does).
        max_episode_steps: a step limit from outside the rules; reaching it truncates.
        ring: buffer sets in the ring (at least 2): an array returned by step t is rewritten by step
            t + ring.
        rules_seed: the seed of the rule file's own draws (`random()` in its guards, rewards and
            timers), apart from the match seed, which keeps the start noise and the players' randomness:
            episode i of env k draws from (rules_seed, k, i). None: the rule file draws from the match seed.
    """
    return PisteVecEnv(
        n_envs, threads, rules, side, opponent, seed, params, random_init, max_episode_steps, ring, rules_seed
    )
