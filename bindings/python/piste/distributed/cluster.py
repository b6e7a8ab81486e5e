"""Joining or starting the Ray instance piste's work runs on, and what its nodes can hold.

Without an address, an embedded instance is started for the call and stopped after it, with
`ray.init(address="local")` so it never joins a cluster left over on the machine; `auto` joins the
cluster `ray start` started on this machine, and HOST:PORT the head node at that address. Usage
statistics are off unless the user set `RAY_USAGE_STATS_ENABLED` themselves.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from typing import Any

from piste.errors import ConfigError, PisteError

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


@contextlib.contextmanager
def session(address: str | None = None, *, num_cpus: int | None = None) -> Iterator[Any]:
    """Ray, connected to `address` (None: an embedded instance for the duration of the block).

    A Ray that this process had already initialised (a notebook's `ray.init`) is used as it is and
    left running."""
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
        kwargs.update(address="local", num_cpus=num_cpus or os.cpu_count() or 1)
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
            f"{biggest:g}, over {len(cpus)} node(s)); lower `env.threads` or add a larger node "
            "(`ray start --num-cpus N`)"
        )
