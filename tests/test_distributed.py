"""piste on a Ray cluster: a real two-node cluster on this machine (each node declaring 2 CPUs, every
address on 127.0.0.1), shared by the tests of this module. Grids through `--ray ADDRESS` give the
folders `--cell K` gives locally; a worker killed mid-cell is retried and resumes to the same bits;
a failing cell fails alone; a tournament through Ray equals the local one; the embedded instance
leaves no Ray process behind."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, run_piste

pytest.importorskip("ray")

GRID = """
[scenario]
name = "tiny_grid"
seed = 5

[grid]
{grid}

[env]
n_envs = 2
params = {{ time_limit = 100, extra_steps = 10 }}

[learner]
policy_net = [16]
value_net = [16]
hyperparameters = {{ n_steps = 64, batch_size = 64, n_epochs = 2 }}

[metrics]
every = 128
window = 20

[report]
clips_per_stage = 0
replays_per_stage = 1

[[stage]]
name = "warmup"
steps = 512
opponent = "stationary"
checkpoint_every = 128

[[stage]]
name = "selfplay"
steps = 256
opponent = {{ kind = "self", refresh_every = 128 }}

[[evaluation]]
a = "learner"
b = "stationary"
episodes = 2
"""
CELLS = 4
# Ray's outward defaults off, and every address on loopback (Ray's own switch for that).
RAY_ENV = {"RAY_USAGE_STATS_ENABLED": "0", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
RAY_MARKERS = (
    "raylet",
    "gcs_server",
    "default_worker.py",
    "ray::",
    "log_monitor.py",
    "runtime_env_agent",
    "dashboard_agent",
    "ray/autoscaler",
    "monitor.py --logs-dir",
)


@pytest.fixture(scope="module")
def cluster():
    saved = {k: os.environ.get(k) for k in RAY_ENV}
    os.environ.update(RAY_ENV)
    from ray.cluster_utils import Cluster

    node = {"num_cpus": 2, "node_ip_address": "127.0.0.1", "object_store_memory": 80 * 1024 * 1024}
    c = Cluster(initialize_head=True, head_node_args={**node, "include_dashboard": False})
    c.add_node(**node)
    c.wait_for_nodes()
    try:
        yield c.address
    finally:
        c.shutdown()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.fixture(scope="module")
def grid(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("grid") / "grid.toml"
    p.write_text(GRID.format(grid='"scenario.seed" = [1, 2, 3, 4]'))
    return p


@pytest.fixture(scope="module")
def local(grid: Path) -> Path:
    """Every cell run on its own, on this machine, as `piste run --cell K` (the reference)."""
    out = grid.parent / "local"
    for k in range(CELLS):
        run_piste("run", str(grid), "--cell", str(k), "--out", str(out), "--no-progress", check=True)
    return out


def digests(run: Path) -> dict[str, str]:
    """sha256 of every checkpoint and state file, metrics.csv and every replay (index.json included)."""
    files = [run / "metrics.csv", *sorted((run / "checkpoints").iterdir()), *sorted((run / "replays").rglob("*"))]
    return {f.relative_to(run).as_posix(): hashlib.sha256(f.read_bytes()).hexdigest() for f in files if f.is_file()}


def _cell(out: Path, k: int) -> Path:
    return out / f"cell_{k:03d}"


def test_a_grid_through_ray_gives_the_folders_of_cell_by_cell_runs(cluster: str, grid: Path, local: Path) -> None:
    out = grid.parent / "ray"
    res = run_piste("run", str(grid), "--ray", cluster, "--out", str(out), "--no-progress")
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"grid: {CELLS} done, 0 failed, 0 retried, of {CELLS} cells" in res.stderr
    want = [digests(_cell(local, k)) for k in range(CELLS)]
    for k in range(CELLS):
        got = digests(_cell(out, k))
        assert len([n for n in got if n.endswith(".zip")]) == 6 and any(n.endswith(".replay") for n in got)
        assert got == want[k], f"cell {k}"
    # Not vacuous: the cells differ from each other (their seeds do), so equal digests mean equal runs.
    assert len({json.dumps(w, sort_keys=True) for w in want}) == CELLS
    # The grid's page links every cell's report and holds their final tables side by side.
    page = (out / "report.html").read_text()
    for k in range(CELLS):
        assert f'href="cell_{k:03d}/report.html"' in page
    assert "Final evaluation evaluation_0" in page and page.count("<th>cell 3</th>") == 2


def test_a_worker_killed_mid_cell_is_retried_and_resumes_to_the_same_bits(
    cluster: str, grid: Path, local: Path
) -> None:
    out = grid.parent / "killed"
    cell = _cell(out, 1)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "piste.cli",
            "run",
            str(grid),
            "--ray",
            cluster,
            "--cell",
            "1",
            "--out",
            str(out),
            "--no-progress",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    manifest = cell / "checkpoints" / "manifest.json"
    victim, at_kill = None, 0
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                at_kill = len(json.loads(manifest.read_text())["checkpoints"])
                holder = json.loads((cell / ".lock").read_text())
            except (OSError, ValueError, KeyError):
                time.sleep(0.02)
                continue
            if at_kill >= 1:
                # The lock names the process writing the cell: the Ray worker, not the driver.
                victim = holder["pid"]
                assert victim != proc.pid
                os.kill(victim, signal.SIGKILL)
                break
            time.sleep(0.02)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert victim is not None, "the cell ended before its worker could be killed"
    total = len(json.loads((_cell(local, 1) / "checkpoints" / "manifest.json").read_text())["checkpoints"])
    assert at_kill < total, "the worker was killed after its cell had finished"
    assert proc.returncode == 0, stdout + stderr
    assert "grid: 1 done, 0 failed, 1 retried, of 1 cell" in stderr
    assert "cell 1: done" in stderr and "retried (resumed from step" in stderr
    assert digests(cell) == digests(_cell(local, 1))


def test_a_failing_cell_fails_alone_with_its_error(cluster: str, grid: Path) -> None:
    bad = grid.parent / "bad.toml"
    # SB3 refuses this clip range when it builds the learner: only cell 1 has it.
    bad.write_text(GRID.format(grid='"learner.hyperparameters.clip_range" = [0.2, "wide"]'))
    out = grid.parent / "bad"
    res = run_piste("run", str(bad), "--ray", cluster, "--out", str(out), "--no-progress")
    assert res.returncode == 1, res.stdout + res.stderr
    assert "grid: 1 done, 1 failed, 0 retried, of 2 cells" in res.stderr
    line = next(x for x in res.stderr.splitlines() if x.strip().startswith("cell 1:"))
    assert "failed" in line and "wide" in line
    assert "Traceback" not in res.stderr
    assert (_cell(out, 0) / "report.html").is_file()
    assert not (_cell(out, 1) / "report.html").exists()
    assert "cell 1" in (out / "report.html").read_text()


def test_a_tournament_through_ray_equals_the_local_one(cluster: str, tmp_path: Path) -> None:
    args = ("tournament", "stationary", "random", "lunge", "--anchors", "", "--episodes", "6", "--seed", "3")
    run_piste(*args, "--out", str(tmp_path / "local"), check=True)
    run_piste(*args, "--out", str(tmp_path / "ray"), "--ray", cluster, check=True)
    for f in ("cross_table.csv", "ratings.csv", "tournament.json"):
        assert (tmp_path / "local" / f).read_bytes() == (tmp_path / "ray" / f).read_bytes(), f
    doc = json.loads((tmp_path / "ray" / "tournament.json").read_text())
    hashes = [h["state_hash"] for p in doc["pairings"] for h in p["halves"]]
    assert len(hashes) == 6 and all(hashes)
    # Not vacuous: another seed plays other matches, and the state hashes say so.
    run_piste(
        "tournament",
        "stationary",
        "random",
        "lunge",
        "--anchors",
        "",
        "--episodes",
        "6",
        "--seed",
        "4",
        "--out",
        str(tmp_path / "other"),
        check=True,
    )
    other = json.loads((tmp_path / "other" / "tournament.json").read_text())
    assert [h["state_hash"] for p in other["pairings"] for h in p["halves"]] != hashes


def test_an_eval_through_ray_equals_the_local_one(cluster: str) -> None:
    args = ("eval", "lunge", "random", "--episodes", "7", "--seed", "11", "--json")
    local = json.loads(run_piste(*args, check=True).stdout)
    ray = json.loads(run_piste(*args, "--ray", cluster, check=True).stdout)
    assert ray == local and [h["state_hash"] for h in ray["halves"]] == [h["state_hash"] for h in local["halves"]]


def test_a_cell_larger_than_any_node_is_refused_at_submission(cluster: str, grid: Path) -> None:
    big = grid.parent / "big.toml"
    big.write_text(GRID.format(grid='"env.threads" = [1, 3]').replace("n_envs = 2", "n_envs = 4"))
    res = run_piste("run", str(big), "--ray", cluster, "--out", str(grid.parent / "big"), "--no-progress")
    assert res.returncode == 1
    assert "cell 1 needs 4 CPUs, more than any node of the cluster has (the largest declares 2" in res.stderr
    assert not (grid.parent / "big").exists()


def _ray_processes() -> dict[int, str]:
    out = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if any(m in cmd for m in RAY_MARKERS):
                out[int(d.name)] = cmd
    return out


def test_the_embedded_instance_starts_and_stops_with_the_run(cluster: str, grid: Path) -> None:
    one = grid.parent / "one.toml"
    one.write_text(GRID.format(grid='"scenario.seed" = [1]').replace("steps = 512", "steps = 128"))
    before = set(_ray_processes())
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "piste.cli",
            "run",
            str(one),
            "--ray",
            "--out",
            str(grid.parent / "embedded"),
            "--no-progress",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    seen: set[int] = set()
    while proc.poll() is None:
        seen |= set(_ray_processes()) - before
        time.sleep(0.2)
    stdout, stderr = proc.communicate()
    assert proc.returncode == 0, stdout + stderr
    assert seen, "no Ray process was seen during the run: the scan would not see one left behind either"
    deadline = time.monotonic() + 30
    left = {p: c for p, c in _ray_processes().items() if p not in before}
    while left and time.monotonic() < deadline:
        time.sleep(0.5)
        left = {p: c for p, c in _ray_processes().items() if p not in before}
    assert not left, f"Ray processes left behind: {left}"


def test_the_embedded_instance_runs_a_cell_that_needs_more_cpus_than_the_machine_has_cores(grid: Path) -> None:
    # As the quickstart on a 2-core machine: env.threads as many as the cores, and the learner beside them.
    cores = os.cpu_count() or 1
    wide = grid.parent / "wide.toml"
    wide.write_text(
        GRID.format(grid='"scenario.seed" = [1]')
        .replace("n_envs = 2", f"n_envs = {cores}\nthreads = {cores}")
        .replace("steps = 512", "steps = 128")
    )
    res = run_piste("run", str(wide), "--ray", "--out", str(grid.parent / "wide"), "--no-progress")
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"note: the embedded Ray instance declares {cores + 1} CPUs on this {cores}-core machine" in res.stderr, (
        res.stderr
    )
    assert "cell 0: done" in res.stderr, res.stderr


def test_the_embedded_instance_keeps_token_authentication_without_rays_notice(grid: Path, tmp_path: Path) -> None:
    """Ray 2.60 turns token authentication on for a new local instance and says so in a WARNING on
    stderr ("Token authentication is enabled for this Ray cluster. Set RAY_AUTH_MODE=disabled to opt
    out"), at every `--ray` run. The embedded instance chooses that mode itself: authentication stays
    on (the token Ray makes in ~/.ray/auth_token on first use), and nothing is printed about it."""
    one = grid.parent / "auth.toml"
    one.write_text(GRID.format(grid='"scenario.seed" = [1]').replace("steps = 512", "steps = 64"))
    home = tmp_path / "home"  # a user who never ran Ray: no token yet
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "RAY_AUTH_MODE"}
    proc = subprocess.run(
        [sys.executable, "-m", "piste.cli", "run", str(one), "--ray", "--out", str(tmp_path / "r"), "--no-progress"],
        cwd=ROOT,
        env={**env, "HOME": str(home)},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "cell 0: done" in proc.stderr, proc.stderr
    assert "Token authentication" not in proc.stderr and "RAY_AUTH_MODE" not in proc.stderr, proc.stderr
    assert (home / ".ray" / "auth_token").is_file()  # authentication on, with Ray's own token
