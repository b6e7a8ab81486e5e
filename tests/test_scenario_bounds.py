"""The scenario check refuses, in its one pass and before anything runs, every value that used to
exhaust the machine or fail only after the training; positions of keys are found in linear time."""

from __future__ import annotations

from pathlib import Path

import pytest

from piste.training.scenario import MAX_FILE_BYTES, KeyLines, ScenarioError, load

BASE = """
[scenario]
seed = {seed}
[env]
n_envs = {n_envs}
threads = {threads}
random_init = {random_init}
[learner]
hyperparameters = {{ n_steps = 8, batch_size = 8 }}
[[stage]]
name = "one"
steps = {steps}
checkpoint_every = {every}
opponent = "stationary"
[[evaluation]]
episodes = {episodes}
"""
GOOD = {"seed": 0, "n_envs": 2, "threads": 1, "random_init": 0.0, "steps": 16, "every": 0, "episodes": 2}


def _load(tmp_path: Path, **kw: object):
    p = tmp_path / "s.toml"
    p.write_text(BASE.format(**{**GOOD, **kw}))
    return load(p)


def test_the_good_scenario_loads(tmp_path: Path) -> None:
    assert _load(tmp_path).data["env"]["n_envs"] == 2


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"n_envs": 1_000_000}, r"s.toml:5: env.n_envs: 1000000 is above the limit of 65536 envs per batch"),
        ({"n_envs": 10**23}, r"env.n_envs: 100000000000000000000000 is above the limit of 65536"),
        ({"threads": 100_000}, r"env.threads: 100000 is above the limit of 1024 threads"),
        ({"steps": 10**26}, r"stage\[0\].steps: 100000000000000000000000000 is above the limit of 1000000000000 steps"),
        (
            {"steps": 10**9, "every": 1},
            r"checkpoint_every: every 1 steps of 1000000000 is 1000000000 times; the limit is 100000",
        ),
        ({"seed": 2**64}, r"scenario.seed: a seed is a whole number in \[0, 2\*\*64\)"),
        ({"episodes": 0}, r"evaluation\[0\].episodes: expected a number of episodes >= 1"),
        ({"random_init": 1e300}, r"env.random_init: 1e\+300 is above the limit of 100.0"),
    ],
)
def test_values_that_failed_late_or_exhausted_the_machine_are_refused_first(
    tmp_path: Path, kw: dict, message: str
) -> None:
    with pytest.raises(ScenarioError, match=message):
        _load(tmp_path, **kw)


def test_the_largest_seed_is_a_valid_seed(tmp_path: Path) -> None:
    assert _load(tmp_path, seed=2**64 - 1).seed == 2**64 - 1


