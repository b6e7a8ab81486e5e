"""Table 3's pipeline on the paper's reference env itself: its train and test modes re-implemented
around its `FencerEnv`, loaded at run time from a folder given on the command line (piste holds no
copy of it), so that piste's numbers on the reference protocol can be set beside the env that made
the paper's.

    python studies/authors/reference_env.py train --reference DIR --out RUN/step1 --seed 0
    python studies/authors/reference_env.py train --reference DIR --out RUN/step2 --seed 0 \\
        --second-model RUN/step1/models/PPO_2100000.zip
    python studies/authors/reference_env.py test --reference DIR --model RUN/step2/models/PPO_2100000.zip \\
        --second-model RUN/step1/models/PPO_2100000.zip --episodes 1000 --out RUN/table3.json

DIR holds the reference's `fencer.py` and a `load_env.py` beside it that builds the env outside its
Gymnasium fork (`load_env.make(**FencerEnv keywords)`). What the train mode does, as the reference's
training script does it: one env; PPO with SB3's defaults and ReLU (64, 128, 64) networks for the
policy and the value function; `learn` in blocks of 100k steps with the learning rate set once per
block from the progress k/20 (3e-4 rising to 1e-3 over the first quarter, then falling to 5e-5; the
schedule's code is not published, so between its points the rate follows a geometric curve, as
piste's `lr_interpolation = "exponential"` does); after every block from the second on, 100
deterministic evaluation episodes in the same env (so the env's step counter, which places the
stationary stage's end and the self-play refreshes, counts them too); a checkpoint per block in the
env's `save_model_dir`, which holds nothing else (the self-play opponent is its newest file); the
loop ends once it has passed 2M steps. With `--second-model` the env plays the stationary opponent
for 500k steps, then that model, frozen. The env's own rolling window (its last 100 finished
episodes, logged every 1,000 steps) goes to `curve.jsonl`, the evaluation after each block to
`evaluations.csv`. Like the reference's loop, a stopped run cannot be continued: start it again.

The test mode plays `--episodes` episodes in one env with the start noise on (after the env's first
50k steps, added in place at every reset), the agent sampling and the opponent deterministic, an
episode cut once more than 500 steps have run; it counts each episode's outcome from the env's game
status (the reference counts none), in piste's evaluation layout (`piste eval --json`: win, lose,
draw, foul_by_a, foul_by_b, foul_by_both, timeout, and foul_as_loss) from the agent's view: an episode
cut while undecided counts as a timeout, and `undecided_at_cut` says how many did. Counts go to
`--out` as JSON, in all and by blocks of 100 episodes.

Seeds: the reference seeds nothing; here PPO and the env take `--seed`, so a run can be repeated.
"""

from __future__ import annotations

import argparse
import csv
import importlib
import json
import math
import sys
import types
from pathlib import Path
from typing import Any

BLOCK_STEPS = 100_000
MAX_STEPS = 2_000_000
FIRST_STAGE = 500_000
SELF_PLAY_REFRESH = 100_000
EVAL_EPISODES = 100
EPISODE_CUT = 500
POINTS = [(0.0, 3e-4), (0.25, 1e-3), (1.0, 5e-5)]
OUTCOMES = {0: "undecided", 1: "win", 2: "lose", 3: "draw", 4: "foul", 5: "timeout"}


def rate_at(f: float) -> float:
    """The learning rate at progress f: geometric between the schedule's points, flat outside."""
    if f <= POINTS[0][0]:
        return POINTS[0][1]
    for (f0, r0), (f1, r1) in zip(POINTS, POINTS[1:]):
        if f <= f1:
            return float(r0 * (r1 / r0) ** ((f - f0) / (f1 - f0)))
    return POINTS[-1][1]


