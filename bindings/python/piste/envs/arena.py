"""`Arena`: the physics alone (no referee, no rewards): raw controls in, joint states out, for model
authors and physics checks."""

from __future__ import annotations

import os

import numpy as np

from piste import _native
from piste.arguments import rules_path
from piste.envs.ownership import thread_bound


@thread_bound
class Arena:
    """The two fencers of a sport's model in MuJoCo, stepped with raw controls.

    Joint arrays hold 10 values in the canonical order `x_slide`, `y_slide`, `shoulder_pan`,
    `shoulder_lift`, `shoulder_turn`, `upper_arm_roll`, `elbow_flex`, `forearm_roll`, `wrist_flex`,
    `wrist_roll`, each fencer in its own joint frame. Nothing here is mirrored or observed: see
    `piste.PisteEnv` for observations.

    Args:
        rules: a shipped sport's name or a rule file's path; the arena is the model it names.
    """

    def __init__(self, rules: str | os.PathLike[str] = "foil") -> None:
        self._arena = _native.Arena(rules_path(rules))

    def reset(self) -> None:
        """Back to the initial state: every joint at 0, at rest."""
        self._arena.reset()

    def step_controls(self, left: np.ndarray, right: np.ndarray) -> None:
        """One env step: each player's controls (a fencer's 10, clamped to [-2, 2]; in general one
        per motor, clamped to `action_bounds`), held for 5 physics steps of 0.01 s. Non-finite values
        or a wrong length raise `piste.ActionError`."""
        self._arena.step_controls(left, right)

    @property
    def action_bounds(self) -> tuple[list[float], list[float]]:
        """One player's control limits per motor, in action order: (lows, highs), the model's control
        ranges (a fencer's -2 and 2 each, sumo's ant's -1 and 1)."""
        return self._arena.action_bounds

    def joint_positions(self, agent: str) -> np.ndarray:
        """`agent`'s ("left" or "right") joint positions (a new float64 array): a fencer's 10; a model
        file's player every coordinate of its joints (sumo's ant: 15, its free root's 7 and 8 hinges)."""
        return self._arena.joint_positions(agent)

    def joint_velocities(self, agent: str) -> np.ndarray:
        """`agent`'s joint velocities (a new float64 array): a fencer's 10, sumo's ant's 14."""
        return self._arena.joint_velocities(agent)

    def set_joint_state(self, agent: str, positions: np.ndarray, velocities: np.ndarray) -> None:
        """Sets `agent`'s joint positions and velocities, as many as `joint_positions` and
        `joint_velocities` give; the solver's warm start is kept."""
        self._arena.set_joint_state(agent, positions, velocities)

    @property
    def xml(self) -> str:
        """The generated MJCF text of the arena (load it with `mujoco.MjModel.from_xml_string`)."""
        return self._arena.xml
