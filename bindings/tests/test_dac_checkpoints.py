"""DAC checkpoints: save/load round trip without unpickling, corrupt files refused with a piste error,
export to an options actor file that the engine plays as `predict(deterministic=True)` does, step by
step with options, and as an opponent in matches."""

from __future__ import annotations

import io
import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.logger import configure

import piste
from piste import _native
from piste.actor_file import read_actor_metadata
from piste.dac import DAC, is_dac_checkpoint, read_dac
from piste.errors import CheckpointError, PisteError
from piste.players.actor import export_actor
from piste.players.resolve import resolve_opponent

TOLERANCE = 1e-5


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[DAC, Path]:
    """A DAC briefly trained on foil (so the normaliser and terminations are not at their start), with
    its weights perturbed so the options differ and terminate now and then."""
    env = piste.make_vec_env(2, 1, rules="foil", opponent="lunge", seed=3)
    model = DAC("MlpPolicy", env, n_steps=64, seed=3, device="cpu")
    model.set_logger(configure(None, []))
    model.learn(256)
    env.close()
    g = th.Generator().manual_seed(0)
    with th.no_grad():
        for k in range(model.num_options):
            # Each is an nn.Sequential (body, head), which torch's ModuleList and Sequential types do not say.
            heads: list[Any] = [model.policy.option_pi[k], model.policy.option_beta[k], model.policy.master]
            for lin in (h[1] for h in heads):
                lin.weight.add_(th.randn(lin.weight.shape, generator=g) * 0.3)
    path = tmp_path_factory.mktemp("dac") / "dac_foil.zip"
    model.save(path)
    return model, path


def _episodes(seed: int = 0, n: int = 300) -> tuple[np.ndarray, np.ndarray]:
    """Observations of real foil play (the lunge opponent against random controls), episode starts marked."""
    env = piste.PisteEnv(opponent="lunge")
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    rows, starts, start = [], [], True
    for _ in range(n):
        rows.append(obs)
        starts.append(start)
        obs, _, term, trunc, _ = env.step(rng.uniform(-2, 2, 10).astype(np.float32))
        start = term or trunc
        if start:
            obs, _ = env.reset()
    env.close()
    return np.asarray(rows, np.float32), np.asarray(starts, bool)


def test_save_load_round_trip_without_unpickling(trained: tuple[DAC, Path], monkeypatch: pytest.MonkeyPatch) -> None:
    model, path = trained
    assert is_dac_checkpoint(path) and zipfile.is_zipfile(path)

    def refuse(*a, **k):  # any unpickling during the load fails the test
        raise AssertionError("the loader unpickled something")

    monkeypatch.setattr(pickle, "loads", refuse)
    monkeypatch.setattr(pickle, "load", refuse)
    loaded = DAC.load(path, device="cpu")
    monkeypatch.undo()
    for (k, a), (_, b) in zip(model.policy.state_dict().items(), loaded.policy.state_dict().items()):
        assert th.equal(a, b), k
    assert loaded.num_timesteps == model.num_timesteps and loaded.n_steps == 64
    obs, starts = _episodes(n=40)
    s1 = s2 = None
    for o, st in zip(obs, starts):
        a1, s1 = model.predict(o[None], state=s1, episode_start=np.array([st]), deterministic=True)
        a2, s2 = loaded.predict(o[None], state=s2, episode_start=np.array([st]), deterministic=True)
        assert s1 is not None and s2 is not None
        assert np.array_equal(a1, a2) and np.array_equal(s1[0], s2[0])


def test_saving_twice_gives_the_same_bytes(trained: tuple[DAC, Path], tmp_path: Path) -> None:
    model, path = trained
    model.save(tmp_path / "again")  # ".zip" added, as SB3 does
    assert (tmp_path / "again.zip").read_bytes() == path.read_bytes()


def _rewrite(src: Path, dst: Path, member: str, body: bytes | None) -> None:
    with zipfile.ZipFile(src) as z, zipfile.ZipFile(dst, "w") as out:
        for n in z.namelist():
            if n != member:
                out.writestr(n, z.read(n))
        if body is not None:
            out.writestr(member, body)


