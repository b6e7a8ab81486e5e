"""piste.PisteEnv and gymnasium.make("piste/Match-v0"): the checkers, seeding, infos, sides, rendering."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import piste
from _helpers import SHORT, headless_env, only_warnings, virtual_display

# The advice gymnasium gives for piste's spaces: the actions are in [-2, 2] (the paper's range), the
# observations are unbounded.
GYM_ADVICE = (
    "we recommend using a symmetric and normalized space",
    "Box observation space minimum value is -infinity",
    "Box observation space maximum value is infinity",
)


def run_episode(env: gym.Env, seed: int | None, actions_seed: int = 0) -> tuple[list, list, list]:
    rng = np.random.default_rng(actions_seed)
    obs, _ = env.reset(seed=seed)
    seen, rewards, infos = [obs], [], []
    while True:
        obs, r, term, trunc, info = env.step(rng.uniform(-2, 2, 10).astype(np.float32))
        seen.append(obs)
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            return seen, rewards, infos


def test_gymnasium_check_env_gives_only_the_space_advice() -> None:
    env = gym.make("piste/Match-v0", opponent="random", random_init=0.05, render_mode="rgb_array")
    with only_warnings(*GYM_ADVICE):
        # The "human" mode needs a display, so the loop over every declared mode is replaced by a check
        # of the mode in use.
        check_env(env.unwrapped, skip_render_check=True)
        env.unwrapped.reset(seed=0)
        frame = env_render_passive_checker(env.unwrapped)
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


def test_the_warning_filter_fails_on_other_warnings() -> None:
    with pytest.raises(AssertionError, match="unexpected warnings"):
        with only_warnings(*GYM_ADVICE):
            gym.logger.warn("A Box observation space minimum value is -infinity.")
            gym.logger.warn("something else")


def test_sb3_check_env_gives_only_the_normalisation_advice() -> None:
    with only_warnings("symmetric and normalized Box action space"):
        sb3_check_env(piste.PisteEnv(opponent="lunge"), warn=True)


def test_spaces_and_make_arguments() -> None:
    env = gym.make(
        "piste/Match-v0", rules="epee", opponent="retreat", params={"time_limit": 50}, random_init=0.1, side="right"
    )
    base = env.unwrapped
    assert isinstance(base, piste.PisteEnv)
    assert base.action_space == gym.spaces.Box(-2, 2, (10,), np.float32)
    assert base.observation_space == gym.spaces.Box(-np.inf, np.inf, (60,), np.float32)
    assert base.rules.endswith("epee.rules") and base.side == "right"
    obs, info = env.reset(seed=4)
    assert info["opponent"] == "retreat"
    # time feature: steps / time_limit, from the override
    obs, *_ = env.step(np.zeros(10, np.float32))
    assert obs[20] == pytest.approx(1 / 50)


@pytest.mark.parametrize("sport", ["foil", "epee", "sabre", "foil_bout"])
def test_every_shipped_sport_plays_through_the_same_entry_point(sport: str) -> None:
    env = gym.make("piste/Match-v0", rules=sport, opponent="lunge", params={"time_limit": 40})
    _, rewards, infos = run_episode(env, seed=1)
    assert infos[-1]["cause"] is not None and "episode" in infos[-1]
    assert infos[-1]["episode"]["l"] == len(rewards)
    assert infos[-1]["episode"]["r"] == pytest.approx(sum(rewards), abs=1e-3)


def test_reset_seed_repeats_and_reset_without_seed_moves_on() -> None:
    env = piste.PisteEnv(random_init=0.1, params=SHORT)
    a = run_episode(env, seed=7)
    b = run_episode(env, seed=7)
    np.testing.assert_array_equal(np.array(a[0]), np.array(b[0]))
    assert a[1] == b[1]
    nxt = run_episode(env, seed=None)
    assert not np.array_equal(nxt[0][0], a[0][0]), "reset() must start the next episode, not repeat episode 0"
    # Episode 1 of seed 7 is env 0's second episode in the batch engine too.
    vec = piste.make_vec_env(1, 1, seed=7, random_init=0.1, params=SHORT)
    vec.reset()
    rng = np.random.default_rng(0)
    for _ in range(len(a[1])):
        obs, _, done, infos = vec.step(rng.uniform(-2, 2, (1, 10)).astype(np.float32))
    assert done[0]
    np.testing.assert_array_equal(infos[0]["terminal_observation"], a[0][-1])
    np.testing.assert_array_equal(obs[0], nxt[0][0])


def test_unseeded_first_reset_draws_a_seed() -> None:
    a, _ = piste.PisteEnv(random_init=0.1).reset()
    b, _ = piste.PisteEnv(random_init=0.1).reset()
    assert not np.array_equal(a, b)


# The match reward of the final state, from the left (learner) fencer's view; it is paid on the
# episode's last step, once the counter-touch window has passed.
FOIL_MATCH_REWARD = {
    "hit(left)": 10,
    "hit(right)": -10,
    "double": 0,
    "foul(left)": -5,
    "foul(right)": 5,
    "double_foul": -5,
    "timeout": -5,
}


@pytest.mark.parametrize("seed", [2, 3])
def test_info_holds_verdict_opponent_and_terms_that_add_up(seed: int) -> None:
    env = piste.PisteEnv(opponent="lunge", random_init=0.05)
    names = env.term_names
    assert names == ["agent_near", "opponent_near", "energy"]
    _, rewards, infos = run_episode(env, seed=seed)
    assert infos[-1]["end_step"] == len(rewards)
    for t, (r, info) in enumerate(zip(rewards, infos), start=1):
        assert info["opponent"] == "lunge"
        for key in ("state", "winner", "cause", "decided_step", "end_step", "score"):
            assert key in info
        match = r - sum(info[f"reward_{n}"] for n in names)
        if t == len(rewards):
            assert match == pytest.approx(FOIL_MATCH_REWARD[info["state"]], abs=1e-4), info
        else:
            # Before the end the reward is the shaped terms alone (float32 sums).
            assert match == pytest.approx(0, abs=1e-5), (t, info)


def test_right_side_sees_the_mirror_of_left() -> None:
    left = piste.PisteEnv(side="left", opponent="stationary")
    right = piste.PisteEnv(side="right", opponent="stationary")
    ol, _ = left.reset(seed=0)
    orr, _ = right.reset(seed=0)
    # No start noise: the two fencers' positions are mirror images, so their observations match.
    np.testing.assert_array_equal(ol, orr)
    a = np.linspace(-1, 1, 10, dtype=np.float32)
    ol, rl, *_ = left.step(a)
    orr, rr, *_ = right.step(a)
    np.testing.assert_allclose(ol, orr, atol=1e-5)
    assert rl == pytest.approx(rr, abs=1e-5)


def test_step_returns_copies() -> None:
    env = piste.PisteEnv()
    o0, _ = env.reset(seed=0)
    o1, *_ = env.step(np.ones(10, np.float32))
    o2, *_ = env.step(np.ones(10, np.float32))
    o3, *_ = env.step(np.ones(10, np.float32))
    for o in (o0, o1, o2, o3):
        assert o.flags.owndata
    assert not np.array_equal(o0, o3)


def test_max_episode_steps_truncates() -> None:
    env = piste.PisteEnv(max_episode_steps=5)
    env.reset(seed=0)
    for _ in range(4):
        _, _, term, trunc, info = env.step(np.zeros(10, np.float32))
        assert not (term or trunc)
    _, _, term, trunc, info = env.step(np.zeros(10, np.float32))
    assert trunc and not term and info["episode"]["l"] == 5
    with pytest.raises(piste.ConfigError, match="reset"):
        env.step(np.zeros(10, np.float32))


def test_rgb_array_shows_the_last_step_of_an_episode() -> None:
    env = piste.PisteEnv(opponent="lunge", render_mode="rgb_array", width=160, height=120, params={"time_limit": 30})
    env.reset(seed=0)
    first = env.render()
    while True:
        _, _, term, trunc, _ = env.step(np.zeros(10, np.float32))
        if term or trunc:
            break
    last = env.render()
    assert first.shape == last.shape == (120, 160, 3)
    # The lunging opponent has moved: the episode's end is drawn, not the next episode's start.
    assert not np.array_equal(first, last)
    env.close()


def test_human_mode_without_a_display_constructs_and_render_warns_once(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    for env in (piste.PisteEnv(render_mode="human"), piste.parallel_env(render_mode="human")):
        env.reset(seed=0)
        with only_warnings("DISPLAY") as seen:
            assert env.render() is None
            assert env.render() is None
        assert len(seen) == 1, seen
        env.close()
    with pytest.raises(piste.ConfigError, match="render_mode"):
        piste.PisteEnv(render_mode="video")


def _check_env_defaults(env: dict[str, str]) -> list[str]:
    script = Path(__file__).with_name("check_env_defaults.py")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.splitlines()
    assert lines[0] == "ok", proc.stdout
    return lines[1:]


def test_gymnasium_check_env_with_its_defaults_passes_headless() -> None:
    warned = _check_env_defaults(headless_env())
    assert sum("DISPLAY" in w for w in warned) == 1, warned  # the human mode's render(), once
    assert not [
        w for w in warned if not any(a in w for a in (*GYM_ADVICE, "DISPLAY", "different from the unwrapped"))
    ], warned


def test_gymnasium_check_env_with_its_defaults_passes_on_a_display() -> None:
    with virtual_display() as display:
        env = headless_env()
        env["DISPLAY"] = display
        warned = _check_env_defaults(env)
    assert not any("DISPLAY" in w for w in warned), warned  # the viewer window opened


def test_rendering_then_training_in_one_process_does_not_crash() -> None:
    # OSMesa's libLLVM and triton's clash when triton loads second (a segfault when SB3 builds its
    # policy); piste's rendering loads them in the order that works. A fresh interpreter, so the
    # order is the one this test sets up.
    script = (
        "import piste\n"
        "from stable_baselines3 import PPO\n"
        "env = piste.PisteEnv(render_mode='rgb_array', width=64, height=48)\n"
        "env.reset(seed=0)\n"
        "assert env.render().shape == (48, 64, 3)\n"
        "PPO('MlpPolicy', env, n_steps=32, batch_size=16, n_epochs=1, seed=0, device='cpu').learn(32)\n"
        "print('ok')\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-2000:]


def test_every_camera_renders_and_an_unknown_one_is_refused_at_once() -> None:
    import piste
    from piste.errors import ConfigError

    frames = {}
    for camera in ("side", "top", "follow"):
        env = piste.PisteEnv(opponent="lunge", render_mode="rgb_array", width=64, height=48, camera=camera)
        env.reset(seed=0)
        first = env.render()
        for _ in range(20):
            env.step(np.zeros(10, np.float32))
        later = env.render()
        assert first.shape == later.shape == (48, 64, 3)
        assert not np.array_equal(first, later), f"{camera}: the lunging opponent moved"
        frames[camera] = first
        env.close()
    assert not np.array_equal(frames["side"], frames["top"])
    assert not np.array_equal(frames["side"], frames["follow"])
    with pytest.raises(ConfigError, match="unknown camera 'behind'"):
        piste.PisteEnv(render_mode="rgb_array", camera="behind")
