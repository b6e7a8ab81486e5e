"""`PisteEnv`: one fencer against an opponent, as a single-agent Gymnasium environment
(`gymnasium.make("piste/Match-v0", ...)`)."""

from __future__ import annotations

import inspect
import os
from typing import Any

import gymnasium as gym
import numpy as np

from piste import _native
from piste.arguments import (
    Opponent,
    Params,
    action_space,
    check_seed,
    check_side,
    engine_name,
    observation_space,
    optional_steps,
    params_list,
    random_init_value,
    rules_path,
)
from piste.envs.ownership import thread_bound
from piste.envs.render import RENDER_FPS, RENDER_MODES, EngineRenderer, check_mode
from piste.errors import ActionError, ConfigError, did_you_mean
from piste.players.python import OpponentTable


def check_action(action: Any, size: int, who: str = "action") -> np.ndarray:
    """One player's `size` controls (the engine's `action_size`; fencing: 10) as a float array; a
    wrong shape or dtype is an ActionError (NaN and infinity are refused by the engine)."""
    a = np.asarray(action)
    if a.dtype not in (np.float32, np.float64):
        if np.issubdtype(a.dtype, np.integer) or a.dtype == np.bool_:
            raise ActionError(f"{who} must be a float32 or float64 array of shape ({size},); got {a.dtype}")
        raise ActionError(f"{who} must be a float32 or float64 array of shape ({size},); got {a.dtype} {a.shape}")
    if a.shape != (size,):
        raise ActionError(f"{who} must have shape ({size},); got {a.shape}")
    return a.reshape(1, size)


