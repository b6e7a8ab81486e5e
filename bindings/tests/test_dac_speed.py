"""What DAC does to train faster changes no number: the heads computed without the modules' calls are
the modules' own outputs bit for bit (gradients included), and the multi-tensor Adam step used while
training leaves the optimizer's saved settings as they were. (Seeded checkpoints, which depend on every
bit, are compared in test_dac_learning.)"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.logger import configure
from torch import nn

import piste
from piste.dac import DAC, DACPolicy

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
                th.autograd.grad(sum((h[k] * weights[k]).sum() for k in h), params, allow_unused=True)
                for h in (got, want)
            ]
            for (name, _), a, b in zip(pol.named_parameters(), *grads):
                assert (a is None) == (b is None) and (a is None or th.equal(a, b)), (name, batch, high, low)


def test_training_leaves_the_optimizers_saved_settings_as_they_were() -> None:
    env = piste.make_vec_env(2, 1, rules="foil", opponent="stationary", seed=0)
    try:
        model = DAC("MlpPolicy", env, n_steps=16, n_epochs=1, batch_size=32, seed=0, device="cpu")
        model.set_logger(configure(None, []))
        before = model.policy.optimizer.state_dict()["param_groups"]
        model.learn(32)
    finally:
        env.close()
    after = model.policy.optimizer.state_dict()["param_groups"]
    assert model._n_updates == 1
    assert [{k: v for k, v in g.items() if k != "lr"} for g in after] == [
        {k: v for k, v in g.items() if k != "lr"} for g in before
    ]
