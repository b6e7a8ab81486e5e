"""Counts in messages and tables agree with their noun: at a count of 1 no output says "1 episodes",
"1 cells", "1 players" (piste.words.plural, and its Rust counterparts in `piste simulate`)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from conftest import run_piste

#: A count of 1 before a plural noun.
ONE_PLURAL = re.compile(r"(?<![\d.,])1 (episodes|cells|players|frames|steps|nodes|envs|threads)\b")


def test_plural() -> None:
    from piste.words import plural

    assert [plural(n, "episode") for n in (0, 1, 2)] == ["0 episodes", "1 episode", "2 episodes"]
    assert plural(1, "match", "matches") == "1 match" and plural(3, "match", "matches") == "3 matches"
    assert plural(12_000, "step", fmt=",") == "12,000 steps"


def test_an_evaluation_of_one_episode_says_episode() -> None:
    out = run_piste("eval", "stationary", "random", "--episodes", "1", check=True).stdout
    assert out.startswith("1 episode of "), out
    assert "(A left in 1 episode, right in 0)" in out and "distinct matches: 1 of 1 episode (" in out, out
    assert not ONE_PLURAL.search(out), out
    two = run_piste("eval", "stationary", "random", "--episodes", "2", check=True).stdout
    assert two.startswith("2 episodes of ") and "distinct matches: 2 of 2 episodes (" in two, two


def test_a_simulation_of_one_episode_says_episode() -> None:
    out = run_piste("simulate", "--episodes", "1", check=True).stdout
    assert "1 episode of " in out and "of 1 episode (distinct final states)" in out, out
    assert not ONE_PLURAL.search(out), out


def test_a_tournament_of_one_episode_per_pairing_says_episode(tmp_path: Path) -> None:
    out = run_piste(
        "tournament",
        "stationary",
        "random",
        "--episodes",
        "1",
        "--anchors",
        "",
        "--out",
        str(tmp_path / "t"),
        check=True,
    ).stdout
    assert "round robin of 2 players, 1 episode per pairing" in out and "(of 1 episode;" in out, out
    assert not ONE_PLURAL.search(out), out


def test_a_grid_of_one_cell_and_a_closing_line_of_one_episode(tmp_path: Path) -> None:
    from piste.cli.scenarios import closing_lines
    from piste.distributed.grid import CellOutcome, GridResult

    summary = GridResult(tmp_path, [CellOutcome(0, tmp_path / "c", status="done")]).summary()
    assert "of 1 cell" in summary and not ONE_PLURAL.search(summary), summary
    r = {"name": "final", "score": 1.0, "episodes": 1, "counts": {"win": 1}, "b": "random"}
    lines = "\n".join(closing_lines(tmp_path, [r], None))
    assert "A wins 100.0% of 1 episode against random" in lines, lines


def test_a_missing_grid_cell_of_a_one_cell_scenario(tmp_path: Path) -> None:
    from piste.training.scenario import ScenarioError, load

    p = tmp_path / "one.toml"
    p.write_text('[scenario]\nname = "one"\n[[stage]]\nname = "s"\nsteps = 64\nopponent = "stationary"\n')
    with pytest.raises(ScenarioError, match=r"grid cell 3 does not exist \(the grid has 1 cell\)"):
        load(p, cell=3)


def test_no_message_of_the_package_writes_a_plural_as_s_in_brackets() -> None:
    """ "1 clip(s)", "1 node(s)": a count is known when the message is made, so it says which."""
    root = Path(__file__).resolve().parents[1] / "bindings" / "python" / "piste"
    found = [
        f"{f.relative_to(root)}:{i}: {line.strip()}"
        for f in sorted(root.rglob("*.py"))
        for i, line in enumerate(f.read_text().splitlines(), 1)
        if re.search(r"\{[^{}]*\}[^\"'{}]*?\b[a-z]+\(s\)", line)  # "{n} clip(s)": a count, then a noun
    ]
    assert not found, "\n".join(found)
