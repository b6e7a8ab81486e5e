"""The hostile-input suite: every entry point against one shared corpus of bad inputs (empty, binary,
not UTF-8, huge, nested 5,000 deep, magic tags with garbage behind them, a checkpoint carrying a pickle
payload, a folder, a missing path, counts far past their bounds). For each pair: exit code 1 or 2 (or
a PisteError in Python), one line of message naming the input, no Python traceback, no Rust panic, no
new file, no code run from the input, within 10 s; the whole worker runs under a 2 GB data limit.

One worker process runs every case in-process (tests/hostile.py), so piste is imported once; `piste
serve` replaces its process with the engine binary, so its cases run that binary directly."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))
import hostile  # noqa: E402

LIMIT = 2 << 30
CASES = [
    "empty",
    "binary",
    "not_utf8",
    "nul_bytes",
    "huge",
    "deep_nesting",
    "replay_magic_only",
    "actor_magic_garbage",
    "huge_counts",
    "wrong_types",
    "json_garbage",
    "pickle_payload_zip",
    "folder",
    "missing",
]
ENTRIES = [
    "rules check",
    "rules run",
    "simulate --rules",
    "simulate --right",
    "run",
    "eval",
    "tournament",
    "replay verify",
    "replay render",
    "make_vec_env",
    "PisteEnv rules",
    "PisteEnv opponent",
    "parallel_env",
    "Arena",
    "connect",
]


def _limit() -> None:
    # Data (heap and private mappings), not address space: torch alone maps more than 2 GB of it.
    resource.setrlimit(resource.RLIMIT_DATA, (LIMIT, LIMIT))


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("hostile")
    marker = root / "marker"
    corpus = hostile.write_corpus(root / "corpus", marker)
    assert sorted(corpus) == sorted(CASES)
    (root / "corpus.json").write_text(json.dumps(corpus))
    out = root / "results.json"
    env = {**os.environ, "PYTHONFAULTHANDLER": "1"}
    p = subprocess.run(
        [sys.executable, str(HERE / "hostile.py"), str(root / "corpus.json"), str(root / "scratch"), str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        preexec_fn=_limit,
        env=env,
    )
    assert p.returncode == 0, f"the worker died ({p.returncode}): {p.stderr[-3000:]}"
    doc = json.loads(out.read_text())
    doc["marker"] = marker
    doc["corpus"] = corpus
    doc["by"] = {(r["entry"], r["case"]): r for r in doc["results"]}
    return doc


# Entry points whose input is read as a rule file: their errors are compiler-style diagnostics (one
# block per problem: message, `--> file:line:col`, the source line, a caret), by design.
RULE_READERS = {"rules check", "rules run", "simulate --rules"}


def _diagnostics(entry: str, case: str, stderr: str) -> bool:
    """A rule reader's block of diagnostics (which must still name the file, checked below)."""
    return entry in RULE_READERS


def _one_line(text: str) -> list[str]:
    return [line for line in text.strip().splitlines() if "error" in line.lower()]


@pytest.mark.parametrize("entry", ENTRIES)
def test_every_entry_point_refuses_every_bad_input_cleanly(run: dict, entry: str) -> None:
    failures = []
    for case in CASES:
        r = run["by"][(entry, case)]
        said = r.get("message") or r["stderr"]
        problems = []
        if "traceback" in r or "Traceback" in r["stderr"]:
            problems.append(f"raised {r.get('exception')}: {r.get('traceback', r['stderr'])[-600:]}")
        elif "piste_error" not in r and r.get("code") not in (1, 2):
            problems.append(f"exit code {r.get('code')} (returned {r['returned']})")
        if "panicked" in said or "PanicException" in said or "RUST_BACKTRACE" in said:
            problems.append("a Rust panic reached the user")
        if "error: error:" in said:
            problems.append("the message says `error: error:`")
        if r["new_files"]:
            problems.append(f"left new files {r['new_files']}")
        if r["seconds"] > hostile.CASE_SECONDS:
            problems.append(f"took {r['seconds']} s")
        if "traceback" not in r:
            lines = (
                _one_line(said) if "piste_error" not in r else [said.strip().splitlines()[0]] if said.strip() else []
            )
            name = Path(r["input"]).name
            if not lines:
                problems.append(f"no error message (stderr {r['stderr'][-300:]!r})")
            elif "piste_error" not in r and len(lines) > 1 and not _diagnostics(entry, case, r["stderr"]):
                problems.append(f"{len(lines)} error lines: {lines[:3]}")
            elif not any(name in x or r["input"] in x for x in (said.strip().splitlines() or [""])):
                problems.append(f"the message does not name {name}: {said.strip()[:300]!r}")
        if problems:
            failures.append(f"{case}: " + "; ".join(problems))
    assert not failures, f"{entry}:\n  " + "\n  ".join(failures)