@thread_bound
class PisteEnv(gym.Env[np.ndarray, np.ndarray]):
    """One fencer (the learner) against an opponent, under a sport's rule file.

    The engine is piste's Rust engine, in this process: a lockstep match of two one-armed fencers in
    MuJoCo and a referee compiled from the rule file. Épée, sabre and bouts to five touches are other
    rule files through the same class (`rules="epee"`, `"sabre"`, `"foil_bout"`, or a path).

    ## Observation Space

    `Box(-inf, inf, (60,), float32)`, the learner's view in its own frame (the right fencer's view is
    mirrored, so one policy plays either side): own joint positions (0-9) and velocities (10-19), the
    time fraction of the rules' `time_limit` (20), own torso to own tip (21-23), own tip to the
    opponent's three target points (24-32), the opponent's tip to own target points (33-41), and the
    rates of change of 24-41 (42-59). The full table is in docs/observation.md.

    ## Action Space

    For fencing `Box(-2, 2, (10,), float32)`: one motor control per joint, in the canonical order
    `x_slide`, `y_slide`, `shoulder_pan`, `shoulder_lift`, `shoulder_turn`, `upper_arm_roll`,
    `elbow_flex`, `forearm_roll`, `wrist_flex`, `wrist_roll`; each held for 5 physics steps of 0.01 s
    (one env step is 0.05 s). Values outside [-2, 2] are clamped. Another sport's space is one control
    per motor of its model, bounded by each motor's control range (sumo: `Box(-1, 1, (8,), float32)`).
    A wrong shape or dtype (float32 and float64 are accepted), NaN or infinity raise
    `piste.ActionError`.

    ## Rewards

    The rule file's: for foil, the match reward on the episode's last step, once the outcome is
    final (win +10, loss -10, draw 0, a foul -5 for the fencer out and +5 for its opponent, timeout
    -5 each), plus on every step the shaped terms
    `agent_near` (closeness of one's tip to the opponent's targets), `opponent_near` (a penalty for
    the opponent's tip near one's own) and `energy` (0.02 times the sum of squared actions). Each
    weighted term of the step is in `info` as `reward_<term>`; the reward is their sum plus the match
    reward.

    ## Episode End

    Terminated when the rules end the episode: for foil, `extra_steps` (30) steps after the first
    decisive event (a touch, a foul by going out, or the time limit of 600 steps), so a counter-touch
    in that window makes a double. Also terminated on a physics divergence (`info["cause"] ==
    "physics_divergence"`). Truncated when `max_episode_steps` is given and reached first, or at the
    engine's hard cap of 100 times the rules' `time_limit` (`info["cause"] == "step_cap"`), which no
    shipped sport reaches.

    `info` at every step: the verdict (`state`, `winner`, `cause`, `decided_step`, `end_step`,
    `score`), `opponent` (who played the other side this step) and `reward_<term>` for each shaped
    term; at the episode's last step also `episode` = {"r": return, "l": length}.

    ## Arguments

    Args:
        rules: a shipped sport's name (`foil`, `epee`, `sabre`, `foil_bout`) or a rule file's path.
        opponent: who plays the other side: a built-in opponent (`stationary`, `random`, `lunge`,
            `retreat`), a checkpoint's path, or a Python callable from observations (N, 60) float32 to
            actions (N, 10), called here with N = 1 and the opponent's own observation of the
            previous step. `set_opponent` changes it from the next reset on.
        params: overrides of the rule file's parameters, e.g. `{"time_limit": 300}`.
        random_init: start noise: every joint position and velocity starts at U(-r, r) (0 <= r <= 100).
        side: the side the learner plays, "left" or "right".
        max_episode_steps: a step limit from outside the rules; reaching it truncates the episode.
        render_mode: None, "rgb_array" (frames for `RecordVideo`) or "human" (MuJoCo's viewer; without
            a display, `render()` warns once and returns None).
        width, height: the size of rgb_array frames.
        camera: "side", "top" or "follow" (see `piste.envs.render.MatchRenderer`).
        rules_seed: the seed of the rule file's own draws (`random()` in its guards, rewards and
            timers), apart from the match seed, which keeps the start noise and the players' randomness:
            episode i of env k draws from (rules_seed, k, i). None: the rule file draws from the match seed.

    `reset(seed=s)` starts episode 0 of seed `s`; `reset()` starts the next episode of the same seed
    (the first `reset()` without any seed draws one from entropy, as Gymnasium does). Episode `i` of
    seed `s` is the same on every machine and with any batch or thread count: the start noise and an
    in-engine opponent's randomness come from (s, 0, i).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS}

    def __init__(
        self,
        rules: str | os.PathLike[str] = "foil",
        opponent: Opponent = "stationary",
        params: Params = None,
        random_init: float = 0.0,
        side: str = "left",
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        camera: str = "side",
        rules_seed: int | None = None,
    ) -> None:
        self._side = check_side(side)
        self.side = side
        self.opponent_side = "right" if side == "left" else "left"
        check_mode(render_mode)
        opp_name = engine_name(opponent)
        names = {side: "learner", self.opponent_side: opp_name}
        self.rules = rules_path(rules)
        self._engine = _native.Engine(
            self.rules,
            1,
            1,
            params_list(params),
            random_init_value(random_init),
            names["left"],
            names["right"],
            optional_steps(max_episode_steps),
            auto_reset=False,
            rules_seed=check_seed(rules_seed, "rules_seed"),
        )
        self._views = [self._engine.views(k) for k in range(self._engine.ring)]
        self._opponents = OpponentTable(self._engine, self.opponent_side, opponent)
        self._slot: int | None = None
        self._done = False
        self._seeded = False
        self.action_space = action_space(self._engine.action_bounds)
        self.observation_space = observation_space(self._engine.obs_size)
        self.render_mode = render_mode
        self._view = EngineRenderer(render_mode, width, height, camera)

    @property
    def engine(self) -> _native.Engine:
        """The native engine (one env)."""
        return self._engine

    @property
    def term_names(self) -> list[str]:
        """The rule file's shaped reward terms, in `info` as `reward_<term>`."""
        return self._engine.term_names

    def set_opponent(self, opponent: Opponent) -> None:
        """Who plays the other side from the next reset on (never in mid-episode)."""
        self._opponents.set(opponent, [0])

    @property
    def opponent(self) -> str:
        """The name of who plays the other side in the current episode."""
        return self._opponents.name(0)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        self._check_open()
        seed = check_seed(seed)
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            # Gymnasium's convention: no seed at the first reset means one from entropy.
            seed = int(self.np_random.integers(0, 2**63))
        if seed is not None:
            self._seeded = True
        self._slot = self._engine.reset(seed)
        self._opponents.started([0])
        self._done = False
        v = self._views[self._slot]
        return v["obs"][0, self._side].copy(), {"opponent": self._opponents.name(0)}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self._check_open()
        if self._slot is None:
            raise ConfigError("call reset() before step()")
        if self._done:
            raise ConfigError("the episode has ended: call reset() before the next step()")
        mine = check_action(action, self._engine.action_size)
        theirs = self._opponents.actions(self._views[self._slot]["obs"])
        acts = {self.side: mine, self.opponent_side: theirs}
        self._slot = self._engine.step(acts["left"], acts["right"])
        v = self._views[self._slot]
        terminated = bool(v["terminated"][0])
        truncated = bool(v["truncated"][0])
        info = self._engine.infos(self._slot, self.side)[0]
        self._opponents.label_infos([info])
        self._done = terminated or truncated
        obs = v["obs"][0, self._side].copy()
        return obs, float(v["rewards"][0, self._side]), terminated, truncated, info

    def state_hash(self) -> int:
        """A 64-bit digest of the match's whole dynamic state (equal bits give equal hashes)."""
        return self._engine.state_hashes()[0]

    def record_next_episode(self, path: str | os.PathLike[str]) -> None:
        """Records the next episode (from the next reset) into a replay file, written when it ends;
        `piste replay verify PATH` re-simulates it."""
        self._engine.record_next_episode(0, os.fspath(path))

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn('render() was called without a render_mode; pass render_mode="rgb_array" or "human"')
            return None
        return self._view.frame(self._engine)

    def close(self) -> None:
        self._closed = True
        self._view.close()

    def _check_open(self) -> None:
        if self.__dict__.get("_closed"):
            raise ConfigError("this PisteEnv is closed: make a new one")


def from_gym(**kwargs: Any) -> PisteEnv:
    """`gym.make("piste/Match-v0", ...)`'s entry point: a PisteEnv, and a misspelt keyword refused with
    the argument it was meant to be (Python's TypeError names the typo, not the fix)."""
    known = [name for name in inspect.signature(PisteEnv.__init__).parameters if name != "self"]
    for name in kwargs:
        if name not in known:
            raise ConfigError(
                f"PisteEnv has no argument `{name}`{did_you_mean(name, known)} (its arguments: {', '.join(known)})"
            )
    return PisteEnv(**kwargs)


from_gym.metadata = PisteEnv.metadata  # type: ignore[attr-defined]  # gym.make reads the render modes here
