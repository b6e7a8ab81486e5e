"""Checkpoint opponents: SB3 checkpoints exported into piste actor files and evaluated by the engine in
Rust. The engine's actions must equal SB3's `predict(obs, deterministic=True)` within 1e-5 for PPO, A2C,
SAC and TD3; bad actor files must give a clear piste error; exporting must never overwrite a user's file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import nn

import piste
from piste import _native
from piste.actor_file import SUFFIX, default_actor_path, is_actor_file, read_actor_metadata
from piste.errors import CheckpointError, ConfigError, PisteError, PisteIOError
from piste.players.actor import export_actor
from piste.players.resolve import resolve_opponent

stable_baselines3 = pytest.importorskip("stable_baselines3")
from stable_baselines3 import A2C, PPO, SAC, TD3  # noqa: E402

FOIL = str(piste.sport_path("foil"))
TOLERANCE = 1e-5


class FencerSpaces(gym.Env):
    """Just the spaces of piste's foil env, for building SB3 models: random observations, no physics."""

    def __init__(self, low: Any = -2.0, high: Any = 2.0) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (60,), np.float32)
        self.action_space = gym.spaces.Box(
            np.asarray(low, np.float32) * np.ones(10, np.float32),
            np.asarray(high, np.float32) * np.ones(10, np.float32),
        )
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._t = 0
        return self.np_random.normal(size=60).astype(np.float32), {}

    def step(self, action):
        self._t += 1
        obs = self.np_random.normal(size=60).astype(np.float32)
        return obs, float(-np.square(action).mean()), False, self._t >= 16, {}


def engine_observations(n_envs: int = 4, steps: int = 60) -> np.ndarray:
    """Observations of both fencers from real foil matches (lunge against random, with start noise)."""
    e = _native.Engine(FOIL, n_envs, 1, [], 0.1, "lunge", "random")
    rows = [e.views(e.reset(5))["obs"].reshape(-1, 60).copy()]
    for _ in range(steps):
        rows.append(e.views(e.step())["obs"].reshape(-1, 60).copy())
    return np.concatenate(rows).astype(np.float32)


@pytest.fixture(scope="module")
def observations() -> np.ndarray:
    real = engine_observations()
    # Plus a few far outside the usual range, where clipping and tanh saturation matter.
    wide = np.random.default_rng(1).normal(0.0, 5.0, (64, 60)).astype(np.float32)
    return np.concatenate([real, wide])


def build(algo: str, env: gym.Env, **kw: Any) -> Any:
    torch.manual_seed(0)
    if algo == "PPO":
        return PPO("MlpPolicy", env, n_steps=32, batch_size=16, n_epochs=1, seed=0, device="cpu", **kw)
    if algo == "A2C":
        return A2C("MlpPolicy", env, n_steps=8, seed=0, device="cpu", **kw)
    if algo == "SAC":
        return SAC("MlpPolicy", env, buffer_size=256, learning_starts=8, batch_size=8, seed=0, device="cpu", **kw)
    if algo == "TD3":
        return TD3("MlpPolicy", env, buffer_size=256, learning_starts=8, batch_size=8, seed=0, device="cpu", **kw)
    raise AssertionError(algo)


def spread_outputs(model: Any, algo: str) -> None:
    """Scales the last layer so actions reach the clip bounds (PPO, A2C) or tanh's saturation (SAC, TD3):
    SB3's initial action layer is tiny (orthogonal, gain 0.01), which would leave the clip untested."""
    with torch.no_grad():
        if algo in ("PPO", "A2C"):
            model.policy.action_net.weight.mul_(60.0)
            model.policy.action_net.bias.add_(1.0)
        else:
            last = [m for m in model.actor.mu.modules() if isinstance(m, nn.Linear)][-1]
            last.weight.mul_(3.0)


