"""Crafted DAC checkpoints (issue 26, G to K): each made from a real small DAC checkpoint with one member
changed, and fed to every way piste reads one: `DAC.load`, the export to an actor file (what an opponent
and an evaluation use), `piste eval`, and the scenario check of a scenario that names it. Each must be one
line of `CheckpointError` (what, where, the limit), raised before any torch module or rollout buffer is
built, in well under a second of work; none may inflate a member past its cap (the zip bombs here are
tens of megabytes declared, a few kilobytes stored)."""

from __future__ import annotations

import json
import struct
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

ENTRIES = ["DAC.load", "export", "eval", "scenario check"]


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real DAC checkpoint, as small as DAC makes one: one env, bodies of 8, rollouts of 8 (never trained)."""
    import piste
    from piste.dac import DAC

    env = piste.make_vec_env(1, 1, rules="foil", opponent="lunge", seed=3)
    model = DAC("MlpPolicy", env, n_steps=8, batch_size=8, seed=3, device="cpu", policy_kwargs={"net_arch": [8]})
    path = tmp_path_factory.mktemp("dac") / "small.zip"
    model.save(path)
    env.close()
    return path


def _meta(src: Path) -> dict[str, Any]:
    with zipfile.ZipFile(src) as z:
        return json.loads(z.read("dac.json"))


def _copy(src: Path, dst: Path, members: dict[str, Callable[[Any], None]]) -> Path:
    """`src` with each member named in `members` written by its function instead (given a writable
    member, so a large one is streamed and never held in memory), deflated."""
    with zipfile.ZipFile(src) as z, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as out:
        for name in z.namelist():
            if name not in members:
                out.writestr(name, z.read(name))
        for name, write in members.items():
            with out.open(name, "w") as f:
                write(f)
    return dst


def _json_of(meta: dict[str, Any]) -> Callable[[Any], None]:
    return lambda f: f.write(json.dumps(meta).encode())


def _blanks(n: int, head: bytes = b"") -> Callable[[Any], None]:
    """`head` then spaces up to `n` bytes, written a megabyte at a time (they deflate about 1000 to 1)."""

    def write(f: Any) -> None:
        f.write(head)
        left = n - len(head)
        while left > 0:
            f.write(b" " * min(left, 1 << 20))
            left -= 1 << 20

    return write


def _lie_about_size(path: Path, member: str, size: int) -> Path:
    """Rewrites the central directory's unpacked size of `member` (what zipfile reads) to `size`."""
    data = bytearray(path.read_bytes())
    at = data.find(b"PK\x01\x02")
    while at >= 0:
        n = struct.unpack_from("<H", data, at + 28)[0]
        if data[at + 46 : at + 46 + n] == member.encode():
            struct.pack_into("<I", data, at + 24, size)
        at = data.find(b"PK\x01\x02", at + 4)
    path.write_bytes(bytes(data))
    return path


def _with(section: str | None, key: str, value: Any) -> Callable[[dict[str, Any]], dict[str, Any]]:
    def change(meta: dict[str, Any]) -> dict[str, Any]:
        (meta if section is None else meta[section])[key] = value
        return meta

    return change


def _adam_state(moments: dict[str, tuple[int, ...]]) -> Callable[[Any], None]:
    """An Adam state dict for the small checkpoint's 41 parameters, parameter 0 with `moments` of these shapes."""
    import torch

    state = {0: {"step": torch.tensor(1.0), **{k: torch.zeros(s) for k, s in moments.items()}}}
    groups = [{"lr": 1e-3, "betas": (0.9, 0.999), "eps": 1e-5, "weight_decay": 0, "params": list(range(41))}]
    return lambda f: torch.save({"state": state, "param_groups": groups}, f)


