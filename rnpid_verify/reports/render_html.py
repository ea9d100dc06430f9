"""The HTML of a report: one Jinja2 template with ``autoescape=True`` (every string from the
config or the results is escaped; none is marked safe) and the stylesheet inline.

Two filters add markup to text *after* escaping it, so they cannot let user text through:
``math`` writes the paper's notation with subscripts (K_p → K<sub>p</sub>, λ_m{M} →
λ<sub>min</sub>(M)), ``key`` lets a configuration key or an identifier break after its dots
and underscores (``verify.k_j_form`` never splits mid-word, and never overflows its cell).
"""

from __future__ import annotations

import functools
import re
from typing import Any

import jinja2
from markupsafe import Markup, escape

__all__ = ["render_html", "environment", "math_html", "key_html"]

# λ_m{M}, λ_M{K_p}: the paper's extreme eigenvalues
_LAMBDA = re.compile(r"λ_([mM])\{([^{}]*)\}")
# a symbol followed by _subscript: letters with combining accents, then _ and the subscript
# (letters, digits, commas), not inside words such as config keys (checked by the caller)
_SYMBOL = r"([A-Za-zα-ωΑ-Ωϖ][\u0300-\u036f]*)_(\{[^{}]{1,12}\}|[A-Za-z0-9]{1,6}" \
          r"(?:,[A-Za-z0-9]{1,3})?)(?![A-Za-z0-9_.])"
_SUBSCRIPT = re.compile(r"(?<![A-Za-z0-9_.])" + _SYMBOL)
# a product such as m_Iε_I: a Greek symbol right after a subscript
_AFTER_SUB = re.compile(r"(?<=</sub>)" + _SYMBOL.replace("A-Za-zα-ωΑ-Ωϖ", "α-ωΑ-Ωϖ"))


def math_html(text: Any) -> Markup:
    """Escape ``text``, then write λ_m{X} as λ_min(X) and X_y as X with subscript y."""
    s = str(escape("" if text is None else text))
    s = _LAMBDA.sub(lambda m: f"λ<sub>{'min' if m.group(1) == 'm' else 'max'}</sub>"
                              f"({m.group(2)})", s)

    def sub(m: re.Match) -> str:
        body = m.group(2)
        if body.startswith("{"):
            body = body[1:-1]
        return f"{m.group(1)}<sub>{body}</sub>"

    return Markup(_AFTER_SUB.sub(sub, _SUBSCRIPT.sub(sub, s)))


def key_html(text: Any) -> Markup:
    """Escape ``text`` and allow a line break after each ``.`` and ``_``."""
    s = str(escape("" if text is None else text))
    return Markup(re.sub(r"([._])", r"\1<wbr>", s))


@functools.cache
def environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("rnpid_verify.reports", "templates"),
        autoescape=True, undefined=jinja2.StrictUndefined, trim_blocks=False,
        keep_trailing_newline=True)
    env.filters["math"] = math_html
    env.filters["key"] = key_html
    return env


def render_html(context: dict[str, Any]) -> str:
    """The report page for a context made by :func:`rnpid_verify.reports.build_report`."""
    return environment().get_template("report.html.j2").render(**context)