def load_reference(folder: Path, curve: Path | None = None) -> types.ModuleType:
    """The reference's `load_env` module from `folder`; its env's rolling-window log is appended to
    `curve` as JSON lines, as it comes (a run stopped early keeps what it logged)."""
    if not (folder / "load_env.py").is_file() or not (folder / "fencer.py").is_file():
        sys.exit(f"error: {folder}: no load_env.py and fencer.py there (the folder of the reference env)")
    sys.path.insert(0, str(folder))
    module = importlib.import_module("load_env")

    # The env logs its window through wandb; load_env stubs wandb, and this keeps what it logs.
    def log(row: dict[str, Any]) -> None:
        if curve is not None:
            with open(curve, "a") as f:
                f.write(json.dumps({k: float(v) for k, v in row.items()}) + "\n")

    setattr(sys.modules["wandb"], "log", log)  # noqa: B010 (a stub module, typed without it)
    return module


#: The counts in piste's evaluation layout (`piste eval --json`), from the agent's (A's) view: the
#: reference's own outcome names mapped onto it, an episode undecided at the cut counted as a timeout
#: (as piste's reference protocol counts it; `undecided_at_cut` says how many).
COUNT_NAMES = ("win", "lose", "draw", "foul_by_a", "foul_by_b", "foul_by_both", "timeout")
AS_PISTE = {"foul_by_agent": "foul_by_a", "foul_by_opponent": "foul_by_b", "undecided": "timeout"}
BLOCK_EPISODES = 100


def counts(outcomes: list[str]) -> dict[str, int]:
    c = dict.fromkeys(COUNT_NAMES, 0)
    for o in outcomes:
        c[AS_PISTE.get(o, o)] += 1
    return c


def foul_as_loss(c: dict[str, int]) -> dict[str, int]:
    """A foul counted as a loss for the fouler, as piste's evaluations count it."""
    return {
        "win": c["win"] + c["foul_by_b"],
        "lose": c["lose"] + c["foul_by_a"],
        "draw": c["draw"] + c["foul_by_both"],
        "timeout": c["timeout"],
    }


def _outcome(env: Any) -> str:
    status = OUTCOMES[int(env.GAME_STATUS.status)]
    if status == "foul":
        both = all(env.GAME_STATUS.foul_list)
        return "foul_by_both" if both else ("foul_by_agent" if env.GAME_STATUS.foul_list[0] else "foul_by_opponent")
    return status


def train(args: argparse.Namespace) -> None:
    import torch
    from stable_baselines3 import PPO
    from torch import nn

    out = Path(args.out)
    models = out / "models"
    if models.exists() and any(models.iterdir()):
        sys.exit(f"error: {models} is not empty; the env's self-play opponent would be read from it")
    models.mkdir(parents=True, exist_ok=True)
    load_env = load_reference(Path(args.reference), out / "curve.jsonl")
    scale = args.steps_scale
    kw: dict[str, Any] = dict(
        first_state_step=max(1, round(FIRST_STAGE * scale)),
        wandb_log=True,
        save_model_dir=str(models),
        time_limit=600,
        method=PPO,
    )
    if args.second_model:
        kw.update(second_state_method="manual", second_state_model=args.second_model)
    else:
        kw.update(alter_state_step=max(1, round(SELF_PLAY_REFRESH * scale)))
    env = load_env.make(**kw)
    env.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    state = {"progress": 0.0}
    model = PPO(
        "MlpPolicy",
        env,
        learning_rate=lambda _: rate_at(state["progress"]),
        policy_kwargs=dict(activation_fn=nn.ReLU, net_arch=dict(pi=[64, 128, 64], vf=[64, 128, 64])),
        device="cpu",
        seed=args.seed,
        verbose=0,
    )
    total_blocks = MAX_STEPS / BLOCK_STEPS
    block = max(1, round(BLOCK_STEPS * scale))
    with open(out / "evaluations.csv", "w", newline="") as f:
        evals = csv.writer(f)
        evals.writerow(["block", "steps", "avg_reward", "win", "avg_steps"])
        iters = 0
        while True:
            iters += 1
            state["progress"] = iters / total_blocks
            model.learn(total_timesteps=block, reset_num_timesteps=False)
            model.save(models / f"PPO_{block * iters}")
            if iters >= 2:
                rew, win, steps = evaluate_in_training(model, env, max(1, round(EVAL_EPISODES * min(1.0, scale * 10))))
                evals.writerow([iters, model.num_timesteps, rew, win, steps])
                f.flush()
            if block * iters > MAX_STEPS * scale:
                break
    print(f"trained {model.num_timesteps} steps; checkpoints in {models}")


