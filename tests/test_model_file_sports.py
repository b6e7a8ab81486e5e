"""A sport of a rule file and a model file beside it (`model "pushers.xml"`, docs/sports.md) works through
every door a shipped sport does: `piste rules check` (with a compiler-like error at the `model` line for a
model file that breaks the naming scheme), the vector env, replays, a scenario whose `env.rules` is the path,
and a checkpoint's player record; and the model file's text is part of what identifies a match, so a replay
or a trained player refuses the file once it has changed."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_sports_doc import write_files

import piste
from conftest import ROOT

SUMO_XML = (ROOT / "sim" / "models" / "sumo.xml").read_text()
SUMO_RULES = (ROOT / "rules" / "sports" / "sumo.rules").read_text()
MODEL_LINE = SUMO_RULES.splitlines().index("model sumo") + 1


def piste_in(folder: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "piste.cli", *args], capture_output=True, text=True, timeout=600, cwd=folder
    )


def sumo_variant(folder: Path, xml: str | None) -> Path:
    """Sumo's rule file naming `ring.xml` beside it (written unless `xml` is None)."""
    rules = folder / "ring.rules"
    rules.write_text(SUMO_RULES.replace("\nmodel sumo\n", '\nmodel "ring.xml"\n'))
    if xml is not None:
        (folder / "ring.xml").write_text(xml)
    return rules


def edit(old: str, new: str) -> str:
    assert old in SUMO_XML, old
    return SUMO_XML.replace(old, new, 1)


def xml_line(needle: str) -> int:
    return SUMO_XML[: SUMO_XML.index(needle)].count("\n") + 1


BROKEN = {
    "missing prefix": (
        edit('<body name="right/back_left_shin"', '<body name="back_left_shin"'),
        "body `back_left_shin` is part of right but not named `right/...`",
        xml_line('<body name="right/back_left_shin"'),
    ),
    "no counterpart": (
        edit('name="right/front_left_aux"', 'name="right/front_left_spur"'),
        "geom `left/front_left_aux` has no counterpart `right/front_left_aux`",
        xml_line('name="left/front_left_aux"'),
    ),
    "root not torso": (
        edit('<body name="left/torso"', '<body name="left/trunk"'),
        "player left has no root body `left/torso`",
        None,
    ),
    "actuator of the other player": (
        edit(
            '<motor name="left/front_left_hip" class="ant" joint="left/front_left_hip"/>',
            '<motor name="left/front_left_hip" class="ant" joint="right/front_left_hip"/>',
        ),
        "actuator `left/front_left_hip` drives `right/front_left_thigh`, not a part of left",
        xml_line('<motor name="left/front_left_hip"'),
    ),
    "not compiling": (
        edit("<worldbody>", "<worldbody><frobnicate/>"),
        "MuJoCo cannot compile it",
        xml_line("<worldbody>"),
    ),
    "missing file": (None, "cannot read model file `ring.xml`", None),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_rules_check_points_at_the_model_line_and_names_what_is_wrong(tmp_path: Path, case: str) -> None:
    xml, message, line = BROKEN[case]
    sumo_variant(tmp_path, xml)
    proc = piste_in(tmp_path, "rules", "check", "ring.rules")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    err = proc.stderr
    assert "Traceback" not in err and "panicked" not in err, err
    assert message in err, err
    assert f"--> ring.rules:{MODEL_LINE}:7" in err, err
    assert f'{MODEL_LINE} | model "ring.xml"' in err, err
    assert "|       ^^^^^^^^^^" in err, err
    if line is not None:
        assert f"at ring.xml:{line}" in err, err


def test_the_shipped_sumo_file_by_its_path_checks_clean(tmp_path: Path) -> None:
    sumo_variant(tmp_path, SUMO_XML)
    proc = piste_in(tmp_path, "rules", "check", "ring.rules")
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr


def test_the_vector_env_plays_a_model_file_sport(tmp_path: Path) -> None:
    write_files(tmp_path)
    env = piste.make_vec_env(rules=str(tmp_path / "pushers.rules"), n_envs=2)
    try:
        obs = env.reset()
        assert obs.shape == (2, 11)
        for _ in range(5):
            obs, reward, done, infos = env.step(np.zeros((2, 4), dtype=np.float32))
        assert np.isfinite(obs).all() and np.isfinite(reward).all()
    finally:
        env.close()


def test_a_replay_re_simulates_and_refuses_a_changed_model_file(tmp_path: Path) -> None:
    write_files(tmp_path)
    rec = piste_in(tmp_path, "simulate", "--rules", "pushers.rules", "--episodes", "2", "--record", "replays")
    assert rec.returncode == 0, rec.stdout + rec.stderr
    replay = sorted((tmp_path / "replays").rglob("*.replay"))[0]
    ok = piste_in(tmp_path, "replay", "verify", str(replay))
    assert ok.returncode == 0, ok.stdout + ok.stderr
    xml = tmp_path / "pushers.xml"
    xml.write_text(xml.read_text().replace('gear="5"', 'gear="6"'))
    changed = piste_in(tmp_path, "replay", "verify", str(replay))
    assert changed.returncode != 0, changed.stdout + changed.stderr
    assert "hash" in changed.stderr, changed.stderr


def test_the_player_record_names_the_model_file_and_its_sha256(tmp_path: Path) -> None:
    write_files(tmp_path)
    arena = piste._native.Arena(str(tmp_path / "pushers.rules"))
    sha = hashlib.sha256((tmp_path / "pushers.xml").read_bytes()).hexdigest()
    assert arena.player == {"model": "pushers", "model_sha256": sha, "obs_size": 11, "action_size": 4}


SCENARIO = """
[scenario]
name = "pushers"
seed = 3

[env]
rules = "pushers.rules"
n_envs = 2

[learner]
policy_net = [8]
value_net = [8]
hyperparameters = { n_steps = 64, batch_size = 64, n_epochs = 1 }

[metrics]
every = 128
window = 10

[report]
clips_per_stage = 0

[[stage]]
name = "warmup"
steps = 128
opponent = "stationary"
checkpoint_every = 128
"""


def test_a_scenario_trains_on_it_and_its_actor_file_refuses_a_changed_model_file(tmp_path: Path) -> None:
    write_files(tmp_path)
    (tmp_path / "pushers.toml").write_text(SCENARIO)
    run = piste_in(tmp_path, "run", "pushers.toml", "--out", "run", "--no-progress")
    assert run.returncode == 0, run.stdout + run.stderr
    (actor,) = sorted((tmp_path / "run" / "opponents").glob("*.piste-actor"))
    vs = ["simulate", "--rules", "pushers.rules", "--episodes", "1", "--left", str(actor)]
    played = piste_in(tmp_path, *vs)
    assert played.returncode == 0, played.stdout + played.stderr
    xml = tmp_path / "pushers.xml"
    xml.write_text(xml.read_text().replace('gear="5"', 'gear="6"'))
    refused = piste_in(tmp_path, *vs)
    assert refused.returncode != 0, refused.stdout + refused.stderr
    assert "trained on the `pushers` model" in refused.stderr, refused.stderr