# (algorithm, policy_kwargs / algorithm kwargs, action bounds): the four defaults, trained a few steps,
# then variants that read other net_arch, activations, gSDE and bounds from the model.
CASES: dict[str, tuple[str, dict[str, Any], tuple[Any, Any], bool]] = {
    "PPO": ("PPO", {}, (-2.0, 2.0), True),
    "A2C": ("A2C", {}, (-2.0, 2.0), True),
    "SAC": ("SAC", {}, (-2.0, 2.0), True),
    "TD3": ("TD3", {}, (-2.0, 2.0), True),
    "PPO-relu-split": (
        "PPO",
        {
            "policy_kwargs": {
                "net_arch": {"pi": [32, 16], "vf": [8]},
                "activation_fn": nn.ReLU,
                "share_features_extractor": False,
            }
        },
        (-2.0, 2.0),
        False,
    ),
    "PPO-sde-squash": (
        "PPO",
        {"use_sde": True, "policy_kwargs": {"squash_output": True, "net_arch": [24]}},
        (-1.0, 3.0),
        False,
    ),
    "A2C-elu-bounds": (
        "A2C",
        {"policy_kwargs": {"net_arch": [16, 16, 16], "activation_fn": nn.ELU}},
        ([-2.0] * 5 + [-0.5] * 5, [2.0] * 5 + [1.5] * 5),
        False,
    ),
    "SAC-sde": (
        "SAC",
        {"use_sde": True, "policy_kwargs": {"net_arch": [32, 32], "activation_fn": nn.SiLU}},
        (-2.0, 2.0),
        False,
    ),
    "TD3-leaky-bounds": (
        "TD3",
        {"policy_kwargs": {"net_arch": [48], "activation_fn": nn.LeakyReLU}},
        (0.0, 1.0),
        False,
    ),
}

MAX_DIFF: dict[str, float] = {}


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Any, Path, Path]]:
    """Each case trained (the defaults) or built, saved as a .zip and exported once."""
    out = {}
    root = tmp_path_factory.mktemp("checkpoints")
    for case, (algo, kw, (low, high), train) in CASES.items():
        model = build(algo, FencerSpaces(low, high), **kw)
        if train:
            model.learn(total_timesteps=32)
        spread_outputs(model, algo)
        zip_path = root / f"{case.lower()}.zip"
        model.save(zip_path)
        out[case] = (model, zip_path, export_actor(zip_path))
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_engine_actions_equal_sb3_predict(case: str, exported: dict, observations: np.ndarray) -> None:
    model, zip_path, actor = exported[case]
    assert actor == default_actor_path(zip_path) and actor.name == zip_path.stem + SUFFIX
    expected, _ = model.predict(observations, deterministic=True)
    got = _native.actor_act(str(actor), observations)
    assert got.shape == (len(observations), 10) and got.dtype == np.float64
    diff = float(np.abs(got - expected).max())
    MAX_DIFF[case] = diff
    print(f"{case}: max |engine - predict| = {diff:.3g} over {len(observations)} observations")
    assert diff <= TOLERANCE, f"{case}: {diff}"
    # The outputs come near the bounds somewhere, so clip / unscale were exercised (gSDE's clip_mean
    # keeps SAC within tanh(2) = 0.96 of them), and they vary across rows.
    low, high = model.action_space.low, model.action_space.high
    assert np.all(got >= low - 1e-9) and np.all(got <= high + 1e-9)
    assert np.abs(2.0 * (got - low) / (high - low) - 1.0).max() > 0.95
    assert np.ptp(got, axis=0).min() > 1e-3


def test_the_actor_reads_the_models_own_architecture(exported: dict) -> None:
    info = {case: _native.actor_info(str(actor)) for case, (_, _, actor) in exported.items()}
    assert info["PPO"]["layers"] == ["dense 60x64", "tanh", "dense 64x64", "tanh", "dense 64x10"]
    assert info["PPO"]["output"] == "clip" and info["SAC"]["output"] == "unscale" and info["TD3"]["output"] == "unscale"
    assert info["SAC"]["layers"] == ["dense 60x256", "relu", "dense 256x256", "relu", "dense 256x10", "tanh"]
    assert info["TD3"]["layers"][-1] == "tanh" and info["TD3"]["layers"][1] == "relu"
    assert info["PPO-relu-split"]["layers"] == ["dense 60x32", "relu", "dense 32x16", "relu", "dense 16x10"]
    assert info["PPO-sde-squash"]["layers"][-1] == "tanh" and info["PPO-sde-squash"]["output"] == "unscale"
    assert "elu { alpha: 1.0 }" in info["A2C-elu-bounds"]["layers"]
    assert any(layer.startswith("clamp") for layer in info["SAC-sde"]["layers"])  # gSDE's clip_mean
    assert "silu" in info["SAC-sde"]["layers"]
    assert info["TD3-leaky-bounds"]["low"] == [0.0] * 10
    for case, (algo, *_rest) in CASES.items():
        meta = info[case]["metadata"]
        assert meta["algorithm"] == algo and meta["format"] == "piste-actor"
        assert meta["sb3_version"] == stable_baselines3.__version__ and meta["piste_version"] == piste.__version__
        assert meta == read_actor_metadata(exported[case][2])


