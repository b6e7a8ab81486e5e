"""docs/results.md from the judged claims: a Jinja2 template (results.md.j2, beside this module)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

TEMPLATE = Path(__file__).with_name("results.md.j2")


def _pct(v: float | None) -> str:
    return "N/A" if v is None else f"{v:.2f}%"


def render(context: dict[str, Any]) -> str:
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATE.parent),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )
    env.filters["pct"] = _pct
    return env.get_template(TEMPLATE.name).render(**context)
