"""report.html: the page `piste.report.write_report` makes of a run folder (and of a tournament
folder), opened in a real headless chromium (tests/browser.py): no console errors, no failed loads,
every image and video loads, and the screenshot shows something. Negative controls prove the
harness can fail; then determinism and bad input."""

from __future__ import annotations

import os
import re
import shutil
import time
from pathlib import Path

import pytest

from browser import MISSING, BrowserError, PageReport, find_chromium, is_blank, open_page
from conftest import run_piste

TINY = """
[scenario]
name = "tiny_report"
description = "A tiny run for the report test: <b>not bold</b> & escaped"
seed = 5

[env]
n_envs = 2
params = { time_limit = 100, extra_steps = 10 }

[learner]
policy_net = [16]
value_net = [16]
hyperparameters = { n_steps = 64, batch_size = 64, n_epochs = 1 }

[metrics]
every = 128
window = 20

[[stage]]
name = "vs_stationary"
steps = 256
opponent = "stationary"
eval_every = 128
eval_episodes = 2
eval_against = ["stationary"]

[[evaluation]]
a = "learner"
b = "stationary"
episodes = 4

[[evaluation]]
a = "learner"
b = "random"
episodes = 4
"""


@pytest.fixture(scope="module")
def browser() -> None:
    """Fails (does not skip) without chromium, unless PISTE_NO_BROWSER=1 asks to skip."""
    if find_chromium() is None:
        if os.environ.get("PISTE_NO_BROWSER") == "1":
            pytest.skip(MISSING)
        pytest.fail(MISSING)


def _gif_clip(run: Path) -> None:
    """A GIF beside the runner's MP4 clips, rendered with `piste replay render` from a final
    evaluation's replay, so the page's <img> path for animations is covered by a real clip too."""
    replay = run / "replays" / "final" / "evaluation_0" / "a_left" / "match_000000.replay"
    run_piste(
        "replay",
        "render",
        str(replay),
        "--out",
        str(run / "clips" / "final_evaluation_0.gif"),
        "--size",
        "160x120",
        "--max-steps",
        "20",
        check=True,
    )


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("report")
    (d / "tiny.toml").write_text(TINY)
    out = d / "run"
    proc = run_piste("run", str(d / "tiny.toml"), "--out", str(out), "--no-progress", check=True)
    # `piste run` renders each stage's first replay and writes the report itself.
    assert (out / "clips" / "00_vs_stationary.mp4").is_file(), sorted(p.name for p in (out / "clips").iterdir())
    assert f"report: {out / 'report.html'}" in proc.stdout
    _gif_clip(out)
    return out


def _assert_clean(r: PageReport) -> None:
    assert r.loaded, r.url
    assert not r.problems(), "\n".join(r.problems())
    # No network at all: the page's own files, and the data: URLs of the video controls' icons.
    assert all(u.startswith(("file://", "data:")) for u in r.requests), r.requests
    assert not is_blank(r.screenshot), "the screenshot is blank"


def test_the_report_of_a_real_run_opens_cleanly_in_a_browser(run_dir: Path, browser: None) -> None:
    from piste.report import write_report

    # `piste run` wrote report.html; the GIF was added after it, so write it again.
    path = write_report(run_dir)
    assert path == run_dir / "report.html"
    page = path.read_text()
    r = open_page(path)
    _assert_clean(r)
    srcs = sorted(Path(i["src"]).name for i in r.images)
    assert {"metrics.png", "00_vs_stationary.png", "final_evaluation_0.gif"} <= set(srcs), srcs
    assert "00_vs_stationary.mp4" in [Path(v["src"]).name for v in r.videos], r.videos
    assert all(v["videoWidth"] > 0 and v["readyState"] >= 2 for v in r.videos), r.videos
    assert r.title == "piste run: tiny_report"

    # What the page says, escaped, with its links relative and nothing fetched from outside.
    assert "&lt;b&gt;not bold&lt;/b&gt; &amp; escaped" in page and "<b>not bold</b>" not in page
    assert not re.search(r'(src|href)="(https?:|//|/)', page), "a link that is not relative"
    for text in (
        "evaluation_0: learner against stationary",
        "evaluation_1: learner against random",
        "foul counts as loss",
        "foul by both",
        "Evaluations during training",
        "00_vs_stationary_000000000128.zip",
        "piste.evaluation.tournament.elo",
        "Stage 0, vs_stationary",
        'href="replays/00_vs_stationary/"',
        'href="replays/final/evaluation_0/"',
        'href="replays/final/evaluation_1/index.json"',
        "Final evaluation evaluation_0",
        "[[evaluation]]",
        'width="',
        "Rates at the end of each stage",
    ):
        assert text in page, text
    assert '<video src="clips/00_vs_stationary.mp4" controls muted loop playsinline preload="auto"' in page
    # The ratings table names the learner and both opponents.
    ratings = page[page.index('id="ratings"') : page.index('id="clips"')]
    assert all(f'<td class="l">{p}</td>' in ratings for p in ("learner", "stationary", "random")), ratings


