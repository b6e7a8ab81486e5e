"""The global generators (torch, numpy, Python) of a run: saved into checkpoints and restored around work
that must not draw from them. (The seeds a run derives are `piste.seeds`'.)"""

from __future__ import annotations

import random
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np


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
