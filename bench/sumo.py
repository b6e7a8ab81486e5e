"""The sumo table of `make bench`: sumo's env steps/s through piste against a bare `mj_step` loop on the
same model, side by side in one run (interleaved rounds, medians).

- the ceiling: `sim/models/sumo.xml` compiled by the `mujoco` package, MuJoCo's own C loop
  (`mujoco.rollout`, one thread), 5 physics steps per env step, both ants' 16 motors driven by controls
  drawn from U(-1, 1) (their control range), held for the env step;
- the same loop with the model's integrator set to implicitfast: the cheaper physics a copy of the file
  could ask for (docs/sumo_model.md says why sumo keeps RK4). The engine integrates by the file's RK4,
  bit for bit `mj_step`'s (checked below, `piste_steps_mj_step`);
- the same physics as a Python loop of `mujoco.mj_step` calls (what a hand-written env's inner loop is);
- piste, the same kind of play: `make_vec_env(1, 1, rules="sumo", opponent="random")` with the learner's
  actions drawn from U(-1, 1) and the built-in random ant on the other side (U(-1, 1) per motor), and the
  Rust batch with the built-in random ant on both sides, 1 env and 64 envs, 1 thread. piste's steps also
  evaluate the rule file's events and shaped terms, write both observations, and reset a decided bout
  (RoboSumo's start, `random_init` 0.1); the bare loop never resets, so its ants may lie off the tatami
  for the rest of its trajectory.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bench.goals import SUBSTEPS, _engine_rate, _rounds

SUMO_XML = Path(__file__).resolve().parents[1] / "sim" / "models" / "sumo.xml"
RANDOM_INIT = 0.1


def _controls(model: object, steps: int) -> np.ndarray:
    """Both ants' controls for `steps` env steps, each held for the step's physics steps."""
    rng = np.random.default_rng(0)
    return np.repeat(rng.uniform(-1.0, 1.0, (steps, model.nu)), SUBSTEPS, axis=0)  # type: ignore[attr-defined]


def _model(implicitfast: bool = False) -> object:
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(SUMO_XML))
    if implicitfast:
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    return model


def piste_steps_mj_step(steps: int = 20) -> float:
    """The largest difference of the left ant's positions between piste's `Arena` and `mj_step` on
    sumo.xml after `steps` env steps of the same controls."""
    import mujoco

    import piste

    arena = piste.Arena("sumo")
    ctrl = np.random.default_rng(0).uniform(-1.0, 1.0, (steps, 16))
    for c in ctrl:
        arena.step_controls(c[:8], c[8:])
    got = arena.joint_positions("left")
    model = _model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for c in ctrl:
        data.ctrl[:] = c
        for _ in range(SUBSTEPS):
            mujoco.mj_step(model, data)
    return float(np.abs(data.qpos[: len(got)] - got).max())


def bare_rollout(steps: int, implicitfast: bool = False) -> Callable[[], float]:
    """Env steps/s of MuJoCo's single-threaded C loop (`mujoco.rollout`) on sumo.xml."""
    import mujoco
    from mujoco import rollout

    model = _model(implicitfast)
    data = mujoco.MjData(model)
    state = np.zeros((1, mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    mujoco.mj_getState(model, data, state[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    ctrl = _controls(model, steps)[None]

    def run() -> float:
        t0 = time.perf_counter()
        rollout.rollout(model, data, state, ctrl)
        return steps / (time.perf_counter() - t0)

    return run


def bare_python_loop(steps: int) -> Callable[[], float]:
    """Env steps/s of a Python loop of `mj_step` calls on sumo.xml, from the file's start each round."""
    import mujoco

    model = _model()
    data = mujoco.MjData(model)
    ctrl = _controls(model, steps)

    def run() -> float:
        mujoco.mj_resetData(model, data)
        t0 = time.perf_counter()
        for c in ctrl:
            data.ctrl[:] = c
            mujoco.mj_step(model, data)
        return steps / (time.perf_counter() - t0)

    return run


def piste_vec_env(steps: int) -> Callable[[], float]:
    """Env steps/s of piste's VecEnv on sumo, 1 env, the learner's actions from U(-1, 1)."""
    import piste

    env = piste.make_vec_env(1, 1, rules="sumo", opponent="random", seed=0, random_init=RANDOM_INIT)
    acts = np.random.default_rng(1).uniform(-1, 1, (steps, 1, 8)).astype(np.float32)
    env.reset()

    def run() -> float:
        t0 = time.perf_counter()
        for a in acts:
            env.step(a)
        return steps / (time.perf_counter() - t0)

    return run


def sumo_table(rounds: int, steps: int) -> None:
    configs = {
        "ceiling: bare mj_step loop (mujoco.rollout, 1 thread)": bare_rollout(steps),
        "the same loop, integrator implicitfast": bare_rollout(steps, implicitfast=True),
        "bare mj_step loop in Python (1 thread)": bare_python_loop(steps),
        "piste make_vec_env 1 env, random opponent": piste_vec_env(steps),
        "piste Rust batch of 1, 1 thread (random play)": _engine_rate(1, 1, steps, "sumo", RANDOM_INIT),
        "piste Rust batch of 64, 1 thread (random play)": _engine_rate(64, 1, steps, "sumo", RANDOM_INIT),
    }
    m = _rounds(configs, rounds)
    names = list(configs)
    print(
        f"sumo rows (sim/models/sumo.xml, RK4, {SUBSTEPS} physics steps of 0.01 s per env step, both ants'"
        f" controls from U(-1, 1)); median of {rounds} interleaved rounds of ~{steps} env steps"
    )
    print(f"{'configuration':<58} {'env steps/s':>12} {'of ceiling':>11}")
    for name in names:
        print(f"{name:<58} {m[name]:>12.0f} {m[name] / m[names[0]]:>10.2f}x")
    apart = piste_steps_mj_step()
    print(
        f"piste's left ant after 20 env steps of random controls, against mj_step on sumo.xml: {apart:.3g} apart"
        " (piste integrates by the file's RK4, as mj_step does)"
    )
    print()
