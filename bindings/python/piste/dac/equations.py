"""The equations of DAC (Zhang and Whiteson 2019, "DAC: The Double Actor-Critic Architecture for
Learning Options"), as plain tensor functions so each can be checked on a hand-computed case.

Notation (the paper's section 3): K options; master policy pi(o|s); termination beta_o(s); intra-option
policy pi_o(a|s); option-value critic q(s, o).
"""

from __future__ import annotations

import math

import torch as th

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))
_GAUSSIAN_ENTROPY = 0.5 + 0.5 * math.log(2 * math.pi)


def pi_hat(master: th.Tensor, beta: th.Tensor, prev_option: th.Tensor, episode_start: th.Tensor) -> th.Tensor:
    """The high MDP's policy over options, pi_hat(o | s, o_prev) (the paper's eq. for pi^H):

        pi_hat(o | s, o_prev) = (1 - beta_{o_prev}(s)) 1[o = o_prev] + beta_{o_prev}(s) pi(o | s)

    and, at an episode start (no previous option), pi_hat(o | s) = pi(o | s).

    Arguments: master (B, K) = pi(.|s); beta (B, K) = beta_o(s) for every o; prev_option (B,) int;
    episode_start (B,) bool. Returns (B, K).
    """
    prev = prev_option.long().clamp(0, master.shape[1] - 1).unsqueeze(1)
    b_prev = beta.gather(1, prev)  # (B, 1): beta of the option carried in
    keep = th.zeros_like(master).scatter_(1, prev, 1.0)
    hat = (1.0 - b_prev) * keep + b_prev * master
    return th.where(episode_start.bool().unsqueeze(1), master, hat)


def high_value(pi_h: th.Tensor, q: th.Tensor) -> th.Tensor:
    """The high MDP's state value v_hat(s, o_prev) = sum_o pi_hat(o | s, o_prev) q(s, o). (B,)"""
    return (pi_h * q).sum(dim=1)


def gae(
    rewards: th.Tensor,
    values: th.Tensor,
    next_values: th.Tensor,
    next_non_terminal: th.Tensor,
    gamma: float,
    lam: float,
) -> tuple[th.Tensor, th.Tensor]:
    """Generalised advantage estimates over a rollout (T, N) and the returns (advantage + value).

    delta_t = r_t + gamma m_{t+1} V_{t+1} - V_t;  A_t = delta_t + gamma lam m_{t+1} A_{t+1}, where m is
    0 where an episode ended after step t. Both augmented MDPs use it with their own V: the high MDP
    v_hat(s_t, o_{t-1}), the low MDP q(s_t, o_t) (DAC's two advantages).
    """
    adv = th.zeros_like(rewards)
    last = th.zeros_like(rewards[0])
    for t in reversed(range(rewards.shape[0])):
        delta = rewards[t] + gamma * next_non_terminal[t] * next_values[t] - values[t]
        last = delta + gamma * lam * next_non_terminal[t] * last
        adv[t] = last
    return adv, adv + values


def ppo_loss(log_prob: th.Tensor, old_log_prob: th.Tensor, advantage: th.Tensor, clip: float) -> th.Tensor:
    """PPO's clipped surrogate, negated for minimisation: -E[min(r A, clip(r, 1 - c, 1 + c) A)]."""
    ratio = th.exp(log_prob - old_log_prob)
    return -th.min(ratio * advantage, th.clamp(ratio, 1.0 - clip, 1.0 + clip) * advantage).mean()


def deterministic_option(
    master: th.Tensor, beta: th.Tensor, prev_option: th.Tensor, episode_start: th.Tensor
) -> th.Tensor:
    """The option `predict(deterministic=True)` plays: the argmax of pi_hat with the termination decided
    as beta_{o_prev}(s) >= 0.5, i.e. the carried option unless it terminates, then argmax pi(.|s)."""
    prev = prev_option.long().clamp(0, master.shape[1] - 1)
    b_prev = beta.gather(1, prev.unsqueeze(1)).squeeze(1)
    switch = episode_start.bool() | (b_prev >= 0.5)
    return th.where(switch, master.argmax(dim=1), prev)


def gaussian_log_prob(x: th.Tensor, mean: th.Tensor, std: th.Tensor) -> th.Tensor:
    """log N(x; mean, std^2) per coordinate, x, mean and std of one shape: the expression of
    `torch.distributions.Normal(mean, std).log_prob(x)` (so the same bits), without building a
    distribution at every step and minibatch."""
    return -((x - mean) ** 2) / (2 * std**2) - std.log() - _LOG_SQRT_2PI


def gaussian_entropy(std: th.Tensor) -> th.Tensor:
    """The entropy of N(., std^2) per coordinate, as `torch.distributions.Normal.entropy` computes it."""
    return _GAUSSIAN_ENTROPY + th.log(std)


def sample_option(probs: th.Tensor) -> th.Tensor:
    """One option per row drawn from probs (B, K): `Categorical(probs=probs).sample()`'s own draw (the
    same random numbers and result), without building a distribution at every step."""
    return th.multinomial(probs / probs.sum(-1, keepdim=True), 1, True)[:, 0]
