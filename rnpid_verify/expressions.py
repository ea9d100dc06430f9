"""Whitelist parser for user-supplied formulas (M(q), g(q), a printed C(q, q̇), Ĵ(q)).

User text is parsed with :mod:`ast` and only a small grammar is accepted: numbers, declared
symbols, ``+ - * / **``, unary minus and the functions in :data:`FUNCTIONS`. The tree is then
built into SymPy objects node by node. ``sympify``/``parse_expr``/``eval`` are never called on
user text, because all three end in ``eval``.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping

import sympy as sp

from .errors import ExpressionError

__all__ = ["FUNCTIONS", "MAX_LENGTH", "MAX_DEPTH", "MAX_EXPONENT", "parse_expression"]

FUNCTIONS: Mapping[str, sp.Function] = {
    "sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "exp": sp.exp, "sqrt": sp.sqrt,
    "tanh": sp.tanh, "atan": sp.atan, "abs": sp.Abs,
}
CONSTANTS: Mapping[str, sp.Expr] = {"pi": sp.pi}

MAX_LENGTH = 2000   # characters: a model entry longer than this is not a hand-written formula
MAX_DEPTH = 60      # nesting: keeps recursion far from Python's limit
MAX_EXPONENT = 12   # |integer exponent|: powers of trig terms beyond this are not arm models

_BINOPS = {ast.Add: sp.Add, ast.Sub: lambda a, b: a - b, ast.Mult: sp.Mul,
           ast.Div: lambda a, b: a / b, ast.Pow: None}


def parse_expression(text: str, symbols: Mapping[str, sp.Symbol], path: str = "") -> sp.Expr:
    """Parse ``text`` into a SymPy expression over ``symbols``.

    Raises :class:`ExpressionError` naming ``path`` when the text is not in the grammar.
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
    return _build(tree.body, symbols, path, 0)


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
            return sp.Rational(repr(node.value))
        return sp.Integer(node.value)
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
            return left**right
        if isinstance(node.op, ast.Div) and right == 0:
            raise ExpressionError("division by zero", path)
        return _BINOPS[type(node.op)](left, right)
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
            allowed = ", ".join(sorted(FUNCTIONS))
            raise ExpressionError(f"function {name!r} is not allowed (allowed: {allowed})", path)
        if node.keywords or len(node.args) != 1:
            raise ExpressionError(f"{node.func.id}() takes exactly one argument", path)
        return FUNCTIONS[node.func.id](rec(node.args[0]))
    raise ExpressionError(f"{type(node).__name__} is not allowed in a formula "
                          f"(use numbers, symbols, + - * / **, and {', '.join(FUNCTIONS)})", path)
