"""A misspelt name gets the name it was meant to be, wherever a user types one: a sport, an opponent,
a choice or a subcommand on the command line (`simulate`, `eval`, `serve`), a keyword of
`gym.make("piste/Match-v0", ...)`. One helper (`piste.errors.did_you_mean`) spells every suggestion;
a bad value prints one line and where the options are listed, not argparse's usage block."""

from __future__ import annotations

import gymnasium as gym
import pytest

import piste
from piste import cli
from piste.errors import ConfigError, did_you_mean


def _error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    capsys.readouterr()
    with pytest.raises(SystemExit) as e:
        cli.main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2, err
    assert "usage:" not in err and "Traceback" not in err, err
    return err


@pytest.mark.parametrize(
    "argv, suggestion",
    [
        (["simulate", "--rules", "fiol"], "unknown sport `fiol`; did you mean `foil`?"),
        (["simulate", "--left", "lunje"], "unknown opponent `lunje`; did you mean `lunge`?"),
        (["simulate", "--sample", "lef"], "'lef'; did you mean `left`?"),
        (["simulat"], "'simulat'; did you mean `simulate`?"),
        (["serve", "--name", "x", "--right", "retreet"], "unknown opponent `retreet`; did you mean `retreat`?"),
        (["serve", "--name", "x", "--rules", "sabr"], "unknown sport `sabr`; did you mean `sabre`?"),
        (["serve", "--name", "x", "--on-learner-death", "exitt"], "did you mean `exit`?"),
        (["eval", "lunge", "random", "--sample", "bothh"], "did you mean `both`?"),
    ],
)
def test_a_misspelt_name_on_the_command_line_gets_a_suggestion(
    argv: list[str], suggestion: str, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _error(argv, capsys)
    assert suggestion in err, err
    assert f"`piste {argv[0]} --help` lists the options" in err or argv == ["simulat"], err


@pytest.mark.parametrize(
    "argv, suggestion",
    [
        (["eval", "lunje", "random", "--episodes", "2"], "unknown opponent `lunje`; did you mean `lunge`?"),
        (["eval", "lunge", "random", "--rules", "epe", "--episodes", "2"], "unknown sport `epe`; did you mean `epee`?"),
    ],
)
def test_eval_suggests_too(argv: list[str], suggestion: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(argv) == 1
    assert suggestion in capsys.readouterr().err


def test_an_unknown_opponent_names_every_kind_of_player() -> None:
    with pytest.raises(ConfigError) as e:
        piste.PisteEnv(opponent="fencer")
    msg = str(e.value)
    assert "did you mean" not in msg, msg  # nothing is close to `fencer`: no guess
    for kind in ("stationary", "retreat", ".piste-actor", ".zip"):
        assert kind in msg, msg


@pytest.mark.parametrize(
    "kwargs, suggestion",
    [
        ({"opponnet": "lunge"}, "PisteEnv has no argument `opponnet`; did you mean `opponent`?"),
        ({"opponent": "lunje"}, "unknown opponent `lunje`; did you mean `lunge`?"),
        ({"rules": "sabr"}, "unknown sport `sabr`; did you mean `sabre`?"),
    ],
)
def test_gym_make_keywords_and_values_get_suggestions(kwargs: dict, suggestion: str) -> None:
    with pytest.raises(ConfigError, match="did you mean") as e:
        gym.make(piste.ENV_ID, **kwargs)
    assert suggestion in str(e.value)


def test_gym_make_still_builds_the_env_with_its_render_mode() -> None:
    env = gym.make(piste.ENV_ID, opponent="lunge", render_mode="rgb_array")
    assert isinstance(env.unwrapped, piste.PisteEnv) and env.render_mode == "rgb_array"
    env.close()


def test_a_rule_file_path_is_not_taken_for_a_misspelt_sport(tmp_path) -> None:
    from piste.training.scenario import ScenarioError, load

    for rules, wanted, unwanted in (
        ("my_foil.rules", "looked in the scenario's folder", "did you mean"),
        ("sabr", "did you mean `sabre`?", None),
    ):
        s = tmp_path / "s.toml"
        s.write_text(f'[env]\nrules = "{rules}"\n\n[[stage]]\nname = "a"\nsteps = 10\nopponent = "random"\n')
        with pytest.raises(ScenarioError) as e:
            load(s)
        line = next(x for x in str(e.value).splitlines() if "env.rules" in x)
        assert wanted in line and str(tmp_path) in line, line
        assert unwanted is None or unwanted not in line, line


def test_the_helper_suggests_only_what_is_close() -> None:
    assert did_you_mean("lunje", ["lunge", "retreat"]) == "; did you mean `lunge`?"
    assert did_you_mean("fencer", ["lunge", "retreat"]) == ""
