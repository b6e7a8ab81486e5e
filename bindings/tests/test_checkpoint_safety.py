"""Checkpoints are read without unpickling: a crafted `.zip` runs no code anywhere piste loads one."""

from __future__ import annotations

import base64
import io
import json
import pickle
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from piste.errors import CheckpointError, PisteError
from piste.players.actor import export_actor
from piste.players.checkpoint_reader import READERS, read_checkpoint, register_reader
from piste.players.resolve import resolve_opponent

stable_baselines3 = pytest.importorskip("stable_baselines3")
from stable_baselines3 import PPO  # noqa: E402


class _Spaces(gym.Env):
    observation_space = gym.spaces.Box(-np.inf, np.inf, (60,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (10,), np.float32)

    def reset(self, *, seed=None, options=None):
        return np.zeros(60, np.float32), {}

    def step(self, action):
        return np.zeros(60, np.float32), 0.0, False, True, {}


class _Payload:
    """Unpickling this writes a marker file: the proof that a loader ran code from a checkpoint."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "pwned"))


@pytest.fixture(scope="module")
def genuine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ck") / "genuine.zip"
    PPO("MlpPolicy", _Spaces(), n_steps=8, batch_size=8, device="cpu", policy_kwargs={"net_arch": [8]}).save(path)
    return path


def _rewrite(src: Path, dst: Path, edit_data=None, members: dict[str, bytes] | None = None) -> Path:
    with zipfile.ZipFile(src) as z, zipfile.ZipFile(dst, "w") as out:
        for info in z.infolist():
            body = z.read(info.filename)
            if info.filename == "data" and edit_data is not None:
                data = json.loads(body)
                edit_data(data)
                body = json.dumps(data).encode()
            if members and info.filename in members:
                body = members[info.filename]
            out.writestr(info.filename, body)
    return dst


def _evil(genuine: Path, tmp_path: Path, marker: Path) -> Path:
    payload = base64.b64encode(pickle.dumps(_Payload(marker))).decode()

    def edit(data: dict) -> None:
        for key in ("observation_space", "action_space", "policy_kwargs", "lr_schedule"):
            if isinstance(data.get(key), dict):
                data[key][":serialized:"] = payload
        data["policy_kwargs"] = {":type:": "<class 'dict'>", ":serialized:": payload, "net_arch": [8]}

    return _rewrite(genuine, tmp_path / "evil.zip", edit)


def test_sb3_load_runs_the_payload_negative_control(genuine: Path, tmp_path: Path) -> None:
    """The crafted checkpoint is a real attack: SB3's own loader runs its code."""
    marker = tmp_path / "marker"
    evil = _evil(genuine, tmp_path, marker)
    try:
        PPO.load(evil, device="cpu")
    except Exception:  # noqa: BLE001 (whatever SB3 raises after the payload ran)
        pass  # the payload's return value is not a space; the code ran before that
    assert marker.exists()


def test_a_pickle_payload_in_data_runs_nothing_anywhere_piste_loads_a_zip(genuine: Path, tmp_path: Path) -> None:
    from piste import cli
    from piste.evaluation import evaluate

    marker = tmp_path / "marker"
    evil = _evil(genuine, tmp_path, marker)
    # The readable parts are intact, so the actor is exported from them and the weights alone.
    actor = export_actor(evil, tmp_path / "a.piste-actor")
    assert actor.exists() and not marker.exists()
    assert resolve_opponent(evil, cache_dir=tmp_path / "cache")
    evaluate(str(evil), "lunge", "foil", 1, 0)
    assert cli.main(["simulate", "--episodes", "1", "--left", "lunge", "--right", str(evil)]) == 0
    assert not marker.exists()


def test_a_pickle_in_policy_pth_is_refused_clearly(genuine: Path, tmp_path: Path) -> None:
    marker = tmp_path / "marker"
    buf = io.BytesIO()
    torch.save({"mlp_extractor.policy_net.0.weight": _Payload(marker)}, buf)
    evil = _rewrite(genuine, tmp_path / "evil_pth.zip", members={"policy.pth": buf.getvalue()})
    with pytest.raises(CheckpointError, match=r"evil_pth.zip: policy.pth is not a plain state dict of tensors"):
        export_actor(evil, tmp_path / "x.piste-actor")
    assert not marker.exists() and not (tmp_path / "x.piste-actor").exists()


@pytest.mark.parametrize(
    ("drop", "named"),
    [
        (("observation_space", "_shape"), "observation_space._shape"),
        (("action_space", "low"), "action_space.low"),
        (("action_space", None), "action_space"),
        (("policy_class", None), "policy_class"),
    ],
)
def test_a_checkpoint_missing_readable_parts_is_refused_naming_them(
    genuine: Path, tmp_path: Path, drop, named: str
) -> None:
    key, sub = drop

    def edit(data: dict) -> None:
        if sub is None:
            del data[key]
        else:
            del data[key][sub]

    ck = _rewrite(genuine, tmp_path / "partial.zip", edit)
    with pytest.raises(CheckpointError, match=f"`?{named}`?"):
        export_actor(ck, tmp_path / "p.piste-actor")


def test_an_activation_outside_the_whitelist_is_refused(genuine: Path, tmp_path: Path) -> None:
    def edit(data: dict) -> None:
        data["policy_kwargs"] = {":type:": "<class 'dict'>", "activation_fn": "<class 'evil.Module'>"}

    ck = _rewrite(genuine, tmp_path / "act.zip", edit)
    with pytest.raises(CheckpointError, match="activation <class 'evil.Module'> is not one"):
        read_checkpoint(ck)


def test_readers_dispatch_by_algorithm_name(genuine: Path) -> None:
    seen = []

    def reader(ck):
        seen.append(ck.path)
        return READERS["PPO"](ck)

    register_reader("mine", reader)
    try:
        spec = read_checkpoint(genuine, algorithm="MINE")
        assert seen == [genuine] and spec.obs_dim == 60
    finally:
        del READERS["MINE"]
    with pytest.raises(PisteError, match="not one of"):
        read_checkpoint(genuine, algorithm="nope")


def test_checkpoint_py_never_calls_sb3_load() -> None:
    """The source of every loader of user checkpoints holds no call to SB3's unpickling `load`."""
    import piste

    root = Path(piste.__file__).parent
    loaders = (
        "players/actor.py",
        "players/checkpoint_reader.py",
        "evaluation/__init__.py",
        "evaluation/tournament.py",
        "cli/__init__.py",
        "cli/scenarios.py",
        "envs/arena.py",
    )
    for name in loaders:
        text = (root / name).read_text()
        assert ".load(" not in text.replace("torch.load(", ""), name
    reader = (root / "players/checkpoint_reader.py").read_text()
    assert "import pickle" not in reader and "pickle.load" not in reader and "weights_only=True" in reader
