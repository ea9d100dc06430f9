"""The HTML of a report: one Jinja2 template with ``autoescape=True`` (every string from the
config or the results is escaped; none is marked safe) and the stylesheet inline.

Two filters add markup to text *after* escaping it, so they cannot let user text through:
``math`` writes the paper's notation with subscripts (K_p → K<sub>p</sub>, λ_m{M} →
λ<sub>min</sub>(M)), ``key`` lets a configuration key or an identifier break after its dots
and underscores (``verify.k_j_form`` never splits mid-word, and never overflows its cell).

Every value the template prints passes :func:`clean_text` (the environment's ``finalize``):
bidirectional controls and control characters are removed, so a config name with a
right-to-left override cannot reorder the tool's own text around it, and NUL never reaches
the HTML or the PDF.
"""

from __future__ import annotations

import functools
import re
from typing import Any

import jinja2
from markupsafe import Markup, escape

__all__ = ["render_html", "environment", "math_html", "key_html", "clean_text"]

# λ_m{M}, λ_M{K_p}: the paper's extreme eigenvalues
_LAMBDA = re.compile(r"λ_([mM])\{([^{}]*)\}")
# a symbol followed by _subscript: letters with combining accents, then _ and the subscript
# (letters, digits, commas), not inside words such as config keys (checked by the caller)
_SYMBOL = r"([A-Za-zα-ωΑ-Ωϖ][\u0300-\u036f]*)_(\{[^{}]{1,12}\}|[A-Za-z0-9]{1,6}" \
          r"(?:,[A-Za-z0-9]{1,3})?)(?![A-Za-z0-9_.])"
_SUBSCRIPT = re.compile(r"(?<![A-Za-z0-9_.])" + _SYMBOL)
# a product such as m_Iε_I: a Greek symbol right after a subscript
_AFTER_SUB = re.compile(r"(?<=</sub>)" + _SYMBOL.replace("A-Za-zα-ωΑ-Ωϖ", "α-ωΑ-Ωϖ"))


# Bidi embeddings, overrides and isolates (U+202A-U+202E, U+2066-U+2069), the marks
# U+200E, U+200F, U+061C; C0 controls except tab and newline, DEL, C1 controls.
_UNSAFE = re.compile("[\u202a-\u202e\u2066-\u2069\u200e\u200f\u061c"
                     "\x00-\x08\x0b-\x1f\x7f-\x9f]")


def clean_text(text: str) -> str:
    """``text`` without bidirectional controls and control characters (tab and newline
    stay)."""
    return _UNSAFE.sub("", text)


def _finalize(value: Any) -> Any:
    """Applied by Jinja to every printed value, before escaping: markup from the filters
    stays markup (removing characters from escaped text cannot create a tag)."""
    if hasattr(value, "__html__"):
        return Markup(clean_text(value.__html__()))
    if value is None or isinstance(value, (bool, int, float)):
        return value
    return clean_text(str(value))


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
        keep_trailing_newline=True, finalize=_finalize)
    env.filters["math"] = math_html
    env.filters["key"] = key_html
    return env


def render_html(context: dict[str, Any]) -> str:
    """The report page for a context made by :func:`rnpid_verify.reports.build_report`."""
    return environment().get_template("report.html.j2").render(**context)
