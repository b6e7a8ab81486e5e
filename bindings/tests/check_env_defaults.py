"""Gymnasium's own check with its default arguments, as a user runs it: every declared render mode
is made, reset and rendered. Run as a script (by test_foil_env.py, and by test_wheel.py in a fresh
install); prints "ok", then each warning's text on a line of its own."""

import warnings

import gymnasium as gym
from gymnasium.utils.env_checker import check_env

import piste  # noqa: F401 (registers piste/Match-v0)

with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    env = gym.make("piste/Match-v0")
    check_env(env)
    env.close()
print("ok")
for w in caught:
    print(str(w.message).replace("\n", " "))
