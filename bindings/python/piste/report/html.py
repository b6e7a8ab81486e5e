"""Renders a page's blocks to HTML through the package's Jinja2 template (`templates/page.html.j2`)."""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache
from urllib.parse import quote

import jinja2

from piste.report.blocks import Block, Bold, Code, Link


@cache
def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("piste.report", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,  # a misspelt field fails the test suite, not the page silently
        keep_trailing_newline=True,
    )
    # A relative link, URL-quoted; autoescape then escapes it for the attribute.
    env.filters["href"] = lambda rel: quote(rel, safe="/")
    env.tests["link"] = lambda x: isinstance(x, Link)
    env.tests["code"] = lambda x: isinstance(x, Code)
    env.tests["bold"] = lambda x: isinstance(x, Bold)
    return env


def render_page(title: str, blocks: Sequence[Block]) -> str:
    """The whole HTML document: the same blocks give the same bytes."""
    return _environment().get_template("page.html.j2").render(title=title, blocks=blocks)
