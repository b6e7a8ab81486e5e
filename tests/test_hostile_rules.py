"""Rule files built to exhaust a recursive walk (a chain of thousands of `let`s, wide fan-outs, deep
expressions) get a clear answer from every entry point that compiles rules: `piste rules check`,
`piste.PisteEnv(rules=...)`, the scenario check of `piste run` and `piste serve`. Each is run in its own
process, so a crash shows as a signal rather than taking the test runner down."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, run_piste

HEAD = """agents left, right
model foil
event e = contact self.sword_tip -> opponent.target0
priority e
initial state idle { on e -> done }
terminal state done { winner none cause c reward both 0 }
param w = 1
let l0 = x(left.sword_tip)
"""


def chain(n: int, link: str) -> str:
    return HEAD + "".join(f"let l{i} = l{i - 1}{link}\n" for i in range(1, n)) + f"bonus b weight w = l{n - 1}\n"


FILES = {
    # Refused: each link adds a level, so the expanded term nests deeper than the cap.
    "deep_chain": (chain(6_000, " + 0"), False),
    # Accepted: a link that adds no level, however long the chain.
    "flat_chain": (chain(10_000, ""), True),
    # Accepted: one call over five thousand `let`s.
    "wide": (
        HEAD
        + "".join(f"let w{i} = l0 * {i}\n" for i in range(5_000))
        + "bonus s weight w = sum("
        + ", ".join(f"w{i}" for i in range(5_000))
        + ")\n",
        True,
    ),
    # Refused: an operator chain deeper than the parser's cap.
    "long_sum": (HEAD + "bonus s weight w = " + " + ".join(["l0"] * 20_000) + "\n", False),
}


def capped(text: str) -> bool:
    # The depth cap or the node cap, whichever the compiler meets first; both name the place.
    return "deeper than" in text or "nodes" in text


def clean(proc: subprocess.CompletedProcess[str]) -> None:
    out = proc.stdout + proc.stderr
    assert proc.returncode >= 0, f"killed by signal {-proc.returncode}"
    for bad in ("Traceback", "panicked", "stack overflow", "Segmentation"):
        assert bad not in out, out[-2000:]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, bool]]:
    d = tmp_path_factory.mktemp("hostile_rules")
    out = {}
    for name, (text, ok) in FILES.items():
        (d / f"{name}.rules").write_text(text)
        out[name] = (d / f"{name}.rules", ok)
    return out


@pytest.mark.parametrize("name", FILES)
def test_rules_check(files: dict[str, tuple[Path, bool]], name: str) -> None:
    path, ok = files[name]
    proc = run_piste("rules", "check", str(path))
    clean(proc)
    assert proc.returncode == (0 if ok else 1), proc.stdout + proc.stderr[-2000:]
    if not ok:
        assert capped(proc.stderr), proc.stderr[-2000:]


@pytest.mark.parametrize("name", FILES)
def test_foil_env(files: dict[str, tuple[Path, bool]], name: str) -> None:
    path, ok = files[name]
    code = (
        f"import piste\ntry:\n    env = piste.PisteEnv(rules={str(path)!r})\n    env.reset(seed=1)\n"
        "    env.step(env.action_space.sample())\n    print('accepted')\n"
        "except piste.PisteError as e:\n    print('refused', type(e).__name__)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    clean(proc)
    assert proc.stdout.strip().startswith("accepted" if ok else "refused"), proc.stdout + proc.stderr[-2000:]


@pytest.mark.parametrize("name", [n for n, (_, ok) in FILES.items() if not ok])
def test_scenario_check(files: dict[str, tuple[Path, bool]], name: str, tmp_path: Path) -> None:
    path, _ = files[name]
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        f'[scenario]\nname = "s"\n[env]\nrules = {str(path)!r}\n'
        '[[stage]]\nname = "a"\nsteps = 64\nopponent = "stationary"\n'
    )
    proc = run_piste("run", str(scenario), "--out", str(tmp_path / "run"), "--no-progress")
    clean(proc)
    assert proc.returncode in (1, 2) and capped(proc.stderr), proc.stdout + proc.stderr[-2000:]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("name", [n for n, (_, ok) in FILES.items() if not ok])
def test_serve(files: dict[str, tuple[Path, bool]], name: str) -> None:
    path, _ = files[name]
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "piste.cli",
            "serve",
            "--rules",
            str(path),
            "--name",
            "hostile_rules",
            "--attach-timeout",
            "5",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    clean(proc)
    assert proc.returncode in (1, 2) and capped(proc.stderr), proc.stdout + proc.stderr[-2000:]
