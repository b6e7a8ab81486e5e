"""The sumo physics oracle: piste's sumo bodies built a second time, with `mujoco.MjSpec`, from the numbers
of docs/sumo_model.md (never from sim/models/sumo.xml), and stepped with seeded control sequences.

Every number is set on its element explicitly (no default classes), so a number the model file gets from a
default and one it sets itself are both checked. The elements are added in the order the doc lists them,
which is the model file's order: MuJoCo's contacts and constraint rows follow element order, so the same
bodies built in another order are the same physics but not the same floating-point trajectory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

# ---- the numbers (docs/sumo_model.md) ------------------------------------------------------------------
TIMESTEP = 0.01
INTEGRATOR = mujoco.mjtIntegrator.mjINT_RK4
FRAME_SKIP = 5

FLOOR_Z = -0.025
TATAMI_HALF_WIDTH = 2.3
TATAMI_HALF_HEIGHT = 0.25
RING_HALF_WIDTH = 2.0
BORDER_RADIUS = 0.03
ARENA_FRICTION = (1.0, 0.1, 0.1)

TORSO_RADIUS = 0.25
LIMB_RADIUS = 0.08
ANT_DENSITY = 10.0
ANT_FRICTION = (1.0, 0.5, 0.5)
ANT_MARGIN = 0.01
CONDIM = 3
JOINT_ARMATURE = 1.0
JOINT_DAMPING = 1.0
HIP_RANGE_DEG = (-30.0, 30.0)
GEAR = 150.0
CTRL_RANGE = (-1.0, 1.0)

#: Each leg: its name, its diagonal (the signs of x and y in the ant's own frame, the ant facing +x), and its
#: ankle's axis and range in degrees (the range bends the leg downward).
LEGS: tuple[tuple[str, tuple[int, int], tuple[int, int, int], tuple[float, float]], ...] = (
    ("front_left", (1, 1), (1, -1, 0), (-70.0, -30.0)),
    ("front_right", (1, -1), (1, 1, 0), (30.0, 70.0)),
    ("back_left", (-1, 1), (1, 1, 0), (-70.0, -30.0)),
    ("back_right", (-1, -1), (1, -1, 0), (30.0, 70.0)),
)
AUX_LENGTH = 0.2  # the leg's first, fixed segment along its diagonal (x and y each), in the torso
THIGH_LENGTH = 0.2  # the hip's segment
SHIN_LENGTH = 0.4  # the ankle's segment

START_X = 1.15
START_Z = 1.25

#: The rules' tests on a torso's position (x, y, z).
OUT_AT = 2.1
FALLEN_BELOW = 0.29


def is_out(xyz: np.ndarray) -> bool:
    """Out of the ring: max(|x|, |y|) of the torso at least OUT_AT."""
    return bool(max(abs(xyz[0]), abs(xyz[1])) >= OUT_AT)


def has_fallen(xyz: np.ndarray) -> bool:
    """Fallen: the torso's height below FALLEN_BELOW, which on the raised tatami means off it."""
    return bool(xyz[2] < FALLEN_BELOW)


# ---- the build ------------------------------------------------------------------------------------------


def _capsule(body: mujoco.MjsBody, name: str, tip: tuple[float, float]) -> None:
    g = body.add_geom()
    g.name, g.type = name, mujoco.mjtGeom.mjGEOM_CAPSULE
    g.fromto = [0.0, 0.0, 0.0, tip[0], tip[1], 0.0]
    g.size = [LIMB_RADIUS, 0.0, 0.0]
    _ant_contact(g)


def _ant_contact(g: mujoco.MjsGeom) -> None:
    g.contype, g.conaffinity, g.condim = 1, 1, CONDIM
    g.density, g.friction, g.margin = ANT_DENSITY, list(ANT_FRICTION), ANT_MARGIN


def _hinge(body: mujoco.MjsBody, name: str, axis: tuple[float, float, float], range_deg: tuple[float, float]) -> None:
    j = body.add_joint()
    j.name, j.type, j.axis = name, mujoco.mjtJoint.mjJNT_HINGE, list(axis)
    j.range = [math.radians(range_deg[0]), math.radians(range_deg[1])]
    j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    j.armature, j.damping = JOINT_ARMATURE, [JOINT_DAMPING, 0.0, 0.0]


