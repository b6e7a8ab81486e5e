"""The learner of a run: an SB3 algorithm (or piste's DAC) made from [learner] as Table 1 and the
scenario say, or loaded from a checkpoint, with the runner's learning-rate schedule and logger."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from piste.seeds import derive_seed
from piste.training.algorithms import BY_NAME

if TYPE_CHECKING:
    from piste.training.lr_schedule import LRSchedule


class Learners:
    """Makes and loads the learners of one run."""

    def __init__(self, data: dict[str, Any], out: Path, schedule: LRSchedule) -> None:
        self.data = data
        self.algo: str = data["learner"]["algorithm"]
        self.row = BY_NAME[self.algo]
        self.tb = out / "tb"
        self.schedule = schedule

    def hyperparameters(self) -> dict[str, Any]:
        hp = dict(self.data["learner"]["hyperparameters"])
        n = self.data["env"]["n_envs"]
        a = self.row
        if a.rollout == "n_steps" and "batch_size" in a.parameters():
            # A minibatch is at most one rollout of every env.
            steps = hp.get("n_steps", a.default("n_steps"))
            hp["batch_size"] = min(hp.get("batch_size", a.default("batch_size")), steps * n)
        if isinstance(hp.get("train_freq"), list):
            hp["train_freq"] = tuple(hp["train_freq"])
        return hp

    def new(self, env: Any, stage_index: int) -> Any:
        """A fresh learner for the stage, seeded by (scenario seed, "learner", stage index)."""
        model = self._build(env, derive_seed(self.data["scenario"]["seed"], "learner", stage_index))
        self._set_logger(model)
        return model

    def _build(self, env: Any, seed: int | None) -> Any:
        """The learner the scenario describes (seed None: no generator is seeded, none of the env's)."""
        from torch import nn

        L = self.data["learner"]
        act = {"tanh": nn.Tanh, "relu": nn.ReLU}[L["activation"]]
        if self.row.on_policy:
            arch: Any = {"pi": list(L["policy_net"]), "vf": list(L["value_net"])}
        else:
            arch = {"pi": list(L["policy_net"]), "qf": list(L["value_net"])}
        if self.algo == "DAC":
            arch = list(L["policy_net"])  # every DAC body (master, critic, options) has this shape
        return self.row.cls()(
            "MlpPolicy",
            env,
            learning_rate=self.rate(),
            policy_kwargs={"net_arch": arch, "activation_fn": act},
            seed=seed,
            device=L["device"],
            verbose=0,
            **self.hyperparameters(),
        )

    def _set_logger(self, model: Any) -> None:
        from stable_baselines3.common.logger import configure

        model.set_logger(configure(str(self.tb), ["tensorboard"]))

    def rate(self) -> Any:
        """The learning rate handed to the algorithm: the runner's schedule, or for DAC with a constant
        schedule the DAC authors' two-stage one scaled to start at `learning_rate`, driven by the same progress."""
        L = self.data["learner"]
        if self.algo == "DAC" and L["lr_schedule"] == "constant":
            from piste.dac import TwoStageLR

            lr = self.schedule.start
            return TwoStageLR(lr, lr * 1e-3 / 3e-4, lr * 5e-5 / 3e-4, driver=self.schedule)
        return self.schedule

    def load(self, path: Path, env: Any, sha256: str | None, buffers: dict[str, Any] | None = None) -> Any:
        """The learner saved at `path`, read only if its bytes have the sha256 the manifest recorded,
        and with nothing in it unpickled (`buffers`: the episode buffers the resume state kept)."""
        rate = self.rate()
        device = self.data["learner"]["device"]
        if self.algo == "DAC":
            # DAC's own loader reads JSON and weights only (no unpickling).
            model = self.row.cls().load(path, env=env, device=device, custom_objects={"learning_rate": rate})
            # The zip's SB3 `data` (written in attribute order) records the learner as it was made: its
            # keyword arguments (dac.json names the activation instead) and its spaces early (a model
            # built from dac.json gets them last). As made, so later checkpoints are the same bytes.
            made = self._build(env, None)
            model.policy_kwargs = made.policy_kwargs
            now = model.__dict__
            order = [k for k in made.__dict__ if k in now] + [k for k in now if k not in made.__dict__]
            model.__dict__ = {k: now[k] for k in order}
        else:
            from piste.files import vouched_bytes
            from piste.training.safe_load import load_sb3

            model = load_sb3(
                self.row.cls(),
                vouched_bytes(path, sha256, "checkpoint"),
                path,
                env=env,
                device=device,
                reference=lambda: self._build(env, None),
                rate=rate,
                buffers=buffers,
            )
        # SB3 rebuilds the schedule from learning_rate; keep ours so the runner drives it.
        from stable_baselines3.common.utils import FloatSchedule

        model.learning_rate = rate
        model.lr_schedule = FloatSchedule(rate)
        self._set_logger(model)
        return model
