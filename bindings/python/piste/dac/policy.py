"""DAC's network: the option-critic heads of the authors' `OptionGaussianActorCriticNet`, with the
running mean/std observation normaliser inside it (so it is saved, loaded and exported with the
weights and the engine sees what `predict` sees)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from torch import nn

from piste.dac.equations import deterministic_option, pi_hat

ACTIVATIONS = {"ReLU": nn.ReLU, "Tanh": nn.Tanh}


def _body(n_in: int, net_arch: list[int], activation: type[nn.Module]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in net_arch:
        lin = nn.Linear(n_in, width)
        nn.init.orthogonal_(lin.weight, 1.0)  # DeepRL's layer_init: orthogonal, zero bias
        nn.init.zeros_(lin.bias)
        layers += [lin, activation()]
        n_in = width
    return nn.Sequential(*layers)


def _head(n_in: int, n_out: int) -> nn.Linear:
    lin = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(lin.weight, 1e-3)  # the authors' heads start near zero (layer_init(..., 1e-3))
    nn.init.zeros_(lin.bias)
    return lin


def state_shapes(n_obs: int, n_act: int, net_arch: list[int], num_options: int) -> dict[str, tuple[int, ...]]:
    """The shape of every entry of the state dict `DACPolicy` has for these sizes, by name, computed
    without building a module: a checkpoint's weights are checked against it (and its parameter count
    against `piste.limits.MAX_PARAMETERS`) before any torch memory is taken."""
    k, h = num_options, (net_arch[-1] if net_arch else n_obs)
    out: dict[str, tuple[int, ...]] = {"std_param": (k, n_act), "act_centre": (n_act,), "act_half": (n_act,)}
    out.update({f"obs_{b}": (n_obs,) for b in ("mean", "var")})
    out["obs_count"] = ()
    out.update({f"obs_{b}": (n_obs,) for b in ("scale", "shift")})

    def net(prefix: str, n_out: int) -> None:
        n_in = n_obs
        for i, width in enumerate(net_arch):  # (Linear, activation) pairs: the Linears are at even indices
            out[f"{prefix}.0.{2 * i}.weight"], out[f"{prefix}.0.{2 * i}.bias"] = (width, n_in), (width,)
            n_in = width
        out[f"{prefix}.1.weight"], out[f"{prefix}.1.bias"] = (n_out, h), (n_out,)

    net("master", k)
    net("critic", k)
    for o in range(k):
        net(f"option_pi.{o}", n_act)
    for o in range(k):
        net(f"option_beta.{o}", 1)
    return out


def _run(chains: list[list[nn.Linear]], x: th.Tensor, activation: type[nn.Module]) -> list[th.Tensor]:
    """Each network's output on x: the very tensor operations its modules make, in the same order and
    on the same shapes (so the same bits, gradients included), without the modules' calls. (Fusing the
    networks' products would change the bits: a product's summation order depends on its shape.)

    A function, not a method: SB3 writes the names of the policy class's methods into a checkpoint."""
    act: Any = th.relu if activation is nn.ReLU else th.tanh if activation is nn.Tanh else activation()
    linear = nn.functional.linear
    outs = []
    for chain in chains:
        y = x
        for lin in chain:
            # (The module's own dict: `lin.weight` goes through Module.__getattr__, slow this often.)
            p = lin._parameters
            y = linear(y, p["weight"], p["bias"])  # type: ignore[arg-type]  # (a Linear's weight is set)
            if lin is not chain[-1]:
                y = act(y)
        outs.append(y)
    return outs