def _ant(world: mujoco.MjsBody, prefix: str, x: float, quat: tuple[float, float, float, float]) -> None:
    torso = world.add_body()
    torso.name, torso.pos, torso.quat = f"{prefix}/torso", [x, 0.0, START_Z], list(quat)
    root = torso.add_joint()
    root.name, root.type = f"{prefix}/root", mujoco.mjtJoint.mjJNT_FREE
    root.armature, root.damping, root.limited = 0.0, [0.0, 0.0, 0.0], mujoco.mjtLimited.mjLIMITED_FALSE
    sphere = torso.add_geom()
    sphere.name, sphere.type, sphere.size = f"{prefix}/torso", mujoco.mjtGeom.mjGEOM_SPHERE, [TORSO_RADIUS, 0, 0]
    _ant_contact(sphere)
    for leg, (sx, sy), _, _ in LEGS:
        _capsule(torso, f"{prefix}/{leg}_aux", (AUX_LENGTH * sx, AUX_LENGTH * sy))
    for leg, (sx, sy), axis, ankle in LEGS:
        thigh = torso.add_body()
        thigh.name, thigh.pos = f"{prefix}/{leg}_thigh", [AUX_LENGTH * sx, AUX_LENGTH * sy, 0.0]
        _hinge(thigh, f"{prefix}/{leg}_hip", (0, 0, 1), HIP_RANGE_DEG)
        _capsule(thigh, f"{prefix}/{leg}_thigh", (THIGH_LENGTH * sx, THIGH_LENGTH * sy))
        shin = thigh.add_body()
        shin.name, shin.pos = f"{prefix}/{leg}_shin", [THIGH_LENGTH * sx, THIGH_LENGTH * sy, 0.0]
        _hinge(shin, f"{prefix}/{leg}_ankle", axis, ankle)
        _capsule(shin, f"{prefix}/{leg}_shin", (SHIN_LENGTH * sx, SHIN_LENGTH * sy))


def _arena(world: mujoco.MjsBody) -> None:
    def geom(name: str, kind: mujoco.mjtGeom) -> mujoco.MjsGeom:
        g = world.add_geom()
        g.name, g.type = name, kind
        g.contype, g.conaffinity, g.condim, g.friction = 1, 1, CONDIM, list(ARENA_FRICTION)
        return g

    floor = geom("floor", mujoco.mjtGeom.mjGEOM_PLANE)
    floor.pos, floor.size = [0, 0, FLOOR_Z], [6, 6, 0.125]
    tatami = geom("tatami", mujoco.mjtGeom.mjGEOM_BOX)
    tatami.pos = [0, 0, TATAMI_HALF_HEIGHT]
    tatami.size = [TATAMI_HALF_WIDTH, TATAMI_HALF_WIDTH, TATAMI_HALF_HEIGHT]
    top, w = 2 * TATAMI_HALF_HEIGHT, RING_HALF_WIDTH
    for name, ends in (
        ("border_north", (-w, w, w, w)),
        ("border_east", (w, -w, w, w)),
        ("border_south", (-w, -w, w, -w)),
        ("border_west", (-w, -w, -w, w)),
    ):
        g = geom(name, mujoco.mjtGeom.mjGEOM_CYLINDER)
        g.fromto = [ends[0], ends[1], top, ends[2], ends[3], top]
        g.size = [BORDER_RADIUS, 0, 0]


def build_spec() -> mujoco.MjSpec:
    """The sumo arena and both ants as a spec (left at -START_X facing +x, right its mirror)."""
    spec = mujoco.MjSpec()
    spec.modelname = "piste-sumo-oracle"
    spec.compiler.degree = False  # every angle below is given in radians
    spec.option.timestep, spec.option.integrator = TIMESTEP, INTEGRATOR
    _arena(spec.worldbody)
    _ant(spec.worldbody, "left", -START_X, (1.0, 0.0, 0.0, 0.0))
    _ant(spec.worldbody, "right", START_X, (0.0, 0.0, 0.0, 1.0))
    for prefix in ("left", "right"):
        for leg, _, _, _ in LEGS:
            for joint in ("hip", "ankle"):
                a = spec.add_actuator()
                a.name, a.target = f"{prefix}/{leg}_{joint}", f"{prefix}/{leg}_{joint}"
                a.trntype = mujoco.mjtTrn.mjTRN_JOINT
                a.gear = [GEAR, 0, 0, 0, 0, 0]
                a.ctrllimited, a.ctrlrange = mujoco.mjtLimited.mjLIMITED_TRUE, list(CTRL_RANGE)
    return spec