def test_export_is_deterministic_and_records_the_checkpoint_hash(exported: dict, tmp_path: Path) -> None:
    import hashlib

    _, zip_path, actor = exported["SAC"]
    again = export_actor(zip_path, tmp_path / "again.piste-actor")
    assert again.read_bytes() == actor.read_bytes()
    assert read_actor_metadata(actor)["source_sha256"] == hashlib.sha256(zip_path.read_bytes()).hexdigest()


def test_an_export_records_its_player_and_a_player_of_another_model_is_refused(exported: dict, tmp_path: Path) -> None:
    from piste.actor_file import CLIP, DENSE, network_bytes

    record = read_actor_metadata(exported["PPO"][2])["player"]
    assert record == _native.Arena(FOIL).player
    assert record["model"] == "fencer" and (record["obs_size"], record["action_size"]) == (60, 10)
    # Every shipped fencing sport's players are the fencer: one export plays all of them.
    for sport in ("epee", "sabre", "foil_bout"):
        assert _native.Arena(str(piste.sport_path(sport))).player == record
        _native.Engine(str(piste.sport_path(sport)), 1, 1, [], 0.0, "learner", str(exported["PPO"][2]))
    ops = [(DENSE, (np.ones((10, 60), np.float32), np.zeros(10, np.float32)))]
    bounds = (-np.ones(10), np.ones(10))
    ant = tmp_path / "ant.piste-actor"
    other = {"model": "ant", "model_sha256": "ab12", "obs_size": 60, "action_size": 10}
    ant.write_bytes(network_bytes(ops, 60, *bounds, CLIP, {"format": "piste-actor", "player": other}))
    message = (
        r"ant.piste-actor: its player was trained on the `ant` model \(sha256 ab12\); a foil player is the `fencer`"
    )
    with pytest.raises(CheckpointError, match=message):
        _native.Engine(FOIL, 1, 1, [], 0.0, "learner", str(ant))
    engine = _native.Engine(FOIL, 1, 1, [], 0.0, "learner", "stationary")
    with pytest.raises(CheckpointError, match=message):
        engine.set_opponent("right", str(ant))
    # A file written before the record existed plays as a fencer's, in every fencing sport.
    old = Path(__file__).parents[2] / "tests" / "fixtures" / "legacy" / "checkpoint.piste-actor"
    assert "player" not in read_actor_metadata(old)
    for sport in ("foil", "epee"):
        _native.Engine(str(piste.sport_path(sport)), 1, 1, [], 0.0, "learner", str(old))
    # A checkpoint of other sizes is not exported as a foil player's; unnamed, it records no player.
    torch.manual_seed(0)
    small = PPO("MlpPolicy", SmallSpaces(), n_steps=8, batch_size=8, seed=0, device="cpu")
    small.save(tmp_path / "small.zip")
    with pytest.raises(CheckpointError, match="maps 8 observations to 10 actions; a foil player .* has 60 obs"):
        export_actor(tmp_path / "small.zip", sport="foil")
    assert not (tmp_path / "small.piste-actor").exists()
    assert "player" not in read_actor_metadata(export_actor(tmp_path / "small.zip"))
    assert (
        read_actor_metadata(export_actor(exported["PPO"][1], tmp_path / "named.piste-actor", sport="sabre"))["player"]
        == record
    )


