"""DAC's rollout buffer: SB3's RolloutBuffer extended with what both augmented MDPs need from each
step: the option o_t, the previous option o_{t-1} (the high MDP's state), pi_hat's log-probability of
o_t and v_hat(s_t, o_{t-1}); SB3's own `values`, `log_probs`, `advantages` and `returns` serve the low
MDP (q(s_t, o_t), log pi_{o_t}(a_t | s_t))."""

from __future__ import annotations

from collections.abc import Generator
from typing import NamedTuple

import numpy as np
import torch as th
from stable_baselines3.common.buffers import RolloutBuffer

from piste.dac.equations import gae


class DACSamples(NamedTuple):
    observations: th.Tensor  # normalised, as the policy saw them
    actions: th.Tensor
    options: th.Tensor
    prev_options: th.Tensor
    episode_starts: th.Tensor
    log_pi_hat: th.Tensor
    log_pi_bar: th.Tensor
    adv_hat: th.Tensor
    ret_hat: th.Tensor
    adv_bar: th.Tensor
    ret_bar: th.Tensor


def rollout_bytes(n_obs: int, n_act: int) -> int:
    """Bytes of one env-step in `DACRolloutBuffer`: SB3's float32 observation, action and six numbers
    (reward, return, start, value, log-probability, advantage), and DAC's two int64 options and five
    float32 numbers (`reset`)."""
    return 4 * (n_obs + n_act) + 6 * 4 + 2 * 8 + 5 * 4


class DACRolloutBuffer(RolloutBuffer):
    def reset(self) -> None:
        super().reset()
        shape = (self.buffer_size, self.n_envs)
        self.options = np.zeros(shape, np.int64)
        self.prev_options = np.zeros(shape, np.int64)
        self.log_pi_hat = np.zeros(shape, np.float32)
        self.v_hat = np.zeros(shape, np.float32)
        self.adv_hat = np.zeros(shape, np.float32)
        self.ret_hat = np.zeros(shape, np.float32)
        self.betas_prev = np.zeros(shape, np.float32)

    def add_dac(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        episode_start: np.ndarray,
        option: np.ndarray,
        prev_option: np.ndarray,
        q: np.ndarray,
        v_hat: np.ndarray,
        log_pi_bar: np.ndarray,
        log_pi_hat: np.ndarray,
        beta_prev: np.ndarray,
    ) -> None:
        p = self.pos
        self.options[p], self.prev_options[p] = option, prev_option
        self.log_pi_hat[p], self.v_hat[p], self.betas_prev[p] = log_pi_hat, v_hat, beta_prev
        super().add(obs, action, reward, episode_start, th.as_tensor(q), th.as_tensor(log_pi_bar))

    def compute_dac_advantages(self, last_v_hat: np.ndarray, dones: np.ndarray) -> None:
        """GAE for both MDPs. Inside the rollout the low MDP bootstraps from q(s_{t+1}, o_{t+1}) and the
        high MDP from v_hat(s_{t+1}, o_t); after the last step both use v_hat(s_T, o_{T-1}), the expected
        q over the option pi_hat would draw there."""
        t = lambda a: th.as_tensor(np.asarray(a, np.float32))  # noqa: E731
        non_terminal = np.concatenate([1.0 - self.episode_starts[1:], (1.0 - np.asarray(dones, np.float32))[None]])
        nxt_q = np.concatenate([self.values[1:], np.asarray(last_v_hat, np.float32)[None]])
        nxt_v = np.concatenate([self.v_hat[1:], np.asarray(last_v_hat, np.float32)[None]])
        adv, ret = gae(t(self.rewards), t(self.values), t(nxt_q), t(non_terminal), self.gamma, self.gae_lambda)
        self.advantages, self.returns = adv.numpy(), ret.numpy()
        adv, ret = gae(t(self.rewards), t(self.v_hat), t(nxt_v), t(non_terminal), self.gamma, self.gae_lambda)
        self.adv_hat, self.ret_hat = adv.numpy(), ret.numpy()

    def dac_batches(self, batch_size: int) -> Generator[DACSamples, None, None]:
        """Shuffled minibatches over the whole rollout, advantages normalised over the rollout (as the
        authors' PPO does)."""
        n = self.buffer_size * self.n_envs
        flat = lambda a: a.reshape(n, *a.shape[2:])  # noqa: E731 (step-major, then env: SB3's swap_and_flatten order aside)
        norm = lambda a: (a - a.mean()) / (a.std() + 1e-8)  # noqa: E731
        # As tensors (zero-copy views), shuffled once an epoch.
        arrays = [
            th.as_tensor(a, device=self.device)
            for a in (
                flat(self.observations),
                flat(self.actions),
                flat(self.options),
                flat(self.prev_options),
                flat(self.episode_starts),
                flat(self.log_pi_hat),
                flat(self.log_probs),
                norm(flat(self.adv_hat)),
                flat(self.ret_hat),
                norm(flat(self.advantages)),
                flat(self.returns),
            )
        ]
        order = th.as_tensor(np.random.permutation(n), device=self.device)
        shuffled = [a[order] for a in arrays]  # (one gather each, the minibatches slices of it)
        for start in range(0, n, batch_size):
            yield DACSamples(*(a[start : start + batch_size] for a in shuffled))