MB = 1 << 20
# name -> (what to change, words the error must say); a change is a dict -> dict on dac.json, or a
# function (small checkpoint, destination) -> crafted checkpoint.
CASES: dict[str, tuple[Any, str]] = {
    "G: dac.json nested 100,000 deep": (
        lambda src, dst: _copy(src, dst, {"dac.json": _blanks(200_000, b"[" * 100_000 + b"]" * 100_000)}),
        "dac.json nests deeper than Python's JSON reader goes",
    ),
    "H: n_envs = 10**9": (_with(None, "n_envs", 10**9), "`n_envs` = 1000000000 is above the limit of 65536 envs"),
    "H: n_steps = 10**13": (
        _with("hyperparameters", "n_steps", 10**13),
        "`n_steps` = 10000000000000 is above the limit of 1000000000000 steps",
    ),
    "H: n_epochs = 10**12": (
        _with("hyperparameters", "n_epochs", 10**12),
        "`n_epochs` = 1000000000000 is above the limit of 10000 epochs",
    ),
    "H: seed = 2**64": (_with("hyperparameters", "seed", 2**64), "`seed` must be null or an integer in [0, 2**32)"),
    "I: observation_space.low = [10**400] * 60": (
        lambda m: {**m, "observation_space": {**m["observation_space"], "low": [10**400] * 60}},
        "`observation_space.low` and `.high` must be lists of 60 numbers, each an infinity or within float32's range",
    ),
    "I: gamma = 10**400": (_with("hyperparameters", "gamma", 10**400), "`gamma` must be a finite number, not 1000"),
    "I: learning_rate.start = 0": (_with("learning_rate", "start", 0), "`start` = 0 is below its least value"),
    "also: activation_fn = [1]": (_with("policy", "activation_fn", [1]), "`policy.activation_fn` must be one of ReLU"),
    "J: net_arch = [8192] * 16": (
        _with("policy", "net_arch", [8192] * 16),
        "has 10072981857 weights; the limit is 50000000",
    ),
    "J: net_arch = [16] for weights of [8]": (
        _with("policy", "net_arch", [16]),
        "do not fit the network dac.json describes: policy.pth's `master.0.0.weight` is (8, 60), the network's is (16, 60)",
    ),
    "J: an optimizer state of another shape": (
        lambda src, dst: _copy(src, dst, {"policy.optimizer.pth": _adam_state({"exp_avg": (3, 3)})}),
        "the optimizer's state does not fit the network dac.json describes: its `exp_avg` for `std_param` is (3, 3)",
    ),
    "K: dac.json of 64 MiB": (
        lambda src, dst: _copy(src, dst, {"dac.json": _blanks(64 * MB)}),
        "`dac.json` is 67108864 bytes unpacked; at most 4194304 are read",
    ),
    "K: policy.pth of 64 MiB": (
        lambda src, dst: _copy(src, dst, {"policy.pth": _blanks(64 * MB)}),
        "`policy.pth` is 67108864 bytes unpacked; at most 1",
    ),
    "K: a dac.json of 16 MiB whose header says 1000 bytes": (
        lambda src, dst: _lie_about_size(
            _copy(src, dst, {"dac.json": _blanks(16 * MB, json.dumps(_meta(src)).encode())}), "dac.json", 1000
        ),
        "`dac.json` cannot be unpacked",
    ),
}


def _craft(small: Path, folder: Path, case: str) -> Path:
    change, _ = CASES[case]
    dst = folder / "crafted.zip"
    if change.__code__.co_argcount == 2:
        return change(small, dst)
    return _copy(small, dst, {"dac.json": _json_of(change(_meta(small)))})  # a change of dac.json's values


