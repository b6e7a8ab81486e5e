"""The command line end to end: rule files, simulations, replays, and what bad input gets."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import ROOT, SPORTS, piste_json, run_piste


@pytest.mark.parametrize(
    "sport", ["foil", "epee", "sabre", "foil_bout", "foil_right_of_way", "foil_cards", "foil_authors"]
)
def test_every_shipped_sport_checks(sport: str) -> None:
    proc = run_piste("rules", "check", str(SPORTS / f"{sport}.rules"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "touch" in proc.stdout


def test_a_broken_rule_file_prints_every_diagnostic(tmp_path: Path) -> None:
    bad = tmp_path / "bad.rules"
    text = (
        (SPORTS / "foil.rules")
        .read_text()
        .replace("-> hit(self)", "-> hitt(self)")
        .replace("priority touch > out > clock", "priority touch > outt > clock")
    )
    bad.write_text(text)
    proc = run_piste("rules", "check", str(bad))
    assert proc.returncode == 1
    out = proc.stdout + proc.stderr
    assert f"{bad}:" in out and "hitt" in out and "outt" in out, out
    assert "^" in out


def test_rules_run_decides_a_counter_touch(tmp_path: Path) -> None:
    events = tmp_path / "events.json"
    events.write_text(
        json.dumps([{"step": 10, "event": "touch", "agent": "left"}, {"step": 40, "event": "touch", "agent": "right"}])
    )
    out = piste_json("rules", "run", str(SPORTS / "foil.rules"), "--events", str(events))
    assert out["winner"] is None and out["cause"] == "double", out
    assert out["decided_step"] == 10 and out["end_step"] == 40
    late = tmp_path / "late.json"
    late.write_text(
        json.dumps([{"step": 10, "event": "touch", "agent": "left"}, {"step": 41, "event": "touch", "agent": "right"}])
    )
    out = piste_json("rules", "run", str(SPORTS / "foil.rules"), "--events", str(late))
    assert out["winner"] == "left" and out["rewards"] == {"left": 10.0, "right": -10.0}, out


def test_simulate_does_not_depend_on_threads_or_envs() -> None:
    base = [
        "simulate",
        "--rules",
        "foil",
        "--seed",
        "3",
        "--episodes",
        "6",
        "--left",
        "lunge",
        "--right",
        "random",
        "--random-init",
        "0.1",
    ]
    a = piste_json(*base, "--n-envs", "1", "--threads", "1")
    b = piste_json(*base, "--n-envs", "3", "--threads", "2")
    assert a == b
    assert sum(a["counts"].values()) == 6
    c = piste_json(*[x if x != "3" else "4" for x in base], "--n-envs", "1")
    assert c["state_hash"] != a["state_hash"], "another seed plays other matches"


def test_simulate_prints_the_outcome_table() -> None:
    proc = run_piste(
        "simulate", "--rules", "foil", "--episodes", "4", "--left", "lunge", "--right", "stationary", check=True
    )
    for row in ("win", "lose", "draw", "foul by left", "foul by right", "foul by both", "timeout", "mean length"):
        assert row in proc.stdout, proc.stdout
    assert "win                    4" in proc.stdout, proc.stdout
    # One vocabulary with `piste eval`'s table: the same words for the same lines.
    assert (
        "(distinct final states)" in proc.stdout and "actions: left deterministic, right deterministic" in proc.stdout
    )


def test_a_random_player_is_not_called_deterministic(capsys: pytest.CaptureFixture[str]) -> None:
    from piste import cli

    assert cli.main(["simulate", "--episodes", "2", "--left", "lunge", "--right", "random"]) == 0
    assert "actions: left deterministic, right random (seeded)" in capsys.readouterr().out
    assert cli.main(["eval", "random", "lunge", "--episodes", "2", "--n-envs", "1"]) == 0
    assert "actions: A random (seeded), B deterministic" in capsys.readouterr().out


def test_recorded_replays_verify_and_altered_ones_are_refused(tmp_path: Path) -> None:
    run_piste(
        "simulate",
        "--rules",
        "foil",
        "--episodes",
        "2",
        "--left",
        "lunge",
        "--right",
        "random",
        "--record",
        str(tmp_path),
        check=True,
    )
    replay = tmp_path / "match_000000.replay"
    proc = run_piste("replay", "verify", str(replay), check=True)
    assert proc.stdout.startswith("identical")
    data = bytearray(replay.read_bytes())
    data[len(data) // 2] ^= 1
    altered = tmp_path / "altered.replay"
    altered.write_bytes(bytes(data))
    proc = run_piste("replay", "verify", str(altered))
    assert proc.returncode == 2 and "checksum" in proc.stderr, proc.stderr
    truncated = tmp_path / "truncated.replay"
    truncated.write_bytes(replay.read_bytes()[:100])
    proc = run_piste("replay", "verify", str(truncated))
    assert proc.returncode == 2 and "truncated" in proc.stderr, proc.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["simulate", "--rules", "curling"], "unknown sport"),
        (["simulate", "--rules", "nope.rules"], "does not exist"),
        (["simulate", "--left", "fencer"], "unknown opponent `fencer`"),
        (["simulate", "--episodes", "0"], ">= 1"),
        (["simulate", "--seed", "-1"], ">= 0"),
        (["simulate", "--random-init", "nan"], "finite"),
        (["simulate", "--set", "w_energyy=1"], "w_energy"),
        (["simulate", "--set", "w_energy"], "NAME=VALUE"),
    ],
)
def test_bad_command_lines_get_clear_errors(args: list[str], message: str) -> None:
    proc = run_piste(*args)
    assert proc.returncode != 0
    assert message in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


def test_a_missing_replay_is_a_clear_error(tmp_path: Path) -> None:
    proc = run_piste("replay", "verify", str(tmp_path / "none.replay"))
    assert proc.returncode == 2 and "none.replay" in proc.stderr and "Traceback" not in proc.stderr


def test_demo_prints_outcome_tables() -> None:
    proc = run_piste("demo", check=True)
    assert proc.stdout.count("mean length") == 3, proc.stdout
    assert str(ROOT) not in proc.stdout or "foil.rules" in proc.stdout


def test_results_loads_the_study_from_the_checkout_and_says_so_in_one_line_elsewhere(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    import argparse
    import sys

    from piste.cli import results

    found = results.study()
    assert found is not None and found.__name__ == "studies.paper.build"
    # Where piste runs from something that is not its checkout (an installed wheel), there is no study.
    monkeypatch.delitem(sys.modules, "studies")
    monkeypatch.setattr(results, "CHECKOUT", tmp_path)
    args = argparse.Namespace(manifest=tmp_path / "runs.toml", runs=tmp_path, docs=tmp_path / "docs", clips=False)
    assert results.main(args) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not available from the wheel" in err, err
    assert not (tmp_path / "docs").exists()


def _options(parser, words: list[str]):
    """(subcommand words, action) for every argument of every `piste` subcommand, walked from the top."""
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, [*words, name])
        elif not isinstance(action, argparse._HelpAction):
            yield words, action


def test_every_option_has_a_help_line_that_states_its_default() -> None:
    """A flag (on or off) and a required argument have no default to state; every other option's
    help says its default, in argparse's value or in words."""
    import argparse

    from piste import cli
    from piste.cli.argtypes import DefaultsFormatter

    missing = []
    for words, action in _options(cli._parser(), ["piste"]):
        shown = DefaultsFormatter("piste")._get_help_string(action)
        name = " ".join([*words, *(action.option_strings[:1] or [action.dest])])
        if not (action.help or "").strip():
            missing.append(f"{name}: no help line")
        flag = isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction))
        positional = not action.option_strings and action.nargs not in ("?", "*")
        if not (flag or action.required or positional) and "default" not in shown:
            missing.append(f"{name}: its help does not state its default")
    assert not missing, "\n".join(missing)


def test_the_help_shows_the_defaults() -> None:
    proc = run_piste("simulate", "--help", check=True)
    assert "matches to play (default: 10)" in " ".join(proc.stdout.split()), proc.stdout
