"""Peers a user would pick instead of piste, same model, same run: the Gymnasium `MujocoEnv` peer
(bench/peer.py) under SB3's DummyVecEnv and SubprocVecEnv, Gymnasium's AsyncVectorEnv and PufferLib's
Serial and Multiprocessing vectorisation, and MuJoCo's own threaded `rollout` (open loop, no rules)
as the raw-physics mark. Each ratio is piste's VecEnv (16 envs, 2 threads, stationary opponent as the
peer's) over the peer, medians of interleaved rounds."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from bench.goals import SUBSTEPS

N, THREADS = 16, 2


def _steps(step: Callable[[np.ndarray], Any], acts: np.ndarray) -> Callable[[], float]:
    def run() -> float:
        t0 = time.perf_counter()
        for a in acts:
            step(a)
        return acts.shape[0] * acts.shape[1] / (time.perf_counter() - t0)

    return run


def _rollout_mark(steps: int, threads: int, closers: list[Callable[[], Any]]) -> Callable[[], float]:
    import mujoco
    from mujoco import rollout

    import piste
    from piste import _native

    model = mujoco.MjModel.from_xml_string(_native.Arena(str(piste.sport_path("foil"))).xml)
    datas = [mujoco.MjData(model) for _ in range(threads)]
    size = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    state = np.zeros((N, size))
    for s in state:
        mujoco.mj_getState(model, datas[0], s, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    per = max(1, steps // N)
    ctrl = np.repeat(np.random.default_rng(0).uniform(-2, 2, (N, per, model.nu)), SUBSTEPS, axis=1)
    r = rollout.Rollout(nthread=threads)
    closers.append(r.close)

    def run() -> float:
        t0 = time.perf_counter()
        r.rollout([model] * N, datas, state, ctrl)
        return N * per / (time.perf_counter() - t0)

    run()  # start the pool outside the timing
    return run


def peers_table(rounds: int, steps: int) -> None:
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    import piste
    from bench.peer import PeerFoilEnv

    per = max(1, steps // N)
    acts = np.random.default_rng(0).uniform(-2, 2, (per, N, 10)).astype(np.float32)
    closers: list[Callable[[], Any]] = []
    configs: dict[str, Callable[[], float]] = {}

    vec = piste.make_vec_env(N, THREADS, opponent="stationary", seed=0)
    vec.reset()
    configs[f"piste make_vec_env, {N} envs, {THREADS} threads"] = _steps(vec.step, acts)
    dummy = DummyVecEnv([PeerFoilEnv for _ in range(N)])
    dummy.reset()
    configs[f"SB3 DummyVecEnv, {N} envs"] = _steps(dummy.step, acts)
    sub = SubprocVecEnv([PeerFoilEnv for _ in range(THREADS)], start_method="forkserver")
    sub.reset()
    closers.append(sub.close)
    configs[f"SB3 SubprocVecEnv, {THREADS} workers (1 env each)"] = _steps(sub.step, acts[:, :THREADS])
    asy = gym.vector.AsyncVectorEnv([PeerFoilEnv for _ in range(THREADS)])
    asy.reset(seed=0)
    closers.append(asy.close)
    configs[f"Gymnasium AsyncVectorEnv, {THREADS} workers"] = _steps(asy.step, acts[:, :THREADS])
    try:
        import pufferlib.emulation
        import pufferlib.vector

        def creator(*_: Any, **__: Any) -> Any:
            return pufferlib.emulation.GymnasiumPufferEnv(env_creator=PeerFoilEnv)

        ser = pufferlib.vector.make(creator, backend=pufferlib.vector.Serial, num_envs=N)
        ser.reset(seed=0)
        closers.append(ser.close)
        configs[f"PufferLib Serial, {N} envs"] = _steps(ser.step, acts)
        mp = pufferlib.vector.make(creator, backend=pufferlib.vector.Multiprocessing, num_envs=N, num_workers=THREADS)
        mp.reset(seed=0)
        closers.append(mp.close)
        configs[f"PufferLib Multiprocessing, {N} envs on {THREADS} workers"] = _steps(mp.step, acts)
    except ImportError as e:
        print(f"(PufferLib rows left out: {e}; `make bench` installs pufferlib-core --no-deps)")
    configs[f"raw physics: mujoco.rollout, {N} rollouts on {THREADS} threads"] = _rollout_mark(steps, THREADS, closers)
    results: dict[str, list[float]] = {k: [] for k in configs}
    try:
        for _ in range(rounds):
            for name, run in configs.items():
                results[name].append(run())
    finally:
        for c in closers:
            c()
    m = {k: statistics.median(v) for k, v in results.items()}
    names = list(configs)
    base = m[names[0]]
    print(
        f"peers: foil, random actions, stationary opponent; median of {rounds} interleaved rounds of ~{steps} env steps"
    )
    print(f"{'configuration':<58} {'env steps/s':>12} {'piste is':>9}")
    for name in names:
        ratio = "" if name == names[0] else f"{base / m[name]:.2f}x"
        print(f"{name:<58} {m[name]:>12.0f} {ratio:>9}")
    print()