def test_steps_scale_cannot_carry_a_count_past_its_bound(tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    p.write_text(BASE.format(**{**GOOD, "steps": 10**11}))
    load(p)
    with pytest.raises(
        ScenarioError, match=r"above the limit of 1000000000000 steps per stage \(with --steps-scale 100.0\)"
    ):
        load(p, steps_scale=100.0)


def test_a_grid_too_large_is_refused_before_its_cells_are_made(tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    axes = "\n".join(f'"env.params.p{i}" = [1.0, 2.0]' for i in range(40))  # 2**40 cells
    p.write_text(BASE.format(**GOOD) + "[grid]\n" + axes + "\n")
    with pytest.raises(ScenarioError, match=r"the grid has 1099511627776 cells; the limit is 1000"):
        load(p)


def test_scenarios_nested_5000_deep_are_one_clear_error(tmp_path: Path) -> None:
    p = tmp_path / "deep.toml"
    p.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ScenarioError, match=r"deep.toml: tables or arrays nested too deeply"):
        load(p)
    p.write_text("x = " + "{ a = " * 5000 + "1" + " }" * 5000 + "\n")
    with pytest.raises(ScenarioError, match=r"deep.toml: .*nested too deeply"):
        load(p)


def test_a_file_past_the_size_or_key_caps_is_refused_before_parsing(tmp_path: Path) -> None:
    p = tmp_path / "big.toml"
    p.write_bytes(b"#" * (MAX_FILE_BYTES + 1))
    with pytest.raises(ScenarioError, match=r"larger than the limit of 1048576 bytes"):
        load(p)
    p.write_text("\n".join(f"k{i} = {i}" for i in range(25_000)))
    with pytest.raises(ScenarioError, match=r"25000 `=` signs; the limit is 20000 keys"):
        load(p)


def test_key_positions_are_right_on_a_large_file() -> None:
    n = 100_000
    text = "[env]\n" + "".join(f"k{i} = {i}\n" for i in range(n))
    lines = KeyLines(text)
    assert lines.line(("env", "k0")) == 2 and lines.line(("env", f"k{n - 1}")) == n + 1
    assert lines.line(("env", "k5000", "deeper")) == 5002
    assert len(lines.lines) == n + 1  # the table and each of its keys


def test_key_positions_follow_toml_not_line_shapes() -> None:
    # Keys inside multi-line strings, inline tables spread over lines, dotted and quoted keys, and
    # arrays of tables: positions come from a TOML parser, so none of them confuses the lines.
    text = (
        '[scenario]\ndescription = """\nfake = 1\n[[stage]]\n"""\n'
        '[[stage]]\nname = "a"\nopponent = { kind = "self",\n  refresh_every = 5 }\n'
        '[[stage]]\n"odd key".x = 1\nsteps = [1,\n 2]\n'
    )
    lines = KeyLines(text)
    assert ("scenario", "fake") not in lines.lines and ("stage", 2) not in lines.lines
    assert lines.line(("stage", 0)) == 6 and lines.line(("stage", 0, "name")) == 7
    assert lines.line(("stage", 0, "opponent", "refresh_every")) == 9
    assert lines.line(("stage", 1, "odd key", "x")) == 11
    assert lines.line(("stage", 1, "steps", 1)) == 13
    assert KeyLines("not = = toml").lines == {}


def test_a_folder_is_not_a_scenario_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="a folder, not a scenario file"):
        load(tmp_path)


# ---- the learner's buffer: sized by the algorithm's own kind of buffer ------------------------------

LEARNER = """
[env]
n_envs = 4
[learner]
algorithm = "{algorithm}"
hyperparameters = {{ {hyperparameters} }}
[[stage]]
name = "one"
steps = 16
opponent = "stationary"
"""


def _learner(tmp_path: Path, algorithm: str, hyperparameters: str = ""):
    p = tmp_path / "s.toml"
    p.write_text(LEARNER.format(algorithm=algorithm, hyperparameters=hyperparameters))
    return load(p)


def test_a_rollout_larger_than_the_memory_is_refused_for_every_rollout_algorithm(tmp_path: Path) -> None:
    for algorithm in ("PPO", "A2C", "DAC"):
        with pytest.raises(ScenarioError, match=r"n_steps = 10000000000000 with n_envs = 4 needs about .* GB"):
            _learner(tmp_path, algorithm, "n_steps = 10_000_000_000_000")


def test_an_algorithm_without_a_replay_buffer_is_not_judged_by_one(tmp_path: Path, monkeypatch) -> None:
    from piste import _native

    # 64 MB: room for DAC's default rollout (2048 steps of 4 envs), none for SAC's default replay
    # buffer (1,000,000 steps), which DAC does not have.
    monkeypatch.setattr(_native, "available_bytes", lambda: 64 << 20)
    assert _learner(tmp_path, "DAC").data["learner"]["algorithm"] == "DAC"
    with pytest.raises(ScenarioError, match=r"learner.hyperparameters.buffer_size: buffer_size = 1000000 with"):
        _learner(tmp_path, "SAC")


def test_each_algorithms_row_agrees_with_its_class() -> None:
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

    from piste.training.algorithms import BY_NAME

    for name, a in BY_NAME.items():
        cls = a.cls()
        assert cls.__name__ == name and issubclass(cls, OnPolicyAlgorithm) == a.on_policy, name
        # The hyperparameters that size its rollout and its buffer are its class's own.
        assert {a.rollout, "n_steps" if a.buffer == "rollout" else "buffer_size"} <= set(a.parameters()), name
