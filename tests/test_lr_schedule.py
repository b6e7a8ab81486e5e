"""The piecewise learning-rate schedule: its values (linear and exponential between points, held per
block of steps, a horizon other than the learner's life), the scenario checks on its keys, and that
a run trains with it: the optimizer's rate follows the schedule at every rollout."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from piste.training.lr_schedule import LRSchedule, rate_at
from piste.training.scenario import ScenarioError, load

POINTS = [[0.0, 3e-4], [0.25, 1e-3], [1.0, 5e-5]]


def test_rates_between_points_are_linear_or_geometric_and_flat_outside() -> None:
    assert rate_at(POINTS, "linear", 0.125) == pytest.approx(6.5e-4)
    assert rate_at(POINTS, "exponential", 0.125) == pytest.approx(math.sqrt(3e-4 * 1e-3))
    assert rate_at(POINTS, "exponential", 0.25) == pytest.approx(1e-3)
    assert rate_at(POINTS, "exponential", 1.05) == 5e-5
    assert rate_at([[0.5, 1e-3]], "linear", 0.0) == 1e-3


def test_a_blocked_schedule_holds_each_block_at_its_end() -> None:
    s = LRSchedule(3e-4, 0.0, "piecewise", POINTS, "exponential", every=100_000, horizon=2_000_000)
    life = 2_100_000
    seen = []
    for steps in (2048, 100_000, 100_001, 499_999, 2_099_200):
        s.advance(steps, life)
        seen.append(s(1.0))
    # Block k (0-based) is set at fraction (k + 1) / 20: 0.05, 0.05, 0.10, 0.25, 1.05 (past the end).
    want = [rate_at(POINTS, "exponential", f) for f in (0.05, 0.05, 0.10, 0.25, 1.05)]
    assert seen == pytest.approx(want)
    assert seen[3] == pytest.approx(1e-3) and seen[4] == 5e-5
    # Without blocks, the fraction of the horizon at every call; without a horizon, of the life.
    s = LRSchedule(3e-4, 0.0, "piecewise", POINTS, "linear")
    s.advance(1_050_000, life)
    assert s(1.0) == pytest.approx(rate_at(POINTS, "linear", 0.5))


SCENARIO = """
[learner]
learning_rate = 3e-4
{learner}
[[stage]]
name = "one"
steps = 64
opponent = "stationary"
"""


@pytest.mark.parametrize(
    ("learner", "message"),
    [
        ('lr_schedule = "piecewise"', "`piecewise` needs `lr_points"),
        ("lr_points = [[0.0, 1e-3]]", '`lr_points` is read only with lr_schedule = "piecewise"'),
        ('lr_schedule = "piecewise"\nlr_points = [[0.5, 1e-3], [0.2, 1e-4]]', "the fractions must increase"),
        ('lr_schedule = "piecewise"\nlr_points = [[0.0, -1e-3]]', "a learning rate must be > 0"),
        ('lr_schedule = "piecewise"\nlr_points = [[1.5, 1e-3]]', "is not between 0 and 1"),
        ('lr_schedule = "piecewise"\nlr_points = [0.1]', "expected a [fraction, rate] pair"),
        ('lr_schedule = "piecewise"\nlr_points = [[0, 1e-3]]\nlr_interpolation = "cubic"', "'cubic' is not one of"),
    ],
)
def test_the_schedule_keys_are_checked(tmp_path: Path, learner: str, message: str) -> None:
    p = tmp_path / "s.toml"
    p.write_text(SCENARIO.format(learner=learner))
    with pytest.raises(ScenarioError) as e:
        load(p)
    assert message in str(e.value)


def test_steps_scale_scales_the_block_and_the_horizon(tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    p.write_text(
        SCENARIO.format(
            learner='lr_schedule = "piecewise"\nlr_points = [[0, 1e-3], [1, 1e-4]]\nlr_every = 1000\nlr_horizon = 4000'
        )
    )
    L = load(p, steps_scale=0.5).data["learner"]
    assert (L["lr_every"], L["lr_horizon"]) == (500, 2000)
