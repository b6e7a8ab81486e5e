"""`make bench`, Python part: piste against the ceiling of bare physics and against the peers a user
would pick instead, measured side by side in one run. Every configuration runs in interleaved rounds (so machine noise hits them alike);
each figure is the median over the rounds and each ratio is taken within this run.

Run from the repository root: `python -m bench [--quick] [--only goals,ppo,...]`."""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np


def _rate(step: Callable[[np.ndarray], object], actions: np.ndarray) -> float:
    start = time.perf_counter()
    for a in actions:
        step(a)
    return len(actions) * actions.shape[1] / (time.perf_counter() - start)


def shm_table(rounds: int, steps: int) -> None:
    """piste serve + piste.envs.shm.connect against the in-process engine: the transport's round trip
    (each step's time minus the engine's own step time, which the engine reports), VecEnv throughput,
    and two learner processes in lockstep against in-process self-play."""
    import subprocess
    import sys
    import textwrap
    import uuid

    import piste
    from piste import _native
    from piste.envs.shm import connect
    from piste.serve import engine_binary

    foil = str(piste.sport_path("foil"))
    started: list[subprocess.Popen] = []

    def serve(n: int, threads: int, left: str, right: str) -> str:
        name = f"bench-{uuid.uuid4().hex[:8]}"
        started.append(
            subprocess.Popen(
                [
                    engine_binary(),
                    "--rules",
                    foil,
                    "--name",
                    name,
                    "--n-envs",
                    str(n),
                    "--threads",
                    str(threads),
                    "--left",
                    left,
                    "--right",
                    right,
                    "--attach-timeout",
                    "60",
                ],
                stderr=subprocess.DEVNULL,
            )
        )
        return name

    try:
        print(
            f"shared memory (piste serve + piste.envs.shm.connect); medians of {rounds} interleaved rounds of {steps} steps"
        )
        print(f"{'round trip, transport alone (engine step excluded)':<52} {'p50 us':>10} {'p99 us':>10}")
        for n in (1, 64):
            env = connect(serve(n, 1, "learner", "stationary"), timeout=30)
            env.reset()
            client = env._client
            a = np.zeros((n, 10), np.float32)
            lat = []
            for _ in range(rounds * steps):
                t0 = time.perf_counter_ns()
                env.step(a)
                lat.append((time.perf_counter_ns() - t0 - client.last_engine_ns) / 1000)
            env.close()
            q = np.percentile(lat, [50, 99])
            print(f"{f'{n} envs':<52} {q[0]:>10.1f} {q[1]:>10.1f}")

        n, threads = 16, 2
        rng = np.random.default_rng(0)
        acts = rng.uniform(-2, 2, size=(steps, n, 10)).astype(np.float32)
        shm = connect(serve(n, threads, "learner", "stationary"), timeout=30)
        local = piste.make_vec_env(n, threads, rules="foil", opponent="stationary", seed=0)
        from stable_baselines3.common.vec_env import SubprocVecEnv

        from bench.peer import PeerFoilEnv

        peer = SubprocVecEnv([PeerFoilEnv for _ in range(2)], start_method="forkserver")
        shm.reset()
        local.reset()
        peer.reset()
        res: dict[str, list[float]] = {"connect() VecEnv": [], "in-process VecEnv": [], "peer": []}
        for _ in range(rounds):
            res["connect() VecEnv"].append(_rate(shm.step, acts))
            res["in-process VecEnv"].append(_rate(local.step, acts))
            res["peer"].append(_rate(peer.step, acts[:, :2]))
        shm.close()
        peer.close()
        m = {k: statistics.median(v) for k, v in res.items()}
        print(f"{f'VecEnv throughput, {n} envs, {threads} threads':<52} {'steps/s':>10} {'ratio':>10}  goal")
        print(f"{'in-process VecEnv':<52} {m['in-process VecEnv']:>10.0f}")
        print(
            f"{'connect() VecEnv':<52} {m['connect() VecEnv']:>10.0f} {m['connect() VecEnv'] / m['in-process VecEnv']:>9.2f}x  >= 0.9x"
        )
        print(
            f"{'peer: MujocoEnv in SubprocVecEnv, 2 workers':<52} {m['peer']:>10.0f} {m['connect() VecEnv'] / m['peer']:>9.2f}x  (connect() is; goal >= 5x)"
        )

        learner = textwrap.dedent("""
            import sys, time, numpy as np
            from piste.envs.shm import connect
            name, side, n, steps = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
            env = connect(name, side=side, timeout=30)
            env.reset()
            a = np.zeros((n, 10), np.float32)
            t0 = time.perf_counter()
            for _ in range(steps):
                env.step(a)
            print(n * steps / (time.perf_counter() - t0))
        """)
        total = rounds * steps
        name = serve(n, threads, "learner", "learner")
        ps = [
            subprocess.Popen(
                [sys.executable, "-c", learner, name, side, str(n), str(total)], stdout=subprocess.PIPE, text=True
            )
            for side in ("left", "right")
        ]
        lockstep = min(float(p.communicate(timeout=600)[0]) for p in ps)
        engine = _native.Engine(foil, n, threads, [], 0.0, "learner", "learner")
        engine.reset(0)
        z = np.zeros((n, 10), np.float32)
        t1 = time.perf_counter()
        for _ in range(total):
            engine.step(z, z)
        selfplay = n * total / (time.perf_counter() - t1)
        print(f"{f'self-play, {n} envs, {threads} threads':<52} {'steps/s':>10} {'ratio':>10}")
        print(f"{'in-process self-play (one process, both sides)':<52} {selfplay:>10.0f}")
        print(f"{'two learner processes in lockstep':<52} {lockstep:>10.0f} {lockstep / selfplay:>9.2f}x")
        print()
    finally:
        for p in started:
            p.terminate()
            p.wait(10)


