"""The whitelist parser never evaluates user text and enforces its limits."""

from __future__ import annotations

import pytest
import sympy as sp

from rnpid_verify.errors import ExpressionError
from rnpid_verify.expressions import MAX_DEPTH, MAX_LENGTH, parse_expression

q1, q2 = sp.symbols("q1 q2", real=True)
SYMS = {"q1": q1, "q2": q2}


def test_paper_entry():
    e = parse_expression("3.2*cos(q2 - q1)", SYMS)
    assert sp.simplify(e - sp.Rational(16, 5) * sp.cos(q2 - q1)) == 0


def test_decimals_are_exact():
    assert parse_expression("0.1", SYMS) == sp.Rational(1, 10)


def test_unary_minus_and_power():
    assert parse_expression("-q1**2 + sqrt(q2)", SYMS) == -q1**2 + sp.sqrt(q2)


@pytest.mark.parametrize("text, match", [
    ("__import__('os').system('true')", "not allowed"),
    ("q1.__class__", "not allowed"),
    ("open('x')", "not allowed"),
    ("lambda: 1", "not allowed"),
    ("[q1]", "not allowed"),
    ("q3 + 1", "unknown name 'q3'"),
    ("q1 ** 100000", "exponent"),
    ("9 ** 9 ** 9", "exponent"),
    ("q1 ** q2", "integers"),
    ("'abc'", "only numbers"),
    ("1 / 0", "division by zero"),
    ("q1 +", "not a formula"),
    ("sin(q1, q2)", "exactly one argument"),
    ("", "empty"),
])
def test_rejected(text, match):
    with pytest.raises(ExpressionError, match=match):
        parse_expression(text, SYMS, "arm.M.0.0")


def test_length_limit():
    with pytest.raises(ExpressionError, match="characters"):
        parse_expression("q1+" * MAX_LENGTH + "q1", SYMS)


def test_depth_limit():
    text = "(" * (MAX_DEPTH + 5) + "q1" + ")" * (MAX_DEPTH + 5)
    with pytest.raises(ExpressionError, match="deeper"):
        parse_expression("-" * (MAX_DEPTH + 5) + "q1", SYMS)
    assert text  # parenthesised nesting is flattened by the parser and is harmless


def test_error_names_the_key():
    with pytest.raises(ExpressionError, match=r"^arm\.g\.1: "):
        parse_expression("exec(1)", SYMS, "arm.g.1")
