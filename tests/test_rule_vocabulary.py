"""Rule files are checked against the engine's models: an arena part the model lacks is an error of
`piste rules check` with its line and a suggestion; a contact the model never reports is a warning of
`rules check`, of `piste simulate` and of every engine build (env, vector env, scenario); and a
scenario whose rule file does not compile shows the file's diagnostics whole under `env.rules`."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

import piste
from conftest import SPORTS, run_piste

NEVER = """include "{foil}"
event touch = contact self.sword_tip -> opponent.{{x_slide, hat}}
"""

RAIL = """include "{foil}"
event floored = contact self.sword_tip -> arena.rail
priority touch > out > clock > floored
"""

# Two mistakes in one file: a typo in a term's weight and an unknown state.
BROKEN = """include "{foil}"
param w_close = 1
bonus close weight w_clsoe = 0 - dist(self.sword_tip, opponent.shoulder_pan)
state idle {{ on out -> hitt(self) }}
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text.format(foil=SPORTS / "foil.rules"))
    return p


def test_an_unknown_arena_part_is_an_error_of_rules_check(tmp_path: Path) -> None:
    proc = run_piste("rules", "check", str(write(tmp_path, "rail.rules", RAIL)))
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "unknown arena part `rail`" in proc.stderr and "rail.rules:2:" in proc.stderr, proc.stderr
    assert "did you mean `rail_left` or `rail_right`?" in proc.stderr, proc.stderr


def test_a_contact_the_model_never_reports_is_a_warning_of_rules_check(tmp_path: Path) -> None:
    proc = run_piste("rules", "check", str(write(tmp_path, "never.rules", NEVER)))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "never reports a contact" in proc.stderr and "never.rules:2:" in proc.stderr, proc.stderr
    # Negative control: the shipped sport has none.
    proc = run_piste("rules", "check", str(SPORTS / "foil.rules"))
    assert proc.returncode == 0 and "never reports" not in proc.stderr, proc.stderr


def test_simulate_says_it_with_the_line(tmp_path: Path) -> None:
    proc = run_piste("simulate", "--rules", str(write(tmp_path, "never.rules", NEVER)), "--episodes", "1")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "never reports a contact" in proc.stderr and "never.rules:2:" in proc.stderr, proc.stderr


def test_every_engine_build_warns(tmp_path: Path) -> None:
    path = write(tmp_path, "never.rules", NEVER)
    with pytest.warns(piste.RulesWarning, match=r"never reports a contact") as got:
        env = piste.PisteEnv(rules=str(path))
    env.close()
    assert "never.rules:2:" in str(got[0].message)
    with pytest.warns(piste.RulesWarning):
        venv = piste.make_vec_env(2, rules=str(path))
    venv.close()
    # Negative control: a shipped sport builds without a warning.
    with warnings.catch_warnings():
        warnings.simplefilter("error", piste.RulesWarning)
        piste.PisteEnv(rules="foil").close()


def test_a_scenario_shows_the_rule_file_s_diagnostics_whole(tmp_path: Path) -> None:
    from piste.training.scenario import ScenarioError, load

    rules = write(tmp_path, "broken.rules", BROKEN)
    sc = tmp_path / "s.toml"
    sc.write_text(f'[env]\nrules = "{rules}"\n\n[[stage]]\nname = "a"\nsteps = 10\nopponent = "random"\n')
    with pytest.raises(ScenarioError) as e:
        load(sc)
    text = str(e.value)
    assert f"{sc}:2: env.rules: the rule file" in text, text
    assert "env.params" not in text, text
    # Both diagnostics, each with its caret line and suggestion.
    assert "unknown parameter `w_clsoe`" in text and "did you mean `w_close`?" in text, text
    assert "unknown state `hitt`" in text and "did you mean `hit`?" in text, text
    assert text.count("^") >= 2, text
