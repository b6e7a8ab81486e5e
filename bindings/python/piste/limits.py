"""Bounds on every count a user gives piste: each has a ceiling far above real use (said in the error),
and every value that would fail only after the training (a seed above 2**64 - 1, zero episodes, a
start noise that overflows) is refused by the one-pass check before anything runs.

The engine's own ceilings (envs per batch, threads, the memory a batch needs) live in the Rust
`piste_sim` (`MAX_ENVS`, `MAX_THREADS`, `check_batch`, in `sim/src/limits.rs`) and are read from
there, so the Python check and `Batch::new` agree.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from piste import _native
from piste.errors import ConfigError
from piste.training.algorithms import BY_NAME

MAX_ENVS: int = _native.MAX_ENVS
MAX_THREADS: int = _native.MAX_THREADS
MAX_EPISODES: int = _native.MAX_EPISODES
#: Steps of one stage: a trillion (years of simulated play at today's speeds).
MAX_STEPS = 10**12
#: Checkpoints, evaluations and refreshes of one stage (each writes files).
MAX_SEGMENTS = 100_000
#: Grid cells of one scenario.
MAX_CELLS = 1_000
#: The engine's step limit is a 32-bit count.
MAX_EPISODE_STEPS = 10**9
#: Start noise U(-r, r) on joint states: beyond a few radians it is no longer a start position.
MAX_RANDOM_INIT = 100.0
#: Replays recorded (and clips rendered) per stage: each is a match played and a file kept.
MAX_REPLAYS = 1_000
#: The longest wait piste accepts, in seconds (about 11.6 days): the engine counts waits in a
#: `Duration`, which a float of seconds past about 1.8e19 overflows.
MAX_TIMEOUT_S = 1e6
#: Bytes of one env-step in SB3's buffers (float32 observations of 60, actions of 10, six scalars; a
#: replay buffer holds the next observation too).
ROLLOUT_BYTES = (60 + 10 + 6) * 4
REPLAY_BYTES = (2 * 60 + 10 + 4) * 4
SEED_LIMIT = 2**64
#: Weights of the network one checkpoint describes (a DAC policy: 2 + 2K bodies and their heads), checked
#: before any torch module is built: 200 MB of float32, hundreds of times the DAC authors' (64, 64) bodies.
MAX_PARAMETERS = 50_000_000


def check_batch(n_envs: int, threads: int) -> int:
    """The threads a batch of `n_envs` will run on (clamped to `n_envs`), or ConfigError naming the
    bound or the memory figure that refuses it (the engine's check, made before anything else)."""
    if n_envs > MAX_ENVS:
        raise ConfigError(f"n_envs = {n_envs} is above the limit of {MAX_ENVS} envs per batch")
    if threads > MAX_THREADS:
        raise ConfigError(f"threads = {threads} is above the limit of {MAX_THREADS} threads")
    try:
        return int(_native.check_batch(n_envs, threads))
    except ValueError as e:  # the engine's ConfigError
        raise ConfigError(str(e)) from None


def _mb(b: float) -> str:
    return f"{b / 2**30:.1f} GB" if b >= 2**30 else f"{b / 2**20:.0f} MB"


def memory_problem(need: int, what: str) -> str | None:
    """`what needs about X; Y is available` when `need` bytes exceed the memory the engine's check sees
    available (the system's, or the process's address-space limit), else None."""
    have = _native.available_bytes()
    if have is not None and need > have:
        return f"{what} needs about {_mb(need)}; {_mb(have)} is available"
    return None


def check_scenario(data: dict[str, Any], add: Callable[[tuple, str], None], cells: int = 1) -> None:
    """Every count of a resolved scenario (after --steps-scale) against its bound; `add(key path,
    message)` records each problem."""

    def at_most(path: tuple, value: Any, bound: int | float, what: str) -> None:
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value > bound:
            add(path, f"{value} is above the limit of {bound} {what}")

    if cells > MAX_CELLS:
        add(("grid",), f"the grid has {cells} cells; the limit is {MAX_CELLS}")
    seed = data["scenario"].get("seed")
    if isinstance(seed, int) and seed >= SEED_LIMIT:
        add(("scenario", "seed"), f"a seed is a whole number in [0, 2**64), not {seed}")
    env = data["env"]
    at_most(("env", "n_envs"), env.get("n_envs"), MAX_ENVS, "envs per batch")
    at_most(("env", "threads"), env.get("threads"), MAX_THREADS, "threads")
    at_most(("env", "max_episode_steps"), env.get("max_episode_steps"), MAX_EPISODE_STEPS, "steps")
    at_most(("env", "random_init"), env.get("random_init"), MAX_RANDOM_INIT, "(start noise on joint states)")
    if env.get("random_init", 0) < 0:
        add(("env", "random_init"), f"expected a number >= 0, not {env['random_init']}")
    n_envs = env.get("n_envs", 1)
    for k in ("replays_per_stage", "clips_per_stage"):
        at_most(("report", k), data["report"].get(k), MAX_REPLAYS, k.replace("_", " "))
    m = data["metrics"]
    for k in ("every", "window"):
        if m.get(k) == 0:
            add(("metrics", k), "expected a number >= 1")
        at_most(("metrics", k), m.get(k), MAX_STEPS, "steps")
    for i, s in enumerate(data["stage"]):
        sp = ("stage", i)
        steps = s.get("steps", 0)
        at_most(sp + ("steps",), steps, MAX_STEPS, "steps per stage")
        intervals = [("checkpoint_every", s.get("checkpoint_every")), ("eval_every", s.get("eval_every"))]
        opp = s.get("opponent")
        if isinstance(opp, dict) and opp.get("kind") == "self":
            intervals.append(("refresh_every", opp.get("refresh_every")))
        for k, every in intervals:
            at_most(sp + (("opponent", k) if k == "refresh_every" else (k,)), every, MAX_STEPS, "steps")
            if isinstance(every, int) and every > 0 and isinstance(steps, int) and steps // every > MAX_SEGMENTS:
                path = sp + (("opponent", k) if k == "refresh_every" else (k,))
                add(
                    path,
                    f"every {every} steps of {steps} is {steps // every} times; the limit is {MAX_SEGMENTS} per stage",
                )
        if s.get("eval_every") and s.get("eval_against"):
            if s.get("eval_episodes") == 0:
                add(sp + ("eval_episodes",), "expected a number >= 1 (this stage evaluates every eval_every steps)")
        at_most(sp + ("eval_episodes",), s.get("eval_episodes"), MAX_EPISODES, "episodes")
    for i, ev in enumerate(data["evaluation"]):
        if ev.get("episodes") == 0:
            add(("evaluation", i, "episodes"), "expected a number of episodes >= 1")
        at_most(("evaluation", i, "episodes"), ev.get("episodes"), MAX_EPISODES, "episodes")
        if isinstance(ev.get("seed"), int) and ev["seed"] >= SEED_LIMIT:
            add(("evaluation", i, "seed"), f"a seed is a whole number in [0, 2**64), not {ev['seed']}")
    for i, cx in enumerate(data.get("cross_evaluation", [])):
        if cx.get("episodes") == 0:
            add(("cross_evaluation", i, "episodes"), "expected a number of episodes >= 1")
        at_most(("cross_evaluation", i, "episodes"), cx.get("episodes"), MAX_EPISODES, "episodes")
    _check_buffers(data, n_envs, add)


def _check_buffers(data: dict[str, Any], n_envs: Any, add: Callable[[tuple, str], None]) -> None:
    """The learner's rollout or replay buffer against the memory the engine would allow a batch."""
    if not isinstance(n_envs, int) or n_envs > MAX_ENVS:
        return
    hp = data["learner"].get("hyperparameters", {})
    algorithm = BY_NAME.get(data["learner"].get("algorithm", "PPO"))
    if algorithm is None:
        return  # an unknown algorithm, reported by the scenario check
    key, per = ("n_steps", ROLLOUT_BYTES) if algorithm.buffer == "rollout" else ("buffer_size", REPLAY_BYTES)
    v = hp.get(key, algorithm.default(key))
    if isinstance(v, bool) or not isinstance(v, int):
        return
    if v < 1:
        add(("learner", "hyperparameters", key), f"expected a number >= 1, not {v}")
        return
    # SB3 sizes a replay buffer by buffer_size // n_envs rows of n_envs; a rollout buffer n_steps rows.
    rows = v if key == "n_steps" else max(1, v // n_envs)
    need = rows * n_envs * per
    have = _native.available_bytes()
    if have is not None and need > have:
        add(
            ("learner", "hyperparameters", key),
            f"{key} = {v} with n_envs = {n_envs} needs about {_mb(need)} "
            f"for the learner's buffer; {_mb(have)} is available",
        )
