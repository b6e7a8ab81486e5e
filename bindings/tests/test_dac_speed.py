"""What DAC does to train faster changes no number: the heads computed without the modules' calls are
the modules' own outputs bit for bit (gradients included), and its Adam step, gradient clipping,
Gaussian and option draw are torch's bit for bit. (Seeded checkpoints, which depend on every
bit, are compared in test_dac_learning.)"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from torch import nn

from piste.dac import DACPolicy
from piste.dac.equations import gaussian_entropy, gaussian_log_prob, sample_option
from piste.dac.optim import adam_step, clip_grad_norm

th.set_num_threads(1)


def module_heads(pol: Any, x: th.Tensor, high: bool, low: bool) -> dict[str, th.Tensor]:
    """The heads as the networks' modules compute them, one call each."""
    out = {"q": pol.critic(x)}
    if high:
        out["master"] = th.softmax(pol.master(x), dim=-1)
        out["beta"] = th.cat([th.sigmoid(b(x)) for b in pol.option_beta], dim=1)
    if low:
        out["mean"] = th.stack([pol.act_centre + pol.act_half * th.tanh(p(x)) for p in pol.option_pi], dim=1)
        out["std"] = nn.functional.softplus(pol.std_param)
    return out


@pytest.mark.parametrize(
    ("net_arch", "activation", "options", "n_obs", "n_act"),
    [([64, 64], "ReLU", 4, 60, 10), ([16], "Tanh", 3, 60, 10), ([], "ReLU", 4, 7, 3), ([16, 8], "ReLU", 2, 2, 1)],
)
def test_the_heads_are_the_modules_outputs_bit_for_bit_with_their_gradients(
    net_arch: list[int], activation: str, options: int, n_obs: int, n_act: int
) -> None:
    pol = DACPolicy(
        spaces.Box(-5, 5, (n_obs,), np.float32),
        spaces.Box(-2, 2, (n_act,), np.float32),
        lambda _: 1e-3,
        net_arch=net_arch,
        activation_fn=activation,
        num_options=options,
    )
    g = th.Generator().manual_seed(0)
    with th.no_grad():
        for p in pol.parameters():  # away from the near-zero heads of the start
            p.add_(th.randn(p.shape, generator=g) * 0.3)
    params = list(pol.parameters())
    for batch in (1, 8, 37, 64):
        x = th.randn(batch, n_obs, generator=g) * 3
        for high, low in ((True, True), (True, False), (False, True)):
            got, want = pol.heads(x, high=high, low=low), module_heads(pol, x, high, low)
            assert got.keys() == want.keys()
            for k in want:
                assert th.equal(got[k], want[k]), (k, batch, high, low)
            weights = {k: th.randn(v.shape, generator=g) for k, v in want.items()}
            grads = [
                th.autograd.grad(th.stack([(h[k] * weights[k]).sum() for k in h]).sum(), params, allow_unused=True)
                for h in (got, want)
            ]
            for (name, _), a, b in zip(pol.named_parameters(), *grads):
                assert (a is None) == (b is None) and (a is None or th.equal(a, b)), (name, batch, high, low)


def test_dacs_adam_step_is_torchs_bit_for_bit() -> None:
    """Over steps where some parameters have no gradient (as each MDP's update leaves the other's
    networks) and the learning rate changes, as DAC's update does."""
    shapes = [(64, 60), (64,), (64, 64), (4, 64), (1,), (4, 10)] * 3

    def run(step: Any) -> list[th.Tensor]:
        params = [nn.Parameter(th.randn(s, generator=th.Generator().manual_seed(i))) for i, s in enumerate(shapes)]
        opt = th.optim.Adam(params, lr=3e-4, eps=1e-5)
        grads = th.Generator().manual_seed(1)
        for i in range(60):
            for j, p in enumerate(params):
                p.grad = None if (i // 3 + j) % 4 == 0 else th.randn(p.shape, generator=grads)
            opt.param_groups[0]["lr"] = 3e-4 * (1 + i / 10)
            step(opt)
        return [*params, *(t for s in opt.state.values() for t in s.values())]

    want, got = run(lambda opt: opt.step()), run(adam_step)
    assert len(got) == len(want) == 4 * len(shapes)
    assert all(th.equal(a, b) for a, b in zip(got, want))


def test_dacs_gradient_clipping_is_torchs_bit_for_bit() -> None:
    for scale in (1e-3, 1.0, 30.0):  # below the limit (left as they are) and above it (scaled)
        grads = [
            th.randn(s, generator=th.Generator().manual_seed(i)) * scale
            for i, s in enumerate([(64, 60), (64,), (4, 10)])
        ]
        clipped: list[list[Any]] = []
        for clip in (lambda ps: th.nn.utils.clip_grad_norm_(ps, 0.5), lambda ps: clip_grad_norm(ps, 0.5)):
            params = [nn.Parameter(th.zeros(g.shape)) for g in grads]
            for p, g in zip(params, grads):
                p.grad = g.clone()
            params.append(nn.Parameter(th.zeros(3)))  # without a gradient: left out of the norm
            clip(params)
            clipped.append([p.grad for p in params[:-1]])
        assert all(th.equal(a, b) for a, b in zip(*clipped)), scale
        assert scale < 1 or not th.equal(clipped[1][0], grads[0]), scale


def test_the_gaussian_and_the_option_draw_are_torchs_distributions_bit_for_bit() -> None:
    g = th.Generator().manual_seed(0)
    mean, std = th.randn(64, 10, generator=g), th.rand(64, 10, generator=g) + 0.05
    x = mean + std * th.randn(64, 10, generator=g) * 3
    normal = th.distributions.Normal(mean, std)
    assert th.equal(gaussian_log_prob(x, mean, std), normal.log_prob(x))
    assert th.equal(gaussian_entropy(std), normal.entropy())
    probs = th.softmax(th.randn(64, 4, generator=g), -1) * 0.999  # not quite normalised, as pi_hat may be
    th.manual_seed(5)
    want = th.distributions.Categorical(probs=probs).sample()
    th.manual_seed(5)
    assert th.equal(sample_option(probs), want)
    th.manual_seed(6)
    want = normal.sample()
    th.manual_seed(6)
    assert th.equal(th.normal(mean, std), want)  # the rollout's draw of the action