def self_play_table(rounds: int, steps: int) -> None:
    """A checkpoint opponent evaluated in the engine, against the same checkpoint called through SB3's
    `predict` once per step (the usual way to play an earlier model)."""
    import tempfile
    from pathlib import Path

    from stable_baselines3 import PPO

    import piste
    from piste.players.actor import export_actor

    n, threads = 16, 2
    with tempfile.TemporaryDirectory() as tmp:
        probe = piste.make_vec_env(1, 1, rules="foil", opponent="stationary", seed=0)
        model = PPO("MlpPolicy", probe, seed=0, device="cpu")
        probe.close()
        zip_path = Path(tmp) / "opponent.zip"
        model.save(zip_path)
        actor = export_actor(zip_path)

        def predict(obs: np.ndarray) -> np.ndarray:
            return model.predict(obs, deterministic=True)[0]

        configs = {
            "1 env: opponent via SB3 predict per step": piste.make_vec_env(
                1, 1, rules="foil", opponent=predict, seed=0
            ),
            "1 env: opponent in the engine (exported actor)": piste.make_vec_env(
                1, 1, rules="foil", opponent=str(actor), seed=0
            ),
            "1 env: stationary opponent (no network: the bound)": piste.make_vec_env(
                1, 1, rules="foil", opponent="stationary", seed=0
            ),
            f"{n} envs: opponent via SB3 predict per step (batched)": piste.make_vec_env(
                n, threads, rules="foil", opponent=predict, seed=0
            ),
            f"{n} envs: opponent in the engine (exported actor)": piste.make_vec_env(
                n, threads, rules="foil", opponent=str(actor), seed=0
            ),
            f"{n} envs: stationary opponent (no network: the bound)": piste.make_vec_env(
                n, threads, rules="foil", opponent="stationary", seed=0
            ),
        }
        rng = np.random.default_rng(1)
        acts = {
            1: rng.uniform(-2, 2, size=(steps * 4, 1, 10)).astype(np.float32),
            n: rng.uniform(-2, 2, size=(steps, n, 10)).astype(np.float32),
        }
        from bench.goals import bare_loop, two_bare_loops

        # The physics alone, with no rules and no network: no opponent in any engine can beat these.
        bounds = {
            "1 env: bare mj_step loop, 1 thread (the physics alone)": bare_loop(steps * 4),
            f"{n} envs: 2 bare loops at once (the physics alone, 2 cores)": two_bare_loops(steps * n // 2),
        }
        results: dict[str, list[float]] = {k: [] for k in [*configs, *bounds]}
        for env in configs.values():
            env.reset()
        for _ in range(rounds):
            for name, env in configs.items():
                results[name].append(_rate(env.step, acts[env.num_envs]))
            for name, run in bounds.items():
                results[name].append(run())
        med = {k: statistics.median(v) for k, v in results.items()}
    names = list(configs)
    print(
        f"self-play against a PPO checkpoint (default MlpPolicy, {threads} threads for {n} envs, torch 1 thread); median of {rounds} interleaved rounds"
    )
    print(f"{'configuration':<60} {'env steps/s':>12} {'ratio':>8}  goal")
    # Each ratio is over the predict row of its size; the stationary row is what any opponent costing
    # nothing would reach, the most an in-engine network could give on this machine.
    for i, name in enumerate(names):
        ratio = "" if i % 3 == 0 else f"{med[name] / med[names[i - i % 3]]:.2f}x"
        print(f"{name:<60} {med[name]:>12.0f} {ratio:>8}  {['', '>= 10x', '', '', '>= 5x', ''][i]}")
    for name, base in zip(bounds, (names[0], names[3])):
        print(f"{name:<60} {med[name]:>12.0f} {med[name] / med[base]:>7.2f}x  (the most any opponent can reach)")
    print()


def render_table(rounds: int, frames: int) -> None:
    """Video rendering: piste's frames (scoring-box overlay included) and a whole `render_replay` to
    MP4 (re-simulation, hash checks and encoding included) against a bare `mujoco.Renderer` loop that
    draws the same poses from the same camera at the same size."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    from piste.envs.render import import_mujoco, offscreen_renderer
    from piste.media import video

    tmp = Path(tempfile.mkdtemp(prefix="piste-bench-"))
    subprocess.run(
        [
            sys.executable,
            "-m",
            "piste.cli",
            "simulate",
            "--left",
            "lunge",
            "--right",
            "random",
            "--episodes",
            "1",
            "--seed",
            "3",
            "--set",
            "extra_steps=600",
            "--record",
            str(tmp),
        ],
        check=True,
        capture_output=True,
    )
    replay = tmp / "match_000000.replay"
    from piste.media.clips import CLIP_SIZE as size

    pb = video.load_playback(replay, max_frames=frames)
    n = pb.frames
    mujoco = import_mujoco()
    model = mujoco.MjModel.from_xml_string(pb.model_xml)
    data = mujoco.MjData(model)
    bare_renderer = offscreen_renderer(mujoco, model, *size)

    def bare() -> None:
        for q in pb.qpos:
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            bare_renderer.update_scene(data, camera="side")
            bare_renderer.render()

    def piste_frames() -> None:
        for _ in video.frames(pb, "side", size):
            pass

    def piste_mp4() -> None:
        video.render_replay(replay, tmp / "bench.mp4", size=size, max_steps=n - 1, overwrite=True)

    configs = {
        "bare mujoco.Renderer loop (the ceiling)": bare,
        "piste video.frames (overlay drawn)": piste_frames,
        "piste render_replay to MP4 (re-simulate, draw, encode)": piste_mp4,
    }
    results: dict[str, list[float]] = {k: [] for k in configs}
    for _ in range(rounds):
        for name, run in configs.items():
            t0 = time.perf_counter()
            run()
            results[name].append(n / (time.perf_counter() - t0))
    bare_renderer.close()
    med = {k: statistics.median(v) for k, v in results.items()}
    ceiling = med[next(iter(configs))]
    print(
        f"video rendering ({size[0]}x{size[1]}, side camera, {n} frames of one replay, MUJOCO_GL="
        f"{__import__('os').environ.get('MUJOCO_GL')}); median of {rounds} interleaved rounds"
    )
    print(f"{'configuration':<60} {'frames/s':>10} {'ratio':>8}")
    for name in configs:
        print(f"{name:<60} {med[name]:>10.1f} {med[name] / ceiling:>7.2f}x")
    print()


TABLES = ("goals", "sumo", "sizes", "pauses", "self_play", "ppo", "dac", "peers", "shm", "render")


def main() -> None:
    p = argparse.ArgumentParser(prog="python -m bench")
    p.add_argument("--quick", action="store_true", help="short runs (a smoke test, not a measurement)")
    p.add_argument("--only", default=",".join(TABLES), help=f"tables to run, comma-separated, of {', '.join(TABLES)}")
    args = p.parse_args()
    import torch

    # As piste's runner trains: torch on one thread, so SB3's predict does not fight the engine's
    # threads for the two cores.
    torch.set_num_threads(1)
    only = set(args.only.split(","))
    if only - set(TABLES):
        p.error(f"unknown tables {sorted(only - set(TABLES))}; the tables are {', '.join(TABLES)}")
    rounds, steps = (2, 50) if args.quick else (5, 400)
    from bench.goals import dac_table, pauses_table, physics_table, ppo_table, sizes_table
    from bench.peers import peers_table
    from bench.sumo import sumo_table

    if "goals" in only:
        physics_table(3 if args.quick else 7, 400 if args.quick else 3200)
    if "sumo" in only:
        sumo_table(3 if args.quick else 7, 200 if args.quick else 2000)
    if "sizes" in only:
        sizes_table(3 if args.quick else 5, 400 if args.quick else 3200)
    if "pauses" in only:
        pauses_table(3 if args.quick else 5, 60 if args.quick else 600)
    if "self_play" in only:
        self_play_table(rounds if args.quick else 5, steps if args.quick else 100)
    if "ppo" in only:
        ppo_table(1 if args.quick else 5, 2048)
    if "dac" in only:
        dac_table(1 if args.quick else 5, 16 if args.quick else 128)
    if "peers" in only:
        peers_table(2 if args.quick else 3, 320 if args.quick else 1600)
    if "shm" in only:
        shm_table(rounds, steps)
    if "render" in only:
        render_table(3 if args.quick else 5, 60 if args.quick else 200)


if __name__ == "__main__":
    main()
