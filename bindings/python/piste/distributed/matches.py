"""`piste tournament --ray` and `piste eval --ray`: matches in seeded chunks, each a Ray task.

A chunk is what the single-machine run already seeds on its own: a tournament's pairing (seeded by
seed + 1000 i + j) and, inside `piste eval`, each half (seeded by seed + half; match k of a half is
seeded by (that seed, k) in the engine). The chunks run the same engine calls with the same seeds,
and the driver puts their results together in the same order, so the cross table, the ratings and
every state hash equal the local run's, wherever each chunk ran. Players that are checkpoints are
exported to actor files on the driver first, into piste's cache ($PISTE_CACHE_DIR: a path every node
must share on a cluster of several machines).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from piste.distributed.cluster import check_fits, session


def _pairing(job: dict[str, Any]) -> dict[str, Any]:
    from piste.evaluation import evaluate

    return evaluate(**job)


def _half(job: dict[str, Any]) -> dict[str, Any]:
    from piste.evaluation import _simulate

    return _simulate(**job)


def _mapper(ray: Any, fn: Any, cpus: int, label: str) -> Any:
    def run(jobs: list[dict[str, Any]]) -> list[dict[str, Any]]:
        check_fits(ray, {label: cpus})
        task = ray.remote(fn).options(num_cpus=cpus, max_retries=3, retry_exceptions=False)
        refs = [task.remote(j) for j in jobs]
        try:
            return ray.get(refs)
        except Exception as e:  # noqa: BLE001
            from piste.distributed.grid import _error_text
            from piste.errors import PisteError

            raise PisteError(f"a chunk of matches failed: {_error_text(e)}") from None

    return run


def _prepared(players: list[str], sampled: list[str] | None = None) -> list[str]:
    """Exports checkpoint players once, here, so the tasks do not race to write the same actor file."""
    from piste.evaluation import engine_player

    for p in players:
        engine_player(p, p in (sampled or []))
    return players


def tournament(
    players: list[str],
    rules: str = "foil",
    episodes: int = 40,
    seed: int = 0,
    out: str | os.PathLike[str] = "tournament",
    *,
    address: str | None = None,
    record: str | os.PathLike[str] | None = None,
    record_count: int = 2,
    sampled: list[str] | None = None,
) -> dict[str, Any]:
    """`piste.evaluation.tournament.run_tournament` with every pairing a Ray task (same files, same results)."""
    from piste.evaluation.tournament import run_tournament

    with session(address) as ray:
        return run_tournament(
            _prepared(players, sampled),
            rules,
            episodes,
            seed,
            Path(out),
            record=None if record is None else Path(record),
            record_count=record_count,
            map_pairings=_mapper(ray, _pairing, 1, "a pairing"),
            sampled=sampled,
        )


def evaluate(
    a: str,
    b: str,
    rules: str = "foil",
    episodes: int = 100,
    seed: int = 0,
    *,
    address: str | None = None,
    threads: int = 1,
    **kwargs: Any,
) -> dict[str, Any]:
    """`piste.evaluation.evaluate` with each half a Ray task (the same result)."""
    from piste.evaluation import evaluate as local

    with session(address, largest_task=max(1, threads)) as ray:
        return local(
            a,
            b,
            rules,
            episodes,
            seed,
            threads=threads,
            map_halves=_mapper(ray, _half, max(1, threads), "a half of the evaluation"),
            **kwargs,
        )