def test_no_input_ran_code_and_the_worker_stayed_under_2_gb(run: dict) -> None:
    assert not run["marker"].exists()
    assert run["peak_rss"] < LIMIT


def _engine_binary() -> str:
    from piste.serve import engine_binary

    return engine_binary()


@pytest.mark.parametrize("case", CASES)
def test_serve_refuses_every_bad_rule_file(run: dict, case: str, tmp_path: Path) -> None:
    path = run["corpus"][case]
    p = subprocess.run(
        [_engine_binary(), "--rules", path, "--name", f"hostile-{os.getpid()}-{case}", "--attach-timeout", "1"],
        capture_output=True,
        text=True,
        timeout=hostile.CASE_SECONDS,
        preexec_fn=_limit,
        cwd=tmp_path,
    )
    assert p.returncode in (1, 2), (p.returncode, p.stderr[-500:])
    assert "panicked" not in p.stderr and Path(path).name in p.stderr, p.stderr[-500:]
    assert not list(tmp_path.iterdir())


# ---- each way in that once broke, a test of its own: one clean line, or correct behaviour ----------


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """`piste ARGV` in this process: its exit code and what it wrote to stderr."""
    from piste import cli

    capsys.readouterr()
    try:
        code = cli.main(argv)
    except SystemExit as e:  # argparse
        code = e.code if isinstance(e.code, int) else 2
    return code, capsys.readouterr().err


def _error_line(stderr: str) -> str:
    """The one line of an error; argparse prints its usage above it."""
    lines = [x for x in stderr.strip().splitlines() if "error" in x]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr and "panicked" not in stderr, stderr
    return lines[0]


def _typed_options() -> list[tuple[list[str], str, Any]]:
    """(subcommand words, option, type) for every option of every `piste` subcommand that has a type."""
    import argparse

    from piste import cli

    found: list[tuple[list[str], str, Any]] = []

    def walk(parser: argparse.ArgumentParser, words: list[str]) -> None:
        for a in parser._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sub in a.choices.items():
                    walk(sub, [*words, name])
            elif a.type is not None:
                assert a.type not in (int, float), f"piste {' '.join(words)} {a.dest}: an unbounded {a.type}"
                if a.option_strings:
                    found.append((words, a.option_strings[-1], a.type))

    walk(cli._parser(), [])
    return found


HUGE = ["18446744073709551616", "1" + "0" * 26, "9" * 5000]


