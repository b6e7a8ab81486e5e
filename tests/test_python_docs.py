"""Every Python example in docs/python.md runs as written (each in a fresh interpreter)."""

from __future__ import annotations

import re
import subprocess
import sys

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
