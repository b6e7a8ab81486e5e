"""piste.Arena: the physics alone, from Python."""

from __future__ import annotations

import numpy as np
import pytest

import piste
from piste.envs.render import import_mujoco


def test_reset_step_and_joint_states() -> None:
    arena = piste.Arena("foil")
    for side in ("left", "right"):
        np.testing.assert_array_equal(arena.joint_positions(side), np.zeros(10))
        np.testing.assert_array_equal(arena.joint_velocities(side), np.zeros(10))
    push = np.zeros(10)
    push[1] = 2.0  # y_slide: towards the opponent
    for _ in range(10):
        arena.step_controls(push, np.zeros(10))
    assert arena.joint_positions("left")[1] > 0 and arena.joint_velocities("left")[1] > 0
    assert arena.joint_positions("right")[1] == pytest.approx(0, abs=1e-6)
    arena.reset()
    np.testing.assert_array_equal(arena.joint_positions("left"), np.zeros(10))


def test_set_joint_state_round_trips_in_canonical_order() -> None:
    arena = piste.Arena()
    q = np.linspace(-0.3, 0.3, 10)
    v = np.linspace(0.5, -0.5, 10)
    arena.set_joint_state("right", q, v)
    np.testing.assert_array_equal(arena.joint_positions("right"), q)
    np.testing.assert_array_equal(arena.joint_velocities("right"), v)
    np.testing.assert_array_equal(arena.joint_positions("left"), np.zeros(10))


def test_same_controls_same_bits() -> None:
    a, b = piste.Arena(), piste.Arena()
    rng = np.random.default_rng(0)
    for _ in range(30):
        left, right = rng.uniform(-2, 2, 10), rng.uniform(-2, 2, 10)
        a.step_controls(left, right)
        b.step_controls(left, right)
    for side in ("left", "right"):
        assert a.joint_positions(side).tobytes() == b.joint_positions(side).tobytes()


def test_xml_loads_in_mujoco() -> None:
    mujoco = import_mujoco()
    model = mujoco.MjModel.from_xml_string(piste.Arena().xml)
    assert model.nu == 20 and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "side") >= 0


def test_bad_input() -> None:
    arena = piste.Arena()
    with pytest.raises(piste.ActionError, match="10"):
        arena.step_controls(np.zeros(9), np.zeros(10))
    with pytest.raises(piste.ActionError, match="finite"):
        arena.step_controls(np.full(10, np.nan), np.zeros(10))
    with pytest.raises(piste.ConfigError, match="left"):
        arena.joint_positions("centre")