def build() -> mujoco.MjModel:
    """The oracle's compiled model."""
    return build_spec().compile()


# ---- seeded controls and rollouts -----------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """A seeded control sequence for both ants (16 controls a step) and where the ants start."""

    seed: int
    kind: str  # "uniform": a fresh U(-1, 1) draw each step; "smooth": a clipped random walk
    steps: int
    start_x: float = START_X  # |x| of both torsos at the start (they stay on the x axis, mirrored)

    def controls(self, nu: int) -> np.ndarray:
        rng = np.random.default_rng(self.seed)
        if self.kind == "uniform":
            return rng.uniform(-1.0, 1.0, (self.steps, nu))
        walk = np.cumsum(rng.normal(0.0, 0.3, (self.steps, nu)), axis=0)
        return np.clip(walk, -1.0, 1.0)


def start(model: mujoco.MjModel, data: mujoco.MjData, case: Case) -> None:
    """Resets `data` to the model's start, with both torsos moved to x = -/+ case.start_x."""
    mujoco.mj_resetData(model, data)
    for prefix, sign in (("left", -1.0), ("right", 1.0)):
        adr = model.jnt_qposadr[model.joint(f"{prefix}/root").id]
        data.qpos[adr] = sign * case.start_x
    mujoco.mj_forward(model, data)


def start_of_bout(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> None:
    """RoboSumo's random start, in piste's convention: the torsos at radius START_X and height START_Z on a
    line through the centre at an angle phi ~ U(0, 2 pi) (right at phi, left at phi + pi), both turned by phi
    so they still face each other; then U(-0.1, 0.1) on every qpos and N(0, 0.1) on every qvel."""
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0.0, 2 * math.pi)
    mujoco.mj_resetData(model, data)
    for prefix, angle in (("right", phi), ("left", phi + math.pi)):
        adr = model.jnt_qposadr[model.joint(f"{prefix}/root").id]
        data.qpos[adr : adr + 3] = [START_X * math.cos(angle), START_X * math.sin(angle), START_Z]
        data.qpos[adr + 3 : adr + 7] = [math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]
    data.qpos[:] += rng.uniform(-0.1, 0.1, model.nq)
    data.qvel[:] = rng.normal(0.0, 0.1, model.nv)
    mujoco.mj_forward(model, data)


def rollout(model: mujoco.MjModel, case: Case) -> tuple[np.ndarray, np.ndarray, int]:
    """qpos and qvel after each env step (FRAME_SKIP physics steps, controls held), and the number of
    physics steps that had a contact between the two ants."""
    data = mujoco.MjData(model)
    start(model, data, case)
    left_root, right_root = model.body("left/torso").id, model.body("right/torso").id
    qpos, qvel, touching = [], [], 0
    for ctrl in case.controls(model.nu):
        data.ctrl[:] = ctrl
        for _ in range(FRAME_SKIP):
            mujoco.mj_step(model, data)
            roots = {
                (model.body_rootid[model.geom_bodyid[c.geom1]], model.body_rootid[model.geom_bodyid[c.geom2]])
                for c in data.contact[: data.ncon]
            }
            touching += (left_root, right_root) in roots or (right_root, left_root) in roots
        qpos.append(data.qpos.copy())
        qvel.append(data.qvel.copy())
    return np.array(qpos), np.array(qvel), touching


#: The oracle's cases: from the model's start (uniform and smooth controls), and from a clinch, the torsos
#: 1.6 apart so the ants' legs meet at once.
CASES = (
    Case(seed=1, kind="uniform", steps=200),
    Case(seed=2, kind="smooth", steps=200),
    Case(seed=3, kind="uniform", steps=200, start_x=0.8),
    Case(seed=4, kind="smooth", steps=200, start_x=0.8),
)
