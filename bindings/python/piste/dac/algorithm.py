"""DAC, the Double Actor-Critic architecture for learning options (Zhang and Whiteson, NeurIPS 2019,
arXiv 1904.12691), as a stable-baselines3 on-policy algorithm, written from the paper's equations.

Point by point against the paper (and the authors' configuration, their `ASquaredCPPOAgent`):

- Options: K = `num_options` (4) options, each an intra-option policy pi_o(a|s) (a diagonal Gaussian)
  and a termination function beta_o(s) (a sigmoid), plus a master policy pi(o|s) (a softmax), all in
  `DACPolicy`, each on a (64, 64) ReLU body.
- The high MDP: state (s_t, o_{t-1}), action o_t, policy pi_hat(o | s, o_prev) = (1 - beta_{o_prev}(s))
  1[o = o_prev] + beta_{o_prev}(s) pi(o|s) (`equations.pi_hat`); it is the call-and-return execution
  of the options written as one policy, so drawing o_t from it *is* "terminate o_{t-1} with
  probability beta, then draw from the master".
- The low MDP: state (s_t, o_t), action a_t, policy pi_bar(a | (s, o)) = pi_o(a|s).
- Both MDPs are driven by the same samples: each step of a rollout stores o_{t-1}, o_t and a_t, with
  log pi_hat(o_t | s_t, o_{t-1}) and log pi_{o_t}(a_t | s_t) (`DACRolloutBuffer`).
- One critic q(s, o) serves both: the low MDP's value is q(s_t, o_t); the high MDP's value is
  v_hat(s_t, o_{t-1}) = sum_o pi_hat(o | s_t, o_{t-1}) q(s_t, o) (`equations.high_value`).
- Each MDP gets its own GAE(0.95) advantage from its own value (`equations.gae`), and each is
  optimised with PPO (ratio clip 0.2, entropy 0.01, 5 epochs of minibatches of 64, gradient norm 0.5,
  value loss 0.5 (ret - v)^2 on the MDP's own value of the shared critic, `freeze_v` False); every
  iteration optimises both (`learning = all`), in an order drawn afresh (as the authors shuffle it),
  the high MDP updating master and terminations, the low MDP the intra-option policies. No termination
  regulariser (`beta_weight` 0).
- The option at an episode start is drawn from the master policy pi(o|s) (pi_hat with no previous
  option).
- Adam (eps 1e-5) with the two-stage exponential learning rate: 3e-4 to 1e-3 over the first 25% of
  training, then 1e-3 to 5e-5 (`TwoStageLR`).
- Observations: a running mean/std normaliser (clip 10) inside the policy, updated on every collected
  step and frozen while optimising; rollouts store the normalised observations, as the authors do.

Where piste differs: the intra-option mean tanh(.) is mapped onto the action bounds (the identity for
[-1, 1]; piste's controls are [-2, 2]), and after the last step of a rollout the low MDP bootstraps
from v_hat (the expected q of the next option) rather than a drawn next option.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

from piste.dac.buffer import DACRolloutBuffer, rollout_bytes
from piste.dac.equations import gaussian_entropy, gaussian_log_prob, high_value, pi_hat, ppo_loss, sample_option
from piste.dac.io import MEMBER, DACFile, read_dac_file, save_dac
from piste.dac.optim import adam_step, clip_grad_norm
from piste.dac.policy import DACPolicy
from piste.errors import CheckpointError
from piste.limits import memory_problem


class TwoStageLR:
    """The authors' learning rate: exponential from `start` to `peak` over the first `warmup` of
    training, then exponential from `peak` to `end`. Progress comes from SB3's `progress_remaining`,
    or from `driver.fraction` when a driver is given (piste's runner trains in segments)."""

    def __init__(
        self, start: float = 3e-4, peak: float = 1e-3, end: float = 5e-5, warmup: float = 0.25, driver: Any = None
    ) -> None:
        self.start, self.peak, self.end, self.warmup, self.driver = start, peak, end, warmup, driver

    def __call__(self, progress_remaining: float) -> float:
        f = self.driver.fraction if self.driver is not None else 1.0 - progress_remaining
        f = min(1.0, max(0.0, float(f)))
        if f < self.warmup:
            return self.start * (self.peak / self.start) ** (f / self.warmup)
        return self.peak * (self.end / self.peak) ** ((f - self.warmup) / (1.0 - self.warmup))

    def describe(self) -> dict[str, Any]:
        return {"kind": "two_stage", "start": self.start, "peak": self.peak, "end": self.end, "warmup": self.warmup}


class DAC(OnPolicyAlgorithm):
    """Double Actor-Critic with PPO on both augmented MDPs; defaults are the authors' configuration.

    `predict(obs, state, episode_start, deterministic)` carries each env's current option in `state`
    (a 1-tuple of an int array), as SB3's recurrent policies carry theirs. `save` writes an SB3 zip with
    a readable `dac.json` beside `policy.pth`; `DAC.load` reads only those two (no unpickling).
    """

    policy_aliases = {"MlpPolicy": DACPolicy}
    # DAC's policy is a BasePolicy with options, not an ActorCriticPolicy: what OnPolicyAlgorithm does with
    # one (collect_rollouts, train) is DAC's own below.
    policy: DACPolicy  # type: ignore[assignment]
    action_space: spaces.Box
    rollout_buffer: DACRolloutBuffer

    def __init__(
        self,
        policy: str | type[DACPolicy] = "MlpPolicy",
        env: Any = None,
        learning_rate: Any = None,
        n_steps: int = 2048,
        batch_size: int = 64,
        n_epochs: int = 5,
        gamma: float = 0.99,
        gae_lambda: float = 0.95,
        clip_range: float = 0.2,
        ent_coef: float = 0.01,
        vf_coef: float = 0.5,
        max_grad_norm: float = 0.5,
        num_options: int = 4,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        pk = dict(policy_kwargs or {})
        pk.setdefault("num_options", num_options)
        # OnPolicyAlgorithm's signature asks for an ActorCriticPolicy; DAC's is its own (see `policy` above).
        sb3_policy: Any = policy
        super().__init__(
            sb3_policy,
            env,
            learning_rate=TwoStageLR() if learning_rate is None else learning_rate,
            n_steps=n_steps,
            gamma=gamma,
            gae_lambda=gae_lambda,
            ent_coef=ent_coef,
            vf_coef=vf_coef,
            max_grad_norm=max_grad_norm,
            use_sde=False,
            sde_sample_freq=-1,
            rollout_buffer_class=DACRolloutBuffer,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=pk,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
            supported_action_spaces=(spaces.Box,),
        )
        self.batch_size, self.n_epochs, self.clip_range = int(batch_size), int(n_epochs), float(clip_range)
        self.num_options = int(pk["num_options"])
        self._last_options: np.ndarray | None = None
        self._option_stats: dict[str, float] = {}
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        super()._setup_model()
        self._last_options = np.zeros(self.n_envs, np.int64)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_option_stats"]

    # ---- rollouts -----------------------------------------------------------------------------------

    def collect_rollouts(  # type: ignore[override]  # DAC collects into its own buffer (_setup_model)
        self, env: Any, callback: Any, rollout_buffer: DACRolloutBuffer, n_rollout_steps: int
    ) -> bool:
        assert self._last_obs is not None
        self.policy.set_training_mode(False)
        rollout_buffer.reset()
        callback.on_rollout_start()
        if self._last_options is None or len(self._last_options) != env.num_envs:
            self._last_options = np.zeros(env.num_envs, np.int64)
        pol, dev = self.policy, self.device
        idx = th.arange(env.num_envs, device=dev)
        for _ in range(n_rollout_steps):
            # A Box observation space (SB3 checks it), and the starts that the last step returned.
            assert isinstance(self._last_obs, np.ndarray) and self._last_episode_starts is not None
            starts = np.asarray(self._last_episode_starts, bool)
            # (inference_mode: no_grad without autograd's bookkeeping; every tensor made here ends as numpy.)
            with th.inference_mode():
                pol.update_normaliser(self._last_obs)
                x = pol.normalise(th.as_tensor(self._last_obs, device=dev))
                h = pol.heads(x)
                prev = th.as_tensor(self._last_options, device=dev)
                ph = pi_hat(h["master"], h["beta"], prev, th.as_tensor(starts, device=dev))
                option = sample_option(ph)
                mean, std = h["mean"][idx, option], h["std"][option]
                action = th.normal(mean, std)  # Normal(mean, std).sample()
                log_bar = gaussian_log_prob(action, mean, std).sum(-1)
                log_hat = th.log(ph[idx, option].clamp_min(1e-12))
                q = h["q"][idx, option]
                v_hat = high_value(ph, h["q"])
                beta_prev = h["beta"][idx, prev]
            actions = action.cpu().numpy()
            new_obs, rewards, dones, infos = env.step(np.clip(actions, self.action_space.low, self.action_space.high))
            self.num_timesteps += env.num_envs
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            opt = option.cpu().numpy()
            for i in np.flatnonzero(dones):
                if infos[i].get("terminal_observation") is not None and infos[i].get("TimeLimit.truncated", False):
                    rewards[i] += (
                        self.gamma * self._v_hat(infos[i]["terminal_observation"][None], opt[i : i + 1], False)[0]
                    )
            rollout_buffer.add_dac(
                x.cpu().numpy(),
                actions,
                rewards,
                self._last_episode_starts,
                opt,
                self._last_options.copy(),
                q.cpu().numpy(),
                v_hat.cpu().numpy(),
                log_bar.cpu().numpy(),
                log_hat.cpu().numpy(),
                beta_prev.cpu().numpy(),
            )
            self._last_obs, self._last_episode_starts, self._last_options = new_obs, dones, opt
        last = self._v_hat(new_obs, self._last_options, np.asarray(dones, bool))
        rollout_buffer.compute_dac_advantages(last, dones)
        self._option_stats = self._rollout_option_stats(rollout_buffer)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    def _v_hat(self, obs: np.ndarray, prev: np.ndarray, start: Any) -> np.ndarray:
        """v_hat(s, o_prev) of raw observations (normalised with the current statistics)."""
        with th.no_grad():
            h = self.policy.heads(self.policy.normalise(th.as_tensor(np.asarray(obs), device=self.device)), low=False)
            st = th.as_tensor(np.broadcast_to(np.asarray(start, bool), (len(prev),)).copy(), device=self.device)
            return (
                high_value(pi_hat(h["master"], h["beta"], th.as_tensor(prev, device=self.device), st), h["q"])
                .cpu()
                .numpy()
            )

    def _rollout_option_stats(self, b: DACRolloutBuffer) -> dict[str, float]:
        starts = b.episode_starts.astype(bool)
        switched = ~starts & (b.options != b.prev_options)
        segments = int(starts.sum() + switched.sum()) + int((~starts[0]).sum())  # the first row continues segments
        stats = {f"options/usage_{k}": float((b.options == k).mean()) for k in range(self.num_options)}
        stats["options/mean_duration"] = float(b.options.size / max(1, segments))
        stats["options/termination_rate"] = float(b.betas_prev[~starts].mean()) if (~starts).any() else 0.0
        stats["options/switch_rate"] = float(switched.sum() / max(1, (~starts).sum()))
        return stats

    # ---- optimisation ---------------------------------------------------------------------------------

    def train(self) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        logs: dict[str, list[float]] = {}
        optimizer, params = self.policy.optimizer, list(self.policy.parameters())
        for mdp in np.random.permutation(["hat", "bar"]):
            for _ in range(self.n_epochs):
                for s in self.rollout_buffer.dac_batches(self.batch_size):
                    loss, facts = self._loss(str(mdp), s)
                    for p in params:  # optimizer.zero_grad(), without its per-call overhead
                        p.grad = None
                    loss.backward()
                    clip_grad_norm(params, self.max_grad_norm)
                    adam_step(optimizer)
                    for k, v in facts.items():
                        logs.setdefault(k, []).append(v)
        self._n_updates += 1
        for k, vs in logs.items():
            self.logger.record(f"train/{k}", float(np.mean(vs)))
        for name, value in self._option_stats.items():
            self.logger.record(name, value)
        b = self.rollout_buffer
        var = np.var(b.returns)
        self.logger.record(
            "train/explained_variance", float(1 - np.var(b.returns - b.values) / var) if var > 0 else math.nan
        )
        self.logger.record("train/std", float(th.nn.functional.softplus(self.policy.std_param.detach()).mean()))
        self.logger.record("train/n_updates", self._n_updates)
        self.logger.record("train/clip_range", self.clip_range)

    def _loss(self, mdp: str, s: Any) -> tuple[th.Tensor, dict[str, float]]:
        h = self.policy.heads(s.observations, high=mdp == "hat", low=mdp == "bar")
        idx = th.arange(len(s.options), device=self.device)
        if mdp == "hat":  # the high MDP: pi_hat over options, value v_hat
            ph = pi_hat(h["master"], h["beta"], s.prev_options, s.episode_starts)
            logp = th.log(ph[idx, s.options].clamp_min(1e-12))
            old, adv, ret = s.log_pi_hat, s.adv_hat, s.ret_hat
            entropy = -(ph * th.log(ph.clamp_min(1e-12))).sum(-1)
            value = high_value(ph, h["q"])
        else:  # the low MDP: the option's Gaussian, value q(s, o)
            std = h["std"][s.options]
            logp = gaussian_log_prob(s.actions, h["mean"][idx, s.options], std).sum(-1)
            old, adv, ret = s.log_pi_bar, s.adv_bar, s.ret_bar
            entropy = gaussian_entropy(std).sum(-1)
            value = h["q"][idx, s.options]
        policy_loss = ppo_loss(logp, old, adv, self.clip_range)
        value_loss = ((ret - value) ** 2).mean()
        ent = entropy.mean()
        loss = policy_loss - self.ent_coef * ent + self.vf_coef * value_loss
        with th.no_grad():
            diff = logp - old
            ratio = th.exp(diff)
            kl = ((ratio - 1) - diff).mean()
            clipped = (th.abs(ratio - 1) > self.clip_range).float().mean()
            # One read of all six (a float() of each is a call and a tensor each, every minibatch).
            facts = th.stack([policy_loss, value_loss, ent, kl, clipped, loss]).tolist()
        keys = ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction")
        return loss, {**{f"{k}_{mdp}": v for k, v in zip(keys, facts)}, "loss": facts[-1]}

    def learn(
        self,
        total_timesteps: int,
        callback: Any = None,
        log_interval: int = 1,
        tb_log_name: str = "DAC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> DAC:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _setup_learn(self, *args: Any, **kwargs: Any) -> Any:
        out = super()._setup_learn(*args, **kwargs)
        if self._last_options is None or len(self._last_options) != self.n_envs:
            self._last_options = np.zeros(self.n_envs, np.int64)
        return out

    # ---- checkpoints ------------------------------------------------------------------------------------

    def save(self, path: Any, exclude: Any = None, include: Any = None) -> None:
        save_dac(self, path, exclude=exclude, include=include)

    def _sb3_save(self, path: Any, exclude: Any = None, include: Any = None) -> None:
        super().save(path, exclude=exclude, include=include)

    @classmethod
    def load(
        cls,
        path: Any,
        env: Any = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs: Any,
    ) -> DAC:
        """Loads a DAC checkpoint without unpickling anything (`load_dac`)."""
        return load_dac(path, env=env, device=device, custom_objects=custom_objects, **kwargs)


def _fill(policy: DACPolicy, f: DACFile, optimizer: bool) -> None:
    """Loads the checked weights (and the optimizer's state) into a policy built to `f`'s sizes."""
    try:
        policy.load_state_dict(f.weights, strict=True)
        if optimizer and f.optimizer is not None:
            policy.optimizer.load_state_dict(f.optimizer)
    except (RuntimeError, ValueError, KeyError, TypeError, IndexError) as e:
        raise CheckpointError(f"{f.where}: the weights do not fit the network {MEMBER} describes: {e}") from None
    for name, value in policy.state_dict().items():
        if value.is_floating_point() and not bool(value.isfinite().all()):
            raise CheckpointError(f"{f.where}: policy.pth holds non-finite values in {name}")


def load_dac_policy(path: Any, device: Any = "cpu") -> DACPolicy:
    """The policy of a DAC checkpoint with its weights, and no algorithm around it: what an export to
    an actor file (an opponent, an evaluation) needs. No rollout buffer is built, whatever `n_steps`
    and `n_envs` the file says.

    Raises:
        CheckpointError, PisteIOError: as `piste.dac.io.read_dac_file`.
    """
    f = read_dac_file(path)
    policy = DACPolicy(
        f.observation_space,
        f.action_space,
        lambda _: 0.0,  # its optimizer never steps
        num_options=f.hyperparameters["num_options"],
        **f.policy_kwargs,
    ).to(device)
    _fill(policy, f, optimizer=False)
    policy.set_training_mode(False)
    return policy


def load_dac(
    path: Any, env: Any = None, device: Any = "auto", custom_objects: dict[str, Any] | None = None, **_: Any
) -> DAC:
    """A trainable `DAC` model from a checkpoint, built from `dac.json` and loaded with its weights (no
    unpickling). `env`, when given, must have the checkpoint's spaces; `custom_objects` may replace
    `learning_rate` (as SB3's `load` allows). Its rollout buffer (`n_steps` x the env's count, or the
    file's `n_envs`) is refused before it is built when it needs more memory than is available.

    Raises:
        CheckpointError, PisteIOError: as `piste.dac.io.read_dac_file`, and weights that do not fit the network.
    """
    f = read_dac_file(path)
    lr = f.learning_rate
    rate: Any = (
        TwoStageLR(lr["start"], lr["peak"], lr["end"], lr["warmup"]) if lr["kind"] == "two_stage" else lr["value"]
    )
    if custom_objects and "learning_rate" in custom_objects:
        rate = custom_objects["learning_rate"]
    n_envs = env.num_envs if env is not None and hasattr(env, "num_envs") else f.n_envs
    n_steps = f.hyperparameters["n_steps"]
    need = n_steps * n_envs * rollout_bytes(f.observation_space.shape[0], f.action_space.shape[0])
    problem = memory_problem(need, f"n_steps = {n_steps} with n_envs = {n_envs}: the rollout buffer")
    if problem is not None:
        raise CheckpointError(f"{f.where}: {MEMBER}: {problem}")
    model = DAC(
        "MlpPolicy",
        None,
        learning_rate=rate,
        seed=f.seed,
        device=device,
        _init_setup_model=False,
        policy_kwargs=dict(f.policy_kwargs),
        **f.hyperparameters,
    )
    model.observation_space = f.observation_space
    model.action_space = f.action_space
    model.n_envs = n_envs
    model._setup_model()
    _fill(model.policy, f, optimizer=True)
    model.num_timesteps = f.num_timesteps
    model._n_updates = f.n_updates
    if env is not None:
        try:
            model.set_env(env)
        except (ValueError, AssertionError) as e:
            raise CheckpointError(f"{f.where}: the env does not fit the checkpoint: {e}") from None
    return model
