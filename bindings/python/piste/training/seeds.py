"""Where a run's randomness comes from: seeds derived from the scenario's seed and a label, and the
global generators (torch, numpy, Python) saved into checkpoints and restored around work that must
not draw from them."""

from __future__ import annotations

import hashlib
import random
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np


def derive_seed(seed: int, *parts: Any) -> int:
    """A 32-bit seed from the scenario seed and labels (stable across processes and machines)."""
    h = hashlib.sha256(repr((seed, *parts)).encode()).digest()
    return int.from_bytes(h[:4], "little")


def rng_state() -> dict[str, Any]:
    import torch

    return {
        "torch": torch.get_rng_state().numpy().tobytes(),
        "numpy": np.random.get_state(),
        "random": random.getstate(),
    }


def set_rng_state(s: dict[str, Any]) -> None:
    import torch

    torch.set_rng_state(torch.from_numpy(np.frombuffer(s["torch"], dtype=np.uint8).copy()))
    np.random.set_state(s["numpy"])
    random.setstate(s["random"])


@contextmanager
def generators_kept() -> Iterator[None]:
    """The global generators as they were before the block, whatever it draws (SB3's loader reseeds them)."""
    saved = rng_state()
    try:
        yield
    finally:
        set_rng_state(saved)
