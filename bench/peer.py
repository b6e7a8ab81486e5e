"""The benchmark peer: foil written as a plain Gymnasium `MujocoEnv` subclass in Python, the way such
environments are usually written (and the way the paper's own code is). Same model, same 60
observations, same rules and rewards, opponent stationary. It exists only to be measured against."""

from __future__ import annotations

import os
import tempfile

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.envs.mujoco import MujocoEnv

from piste import _native
from piste.shipped import sport_path

JOINTS = (
    "x_slide",
    "y_slide",
    "shoulder_pan",
    "shoulder_lift",
    "shoulder_turn",
    "upper_arm_roll",
    "elbow_flex",
    "forearm_roll",
    "wrist_flex",
    "wrist_roll",
)
COUNTER_WINDOW, TIME_LIMIT, EXTRA_STEPS = 30, 600, 30


def _model_file() -> str:
    xml = _native.Arena(str(sport_path("foil"))).xml
    fd, path = tempfile.mkstemp(prefix="piste-peer-", suffix=".xml")
    with os.fdopen(fd, "w") as f:
        f.write(xml)
    return path


class PeerFoilEnv(MujocoEnv):
    """Foil against a stationary opponent, in Python."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, **kwargs):
        path = _model_file()
        try:
            super().__init__(
                path,
                5,
                observation_space=spaces.Box(-np.inf, np.inf, (60,), np.float32),
                default_camera_config={},
                **kwargs,
            )
        finally:
            os.unlink(path)
        self.action_space = spaces.Box(-2.0, 2.0, (10,), np.float32)
        m = self.model

        def gid(n: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)

        self._qadr = [
            np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{p}/{j}")] for j in JOINTS])
            for p in ("left", "right")
        ]
        self._dadr = [
            np.array([m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{p}/{j}")] for j in JOINTS])
            for p in ("left", "right")
        ]
        self._tip = [gid(f"{p}/sword_tip") for p in ("left", "right")]
        self._torso = [gid(f"{p}/shoulder_pan") for p in ("left", "right")]
        self._targets = [[gid(f"{p}/target{k}") for k in (1, 2, 0)] for p in ("left", "right")]
        self._valid = [{gid(f"{p}/shoulder_pan"), gid(f"{p}/shoulder_lift")} for p in ("left", "right")]
        self._prev = None
        self._t = 0
        self._decided = None

    def _vectors(self, me: int) -> np.ndarray:
        x = self.data.geom_xpos
        them = 1 - me
        v = [x[self._targets[them][k]] - x[self._tip[me]] for k in range(3)]
        v += [x[self._targets[me][k]] - x[self._tip[them]] for k in range(3)]
        out = np.concatenate(v)
        if me == 1:
            out = out.reshape(6, 3) * np.array([-1.0, -1.0, 1.0])
            out = out.reshape(-1)
        return out

    def _obs(self, me: int = 0) -> np.ndarray:
        x = self.data.geom_xpos
        vec = self._vectors(me)
        rate = np.zeros(18) if self._prev is None else (vec - self._prev) / self.dt
        self._prev = vec
        torso_tip = x[self._tip[me]] - x[self._torso[me]]
        return np.concatenate(
            [
                self.data.qpos[self._qadr[me]],
                self.data.qvel[self._dadr[me]],
                [self._t / TIME_LIMIT],
                torso_tip,
                vec,
                rate,
            ]
        ).astype(np.float32)

    def _touch(self, attacker: int) -> bool:
        d = self.data
        lo = d.geom_xpos[self._targets[1 - attacker][2]][2]
        hi = d.geom_xpos[self._targets[1 - attacker][0]][2]
        for i in range(d.ncon):
            c = d.contact[i]
            pair = {c.geom1, c.geom2}
            if self._tip[attacker] in pair and pair & self._valid[1 - attacker]:
                if min(lo, hi) <= c.pos[2] <= max(lo, hi):
                    return True
        return False

    def _shaped(self, action: np.ndarray) -> float:
        x = self.data.geom_xpos
        d = np.mean([np.linalg.norm(x[self._tip[0]] - x[g]) for g in self._targets[1]])
        d2 = np.mean([np.linalg.norm(x[self._tip[1]] - x[g]) for g in self._targets[0]])
        return (
            (-max(0.0, 0.5 * (d - 0.1)) + 0.2)
            - 1.5 * min(1.0, np.exp(-5 * (d2 - 0.05)))
            - 0.02 * float(np.sum(action**2))
        )

    def step(self, action):
        ctrl = np.concatenate([np.clip(action, -2, 2), np.zeros(10)])
        self.do_simulation(ctrl, self.frame_skip)
        self._t += 1
        reward = self._shaped(action)
        if self._decided is None:
            tx = self.data.geom_xpos[self._torso[0]][0]
            if self._touch(0):
                self._decided = (self._t, 10.0)
            elif (tx + 0.7) * (tx - 0.7) >= -0.2:
                self._decided = (self._t, -5.0)
            elif self._t >= TIME_LIMIT:
                self._decided = (self._t, -5.0)
        terminated = self._decided is not None and self._t >= self._decided[0] + EXTRA_STEPS
        if terminated:
            reward += self._decided[1]
        return self._obs(), reward, terminated, False, {}

    def reset_model(self):
        self.set_state(self.init_qpos, self.init_qvel)
        self._prev, self._t, self._decided = None, 0, None
        return self._obs()
