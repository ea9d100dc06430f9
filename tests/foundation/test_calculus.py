"""Derivatives by SymEngine (rnpid_verify.derivations.calculus) against SymPy's own ``diff``.

SymEngine differentiates the certificate's functions; these tests hold it to SymPy's result
(the two agree to 30 digits at random rational points, an independent evaluation of each),
and check that what SymEngine would get wrong or lose (floats, symbols with assumptions,
non-smooth functions) is left to SymPy.
"""

from __future__ import annotations

import random

import pytest
import sympy as sp

from rnpid_verify.config import load_config
from rnpid_verify.derivations import calculus
from rnpid_verify.derivations.calculus import gradients_and_hessians, jacobian_rows
from rnpid_verify.derivations.model import build_model
from rnpid_verify.derivations.quantities import bound_quantities
from rnpid_verify.verify.enclosure import norm_embedding
from tests.conftest import EXAMPLES

q1, q2 = sp.symbols("q1 q2", real=True)


def _sympy_derivatives(exprs, syms):
    grads = [[sp.diff(e, z) for e in exprs] for z in syms]
    pairs = [(j, k) for j in range(len(syms)) for k in range(j, len(syms))]
    return grads, [[sp.diff(g, syms[k]) for g in grads[j]] for j, k in pairs]


def _same(a: sp.Expr, b: sp.Expr, syms, rng) -> bool:
    """Equal to 30 digits at three random rational points (evaluated at 40 digits)."""
    for _ in range(3):
        point = {z: sp.Rational(rng.randint(150, 1450), 1000) for z in syms}
        if abs(sp.N((a - b).subs(point), 40)) > 1e-30:
            return False
    return True


@pytest.mark.parametrize("example", ["paper_case1", "certified_two_link", "pelican"])
def test_symengine_derivatives_equal_sympys_on_the_examples(example):
    model = build_model(load_config(EXAMPLES / f"{example}.toml"))
    quantities = bound_quantities(model)
    rng = random.Random(example)
    for A in (quantities.Jhat_inv, quantities.Jhat_invT_M, model.M):
        S = norm_embedding(A)
        entries = [S[i, j] for i in range(S.rows) for j in range(i + 1)]
        grads, hess = gradients_and_hessians(entries, model.q)
        ref_g, ref_h = _sympy_derivatives(entries, model.q)
        for row, ref in zip(grads + hess, ref_g + ref_h):
            for a, b in zip(row, ref):
                assert a.free_symbols <= set(model.q)  # the caller's symbols, assumptions kept
                assert _same(a, b, model.q, rng), (a, b)


def test_symengine_does_the_work_when_it_can(monkeypatch):
    """A smooth exact expression goes through SymEngine (SymPy's diff is not called)."""
    def no_sympy(*args, **kwargs):
        raise AssertionError("sympy.diff called")

    monkeypatch.setattr(calculus.sp, "diff", no_sympy)
    grads, hess = gradients_and_hessians([sp.sin(q1) / (2 + sp.cos(q1 - q2))], (q1, q2))
    assert len(grads) == 2 and len(hess) == 3


@pytest.mark.parametrize("expr, why", [
    (sp.Float("0.1", 30) * sp.sin(q1), "a float of 30 digits would come back as a double"),
    (sp.Abs(q1) * q2, "SymEngine leaves d|x|/dx unevaluated"),
    (sp.Heaviside(q1) * q2, "SymEngine takes Heaviside' = 0, SymPy DiracDelta"),
    (sp.Max(q1, q2), "non-smooth"),
    (sp.Symbol("q1") * q2, "a q1 without assumptions is another symbol than real q1"),
])
def test_what_symengine_would_change_is_left_to_sympy(expr, why):
    grads = jacobian_rows([expr], (q1, q2))
    assert grads == [[sp.diff(expr, q1)], [sp.diff(expr, q2)]], why


def test_hessian_pairs_are_in_row_major_order():
    e = q1**3 * q2**2
    _, hess = gradients_and_hessians([e], (q1, q2))
    assert [h[0] for h in hess] == [6 * q1 * q2**2, 6 * q1**2 * q2, 2 * q1**3]


def test_a_constant_is_kept_through_symengine(monkeypatch):
    """Derivatives of an expression with a parameter μ (a constant of the differentiation)
    are SymPy's, with μ (and its assumptions) restored, and SymPy's diff is not needed."""
    mu = sp.Symbol("mu", positive=True)
    expr = mu * sp.sin(q1) / (2 + sp.cos(q1 - q2)) + mu**2 * q2
    ref = [[sp.diff(expr, z)] for z in (q1, q2)]
    monkeypatch.setattr(calculus.sp, "diff", lambda *a, **k: (_ for _ in ()).throw(
        AssertionError("sympy.diff called")))
    grads, hess = gradients_and_hessians([expr], (q1, q2), (mu,))
    assert len(hess) == 3
    for row, want in zip(grads, ref):
        assert sp.simplify(row[0] - want[0]) == 0 and mu in row[0].free_symbols
