"""The headline table of `make bench`: each row a ratio of two configurations measured side by side in
this run (interleaved rounds, medians), against a baseline of the same run.

- the ceiling: a bare single-core `mj_step` loop on the same model, MuJoCo's own C loop
  (`mujoco.rollout`, one thread, 5 physics steps per env step, random controls);
- piste's VecEnv on 16 envs and 2 threads, and on 1 env, against a random opponent;
- the Rust batch of 64 (random play on both sides) on 2 threads against 1 thread;
- a checkpoint opponent in the engine against the same checkpoint through SB3's `predict`;
- SB3 PPO end to end with the paper's hyperparameters against the same PPO on a zero-cost env;
- piste's DAC against SB3's PPO, each training on the same env with the same rollout.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

SUBSTEPS = 5


def _med(results: dict[str, list[float]]) -> dict[str, float]:
    return {k: statistics.median(v) for k, v in results.items()}


def _rounds(configs: dict[str, Callable[[], float]], rounds: int) -> dict[str, float]:
    results: dict[str, list[float]] = {k: [] for k in configs}
    for _ in range(rounds):
        for name, run in configs.items():
            results[name].append(run())
    return _med(results)


def bare_loop(steps: int) -> Callable[[], float]:
    """Env steps/s of MuJoCo's own single-threaded loop on piste's foil model, random controls."""
    import mujoco
    from mujoco import rollout

    import piste
    from piste import _native

    model = mujoco.MjModel.from_xml_string(_native.Arena(str(piste.sport_path("foil"))).xml)
    data = mujoco.MjData(model)
    state = np.zeros((1, mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    mujoco.mj_getState(model, data, state[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    rng = np.random.default_rng(0)
    ctrl = np.repeat(rng.uniform(-2, 2, (steps, model.nu)), SUBSTEPS, axis=0)[None]

    def run() -> float:
        t0 = time.perf_counter()
        rollout.rollout(model, data, state, ctrl)
        return steps / (time.perf_counter() - t0)

    return run


def two_bare_loops(steps: int) -> Callable[[], float]:
    """Env steps/s (summed) of two bare loops at once, one per core (`mujoco.rollout` on 2 threads,
    each thread its own data and trajectory): what this machine's cores give two independent physics
    loops at this moment, the bound for any 2-thread row."""
    import mujoco
    from mujoco import rollout

    import piste
    from piste import _native

    model = mujoco.MjModel.from_xml_string(_native.Arena(str(piste.sport_path("foil"))).xml)
    datas = [mujoco.MjData(model) for _ in range(2)]
    size = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    state = np.zeros((2, size))
    for s in state:
        mujoco.mj_getState(model, datas[0], s, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    rng = np.random.default_rng(0)
    ctrl = np.stack([np.repeat(rng.uniform(-2, 2, (steps, model.nu)), SUBSTEPS, axis=0) for _ in range(2)])

    def run() -> float:
        t0 = time.perf_counter()
        rollout.rollout(model, datas, state, ctrl, chunk_size=1)
        return 2 * steps / (time.perf_counter() - t0)

    return run


def _vec_rate(env: Any, steps: int, n: int) -> Callable[[], float]:
    acts = np.random.default_rng(1).uniform(-2, 2, (steps, n, 10)).astype(np.float32)
    env.reset()

    def run() -> float:
        t0 = time.perf_counter()
        for a in acts:
            env.step(a)
        return steps * n / (time.perf_counter() - t0)

    return run


def _engine_rate(
    n: int, threads: int, steps: int, sport: str = "foil", random_init: float = 0.0
) -> Callable[[], float]:
    """Env steps/s of the Rust batch of `n` envs of `sport`, the built-in random player on both sides."""
    import piste
    from piste import _native

    e = _native.Engine(str(piste.sport_path(sport)), n, threads, [], random_init, "random", "random")
    e.reset(0)
    rounds = max(1, steps // n)

    def run() -> float:
        t0 = time.perf_counter()
        for _ in range(rounds):
            e.step()
        return rounds * n / (time.perf_counter() - t0)

    return run


def physics_table(rounds: int, steps: int) -> None:
    import piste

    configs = {
        "ceiling: bare mj_step loop (mujoco.rollout, 1 thread)": bare_loop(steps),
        "make_vec_env 16 envs, 2 threads, random opponent": _vec_rate(
            piste.make_vec_env(16, 2, opponent="random", seed=0), steps // 16, 16
        ),
        "make_vec_env 1 env, random opponent": _vec_rate(piste.make_vec_env(1, 1, opponent="random", seed=0), steps, 1),
        "Rust batch of 64, 1 thread (random play)": _engine_rate(64, 1, steps),
        "Rust batch of 64, 2 threads (random play)": _engine_rate(64, 2, steps),
        "machine: 2 bare loops at once (mujoco.rollout, 2 threads)": two_bare_loops(steps),
    }
    m = _rounds(configs, rounds)
    n = list(configs)
    print(
        f"physics rows (foil, {SUBSTEPS} physics steps per env step); median of {rounds} interleaved rounds of ~{steps} env steps"
    )
    print(f"{'configuration':<58} {'env steps/s':>12} {'ratio':>8}  {'of':<18} goal")
    rows = [
        (0, None, "", ""),
        (1, 0, "the ceiling", ">= 1.6x"),
        (2, 0, "the ceiling", ">= 0.9x"),
        (3, None, "", ""),
        (4, 3, "1 thread", ">= 1.8x"),
        # The bound of both 2-thread rows as the cores are now (other work on the machine included).
        (5, 0, "the ceiling", "(the 2-thread bound)"),
    ]
    for i, base, of, goal in rows:
        ratio = "" if base is None else f"{m[n[i]] / m[n[base]]:.2f}x"
        print(f"{n[i]:<58} {m[n[i]]:>12.0f} {ratio:>8}  {of:<18} {goal}")
    print()


class ZeroEnv:
    """A VecEnv with piste's spaces that costs nothing: constant arrays, an episode end every 300 steps
    (so SB3's episode bookkeeping runs as it does on piste). With `work_us`, each step instead sweeps
    a buffer of the size of 8 envs' physics data (1.2 MB) for that long: the control for what any env
    that does real work on the learner's core costs the rest of SB3's loop."""

    def __new__(cls, n: int, work_us: int = 0) -> Any:
        from stable_baselines3.common.vec_env.base_vec_env import VecEnv

        from piste import _native
        from piste.arguments import action_space, observation_space
        from piste.shipped import sport_path

        sweep = np.zeros(150_000)
        # Foil's sizes, as its engine reports them.
        foil = _native.Engine(str(sport_path("foil")), 1, 1, [], 0.0, "learner", "learner")
        obs_size, action_bounds = foil.obs_size, foil.action_bounds

        class _Zero(VecEnv):
            def __init__(self) -> None:
                super().__init__(n, observation_space(obs_size), action_space(action_bounds))
                self._obs = np.zeros((n, obs_size), np.float32)
                self._rew = np.zeros(n, np.float32)
                self._t = 0

            def reset(self):
                return self._obs

            def step_async(self, actions) -> None:
                self._t += 1

            def step_wait(self):
                t0 = time.perf_counter_ns()
                while time.perf_counter_ns() - t0 < work_us * 1000:
                    np.add(sweep, 1.0, out=sweep)
                done = np.full(n, self._t % 300 == 0)
                infos = [
                    {"episode": {"r": 0.0, "l": 300}, "terminal_observation": self._obs[0]} if d else {} for d in done
                ]
                return self._obs, self._rew, done, infos

            def close(self) -> None:
                pass

            def get_attr(self, attr_name, indices=None):
                return [None] * n

            def set_attr(self, attr_name, value, indices=None) -> None:
                pass

            def env_method(self, method_name, *a, indices=None, **k):
                return [None] * n

            def env_is_wrapped(self, wrapper_class, indices=None):
                return [False] * n

        return _Zero()


def _rollout_clock() -> Any:
    """An SB3 callback summing the seconds spent collecting rollouts (`rollout_s`); the rest of a
    `learn` is the updates."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Clock(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.rollout_s, self._t0 = 0.0, 0.0

        def _on_rollout_start(self) -> None:
            self._t0 = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.rollout_s += time.perf_counter() - self._t0

        def _on_step(self) -> bool:
            return True

    return Clock()


def _ppo(env: Any, steps: int, phases: dict[str, float] | None = None) -> Callable[[], float]:
    """Env steps/s of PPO with the paper's hyperparameters (n_steps 256, batch 64, 10 epochs,
    networks (128, 64) tanh) learning `steps` steps; `phases` receives seconds per phase."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnvWrapper

    torch.set_num_threads(1)

    class Timed(VecEnvWrapper):
        def __init__(self, venv: Any) -> None:
            super().__init__(venv)
            self.env_s = 0.0

        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            t0 = time.perf_counter()
            r = self.venv.step_wait()
            self.env_s += time.perf_counter() - t0
            return r

    venv = Timed(env) if phases is not None else env
    kwargs: dict[str, Any] = dict(
        n_steps=256,
        batch_size=64,
        n_epochs=10,
        gamma=0.99,
        gae_lambda=0.95,
        seed=0,
        device="cpu",
        verbose=0,
        policy_kwargs={"net_arch": {"pi": [128, 64], "vf": [128, 64]}, "activation_fn": torch.nn.Tanh},
    )

    def run() -> float:
        model = PPO("MlpPolicy", venv, **kwargs)
        clock = _rollout_clock()
        t0 = time.perf_counter()
        model.learn(total_timesteps=steps, callback=clock)
        total = time.perf_counter() - t0
        if phases is not None:
            env_s, venv.env_s = venv.env_s, 0.0
            for k, v in (
                ("env step", env_s),
                ("rest of collect_rollouts", clock.rollout_s - env_s),
                ("train", total - clock.rollout_s),
                ("total", total),
            ):
                phases[k] = phases.get(k, 0.0) + v
        return model.num_timesteps / total

    return run


def ppo_table(rounds: int, steps: int) -> None:
    import piste

    n = 8
    phases: dict[str, dict[str, float]] = {"zero-cost env": {}, "threads 1": {}, "threads 2": {}, "control": {}}
    configs = {
        "PPO on a zero-cost env (same spaces)": _ppo(ZeroEnv(n), steps, phases["zero-cost env"]),
        "control: the zero-cost env sweeping memory 700 us a step": _ppo(ZeroEnv(n, 700), steps, phases["control"]),
        "PPO on make_vec_env 8 envs, threads 1": _ppo(piste.make_vec_env(n, 1, seed=0), steps, phases["threads 1"]),
        "PPO on make_vec_env 8 envs, threads 2": _ppo(piste.make_vec_env(n, 2, seed=0), steps, phases["threads 2"]),
    }
    m = _rounds(configs, rounds)
    names = list(configs)
    print(
        f"SB3 PPO end to end, the paper's hyperparameters (8 envs, n_steps 256, batch 64, 10 epochs, (128, 64) tanh, "
        f"torch 1 thread), {steps} steps a run; median of {rounds} interleaved rounds"
    )
    print(f"{'configuration':<58} {'steps/s':>12} {'ratio':>8}  goal")
    for i, name in enumerate(names):
        ratio = "" if i == 0 else f"{m[name] / m[names[0]]:.2f}x"
        print(f"{name:<58} {m[name]:>12.0f} {ratio:>8}  {'>= 0.93x (the better)' if i > 1 else ''}")
    total_steps = rounds * (steps // (n * 256) + (steps % (n * 256) > 0)) * n * 256
    us = {t: {k: v / total_steps * 1e6 for k, v in ph.items()} for t, ph in phases.items()}
    for t, ph in us.items():
        print(f"  us per env step, {t}: " + "  ".join(f"{k} {v:.1f}" for k, v in ph.items()))
    # A synchronous loop waits for the env: with the env's step on the learner's core, the best ratio
    # is the zero-cost loop's time over that time plus the env step. What an env adds beyond its step is
    # the difference of the other phases; the control shows what any env whose step does real work on
    # the learner's core adds to them (its caches are the learner's).
    zero = us["zero-cost env"]
    for t in ("control", "threads 1", "threads 2"):
        bound = zero["total"] / (zero["total"] + us[t]["env step"])
        extra = us[t]["rest of collect_rollouts"] - zero["rest of collect_rollouts"]
        print(
            f"  {t}: env step {us[t]['env step']:.1f} us = {us[t]['env step'] / us[t]['total']:.1%} of the loop; "
            f"zero-cost loop + this env step = {bound:.2f}x; extra in the rest of the rollout {extra:+.1f} us; "
            f"train (torch) {us[t]['train'] / us[t]['total']:.0%} of the loop"
        )
    print()


def sizes_table(rounds: int, steps: int) -> None:
    """Where the second core goes with the batch size: the engine alone (random play on both sides, no
    Python between steps) on 1 and 2 threads, against one bare loop and two bare loops at once."""
    configs: dict[str, Callable[[], float]] = {
        "bare mj_step loop, 1 thread": bare_loop(steps),
        "2 bare loops at once": two_bare_loops(steps),
    }
    sizes = (4, 16, 64, 1024)
    for n in sizes:
        for t in (1, 2):
            configs[f"engine, {n} envs, {t} thread{'s' if t > 1 else ''}"] = _engine_rate(n, t, max(2 * steps, 8 * n))
    m = _rounds(configs, rounds)
    bare, two = m["bare mj_step loop, 1 thread"], m["2 bare loops at once"]
    print(f"the engine alone by batch size (random play); median of {rounds} interleaved rounds")
    print(f"{'configuration':<40} {'env steps/s':>12} {'of 1 bare':>10} {'2T / 1T':>8} {'of 2 bare':>10}")
    print(f"{'bare mj_step loop, 1 thread':<40} {bare:>12.0f}")
    print(f"{'2 bare loops at once':<40} {two:>12.0f} {two / bare:>9.2f}x")
    for n in sizes:
        one, both = m[f"engine, {n} envs, 1 thread"], m[f"engine, {n} envs, 2 threads"]
        print(f"{f'engine, {n} envs, 1 thread':<40} {one:>12.0f} {one / bare:>9.2f}x")
        print(
            f"{f'engine, {n} envs, 2 threads':<40} {both:>12.0f} {both / bare:>9.2f}x {both / one:>7.2f}x {both / two:>9.2f}x"
        )
    print()


def pauses_table(rounds: int, steps: int) -> None:
    """A learner that computes between steps (as SB3's rollout does, about 1 ms for 8 envs): the time of
    the step alone, on 1 and 2 threads, after a pause of 0, 1 and 3 ms of busy work on the calling
    thread. The longer the pause, the longer the engine's second worker has been asleep when the step
    begins, and the less of the step it takes: where a synchronous learner's second core goes."""
    import piste

    n = 8
    acts = np.random.default_rng(1).uniform(-2, 2, (steps, n, 10)).astype(np.float32)
    envs = {t: piste.make_vec_env(n, t, opponent="random", seed=0) for t in (1, 2)}

    def timed(t: int, pause_us: int) -> Callable[[], float]:
        env = envs[t]

        def run() -> float:
            env.seed(0)
            env.reset()
            in_step = 0
            for a in acts:
                t0 = time.perf_counter_ns()
                while time.perf_counter_ns() - t0 < pause_us * 1000:
                    pass
                t1 = time.perf_counter_ns()
                env.step(a)
                in_step += time.perf_counter_ns() - t1
            # (a rate, so that _rounds' medians compare like the other tables')
            return steps * 1e9 / in_step

        return run

    pauses = (0, 1000, 3000)
    configs = {f"{t} {p}": timed(t, p) for p in pauses for t in (1, 2)}
    m = _rounds(configs, rounds)
    print(f"a learner's pause between steps, {n} envs, random opponent; median of {rounds} interleaved rounds")
    print(f"{'pause before each step':<28} {'us a step, 1 thread':>20} {'2 threads':>10} {'2T / 1T':>8}")
    for p in pauses:
        one, two = m[f"1 {p}"], m[f"2 {p}"]
        print(f"{f'{p} us':<28} {1e6 / one:>20.0f} {1e6 / two:>10.0f} {two / one:>7.2f}x")
    print()


def dac_table(rounds: int, n_steps: int) -> None:
    """piste's DAC (the authors' configuration: 4 options, (64, 64) ReLU bodies, 5 epochs on each of its
    two MDPs) against SB3's PPO (the paper's hyperparameters: (128, 64) tanh, 10 epochs) training on the
    same env with the same rollout (8 envs x `n_steps`, minibatches of 64, torch on one thread): each
    run is one `learn` of one rollout and its update, timed from `learn`'s call to its return. Both
    take the same number of gradient steps per rollout (PPO 10 epochs, DAC 2 x 5)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure

    import piste
    from piste.dac import DAC

    torch.set_num_threads(1)
    n = 8
    env = piste.make_vec_env(n, 1, seed=0)
    ppo_kwargs: dict[str, Any] = dict(
        n_steps=n_steps,
        batch_size=64,
        n_epochs=10,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": {"pi": [128, 64], "vf": [128, 64]}, "activation_fn": torch.nn.Tanh},
    )
    phases: dict[str, list[tuple[float, float]]] = {"PPO": [], "DAC": []}

    def timed(name: str, make: Callable[[], Any]) -> Callable[[], float]:
        def run() -> float:
            model = make()
            model.set_logger(configure(None, []))
            clock = _rollout_clock()
            t0 = time.perf_counter()
            model.learn(n * n_steps, callback=clock)
            total = time.perf_counter() - t0
            phases[name].append((clock.rollout_s, total - clock.rollout_s))
            return model.num_timesteps / total

        return run

    configs = {
        "PPO": timed("PPO", lambda: PPO("MlpPolicy", env, **ppo_kwargs)),
        "DAC": timed("DAC", lambda: DAC("MlpPolicy", env, n_steps=n_steps, batch_size=64, seed=0, device="cpu")),
    }
    m = _rounds(configs, rounds)
    env.close()
    print(
        f"DAC against PPO, same env (foil, make_vec_env 8 envs, threads 1) and rollout ({n} envs x n_steps {n_steps}, "
        f"batch 64), torch 1 thread, one rollout and its update a run; median of {rounds} interleaved rounds"
    )
    print(f"{'configuration':<58} {'steps/s':>12} {'ratio':>8}  goal")
    rows = {
        "PPO": "SB3 PPO, (128, 64) tanh, 10 epochs",
        "DAC": "piste DAC, 4 options, (64, 64) ReLU, 5 epochs x 2 MDPs",
    }
    for name, label in rows.items():
        ratio = "" if name == "PPO" else f"{m[name] / m['PPO']:.2f}x"
        print(f"{label:<58} {m[name]:>12.0f} {ratio:>8}  {'>= 0.8x' if name == 'DAC' else ''}")
    for name, ph in phases.items():
        rollout, update = (statistics.median(p[i] for p in ph) * 1e6 / (n * n_steps) for i in (0, 1))
        print(f"  us per env step, {name}: rollout {rollout:.0f} (env step included), update {update:.0f}")
    print()
