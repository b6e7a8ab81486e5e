"""Values that once exhausted the machine, failed after the training, or were silently ignored: each is
refused by the first check with a message naming the value and its bound (or now simply works)."""

from __future__ import annotations

import json
import struct
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import piste
from piste import _native
from piste.errors import CheckpointError, ConfigError, PisteError, PisteIOError

FOIL = str(piste.sport_path("foil"))


# ---- counts have bounds; threads are clamped; a batch's memory is estimated first ----------------


def test_a_huge_batch_is_refused_before_anything_is_allocated() -> None:
    with pytest.raises(ConfigError, match=r"n_envs = 1000000 is above the limit of 65536"):
        piste.make_vec_env(1_000_000)
    with pytest.raises(ConfigError, match=r"n_envs = 100000000000000000000000 is above the limit"):
        piste.make_vec_env(10**23)
    with pytest.raises(ConfigError, match=r"threads = 100000 is above the limit of 1024"):
        piste.make_vec_env(2, threads=100_000)
    # The engine itself refuses too (every caller of Batch::new), with the same bound.
    with pytest.raises(ConfigError, match=r"threads = 100000 is above the limit of 1024 threads"):
        _native.Engine(FOIL, 2, 100_000, [], 0.0, "learner", "stationary")


def test_threads_are_clamped_to_the_envs() -> None:
    assert _native.check_batch(2, 64) == 2
    assert _native.check_batch(64, 8) == 8


