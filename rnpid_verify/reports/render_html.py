"""The HTML of a report: one Jinja2 template with ``autoescape=True`` (every string from the
config or the results is escaped; none is marked safe) and the stylesheet inline."""

from __future__ import annotations

import functools
from typing import Any

import jinja2

__all__ = ["render_html", "environment"]


@functools.cache
def environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.PackageLoader("rnpid_verify.reports", "templates"),
        autoescape=True, undefined=jinja2.StrictUndefined, trim_blocks=False,
        keep_trailing_newline=True)


def render_html(context: dict[str, Any]) -> str:
    """The report page for a context made by :func:`rnpid_verify.reports.build_report`."""
    return environment().get_template("report.html.j2").render(**context)
