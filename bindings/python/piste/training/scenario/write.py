"""The resolved scenario written back as TOML (`scenario.toml` in a run folder), by `tomli_w`."""

from __future__ import annotations

from typing import Any

import tomli_w

HEADER = "# The resolved scenario: every key with its value in this run (written by `piste run`).\n\n"


def _present(v: Any) -> Any:
    # TOML has no null: a key absent unless given is left out.
    if isinstance(v, dict):
        return {k: _present(x) for k, x in v.items() if x is not None}
    if isinstance(v, list):
        return [_present(x) for x in v if x is not None]
    return v


def dumps(data: dict[str, Any]) -> str:
    """The resolved scenario as TOML (every default filled in), loadable by `tomllib`."""
    return HEADER + tomli_w.dumps(_present(data))
