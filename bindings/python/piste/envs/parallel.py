"""`parallel_env`: both fencers as learners, as a PettingZoo ParallelEnv (two learners, or one policy
playing both sides: each fencer's observation is in its own frame)."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from piste import _native
from piste.arguments import (
    SIDES,
    Params,
    action_space,
    check_seed,
    observation_space,
    optional_steps,
    params_list,
    random_init_value,
    rules_path,
)
from piste.envs.ownership import thread_bound
from piste.envs.render import RENDER_FPS, RENDER_MODES, EngineRenderer, check_mode
from piste.envs.single import check_action
from piste.errors import ActionError, ConfigError


@thread_bound
class PisteParallelEnv(ParallelEnv[str, np.ndarray, np.ndarray]):
    """Two learners, `left` and `right`, stepping together (lockstep: every step takes both actions).

    ## Observation Space

    Per agent `Box(-inf, inf, (60,), float32)`, each in the fencer's own frame (the right fencer's
    mirrored): see `piste.PisteEnv` and docs/observation.md.

    ## Action Space

    Per agent `Box(-2, 2, (10,), float32)` for fencing, the 10 motor controls in the canonical joint
    order; another sport's is one control per motor within its control range (sumo: `Box(-1, 1, (8,),
    float32)`).

    ## Rewards

    Each agent gets its own reward from the rule file (match reward plus weighted shaped terms);
    `infos[agent]` holds every term as `reward_<term>`.

    ## Episode End

    Both agents terminate together when the rules end the episode (for foil, 30 steps after the
    first touch, foul or the 600-step time limit); both are truncated if `max_episode_steps` is reached
    first. `agents` is then empty until `reset`.

    ## Arguments

    Args:
        rules: a shipped sport's name or a rule file's path.
        params: overrides of the rule file's parameters.
        random_init: start noise U(-r, r) on every joint position and velocity (0 <= r <= 100; N(0, r) on
            velocities where the rule file says `start velocity noise normal`, as sumo's does).
        max_episode_steps: a step limit from outside the rules (truncation).
        render_mode: None, "rgb_array" or "human".
        width, height: the size of rgb_array frames.
        camera: "side", "top" or "follow" (see `piste.envs.render.MatchRenderer`).
        rules_seed: the seed of the rule file's own draws (`random()` in its guards, rewards and
            timers), apart from the match seed, which keeps the start noise and the players' randomness:
            episode i of env k draws from (rules_seed, k, i). None: the rule file draws from the match seed.
    """

    metadata = {
        "name": "piste_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": RENDER_FPS,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        rules: str | os.PathLike[str] = "foil",
        params: Params = None,
        random_init: float = 0.0,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        camera: str = "side",
        rules_seed: int | None = None,
    ) -> None:
        check_mode(render_mode)
        self.rules = rules_path(rules)
        self._engine = _native.Engine(
            self.rules,
            1,
            1,
            params_list(params),
            random_init_value(random_init),
            "learner",
            "learner",
            optional_steps(max_episode_steps),
            auto_reset=False,
            rules_seed=check_seed(rules_seed, "rules_seed"),
        )
        self._views = [self._engine.views(k) for k in range(self._engine.ring)]
        self.possible_agents = list(SIDES)
        self.agents: list[str] = []
        self._obs_spaces = {a: observation_space(self._engine.obs_size) for a in SIDES}
        self._act_spaces = {a: action_space(self._engine.action_bounds) for a in SIDES}
        self.observation_spaces = self._obs_spaces
        self.action_spaces = self._act_spaces
        self.render_mode = render_mode
        self._view = EngineRenderer(render_mode, width, height, camera)
        self._seeded = False
        self._rng = np.random.default_rng()

    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self._act_spaces[agent]

    @property
    def engine(self) -> _native.Engine:
        return self._engine

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """`seed` starts episode 0 of that seed; no seed, the next episode (the first time, a seed
        from entropy)."""
        if seed is None and not self._seeded:
            seed = int(self._rng.integers(0, 2**63))
        seed = check_seed(seed)
        if seed is not None:
            self._seeded = True
        k = self._engine.reset(seed)
        self.agents = list(SIDES)
        obs = self._views[k]["obs"][0]
        return {a: obs[i].copy() for i, a in enumerate(SIDES)}, {a: {} for a in SIDES}

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise ConfigError("the episode has ended (no agents are live): call reset()")
        unknown = set(actions) - set(SIDES)
        if unknown:
            raise ConfigError(f'the agents are "left" and "right"; got actions for {sorted(unknown)}')
        missing = [a for a in SIDES if a not in actions]
        if missing:
            raise ActionError(f"every step takes both players' actions (lockstep); missing {missing}")
        left, right = (check_action(actions[a], self._engine.action_size, f"{a}'s action") for a in SIDES)
        k = self._engine.step(left, right)
        v = self._views[k]
        term, trunc = bool(v["terminated"][0]), bool(v["truncated"][0])
        obs = {a: v["obs"][0, i].copy() for i, a in enumerate(SIDES)}
        rewards = {a: float(v["rewards"][0, i]) for i, a in enumerate(SIDES)}
        infos = {a: self._engine.infos(k, a)[0] for a in SIDES}
        if term or trunc:
            self.agents = []
        return obs, rewards, {a: term for a in SIDES}, {a: trunc for a in SIDES}, infos

    def state_hash(self) -> int:
        """A 64-bit digest of the match's whole dynamic state."""
        return self._engine.state_hashes()[0]

    def record_next_episode(self, path: str | os.PathLike[str]) -> None:
        """Records the next episode into a replay file, written when it ends."""
        self._engine.record_next_episode(0, os.fspath(path))

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        return self._view.frame(self._engine)

    def close(self) -> None:
        self._view.close()


def parallel_env(
    rules: str | os.PathLike[str] = "foil",
    params: Params = None,
    random_init: float = 0.0,
    max_episode_steps: int | None = None,
    render_mode: str | None = None,
    **render_args: Any,
) -> PisteParallelEnv:
    """A PettingZoo ParallelEnv with agents `left` and `right`, both learners; see `PisteParallelEnv`."""
    return PisteParallelEnv(rules, params, random_init, max_episode_steps, render_mode, **render_args)
