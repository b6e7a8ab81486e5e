"""Every Python example in docs/python.md runs as written (each in a fresh interpreter), and every
shell command of the README and of each docs page runs as written too (`test_doc_commands_run`).

A shell block (```sh or ```bash) that cannot run here opts out with a visible line just above it,
`*Not run by the docs test: REASON.*`; one command of a block opts out with a comment
`# not run by the docs test: REASON`. Commands run in a scratch folder that sees the repository's
`rules/`, `scenarios/`, `sim/` and `studies/`, in the order the docs give them, so a later command
reads what an earlier one wrote (`replays/match_000000.replay`). A training command is shortened to
a few hundred steps (`--steps-scale`, as tests/test_scenarios.py runs every shipped scenario), and
`runs/<run>` and `<file>.zip` stand for that run's folder and its last checkpoint."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT

DOC = ROOT / "docs" / "python.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)


def test_the_doc_has_an_example_for_each_interface() -> None:
    text = "\n".join(BLOCKS)
    for needle in (
        "piste.PisteEnv(",
        'gym.make("piste/Match-v0"',
        "piste.parallel_env(",
        "piste.make_vec_env(",
        "PPO(",
        "opponent=charge",
        "piste.Arena(",
        "record_next_episode",
        'replay", "verify',
    ):
        assert needle in text, needle


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_example_runs(index: int) -> None:
    proc = subprocess.run([sys.executable, "-c", BLOCKS[index]], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, f"example {index}:\n{BLOCKS[index]}\n{proc.stdout}\n{proc.stderr[-3000:]}"
    if 'replay", "verify' in BLOCKS[index]:
        assert "identical" in proc.stdout, proc.stdout


# ---- the shell commands of the README and docs/ --------------------------------------------------

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"^```(?:sh|bash)\n(.*?)^```", re.S | re.M)
BLOCK_OPT_OUT = re.compile(r"^\*Not run by the docs test: (.+?)\*\s*$")
LINE_OPT_OUT = "# not run by the docs test:"
#: What a shortened run trains, at most (tests/test_scenarios.py's tiny scale).
TINY_STEPS = 600
#: The frames a video command renders here.
VIDEO_STEPS = 20


def shell_blocks() -> list[tuple[str, int, str, str | None]]:
    """(page, line, block, why it opts out or None) for every shell block of the pages."""
    found = []
    for page in PAGES:
        text = page.read_text()
        for m in BLOCK.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            above = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
            why = BLOCK_OPT_OUT.match(above)
            found.append((page.relative_to(ROOT).as_posix(), line, m.group(1), why.group(1) if why else None))
    return found


def commands(block: str) -> list[tuple[str, str | None]]:
    """The block's commands, each with why it opts out (None: it runs)."""
    out = []
    for raw in block.splitlines():
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        why = raw.split(LINE_OPT_OUT, 1)[1].strip() if LINE_OPT_OUT in raw else None
        out.append((raw, why))
    return out


def _tiny_scale(scenario: str, cwd: Path) -> float:
    from piste.shipped import scenario_path
    from piste.training.scenario import load

    p = cwd / scenario if (cwd / scenario).is_file() else scenario_path(scenario)
    total = sum(s["steps"] for s in load(p).stages)
    return min(1.0, TINY_STEPS / total)


def as_run(line: str, cwd: Path, run: dict[str, str]) -> list[str]:
    """A doc's command as this test runs it: `piste` (or `.venv/bin/piste`) is this interpreter's
    piste, a training run is shortened and its folder remembered, placeholders are that run's."""
    words = shlex.split(line, comments=True)
    if words and words[0] in ("piste", ".venv/bin/piste"):
        words = [sys.executable, "-m", "piste.cli", *words[1:]]
    text = " ".join(words)
    if "<run>" in text or "<file>" in text:
        assert run, f"{line!r} names runs/<run> before any doc command trained a run"
        words = [w.replace("runs/<run>/checkpoints/<file>.zip", run["checkpoint"]) for w in words]
        words = [w.replace("runs/<run>", run["folder"]) for w in words]
    if words[3:4] == ["run"]:
        scenario = words[4]
        _drop(words, "--steps-scale")
        if "--out" not in words:
            words += ["--out", "runs/doc_run"]
        # --no-floor: the few hundred steps alone, not the floor a user's scaled run keeps.
        words += ["--steps-scale", f"{_tiny_scale(scenario, cwd):.6g}", "--no-floor", "--no-progress"]
        run["folder"] = str(cwd / words[words.index("--out") + 1])
        run["checkpoint"] = ""  # known once the run has written it
    if words[3:5] == ["replay", "render"]:
        # A video of a few steps renders as the whole match does, in a second instead of minutes.
        _drop(words, "--max-steps")
        words += ["--max-steps", str(VIDEO_STEPS)]
    return words


def _drop(words: list[str], option: str) -> None:
    """Removes `option` and its value from `words`, where it is."""
    if option in words:
        k = words.index(option)
        del words[k : k + 2]


def scratch(root: Path, page: str) -> Path:
    """The folder a page's commands run in: its own, as a reader who follows that page alone."""
    d = root / page.replace("/", "_")
    if not d.exists():
        d.mkdir()
        for name in ("rules", "scenarios", "sim", "studies"):
            (d / name).symlink_to(ROOT / name)
    return d


BLOCKS_SH = shell_blocks()


def test_every_opt_out_says_why() -> None:
    for page, line, block, why in BLOCKS_SH:
        assert why is None or why.strip(" ."), f"{page}:{line}: an opt-out without a reason"
        for raw, line_why in commands(block):
            assert line_why is None or line_why.strip(" ."), f"{page}:{line}: {raw!r} opts out without a reason"
    ran = [c for _, _, b, why in BLOCKS_SH if why is None for c, w in commands(b) if w is None]
    assert len(ran) >= 10, f"the docs test runs only {len(ran)} commands"


def test_doc_commands_run(tmp_path: Path) -> None:
    """Every shell command of the README and docs/ that does not opt out, in page order, exits 0."""
    run: dict[str, str] = {}
    failures = []
    for page, line, block, why in BLOCKS_SH:
        if why is not None:
            continue
        for raw, line_why in commands(block):
            if line_why is not None:
                continue
            cwd = scratch(tmp_path, page)
            argv = as_run(raw, cwd, run)
            start = time.monotonic()
            proc = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=300)
            print(f"{time.monotonic() - start:6.1f} s  {page}:{line}: {raw.strip()}")
            if proc.returncode != 0:
                failures.append(f"{page}:{line}: {raw}\n  exit {proc.returncode}: {proc.stderr.strip()[-1500:]}")
            if run.get("checkpoint") == "":
                last = sorted((Path(run["folder"]) / "checkpoints").glob("*.zip"))
                run["checkpoint"] = str(last[-1]) if last else "missing.zip"
    assert not failures, "\n".join(failures)
