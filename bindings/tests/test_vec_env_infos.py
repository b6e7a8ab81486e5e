"""The infos a VecEnv step returns, key by key and value by value (types and key order included), against
a recording made by the straightforward builder they replaced: a faster way of building them must not
change one bit a user reads. Episode ends (touches and step-limit truncations, with
`terminal_observation`, `TimeLimit.truncated` and `episode`), opponent changes at reset, Python
opponents and the right side's view are all in the recording.

Regenerate the recording (only when the physics or the rules legitimately change, as the golden digests
then do): `python bindings/tests/test_vec_env_infos.py`.
"""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import piste

RECORDING = Path(__file__).parent / "fixtures" / "vec_env_infos.json.gz"


def still(obs: np.ndarray) -> np.ndarray:
    """A Python opponent that stands still (its name, `python:still`, is in the infos)."""
    return np.zeros((len(obs), 10), np.float32)


def exact(v: Any) -> Any:
    """`v` as JSON that tells apart every type and every bit: floats by their hex, arrays by dtype, shape
    and each element, dicts by their keys in order."""
    t = type(v).__name__
    if isinstance(v, dict):
        return [t, [[k, exact(x)] for k, x in v.items()]]
    if isinstance(v, (tuple, list)):
        return [t, [exact(x) for x in v]]
    if isinstance(v, np.ndarray):
        return [t, str(v.dtype), list(v.shape), [float(x).hex() for x in v.ravel()]]
    if isinstance(v, (float, np.floating)):
        return [t, float(v).hex()]
    if v is None or isinstance(v, (bool, int, str, np.integer, np.bool_)):
        return [t, v if not isinstance(v, (np.integer, np.bool_)) else v.item()]
    raise TypeError(f"no exact form for {t}")


def _actions(t: int, n: int) -> np.ndarray:
    return np.random.default_rng([5, t]).uniform(-2, 2, (n, 10)).astype(np.float32)


# Each case: how the env is made, and for each step (by number) an opponent change to make before it.
CASES: dict[str, dict[str, Any]] = {
    "lunge": {"make": dict(n_envs=3, threads=1, opponent="lunge", max_episode_steps=90), "steps": 300},
    "changes": {
        "make": dict(n_envs=3, threads=2, opponent="lunge", max_episode_steps=70),
        "steps": 260,
        "changes": {60: ("random", 1), 120: (still, 2), 180: ("retreat", None)},
    },
    "right": {"make": dict(n_envs=2, threads=1, side="right", opponent="lunge", max_episode_steps=80), "steps": 200},
}


def step_infos(env: Any, case: dict[str, Any]) -> Iterator[Any]:
    """The reset's infos, then each step's infos with its dones, as `exact` forms."""
    env.seed(3)
    env.reset()
    yield exact(env.reset_infos)
    for t in range(case["steps"]):
        if t in case.get("changes", {}):
            opponent, e = case["changes"][t]
            env.set_opponent(opponent, env=e)
        _, _, dones, infos = env.step(_actions(t, env.num_envs))
        yield exact([dones.tolist(), list(infos)])


#: A `piste serve` engine's infos through `piste.connect`, as the "lunge" case's engine (their keys are
#: in an order of their own: `opponent` last).
SHM: dict[str, Any] = {
    "serve": ["--n-envs", "3", "--threads", "1", "--right", "lunge", "--max-episode-steps", "90"],
    "steps": 300,
}


def shm_infos() -> list[Any]:
    from piste.envs.shm import connect

    name = f"py-infos-{uuid.uuid4().hex[:8]}"
    rules = str(piste.sport_path("foil"))
    cmd = [sys.executable, "-m", "piste.cli", "serve", "--rules", rules, "--name", name, "--attach-timeout", "30"]
    proc = subprocess.Popen([*cmd, *SHM["serve"]], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        env = connect(name, timeout=30)
        try:
            return list(step_infos(env, SHM))
        finally:
            env.close()
    finally:
        proc.terminate()
        proc.wait(10)


def record() -> None:
    out = {name: list(step_infos(piste.make_vec_env(**c["make"]), c)) for name, c in CASES.items()}
    out["shm"] = shm_infos()
    RECORDING.parent.mkdir(exist_ok=True)
    with gzip.open(RECORDING, "wt") as f:
        json.dump(out, f, separators=(",", ":"))


def first_difference(got: Iterator[Any], want: list[Any]) -> str | None:
    """Where the first step whose infos differ from the recording is, and what differs; None if none."""
    n = 0
    for t, (g, w) in enumerate(zip(got, want, strict=False)):
        n += 1
        if g != w:
            return f"step {t - 1} (-1: the reset): got {g}\nrecorded {w}"
    return None if n == len(want) else f"{n} steps, {len(want)} recorded"


@pytest.fixture(scope="module")
def recording() -> dict[str, list[Any]]:
    with gzip.open(RECORDING, "rt") as f:
        return json.load(f)


@pytest.mark.parametrize("name", list(CASES))
def test_vec_env_infos_are_the_recorded_ones(recording: dict[str, list[Any]], name: str) -> None:
    case = CASES[name]
    want = recording[name]
    # The recording holds episode ends of both kinds, so the SB3 keys at an end are compared too.
    flat = json.dumps(want)
    assert "TimeLimit.truncated" in flat and '"touch"' in flat and "terminal_observation" in flat
    assert first_difference(step_infos(piste.make_vec_env(**case["make"]), case), want) is None


@pytest.mark.timeout(120)
def test_connected_vec_env_infos_are_the_recorded_ones(recording: dict[str, list[Any]]) -> None:
    assert first_difference(iter(shm_infos()), recording["shm"]) is None


def test_the_comparison_catches_one_changed_value(recording: dict[str, list[Any]]) -> None:
    """Negative control: the live infos with one reward term's last bit flipped, or an env's opponent
    renamed, or one key moved, no longer match the recording."""
    case = CASES["changes"]

    def altered(change: str) -> Iterator[Any]:
        env = piste.make_vec_env(**case["make"])
        real_step = env.step
        count = [0]

        def step(actions: np.ndarray) -> Any:
            obs, rew, dones, infos = real_step(actions)
            count[0] += 1
            if count[0] == 150:
                i = infos[1]
                if change == "bit":
                    k = next(k for k in i if k.startswith("reward_"))
                    i[k] = float(np.nextafter(i[k], np.inf))
                elif change == "name":
                    i["opponent"] = i["opponent"] + "_"
                else:
                    i["state"] = i.pop("state")
            return obs, rew, dones, infos

        env.step = step
        return step_infos(env, case)

    for change in ("bit", "name", "order"):
        diff = first_difference(altered(change), recording["changes"])
        assert diff is not None and diff.startswith("step 149 "), (change, diff)


if __name__ == "__main__":
    if sys.argv[1:] != []:
        raise SystemExit("usage: python bindings/tests/test_vec_env_infos.py  (rewrites the recording)")
    record()
