"""piste's sumo model, sim/models/sumo.xml (docs/sumo_model.md): it loads and follows the model-file contract
(`piste.model_file`); its trajectories under seeded controls match those of the independent MjSpec build in
tests/oracle/sumo.py, and a model with one number changed does not; a stationary ant settles and stays
standing; random controls stay finite; an ant pushed off the tatami is seen as out and then as fallen; the
scripted pusher wins against a stationary ant from either side, the two sides mirror images of each other;
and a model that breaks the contract is told which element does."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

import piste
from conftest import ROOT
from oracle import sumo as oracle
from oracle.sumo_pusher import Pusher, bout, play
from piste.errors import ModelError, PisteError, PisteIOError
from piste.model_file import contract_violations, load_model_file, players

MODEL = ROOT / "sim" / "models" / "sumo.xml"
XML = MODEL.read_text()
#: How far the model file's trajectories may stray from the oracle's (they are built in the same order from
#: the same numbers, so they agree bit for bit today; the bound leaves room for nothing physical).
TOLERANCE = 1e-9
#: The tatami's top, and a standing torso's least height: its sphere clear of the tatami.
TATAMI_TOP = 2 * oracle.TATAMI_HALF_HEIGHT
STANDING_ABOVE = TATAMI_TOP + oracle.TORSO_RADIUS


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model_file(MODEL)


@pytest.fixture(scope="module")
def oracle_model() -> mujoco.MjModel:
    return oracle.build()


def _edited(*edits: tuple[str, str]) -> str:
    text = XML
    for old, new in edits:
        assert text.count(old) == 1, f"sumo.xml holds `{old}` {text.count(old)} times"
        text = text.replace(old, new)
    return text


def _torso(model: mujoco.MjModel, data: mujoco.MjData, player: str) -> np.ndarray:
    return data.xpos[model.body(f"{player}/torso").id].copy()


# ---- the model file and the contract ----------------------------------------------------------------------


def test_the_model_follows_the_contract_with_eight_motors_a_player(model: mujoco.MjModel) -> None:
    assert contract_violations(model) == []
    sides = players(model)
    legs = [leg for leg, _, _, _ in oracle.LEGS]
    for p in ("left", "right"):
        names = [model.actuator(i).name for i in sides[p].actuators]
        assert names == [f"{p}/{leg}_{j}" for leg in legs for j in ("hip", "ankle")]
        assert sides[p].root == model.body(f"{p}/torso").id
        np.testing.assert_array_equal(model.actuator_ctrlrange[list(sides[p].actuators)], [oracle.CTRL_RANGE] * 8)
    assert model.opt.timestep == oracle.TIMESTEP and model.opt.integrator == oracle.INTEGRATOR
    assert model.nu == 16 and model.nq == 2 * (7 + 8) and model.nv == 2 * (6 + 8)


def test_the_oracle_is_the_same_model_element_by_element(model: mujoco.MjModel, oracle_model: mujoco.MjModel) -> None:
    assert contract_violations(oracle_model) == []
    for obj, count in ((mujoco.mjtObj.mjOBJ_BODY, "nbody"), (mujoco.mjtObj.mjOBJ_JOINT, "njnt")):
        for m in (model, oracle_model):
            assert getattr(m, count) == getattr(model, count)
        names = [mujoco.mj_id2name(m, obj, i) for m in (model, oracle_model) for i in range(getattr(m, count))]
        half = len(names) // 2
        assert names[:half] == names[half:]
    for attr in ("qpos0", "body_mass", "body_inertia", "jnt_range", "geom_size", "dof_armature", "actuator_gear"):
        np.testing.assert_array_equal(getattr(model, attr), getattr(oracle_model, attr), err_msg=attr)


@pytest.mark.parametrize("case", oracle.CASES, ids=lambda c: f"seed{c.seed}-{c.kind}-x{c.start_x}")
def test_trajectories_match_the_oracle(model: mujoco.MjModel, oracle_model: mujoco.MjModel, case: oracle.Case) -> None:
    qpos, qvel, touching = oracle.rollout(model, case)
    want_qpos, want_qvel, want_touching = oracle.rollout(oracle_model, case)
    for t in range(case.steps):
        err = max(np.abs(qpos[t] - want_qpos[t]).max(), np.abs(qvel[t] - want_qvel[t]).max())
        assert err <= TOLERANCE, f"step {t + 1}: the model and the oracle differ by {err:e}"
    assert touching == want_touching
    if case.start_x < oracle.START_X:
        assert touching > 0, "the clinch case never brought the ants into contact"


@pytest.mark.parametrize(
    ("what", "old", "new"),
    [
        ("gear +1%", 'gear="150"', 'gear="151.5"'),
        ("density +1%", 'density="10"', 'density="10.1"'),
        ("armature +1%", 'armature="1" damping="1"', 'armature="1.01" damping="1"'),
        ("an ankle range", 'range="-70 -30"', 'range="-69 -30"'),
        ("the ants' friction", 'friction="1 0.5 0.5"', 'friction="0.99 0.5 0.5"'),
        ("the contact margin", 'margin="0.01"', 'margin="0.011"'),
        ("the integrator", 'integrator="RK4"', 'integrator="Euler"'),
    ],
)
def test_the_oracle_catches_one_changed_number(oracle_model: mujoco.MjModel, what: str, old: str, new: str) -> None:
    changed = mujoco.MjModel.from_xml_string(XML.replace(old, new))
    worst = 0.0
    for case in oracle.CASES:
        short = dataclasses.replace(case, steps=50)
        worst = max(
            worst, float(np.abs(oracle.rollout(changed, short)[0] - oracle.rollout(oracle_model, short)[0]).max())
        )
    assert worst > TOLERANCE, f"{what} passed the oracle (worst joint difference {worst:e})"


def _addresses(model: mujoco.MjModel, joints: tuple[int, ...]) -> tuple[list[int], list[int]]:
    """The qpos and qvel addresses of `joints`, in their order (the engine's canonical order)."""
    sizes = {mujoco.mjtJoint.mjJNT_FREE: (7, 6), mujoco.mjtJoint.mjJNT_BALL: (4, 3)}
    qpos: list[int] = []
    dofs: list[int] = []
    for j in joints:
        nq, nv = sizes.get(mujoco.mjtJoint(model.jnt_type[j]), (1, 1))
        qpos += range(model.jnt_qposadr[j], model.jnt_qposadr[j] + nq)
        dofs += range(model.jnt_dofadr[j], model.jnt_dofadr[j] + nv)
    return qpos, dofs


def _engine_rollout(rules: str, model: mujoco.MjModel, case: oracle.Case) -> tuple[np.ndarray, np.ndarray]:
    """qpos and qvel after each env step of piste's engine (`piste.Arena`) from the case's start, driven
    by the case's controls: the engine's own physics step, not MuJoCo's `mj_step`."""
    data = mujoco.MjData(model)
    oracle.start(model, data, case)
    arena = piste.Arena(rules)
    sides = players(model)
    at = {p: _addresses(model, sides[p].joints) for p in ("left", "right")}
    for p, (q, v) in at.items():
        arena.set_joint_state(p, data.qpos[q], data.qvel[v])
    qpos, qvel = [], []
    for ctrl in case.controls(model.nu):
        arena.step_controls(ctrl[list(sides["left"].actuators)], ctrl[list(sides["right"].actuators)])
        pos, vel = np.zeros(model.nq), np.zeros(model.nv)
        for p, (q, v) in at.items():
            pos[q] = arena.joint_positions(p)
            vel[v] = arena.joint_velocities(p)
        qpos.append(pos)
        qvel.append(vel)
    return np.array(qpos), np.array(qvel)


@pytest.mark.parametrize("case", oracle.CASES[::3], ids=lambda c: f"seed{c.seed}-{c.kind}-x{c.start_x}")
def test_the_engine_steps_the_oracle_s_trajectories(oracle_model: mujoco.MjModel, case: oracle.Case) -> None:
    """The engine's physics step, by the integrator sumo.xml sets, against the oracle's `mj_step`."""
    qpos, qvel = _engine_rollout("sumo", load_model_file(MODEL), case)
    want_qpos, want_qvel, _ = oracle.rollout(oracle_model, case)
    for t in range(case.steps):
        err = max(np.abs(qpos[t] - want_qpos[t]).max(), np.abs(qvel[t] - want_qvel[t]).max())
        assert err <= TOLERANCE, f"step {t + 1}: the engine and the oracle differ by {err:e}"


@pytest.mark.parametrize("integrator", ["Euler", "implicitfast"])
def test_the_engine_integrates_by_the_model_file_s_integrator(tmp_path: Path, integrator: str) -> None:
    """A model file's `<option integrator>` is what the engine integrates by: its trajectory is `mj_step`'s
    on the same file, and not the trajectory of sumo's RK4."""
    (tmp_path / "sumo_x.xml").write_text(_edited(('integrator="RK4"', f'integrator="{integrator}"')))
    rules = (ROOT / "rules" / "sports" / "sumo.rules").read_text().replace("\nmodel sumo\n", '\nmodel "sumo_x.xml"\n')
    assert 'model "sumo_x.xml"' in rules
    (tmp_path / "sumo_x.rules").write_text(rules)
    changed = mujoco.MjModel.from_xml_path(str(tmp_path / "sumo_x.xml"))
    case = dataclasses.replace(oracle.CASES[2], steps=40)
    qpos, _ = _engine_rollout(str(tmp_path / "sumo_x.rules"), changed, case)
    want_qpos, _, _ = oracle.rollout(changed, case)
    np.testing.assert_allclose(qpos, want_qpos, rtol=0, atol=TOLERANCE)
    rk4_qpos, _, _ = oracle.rollout(load_model_file(MODEL), case)
    assert np.abs(qpos - rk4_qpos).max() > 1e-3, f"{integrator} stepped as RK4"


# ---- the physics is sane ----------------------------------------------------------------------------------


def test_a_stationary_ant_settles_and_stays_standing(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    settled = None
    for t in range(500):
        mujoco.mj_step(model, data, nstep=oracle.FRAME_SKIP)
        for p in ("left", "right"):
            xyz = _torso(model, data, p)
            up = data.xmat[model.body(f"{p}/torso").id].reshape(3, 3)[2, 2]
            assert not oracle.is_out(xyz) and not oracle.has_fallen(xyz), f"step {t + 1}: {p} at {xyz}"
            assert xyz[2] > STANDING_ABOVE and up > 0.999, f"step {t + 1}: {p} torso at {xyz}, up {up}"
        if t == 399:
            settled = data.qpos.copy()
    assert np.abs(data.qvel).max() < 1e-6, "the ants still move after 500 steps"
    assert settled is not None and np.abs(data.qpos - settled).max() < 1e-6, "the ants moved over the last 100 steps"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_controls_stay_finite(model: mujoco.MjModel, seed: int) -> None:
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    for t in range(500):
        data.ctrl[:] = rng.uniform(-1.0, 1.0, model.nu)
        mujoco.mj_step(model, data, nstep=oracle.FRAME_SKIP)
        assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all(), f"step {t + 1}"
        assert np.abs(data.qvel).max() < 1e3, f"step {t + 1}: |qvel| reached {np.abs(data.qvel).max()}"


def test_an_ant_pushed_off_the_edge_is_out_then_fallen(model: mujoco.MjModel) -> None:
    """Once landed, the left ant is pushed west (20 N on its torso for 20 env steps, then let go): it crosses
    the out line while still up on the tatami, then drops beside it, and its torso falls below 0.29."""
    data = mujoco.MjData(model)
    left = model.body("left/torso").id
    out_at = fallen_at = None
    for t in range(200):
        data.xfrc_applied[left, 0] = -20.0 if 50 <= t < 70 else 0.0
        mujoco.mj_step(model, data, nstep=oracle.FRAME_SKIP)
        xyz = _torso(model, data, "left")
        if t < 50:
            assert not oracle.is_out(xyz) and not oracle.has_fallen(xyz), f"step {t + 1}: before the push, {xyz}"
        if out_at is None and oracle.is_out(xyz):
            out_at = t
            assert xyz[2] > STANDING_ABOVE, f"out at {xyz}: already off the tatami"
        if fallen_at is None and oracle.has_fallen(xyz):
            fallen_at = t
            assert xyz[0] < -oracle.TATAMI_HALF_WIDTH, f"fallen at {xyz}, not beside the tatami"
        other = _torso(model, data, "right")
        assert not oracle.is_out(other) and not oracle.has_fallen(other), f"step {t + 1}: the right ant at {other}"
    assert out_at is not None and fallen_at is not None, f"the pushed ant ended at {xyz}"
    assert out_at < fallen_at, f"out at step {out_at + 1}, fallen at step {fallen_at + 1}"


def test_the_pusher_pushes_a_stationary_ant_out_from_either_side(model: mujoco.MjModel) -> None:
    assert bout(model, left=True, right=False, seed=None)[0] == "left"
    assert bout(model, left=False, right=True, seed=None)[0] == "right"
    assert bout(model, left=False, right=False, seed=None) == ("draw", 500)


def _mirror_error(model: mujoco.MjModel, steps: int) -> float:
    """How far the pusher's bout as right strays from the mirror image of its bout as left."""
    as_left = np.array(play(model, mujoco.MjData(model), Pusher(model, "left"), None, steps))
    as_right = np.array(play(model, mujoco.MjData(model), None, Pusher(model, "right"), steps))
    mirrored = as_right[:, ::-1, :] * np.array([-1.0, -1.0, 1.0])
    return float(np.abs(as_left - mirrored).max())


def test_the_right_player_is_the_mirror_of_the_left(model: mujoco.MjModel) -> None:
    """The same player on either side gives the mirrored bout (through the push, 120 env steps); a right ant
    with one gear changed does not."""
    assert _mirror_error(model, 120) <= TOLERANCE
    changed = _edited(
        ('class="ant" joint="right/front_left_hip"', 'class="ant" joint="right/front_left_hip" gear="140"')
    )
    assert _mirror_error(mujoco.MjModel.from_xml_string(changed), 120) > 1e-3


# ---- models that break the contract -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("edits", "expected"),
    [
        (
            [('<body name="right/back_left_shin"', '<body name="back_left_shin"')],
            "body `back_left_shin` is part of right but not named `right/...`",
        ),
        (
            [('<geom name="right/torso" type="sphere"', '<geom type="sphere"')],
            "(in body `right/torso`) has no name",
        ),
        (
            [('<geom name="tatami"', '<geom name="left/tatami"')],
            "geom `left/tatami` (in the world body) carries the prefix `left/` but is not inside body `left/torso`",
        ),
        (
            [('<body name="right/torso"', '<body name="right/trunk"')],
            "player right has no root body `right/torso`",
        ),
        (
            [('class="ant" joint="right/back_right_ankle"', 'class="ant" joint="right/back_right_ankle" gear="100"')],
            "actuator `right/back_right_ankle` differs from `left/back_right_ankle` in gear: 100 0 0 0 0 0 against 150",
        ),
        (
            [('<geom name="right/front_left_aux" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>', "")],
            "geom `left/front_left_aux` has no counterpart `right/front_left_aux`",
        ),
        (
            [
                (
                    'name="right/back_right_hip" type="hinge" axis="0 0 1" range="-30 30"',
                    'name="right/back_right_hip" type="hinge" axis="0 0 1" range="-20 30"',
                )
            ],
            "joint `right/back_right_hip` differs from `left/back_right_hip` in range",
        ),
        (
            [('pos="1.15 0 1.25" quat="0 0 0 1"', 'pos="1.15 0 1.25"')],
            "body `right/torso` has quat 1 0 0 0: the mirror of player 0's root",
        ),
        (
            [('pos="1.15 0 1.25"', 'pos="1.15 0.1 1.25"')],
            "body `right/torso` is at 1.15 0.1 1.25: the mirror of player 0's root is at 1.15 0 1.25",
        ),
        (
            [('class="ant" joint="left/back_right_ankle"', 'class="ant" joint="right/back_right_ankle"')],
            "actuator `left/back_right_ankle` drives `right/back_right_shin`, not a part of left",
        ),
        (
            [('class="ant" joint="right/front_left_hip"', 'class="ant" joint="right/front_left_ankle"')],
            "actuator `right/front_left_hip` drives `right/front_left_ankle`, its counterpart `left/front_left_hip` drives `left/front_left_hip`",
        ),
        (
            [('name="right/root" type="free" armature="0"', 'name="right/root" type="free" armature="0.5"')],
            "joint `right/root` differs from `left/root` in armature: 0.5 0.5 0.5 0.5 0.5 0.5 against 0 0 0 0 0 0",
        ),
        (
            [
                (
                    'name="right/front_left_hip" class="ant"',
                    'name="right/front_left_hip" class="ant" ctrllimited="false"',
                )
            ],
            "actuator `right/front_left_hip` has no ctrlrange",
        ),
        (
            [
                (
                    '<motor name="right/back_right_hip" class="ant" joint="right/back_right_hip"/>\n',
                    '<motor name="right/back_right_ankle" class="ant" joint="right/back_right_ankle"/>\n',
                ),
                (
                    '<motor name="right/back_right_ankle" class="ant" joint="right/back_right_ankle"/>\n  </actuator>',
                    '<motor name="right/back_right_hip" class="ant" joint="right/back_right_hip"/>\n  </actuator>',
                ),
            ],
            "the players' actuators are in different orders: `left/back_right_hip` is matched by `right/back_right_ankle`",
        ),
    ],
    ids=[
        "no-prefix",
        "unnamed",
        "arena-prefixed",
        "no-root",
        "gear",
        "missing-part",
        "joint-range",
        "not-turned",
        "not-mirrored",
        "drives-the-other",
        "drives-another-joint",
        "free-joint-armature",
        "no-ctrlrange",
        "order",
    ],
)
def test_a_broken_contract_is_reported_with_its_element(edits: list[tuple[str, str]], expected: str) -> None:
    problems = contract_violations(mujoco.MjModel.from_xml_string(_edited(*edits)))
    assert any(expected in p for p in problems), "\n".join(problems)


def test_every_violation_is_reported_in_one_pass(tmp_path: Path) -> None:
    path = tmp_path / "two_faults.xml"
    path.write_text(
        _edited(('<body name="right/back_left_shin"', '<body name="back_left_shin"'), (' integrator="RK4"', ""))
    )
    with pytest.raises(ModelError) as e:
        load_model_file(path)
    message = str(e.value)
    assert str(path) in message and "body `back_left_shin` is part of right" in message
    assert "<option> does not set `integrator`" in message
    assert isinstance(e.value, PisteError) and isinstance(e.value, ValueError)


def test_a_file_that_does_not_load_is_a_model_error(tmp_path: Path) -> None:
    path = tmp_path / "broken.xml"
    path.write_text(XML.replace("</worldbody>", ""))
    with pytest.raises(ModelError, match="MuJoCo cannot load the model"):
        load_model_file(path)
    with pytest.raises(PisteIOError, match="no such model file"):
        load_model_file(tmp_path / "absent.xml")
