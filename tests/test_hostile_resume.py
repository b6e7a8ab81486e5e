"""`piste run --resume` runs no code from the run folder (docs/checkpoints.md). The attack: copy a
finished run folder, put a pickle payload (a class whose `__reduce__` writes a marker file) into a
checkpoint zip's `data` or into the resume state file, write the altered files' sha256 into the
manifest beside them (which vouches for nothing against whoever wrote the folder), and `--resume`.
The payload must never run: piste either reads the entry from its own sources or refuses in one line.
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
import pickle
import shutil
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import run_piste

TINY = """
[scenario]
name = "hostile_resume"
seed = 3

[env]
n_envs = 2
params = {{ time_limit = 60, extra_steps = 5 }}

[learner]
algorithm = "{algorithm}"
policy_net = [8]
value_net = [8]
hyperparameters = {{ n_steps = 64, batch_size = 64, n_epochs = 1 }}

[metrics]
every = 128
window = 10

[report]
clips_per_stage = 0
replays_per_stage = 0

[[stage]]
name = "only"
steps = 256
opponent = "stationary"
checkpoint_every = 128
"""


class Payload:
    """Unpickled, writes `marker`: the proof that code from the folder ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self) -> tuple[Any, ...]:
        return (exec, (f"open({self.marker!r}, 'w').write('ran')",))


