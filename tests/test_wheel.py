"""The package installs anywhere: the wheel a bare `maturin build --release` makes is installed, with
its `ray` extra, into a fresh virtual environment outside the checkout, as a user installs it, and
there every interface runs with no path into the repository (the working folder is outside it, no
PYTHONPATH, nothing of the checkout or of the project's .venv on sys.path).

pip resolves the dependencies from what the wheel declares, so a module piste uses but does not
declare is missing there as it would be for a user. The repository's pinned requirements.txt is given
as constraints, so pip picks the versions the project tests with. `pip download` keeps their wheels
in WHEELHOUSE between runs and fetches from PyPI only what is not there yet (the registry's answers
carry no caching headers here, so pip's own cache keeps nothing); pip then installs from that
folder alone.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import sysconfig
import textwrap
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT

SITE = Path(sysconfig.get_paths()["purelib"])  # the project's .venv site-packages
WHEELHOUSE = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "piste" / "test-wheelhouse"
# The first test to need the fresh environment also waits for pip (gigabytes: torch and CUDA's libraries).
pytestmark = pytest.mark.timeout(1800)
#: Gymnasium's check with its defaults; its text is run there with `python -c`, not its path.
CHECK_ENV = ROOT / "bindings" / "tests" / "check_env_defaults.py"


@pytest.fixture(scope="session")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel, built once per session exactly as a user builds it."""
    out = tmp_path_factory.mktemp("wheelhouse")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    proc = subprocess.run(
        ["maturin", "build", "--release", "-o", str(out)],
        cwd=ROOT / "bindings",
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    wheels = list(out.glob("piste-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


class Installed:
    """A fresh virtual environment holding the wheel, and a working folder outside the checkout."""

    def __init__(self, root: Path, wheel: Path) -> None:
        self.root = root
        self.venv = root / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(self.venv)], check=True, timeout=300)
        self.python = self.venv / "bin" / "python"
        site = Path(
            subprocess.run(
                [str(self.python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                capture_output=True,
                text=True,
                check=True,
            ).stdout.strip()
        )
        pip = [str(self.python), "-m", "pip", "--disable-pip-version-check", "-q"]
        wanted = ["-c", str(ROOT / "requirements.txt"), f"{wheel}[ray]"]
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
        subprocess.run([*pip, "download", "-d", str(WHEELHOUSE), *wanted], env=env, check=True, timeout=1800)
        for old in WHEELHOUSE.glob("piste-*.whl"):
            old.unlink()  # the wheel under test is installed from its own path, never a copy kept from a run before
        subprocess.run(
            [*pip, "install", "--no-index", "--find-links", str(WHEELHOUSE), *wanted], env=env, check=True, timeout=1800
        )
        self.site = site
        self.work = root / "work"
        self.work.mkdir()
        self.env = {
            k: v
            for k, v in os.environ.items()
            if k not in ("PYTHONPATH", "VIRTUAL_ENV", "DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL", "PISTE_ENGINE")
        }
        self.env["PATH"] = f"{self.venv / 'bin'}{os.pathsep}/usr/bin:/bin"
        self.env["XDG_CACHE_HOME"] = str(root / "cache")

    def run(self, *argv: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
        return subprocess.run(list(argv), cwd=self.work, env=self.env, capture_output=True, text=True, timeout=timeout)

    def piste(self, *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
        proc = self.run(str(self.venv / "bin" / "piste"), *args, timeout=timeout)
        assert proc.returncode == 0, (
            f"piste {' '.join(args)} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr[-4000:]}"
        )
        return proc

    def python_code(self, code: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
        return self.run(str(self.python), "-c", textwrap.dedent(code), timeout=timeout)


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Installed:
    root = tmp_path_factory.mktemp("installed")
    assert ROOT not in root.parents
    return Installed(root, wheel)


def test_the_wheel_carries_the_extension_the_engine_server_and_the_shipped_files(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    assert any(n.startswith("piste/_native") and n.endswith(".so") for n in names), sorted(names)[:20]
    shipped_sports = [p.stem for p in (ROOT / "rules" / "sports").glob("*.rules")]
    assert "foil" in shipped_sports
    for sport in shipped_sports:
        assert f"piste/data/sports/{sport}.rules" in names
    shipped = {p.relative_to(ROOT / "scenarios").as_posix() for p in (ROOT / "scenarios").rglob("*.toml")}
    assert shipped and {f"piste/data/scenarios/{s}" for s in shipped} <= names
    # The files are the repository's own (the links are packed as their targets' bytes).
    z = zipfile.ZipFile(wheel)
    assert z.read("piste/data/sports/foil.rules") == (ROOT / "rules" / "sports" / "foil.rules").read_bytes()
    entry_points = next(z.read(n).decode() for n in names if n.endswith(".dist-info/entry_points.txt"))
    assert {"piste=piste.cli:main", "piste-engine=piste.serve:engine_main"} <= set(
        entry_points.replace(" ", "").splitlines()
    )
    # libmujoco is the mujoco wheel's, found by a relative rpath: no second copy, no absolute path.
    assert not [n for n in names if "libmujoco" in n]
    # The project's studies stay in the repository.
    assert not [n for n in names if n.startswith(("piste/results/", "studies/"))]


def test_piste_comes_from_the_wheel_and_nothing_of_the_checkout_is_on_sys_path(installed: Installed) -> None:
    proc = installed.python_code("""
        import json, sys, piste, piste._native
        print(json.dumps({"path": sys.path, "piste": piste.__file__, "native": piste._native.__file__,
                          "modules": sorted({m.__file__ for m in list(sys.modules.values())
                                             if getattr(m, "__name__", "").startswith("piste") and getattr(m, "__file__", None)})}))
    """)
    assert proc.returncode == 0, proc.stderr
    seen = json.loads(proc.stdout)
    assert Path(seen["piste"]).is_relative_to(installed.site) and Path(seen["native"]).is_relative_to(installed.site)
    assert all(Path(m).is_relative_to(installed.site) for m in seen["modules"]), seen["modules"]
    # Nothing of the checkout, nor of the project's .venv (wherever it is), is on the path.
    theirs = [
        p
        for p in seen["path"]
        if p and any(Path(p).resolve().is_relative_to(r) for r in (ROOT.resolve(), SITE.resolve()))
    ]
    assert not theirs, theirs


def test_the_extension_finds_libmujoco_beside_it_through_its_relative_rpath(installed: Installed) -> None:
    proc = subprocess.run(
        [str(installed.python), "-c", "import piste._native"],
        cwd=installed.work,
        env={**installed.env, "LD_DEBUG": "libs"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    loaded = [
        line.split("calling init:", 1)[1].strip()
        for line in proc.stderr.splitlines()
        if "calling init:" in line and "libmujoco" in line
    ]
    assert loaded == [str(installed.site / "piste" / ".." / "mujoco" / "libmujoco.so.3.17.0")], loaded


def test_gymnasium_check_env_with_defaults_passes_headless(installed: Installed) -> None:
    proc = installed.python_code(CHECK_ENV.read_text())
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.splitlines()
    assert lines[0] == "ok" and sum("DISPLAY" in w for w in lines[1:]) == 1, proc.stdout


def test_results_says_in_one_line_that_the_wheel_does_not_carry_the_study(installed: Installed) -> None:
    proc = installed.run(str(installed.venv / "bin" / "piste"), "results")
    assert proc.returncode == 1 and proc.stderr.count("\n") == 1, proc.stdout + proc.stderr
    assert "not available from the wheel" in proc.stderr and "run it from a checkout" in proc.stderr


def test_rules_check_of_a_shipped_sport_by_name(installed: Installed) -> None:
    out = installed.piste("rules", "check", "foil").stdout
    assert out.startswith(f"{installed.site / 'piste' / 'data' / 'sports' / 'foil.rules'}: ok"), out


def test_simulate_plays_seeded_matches(installed: Installed) -> None:
    r = json.loads(
        installed.piste("simulate", "--episodes", "2", "--left", "lunge", "--right", "stationary", "--json").stdout
    )
    assert r["episodes"] == 2, r


def test_serve_and_connect(installed: Installed) -> None:
    name = f"wheel-{os.getpid()}"
    engine = subprocess.Popen(
        [
            str(installed.venv / "bin" / "piste"),
            "serve",
            "--name",
            name,
            "--n-envs",
            "2",
            "--right",
            "lunge",
            "--attach-timeout",
            "60",
        ],
        cwd=installed.work,
        env=installed.env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        learner = installed.python_code(f"""
            import numpy as np, piste
            env = piste.connect({name!r}, side="left", timeout=60)
            obs = env.reset()
            for _ in range(5):
                obs, rewards, dones, infos = env.step(np.zeros((2, 10), np.float32))
            print(obs.shape, len(env.state_hashes()))
            env.close()
        """)
        assert learner.returncode == 0, learner.stderr[-3000:]
        assert learner.stdout.split() == ["(2,", "60)", "2"], learner.stdout
    finally:
        engine.send_signal(signal.SIGTERM)
        _, err = engine.communicate(timeout=30)
    assert engine.returncode == 0, err
    assert "stopped by a signal" in err, err


@pytest.fixture(scope="module")
def quickstart(installed: Installed) -> subprocess.CompletedProcess[str]:
    """`piste run quickstart`, shortened, once for the tests that read its folder `run`."""
    return installed.piste(
        "run", "quickstart", "--out", "run", "--steps-scale", "0.0005", "--no-floor", "--no-progress", timeout=600
    )


def test_run_of_a_shipped_scenario_by_name(installed: Installed, quickstart: subprocess.CompletedProcess[str]) -> None:
    proc = quickstart
    run = installed.work / "run"
    assert (run / "report.html").is_file() and (run / "checkpoints" / "manifest.json").is_file(), proc.stderr
    # SB3's TensorBoard logger, which a run always uses, came with the wheel's dependencies.
    assert list((run / "tb").rglob("events.out.tfevents.*")), sorted(p.name for p in run.rglob("*"))
    assert "final_vs_stationary" in proc.stdout
    assert shutil.which("piste", path=installed.env["PATH"]) == str(installed.venv / "bin" / "piste")
    # Its last lines say what to open next, by paths that are there.
    assert f"  report: {Path('run') / 'report.html'} " in proc.stdout, proc.stdout[-2000:]


def test_eval_tournament_and_report_of_the_run(
    installed: Installed, quickstart: subprocess.CompletedProcess[str]
) -> None:
    final = sorted((installed.work / "run" / "checkpoints").glob("01_self_play_*.zip"))[-1]
    ev = installed.piste("eval", str(final), "lunge", "--episodes", "2")
    assert "score of A" in ev.stdout, ev.stdout
    t = installed.piste("tournament", str(final), "--anchors", "stationary", "--episodes", "2", "--out", "tour")
    assert (installed.work / "tour" / "tournament.png").is_file(), t.stdout
    for folder in ("run", "tour"):
        installed.piste("report", folder)
        assert (installed.work / folder / "report.html").is_file()


def test_embedded_ray_runs_the_shipped_quickstart(installed: Installed) -> None:
    # On a 2-core machine too: the embedded instance declares what the cell asks for, with a note.
    proc = installed.piste(
        "run",
        "quickstart",
        "--ray",
        "--out",
        "run-ray",
        "--steps-scale",
        "0.0005",
        "--no-floor",
        "--no-progress",
        timeout=600,
    )
    assert "grid: 1 done, 0 failed" in proc.stderr, proc.stderr[-3000:]
    assert (installed.work / "run-ray" / "report.html").is_file()
