"""Whitelist parser for user-supplied formulas (M(q), g(q), a printed C(q, q̇), Ĵ(q)).

User text is parsed with :mod:`ast` and only a small grammar is accepted: numbers, declared
symbols, ``+ - * / **``, unary minus and the functions in :data:`FUNCTIONS`. The tree is then
built into SymPy objects node by node. ``sympify``/``parse_expr``/``eval`` are never called on
user text, because all three end in ``eval``.

SymPy evaluates numbers eagerly (``(2**2)**2`` is the integer 16 at once), so the grammar
alone does not bound the work: a tower of small powers builds an integer with millions of
digits. Every node is therefore checked as it is built: constants stay below
:data:`MAX_CONSTANT_BITS` (a power is refused *before* it is computed), exponents stay within
:data:`MAX_EXPONENT` after SymPy combines them, and no node may be undefined (``1/0``,
``tan(pi/2)``) or contain the imaginary unit (``sqrt(-1)``). The whole formula is bounded by
:data:`MAX_NODES` and by :data:`MAX_EXPANDED_TERMS`, the number of terms it would have
multiplied out.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping

import sympy as sp

from .errors import ExpressionError

__all__ = ["FUNCTIONS", "MAX_LENGTH", "MAX_DEPTH", "MAX_EXPONENT", "MAX_NODES",
           "MAX_CONSTANT_BITS", "MAX_EXPANDED_TERMS", "parse_expression", "expanded_terms"]

FUNCTIONS: Mapping[str, sp.Function] = {
    "sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "exp": sp.exp, "sqrt": sp.sqrt,
    "tanh": sp.tanh, "atan": sp.atan, "abs": sp.Abs,
}
CONSTANTS: Mapping[str, sp.Expr] = {"pi": sp.pi}

MAX_LENGTH = 2000   # characters: a model entry longer than this is not a hand-written formula
MAX_DEPTH = 60      # nesting: keeps recursion far from Python's limit
MAX_EXPONENT = 12   # |integer exponent|: powers of trig terms beyond this are not arm models
MAX_NODES = 1000    # numbers, names and operations: a long printed entry has about a hundred
# Bits of the numerator and of the denominator of any exact constant (about 331 decimal
# digits). Every finite double written as a decimal (up to 1.8e308, down to 5e-324) fits;
# a tower such as ((2**2)**2)**2... passes it after ten levels, long before it is slow.
MAX_CONSTANT_BITS = 1100
# Terms of the formula multiplied out (an upper estimate): SymPy's expansion and
# simplification work term by term, and a hand-written entry has tens of terms.
MAX_EXPANDED_TERMS = 10_000

_BINOPS = {ast.Add: sp.Add, ast.Sub: lambda a, b: a - b, ast.Mult: sp.Mul,
           ast.Div: lambda a, b: a / b, ast.Pow: None}
_UNDEFINED = (sp.S.ComplexInfinity, sp.S.NaN, sp.S.Infinity, sp.S.NegativeInfinity)


def parse_expression(text: str, symbols: Mapping[str, sp.Symbol], path: str = "") -> sp.Expr:
    """Parse ``text`` into a SymPy expression over ``symbols``.

    Raises :class:`ExpressionError` naming ``path`` when the text is not in the grammar or
    exceeds one of the limits of this module.
    """
    if not isinstance(text, str):
        raise ExpressionError(f"expected a formula as a string, got {type(text).__name__}", path)
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"formula is {len(text)} characters, more than {MAX_LENGTH}", path)
    if not text.strip():
        raise ExpressionError("formula is empty", path)
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"not a formula ({exc.msg}): {text!r}", path) from None
    nodes = sum(isinstance(node, ast.expr) for node in ast.walk(tree))
    if nodes > MAX_NODES:
        raise ExpressionError(f"formula has {nodes} numbers, names and operations, more than "
                              f"{MAX_NODES}", path)
    expr = _build(tree.body, symbols, path, 0)
    terms = expanded_terms(expr)
    if terms > MAX_EXPANDED_TERMS:
        raise ExpressionError(f"formula would have more than {MAX_EXPANDED_TERMS} terms when "
                              "multiplied out (a product of many sums or a high power of a "
                              "sum); write it in a shorter form", path)
    return expr


def expanded_terms(expr: sp.Expr) -> int:
    """An upper estimate of the number of terms of ``sp.expand(expr)``.

    Sums add, products multiply, and the k-th power of t terms has at most C(t + k − 1, k)
    (the monomials of degree k). Arguments of functions and fractional powers are expanded
    on their own, so the largest of those estimates also counts. Estimates are capped just
    above :data:`MAX_EXPANDED_TERMS`, which keeps the integers small.
    """
    cap = MAX_EXPANDED_TERMS + 1
    inner = 0  # the largest estimate of an argument expanded on its own

    def terms(e: sp.Expr) -> int:
        nonlocal inner
        if e.is_Add:
            return min(cap, sum(terms(a) for a in e.args))
        if e.is_Mul:
            return min(cap, math.prod(terms(a) for a in e.args))
        if e.is_Pow and e.exp.is_Integer:
            base, k = terms(e.base), abs(int(e.exp))
            return min(cap, math.comb(base + k - 1, k))
        for arg in e.args:
            inner = max(inner, terms(arg))
        return 1

    return max(terms(expr), inner)


def _build(node: ast.AST, symbols: Mapping[str, sp.Symbol], path: str, depth: int) -> sp.Expr:
    if depth > MAX_DEPTH:
        raise ExpressionError(f"formula nests deeper than {MAX_DEPTH} levels", path)
    rec = lambda n: _build(n, symbols, path, depth + 1)  # noqa: E731
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ExpressionError(f"only numbers are allowed as constants, got {node.value!r}",
                                  path)
        if isinstance(node.value, float):
            if node.value != node.value or node.value in (float("inf"), float("-inf")):
                raise ExpressionError("numbers must be finite", path)
            return _checked(sp.Rational(repr(node.value)), node, path)
        return _checked(sp.Integer(node.value), node, path)
    if isinstance(node, ast.Name):
        if node.id in symbols:
            return symbols[node.id]
        if node.id in CONSTANTS:
            return CONSTANTS[node.id]
        allowed = ", ".join(sorted(symbols)) or "none"
        raise ExpressionError(f"unknown name {node.id!r} (declared symbols: {allowed}; "
                              f"constants: pi)", path)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        val = rec(node.operand)
        return -val if isinstance(node.op, ast.USub) else val
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        left, right = rec(node.left), rec(node.right)
        if isinstance(node.op, ast.Pow):
            if not (right.is_Integer or right == sp.S.Half):
                raise ExpressionError("exponents must be integers (or 0.5)", path)
            if right.is_Integer and abs(int(right)) > MAX_EXPONENT:
                raise ExpressionError(f"exponent {int(right)} exceeds the limit "
                                      f"{MAX_EXPONENT}", path)
            _require_small_power(left, right, node, path)
            return _checked(left**right, node, path)
        if isinstance(node.op, ast.Div) and right == 0:
            raise ExpressionError("division by zero", path)
        return _checked(_BINOPS[type(node.op)](left, right), node, path)
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
            allowed = ", ".join(sorted(FUNCTIONS))
            raise ExpressionError(f"function {name!r} is not allowed (allowed: {allowed})", path)
        if node.keywords or len(node.args) != 1:
            raise ExpressionError(f"{node.func.id}() takes exactly one argument", path)
        return _checked(FUNCTIONS[node.func.id](rec(node.args[0])), node, path)
    raise ExpressionError(f"{type(node).__name__} is not allowed in a formula "
                          f"(use numbers, symbols, + - * / **, and {', '.join(FUNCTIONS)})", path)


def _require_small_power(base: sp.Expr, exponent: sp.Expr, node: ast.AST, path: str) -> None:
    """Refuse ``base**exponent`` before SymPy computes it when a constant of ``base`` raised
    to the exponent would exceed :data:`MAX_CONSTANT_BITS` (bit length × exponent bounds the
    bit length of the power)."""
    if not exponent.is_Integer:
        return
    bits = max((_bits(r) for r in base.atoms(sp.Rational)), default=0)
    if bits * abs(int(exponent)) > MAX_CONSTANT_BITS:
        raise ExpressionError(
            f"{ast.unparse(node)} would build a constant of about "
            f"{int(bits * abs(int(exponent)) * math.log10(2))} decimal digits, more than the "
            f"limit of {int(MAX_CONSTANT_BITS * math.log10(2))}", path)


def _bits(r: sp.Rational) -> int:
    return max(abs(r.p).bit_length(), r.q.bit_length())


def _checked(expr: sp.Expr, node: ast.AST, path: str) -> sp.Expr:
    """``expr``, the value of the formula ``node``, if it is defined, real and of bounded
    size; otherwise an :class:`ExpressionError` that quotes the part of the formula."""
    part = ast.unparse(node)
    if expr.has(*_UNDEFINED):
        raise ExpressionError(f"{part} is undefined: a division by zero or a pole such as "
                              "tan(pi/2)", path)
    if expr.has(sp.I):
        raise ExpressionError(f"{part} is not real (it is {expr}): formulas must be "
                              "real-valued (e.g. no square root of a negative number)", path)
    if any(_bits(r) > MAX_CONSTANT_BITS for r in expr.atoms(sp.Rational)):
        raise ExpressionError(f"{part} builds a constant of more than "
                              f"{int(MAX_CONSTANT_BITS * math.log10(2))} decimal digits", path)
    # SymPy combines (x**a)**b into x**(a*b) and x**a*x**b into x**(a+b): bound the result.
    powers = [expr] + (list(expr.args) if expr.is_Mul else [])
    for power in powers:
        if power.is_Pow and power.exp.is_Rational and abs(power.exp.p) > MAX_EXPONENT:
            raise ExpressionError(f"{part} is a power with exponent {power.exp} after "
                                  f"combining powers, beyond the limit {MAX_EXPONENT}", path)
    return expr
