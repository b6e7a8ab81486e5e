"""Shared by the interface tests: short episodes and warning capture."""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator

#: Episodes of about 10 steps: the time limit decides at step 10 and nothing waits after it.
SHORT = {"time_limit": 10, "extra_steps": 0}


@contextlib.contextmanager
def only_warnings(*expected: str) -> Iterator[list[str]]:
    """Fails on any warning whose text holds none of `expected`, and on an expected one that never
    came (so the filter is not what makes the check pass). Yields the messages seen."""
    seen: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield seen
    seen.extend(str(w.message) for w in caught)
    unexpected = [m for m in seen if not any(e in m for e in expected)]
    assert not unexpected, f"unexpected warnings: {unexpected}"
    for e in expected:
        assert any(e in m for m in seen), f"expected a warning holding {e!r}; got {seen}"
