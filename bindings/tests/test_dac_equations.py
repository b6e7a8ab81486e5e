"""DAC's equations on small cases computed by hand (Zhang and Whiteson 2019): pi_hat of the high MDP,
the high MDP's value, both MDPs' advantages, the deterministic option, PPO's loss, the schedule."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from piste.dac.algorithm import TwoStageLR
from piste.dac.buffer import DACRolloutBuffer
from piste.dac.equations import deterministic_option, gae, high_value, pi_hat, ppo_loss

MASTER = th.tensor([[0.5, 0.3, 0.2]])
PREV = th.tensor([1])
NOT_START = th.tensor([False])


def test_pi_hat_keeps_the_option_when_beta_is_0_and_is_the_master_when_beta_is_1() -> None:
    keep = pi_hat(MASTER, th.tensor([[1.0, 0.0, 1.0]]), PREV, NOT_START)  # beta of option 1 is 0
    assert keep.tolist() == [[0.0, 1.0, 0.0]]
    switch = pi_hat(MASTER, th.tensor([[0.0, 1.0, 0.0]]), PREV, NOT_START)  # beta of option 1 is 1
    assert th.allclose(switch, MASTER)


def test_pi_hat_mixes_by_the_previous_options_beta_and_is_the_master_at_an_episode_start() -> None:
    beta = th.tensor([[0.9, 0.25, 0.0]])  # only beta of o_prev = 1 counts
    got = pi_hat(MASTER, beta, PREV, NOT_START)
    # (1 - 0.25) [0, 1, 0] + 0.25 [0.5, 0.3, 0.2]
    assert th.allclose(got, th.tensor([[0.125, 0.825, 0.05]]))
    assert th.allclose(got.sum(1), th.ones(1))
    assert th.allclose(pi_hat(MASTER, beta, PREV, th.tensor([True])), MASTER)


def test_the_high_mdps_value_is_q_averaged_over_pi_hat() -> None:
    ph = th.tensor([[0.125, 0.825, 0.05]])
    q = th.tensor([[2.0, -1.0, 4.0]])
    assert high_value(ph, q).item() == pytest.approx(0.125 * 2 - 0.825 + 0.05 * 4)


def test_gae_matches_a_hand_computation() -> None:
    # Two steps; the episode ends after the second (mask 0). gamma 0.9, lambda 0.8.
    r, v, nv, m = (
        th.tensor([[1.0], [2.0]]),
        th.tensor([[0.5], [1.0]]),
        th.tensor([[1.0], [3.0]]),
        th.tensor([[1.0], [0.0]]),
    )
    adv, ret = gae(r, v, nv, m, 0.9, 0.8)
    # delta_1 = 2 - 1 = 1; delta_0 = 1 + 0.9 * 1 - 0.5 = 1.4; A_0 = 1.4 + 0.9 * 0.8 * 1.
    assert adv.flatten().tolist() == pytest.approx([2.12, 1.0])
    assert ret.flatten().tolist() == pytest.approx([2.62, 2.0])


def test_both_mdps_advantages_from_one_rollout() -> None:
    """The low MDP's values are q(s_t, o_t), the high MDP's v_hat(s_t, o_{t-1}); inside the rollout each
    bootstraps from the next step's own value, after it from v_hat of the last state."""
    box = spaces.Box(-1.0, 1.0, (1,), np.float32)
    b = DACRolloutBuffer(2, box, box, gamma=0.5, gae_lambda=1.0, n_envs=1)
    b.reset()
    z = np.zeros(1, np.float32)
    # Step 0: reward 1, q(s0, o0) = 2, v_hat(s0, .) = 1.5. Step 1: reward 0, q = 4, v_hat = 3.
    b.add_dac(
        z[None],
        z[None],
        np.array([1.0]),
        np.array([1.0]),
        np.array([0]),
        np.array([0]),
        np.array([2.0]),
        np.array([1.5]),
        z,
        z,
        z,
    )
    b.add_dac(
        z[None],
        z[None],
        np.array([0.0]),
        np.array([0.0]),
        np.array([1]),
        np.array([0]),
        np.array([4.0]),
        np.array([3.0]),
        z,
        z,
        z,
    )
    b.compute_dac_advantages(last_v_hat=np.array([10.0]), dones=np.array([False]))
    # Low: A_1 = 0 + 0.5 * 10 - 4 = 1; A_0 = (1 + 0.5 * 4 - 2) + 0.5 * A_1 = 1.5.
    assert b.advantages.flatten().tolist() == pytest.approx([1.5, 1.0])
    # High: A_1 = 0 + 0.5 * 10 - 3 = 2; A_0 = (1 + 0.5 * 3 - 1.5) + 0.5 * 2 = 2.
    assert b.adv_hat.flatten().tolist() == pytest.approx([2.0, 2.0])
    assert b.ret_hat.flatten().tolist() == pytest.approx([3.5, 5.0])
    # An episode end after the last step cuts the bootstrap.
    b.compute_dac_advantages(last_v_hat=np.array([10.0]), dones=np.array([True]))
    assert b.advantages.flatten().tolist() == pytest.approx([1 + 0.5 * 4 - 2 + 0.5 * -4, -4.0])


def test_the_deterministic_option_terminates_where_beta_is_at_least_a_half() -> None:
    master = th.tensor([[0.1, 0.2, 0.7]] * 3)
    beta = th.tensor([[0.0, 0.49, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.0]])
    got = deterministic_option(master, beta, th.tensor([1, 1, 1]), th.tensor([False, False, True]))
    assert got.tolist() == [1, 2, 2]


def test_ppo_loss_clips_the_ratio() -> None:
    adv = th.tensor([1.0, -1.0])
    assert ppo_loss(th.zeros(2), th.zeros(2), adv, 0.2).item() == pytest.approx(0.0)
    # ratio e^1 with A = 1: clipped at 1.2; ratio e^1 with A = -1: min(-e, -1.2) = -e.
    assert ppo_loss(th.ones(2), th.zeros(2), adv, 0.2).item() == pytest.approx(-(1.2 - np.e) / 2)


def test_the_two_stage_learning_rate() -> None:
    lr = TwoStageLR()
    assert lr(1.0) == pytest.approx(3e-4)  # progress_remaining 1: the start
    assert lr(0.75) == pytest.approx(1e-3)  # 25% done: the peak
    assert lr(0.0) == pytest.approx(5e-5)
    assert lr(0.875) == pytest.approx((3e-4 * 1e-3) ** 0.5)  # half-way up, geometrically
