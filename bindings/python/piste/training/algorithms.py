"""The learning algorithms piste trains (scenario `learner.algorithm`) and exports (actor files),
each named once: adding one is one line of `_TABLE`.
"""

from __future__ import annotations

from typing import NamedTuple


class Algorithm(NamedTuple):
    """One learning algorithm, as piste uses it."""

    name: str
    #: Trains from fresh rollouts (PPO, A2C, DAC) rather than a replay buffer.
    on_policy: bool
    #: The default networks: hidden layers of the policy (actor) and of the value function (critic),
    #: the activation and the learning rate (the paper's Table 1 and SB3's defaults).
    policy_net: list[int]
    value_net: list[int]
    activation: str
    learning_rate: float


_TABLE = (
    Algorithm("PPO", True, [128, 64], [128, 64], "tanh", 3e-4),
    Algorithm("SAC", False, [256], [256, 256], "relu", 3e-4),
    Algorithm("A2C", True, [128, 64], [128, 64], "tanh", 7e-4),
    Algorithm("TD3", False, [400, 300], [400, 300], "relu", 1e-3),
    # TD3's code without its target smoothing and delayed updates; SB3's defaults are TD3's.
    Algorithm("DDPG", False, [400, 300], [400, 300], "relu", 1e-3),
    # piste's own (piste.dac): the DAC authors' bodies, each (64, 64) ReLU, and starting rate.
    Algorithm("DAC", True, [64, 64], [64, 64], "relu", 3e-4),
)

#: Every algorithm by name, in the order the docs list them.
BY_NAME: dict[str, Algorithm] = {a.name: a for a in _TABLE}
ALGORITHMS: tuple[str, ...] = tuple(BY_NAME)
ON_POLICY: tuple[str, ...] = tuple(a.name for a in _TABLE if a.on_policy)
#: name -> (policy_net, value_net, activation, learning_rate), the shape scenario defaults take.
NETWORKS: dict[str, tuple[list[int], list[int], str, float]] = {
    a.name: (a.policy_net, a.value_net, a.activation, a.learning_rate) for a in _TABLE
}
