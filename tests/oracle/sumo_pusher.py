"""A scripted sumo player, the pusher: it walks toward the opponent's torso and keeps walking, so it pushes.
Written on MuJoCo's state in plain Python, as the reference for an engine-side pusher.

The gait is a trot with a heading: the diagonal pairs of legs (front_left with back_right, front_right with
back_left) swing in antiphase. Each hip follows `HIP_SWING * w * sin(phase)`, where `w` (in -1..1) is how much
that hip's swing moves the torso along the heading: a hip about the vertical moves its foot across its leg,
along `z x d` for the leg's diagonal `d`, so `w` is the heading's component along `z x d`, scaled so a leg
square to the heading swings fully. Each ankle follows `ANKLE_MID + ANKLE_SWING * cos(phase + LAG)`, bent
downward, so a foot presses while it sweeps back and lifts while it comes forward. The heading is the
direction to the opponent's torso in the ant's own frame, read again every step, so the walk steers. The
joint targets are reached by a PD law, clipped to the controls' range.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from oracle.sumo import CTRL_RANGE, FRAME_SKIP, LEGS, has_fallen, is_out, start_of_bout
from piste.model_file import PLAYERS, players

HIP_SWING = 0.3  # radians
ANKLE_MID = math.radians(50.0)
ANKLE_SWING = math.radians(10.0)
PERIOD = 10  # env steps a stride
LAG = math.pi / 2
KP = 2.0  # control per radian
KD = 0.2  # control per radian/s


class Pusher:
    """The pusher for `player` ("left" or "right") of a sumo model."""

    def __init__(self, model: mujoco.MjModel, player: str) -> None:
        self.model, self.player = model, player
        side = players(model)[player]
        self.actuators = np.array(side.actuators)
        joints = [int(model.actuator_trnid[a][0]) for a in side.actuators]
        self.qpos = np.array([model.jnt_qposadr[j] for j in joints])
        self.qvel = np.array([model.jnt_dofadr[j] for j in joints])
        self.torso = side.root
        self.opponent = players(model)[PLAYERS[1 - PLAYERS.index(player)]].root
        diagonals = np.array([d for _, d, _, _ in LEGS], dtype=float) / math.sqrt(2)
        self.across = np.column_stack([-diagonals[:, 1], diagonals[:, 0]])  # z x d, per leg
        self.down = np.array([1.0 if lo > 0 else -1.0 for _, _, _, (lo, _) in LEGS])  # the ankle's downward sign
        self.pair = np.array([0.0, 1.0, 1.0, 0.0])  # the trot's diagonal pairs

    def controls(self, data: mujoco.MjData, step: int) -> np.ndarray:
        """The player's 8 controls at env step `step`."""
        heading = data.xpos[self.opponent] - data.xpos[self.torso]
        own = data.xmat[self.torso].reshape(3, 3).T @ heading  # in the torso's frame
        norm = math.hypot(own[0], own[1])
        weight = np.clip(self.across @ own[:2] / max(norm, 1e-9) * math.sqrt(2), -1.0, 1.0)
        phase = 2 * math.pi * step / PERIOD + math.pi * self.pair
        hip = HIP_SWING * weight * np.sin(phase)
        ankle = self.down * (ANKLE_MID + ANKLE_SWING * np.cos(phase + LAG))
        target = np.column_stack([hip, ankle]).ravel()
        error = target - data.qpos[self.qpos]
        return np.clip(KP * error - KD * data.qvel[self.qvel], *CTRL_RANGE)


def play(
    model: mujoco.MjModel, data: mujoco.MjData, left: Pusher | None, right: Pusher | None, steps: int
) -> list[np.ndarray]:
    """Steps a bout of `steps` env steps (a player that is None holds zero controls); the torsos' positions
    (left, right) after each step."""
    torsos = [model.body(f"{p}/torso").id for p in PLAYERS]
    out = []
    for t in range(steps):
        data.ctrl[:] = 0.0
        for pusher in (left, right):
            if pusher is not None:
                data.ctrl[pusher.actuators] = pusher.controls(data, t)
        mujoco.mj_step(model, data, nstep=FRAME_SKIP)
        out.append(data.xpos[torsos].copy())
    return out


def bout(model: mujoco.MjModel, left: bool, right: bool, seed: int | None, steps: int = 500) -> tuple[str, int]:
    """One bout, each side the pusher (True) or stationary (False), from the model's start (seed None) or
    from `start_of_bout(seed)`: ("left", t) or ("right", t) when that side wins at env step t (the other
    out or fallen first), ("draw", t) when both are at once or neither is by `steps`."""
    data = mujoco.MjData(model)
    if seed is not None:
        start_of_bout(model, data, seed)
    players_ = (Pusher(model, "left") if left else None, Pusher(model, "right") if right else None)
    for t, torsos in enumerate(play(model, data, *players_, steps)):
        lost = [is_out(x) or has_fallen(x) for x in torsos]
        if any(lost):
            return ("draw" if all(lost) else PLAYERS[1 - lost.index(True)]), t + 1
    return "draw", steps