def evaluate_in_training(model: Any, env: Any, episodes: int) -> tuple[float, float, float]:
    """The reference's evaluation after a block: deterministic episodes in the training env."""
    reward = win = steps_sum = 0.0
    for seed in range(episodes):
        env.seed(seed)
        obs = env.reset()[0]
        done, steps, info = False, 0, {}
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, done, _, info = env.step(action)
            steps += 1
            if steps > EPISODE_CUT:
                break
        if done:
            reward += info.get("reward", 0.0) / episodes
            win += info.get("win", 0.0) / episodes
        steps_sum += steps / episodes
    return reward, win, steps_sum


def test(args: argparse.Namespace) -> None:
    from stable_baselines3 import PPO

    load_env = load_reference(Path(args.reference))
    env = load_env.make(
        first_state_step=0,
        wandb_log=False,
        enable_random=True,
        save_model_dir=str(Path(args.model).parent),
        second_state_method="manual",
        second_state_model=args.second_model,
        time_limit=600,
        method=PPO,
    )
    env.seed(args.seed)
    model = PPO.load(args.model, env=env, device="cpu")
    model.set_random_seed(args.seed)
    outcomes: list[str] = []
    obs = env.reset()[0]
    steps = 0
    while len(outcomes) < args.episodes:
        steps += 1
        action, _ = model.predict(obs)
        obs, _, done, _, _ = env.step(action)
        if done or steps > EPISODE_CUT:
            outcomes.append(_outcome(env))
            steps = 0
            obs = env.reset()[0]
    blocks = [
        {"first": i, "counts": counts(outcomes[i : i + BLOCK_EPISODES])}
        for i in range(0, len(outcomes), BLOCK_EPISODES)
    ]
    total = counts(outcomes)
    result = {
        "protocol": "the reference env's test mode",
        "a": args.model,
        "b": args.second_model,
        "modes": {"a": "sampled", "b": "deterministic"},
        "episodes": len(outcomes),
        "seed": args.seed,
        "counts": total,
        "foul_as_loss": foul_as_loss(total),
        "undecided_at_cut": outcomes.count("undecided"),
        "blocks": blocks,
    }
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result["counts"]))


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="mode", required=True)
    t = sub.add_parser("train", help="one model as the reference's training script trains it")
    t.add_argument("--reference", required=True, help="the folder of the reference env (load_env.py, fencer.py)")
    t.add_argument("--out", required=True, help="a new folder for the run")
    t.add_argument("--second-model", help="Step 2: the frozen Step-1 model to play after the stationary stage")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--steps-scale", type=float, default=1.0, help="shrinks every step count (tests)")
    s = sub.add_parser("test", help="the reference's test mode, with its outcomes counted")
    s.add_argument("--reference", required=True)
    s.add_argument("--model", required=True, help="the agent (it samples its actions)")
    s.add_argument("--second-model", required=True, help="the opponent (deterministic)")
    s.add_argument("--episodes", type=int, default=1000)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True, help="the JSON file of the counts")
    args = p.parse_args(argv)
    if getattr(args, "steps_scale", 1.0) <= 0 or not math.isfinite(getattr(args, "steps_scale", 1.0)):
        sys.exit("error: --steps-scale must be a positive number")
    train(args) if args.mode == "train" else test(args)


if __name__ == "__main__":
    main()