def test_the_report_of_a_tournament_folder(tmp_path: Path, browser: None) -> None:
    from piste.report import write_report

    out = tmp_path / "tour"
    proc = run_piste(
        "tournament", "stationary", "lunge", "--anchors", "random", "--episodes", "2", "--out", str(out), check=True
    )
    assert f"report: {out / 'report.html'}" in proc.stdout
    written = (out / "report.html").read_bytes()
    path = write_report(out)
    assert path.read_bytes() == written, "piste tournament wrote the same page"
    page = path.read_text()
    for text in (
        "piste tournament",
        "Cross table",
        "ratings.csv",
        'src="tournament.png"',
        "lunge",
        "episodes per pairing",
    ):
        assert text in page, text
    assert "Final evaluations" not in page  # a tournament folder has none of a run's sections
    r = open_page(path)
    _assert_clean(r)
    assert [Path(i["src"]).name for i in r.images] == ["tournament.png"]


# ---- the harness can fail ---------------------------------------------------------------------------


def test_the_harness_reports_a_broken_image(tmp_path: Path, browser: None) -> None:
    (tmp_path / "p.html").write_text('<!DOCTYPE html><title>t</title><p>text</p><img src="missing.png" alt="x">')
    r = open_page(tmp_path / "p.html")
    assert [Path(s).name for s in r.failed_images] == ["missing.png"]
    assert any("missing.png" in f for f in r.failed_loads), r.failed_loads
    assert r.problems()


def test_the_harness_reports_a_console_error(tmp_path: Path, browser: None) -> None:
    (tmp_path / "p.html").write_text('<!DOCTYPE html><title>t</title><p>text</p><script>console.error("x")</script>')
    r = open_page(tmp_path / "p.html")
    assert r.console_errors == ["console.error: x"], r.console_errors
    assert r.problems()


def test_the_harness_reports_a_video_that_cannot_play(tmp_path: Path, browser: None) -> None:
    (tmp_path / "garbage.mp4").write_bytes(bytes(range(256)) * 40)
    (tmp_path / "p.html").write_text(
        '<!DOCTYPE html><title>t</title><video src="garbage.mp4" preload="auto" muted></video>'
    )
    r = open_page(tmp_path / "p.html")
    assert [Path(v.split(" ")[0]).name for v in r.failed_videos] == ["garbage.mp4"], r.videos
    assert r.problems()


def test_the_harness_judges_a_blank_page_blank(tmp_path: Path, browser: None) -> None:
    (tmp_path / "p.html").write_text('<!DOCTYPE html><title>t</title><body style="background:#fff"></body>')
    r = open_page(tmp_path / "p.html")
    assert not r.problems(), r.problems()
    assert r.screenshot.startswith(b"\x89PNG") and is_blank(r.screenshot)


def test_the_harness_gives_up_at_its_deadline(tmp_path: Path, browser: None) -> None:
    (tmp_path / "p.html").write_text("<!DOCTYPE html><title>t</title><p>text</p>")
    start = time.monotonic()
    with pytest.raises(BrowserError, match="timed out"):
        open_page(tmp_path / "p.html", timeout=0.2)  # less than chromium takes to start
    assert time.monotonic() - start < 15  # the kill and the reaping included


