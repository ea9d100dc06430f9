"""Invariant directions (verify/invariance.py): proved only where they hold, and the search
in fewer variables that they allow caps the branch and bound soundly."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from rnpid_verify.verify import branch_and_bound as bb
from rnpid_verify.verify.boxes import Box, Region
from rnpid_verify.verify.enclosure import SymmetricMatrixFunction
from rnpid_verify.verify.invariance import (
    invariant_direction,
    reduction_of,
    spectrally_invariant_direction,
)

q1, q2, q3 = sp.symbols("q1 q2 q3")


@pytest.mark.parametrize("entries, symbols, direction", [
    ([sp.cos(q1 - q2), 2 + sp.sin(q1 - q2) ** 2], (q1, q2), (1, 1)),
    ([q2 * sp.sin(q2), sp.cos(q2)], (q1, q2), (1, 0)),
    ([sp.cos(q1 - q2) / (3 + sp.sin(2 * q1 - 2 * q2))], (q1, q2), (1, 1)),
    ([sp.cos(q1 + q2), q1 + q2], (q1, q2), (1, -1)),
    ([sp.cos(q2 - q3), q1 ** 2], (q1, q2, q3), (0, 1, 1)),
    ([sp.cos(q1 - q2 + q3 - q1)], (q1, q2, q3), (1, 0, 0)),
])
def test_a_proved_direction_leaves_every_entry_unchanged(entries, symbols, direction):
    assert invariant_direction(sp.Matrix(entries), symbols) == direction
    rng = np.random.default_rng(1)
    f = sp.lambdify(symbols, entries)
    for _ in range(20):
        z, s = rng.uniform(-3, 3, len(symbols)), rng.uniform(-3, 3)
        assert np.allclose(f(*z), f(*(z + s * np.array(direction))), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("entries", [
    [sp.cos(q1 - q2) + sp.Rational(1, 10**9) * q1],           # almost, but not invariant
    [sp.cos(q1) * sp.cos(q2), sp.sin(q1 - q2)],               # one entry moves with q1 + q2
    [sp.Integer(3), sp.Integer(5)],                           # constant: nothing to reduce
    # invariant, but only after simplification: not recognised (no reduction, no error)
    [sp.cos(q1) * sp.cos(q2) + sp.sin(q1) * sp.sin(q2)],
])
def test_no_direction_is_claimed_without_proof(entries):
    assert invariant_direction(sp.Matrix(entries), (q1, q2)) is None


def _slanted_region() -> Region:
    """[0, 2] × [−1, 1] cut by q₁ − q₂ ≥ 0.3: the cut is a segment on which q₁ − q₂ is
    constant."""
    return Region(Box(np.array([0.0, -1.0]), np.array([2.0, 1.0])), (q1, q2),
                  (q1 - q2 - sp.Rational(3, 10),))


def _valley() -> SymmetricMatrixFunction:
    """λ_max depends on q₁ − q₂ alone and is largest where q₁ − q₂ is smallest: on the
    whole cut."""
    u = q1 - q2
    S = sp.Matrix([[2 + sp.cos(u), sp.sin(u) / 4], [sp.sin(u) / 4, 1 - u ** 2 / 8]])
    return SymmetricMatrixFunction(S, (q1, q2))


def test_the_image_box_holds_the_image_of_the_region():
    region, fn = _slanted_region(), _valley()
    red = reduction_of(fn.matrix, fn.symbols)
    assert red is not None and red.direction == (1, 1)
    Y = red.image_box(region)
    Z = np.random.default_rng(0).uniform(region.box.lower, region.box.upper, (20000, 2))
    Z = Z[region.feasible_mask(Z)]
    y = Z[:, 0] - Z[:, 1]
    assert Y.lower[0] <= y.min() and y.max() <= Y.upper[0]
    assert Y.lower[0] == pytest.approx(0.3, abs=1e-15) and Y.upper[0] == pytest.approx(3.0)
    # and the reduced function is the function
    reduced = SymmetricMatrixFunction(red.reduce(fn.matrix), red.kept)
    assert np.allclose(reduced.lambda_max_values(y[:, None]), fn.lambda_max_values(Z),
                       rtol=1e-13)


def _capped_and_plain(fn, seed: int, monkeypatch):
    """sup λ_max over the slanted region with the cap and without it (the cap asked for
    never), each checked to dominate a dense sample."""
    region = _slanted_region()
    Z = np.random.default_rng(seed).uniform(region.box.lower, region.box.upper, (200000, 2))
    dense = float(np.max(fn.lambda_max_values(Z[region.feasible_mask(Z)])))
    capped = bb.sup_lambda_max(fn, region, rel_tol=1e-6, box_budget=3000)
    monkeypatch.setattr(bb, "CAP_AFTER_BOXES", 10**9)
    plain = bb.sup_lambda_max(fn, region, rel_tol=1e-6, box_budget=3000)
    for res in (capped, plain):
        assert res.upper >= dense
    return capped, plain


def test_the_cap_turns_a_segment_of_maximisers_into_a_short_search(monkeypatch):
    capped, plain = _capped_and_plain(_valley(), 2, monkeypatch)
    assert capped.converged and not plain.converged, (capped.message, plain.message)
    assert capped.boxes < plain.boxes
    assert capped.upper <= plain.upper


def test_an_inf_search_is_capped_from_below_too():
    region = _slanted_region()
    u = q1 - q2
    fn = SymmetricMatrixFunction(sp.Matrix([[1 - sp.cos(u)]]), (q1, q2))
    res = bb.inf_lambda_min(fn, region, rel_tol=1e-6, box_budget=3000)
    exact = 1 - math.cos(0.3)
    assert res.lower <= exact <= res.upper
    assert res.converged, res.message


@pytest.mark.parametrize("cap", [lambda: None, lambda: math.nan, lambda: math.inf,
                                 lambda: 1 / 0, lambda: float("x")])
def test_a_cap_that_fails_caps_nothing(cap):
    assert bb._safe_cap(cap) == math.inf


# --- spectral invariance --------------------------------------------------------------------
def _rotation(a):
    return sp.Matrix([[sp.cos(a), -sp.sin(a)], [sp.sin(a), sp.cos(a)]])


def _rotated_valley() -> sp.Matrix:
    """R(q₁)A(q₁ − q₂)R(q₁)ᵀ: the matrix turns with q₁ + q₂, its eigenvalues are those of A."""
    u = q1 - q2
    A = sp.Matrix([[2 + sp.cos(u), sp.sin(u) / 4], [sp.sin(u) / 4, 1 - u ** 2 / 8]])
    return (_rotation(q1) * A * _rotation(q1).T).applyfunc(sp.expand)


def _absolute_angle_jacobian() -> sp.Matrix:
    l1, l2 = sp.Rational(1, 2), sp.Rational(3, 10)
    return sp.Matrix([[-l1 * sp.sin(q1), -l2 * sp.sin(q2)], [l1 * sp.cos(q1), l2 * sp.cos(q2)]])


@pytest.mark.parametrize("make", [
    _rotated_valley,
    # the paper's kind of quantity: Ĵ⁻ᵀMĴ⁻¹ of an arm in absolute angles (M(q₁ − q₂))
    lambda: (lambda Ji: Ji.T * sp.Matrix([[3, sp.cos(q1 - q2)], [sp.cos(q1 - q2), 1]]) * Ji)(
        _absolute_angle_jacobian().inv()),
    # a norm embedding [[0, A], [Aᵀ, 0]] of Ĵ⁻¹ (4 × 4)
    lambda: (lambda Ji: sp.Matrix(sp.BlockMatrix([[sp.zeros(2), Ji], [Ji.T, sp.zeros(2)]])))(
        _absolute_angle_jacobian().inv()),
])
def test_a_rotating_matrix_has_its_spectrum_proved_constant(make):
    S = make()
    assert invariant_direction(S, (q1, q2)) is None      # the matrix itself moves
    assert spectrally_invariant_direction(S, (q1, q2)) == (1, 1)
    red = reduction_of(S, (q1, q2))
    assert red.spectral and red.direction == (1, 1)
    f = sp.lambdify((q1, q2), S)
    g = sp.lambdify(red.kept, red.reduce(S))
    rng = np.random.default_rng(3)
    for _ in range(20):
        z = rng.uniform([0.2, -1.0], [1.5, 1.0])
        moved = f(*(z + rng.uniform(-3, 3) * np.array([1.0, 1.0])))
        assert not np.allclose(moved, f(*z))
        for A in (moved, g(z[0] - z[1])):
            assert np.allclose(np.linalg.eigvalsh(np.array(A, float)),
                               np.linalg.eigvalsh(np.array(f(*z), float)), rtol=1e-10)


@pytest.mark.parametrize("S", [
    sp.Matrix([[sp.cos(q1), 0], [0, sp.sin(q2)]]),                      # no direction at all
    _rotated_valley() + sp.Matrix([[sp.Rational(1, 10**9) * sp.cos(q1), 0], [0, 0]]),  # almost
    sp.Matrix([[sp.cos(q1 / 2 - q2 / 2), 0], [0, sp.sin(q1) ** 2 + sp.cos(q1) ** 2]]) * q1,
    _rotated_valley().subs(sp.Rational(1, 4), sp.Float(0.25)),         # a float: not exact
    sp.Matrix([[sp.exp(q1 - q2)]]) * _rotated_valley()[0, 0],           # another function
])
def test_no_spectral_direction_is_claimed_without_proof(S):
    assert spectrally_invariant_direction(S, (q1, q2)) is None


def test_plain_angles_count_in_the_derivative():
    """An angle outside the trigonometry moves with it: the valley's 1 − u²/8 with u = q₁ − q₂
    keeps (1, 1); with q₁ in place of u the spectrum moves along every direction."""
    assert spectrally_invariant_direction(_rotated_valley(), (q1, q2)) == (1, 1)
    u = q1 - q2
    A = sp.Matrix([[2 + sp.cos(u), sp.sin(u) / 4], [sp.sin(u) / 4, 1 - q1 ** 2 / 8]])
    S = (_rotation(q1) * A * _rotation(q1).T).applyfunc(sp.expand)
    assert spectrally_invariant_direction(S, (q1, q2)) is None


def test_the_spectral_cap_makes_a_rotating_valley_a_short_search(monkeypatch):
    fn = SymmetricMatrixFunction(_rotated_valley(), (q1, q2))
    capped, plain = _capped_and_plain(fn, 4, monkeypatch)
    assert capped.converged and not plain.converged, (capped.message, plain.message)
    assert capped.upper <= plain.upper


def test_larger_characteristic_polynomials_are_not_attempted():
    """The exact algebra is bounded: a 3 × 3 matrix with a rotating 2 × 2 block is spectrally
    invariant, but its cubic characteristic polynomial is beyond MAX_DEGREE; a norm embedding
    is judged by its smaller Gram matrix (2 × 2 here, though the embedding is 5 × 5)."""
    from rnpid_verify.verify.invariance import MAX_DEGREE

    assert MAX_DEGREE == 2
    S = sp.diag(_rotated_valley(), sp.Integer(1))
    assert spectrally_invariant_direction(S, (q1, q2)) is None
    A = sp.Matrix.vstack(_absolute_angle_jacobian(), sp.Matrix([[0, 0]]))   # 3 × 2
    E = sp.Matrix(sp.BlockMatrix([[sp.zeros(3), A], [A.T, sp.zeros(2)]]))
    assert spectrally_invariant_direction(E, (q1, q2)) == (1, 1)


def test_a_parameter_is_an_indeterminate_of_the_spectral_proof():
    """R(q₁)diag(μ, 1 + (q₁ − q₂)²)R(q₁)ᵀ... turns along (1, 1) with its spectrum fixed for
    every μ; with μ·sin q₁ in it, no value of μ makes the proof go through."""
    mu = sp.Symbol("mu", real=True)
    u = q1 - q2
    A = sp.Matrix([[mu + sp.cos(u), sp.sin(u) / 4], [sp.sin(u) / 4, 1 - u ** 2 / 8]])
    S = (_rotation(q1) * A * _rotation(q1).T).applyfunc(sp.expand)
    assert spectrally_invariant_direction(S, (q1, q2)) is None   # μ unknown: not an angle
    assert spectrally_invariant_direction(S, (q1, q2), (mu,)) == (1, 1)
    assert reduction_of(S, (q1, q2), (mu,)).direction == (1, 1)
    assert spectrally_invariant_direction(S + sp.diag(mu * sp.sin(q1), 0), (q1, q2),
                                          (mu,)) is None
    f = sp.lambdify((q1, q2, mu), S)
    for m in (-2.0, 0.5, 3.0):   # the proof's claim, at values of μ
        z = np.array([0.4, -0.3])
        e0 = np.linalg.eigvalsh(np.array(f(*z, m), float))
        e1 = np.linalg.eigvalsh(np.array(f(*(z + 0.9), m), float))
        assert np.allclose(e0, e1, rtol=1e-12)


def test_a_search_with_parameters_is_the_search_with_their_values():
    """sup λ_max of the valley with a parameter μ equals the search on the matrix with μ
    substituted (both rigorous, each dominating a dense sample), and a second value of μ
    compiles nothing new."""
    from rnpid_verify.verify.enclosure import SymmetricMatrixFunction as SMF

    mu = sp.Symbol("mu", real=True)
    S = _rotated_valley() + mu * sp.diag(sp.cos(q2) ** 2, 1)
    region = Region(Box(np.array([0.2, -1.0]), np.array([1.5, 1.0])), (q1, q2))
    grid = np.stack(np.meshgrid(np.linspace(0.2, 1.5, 60), np.linspace(-1, 1, 60)),
                    -1).reshape(-1, 2)
    results = {}
    for m in (0.75, -0.5):
        with_param = bb.sup_lambda_max(SMF(S, (q1, q2), {mu: m}), region, rel_tol=1e-4)
        plain_fn = SMF(S.subs(mu, sp.Rational(m)), (q1, q2))
        plain = bb.sup_lambda_max(plain_fn, region, rel_tol=1e-4)
        dense = float(np.max(plain_fn.lambda_max_values(grid)))
        assert with_param.upper >= dense and plain.upper >= dense
        assert with_param.upper == pytest.approx(plain.upper, rel=2e-4)
        assert with_param.lower == pytest.approx(plain.lower, rel=1e-9)
        results[m] = with_param
    calls = []
    real = sp.lambdify
    try:
        sp.lambdify = lambda *a, **kw: calls.append(1) or real(*a, **kw)
        again = bb.sup_lambda_max(SMF(S, (q1, q2), {mu: 2.0}), region, rel_tol=1e-4)
    finally:
        sp.lambdify = real
    assert calls == [] and again.upper > results[0.75].upper
