"""Sumo's start through Python: each episode the file's start is turned about the centre by an angle the seed
decides (rules/sports/sumo.rules' `start turn`), the torsos stay at radius 1.15 opposite each other, the same
seed gives the same start to the bit, and a recorded bout from a turned, noisy start replays exactly."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import piste
from conftest import run_piste


def _starts(seed: int, episodes: int, random_init: float = 0.0) -> list[dict[str, np.ndarray]]:
    """The observations of both ants at the start of `episodes` successive episodes of one env (one step
    into each, since a reset of an episode not yet stepped starts it again)."""
    env = piste.parallel_env(rules="sumo", random_init=random_init)
    still = {a: np.zeros(8, np.float32) for a in ("left", "right")}
    out = [env.reset(seed=seed)[0]]
    for _ in range(episodes - 1):
        env.step(still)
        out.append(env.reset()[0])
    env.close()
    return out


def test_the_start_angle_varies_by_episode_and_the_ants_stay_opposite_at_radius_1_15() -> None:
    angles = []
    for obs in _starts(3, 10):
        left, right = obs["left"], obs["right"]
        # The observation's first values are the own torso's x, y, z, the last three the vector to the
        # opponent's torso, both in the left ant's case in world axes (docs/observation.md).
        x, y = float(left[0]), float(left[1])
        assert abs(math.hypot(x, y) - 1.15) < 1e-6
        assert abs(float(left[2]) - 1.25) < 1e-6
        # Opposite: the opponent is at minus one's own place.
        assert np.allclose(left[29:], [-2 * x, -2 * y, 0.0], atol=1e-5)
        # Mirrored: the right ant sees what the left one sees.
        assert np.array_equal(left, right)
        angles.append(math.atan2(y, x))
    assert len({round(a, 6) for a in angles}) == 10
    # They spread over the circle, not one side of it (10 draws of U(0, 360) degrees).
    assert max(angles) - min(angles) > math.pi


def test_the_start_is_the_same_bits_for_the_same_seed_and_another_for_another() -> None:
    a, b = _starts(11, 3, 0.1), _starts(11, 3, 0.1)
    for x, y in zip(a, b, strict=True):
        assert x["left"].tobytes() == y["left"].tobytes()
    assert _starts(12, 1, 0.1)[0]["left"].tobytes() != a[0]["left"].tobytes()


def test_a_turned_noisy_sumo_bout_replays_exactly(tmp_path: Path) -> None:
    args = ("simulate", "--rules", "sumo", "--episodes", "2", "--left", "random", "--right", "random")
    run_piste(*args, "--random-init", "0.1", "--record", str(tmp_path), check=True)
    for k in range(2):
        proc = run_piste("replay", "verify", str(tmp_path / f"match_{k:06d}.replay"), check=True)
        assert proc.stdout.startswith("identical"), proc.stdout
