"""The committed docs/results.md is what `piste results --from-docs` makes of the committed run data
(docs/results/): every verdict recomputes from the files beside it, and a page edited by hand, or data
changed without regenerating the page, fails here."""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from studies.tests import ROOT

MANIFEST = Path("docs/results/runs.toml")  # relative, as the page names it


def _rebuilt(tmp: Path, monkeypatch: pytest.MonkeyPatch, edit: Callable[[Path], None] | None = None) -> str:
    """The page `piste results --from-docs` writes from a copy of docs/ (changed by `edit` first)."""
    from studies.paper.build import build

    shutil.copytree(ROOT / "docs", tmp / "docs")
    if edit is not None:
        edit(tmp / "docs")
    monkeypatch.chdir(tmp)
    build(MANIFEST, Path("runs"), Path("docs"), from_docs=True)
    return (tmp / "docs" / "results.md").read_text(encoding="utf-8")


def test_the_committed_page_is_the_one_its_committed_data_gives(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    committed = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    rebuilt = _rebuilt(tmp_path, monkeypatch)
    assert rebuilt == committed, "docs/results.md differs from its data: run `piste results --from-docs`"
    # The figures too: the same curves draw the same bytes.
    for key in ("fig4", "fig5", "fig6", "fig7"):
        png = f"docs/results/{key}.png"
        assert (tmp_path / png).read_bytes() == (ROOT / png).read_bytes(), png


def _swap_win_and_lose(docs: Path) -> None:
    metrics = docs / "results" / "algorithms_ppo_s0" / "metrics.csv"
    head, *rows = metrics.read_text().splitlines()
    cols = head.split(",")
    w, lo = cols.index("win"), cols.index("lose")
    out = [head]
    for r in rows:
        v = r.split(",")
        v[w], v[lo] = v[lo], v[w]
        out.append(",".join(v))
    metrics.write_text("\n".join(out) + "\n")


def test_a_change_to_the_committed_data_shows_on_the_rebuilt_page(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Negative control: one run's curve changed (its wins made losses) changes the page its data gives.
    committed = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    rebuilt = _rebuilt(tmp_path, monkeypatch, _swap_win_and_lose)
    assert rebuilt != committed

    def fig4(md: str) -> str:
        return md.split("## Fig. 4")[1].split("## Fig. 5")[0]

    assert fig4(rebuilt) != fig4(committed)  # the change lands where the run is judged


# The committed files that name paths: none may be a path of the machine that ran the run.
NAMED = ("*/*.json", "*/scenario.toml", "*/evaluation/*.json")
ABSOLUTE = re.compile(r'"(/[^"]*)"')


def test_no_committed_run_file_names_a_path_of_the_machine_that_ran_it() -> None:
    files = [f for pattern in NAMED for f in (ROOT / "docs" / "results").glob(pattern)]
    files += list((ROOT / "docs" / "results" / "two_step_s0_sampled").glob("*.json"))
    assert len(files) > 40
    found = {f.relative_to(ROOT).as_posix(): m for f in files if (m := ABSOLUTE.findall(f.read_text()))}
    assert not found, found
    assert not ABSOLUTE.search((ROOT / "docs" / "results.md").read_text().replace("`", '"'))


def test_paths_are_made_relative_to_the_runs_root_or_the_checkout_and_nothing_else_is_guessed() -> None:
    from studies.paper.paths import relative_path, relative_paths

    assert relative_path("/work/runs/two_step_s0/opponents/x.piste-actor", "/work/runs") == (
        "runs/two_step_s0/opponents/x.piste-actor"
    )
    assert relative_path("/work/wt/train6/scenarios/paper/algorithms.toml", "/work/runs") == (
        "scenarios/paper/algorithms.toml"
    )
    # Negative controls: a path that is neither stays as it was (and the test above would catch it), and
    # a name that only ends like a checkout's file outside its folders is not taken for one.
    sha = "7b" * 32
    assert relative_path(f"/root/.cache/piste/actors/{sha}/v4/m.piste-actor", "/work/runs") == (
        f"<piste cache>/actors/{sha}/v4/m.piste-actor"
    )
    assert relative_path("/elsewhere/model.zip", "/work/runs") == "/elsewhere/model.zip"
    assert relative_path("/work/runsx/a", "/work/runs") == "/work/runsx/a"
    assert ABSOLUTE.search(relative_paths('{"a": "/elsewhere/model.zip"}', "/work/runs"))
    assert relative_paths('x = "/work/runs/a"\ny = "rel/b"\n', "/work/runs") == 'x = "runs/a"\ny = "rel/b"\n'


def test_artefacts_json_gives_each_rewritten_copy_its_own_sha256() -> None:
    from piste.files import sha256_file

    rewritten = 0
    for listing in (ROOT / "docs" / "results").glob("*/artefacts.json"):
        for f in json.loads(listing.read_text())["files"]:
            if "copy_sha256" in f:
                copy = listing.parent / f["copied"]
                assert sha256_file(copy) == f["copy_sha256"], copy
                assert f["sha256"] != f["copy_sha256"]  # the run folder's file, before its paths were rewritten
                rewritten += 1
    assert rewritten >= 40


def test_a_runs_commit_is_named_as_recorded_and_what_it_leaves_unknown_is_said() -> None:
    from studies.paper.runs import Run

    def commit(data: dict[str, object]) -> str:
        return Run("r", Path("r"), "fig4", data=data).commit

    assert commit({"commit": "a" * 40}) == f"`{'a' * 40}`"
    assert "uncommitted changes" in commit({"commit": "b" * 40 + "-dirty"})
    assert commit({}).startswith("not recorded: its run.json has no `commit`")
    assert commit({"commit": None}) == "not recorded: piste ran from outside a git checkout"


def test_a_run_folder_joins_the_page_with_the_others_taken_from_docs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`piste results --runs RUNS --missing-from-docs`: the one run folder under RUNS is read and collected,
    every other run comes from docs/results/ with its artefact folder left byte for byte."""
    from studies.paper.build import build
    from studies.paper.committed import runs_from_docs

    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    monkeypatch.chdir(tmp_path)
    # two_step_s1's copy in docs/results/ keeps every file a run folder's collection copies, so collecting
    # the folder laid out from it gives the committed page back.
    runs_from_docs(MANIFEST, Path("docs/results"), tmp_path / "runs", only={"two_step_s1"})
    others = sorted(p for p in Path("docs/results").rglob("*") if p.is_file() and "two_step_s1" not in p.parts)
    before = {p: p.read_bytes() for p in others if p.suffix != ".png"}
    build(MANIFEST, Path("runs"), Path("docs"), missing_from_docs=True)
    committed = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert (tmp_path / "docs" / "results.md").read_text(encoding="utf-8") == committed
    assert {p: p.read_bytes() for p in before} == before, "a run taken from docs/results/ was rewritten"
    # The run folder was read, not its docs copy: its Table 3 changed changes the page (negative control).
    table = tmp_path / "runs" / "two_step_s1" / "evaluation" / "step1_vs_step2_sampled.json"
    r = json.loads(table.read_text())
    r["counts"]["win"], r["counts"]["lose"] = r["counts"]["lose"], r["counts"]["win"]
    table.write_text(json.dumps(r))
    build(MANIFEST, Path("runs"), Path("docs"), missing_from_docs=True)
    assert (tmp_path / "docs" / "results.md").read_text(encoding="utf-8") != committed