def test_every_integer_option_refuses_every_size_past_its_limit_with_one_message(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from piste.cli import argtypes

    counted = [(w, o, t) for w, o, t in _typed_options() if getattr(t, "limit", None) is not None]
    assert len(counted) >= 25, counted  # every whole-number option of every subcommand has a stated limit
    for words, option, kind in counted:
        limit = kind.limit
        assert kind(str(limit)) == limit
        for value in [str(limit + 1), *HUGE]:
            code, err = _cli([*words, option, value], capsys)
            line = _error_line(err)
            assert code == 2 and f"argument {option}: " in line, (words, option, line)
            said = line.split(f"argument {option}: ", 1)[1]
            assert len(said) < 200, said
            if kind is argtypes.seed:  # a seed is not a count: its bound is 2**64
                assert said.startswith("a seed is below 2**64, not "), said
            else:
                assert said.startswith(value[:20]) and f"is above the limit of {limit} " in said, said
    # No other option turns a number of 27 digits into a whole number for the engine.
    for words, option, kind in _typed_options():
        if getattr(kind, "limit", None) is None:
            try:
                value = kind(HUGE[1])
            except Exception:  # noqa: BLE001 (argparse's ArgumentTypeError: refused, as it should be)
                continue
            assert not isinstance(value, int), (words, option, value)


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--episodes", "100000000000000000000000000"],
        ["simulate", "--episodes", "18446744073709551616"],
        ["simulate", "--record", "r", "--record-count", "100000000000000000000000"],
        ["serve", "--name", "hostile-huge", "--n-envs", "100000000000000000000000"],
        ["serve", "--name", "hostile-huge", "--max-episode-steps", "100000000000000000000000"],
    ],
)
def test_integers_past_64_bits_get_the_limit_error(
    argv: list[str], capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    code, err = _cli(argv, capsys)
    assert code == 2 and "is above the limit of" in _error_line(err)
    assert not list(tmp_path.iterdir())


def test_timeouts_past_the_maximum_are_refused_in_python(capsys: pytest.CaptureFixture[str]) -> None:
    import piste
    from piste.cli import argtypes

    with pytest.raises(piste.ConfigError, match=r"timeout = 1e\+300 is above the limit of 1e\+06 seconds"):
        piste.connect("hostile-timeout", timeout=1e300)
    with pytest.raises(piste.ConfigError, match=r"step_timeout = 1e\+32 is above the limit of 1e\+06 seconds"):
        piste.connect("hostile-timeout", timeout=0.1, step_timeout=1e32)
    with pytest.raises(piste.ConfigError, match=r"timeout must be a finite number of seconds >= 0, not nan"):
        piste.connect("hostile-timeout", timeout=float("nan"))
    code, err = _cli(["serve", "--name", "hostile-timeout", "--attach-timeout", "1e32"], capsys)
    assert code == 2 and "--attach-timeout: 1e32 is above the limit of 1e+06 seconds" in _error_line(err)
    assert argtypes.seconds("1e6") == 1e6


def _random_init_entries() -> dict[str, Callable[[float], Any]]:
    import gymnasium as gym

    import piste
    from piste.evaluation import evaluate

    return {
        "gym.make": lambda r: gym.make("piste/Match-v0", random_init=r),
        "PisteEnv": lambda r: piste.PisteEnv(random_init=r),
        "make_vec_env": lambda r: piste.make_vec_env(2, random_init=r),
        "parallel_env": lambda r: piste.parallel_env(random_init=r),
        "evaluate": lambda r: evaluate("lunge", "stationary", "foil", 2, 0, n_envs=1, random_init=r),
    }


@pytest.mark.parametrize("entry", ["gym.make", "PisteEnv", "make_vec_env", "parallel_env", "evaluate"])
def test_start_noise_is_bounded_in_every_python_interface(entry: str) -> None:
    import piste

    make = _random_init_entries()[entry]
    with pytest.raises(piste.ConfigError, match=r"random_init = 1e\+308 is above the limit of 100.0"):
        make(1e308)
    with pytest.raises(piste.ConfigError, match=r"random_init = 100.5 is above the limit of 100.0"):
        make(100.5)
    made = make(100.0)
    getattr(made, "close", lambda: None)()


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--random-init", "1e308"],
        ["eval", "lunge", "stationary", "--random-init", "1e308"],
        ["eval", "lunge", "stationary", "--random-init", "nan"],
        ["serve", "--name", "hostile-noise", "--random-init", "1e308"],
        ["watch", "lunge", "--random-init", "1e308"],
    ],
)
def test_start_noise_is_bounded_on_the_command_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, err = _cli(argv, capsys)
    line = _error_line(err)
    assert code == 2 and "--random-init: " in line
    assert "is above the limit of 100.0" in line or "expected a finite number >= 0, not nan" in line


