"""Type stubs of piste's native module (Rust, pyo3). Private: the public API is the `piste` package."""

from typing import Any

import numpy as np
import numpy.typing as npt

BUILT_IN_OPPONENTS: list[str]
#: Outcome names from the left fencer's view (what `simulate` counts), and from one fencer's view (`info["outcome"]`).
OUTCOMES: list[str]
SIDE_OUTCOMES: list[str]
MUJOCO_VERSION: str
VERSION: str
ACTOR_FORMAT_VERSION: int
ACTOR_SUFFIX: str

_Actions = npt.NDArray[np.float32] | npt.NDArray[np.float64]

class Engine:
    """A batch of matches stepped in Rust, writing into a ring of `ring` engine-owned buffer sets."""

    def __init__(
        self,
        rules: str,
        n_envs: int,
        threads: int,
        params: list[tuple[str, float]],
        random_init: float,
        left: str,
        right: str,
        max_episode_steps: int | None = None,
        ring: int = 3,
        auto_reset: bool = True,
        rules_seed: int | None = None,
    ) -> None: ...
    @property
    def n_envs(self) -> int: ...
    @property
    def obs_size(self) -> int:
        """Values in one player's observation: the sport model's (fencing: 60)."""
    @property
    def action_size(self) -> int:
        """Values in one player's action: the sport model's (fencing: 10)."""
    @property
    def action_bounds(self) -> tuple[list[float], list[float]]:
        """One player's control limits per motor, in action order: (lows, highs) (fencing: -2 and 2
        each; sumo: -1 and 1); the engine clamps a control to them."""
    @property
    def ring(self) -> int: ...
    @property
    def last_ended(self) -> int: ...
    @property
    def term_names(self) -> list[str]: ...
    @property
    def outcomes(self) -> list[str]:
        """The outcomes the sport's terminal states can give, from either player's view, as
        `info["outcome"]` names them, in `SIDE_OUTCOMES`' order (sumo: win, lose, draw)."""
    @property
    def agent_names(self) -> list[str]: ...
    @property
    def rules_hash(self) -> str: ...
    @property
    def time_limit(self) -> float: ...
    @property
    def model_xml(self) -> str: ...
    def reset(self, seed: int | None = None) -> int:
        """Resets every env into the next slot; returns the slot."""
    def step(self, left: _Actions | None = None, right: _Actions | None = None) -> int:
        """One step of every env into the next slot; returns the slot."""
    def views(self, slot: int) -> dict[str, np.ndarray]:
        """obs (n, 2, obs_size) f32, final_obs (n, 2, obs_size) f32, rewards (n, 2) f32, terminated (n,) u8,
        truncated (n,) u8, dones (n,) bool (terminated or truncated), terms (n, 2, n_terms) f32: views
        of the slot's buffers, no copies."""
    def infos(self, slot: int, side_name: str) -> list[dict[str, Any]]: ...
    def set_opponent(self, side_name: str, opponent: str, env: int | None = None) -> None: ...
    def opponent_name(self, side_name: str, env: int) -> str: ...
    def record_next_episode(self, env: int, path: str) -> None: ...
    def qpos(self, env: int) -> npt.NDArray[np.float64]: ...
    def state_hashes(self) -> list[int]: ...

class Arena:
    """Physics only: raw controls, joint states in the canonical order, no referee."""

    def __init__(self, rules: str) -> None: ...
    def reset(self) -> None: ...
    @property
    def action_size(self) -> int: ...
    @property
    def action_bounds(self) -> tuple[list[float], list[float]]:
        """One player's control limits per motor: (lows, highs); `step_controls` clamps to them."""
    @property
    def player(self) -> dict[str, Any]: ...
    def step_controls(self, left: npt.ArrayLike, right: npt.ArrayLike) -> None: ...
    def joint_positions(self, agent_name: str) -> npt.NDArray[np.float64]: ...
    def joint_velocities(self, agent_name: str) -> npt.NDArray[np.float64]: ...
    def set_joint_state(self, agent_name: str, positions: npt.ArrayLike, velocities: npt.ArrayLike) -> None: ...
    @property
    def xml(self) -> str: ...