def _entry(entry: str, path: Path, folder: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """The one line of error `entry` gave for the checkpoint at `path`."""
    from piste import cli
    from piste.dac import DAC
    from piste.errors import CheckpointError
    from piste.players.actor import export_actor
    from piste.training.scenario import ScenarioError, load

    if entry == "DAC.load":
        with pytest.raises(CheckpointError) as e:
            DAC.load(path, device="cpu")
        said = str(e.value)
    elif entry == "export":
        with pytest.raises(CheckpointError) as e:
            export_actor(path, folder / "crafted.piste-actor")
        said = str(e.value)
    elif entry == "eval":
        capsys.readouterr()
        code: Any
        try:
            code = cli.main(["eval", str(path), "stationary", "--episodes", "1"])
        except SystemExit as ex:  # argparse
            code = ex.code
        assert code in (1, 2)
        err = capsys.readouterr().err
        assert "Traceback" not in err, err
        lines = [x for x in err.splitlines() if "error" in x]
        assert len(lines) == 1, err
        said = lines[0]
    else:
        toml = folder / "scenario.toml"
        toml.write_text(
            '[scenario]\nname = "crafted"\n[env]\nn_envs = 1\n'
            f'[[stage]]\nname = "a"\nsteps = 100\nopponent = "{path}"\n'
        )
        with pytest.raises(ScenarioError) as se:
            load(toml)
        lines = [x for x in str(se.value).splitlines() if "stage[0].opponent" in x]
        assert len(lines) == 1, str(se.value)
        said = lines[0]
    assert len(said.splitlines()) == 1 and len(said) < 400, said
    return said


@pytest.mark.parametrize("entry", ENTRIES)
@pytest.mark.parametrize("case", list(CASES))
def test_a_crafted_dac_checkpoint_is_one_line_of_checkpoint_error_before_anything_is_built(
    small: Path,
    tmp_path: Path,
    case: str,
    entry: str,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from piste.dac.buffer import DACRolloutBuffer
    from piste.dac.policy import DACPolicy

    path = _craft(small, tmp_path, case)
    assert path.stat().st_size < 2 * MB  # what a user is handed; what it would unpack to is far more

    def built(*_: Any, **__: Any) -> None:
        raise AssertionError(f"{case}: a {entry} built a torch module or a buffer before refusing it")

    monkeypatch.setattr(DACPolicy, "__init__", built)
    monkeypatch.setattr(DACRolloutBuffer, "__init__", built)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    start = time.monotonic()
    said = _entry(entry, path, tmp_path, capsys)
    assert CASES[case][1] in said and path.name in said, said
    assert time.monotonic() - start < 5


def test_a_rollout_buffer_past_the_memory_is_refused_and_an_export_builds_none(
    small: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """n_steps = 10**12 is within the bound of steps, and a buffer of 316 TB: `DAC.load` (a trainable
    model) refuses it, naming the memory; an export (an opponent, an evaluation) needs no buffer and
    builds none."""
    from piste.dac import DAC
    from piste.dac.buffer import DACRolloutBuffer
    from piste.errors import CheckpointError
    from piste.players.actor import export_actor

    meta = _meta(small)
    meta["hyperparameters"]["n_steps"] = 10**12
    path = _copy(small, tmp_path / "long.zip", {"dac.json": _json_of(meta)})
    with pytest.raises(CheckpointError, match=r"long.zip: dac.json: n_steps = 1000000000000 with n_envs = 1: the "):
        DAC.load(path, device="cpu")

    def built(*_: Any, **__: Any) -> None:
        raise AssertionError("the export built a rollout buffer")

    monkeypatch.setattr(DACRolloutBuffer, "__init__", built)
    out = export_actor(path, tmp_path / "long.piste-actor")
    assert out.stat().st_size > 0


def test_the_small_checkpoint_and_its_shapes_are_what_the_checks_expect(small: Path) -> None:
    """The crafted cases start from a checkpoint that loads, exports, and whose state dict has exactly
    the shapes `state_shapes` computes without building it."""
    import math

    from piste.dac import DAC
    from piste.dac.export import options_spec
    from piste.dac.policy import state_shapes

    model = DAC.load(small, device="cpu")
    for arch, k in (([8], 4), ([5, 7, 3], 1)):
        shapes = state_shapes(60, 10, arch, k)
        pol = model.policy
        built = type(pol)(pol.observation_space, pol.action_space, lambda _: 1e-3, net_arch=arch, num_options=k)
        assert {n: tuple(t.shape) for n, t in built.state_dict().items()} == shapes
    assert sum(math.prod(s) for s in state_shapes(60, 10, [8], 4).values()) == 5649
    assert options_spec(model.policy).num_options == 4