@pytest.mark.parametrize("speed", ["1e-300", "0", "-1", "nan", "inf", "1e300", "0.009", "100.5"])
def test_watch_refuses_a_speed_out_of_its_range_when_parsing(
    speed: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from piste.cli import argtypes, media

    def watched(_args: object) -> int:
        raise AssertionError(f"--speed {speed} was accepted and the match started")

    monkeypatch.setattr(media, "_watch", watched)
    code, err = _cli(["watch", "lunge", "--speed", speed], capsys)
    line = _error_line(err)
    assert code == 2 and f"--speed: expected a playback speed in [0.01, 100.0] (1 is real time), not {speed}" in line
    assert argtypes.speed("0.01") == 0.01 and argtypes.speed("100") == 100.0


@pytest.mark.parametrize("seed", [2**64, -1, 1.5, True, "7"])
def test_make_vec_env_refuses_a_bad_seed_when_it_is_made(seed: object) -> None:
    import piste

    with pytest.raises(piste.ConfigError, match=r"a seed is a whole number in \[0, 2\*\*64\)"):
        piste.make_vec_env(2, seed=seed)


TINY = """
[scenario]
{name}
[env]
n_envs = 1
[learner]
hyperparameters = {{ n_steps = 8, batch_size = 8 }}
[report]
{report}
[[stage]]
name = "one"
steps = 8
opponent = "stationary"
{stage}
[[evaluation]]
episodes = 2
{evaluation}
"""


def _tiny(
    folder: Path, file: str = "tiny.toml", name: str = "", report: str = "", stage: str = "", ev: str = ""
) -> Path:
    p = folder / file
    p.write_text(TINY.format(name=name, report=report, stage=stage, evaluation=ev))
    return p


@pytest.mark.parametrize(
    ("name", "shown"),
    [
        ('"../../../../escaped"', "'../../../../escaped'"),
        ('"/tmp/absolute"', "'/tmp/absolute'"),
        ('"a\\u202e/b"', "'a\\u202e/b'"),
        ('"a\\u001b[31m"', "'a\\x1b[31m'"),
        ('".."', "'..'"),
        ('"' + "n" * 101 + '"', "characters)"),
    ],
)
def test_a_scenario_name_that_would_leave_runs_is_refused(
    name: str, shown: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from piste.training.scenario import ScenarioError, load

    work = tmp_path / "work"
    work.mkdir()
    p = _tiny(tmp_path, name=f"name = {name}")
    with pytest.raises(ScenarioError, match=r"tiny.toml:3: scenario.name: a scenario name .* is ") as e:
        load(p)
    assert shown in str(e.value)
    monkeypatch.chdir(work)
    code, err = _cli(["run", str(p), "--no-progress"], capsys)
    assert code == 1 and "scenario.name" in err and "Traceback" not in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["tiny.toml", "work"] and not list(work.iterdir())


def test_evaluation_names_and_a_file_named_oddly_are_checked_as_stage_names(tmp_path: Path) -> None:
    from piste.training.scenario import ScenarioError, load

    with pytest.raises(ScenarioError, match=r"evaluation\[0\].name: an evaluation's name is letters"):
        load(_tiny(tmp_path, ev='name = "../../x"'))
    dots = tmp_path / "dots.toml"
    dots.write_text(TINY.format(name="", report="", stage="", evaluation="").replace('"one"', '".."'))
    with pytest.raises(ScenarioError, match=r"stage\[0\].name: a stage name is not only dots; not '..'"):
        load(dots)
    with pytest.raises(ScenarioError, match=r"scenario.name: the scenario is named by its file, 'my run'"):
        load(_tiny(tmp_path, file="my run.toml"))
    assert load(_tiny(tmp_path, name='name = "fine-name_1.0"')).name == "fine-name_1.0"


@pytest.mark.parametrize(
    ("report", "stage", "message"),
    [
        ("replays_per_stage = 1000000000", "", r"report.replays_per_stage: 1000000000 is above the limit of 1000"),
        (
            "replays_per_stage = 5000\nclips_per_stage = 5000",
            "",
            r"report.clips_per_stage: 5000 is above the limit of 1000 clips per stage",
        ),
        (
            "",
            "checkpoint_every = 10000000000000000000000000",
            r"checkpoint_every: 1000.* is above the limit of 10+ steps",
        ),
        ("", "eval_every = 10000000000000000000000000", r"eval_every: 1000.* is above the limit of 10+ steps"),
        (
            "",
            'opponent = { kind = "self", refresh_every = 10000000000000000000000000 }',
            r"opponent.refresh_every: 1000.* is above the limit of 10+ steps",
        ),
    ],
)
def test_every_count_of_a_scenario_is_bounded_before_anything_is_written(
    report: str,
    stage: str,
    message: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from piste.training.scenario import ScenarioError, load

    p = _tiny(tmp_path, report=report, stage=stage)
    if "opponent = " in stage:
        p.write_text(p.read_text().replace('opponent = "stationary"\n', ""))
    with pytest.raises(ScenarioError, match=message):
        load(p)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    code, err = _cli(["run", str(p), "--out", str(work / "out"), "--no-progress"], capsys)
    assert code == 1 and "nothing was written" in err and not list(work.iterdir())


@pytest.mark.parametrize("target", ["file", "/dev/null"])
def test_out_that_is_not_a_folder_is_refused_and_nothing_is_written(
    target: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    p = _tiny(tmp_path)
    out = Path(target) if target.startswith("/") else tmp_path / "results.txt"
    if not target.startswith("/"):
        out.write_text("mine\n")
    monkeypatch.chdir(tmp_path)
    for extra in ([], ["--resume"]):
        code, err = _cli(["run", str(p), "--out", str(out), "--no-progress", *extra], capsys)
        assert code in (1, 2) and f"{out}: --out names a file, not a folder" in _error_line(err)
    assert sorted(x.name for x in tmp_path.iterdir()) == sorted({"tiny.toml", out.name} - {"null"})
    if target == "file":
        assert out.read_text() == "mine\n"
    else:
        assert out.is_char_device()


@pytest.mark.timeout(120)
def test_a_second_step_async_is_refused_and_the_connected_env_stays_usable(tmp_path: Path) -> None:
    import uuid

    import numpy as np

    import piste

    name = f"hostile-async-{uuid.uuid4().hex[:8]}"
    engine = subprocess.Popen(
        [sys.executable, "-m", "piste.cli", "serve", "--name", name, "--n-envs", "2", "--attach-timeout", "60"],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        env = piste.connect(name, timeout=60)
        try:
            env.reset()
            a = np.zeros((2, 10), np.float32)
            env.step_async(a)
            with pytest.raises(piste.ConfigError, match=r"step_async\(\) was already called; call step_wait\(\)"):
                env.step_async(a)
            obs, rewards, dones, infos = env.step_wait()
            assert obs.shape == (2, 60) and len(infos) == 2
            for _ in range(5):
                obs, rewards, dones, infos = env.step(a)
            assert np.all(np.isfinite(rewards))
        finally:
            env.close()
    finally:
        engine.terminate()
        engine.wait(10)


@pytest.fixture(scope="module")
def published_zip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An SB3 checkpoint in a folder piste did not make (a published model's, a share, a checkout)."""
    from stable_baselines3 import PPO

    import piste

    folder = tmp_path_factory.mktemp("published")
    model = PPO(
        "MlpPolicy",
        piste.make_vec_env(1),
        n_steps=8,
        batch_size=8,
        policy_kwargs={"net_arch": [8]},
        seed=0,
        device="cpu",
    )
    model.save(folder / "model.zip")
    return folder / "model.zip"


def test_checkpoint_exports_go_to_the_cache_never_beside_the_checkpoint(
    published_zip: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import hashlib

    from piste.actor_file import FORMAT_VERSION, is_actor_file
    from piste.errors import PisteIOError
    from piste.players.resolve import resolve_opponent

    folder, sha = published_zip.parent, hashlib.sha256(published_zip.read_bytes()).hexdigest()
    before = sorted(p.name for p in folder.iterdir())
    monkeypatch.setenv("PISTE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    code, err = _cli(["eval", str(published_zip), "stationary", "--episodes", "2", "--n-envs", "1"], capsys)
    assert code == 0, err
    actor = tmp_path / "cache" / "actors" / sha / f"v{FORMAT_VERSION}" / "model.piste-actor"
    assert is_actor_file(actor) and sorted(p.name for p in folder.iterdir()) == before
    stamp = actor.stat().st_mtime_ns, actor.stat().st_ino
    argv = ["tournament", str(published_zip), "--anchors", "stationary", "--episodes", "2", "--out", "t"]
    code, err = _cli(argv, capsys)
    assert code == 0, err
    assert (actor.stat().st_mtime_ns, actor.stat().st_ino) == stamp, "exported again"
    assert sorted(p.name for p in folder.iterdir()) == before
    # Without the variable, XDG's cache folder; a cache that cannot be made says which variable moves it.
    monkeypatch.delenv("PISTE_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert resolve_opponent(published_zip) == str(
        tmp_path / "xdg" / "piste" / "actors" / sha / f"v{FORMAT_VERSION}" / "model.piste-actor"
    )
    monkeypatch.setenv("PISTE_CACHE_DIR", str(published_zip))  # a file: no folder can be made in it
    with pytest.raises(PisteIOError, match=r"cannot create it: Not a directory \(.* set PISTE_CACHE_DIR"):
        resolve_opponent(published_zip)
    assert sorted(p.name for p in folder.iterdir()) == before


@pytest.mark.parametrize("command", ["eval", "tournament", "simulate"])
def test_the_help_says_where_checkpoint_exports_go(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    from piste import cli

    with pytest.raises(SystemExit):
        cli.main([command, "--help"])
    said = " ".join(capsys.readouterr().out.split())
    assert "piste's cache ($PISTE_CACHE_DIR, else $XDG_CACHE_HOME/piste or ~/.cache/piste" in said
    assert "never beside the checkpoint" in said