# ---- determinism and bad input ----------------------------------------------------------------------


def test_the_same_folder_gives_the_same_bytes(run_dir: Path) -> None:
    from piste.report import write_report

    first = write_report(run_dir).read_bytes()
    second = write_report(run_dir).read_bytes()
    assert first == second


def test_a_missing_or_wrong_run_dir_is_a_config_error(tmp_path: Path) -> None:
    from piste.errors import ConfigError
    from piste.report import write_report

    with pytest.raises(ConfigError, match=re.escape(str(tmp_path / "nowhere"))):
        write_report(tmp_path / "nowhere")
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigError, match="not a folder"):
        write_report(tmp_path / "file")


def test_damaged_files_are_named_in_the_page(run_dir: Path, tmp_path: Path) -> None:
    from piste.report import write_report

    bad = tmp_path / "bad"
    shutil.copytree(run_dir, bad, ignore=shutil.ignore_patterns("checkpoints", "tb", "opponents", "clips"))
    (bad / "evaluation" / "evaluation_0.json").write_text('{"a": "learner", "counts": ')
    (bad / "evaluation" / "evaluation_1.json").write_text('{"a": "learner", "b": "random"}')
    (bad / "evaluations.csv").write_text("step,stage\n1,2,3\n")
    (bad / "plots" / "metrics.png").write_bytes(b"not a png")
    (bad / "replays" / "final" / "evaluation_1" / "index.json").write_bytes(b"\xff\xfe")
    page = write_report(bad).read_text()
    assert "evaluation/evaluation_0.json: not valid JSON" in page
    assert "evaluation/evaluation_1.json: no key" in page
    assert "evaluations.csv: no column" in page
    assert "plots/metrics.png: not a PNG or GIF image" in page
    assert "replays/final/evaluation_1/index.json: not UTF-8 text" in page
    assert 'href="plots/00_vs_stationary.png"' in page  # the rest is still there
    assert "No clips were rendered for this run (there is no clips/ folder)." in page


def test_a_folder_that_cannot_take_the_report_raises_a_piste_error(tmp_path: Path) -> None:
    from piste.errors import PisteIOError
    from piste.report import write_report

    (tmp_path / "report.html").mkdir()  # the rename onto it fails, as a read-only folder would make it fail
    with pytest.raises(PisteIOError, match="report.html"):
        write_report(tmp_path)


def test_piste_report_renders_missing_clips_and_rewrites_the_page(run_dir: Path, tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy)
    shutil.rmtree(copy / "clips")
    (copy / "report.html").unlink()
    proc = run_piste("report", str(copy))
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {copy / 'clips' / '00_vs_stationary.mp4'}" in proc.stdout
    assert (copy / "clips" / "00_vs_stationary.mp4").is_file() and (copy / "report.html").is_file()
    again = run_piste("report", str(copy), "--clips", "2")
    assert again.returncode == 0, again.stderr
    assert f"kept {copy / 'clips' / '00_vs_stationary.mp4'}" in again.stdout
    assert (copy / "clips" / "00_vs_stationary-2.mp4").is_file(), "a second clip when asked for"
    assert "00_vs_stationary-2.mp4" in (copy / "report.html").read_text()
    missing = run_piste("report", str(tmp_path / "nothing"))
    assert missing.returncode == 2 and "nothing" in missing.stderr and "Traceback" not in missing.stderr


def test_a_damaged_replay_index_costs_only_its_own_clips(run_dir: Path, tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy)
    shutil.rmtree(copy / "clips")
    (copy / "replays" / "00_vs_stationary" / "index.json").write_text("{ not json")
    proc = run_piste("report", str(copy))
    assert proc.returncode == 0, proc.stderr
    assert "warning: could not render the clips of" in proc.stderr and "not a replay index" in proc.stderr
    assert (copy / "report.html").is_file()