class SmallSpaces(gym.Env):
    """Spaces a fencer's network does not have: 8 observations."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (8,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (10,), np.float32)


def test_an_engine_plays_an_exported_checkpoint(exported: dict) -> None:
    """The engine with the actor in the right corner steps exactly as one whose right fencer is fed
    actor_act of its own observations: the opponent runs in Rust, on the observations it is given."""
    _, _, actor = exported["PPO"]
    inside = _native.Engine(FOIL, 3, 2, [], 0.1, "learner", str(actor))
    outside = _native.Engine(FOIL, 3, 2, [], 0.1, "learner", "learner")
    rng = np.random.default_rng(2)
    k_in, k_out = inside.reset(11), outside.reset(11)
    for _ in range(40):
        obs_right = outside.views(k_out)["obs"][:, 1, :].copy()
        np.testing.assert_array_equal(inside.views(k_in)["obs"], outside.views(k_out)["obs"])
        left = rng.uniform(-2, 2, (3, 10))
        k_in = inside.step(left=left)
        k_out = outside.step(left=left, right=_native.actor_act(str(actor), obs_right))
        assert inside.state_hashes() == outside.state_hashes()
    infos = inside.infos(k_in, "left")
    assert all(i["opponent"] == "ppo" for i in infos), infos
    assert inside.opponent_name("right", 0) == "ppo"
    # And as a change of opponent, from the next reset on.
    e = _native.Engine(FOIL, 2, 1, [], 0.0, "learner", "stationary")
    e.set_opponent("right", str(exported["TD3"][2]))
    e.reset(0)
    assert e.infos(e.step(left=np.zeros((2, 10))), "left")[0]["opponent"] == "td3"


def test_resolve_opponent_exports_once_and_again_when_the_checkpoint_changes(
    exported: dict, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import hashlib

    from piste.actor_file import FORMAT_VERSION

    for name in ("stationary", "random", "lunge", "retreat", "learner"):
        assert resolve_opponent(name) == name
    monkeypatch.setenv("PISTE_CACHE_DIR", str(tmp_path / "cache"))
    model, _, _ = exported["A2C"]
    zip_path = tmp_path / "run.zip"
    model.save(zip_path)
    actor = Path(resolve_opponent(zip_path))
    sha = hashlib.sha256(zip_path.read_bytes()).hexdigest()
    assert actor == tmp_path / "cache" / "actors" / sha / f"v{FORMAT_VERSION}" / "run.piste-actor"
    assert is_actor_file(actor) and not (tmp_path / "run.piste-actor").exists()  # never beside the checkpoint
    stamp = actor.stat().st_mtime_ns, actor.stat().st_ino
    assert resolve_opponent(str(zip_path)) == str(actor)
    assert (actor.stat().st_mtime_ns, actor.stat().st_ino) == stamp, "re-exported an unchanged checkpoint"
    assert resolve_opponent(actor) == str(actor)  # an actor file passes through
    with torch.no_grad():
        model.policy.action_net.bias.add_(0.25)
    model.save(zip_path)
    changed = Path(resolve_opponent(zip_path))
    assert changed != actor and (actor.stat().st_mtime_ns, actor.stat().st_ino) == stamp
    actor = changed
    meta = read_actor_metadata(actor)
    assert meta["source_sha256"] == hashlib.sha256(zip_path.read_bytes()).hexdigest()
    obs = np.zeros((1, 60), np.float32)
    np.testing.assert_allclose(
        _native.actor_act(str(actor), obs), model.predict(obs, deterministic=True)[0], atol=TOLERANCE
    )
    # Where the file beside the checkpoint is someone else's, the export goes to the cache instead.
    other = tmp_path / "mine.zip"
    model.save(other)
    (tmp_path / "mine.piste-actor").write_text("my notes")
    cached = Path(resolve_opponent(other, cache_dir=tmp_path / "cache"))
    assert (tmp_path / "mine.piste-actor").read_text() == "my notes"
    assert cached.parent.parent == tmp_path / "cache" and cached.name == "mine.piste-actor" and is_actor_file(cached)
    assert resolve_opponent(other, cache_dir=tmp_path / "cache") == str(cached)


def test_export_never_overwrites_a_file_that_is_not_an_actor(exported: dict, tmp_path: Path) -> None:
    _, zip_path, _ = exported["TD3"]
    precious = tmp_path / "notes.piste-actor"
    precious.write_bytes(b"do not lose this")
    with pytest.raises(PisteIOError, match="refusing to overwrite"):
        export_actor(zip_path, precious)
    assert precious.read_bytes() == b"do not lose this"
    before = zip_path.read_bytes()
    with pytest.raises(PisteIOError, match="refusing to overwrite"):
        export_actor(zip_path, zip_path)
    assert zip_path.read_bytes() == before
    # No temporary files are left behind, and an actor file is replaced in place.
    target = tmp_path / "ok.piste-actor"
    export_actor(zip_path, target)
    export_actor(zip_path, target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.piste-actor", "ok.piste-actor"]


def damaged(actor: Path, tmp_path: Path) -> dict[str, Path]:
    data = actor.read_bytes()
    files = {}
    files["truncated"] = tmp_path / "truncated.piste-actor"
    files["truncated"].write_bytes(data[: len(data) // 2])
    altered = bytearray(data)
    altered[len(data) // 2] ^= 0x01  # one bit of one weight
    files["altered"] = tmp_path / "altered.piste-actor"
    files["altered"].write_bytes(bytes(altered))
    files["foreign"] = tmp_path / "foreign.piste-actor"
    files["foreign"].write_bytes(b"PK\x03\x04" + bytes(200))
    files["empty"] = tmp_path / "empty.piste-actor"
    files["empty"].write_bytes(b"")
    return files


@pytest.mark.parametrize(
    "kind, message",
    [
        ("truncated", "truncated"),
        ("altered", "checksum mismatch"),
        ("foreign", "not a piste actor file"),
        ("empty", "not a piste actor file"),
    ],
)
def test_a_bad_actor_file_is_a_clear_piste_error(kind: str, message: str, exported: dict, tmp_path: Path) -> None:
    bad = damaged(exported["PPO"][2], tmp_path)[kind]
    for attempt in (
        lambda: _native.actor_act(str(bad), np.zeros((1, 60), np.float32)),
        lambda: _native.Engine(FOIL, 1, 1, [], 0.0, "learner", str(bad)),
        lambda: _native.Engine(FOIL, 1, 1, [], 0.0, "learner", "stationary").set_opponent("right", str(bad)),
    ):
        with pytest.raises(CheckpointError, match=message) as e:
            attempt()
        assert str(bad) in str(e.value)
        assert isinstance(e.value, ConfigError) and isinstance(e.value, PisteError) and isinstance(e.value, ValueError)


def test_a_checkpoint_must_be_exported_and_a_missing_file_is_named(exported: dict, tmp_path: Path) -> None:
    _, zip_path, _ = exported["PPO"]
    with pytest.raises(ConfigError, match="export"):
        _native.Engine(FOIL, 1, 1, [], 0.0, "learner", str(zip_path))
    with pytest.raises(PisteError, match="gone.piste-actor"):
        _native.Engine(FOIL, 1, 1, [], 0.0, "learner", str(tmp_path / "gone.piste-actor"))
    with pytest.raises(ConfigError, match="built-in opponents are"):
        _native.Engine(FOIL, 1, 1, [], 0.0, "learner", "fencer")


def test_unsupported_checkpoints_are_refused_clearly(tmp_path: Path) -> None:
    not_sb3 = tmp_path / "other.zip"
    import zipfile

    with zipfile.ZipFile(not_sb3, "w") as z:
        z.writestr("hello.txt", "hi")
    with pytest.raises(CheckpointError, match="not a stable-baselines3 checkpoint"):
        export_actor(not_sb3)
    with pytest.raises(PisteIOError, match="no such checkpoint"):
        export_actor(tmp_path / "missing.zip")
    gelu = build("PPO", FencerSpaces(), policy_kwargs={"activation_fn": nn.GELU, "net_arch": [8]})
    gelu.save(tmp_path / "gelu.zip")
    with pytest.raises(CheckpointError, match="GELU"):
        export_actor(tmp_path / "gelu.zip")
    assert not (tmp_path / "gelu.piste-actor").exists()
    # An actor for another observation size loads as an actor but not as a fencer's opponent.
    small = PPO(
        "MlpPolicy", gym.make("Pendulum-v1"), n_steps=8, batch_size=8, device="cpu", policy_kwargs={"net_arch": [4]}
    )
    small.save(tmp_path / "pendulum.zip")
    actor = export_actor(tmp_path / "pendulum.zip")
    assert _native.actor_sizes(str(actor)) == (3, 1)
    with pytest.raises(CheckpointError, match="3 observations to 1 actions; a foil player has 60 observations and 10"):
        _native.Engine(FOIL, 1, 1, [], 0.0, "learner", str(actor))
    with pytest.raises(CheckpointError, match="3 observations to 1 actions; a foil player has 60"):
        piste.PisteEnv(rules="foil", opponent=str(actor))


def test_the_command_line_plays_checkpoints(exported: dict, capsys: pytest.CaptureFixture[str]) -> None:
    from piste import cli

    _, zip_path, actor = exported["SAC"]
    assert cli.main(["simulate", "--episodes", "2", "--left", "lunge", "--right", str(actor)]) == 0
    assert f"{actor} (right)" in capsys.readouterr().out
    assert cli.main(["simulate", "--episodes", "1", "--left", str(zip_path), "--right", "stationary", "--json"]) == 0
    with pytest.raises(SystemExit):
        cli.main(["simulate", "--left", "fencer"])
    assert "unknown opponent `fencer`" in capsys.readouterr().err


def test_max_differences_are_reported() -> None:
    """A summary line per case (run with -s to see it); the bound itself is asserted per case."""
    for case, diff in MAX_DIFF.items():
        print(f"max |engine - predict| {case}: {diff:.3g}")
    assert all(d <= TOLERANCE for d in MAX_DIFF.values())


def test_atomic_writes_get_the_permissions_of_any_new_file(tmp_path) -> None:
    import os
    import stat

    from piste.files import write_atomically

    old = os.umask(0o022)
    try:
        write_atomically(tmp_path / "shared.txt", b"x")
        os.umask(0o077)
        write_atomically(tmp_path / "private.txt", b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "shared.txt").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "private.txt").stat().st_mode) == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["private.txt", "shared.txt"]
