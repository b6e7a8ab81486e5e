"""The reference code's test protocol as an evaluation: one env, A sampling on the left against B
deterministic, the start drifting after the env's first steps, episodes cut after 501 steps, the
counts in all and by blocks; the same call gives the same counts."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from piste.errors import ConfigError
from piste.evaluation import evaluate, foul_as_loss
from piste.evaluation.reference import EPISODE_STEPS, evaluate_reference


def test_blocks_add_up_to_the_whole_and_the_call_is_deterministic() -> None:
    r = evaluate_reference("lunge", "stationary", rules="foil", episodes=12, seed=4, drift_after=300, block=5)
    assert [b["episodes"] for b in r["blocks"]] == [5, 5, 2]
    for k, n in r["counts"].items():
        assert sum(b["counts"][k] for b in r["blocks"]) == n, k
    assert sum(r["counts"].values()) == 12
    assert r["episode_steps"] == EPISODE_STEPS and r["drift"]["after_steps"] == 300
    assert r == evaluate_reference("lunge", "stationary", rules="foil", episodes=12, seed=4, drift_after=300, block=5)


def test_its_json_has_the_evaluation_layout_that_reports_and_the_results_page_read() -> None:
    # Both scorings, in all and by blocks, as `piste eval --json` writes them: a table made by this
    # protocol is read where any evaluation is (the results page refused one without `foul_as_loss`).
    r = evaluate_reference("lunge", "random", rules="foil", episodes=8, seed=2, drift_after=0, block=3)
    assert r["foul_as_loss"] == foul_as_loss(r["counts"])
    assert [b["foul_as_loss"] for b in r["blocks"]] == [foul_as_loss(b["counts"]) for b in r["blocks"]]
    assert sum(r["foul_as_loss"].values()) + r["counts"]["physics_fault"] == 8
    plain = evaluate("lunge", "random", "foil", episodes=2, seed=2, n_envs=1)
    assert set(plain["foul_as_loss"]) == set(r["foul_as_loss"])


def test_the_drift_changes_the_matches_only_after_its_start() -> None:
    # The lunge against a still fencer plays the same match from the on-guard pose every time (one
    # distinct final state); once the start drifts, the matches differ.
    still = evaluate_reference("lunge", "stationary", rules="foil", episodes=6, seed=1, drift_after=10**9)
    assert still["distinct_matches"] == 1
    assert still["counts"]["win"] == 6
    drifting = evaluate_reference("lunge", "stationary", rules="foil", episodes=6, seed=1, drift_after=0)
    assert drifting["distinct_matches"] > 1


def test_bad_counts_are_refused() -> None:
    with pytest.raises(ConfigError, match="block must be a whole number >= 1"):
        evaluate_reference("lunge", "stationary", episodes=2, block=0)
    with pytest.raises(ConfigError, match="drift_after = 100000000000000000000 is above the limit"):
        evaluate_reference("lunge", "stationary", episodes=2, drift_after=10**20)
    with pytest.raises(ConfigError, match="episodes must be"):
        evaluate_reference("lunge", "stationary", episodes=0)


def _eval(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "piste.cli", "eval", *args], capture_output=True, text=True)


def test_piste_eval_runs_the_reference_protocol() -> None:
    args = ["lunge", "stationary", "--protocol", "reference", "--rules", "foil", "--episodes", "12", "--seed", "4"]
    args += ["--drift-after", "300", "--block", "5"]
    out = _eval(*args, "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert "commit" in r  # the piste that played it (None outside a git checkout)
    r.pop("commit")
    assert r == evaluate_reference("lunge", "stationary", rules="foil", episodes=12, seed=4, drift_after=300, block=5)
    text = _eval(*args).stdout
    # One row in all, then one per block, each with A's score.
    rows = [line.split() for line in text.splitlines() if line.startswith(("all ", "0-4", "5-9", "10-11"))]
    assert [row[0] for row in rows] == ["all", "0-4", "5-9", "10-11"]
    assert [float(row[-1]) for row in rows[1:]] == [round(b["score"], 3) for b in r["blocks"]]
    assert "accumulating across resets after 300 env steps" in text


def test_the_reference_protocol_defaults_to_the_authors_rules_and_refuses_what_it_fixes() -> None:
    r = json.loads(_eval("lunge", "stationary", "--protocol", "reference", "--episodes", "2", "--json").stdout)
    assert r["rules"].endswith("foil_authors.rules") and r["drift"]["after_steps"] == 50_000
    for extra in (["--sample", "a"], ["--random-init", "0.1"], ["--record", "x"]):
        out = _eval("lunge", "stationary", "--protocol", "reference", "--episodes", "2", *extra)
        assert out.returncode == 1 and out.stderr.startswith("error: --protocol reference fixes what " + extra[0])
        assert "Traceback" not in out.stderr