def rules_check(path: str) -> tuple[str, str, int]: ...
def rules_params(rules: str, params: list[tuple[str, float]]) -> list[tuple[str, float]]: ...
def rules_run(path: str, events: str, sets: list[str], json: bool, seed: int = 0) -> tuple[str, str, int]: ...
def simulate(
    rules: str,
    seed: int,
    episodes: int,
    n_envs: int,
    threads: int,
    left: str,
    right: str,
    sets: list[str],
    record: str | None,
    json: bool,
    random_init: float,
    *,
    record_count: int | None = None,
    sample: tuple[bool, bool] = (False, False),
    rules_seed: int | None = None,
) -> tuple[str, str, int]: ...
def simulate_matches(
    *,
    rules: str,
    seed: int,
    episodes: int,
    n_envs: int,
    threads: int,
    left: str,
    right: str,
    sets: list[str],
    random_init: float,
    record: str | None = None,
    record_count: int | None = None,
    sample: tuple[bool, bool] = (False, False),
    drift: tuple[float, float, int] | None = None,
    episode_cap: int | None = None,
    rules_seed: int | None = None,
) -> dict[str, Any]: ...
def replay_verify(path: str, rules: str | None = None) -> tuple[str, str, int]: ...
def replay_header(path: str) -> str: ...
def earlier_rules(path: str, rules_hash: str) -> str | None: ...
def replay_playback(path: str, rules: str | None = None, max_frames: int | None = None) -> dict[str, Any]: ...
def actor_act(path: str, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]: ...
def actor_info(path: str) -> dict[str, Any]: ...
def actor_sizes(path: str) -> tuple[int, int]:
    """An actor or options file's (observation size, action size), with every check the engine makes."""

def actor_sample(
    path: str, obs: npt.NDArray[np.float32], seed: int
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def check_opponent(name: str) -> None: ...
def serve(
    *,
    rules: str,
    name: str,
    n_envs: int = 1,
    threads: int = 1,
    seed: int = 0,
    left: str = "learner",
    right: str = "stationary",
    sets: list[str] = ...,
    random_init: float = 0.0,
    max_episode_steps: int | None = None,
    attach_timeout: float = 60.0,
    on_learner_death: str = "wait",
    record: str | None = None,
    record_count: int = 1,
    rules_seed: int | None = None,
) -> int: ...
def options_actor_run(
    path: str, obs: npt.NDArray[np.float32], episode_starts: npt.NDArray[np.bool_], seed: int = 0
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]: ...

class ShmClient:
    """A learner attached to a `piste serve` engine through shared memory (piste.envs.shm)."""

    def __init__(self, name: str, side: str, timeout: float = 10.0, ring: int = 3) -> None: ...
    @property
    def n_envs(self) -> int: ...
    @property
    def obs_size(self) -> int:
        """Values in one observation: the served sport's, from the engine's meta."""
    @property
    def action_size(self) -> int:
        """Values in one action: the served sport's, from the engine's meta."""
    @property
    def action_bounds(self) -> tuple[list[float], list[float]]:
        """One action's control limits per motor, (lows, highs): the served sport's, from the meta."""
    @property
    def meta_json(self) -> str: ...
    @property
    def last_engine_ns(self) -> int: ...
    @property
    def step_count(self) -> int: ...
    def reset(self, seed: int | None = None, timeout: float | None = None) -> None: ...
    def step_send(self, actions: npt.ArrayLike) -> int: ...
    def step_recv(self, request: int, timeout: float | None = None) -> None: ...
    def views(self) -> dict[str, npt.NDArray[Any]]: ...
    def infos(self) -> list[dict[str, Any]]: ...
    def state_hashes(self, timeout: float | None = None) -> list[int]: ...
    def set_opponent(self, opponent: str, env: int | None = None, timeout: float | None = None) -> None: ...
    def close(self) -> None:
        """Leaves the engine and releases every shared-memory resource of this learner at once;
        views still alive keep the results they showed, in private memory."""

class ShmPages:
    """The base object of `ShmClient.views()` arrays: the learner's own mapping of the reply segment."""

MAX_ENVS: int
MAX_THREADS: int
MAX_EPISODES: int

def check_batch(n_envs: int, threads: int) -> int: ...
def available_bytes() -> int | None: ...
def toml_key_lines(text: str) -> list[tuple[list[str | int], int]]: ...
