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
from pathlib import Path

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
    "FoilEnv rules",
    "FoilEnv opponent",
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
