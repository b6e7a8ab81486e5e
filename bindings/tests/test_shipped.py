"""What ships with the package and the facts that live in one place: shipped sports and scenarios by
name, the optional extras, the one opponent list and resolver, the one algorithm list, the one file
digest, and the engine server's options."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

import piste
from piste import _native, cli, evaluation, extras, files, serve, shipped
from piste.errors import ConfigError, PisteError, PisteIOError
from piste.players import resolve as opponents
from piste.training import algorithms, scenario
from piste.training.scenario.schema import Choice

ROOT = Path(__file__).resolve().parents[2]


def test_shipped_scenarios_are_the_repository_files_by_name() -> None:
    names = shipped.scenarios()
    on_disk = sorted(
        p.relative_to(ROOT / "scenarios").with_suffix("").as_posix() for p in (ROOT / "scenarios").rglob("*.toml")
    )
    assert names == on_disk and "quickstart" in names and "paper/algorithms" in names
    for name in names:
        assert shipped.scenario_path(name).read_bytes() == (ROOT / "scenarios" / f"{name}.toml").read_bytes()
    assert shipped.sport_path("foil").read_bytes() == (ROOT / "rules" / "sports" / "foil.rules").read_bytes()


def test_a_scenario_name_that_is_not_shipped_is_refused_with_a_suggestion(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="did you mean `quickstart`") as e:
        shipped.scenario_path("quickstrat")
    assert "two_step" in str(e.value)
    # A .toml value is always a file: its reader says what is wrong with it.
    assert shipped.scenario_path(tmp_path / "missing.toml") == tmp_path / "missing.toml"
    mine = tmp_path / "quickstart"
    mine.write_text("")
    assert shipped.scenario_path(mine) == mine  # a file of that name wins


def test_rules_check_takes_a_shipped_sport_by_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["rules", "check", "foil"]) == 0
    assert capsys.readouterr().out.startswith(f"{shipped.sport_path('foil')}: ok")
    assert cli.main(["rules", "check", "no_such.rules"]) != 0  # still a path, reported by the checker
    assert "cannot read" in capsys.readouterr().err


def test_a_missing_extra_is_named_and_a_run_skips_its_clips_in_one_line(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    assert extras.missing("video") is None  # the repository's venv has everything
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name.startswith("imageio") else real(name, *a)
    )
    line = extras.missing("video")
    assert line is not None and "`video` extra" in line and "pip install 'piste[video]'" in line
    with pytest.raises(extras.MissingExtra, match=r"piste\[video\]") as e:
        extras.require("video")
    assert isinstance(e.value, PisteError)
    if extras.missing("ray"):  # the distributed runner's extra is not in the repository's venv
        with pytest.raises(extras.MissingExtra, match=r"pip install 'piste\[ray\]'"):
            extras.require("ray")
    from piste.media.clips import render_clips

    for stage in ("00_a", "01_b"):
        (tmp_path / "replays" / stage).mkdir(parents=True)
        (tmp_path / "replays" / stage / "index.json").write_text(json.dumps({"replays": [{"file": "x.replay"}]}))
    lines = render_clips(tmp_path, per_stage=1)
    assert len(lines) == 1 and lines[0].startswith("could not render the clips") and "piste[video]" in lines[0]


def test_the_built_in_opponents_are_the_engines_list_everywhere() -> None:
    assert opponents.BUILT_IN == tuple(_native.BUILT_IN_OPPONENTS)
    assert evaluation.BUILT_IN is opponents.BUILT_IN
    assert cli.OPPONENTS is opponents.BUILT_IN


def test_one_resolver_with_the_engines_message() -> None:
    for name in (*opponents.BUILT_IN, "learner"):
        assert opponents.resolve_opponent(name) == name
    messages = []
    for attempt in (
        lambda: opponents.resolve_opponent("fencer"),
        lambda: evaluation.engine_player("fencer"),
        lambda: piste.PisteEnv(opponent="fencer"),
        lambda: _native.Engine(str(piste.sport_path("foil")), 1, 1, [], 0.0, "learner", "fencer"),
    ):
        with pytest.raises(ConfigError) as e:
            attempt()
        messages.append(str(e.value))
    assert len(set(messages)) == 1 and "unknown opponent `fencer`" in messages[0], messages
    with pytest.raises(SystemExit):
        cli.main(["simulate", "--left", "fencer"])


def test_one_algorithm_list() -> None:
    # The one table: every algorithm has its networks, and the scenario schema offers exactly these.
    assert set(algorithms.NETWORKS) == set(algorithms.ALGORITHMS) and "DDPG" in algorithms.ALGORITHMS
    assert algorithms.ON_POLICY == ("PPO", "A2C", "DAC")
    kind = scenario.SCHEMA["learner"]["algorithm"].kind
    assert isinstance(kind, Choice) and kind.names == algorithms.ALGORITHMS


def test_one_file_digest(tmp_path: Path) -> None:
    f = tmp_path / "f"
    f.write_bytes(b"piste")
    assert files.sha256_file(f) == files.sha256_bytes(b"piste")
    with pytest.raises(PisteIOError, match="gone"):
        files.sha256_file(tmp_path / "gone")


def _options(p: argparse.ArgumentParser) -> dict[str, object]:
    return {a.dest: (a.option_strings, a.default, a.required) for a in p._actions if a.dest != "help"}


def test_the_engine_servers_options_are_declared_once() -> None:
    top = cli._parser()
    sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
    engine = argparse.ArgumentParser()
    serve.add_arguments(engine)
    assert _options(sub.choices["serve"]) == _options(engine)
    args = engine.parse_args(["--name", "n", "--record", "r", "--set", "a=1"])
    kw = serve.engine_kwargs(args)
    import inspect

    # Every option reaches the Rust server by the name it takes, and the server takes nothing else.
    assert set(kw) == set(inspect.signature(_native.serve).parameters)
    assert kw["record"] == "r" and kw["sets"] == ["a=1"] and kw["rules"].endswith("foil.rules")
