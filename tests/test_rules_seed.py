"""`rules_seed`, the one knob that varies a rule file's own draws while the physics, the start noise and
the players stay on the match seed: in every env, in `piste simulate` and `piste serve`, and in a
scenario's `[env]`. By default the rules draw from the match seed, so nothing that omits it changes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import piste
from piste.errors import ConfigError
from piste.shipped import sport_path

SEED = 5


@pytest.fixture(scope="module")
def drawn_clock(tmp_path_factory: pytest.TempPathFactory) -> str:
    """Foil whose time limit is drawn at every reset: an episode's length shows the rules' draw."""
    p = tmp_path_factory.mktemp("rules") / "drawn.rules"
    p.write_text(
        f'include "{sport_path("foil")}"\nparam extra_steps = 0\nat start do start clock 20 + random() * 60 // 1\n'
    )
    return str(p)


def _episode(rules: str, rules_seed: int | None) -> tuple[list[np.ndarray], int]:
    """Env 0's first episode under seed 5 with fixed random actions: its observations and length."""
    env = piste.make_vec_env(1, rules=rules, seed=SEED, random_init=0.1, rules_seed=rules_seed)
    rng = np.random.default_rng(11)
    obs = [np.copy(env.reset())]
    for t in range(1, 200):
        o, _, done, infos = env.step(rng.uniform(-1, 1, (1, 10)).astype(np.float32))
        if done[0]:
            return obs, t
        obs.append(np.copy(o))
    raise AssertionError("the drawn clock ends every episode within 80 steps")


def test_by_default_the_rules_draw_from_the_match_seed(drawn_clock: str) -> None:
    a, b = _episode(drawn_clock, None), _episode(drawn_clock, SEED)
    assert a[1] == b[1]
    assert all(np.array_equal(x, y) for x, y in zip(a[0], b[0]))


def test_a_rules_seed_changes_the_rules_draws_and_nothing_else(drawn_clock: str) -> None:
    base_obs, _ = _episode(drawn_clock, None)
    lengths = set()
    for r in range(6):
        obs, n = _episode(drawn_clock, r)
        lengths.add(n)
        # The play itself (start noise, physics) is the same step for step while both run.
        assert all(np.array_equal(x, y) for x, y in zip(obs, base_obs)), r
    assert len(lengths) > 2, lengths


def test_the_single_and_parallel_envs_take_it(drawn_clock: str) -> None:
    def single(r: int) -> int:
        env = piste.PisteEnv(rules=drawn_clock, rules_seed=r)
        env.reset(seed=SEED)
        for t in range(1, 200):
            if env.step(np.zeros(10, np.float32))[2]:
                return t
        raise AssertionError("unended")

    def parallel(r: int) -> int:
        env = piste.parallel_env(rules=drawn_clock, rules_seed=r)
        env.reset(seed=SEED)
        for t in range(1, 200):
            _, _, term, _, _ = env.step({a: np.zeros(10, np.float32) for a in env.agents})
            if all(term.values()):
                return t
        raise AssertionError("unended")

    assert len({single(r) for r in range(6)}) > 2
    assert [single(r) for r in range(4)] == [parallel(r) for r in range(4)]


@pytest.mark.parametrize("bad", [-1, 2**64, 1.5, True, "3"])
def test_a_bad_rules_seed_is_refused_at_construction(drawn_clock: str, bad: object) -> None:
    for make in (
        lambda: piste.make_vec_env(1, rules=drawn_clock, rules_seed=bad),
        lambda: piste.PisteEnv(rules=drawn_clock, rules_seed=bad),
        lambda: piste.parallel_env(rules=drawn_clock, rules_seed=bad),
    ):
        with pytest.raises(ConfigError, match=r"rules_seed is a whole number in \[0, 2\*\*64\)"):
            make()


def _simulate(rules: str, *extra: str) -> dict:
    out = subprocess.run(
        [sys.executable, "-m", "piste.cli", "simulate", "--rules", rules, "--seed", str(SEED), "--episodes", "6"]
        + ["--random-init", "0.1", "--json", *extra],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout)


def test_simulate_takes_a_rules_seed(drawn_clock: str) -> None:
    base = _simulate(drawn_clock)
    assert _simulate(drawn_clock, "--rules-seed", str(SEED))["mean_length"] == base["mean_length"]
    lengths = {_simulate(drawn_clock, "--rules-seed", str(r))["mean_length"] for r in range(3)}
    assert len(lengths) > 1, lengths
    bad = subprocess.run(
        [sys.executable, "-m", "piste.cli", "simulate", "--rules-seed", "-4"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "--rules-seed" in bad.stderr and "Traceback" not in bad.stderr


def test_serve_passes_a_rules_seed_to_the_engine(drawn_clock: str) -> None:
    import argparse

    from piste.envs.shm import serve_and_connect
    from piste.serve import add_arguments, engine_kwargs

    p = argparse.ArgumentParser()
    add_arguments(p)
    assert engine_kwargs(p.parse_args(["--name", "x", "--rules-seed", "3"]))["rules_seed"] == 3
    assert engine_kwargs(p.parse_args(["--name", "x"]))["rules_seed"] is None

    def connected(r: int | None) -> list[bool]:
        env = serve_and_connect(
            rules=drawn_clock,
            n_envs=1,
            threads=1,
            seed=SEED,
            params={},
            random_init=0.1,
            max_episode_steps=None,
            rules_seed=r,
        )
        try:
            env.reset()
            dones = []
            for _ in range(90):
                dones.append(bool(env.step(np.zeros((1, 10), np.float32))[2][0]))
            return dones
        finally:
            env.close()

    def in_process(r: int | None) -> list[bool]:
        env = piste.make_vec_env(1, rules=drawn_clock, seed=SEED, random_init=0.1, rules_seed=r)
        env.reset()
        return [bool(env.step(np.zeros((1, 10), np.float32))[2][0]) for _ in range(90)]

    base = in_process(None)
    r = next(r for r in range(10) if in_process(r) != base)  # a rules seed whose draw differs
    assert connected(r) == in_process(r)


SCENARIO = """
[env]
rules_seed = {value}
[learner]
hyperparameters = {{ n_steps = 8, batch_size = 8 }}
[[stage]]
name = "one"
steps = 16
opponent = "stationary"
"""


def test_a_scenario_sets_it_in_env(tmp_path: Path) -> None:
    from piste.training.scenario import ScenarioError, load

    p = tmp_path / "s.toml"
    p.write_text(SCENARIO.format(value=7))
    assert load(p).data["env"]["rules_seed"] == 7
    p.write_text(SCENARIO.format(value=-7))
    with pytest.raises(ScenarioError, match=r"s.toml:3: env.rules_seed: expected a number >= 0, not -7"):
        load(p)
    p.write_text(SCENARIO.format(value=0).replace("rules_seed = 0\n", ""))
    assert "rules_seed" not in load(p).data["env"]  # absent: the run folder's scenario is unchanged


def test_a_scenarios_rules_seed_reaches_its_envs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from piste.envs import vector
    from piste.training.runner import Runner
    from piste.training.scenario import load

    p = tmp_path / "s.toml"
    p.write_text(SCENARIO.format(value=7))
    made: dict = {}
    monkeypatch.setattr(vector, "make_vec_env", lambda n, t, **kw: made.update(kw))
    runner = Runner.__new__(Runner)
    runner.data, runner.side = load(p).data, "left"
    runner._make_env()
    assert made["rules_seed"] == 7
