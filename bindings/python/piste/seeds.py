"""Every seed piste derives from a seed it is given, in one place: the seeds of a run's parts (from the
scenario's seed and a label), of an evaluation's two halves, and of a tournament's pairings. Each value
is part of piste's results (a checkpoint, a replay, a table are what they are because of it), so none of
them may change; a derivation is only ever added. (The engine derives its own per-episode streams in Rust,
`sim/src/rng.rs`.)
"""

from __future__ import annotations

import hashlib
from typing import Any

#: Pairings of a tournament seeded `seed + PAIRING_STRIDE * i + j`.
PAIRING_STRIDE = 1000


def _digest(seed: int, parts: tuple[Any, ...]) -> bytes:
    return hashlib.sha256(repr((seed, *parts)).encode()).digest()


def derive_seed(seed: int, *parts: Any) -> int:
    """A 32-bit seed from the scenario seed and labels (stable across processes and machines)."""
    return int.from_bytes(_digest(seed, parts)[:4], "little")


def half_seed(seed: int, half: int) -> int:
    """The seed of an evaluation's second half: seed + 1, wrapping at 2**64 (so every seed is valid,
    and every seed below 2**64 - 1 gets the value it always had)."""
    return (seed + half) % 2**64


def pairing_seed(seed: int, i: int, j: int) -> int:
    """Pairing (i, j)'s seed (i < j): seed + 1000 i + j, wrapping at 2**64 (unchanged wherever it did not
    overflow). From j = 1000 on (a field of more than 1,000 players) that sum is another pairing's, (i + 1,
    j - 1000): those pairings take 64 bits of a hash of (seed, i, j) instead."""
    if j < PAIRING_STRIDE:
        return (seed + PAIRING_STRIDE * i + j) % 2**64
    return int.from_bytes(_digest(seed, ("pairing", i, j))[:8], "little")
