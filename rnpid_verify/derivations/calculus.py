"""Exact derivatives of SymPy expressions, computed by SymEngine.

Every box bound of the certificate expands its function to second order, so each function
is differentiated twice before it is compiled. SymPy's ``diff`` on the rational
trigonometric entries of Ĵ⁻¹, Ĵ⁻ᵀM and the like takes a quarter of a second per function
and was most of what a two-link certificate cost once its searches were batched; SymEngine
(the C++ core of the SymPy project, with the same symbolic semantics) differentiates the
same expressions exactly about a hundred times faster. The results are converted back to
SymPy, with the caller's symbols (and their assumptions) restored, so that every back end
of :mod:`.codegen` prints them as before.

An expression with a floating-point number, a symbol other than the variables, or a function
outside the smooth elementary ones is differentiated by SymPy instead: a float would come
back as a 53-bit double whatever its precision was, SymEngine keeps a symbol's name but not
its assumptions, and it differentiates some non-smooth functions differently (Heaviside′ =
0). The tests compare both ways on the examples' functions.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import sympy as sp

from ..user_cache import cached_value

__all__ = ["jacobian_rows", "gradients_and_hessians"]


def _symengine():
    try:
        import symengine
    except ImportError:  # pragma: no cover - a declared dependency
        return None
    return symengine


# What SymEngine differentiates exactly as SymPy does: smooth elementary functions. Anything
# else (Abs, Min, Max, Piecewise, sign, Heaviside, floor, ...: SymEngine leaves some
# derivatives unevaluated and takes Heaviside's as 0 where SymPy gives DiracDelta) goes to
# SymPy.
_SMOOTH = (sp.Symbol, sp.Integer, sp.Rational, sp.Add, sp.Mul, sp.Pow, sp.sin, sp.cos,
           sp.tan, sp.exp, sp.log, sp.tanh, sp.sinh, sp.cosh, sp.atan)


def _smooth(e: sp.Expr) -> bool:
    return all(isinstance(node, _SMOOTH) or node is sp.pi or node.is_Rational
               for node in sp.preorder_traversal(e))


def _convert(exprs: list[sp.Expr], symbols: list[sp.Symbol], constants: Sequence[sp.Symbol]):
    """``(symengine, expressions, symbols)`` as SymEngine objects, or None where converting
    is not exact: a float, a symbol other than ``symbols`` and ``constants`` (SymEngine
    keeps names, not assumptions), or a function outside :data:`_SMOOTH`."""
    se = _symengine()
    named = [*symbols, *constants]
    if se is None or len({z.name for z in named}) != len(named):
        return None
    allowed = set(named)
    if any(not e.free_symbols <= allowed or not _smooth(e) for e in exprs):
        return None
    try:
        return se, [se.sympify(e) for e in exprs], [se.Symbol(z.name) for z in symbols]
    except (TypeError, ValueError, NotImplementedError, RuntimeError, AttributeError):
        return None


def _back(items, symbols: Sequence[sp.Symbol]) -> list[sp.Expr]:
    """SymEngine results as SymPy expressions in the caller's own symbols."""
    restore = {sp.Symbol(z.name): z for z in symbols}
    return [sp.sympify(x).xreplace(restore) for x in items]


def _pairs(d: int) -> list[tuple[int, int]]:
    return [(j, k) for j in range(d) for k in range(j, d)]


def jacobian_rows(exprs: Sequence[sp.Expr], symbols: Sequence[sp.Symbol],
                  constants: Sequence[sp.Symbol] = ()) -> list[list[sp.Expr]]:
    """``rows[k][e] = d exprs[e] / d symbols[k]`` (gradients by variable), exactly;
    ``constants``: other symbols the expressions may hold (parameters)."""
    return _derivatives(exprs, symbols, constants, second=False)[0]


def gradients_and_hessians(exprs: Sequence[sp.Expr], symbols: Sequence[sp.Symbol],
                           constants: Sequence[sp.Symbol] = ()
                           ) -> tuple[list[list[sp.Expr]], list[list[sp.Expr]]]:
    """``grads[k][e]`` as :func:`jacobian_rows`, and ``hess[p][e]``, the second derivative
    of ``exprs[e]`` by ``symbols[j]`` and ``symbols[k]`` for the p-th pair ``j <= k`` in
    row-major order ((0, 0), (0, 1), ..., (1, 1), ...)."""
    return _derivatives(exprs, symbols, constants, second=True)


def _derivatives(exprs, symbols, constants, second: bool):
    grads, hess = _cached(tuple(sp.sympify(e) for e in exprs), tuple(symbols),
                          tuple(constants), second)
    return [list(row) for row in grads], [list(row) for row in hess]


@functools.lru_cache(maxsize=256)
def _cached(exprs: tuple, symbols: tuple, constants: tuple, second: bool
            ) -> tuple[tuple, tuple]:
    """The derivatives, kept for the process (the same matrix is bounded again under another
    shaping, workspace or design variant) and on disk for later runs (``symbolic/``, named by
    the arguments, this module's code, SymPy's and SymEngine's versions: a two-link
    certificate differentiates for 0.2 s)."""
    se = _symengine()
    key = (exprs, symbols, constants, second, None if se is None else se.__version__)
    return cached_value("symbolic", "derivatives", __file__, key,
                        lambda: _derived(exprs, symbols, constants, second))


def _derived(exprs: tuple, symbols: tuple, constants: tuple, second: bool
             ) -> tuple[tuple, tuple]:
    exprs, symbols = list(exprs), list(symbols)
    pairs = _pairs(len(symbols))
    converted = _convert(exprs, symbols, constants)
    if converted is not None:
        se, E, Z = converted
        named = [*symbols, *constants]
        try:
            G = [[se.diff(e, z) for e in E] for z in Z]
            H = [[se.diff(g, Z[k]) for g in G[j]] for j, k in pairs] if second else []
            return (tuple(tuple(_back(row, named)) for row in G),
                    tuple(tuple(_back(row, named)) for row in H))
        except (TypeError, ValueError, NotImplementedError, RuntimeError, AttributeError):
            pass
    grads = [[sp.diff(e, z) for e in exprs] for z in symbols]
    hess = [[sp.diff(g, symbols[k]) for g in grads[j]] for j, k in pairs] if second else []
    return tuple(tuple(row) for row in grads), tuple(tuple(row) for row in hess)
