"""The learning algorithms piste trains (scenario `learner.algorithm`) and exports (actor files), each
named once: adding one is one line of `_TABLE`. Everything piste needs to know of an algorithm is in its
row or read from its class (the defaults of its hyperparameters, by `Algorithm.default`), never written
out again where it is used.
"""

from __future__ import annotations

import functools
import importlib
import inspect
from typing import Any, NamedTuple


class Algorithm(NamedTuple):
    """One learning algorithm, as piste uses it."""

    name: str
    #: Its class as `module:attribute`: SB3's, or piste's own DAC. Named by path and imported on first
    #: use (`cls`), as Gymnasium names an env's entry point: the table itself imports neither torch nor
    #: the algorithms, so the lowest layer of piste (`piste.limits`) reads it.
    path: str
    #: The hyperparameter that counts a rollout's steps per env: "n_steps" (a fresh rollout before each
    #: update) or "train_freq" (the steps between updates).
    rollout: str
    #: What the learner keeps between updates: "rollout" (the last rollout, `n_steps` per env) or
    #: "replay" (a replay buffer of `buffer_size` steps, saved beside each checkpoint).
    buffer: str
    #: The actor file it exports to: "network" (`piste.actor_file.FORMAT_VERSION`) or "options" (version 3).
    actor: str
    #: The default networks: hidden layers of the policy (actor) and of the value function (critic),
    #: the activation and the learning rate (the paper's Table 1 and SB3's defaults).
    policy_net: list[int]
    value_net: list[int]
    activation: str
    learning_rate: float

    @property
    def on_policy(self) -> bool:
        """Trains from fresh rollouts (PPO, A2C, DAC) rather than a replay buffer."""
        return self.buffer == "rollout"

    def cls(self) -> Any:
        """The algorithm's class (importing it, and so torch, on first use)."""
        module, _, attribute = self.path.partition(":")
        return getattr(importlib.import_module(module), attribute)

    def parameters(self) -> dict[str, Any]:
        """The class's constructor parameters (but `self`) with their defaults, in order."""
        return _parameters(self.path)

    def default(self, key: str) -> Any:
        """The class's default for hyperparameter `key`."""
        return self.parameters()[key]


@functools.cache
def _parameters(path: str) -> dict[str, Any]:
    module, _, attribute = path.partition(":")
    init = getattr(importlib.import_module(module), attribute).__init__
    return {k: p.default for k, p in inspect.signature(init).parameters.items() if k != "self"}


_TABLE = (
    Algorithm("PPO", "stable_baselines3:PPO", "n_steps", "rollout", "network", [128, 64], [128, 64], "tanh", 3e-4),
    Algorithm("SAC", "stable_baselines3:SAC", "train_freq", "replay", "network", [256], [256, 256], "relu", 3e-4),
    Algorithm("A2C", "stable_baselines3:A2C", "n_steps", "rollout", "network", [128, 64], [128, 64], "tanh", 7e-4),
    Algorithm("TD3", "stable_baselines3:TD3", "train_freq", "replay", "network", [400, 300], [400, 300], "relu", 1e-3),
    # TD3's code without its target smoothing and delayed updates; SB3's defaults are TD3's.
    Algorithm(
        "DDPG", "stable_baselines3:DDPG", "train_freq", "replay", "network", [400, 300], [400, 300], "relu", 1e-3
    ),
    # piste's own (piste.dac): the DAC authors' bodies, each (64, 64) ReLU, and starting rate.
    Algorithm("DAC", "piste.dac:DAC", "n_steps", "rollout", "options", [64, 64], [64, 64], "relu", 3e-4),
)

#: Every algorithm by name, in the order the docs list them.
BY_NAME: dict[str, Algorithm] = {a.name: a for a in _TABLE}
ALGORITHMS: tuple[str, ...] = tuple(BY_NAME)
ON_POLICY: tuple[str, ...] = tuple(a.name for a in _TABLE if a.on_policy)
#: name -> (policy_net, value_net, activation, learning_rate), the shape scenario defaults take.
NETWORKS: dict[str, tuple[list[int], list[int], str, float]] = {
    a.name: (a.policy_net, a.value_net, a.activation, a.learning_rate) for a in _TABLE
}


def algorithm_class(name: str) -> Any:
    """The class of an algorithm named in [learner]: SB3's, or piste's own DAC."""
    return BY_NAME[name].cls()
