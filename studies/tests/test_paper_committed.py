"""The committed docs/results.md is what `piste results --from-docs` makes of the committed run data
(docs/results/): every verdict recomputes from the files beside it, and a page edited by hand, or data
changed without regenerating the page, fails here."""

from __future__ import annotations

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
