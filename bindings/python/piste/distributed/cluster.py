"""Joining or starting the Ray instance piste's work runs on, and what its nodes can hold.

Without an address, an embedded instance is started for the call and stopped after it, with
`ray.init(address="local")` so it never joins a cluster left over on the machine. It declares the
machine's cores as its CPUs, or the CPUs of the call's largest task where that is more: a cell that
runs on this machine without Ray (its engine threads and its learner sharing fewer cores) runs with
the embedded instance too, one such task at a time, and a line on stderr says so. `auto` joins the
cluster `ray start` started on this machine, and HOST:PORT the head node at that address. Usage
statistics are off unless the user set `RAY_USAGE_STATS_ENABLED` themselves.

An embedded instance keeps Ray's default of token authentication (the token Ray writes to
~/.ray/auth_token on first use), but chooses it by `RAY_AUTH_MODE=token` before Ray is imported:
left to its default, Ray prints a warning at every run that it turned authentication on and how to
turn it off. A `RAY_AUTH_MODE` the user set is kept, and joining a cluster leaves the mode to Ray
(the cluster's nodes decide it). Ray's errors, an authentication failure among them, are not hidden.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from typing import Any

from piste.errors import ConfigError, PisteError
from piste.words import plural

# Before Ray is imported anywhere: Ray reads it when it starts or joins a cluster.
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")


class DistributedError(PisteError):
    """Ray is missing, a cluster cannot be reached, or work cannot be placed on it."""


def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise DistributedError(
            "--ray needs Ray: install piste with the `ray` extra (pip install 'piste[ray]'), "
            "or the pinned requirements.txt"
        ) from None
    return ray


def _loopback(address: str | None) -> bool:
    """An embedded instance, or a cluster on this machine's loopback (as the tests start one)."""
    if address is None:
        return True
    host = address.rsplit(":", 1)[0] if ":" in address else ""
    return host in ("127.0.0.1", "localhost")


def embedded_cpus(largest_task: int) -> int:
    """The CPUs an embedded instance declares: the machine's cores, or `largest_task` where that is
    more (saying so on stderr), so that work which runs here without Ray is never refused with it."""
    cores = os.cpu_count() or 1
    if largest_task <= cores:
        return cores
    print(
        f"note: the embedded Ray instance declares {largest_task} CPUs on this {cores}-core machine, as many "
        f"as the largest task asks for, so that it runs as it does without --ray; such tasks run one at a time",
        file=sys.stderr,
    )
    return largest_task


@contextlib.contextmanager
def session(address: str | None = None, *, num_cpus: int | None = None, largest_task: int = 1) -> Iterator[Any]:
    """Ray, connected to `address` (None: an embedded instance for the duration of the block).

    An embedded instance declares `num_cpus` CPUs, by default `embedded_cpus(largest_task)` (the
    most CPUs one task of the block asks for). A cluster declares its own, and work larger than its
    largest node is refused (`check_fits`). A Ray that this process had already initialised (a
    notebook's `ray.init`) is used as it is and left running."""
    if address is None and "ray" not in sys.modules:
        # Read by Ray when it is imported; once imported, its own default (and notice) applies.
        os.environ.setdefault("RAY_AUTH_MODE", "token")
    if _loopback(address):
        # Ray otherwise swaps 127.0.0.1 for the machine's public address (where a loopback cluster
        # does not listen), and would bind an embedded instance there too; this switch (read when
        # Ray is imported) keeps every address on loopback.
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    ray = import_ray()
    if ray.is_initialized():
        yield ray
        return
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    if address is None:
        kwargs.update(address="local", num_cpus=num_cpus or embedded_cpus(largest_task))
    else:
        kwargs["address"] = address
    try:
        ray.init(**kwargs)
    except (ConnectionError, RuntimeError, ValueError) as e:
        where = "an embedded Ray instance" if address is None else f"the Ray cluster at {address}"
        raise DistributedError(
            f"cannot start or join {where}: {str(e).splitlines()[0] if str(e) else type(e).__name__}"
            + (
                ""
                if address is None
                else " (start one with `ray start --head --disable-usage-stats`; see docs/distributed.md)"
            )
        ) from None
    try:
        yield ray
    finally:
        ray.shutdown()


def node_cpus(ray: Any) -> list[float]:
    """The CPUs each alive node declares (Ray's own accounting, not the machine's cores)."""
    return [n["Resources"].get("CPU", 0.0) for n in ray.nodes() if n.get("Alive")]


def check_fits(ray: Any, needs: dict[str, int]) -> None:
    """Refuses, before anything is submitted, work that needs more CPUs than any node has (Ray would
    leave it pending forever). `needs` maps a label (a cell, a pairing) to its CPUs."""
    cpus = node_cpus(ray)
    biggest = max(cpus, default=0.0)
    too_big = {k: v for k, v in needs.items() if v > biggest}
    if too_big:
        listed = "; ".join(f"{k} needs {v}" for k, v in too_big.items())
        raise ConfigError(
            f"{listed} CPUs, more than any node of the cluster has (the largest declares "
            f"{biggest:g}, over {plural(len(cpus), 'node')}); lower `env.threads` or add a larger node "
            "(`ray start --num-cpus N`)"
        )
