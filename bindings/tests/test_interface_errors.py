"""Bad input through the Python interfaces: each raises an exception derived from piste.PisteError,
in the user's terms, and none crashes the interpreter."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import piste

FOIL = Path(piste.sport_path("foil"))


@pytest.mark.parametrize(
    "action, match",
    [
        (np.zeros(9, np.float32), r"shape \(10,\)"),
        (np.zeros((1, 10), np.float32), r"shape \(10,\)"),
        (np.zeros(10, np.int64), "float32 or float64"),
        (np.array(["a"] * 10), "float32 or float64"),
        (np.full(10, np.nan, np.float32), "finite"),
        (np.full(10, np.inf), "finite"),
    ],
)
def test_bad_actions_in_foil_env(action: np.ndarray, match: str) -> None:
    env = piste.PisteEnv()
    env.reset(seed=0)
    with pytest.raises(piste.ActionError, match=match) as e:
        env.step(action)
    assert isinstance(e.value, piste.PisteError) and isinstance(e.value, ValueError)
    # the env is still usable: nothing was stepped
    env.step(np.zeros(10, np.float32))


@pytest.mark.parametrize(
    "action, match",
    [
        (np.zeros((3, 10), np.float32), r"\(2, 10\)"),
        (np.zeros((2, 9), np.float32), r"\(2, 10\)"),
        (np.zeros((2, 10), np.int32), "float32 or float64"),
        (np.full((2, 10), np.nan), "finite"),
    ],
)
def test_bad_actions_in_the_vec_env(action: np.ndarray, match: str) -> None:
    env = piste.make_vec_env(2, 1, seed=0)
    first = env.reset().copy()
    with pytest.raises(piste.ActionError, match=match):
        env.step(action)
    # a refused step hands out no slot: the last observations stay as they were
    np.testing.assert_array_equal(env._obs[env._slot], first)


def test_unknown_opponent() -> None:
    for make in (
        lambda: piste.PisteEnv(opponent="grandmaster"),
        lambda: piste.make_vec_env(2, 1, opponent="grandmaster"),
        lambda: gym.make("piste/Match-v0", opponent="grandmaster"),
    ):
        with pytest.raises(piste.ConfigError, match="grandmaster.*stationary"):
            make()
    env = piste.make_vec_env(2, 1)
    with pytest.raises(piste.ConfigError, match="grandmaster"):
        env.set_opponent("grandmaster")
    with pytest.raises(piste.ConfigError, match="callable"):
        env.set_opponent(42)


def test_bad_rule_file_holds_the_diagnostics(tmp_path: Path) -> None:
    bad = tmp_path / "bad.rules"
    bad.write_text(FOIL.read_text().replace("-> hit(self)", "-> hitt(self)"))
    for make in (
        lambda: piste.PisteEnv(rules=bad),
        lambda: piste.make_vec_env(1, 1, rules=bad),
        lambda: piste.parallel_env(rules=bad),
        lambda: piste.Arena(bad),
    ):
        with pytest.raises(piste.RulesError) as e:
            make()
        msg = str(e.value)
        assert f"{bad}:" in msg and "hitt" in msg and "^" in msg, msg
    with pytest.raises(piste.ConfigError, match="does not exist"):
        piste.PisteEnv(rules=tmp_path / "missing.rules")
    with pytest.raises(piste.RulesError, match="no_such_param"):
        piste.PisteEnv(params={"no_such_param": 1})
    with pytest.raises(piste.ConfigError, match="finite"):
        piste.PisteEnv(params={"time_limit": float("nan")})


def test_unknown_side_and_bad_settings() -> None:
    for make in (lambda: piste.PisteEnv(side="centre"), lambda: piste.make_vec_env(2, 1, side="centre")):
        with pytest.raises(piste.ConfigError, match="left.*right"):
            make()
    for bad in (dict(n_envs=0, threads=1), dict(n_envs=2, threads=0), dict(n_envs=2, threads=1, ring=1)):
        with pytest.raises(piste.ConfigError):
            piste.make_vec_env(**bad)
    with pytest.raises(piste.ConfigError, match="random_init"):
        piste.PisteEnv(random_init=-1)
    with pytest.raises(piste.ConfigError, match="seed"):
        piste.PisteEnv().reset(seed=-1)
    with pytest.raises(piste.ConfigError, match="reset"):
        piste.PisteEnv().step(np.zeros(10, np.float32))
    with pytest.raises(piste.ConfigError, match="out of range"):
        piste.make_vec_env(2, 1).set_opponent("lunge", env=5)


def test_nothing_crashes_the_interpreter() -> None:
    # Every bad call in a fresh interpreter, which must exit normally (a crash in native code would
    # kill it with a signal) having seen a PisteError for each.
    script = textwrap.dedent(
        f"""
        import numpy as np, piste
        bad = [
            lambda: piste.PisteEnv(rules={str(FOIL)!r} + ".nope"),
            lambda: piste.PisteEnv(opponent="nobody"),
            lambda: piste.PisteEnv(side=None),
            lambda: piste.make_vec_env(3, 1, seed=0).step(np.zeros((3, 10))),
            lambda: (lambda e: (e.reset(), e.step(np.zeros((2, 10, 1)))))(piste.make_vec_env(2, 1)),
            lambda: (lambda e: (e.reset(), e.step(np.zeros((2, 10), np.float16))))(piste.make_vec_env(2, 1)),
            lambda: (lambda e: (e.reset(seed=0), e.step(np.full(10, np.nan))))(piste.PisteEnv()),
            lambda: piste.Arena("foil").step_controls(np.zeros(3), np.zeros(10)),
            lambda: piste.Arena("foil").set_joint_state("middle", np.zeros(10), np.zeros(10)),
            lambda: piste.make_vec_env(2, 1).engine.views(99),
        ]
        for f in bad:
            try:
                f()
            except piste.PisteError:
                pass
            else:
                raise SystemExit("no error from " + repr(f))
        print("ok", len(bad))
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.strip() == "ok 10"