def test_corrupt_checkpoints_are_refused_cleanly(trained: tuple[DAC, Path], tmp_path: Path) -> None:
    _, path = trained
    meta = json.loads(zipfile.ZipFile(path).read("dac.json"))
    bad = tmp_path / "bad.zip"
    cases: list[tuple[str, bytes | None, str]] = [
        ("dac.json", b"{not json", "not valid JSON"),
        ("dac.json", None, "not a DAC checkpoint"),
        ("dac.json", json.dumps({**meta, "version": 9}).encode(), "version 9"),
        ("dac.json", json.dumps({**meta, "policy": {**meta["policy"], "net_arch": [32]}}).encode(), "do not fit"),
        (
            "dac.json",
            json.dumps({**meta, "hyperparameters": {**meta["hyperparameters"], "n_steps": "x"}}).encode(),
            "n_steps",
        ),
        ("policy.pth", b"garbage", "weights only"),
        # A pickle that would run code: torch's weights-only loader refuses it.
        ("policy.pth", pickle.dumps(print), "weights only"),
        ("policy.pth", None, "no policy.pth"),
    ]
    weights = th.load(io.BytesIO(zipfile.ZipFile(path).read("policy.pth")), weights_only=True)
    weights["std_param"][0, 0] = float("nan")
    buf = io.BytesIO()
    th.save(weights, buf)
    cases.append(("policy.pth", buf.getvalue(), "non-finite values in std_param"))
    for member, body, words in cases:
        _rewrite(path, bad, member, body)
        with pytest.raises(CheckpointError, match=words):
            DAC.load(bad, device="cpu")
    bad.write_bytes(path.read_bytes()[:-200])
    with pytest.raises(PisteError):
        read_dac(bad)
    bad.write_bytes(b"not a zip at all")
    with pytest.raises(CheckpointError, match="not a readable zip"):
        DAC.load(bad)
    assert not is_dac_checkpoint(bad)


def test_export_matches_predict_step_by_step_with_options(trained: tuple[DAC, Path], tmp_path: Path) -> None:
    model, path = trained
    actor = export_actor(path, tmp_path / "dac.piste-actor")  # dispatched to the DAC exporter
    assert read_actor_metadata(actor)["algorithm"] == "DAC"
    obs, starts = _episodes()
    engine_actions, engine_options = _native.options_actor_run(str(actor), obs, starts)
    state, worst = None, 0.0
    for t, (o, st) in enumerate(zip(obs, starts)):
        a, state = model.predict(o[None], state=state, episode_start=np.array([st]), deterministic=True)
        assert state is not None
        assert engine_options[t] == state[0][0], (
            f"step {t}: option {engine_options[t]} in the engine, {state[0][0]} in predict"
        )
        worst = max(worst, float(np.abs(engine_actions[t] - a[0]).max()))
    assert worst < TOLERANCE, worst
    # The options really change within episodes (so the test covers the carried option).
    changes = int(np.sum((engine_options[1:] != engine_options[:-1]) & ~starts[1:]))
    assert changes > 0 and len(set(engine_options.tolist())) > 1, engine_options


def test_the_engine_plays_a_dac_opponent_deterministically_and_sampled_from_its_seed(
    trained: tuple[DAC, Path], tmp_path: Path
) -> None:
    _, path = trained
    det = export_actor(path, tmp_path / "det.piste-actor")
    sampled = export_actor(path, tmp_path / "sampled.piste-actor", sampled_options=True)

    def play(opponent: str, seed: int) -> list[float]:
        env = piste.PisteEnv(opponent=opponent)
        env.reset(seed=seed)
        out = []
        for _ in range(120):
            obs, r, term, trunc, info = env.step(np.zeros(10, np.float32))
            out.append(float(r))
            out.extend(obs.tolist())
            if term or trunc:
                env.reset()
        env.close()
        assert info["opponent"] in ("det", "sampled")
        return out

    assert play(str(det), 0) == play(str(det), 0)
    assert play(str(sampled), 0) == play(str(sampled), 0)
    assert play(str(sampled), 0) != play(str(det), 0)
    # Sampled options draw from the engine's stream: other seeds give other choices.
    obs, starts = _episodes(n=200)
    _, o1 = _native.options_actor_run(str(sampled), obs, starts, 1)
    _, o2 = _native.options_actor_run(str(sampled), obs, starts, 2)
    assert not np.array_equal(o1, o2)
    # resolve_opponent exports a DAC .zip on first use, as for the other algorithms.
    assert read_actor_metadata(resolve_opponent(str(path)))["algorithm"] == "DAC"