def test_the_memory_estimate_refuses_what_will_not_fit_naming_the_figure() -> None:
    have = _native.available_bytes()
    assert have is not None and have > 0
    per_env = 512 << 10
    n = min(_native.MAX_ENVS, have // per_env + 16)
    if n * per_env <= have:
        pytest.skip("this machine has room for the largest batch piste allows")
    with pytest.raises(
        ConfigError,
        match=rf"n_envs = {n} needs about .* of memory \(0.5 MB per env\); the (memory available|address-space limit)",
    ):
        _native.check_batch(n, 1)


# ---- seeds: every one in [0, 2**64) is valid, and derived seeds wrap ----------------------------


def test_derived_seeds_wrap_and_keep_every_value_that_did_not_overflow() -> None:
    from piste.seeds import half_seed, pairing_seed

    for seed in (0, 1, 12345, 2**63, 2**64 - 2):
        assert half_seed(seed, 0) == seed and half_seed(seed, 1) == seed + 1
        assert pairing_seed(seed % 2**32, 2, 3) == seed % 2**32 + 2003
    assert half_seed(2**64 - 1, 1) == 0
    assert pairing_seed(2**64 - 1, 0, 1) == 0


def test_every_pairing_of_a_field_past_1000_players_has_its_own_seed() -> None:
    from piste.seeds import pairing_seed

    n = 1002
    seeds = [pairing_seed(7, i, j) for i in range(n) for j in range(i + 1, n)]
    assert len(set(seeds)) == len(seeds) == n * (n - 1) // 2
    # Where seed + 1000 i + j repeats no other pairing's seed it is still the seed; (0, 1002) no longer
    # takes (1, 2)'s.
    assert pairing_seed(7, 3, 999) == 7 + 3999 and pairing_seed(7, 1, 2) == 7 + 1002 != pairing_seed(7, 0, 1002)


def test_the_largest_seed_evaluates_to_the_end() -> None:
    from piste.evaluation import evaluate

    r = evaluate("lunge", "stationary", "foil", 2, 2**64 - 1, n_envs=1)
    assert r["episodes"] == 2 and r["seed"] == 2**64 - 1
    # The second half's seed wrapped to 0: B on the left, as seed 0's first half with B as A.
    assert [h["seed"] for h in r["halves"]] == [2**64 - 1, 0]
    other = evaluate("stationary", "lunge", "foil", 2, 0, n_envs=1)
    assert r["halves"][1]["state_hash"] == other["halves"][0]["state_hash"]
    with pytest.raises(ConfigError, match=r"2\*\*64"):
        evaluate("lunge", "stationary", "foil", 2, 2**64)
    with pytest.raises(ConfigError, match="episodes must be a whole number >= 1, not 0"):
        evaluate("lunge", "stationary", "foil", 0, 0)


# ---- an env belongs to its thread; a closed env refuses ---------------------------------------


def _in_thread(fn: Callable[[], object]) -> BaseException | None:
    out: list[BaseException | None] = [None]

    def run() -> None:
        try:
            fn()
        except BaseException as e:  # noqa: BLE001 (PanicException derives from BaseException)
            out[0] = e

    t = threading.Thread(target=run, name="second")
    t.start()
    t.join()
    return out[0]


@pytest.mark.parametrize("make", ["PisteEnv", "make_vec_env", "parallel_env", "Arena"])
def test_an_env_used_from_a_second_thread_raises_a_piste_error(make: str) -> None:
    env = {
        "PisteEnv": lambda: piste.PisteEnv(),
        "make_vec_env": lambda: piste.make_vec_env(1),
        "parallel_env": lambda: piste.parallel_env(),
        "Arena": lambda: piste.Arena("foil"),
    }[make]()
    call = {
        "PisteEnv": lambda: env.reset(seed=0),
        "make_vec_env": lambda: env.reset(),
        "parallel_env": lambda: env.reset(seed=0),
        "Arena": lambda: env.xml,
    }[make]
    err = _in_thread(call)
    assert isinstance(err, PisteError), repr(err)
    assert "belongs to the thread that made it" in str(err) and "second" in str(err)
    call()  # the owner still can


def test_a_closed_foil_env_refuses_to_step() -> None:
    env = piste.PisteEnv()
    env.reset(seed=0)
    env.close()
    with pytest.raises(ConfigError, match="closed"):
        env.step(np.zeros(10, np.float32))
    with pytest.raises(ConfigError, match="closed"):
        env.reset(seed=0)


# ---- misleading messages ----------------------------------------------------------------------


def test_a_folder_given_as_rules_is_called_a_folder(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="is a folder, not a rule file"):
        piste.sport_path(tmp_path)


def _actor_bytes(weight: float, big_layers: int = 8) -> bytes:
    """A fencer actor (60 -> 10) of dense layers whose weights are all `weight` (finite), then one
    alternating +1/-1 layer: with large weights the activations overflow (the engine sums in f64)
    to infinity, and the last layer makes inf - inf = NaN."""
    import hashlib

    layers = [np.full((10, 60), weight, "<f4")] + [np.full((10, 10), weight, "<f4")] * (big_layers - 1)
    layers.append(np.tile(np.array([1, -1] * 5, "<f4"), (10, 1)))
    meta = json.dumps({"format": "piste-actor", "algorithm": "PPO"}).encode()
    body = b"PISTEACT" + struct.pack("<II", 1, len(meta)) + meta + struct.pack("<III", 60, 10, len(layers))
    for w in layers:
        body += struct.pack("<BII", 1, w.shape[1], w.shape[0]) + w.tobytes() + np.zeros(w.shape[0], "<f4").tobytes()
    body += struct.pack("<B", 1) + np.full(10, -2, "<f4").tobytes() + np.full(10, 2, "<f4").tobytes()
    return body + hashlib.sha256(body).digest()


def test_an_actor_whose_outputs_are_nan_is_refused_at_load(tmp_path: Path) -> None:
    from piste.players.resolve import resolve_opponent

    good = tmp_path / "good.piste-actor"
    good.write_bytes(_actor_bytes(0.01))
    assert resolve_opponent(good) == str(good)
    bad = tmp_path / "bad.piste-actor"
    bad.write_bytes(_actor_bytes(3e38))
    assert np.isnan(_native.actor_act(str(bad), np.ones((1, 60), np.float32))).any()  # what the engine would play
    with pytest.raises(CheckpointError, match="actor produced NaN"):
        resolve_opponent(bad)
    with pytest.raises(CheckpointError, match="actor produced NaN"):
        piste.PisteEnv(opponent=str(bad))


def test_a_damaged_cached_actor_beside_its_zip_is_exported_again(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import PPO

    from piste.players.resolve import resolve_opponent

    class Spaces(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (60,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (10,), np.float32)

    zip_path = tmp_path / "p.zip"
    PPO("MlpPolicy", Spaces(), n_steps=8, batch_size=8, device="cpu", policy_kwargs={"net_arch": [4]}).save(zip_path)
    actor = Path(resolve_opponent(zip_path))
    good = actor.read_bytes()
    damaged = bytearray(good)
    damaged[-40] ^= 0xFF  # inside the weights: the header (and its recorded sha256) still reads fine
    actor.write_bytes(bytes(damaged))
    assert resolve_opponent(zip_path) == str(actor)
    assert actor.read_bytes() == good


# ---- run folders: --out, --resume, tampered run.json, leftovers -------------------------------


SCENARIO = """
[scenario]
seed = 3
[env]
n_envs = 2
[learner]
hyperparameters = { n_steps = 8, batch_size = 8 }
[[stage]]
name = "one"
steps = 16
opponent = "stationary"
"""


@pytest.fixture
def scenario_file(tmp_path: Path) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(SCENARIO)
    return p


def _prepare(sc, out: Path, resume: bool = False):
    from piste.training.runner import Runner

    return Runner(sc, out, progress=False, resume=resume)._open_folder()


def test_resume_refuses_a_different_seed_steps_scale_or_edited_scenario(scenario_file: Path, tmp_path: Path) -> None:
    from piste.training.scenario import load

    out = tmp_path / "run"
    _prepare(load(scenario_file), out)
    assert _prepare(load(scenario_file), out, resume=True) is None  # the same scenario resumes
    with pytest.raises(ConfigError, match=r"scenario\.seed is 4 now, 3 in the run"):
        _prepare(load(scenario_file, seed=4), out, resume=True)
    with pytest.raises(ConfigError, match=r"stage\[0\]\.steps is 32 now, 16 in the run.*run\.steps_scale"):
        _prepare(load(scenario_file, steps_scale=2.0), out, resume=True)
    scenario_file.write_text(SCENARIO.replace("n_envs = 2", "n_envs = 4"))
    with pytest.raises(ConfigError, match=r"env\.n_envs is 4 now, 2 in the run"):
        _prepare(load(scenario_file), out, resume=True)
    # A comment changes the file's bytes but not what the run does.
    scenario_file.write_text("# a note\n" + SCENARIO)
    assert _prepare(load(scenario_file), out, resume=True) is None


def test_a_tampered_run_json_is_one_clear_error(scenario_file: Path, tmp_path: Path) -> None:
    from piste.training.scenario import load

    out = tmp_path / "run"
    _prepare(load(scenario_file), out)
    for text in ("[1, 2]", "{", json.dumps({"format": 1, "scenario": "x"})):
        (out / "run.json").write_text(text)
        with pytest.raises(ConfigError, match=r"run\.json: not a run\.json piste wrote"):
            _prepare(load(scenario_file), out, resume=True)


def test_resume_removes_the_temporary_files_a_kill_left(scenario_file: Path, tmp_path: Path) -> None:
    from piste.training.scenario import load

    out = tmp_path / "run"
    _prepare(load(scenario_file), out)
    left = out / "checkpoints" / ".manifest.json.x1y2.tmp"
    left.write_text("half")
    kept = out / "checkpoints" / "notes.txt"
    kept.write_text("mine")
    _prepare(load(scenario_file), out, resume=True)
    assert not left.exists() and kept.read_text() == "mine"


def test_out_naming_a_file_or_an_unwritable_place_is_one_clear_error(scenario_file: Path, tmp_path: Path) -> None:
    from piste.training.scenario import load

    f = tmp_path / "a_file"
    f.write_text("mine")
    with pytest.raises(ConfigError, match="names a file, not a folder"):
        _prepare(load(scenario_file), f)
    assert f.read_text() == "mine"
    with pytest.raises(PisteIOError, match="cannot create the run folder"):
        _prepare(load(scenario_file), Path("/proc/piste-cannot-be-here/run"))


def test_resume_loads_only_files_the_manifest_vouches_for(tmp_path: Path) -> None:
    from piste.training.checkpoints import load_state, save_state

    p = tmp_path / "x.state"
    sha = save_state({"step": 1}, p)
    assert load_state(p, sha) == {"step": 1}
    p.write_bytes(p.read_bytes() + b"\x00")
    with pytest.raises(PisteIOError, match="not the file the run's manifest recorded"):
        load_state(p, sha)
    with pytest.raises(PisteIOError, match="no sha256 is recorded"):
        load_state(p, None)