@pytest.fixture(scope="module", params=["PPO", "DAC"])
def finished(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp(f"hostile_resume_{request.param}")
    sc = d / "s.toml"
    sc.write_text(TINY.format(algorithm=request.param))
    out = d / "run"
    run_piste("run", str(sc), "--out", str(out), "--no-progress", check=True)
    return sc, out


def _copy(finished: tuple[Path, Path], tmp_path: Path) -> tuple[Path, Path, list[dict[str, Any]]]:
    sc, out = finished
    run = tmp_path / "run"
    shutil.copytree(out, run)
    (run / ".lock").unlink(missing_ok=True)
    return sc, run, json.loads((run / "checkpoints" / "manifest.json").read_text())["checkpoints"]


def _vouch(run: Path, entries: list[dict[str, Any]]) -> None:
    """Rewrites the manifest with every listed file's sha256 as it is now (what an attacker can do)."""
    ck = run / "checkpoints"
    for e in entries:
        e["sha256"] = hashlib.sha256((ck / e["file"]).read_bytes()).hexdigest()
        e["state_sha256"] = hashlib.sha256((ck / e["state_file"]).read_bytes()).hexdigest()
    doc = json.loads((ck / "manifest.json").read_text())
    doc["checkpoints"] = entries
    (ck / "manifest.json").write_text(json.dumps(doc, indent=2, sort_keys=True))


def _with_data(zip_path: Path, change: dict[str, Any]) -> None:
    src = zipfile.ZipFile(io.BytesIO(zip_path.read_bytes()))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            body = src.read(info.filename)
            if info.filename == "data":
                data = json.loads(body)
                data.update(change)
                body = json.dumps(data).encode()
            dst.writestr(info, body)
    zip_path.write_bytes(out.getvalue())


def _serialized(marker: Path) -> dict[str, str]:
    return {":type:": "<class 'object'>", ":serialized:": base64.b64encode(pickle.dumps(Payload(marker))).decode()}


def _resume(sc: Path, run: Path) -> Any:
    return run_piste("run", str(sc), "--out", str(run), "--resume", "--no-progress")


def _one_line(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.strip() and not line.startswith("warning")]


def test_a_pickle_in_a_checkpoints_data_is_never_unpickled_on_resume(
    finished: tuple[Path, Path], tmp_path: Path
) -> None:
    sc, run, entries = _copy(finished, tmp_path)
    marker = tmp_path / "marker"
    # In every checkpoint, as SB3 writes a schedule (`clip_range`, `lr_schedule`) or a space.
    for e in entries:
        _with_data(
            run / "checkpoints" / e["file"],
            {
                "clip_range": _serialized(marker),
                "lr_schedule": _serialized(marker),
                "action_space": _serialized(marker),
            },
        )
    _vouch(run, entries)
    proc = _resume(sc, run)
    assert not marker.exists(), "the checkpoint's pickle ran on --resume"
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_a_pickle_under_a_key_piste_does_not_replace_is_refused(finished: tuple[Path, Path], tmp_path: Path) -> None:
    sc, run, entries = _copy(finished, tmp_path)
    if entries[-1]["algorithm"] == "DAC":
        pytest.skip("a DAC checkpoint's SB3 `data` member is never read (DAC loads dac.json)")
    marker = tmp_path / "marker"
    for e in entries:
        _with_data(run / "checkpoints" / e["file"], {"gamma": _serialized(marker)})
    _vouch(run, entries)
    proc = _resume(sc, run)
    assert not marker.exists(), "the checkpoint's pickle ran on --resume"
    lines = _one_line(proc.stderr)
    assert proc.returncode != 0 and len(lines) == 1 and "`gamma`" in lines[0] and "pickle" in lines[0], proc.stderr


def test_a_pickle_as_the_resume_state_is_refused(finished: tuple[Path, Path], tmp_path: Path) -> None:
    sc, run, entries = _copy(finished, tmp_path)
    marker = tmp_path / "marker"
    for e in entries:
        (run / "checkpoints" / e["state_file"]).write_bytes(pickle.dumps(Payload(marker), protocol=4))
    _vouch(run, entries)
    proc = _resume(sc, run)
    assert not marker.exists(), "the state file's pickle ran on --resume"
    lines = _one_line(proc.stderr)
    assert proc.returncode != 0 and len(lines) == 1 and "resume state" in lines[0], proc.stderr


def test_a_run_folder_that_claims_the_pickled_format_is_refused_without_trust(
    finished: tuple[Path, Path], tmp_path: Path
) -> None:
    sc, run, entries = _copy(finished, tmp_path)
    marker = tmp_path / "marker"
    for e in entries:
        (run / "checkpoints" / e["state_file"]).write_bytes(pickle.dumps(Payload(marker), protocol=4))
    _vouch(run, entries)
    doc = json.loads((run / "run.json").read_text())
    doc["format"] = 1
    (run / "run.json").write_text(json.dumps(doc))
    proc = _resume(sc, run)
    assert not marker.exists(), "a pickle ran without --trust-folder"
    lines = _one_line(proc.stderr)
    assert proc.returncode != 0 and len(lines) == 1, proc.stderr
    assert "format 1" in lines[0] and "--trust-folder" in lines[0], proc.stderr


def test_a_replay_buffer_holding_a_pickle_is_refused(tmp_path: Path) -> None:
    from piste.errors import CheckpointError
    from piste.training.checkpoints import load_replay, replay_bytes

    class Buffer:
        buffer_size, pos, full = 4, 2, False
        observations = np.zeros((4, 1, 3), np.float32)
        actions = np.zeros((4, 1, 2), np.float32)
        rewards = np.zeros((4, 1), np.float32)
        dones = np.zeros((4, 1), np.float32)
        timeouts = np.zeros((4, 1), np.float32)
        next_observations = np.zeros((4, 1, 3), np.float32)

    good = Buffer()
    good.observations = np.arange(12, dtype=np.float32).reshape(4, 1, 3)
    fresh = Buffer()
    fresh.observations = np.zeros((4, 1, 3), np.float32)
    load_replay(fresh, replay_bytes(good), tmp_path / "r")
    assert fresh.observations.tolist() == good.observations.tolist() and fresh.pos == 2
    marker = tmp_path / "marker"
    member = io.BytesIO()
    np.save(member, np.array([Payload(marker)], dtype=object), allow_pickle=True)
    bad = io.BytesIO()
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("observations.npy", member.getvalue())
    with pytest.raises(CheckpointError, match="not a replay buffer piste writes"):
        load_replay(Buffer(), bad.getvalue(), tmp_path / "r")
    assert not marker.exists()


def test_piste_checkpoints_name_no_piste_class_and_load_with_sb3s_own_loader(
    finished: tuple[Path, Path],
) -> None:
    _, out = finished
    entries = json.loads((out / "checkpoints" / "manifest.json").read_text())["checkpoints"]
    if entries[-1]["algorithm"] == "DAC":
        pytest.skip("DAC's checkpoints load with piste.dac.DAC.load")
    from stable_baselines3 import PPO

    zip_path = out / "checkpoints" / entries[-1]["file"]
    data = json.loads(zipfile.ZipFile(zip_path).read("data"))
    for k, v in data.items():
        if isinstance(v, dict) and ":serialized:" in v:
            assert b"piste" not in base64.b64decode(v[":serialized:"]), k
    model = PPO.load(zip_path, device="cpu")
    assert model.num_timesteps == entries[-1]["step"]


def test_trust_folder_goes_only_with_a_local_resume(tmp_path: Path) -> None:
    for extra in ([], ["--resume", "--ray", "auto"]):
        proc = run_piste("run", "scenarios/two_step.toml", "--out", str(tmp_path / "x"), "--trust-folder", *extra)
        lines = _one_line(proc.stderr)
        assert proc.returncode == 2 and len(lines) == 1 and "--trust-folder goes with --resume" in lines[0], proc.stderr
    assert not (tmp_path / "x").exists()


def test_a_readable_entry_of_the_wrong_kind_is_one_line(finished: tuple[Path, Path], tmp_path: Path) -> None:
    sc, run, entries = _copy(finished, tmp_path)
    if entries[-1]["algorithm"] == "DAC":
        pytest.skip("a DAC checkpoint's SB3 `data` member is never read (DAC loads dac.json)")
    for e in entries:
        _with_data(run / "checkpoints" / e["file"], {"policy_class": "NoSuchPolicy"})
    _vouch(run, entries)
    proc = _resume(sc, run)
    lines = _one_line(proc.stderr)
    assert proc.returncode != 0 and len(lines) == 1 and "cannot rebuild the learner" in lines[0], proc.stderr
