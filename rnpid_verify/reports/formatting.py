"""Text forms of the numbers, vectors, formulas and names that a report shows.

Everything here returns plain ``str``; the templates escape it (Jinja2 ``autoescape``), so
nothing returned here may be marked safe.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from typing import Any

__all__ = ["fmt_number", "fmt_vector", "fmt_margin", "formula_text", "constant_label",
           "CONSTANT_LABELS", "relative_gap", "is_infimum", "status_mark", "mpl_text"]

DASH = "—"

# name -> (symbol as printed in the paper, equation where it is defined)
CONSTANT_LABELS: dict[str, tuple[str, str]] = {
    "p": ("p", "(32)"),
    "p_derived": ("p (derived)", "(32)"),
    "k_c": ("k_c", "(8)"),
    "k_g": ("k_g", "(9)"),
    "k_g_bar": ("k̄_g", "(10)"),
    "k_j": ("k_j", "(11)"),
    "k_j_bar": ("k̄_j", "(12)"),
    "mu_bar": ("μ̄", "(16)"),
    "lambda_min_M": ("λ_m{M}", "(6)"),
    "lambda_max_M": ("λ_M{M}", "(6)"),
    "sup_norm_Jhat_inv": ("sup ‖Ĵ⁻¹(q)‖", "η"),
    "sup_norm_Jhat_T": ("sup ‖Ĵᵀ(q)‖", "(40), η"),
    "sup_norm_Jhat_invT_M": ("‖Ĵ⁻ᵀM‖_M", "η"),
    "sup_lambda_max_Jhat_invT_Kv_Jhat_inv": ("sup λ_M{Ĵ⁻ᵀK_vĴ⁻¹}", "(34)"),
    "eta": ("η", "(34)"),
}

_SUB = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")
_SUP = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def _as_float(x: Any) -> float | None:
    if x is None:
        return None
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


def fmt_number(x: Any, digits: int = 6, unit: str = "") -> str:
    """``x`` with ``digits`` significant digits (and a unit); an em dash for None."""
    v = _as_float(x)
    if v is None:
        return DASH if x is None else str(x)
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    text = f"{v:.{digits}g}".replace("-", "−")
    return f"{text} {unit}".rstrip() if unit else text


def fmt_vector(values: Iterable[Any] | None, digits: int = 6, unit: str = "") -> str:
    """``[a, b, ...] unit``; an em dash for None."""
    if values is None:
        return DASH
    try:
        items = list(values)
    except TypeError:
        return fmt_number(values, digits, unit)
    text = "[" + ", ".join(fmt_number(v, digits) for v in items) + "]"
    return f"{text} {unit}".rstrip() if unit else text


def fmt_margin(margin: Any, unit: str = "", digits: int = 5) -> str:
    """A margin with its sign written out and its unit (positive means it holds)."""
    v = _as_float(margin)
    if v is None:
        return DASH
    sign = "+" if v > 0 else ""
    return f"{sign}{fmt_number(v, digits)}" + (f" ({unit})" if unit else "")


def relative_gap(upper: Any, lower: Any, gap: Any = None) -> float | None:
    """The relative gap (upper − lower)/|upper| as stored, else from the two values."""
    g = _as_float(gap)
    if g is not None:
        return g
    u, lo = _as_float(upper), _as_float(lower)
    if u is None or lo is None or u == 0 or not (math.isfinite(u) and math.isfinite(lo)):
        return None
    return abs(u - lo) / abs(u)


def is_infimum(name: str, detail: str = "") -> bool:
    """Whether a constant is an infimum (its rigorous bound is ``lower``, see its detail)."""
    return name.startswith("lambda_min") or "an infimum" in (detail or "")


def constant_label(name: str) -> tuple[str, str]:
    """(symbol, defining equation) of a constant; the raw name for unknown ones."""
    return CONSTANT_LABELS.get(name, (name, ""))


def status_mark(status: Any) -> str:
    """A glyph that tells the status apart without colour."""
    s = getattr(status, "value", status)
    return {"HOLDS": "✔", "PASS": "✔", "CERTIFIED": "✔", "OK": "✔", "FAILS": "✘", "FAIL": "✘",
            "VIOLATED": "✘", "COUNTEREXAMPLE": "✘", "GAP": "!"}.get(str(s), "?")


_DQ = re.compile(r"\bdq(\d+)\b")
_Q = re.compile(r"\bq(\d+)\b")
_QE = re.compile(r"\bq_e(\d+)\b")
_POW = re.compile(r"\*\*(\d+)\b")


def _terminating_decimals(expr):
    """Rationals with a finite decimal expansion (32/5) as decimals (6.4), as a user wrote
    them in the config; others (1/3) stay fractions."""
    import sympy as sp

    reps = {}
    for r in expr.atoms(sp.Rational):
        if r.q == 1:
            continue
        d = int(r.q)
        for prime in (2, 5):
            while d % prime == 0:
                d //= prime
        if d == 1:
            reps[r] = sp.Float(str(float(r)), 15)
    return expr.xreplace(reps) if reps else expr


def formula_text(expr: Any) -> str:
    """A SymPy expression as readable plain text: decimals, q₁, q̇₂, powers as ², ·."""
    import sympy as sp

    if isinstance(expr, str):
        text = expr
    else:
        text = sp.sstr(_terminating_decimals(sp.sympify(expr)), order="none",
                       full_prec=False)
    text = _DQ.sub(lambda m: "q̇" + m.group(1).translate(_SUB), text)
    text = _QE.sub(lambda m: "q_e" + m.group(1).translate(_SUB), text)
    text = _Q.sub(lambda m: "q" + m.group(1).translate(_SUB), text)
    text = _POW.sub(lambda m: m.group(1).translate(_SUP), text)
    text = text.replace("**", "^").replace("*", "·").replace("sqrt(", "√(")
    return text.replace("-", "−")


def mpl_text(text: str) -> str:
    """Text for a Matplotlib label: a ``$`` would start mathtext, so escape it."""
    return str(text).replace("$", r"\$")