class DACPolicy(BasePolicy):
    """pi(o|s) (master), beta_o(s) (terminations), pi_o(a|s) (Gaussian intra-option policies) and
    q(s, o) (the shared critic), each on its own (64, 64) ReLU body as the authors build them (actor
    body for the master, critic body for q, and per option a policy body and a termination body).

    The intra-option mean is tanh(W h + b) mapped onto the action bounds (the authors' tanh mean, which
    is the identity map for their [-1, 1] actions); the standard deviation is softplus of a free
    parameter per option and action (0 at the start: 0.69). Observations pass first through
    `clamp((obs - mean) / sqrt(var + 1e-8), -10, 10)` with running statistics (DeepRL's
    MeanStdNormalizer), updated by the algorithm on every collected step and frozen during updates.
    """

    # The spaces are Boxes (checked by the algorithm); the buffers are registered in __init__.
    observation_space: spaces.Box
    action_space: spaces.Box
    act_centre: th.Tensor
    act_half: th.Tensor
    obs_mean: th.Tensor
    obs_var: th.Tensor
    obs_count: th.Tensor
    obs_scale: th.Tensor
    obs_shift: th.Tensor

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        lr_schedule: Any,
        net_arch: list[int] | tuple[int, ...] = (64, 64),
        activation_fn: type[nn.Module] | str = "ReLU",
        num_options: int = 4,
        obs_clip: float = 10.0,
        adam_eps: float = 1e-5,
        use_sde: bool = False,
        **_: Any,
    ) -> None:
        super().__init__(observation_space, action_space, squash_output=False)
        if use_sde:
            raise ValueError("DAC has no state-dependent exploration (use_sde)")
        act = ACTIVATIONS[activation_fn] if isinstance(activation_fn, str) else activation_fn
        self.net_arch = [int(w) for w in net_arch]
        self.activation_fn = act
        self.num_options = int(num_options)
        self.obs_clip = float(obs_clip)
        self.adam_eps = float(adam_eps)
        n_obs = int(np.prod(observation_space.shape))
        n_act = int(np.prod(action_space.shape))
        k, h = self.num_options, (self.net_arch[-1] if self.net_arch else n_obs)
        self.master = nn.Sequential(_body(n_obs, self.net_arch, act), _head(h, k))
        self.critic = nn.Sequential(_body(n_obs, self.net_arch, act), _head(h, k))
        self.option_pi = nn.ModuleList(
            nn.Sequential(_body(n_obs, self.net_arch, act), _head(h, n_act)) for _ in range(k)
        )
        self.option_beta = nn.ModuleList(nn.Sequential(_body(n_obs, self.net_arch, act), _head(h, 1)) for _ in range(k))
        self.std_param = nn.Parameter(th.zeros(k, n_act))
        low, high = np.asarray(action_space.low, np.float32), np.asarray(action_space.high, np.float32)
        self.register_buffer("act_centre", th.as_tensor((high + low) / 2))
        self.register_buffer("act_half", th.as_tensor((high - low) / 2))
        # The normaliser: float64 statistics, and the float32 affine map the network (and the export) apply.
        self.register_buffer("obs_mean", th.zeros(n_obs, dtype=th.float64))
        self.register_buffer("obs_var", th.ones(n_obs, dtype=th.float64))
        self.register_buffer("obs_count", th.tensor(1e-4, dtype=th.float64))
        self.register_buffer("obs_scale", th.ones(n_obs))
        self.register_buffer("obs_shift", th.zeros(n_obs))
        self.optimizer = th.optim.Adam(self.parameters(), lr=lr_schedule(1), eps=self.adam_eps)
        # Each network's Linear layers in order (`heads` runs them as tensors, not as modules).
        chain = lambda net: [m for m in net.modules() if isinstance(m, nn.Linear)]  # noqa: E731
        self._chains: dict[str, list[list[nn.Linear]]] = {
            "critic": [chain(self.critic)],
            "master": [chain(self.master)],
            "beta": [chain(b) for b in self.option_beta],
            "pi": [chain(p) for p in self.option_pi],
        }

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            net_arch=self.net_arch,
            activation_fn=self.activation_fn,
            num_options=self.num_options,
            obs_clip=self.obs_clip,
            adam_eps=self.adam_eps,
        )
        return data

    # ---- the normaliser ----------------------------------------------------------------------------

    def update_normaliser(self, obs: np.ndarray) -> None:
        """Welford's parallel update of the running mean/variance with a batch (N, obs) of raw observations."""
        b = self._buffers  # (read once: each `self.obs_...` goes through Module.__getattr__, every step)
        obs_mean, obs_var, obs_count = b["obs_mean"], b["obs_var"], b["obs_count"]
        assert obs_mean is not None and obs_var is not None and obs_count is not None
        x = th.as_tensor(np.asarray(obs, np.float64).reshape(len(obs), -1), device=obs_mean.device)
        n = float(x.shape[0])
        mean, var = x.mean(0), x.var(0, unbiased=False)
        total = obs_count + n
        delta = mean - obs_mean
        obs_mean += delta * n / total
        obs_var.copy_((obs_var * obs_count + var * n + delta**2 * obs_count * n / total) / total)
        obs_count.copy_(total)
        scale = 1.0 / th.sqrt(obs_var + 1e-8)
        self.obs_scale.copy_(scale.float())
        self.obs_shift.copy_((-obs_mean * scale).float())

    def normalise(self, obs: th.Tensor) -> th.Tensor:
        return th.clamp(obs.float() * self.obs_scale + self.obs_shift, -self.obs_clip, self.obs_clip)

    # ---- the heads -----------------------------------------------------------------------------------

    def heads(self, x: th.Tensor, high: bool = True, low: bool = True) -> dict[str, th.Tensor]:
        """The heads on normalised observations x (B, obs): q (B, K) always; with `high` the master
        (B, K) = pi(.|s) and beta (B, K); with `low` mean (B, K, A) and std (K, A). (An update of one
        MDP evaluates only what its loss reads.)"""
        c = self._chains
        names = ["critic", *(["master", "beta"] if high else []), *(["pi"] if low else [])]
        outs = _run([chain for n in names for chain in c[n]], x, self.activation_fn)
        k = self.num_options
        out = {"q": outs[0]}
        if high:
            out["master"] = th.softmax(outs[1], dim=-1)
            out["beta"] = th.cat([th.sigmoid(b) for b in outs[2 : 2 + k]], dim=1)
        if low:
            out["mean"] = th.stack([self.act_centre + self.act_half * th.tanh(p) for p in outs[-k:]], dim=1)
            out["std"] = nn.functional.softplus(self.std_param)
        return out

    def forward(self, obs: th.Tensor, deterministic: bool = False) -> th.Tensor:
        raise NotImplementedError("DAC's policy needs the previous option: call predict(obs, state, episode_start)")

    def _predict(self, observation: th.Tensor | dict[str, th.Tensor], deterministic: bool = False) -> th.Tensor:
        raise NotImplementedError("DAC's policy needs the previous option: call predict(obs, state, episode_start)")

    def step(
        self, obs: th.Tensor, prev_option: th.Tensor, episode_start: th.Tensor, deterministic: bool
    ) -> tuple[th.Tensor, th.Tensor]:
        """One call-and-return step: the option (pi_hat, or its deterministic argmax) and the action
        (a draw from that option's Gaussian, or its mean). Returns (option (B,), action (B, A))."""
        h = self.heads(self.normalise(obs))
        idx = th.arange(obs.shape[0], device=obs.device)
        if deterministic:
            option = deterministic_option(h["master"], h["beta"], prev_option, episode_start)
            return option, h["mean"][idx, option]
        option = th.distributions.Categorical(probs=pi_hat(h["master"], h["beta"], prev_option, episode_start)).sample()
        action = th.distributions.Normal(h["mean"][idx, option], h["std"][option]).sample()
        return option, action

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """SB3's recurrent-policy convention: `state` is what the previous call returned (here a 1-tuple
        holding each env's current option), `episode_start` marks envs whose episode begins now (their
        option is drawn afresh from the master policy). Actions are clipped to the action space."""
        self.set_training_mode(False)
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == len(self.observation_space.shape)
        obs = obs.reshape(-1, *self.observation_space.shape)
        n = obs.shape[0]
        if state is None:
            prev, start = np.zeros(n, np.int64), np.ones(n, bool)
        else:
            prev = np.asarray(state[0], np.int64).reshape(n)
            start = np.zeros(n, bool) if episode_start is None else np.asarray(episode_start, bool).reshape(n)
        if state is not None and (prev.min() < 0 or prev.max() >= self.num_options):
            raise ValueError(
                f"state holds option {int(prev.max())}; this policy has options 0 to {self.num_options - 1}"
            )
        with th.no_grad():
            t = lambda a: th.as_tensor(a, device=self.device)  # noqa: E731
            option, action = self.step(t(obs).reshape(n, -1), t(prev), t(start), deterministic)
        actions = np.clip(
            action.cpu().numpy().reshape(n, *self.action_space.shape), self.action_space.low, self.action_space.high
        )
        options = option.cpu().numpy().astype(np.int64)
        if single:
            return actions[0], (options,)
        return actions, (options,)
