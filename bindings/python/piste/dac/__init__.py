"""DAC (Double Actor-Critic, Zhang and Whiteson 2019): the option-learning algorithm of the paper's
section 5.2, as a stable-baselines3 algorithm in piste's own torch code.

    >>> from piste.dac import DAC
    >>> model = DAC("MlpPolicy", env, seed=0).learn(100_000)   # the authors' configuration by default
    >>> model.save("runs/dac_foil.zip")
    >>> model = DAC.load("runs/dac_foil.zip")                 # no unpickling
    >>> action, state = model.predict(obs, state=None, episode_start=None, deterministic=True)
"""

from piste.dac.algorithm import DAC, TwoStageLR, load_dac
from piste.dac.io import is_dac_checkpoint, read_dac
from piste.dac.policy import DACPolicy

__all__ = ["DAC", "DACPolicy", "TwoStageLR", "is_dac_checkpoint", "load_dac", "read_dac"]
