"""The rigorous kernel of ``rnpid_verify.verify``: boxes, ball linear algebra, enclosures and
branch and bound.

Every rigorous bound is checked against an independent dense sample (STYLE.md, pattern 7) and,
where one exists, against a closed form.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from flint import arb
from hypothesis import given, settings
from hypothesis import strategies as st

from rnpid_verify.derivations.shaping import ShapingFunction
from rnpid_verify.verify.boxes import Box, Classification, Region, half_space
from rnpid_verify.verify.branch_and_bound import (
    LambdaMaxRefiner,
    inf_lambda_min,
    local_maximize_lambda_max,
    maximize,
    sup_lambda_max,
    sup_ratio,
)
from rnpid_verify.verify.constants import _AxisShaping
from rnpid_verify.verify.enclosure import (
    IdentityShaping,
    RatioFunction,
    SymmetricMatrixFunction,
    norm_embedding,
)
from rnpid_verify.verify.rigorous_linalg import (
    exact_positive_definite,
    float_lower,
    float_upper,
    is_positive_definite,
    lambda_max_upper,
    lambda_min_lower,
    ldl_pivots,
    matrix_norm_upper,
)

q1, q2 = sp.symbols("q1 q2", real=True)
Q = (q1, q2)
R = sp.Rational

# The 2-link inertia matrix of the task (masses/lengths giving 6.4, 3.2 cos, 3.2).
M_EXPR = sp.Matrix([[R(32, 5), R(16, 5) * sp.cos(q2 - q1)],
                    [R(16, 5) * sp.cos(q2 - q1), R(16, 5)]])
# An estimated Jacobian (absolute angles, lengths 0.9 and 0.7); det = 0.63 sin(q1 - q2).
JHAT = sp.Matrix([[R(9, 10) * sp.cos(q1), R(7, 10) * sp.cos(q2)],
                  [-R(9, 10) * sp.sin(q1), -R(7, 10) * sp.sin(q2)]])
JHAT_INV = JHAT.adjugate() / JHAT.det()
RATIONAL_EXPR = sp.Matrix([[1 / (2 + sp.sin(q1)), q1 * q2 / (1 + q2**2)],
                           [q1 * q2 / (1 + q2**2), sp.cos(q1) ** 2 + q2**2 / (1 + q1**2)]])
PAPER_BOX = Box([0.2, -0.3], [1.6, 0.9])
NONSINGULAR_BOX = Box([0.8, -0.3], [1.6, 0.5])  # q1 - q2 >= 0.3: det(Jhat) bounded away


def sup_M_closed_form(cos_abs_max: float) -> float:
    """lambda_max of M is 4.8 + sqrt(1.6^2 + 3.2^2 cos^2(q2 - q1)) (2x2 eigenvalues)."""
    return 4.8 + math.sqrt(1.6**2 + 3.2**2 * cos_abs_max**2)


@pytest.fixture(scope="module")
def fn_M():
    return SymmetricMatrixFunction(M_EXPR, Q)


@pytest.fixture(scope="module")
def fn_Jinv():
    return SymmetricMatrixFunction(norm_embedding(JHAT_INV), Q)


@pytest.fixture(scope="module")
def fn_rational():
    return SymmetricMatrixFunction(RATIONAL_EXPR, Q)


def dense_sample(box: Box, n_grid: int = 21, n_random: int = 300, seed: int = 0):
    """Grid (with the vertices and edges) plus random points of a box."""
    axes = [np.linspace(a, b, n_grid) for a, b in zip(box.lower, box.upper)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, box.dim)
    return np.vstack([grid, box.sample(n_random, np.random.default_rng(seed))])


def sub_box(base: Box, fx, fy, wx, wy) -> Box:
    lo = base.lower + np.array([fx, fy]) * base.widths
    hi = np.minimum(lo + np.array([wx, wy]) * base.widths, base.upper)
    return Box(lo, hi)


fractions = st.floats(0.0, 1.0)
width_fractions = st.floats(1e-6, 1.0)


# ----------------------------------------------------------------------------- boxes
class TestBoxes:
    def test_ball_contains_end_points(self):
        box = Box([0.1, -1e-300, 3.0], [0.30000000000000004, 2.5e-300, 3.0])
        for ball, lo, hi in zip(box.arb(), box.lower, box.upper):
            assert ball.contains(arb(lo)) and ball.contains(arb(hi))

    def test_split_bisects_widest_relative_dimension(self):
        box = Box([0.0, 0.0], [1.0, 10.0])
        a, b = box.split()
        assert a.upper[1] == 5.0 and b.lower[1] == 5.0
        a, b = box.split(scale=[0.1, 10.0])
        assert a.upper[0] == 0.5 and b.lower[0] == 0.5

    def test_vertices_and_contains(self):
        box = Box([0.0, 1.0], [2.0, 3.0])
        assert box.vertices().shape == (4, 2)
        assert box.contains([2.0, 1.0]) and not box.contains([2.0000001, 1.0])

    def test_invalid_box_is_rejected(self):
        with pytest.raises(ValueError, match="lower must be <= upper"):
            Box([1.0], [0.0])

    def test_region_classification_is_rigorous(self):
        region = Region(Box([0.0, 0.0], [1.0, 1.0]), Q,
                        (half_space(Q, (1, -1), R(1, 10)),))
        assert region.classify(Box([0.5, 0.0], [1.0, 0.3])) is Classification.INSIDE
        assert region.classify(Box([0.0, 0.5], [0.3, 1.0])) is Classification.OUTSIDE
        assert region.classify(Box([0.0, 0.0], [1.0, 1.0])) is Classification.BOUNDARY
        assert region.contains_point([0.7, 0.5])
        # The float 0.6 is 0.59999999999999997779...: the exact q1 - q2 is just below 1/10.
        assert region.contains_point([0.6, 0.5]) is bool(
            sp.Rational(0.6) - sp.Rational(0.5) >= R(1, 10)) is False
        assert not region.contains_point([0.5, 0.45])

    def test_determinant_constraint(self):
        det2 = JHAT.det() ** 2 - R(1, 100)
        region = Region(PAPER_BOX, Q, (det2,))
        # (A box symmetric about q1 = q2 gives det a ball centred exactly at 0, which
        # python-flint 0.9 squares to NaN -- sound but undecided; see the Abs form below.)
        assert region.classify(Box([0.6, 0.605], [0.61, 0.615])) is Classification.OUTSIDE
        near_singular = Box([0.6, 0.6], [0.61, 0.61])
        abs_region = Region(PAPER_BOX, Q, (sp.Abs(JHAT.det()) - R(1, 10),))
        assert abs_region.classify(near_singular) is Classification.OUTSIDE
        assert region.classify(Box([1.5, -0.3], [1.6, -0.2])) is Classification.INSIDE


# ----------------------------------------------------------------------------- linalg
class TestRigorousLinalg:
    def test_pivots_of_known_matrix(self):
        piv = ldl_pivots([[4, 2, 0], [2, 5, 3], [0, 3, 6]])
        for ball, exact in zip(piv, (Fraction(4), Fraction(4), Fraction(15, 4))):
            assert ball.contains(arb(exact.numerator) / exact.denominator)

    @pytest.mark.parametrize("matrix, expected", [
        ([[4, 2], [2, 3]], True),
        ([[1, 2], [2, 1]], False),                        # indefinite
        ([[-1, 0], [0, 5]], False),                       # a negative diagonal entry
        ([[arb(0, 1e-3), 0], [0, 1]], None),              # straddles singular
        ([[arb(2, 0.5), arb(0, 0.1)], [arb(0, 0.1), arb(1, 0.5)]], True),
        ([[1, arb(1, 0.5)], [arb(1, 0.5), 1]], None),
        ([[1, arb(3, 0.5)], [arb(3, 0.5), 1]], False),    # every member indefinite
    ])
    def test_positive_definite_decisions(self, matrix, expected):
        assert is_positive_definite(matrix) is expected

    @settings(derandomize=True, max_examples=60, deadline=None)
    @given(n=st.integers(1, 6), seed=st.integers(0, 10**6), scale=st.sampled_from(
        [1e-8, 1.0, 1e6]))
    def test_lambda_bounds_on_point_matrices(self, n, seed, scale):
        rng = np.random.default_rng(seed)
        A = rng.standard_normal((n, n)) * scale
        A = A + A.T
        ev = np.linalg.eigvalsh(A)
        up, lo = lambda_max_upper(A), lambda_min_lower(A)
        norm = max(abs(ev[0]), abs(ev[-1]))
        assert ev[-1] <= up <= ev[-1] + 1e-9 * norm
        assert ev[0] - 1e-9 * norm <= lo <= ev[0]

    @settings(derandomize=True, max_examples=30, deadline=None)
    @given(seed=st.integers(0, 10**6), rad=st.floats(1e-6, 0.5))
    def test_lambda_max_bounds_every_member(self, seed, rad):
        rng = np.random.default_rng(seed)
        n = 3
        A = rng.standard_normal((n, n))
        A = A + A.T
        balls = [[arb(A[i, j], rad) for j in range(n)] for i in range(n)]
        up = lambda_max_upper(balls)
        for _ in range(50):
            E = rng.uniform(-rad, rad, (n, n))
            E = np.triu(E) + np.triu(E, 1).T
            assert np.linalg.eigvalsh(A + E)[-1] <= up

    def test_matrix_norm(self):
        A = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
        up = matrix_norm_upper(A.tolist())
        assert np.linalg.norm(A, 2) <= up <= np.linalg.norm(A, 2) * (1 + 1e-12)
        assert matrix_norm_upper([[3.0, 4.0]]) >= 5.0

    def test_non_finite_ball_gives_no_bound(self):
        assert lambda_max_upper([[arb(1), arb("nan")], [arb("nan"), arb(1)]]) == math.inf

    def test_exact_ldl_by_a_hair(self):
        hair = Fraction(1, 10**40)
        assert exact_positive_definite([[1, 1], [1, 1 + hair]]) is True
        assert exact_positive_definite([[1, 1], [1, 1]]) is False
        assert exact_positive_definite([[1, 1], [1, 1 - hair]]) is False
        hilbert = [[Fraction(1, i + j + 1) for j in range(8)] for i in range(8)]
        assert exact_positive_definite(hilbert) is True
        with pytest.raises(ValueError, match="not symmetric"):
            exact_positive_definite([[1, 0], [1, 1]])

    def test_outward_rounding(self):
        third = arb(1) / 3
        assert arb(float_upper(third)) >= third and arb(float_lower(third)) <= third
        assert float_lower(third) < float_upper(third)


# ----------------------------------------------------------------------------- enclosures
class TestEnclosure:
    @settings(derandomize=True, max_examples=40, deadline=None)
    @given(fx=fractions, fy=fractions, wx=width_fractions, wy=width_fractions)
    def test_lambda_max_upper_dominates_samples(self, fn_M, fn_Jinv, fn_rational,
                                                fx, fy, wx, wy):
        for fn, base in ((fn_M, PAPER_BOX), (fn_Jinv, NONSINGULAR_BOX),
                         (fn_rational, PAPER_BOX)):
            box = sub_box(base, fx, fy, wx, wy)
            Z = dense_sample(box)
            assert np.max(fn.lambda_max_values(Z)) <= fn.lambda_max_upper(box)
            assert np.min(fn.lambda_min_values(Z)) >= fn.lambda_min_lower(box)

    def test_norm_embedding_is_the_spectral_norm(self, fn_Jinv):
        z = np.array([1.2, 0.1])
        J = np.array(sp.lambdify(Q, JHAT_INV)(*z), dtype=float)
        assert fn_Jinv.lambda_max_values(z[None])[0] == pytest.approx(np.linalg.norm(J, 2))
        pb = fn_Jinv.lambda_max_at(z)
        assert pb.lower <= np.linalg.norm(J, 2) <= pb.upper
        assert pb.upper - pb.lower < 1e-12

    def test_taylor_form_converges_quadratically(self, fn_M):
        centre = np.array([0.7, 0.45])

        def overestimate(w):
            box = Box(centre - w / 2, centre + w / 2)
            true = np.max(fn_M.lambda_max_values(dense_sample(box, n_grid=41)))
            return (fn_M.lambda_max_upper(box) - true) / true

        # On wide boxes the naive (first-order) bound wins; below ~0.02 rad the Taylor form
        # does and the overestimate falls ~4x per halving.
        over = [overestimate(w) for w in (0.02, 0.01, 0.005)]
        assert all(o >= 0 for o in over)
        assert over[0] / over[1] > 3 and over[1] / over[2] > 3
        assert overestimate(1e-2) < 1e-3

    def test_pole_gives_no_finite_box_bound(self):
        fn = SymmetricMatrixFunction(sp.Matrix([[1 / sp.sin(q1 - q2)]]), Q)
        assert fn.lambda_max_upper(Box([0.0, 0.0], [0.1, 0.1])) == math.inf
        assert math.isfinite(fn.lambda_max_upper(Box([0.5, 0.0], [0.6, 0.1])))

    def test_asymmetric_matrix_is_rejected(self):
        with pytest.raises(ValueError, match="S\\[1,0\\]"):
            SymmetricMatrixFunction(sp.Matrix([[1, q1], [q2, 1]]), Q)


# ----------------------------------------------------------------------------- ratio
class TanhShaping:
    """sigma = tanh: odd, increasing, secant tanh(x)/x decreasing in |x| (1 at 0)."""

    def ball(self, x):
        return x.tanh()

    def secant_ball(self, x):
        hi = x.abs_upper()
        lo = x.abs_lower()
        at_hi = hi.tanh() / hi if hi > 0 else arb(1)
        at_lo = lo.tanh() / lo if lo > 0 else arb(1)
        return arb.union(at_hi, at_lo)

    def values(self, x):
        return np.tanh(x)


A_RATIO = R(1, 2)


@pytest.fixture(scope="module")
def fn_secant():
    return RatioFunction([sp.sin(q1) - sp.sin(A_RATIO)], [q1 - A_RATIO], (q1,), [A_RATIO])


class TestShapingJet:
    @pytest.mark.parametrize("shape", ["saturation", "tanh", "sine"])
    def test_jet_encloses_value_slope_and_curvature(self, shape):
        s = ShapingFunction(shape, (3.0,), (0.4,), (1.0,))
        h = 1e-4
        for lo, hi in [(-0.3, 0.35), (0.1, 0.2), (0.5, 0.9), (-2.0, -0.41)]:
            jet = s.jet_ball(0, arb.union(arb(lo), arb(hi)))
            x = np.linspace(lo + h, hi - h, 101)
            val = s.values(x[None])[0]
            slope = (s.values(x[None] + h)[0] - s.values(x[None] - h)[0]) / (2 * h)
            curv = (s.values(x[None] + h)[0] - 2 * val + s.values(x[None] - h)[0]) / h**2
            for ball, sample, tol in zip(jet, (val, slope, curv), (1e-12, 1e-6, 1e-3)):
                assert float(ball.lower()) - tol <= sample.min()
                assert sample.max() <= float(ball.upper()) + tol

    @pytest.mark.parametrize("shape", ["saturation", "sine"])
    def test_no_jet_across_the_ends_of_the_zone(self, shape):
        s = ShapingFunction(shape, (3.0,), (0.4,), (1.0,))
        assert s.jet_ball(0, arb.union(arb(0.3), arb(0.5))) is None
        assert s.jet_ball(0, arb.union(arb(-0.5), arb(-0.39))) is None


class TestRatio:
    @settings(derandomize=True, max_examples=40, deadline=None)
    @given(left=st.floats(1e-6, 0.5), right=st.floats(1e-6, 0.5))
    def test_mean_value_bound_is_max_abs_cos(self, fn_secant, left, right):
        box = Box([0.5 - left], [0.5 + right])          # contains the 0/0 point a = 1/2
        q = dense_sample(box, n_grid=401)[:, 0]
        q = q[q != 0.5]
        # (sin q - sin a)/(q - a) without cancellation: cos((q+a)/2) sinc((q-a)/2)
        secant = np.abs(np.cos((q + 0.5) / 2) * np.sinc((q - 0.5) / (2 * np.pi)))
        up = fn_secant.ratio_upper(box)
        max_cos = math.cos(box.lower[0])                 # |cos| is largest at the left end
        # (the ball of a float box is wider by Arb's 30-bit radius rounding: ~1e-9)
        assert np.max(secant) <= up <= max_cos * (1 + 1e-8)

    def test_direct_form_away_from_singularity(self, fn_secant):
        box = Box([1.0], [1.5])
        up = fn_secant.ratio_upper(box)
        Z = dense_sample(box, n_grid=401)
        assert np.max(fn_secant.ratio_values(Z)) <= up < math.inf

    def test_shaped_ratio_dominates_samples(self):
        fn = RatioFunction([sp.sin(q1) - sp.sin(A_RATIO), q2], [q1 - A_RATIO, 2 * q2], Q,
                           [A_RATIO, 0], sigma=TanhShaping())
        region = Region(Box([0.0, -0.4], [1.0, 0.6]), Q)
        res = sup_ratio(fn, region, rel_tol=1e-2, box_budget=3000)
        Z = dense_sample(region.box, n_grid=101)
        sample_max = np.nanmax(fn.ratio_values(Z))
        assert res.upper is not None and sample_max <= res.upper
        assert res.lower <= sample_max * (1 + 1e-9) and res.lower_rigorous

    def test_sup_ratio_converges(self, fn_secant):
        region = Region(Box([0.0], [1.0]), (q1,))
        res = sup_ratio(fn_secant, region)
        exact = math.sin(0.5) / 0.5                      # the secant slope from q1 = 0
        assert res.converged and res.upper >= exact >= res.lower
        assert res.gap <= 1e-3

    def test_taylor_form_dominates_a_dense_sample(self):
        # A 2-D ratio whose numerator oscillates inside each box (no vertex or centre sees
        # its peaks), with the shaping of mu_bar's kind.
        tanh = ShapingFunction("tanh", (2.0, 2.0), (0.3, 0.3), (1.0, 1.0))
        fn = RatioFunction([sp.sin(7 * q1) * sp.cos(5 * q2) - sp.sin(R(7, 2)) * sp.cos(R(5, 2)),
                            q1 * q2 - R(1, 4)],
                           [q1 - A_RATIO, q2 - A_RATIO], Q, [A_RATIO, A_RATIO],
                           sigma=[_AxisShaping(tanh, 0), _AxisShaping(tanh, 1)])
        for lo, hi in [([0.9, -0.4], [1.3, 0.1]), ([0.55, 0.6], [0.62, 0.7]),
                       ([-0.5, 0.9], [-0.3, 1.0]), ([0.4, 0.4], [0.7, 0.7])]:
            box = Box(lo, hi)
            up = fn.taylor_upper(box)
            assert up == math.inf or np.nanmax(fn.ratio_values(dense_sample(box, 201))) <= up
        assert math.isfinite(fn.taylor_upper(Box([0.55, 0.6], [0.62, 0.7])))

    def test_taylor_form_is_second_order(self):
        # sup of r = ||(sin q1 - sin a, q2)|| / ||(q1 - a, q2)|| on boxes of width w about
        # an interior point: the direct form overshoots by O(w), the Taylor form by O(w^2).
        fn = RatioFunction([sp.sin(q1) - sp.sin(A_RATIO), q2 * (2 + sp.cos(q1))],
                           [q1 - A_RATIO, q2], Q, [A_RATIO, 0])
        c = np.array([1.3, 0.4])
        excess = {"direct": [], "taylor": []}
        for w in (0.04, 0.02, 0.01):
            box = Box(c - w / 2, c + w / 2)
            top = np.nanmax(fn.ratio_values(dense_sample(box, 101)))
            excess["direct"].append(fn._direct(box.arb())[1] - top)
            excess["taylor"].append(fn.taylor_upper(box) - top)
        assert all(e >= 0 for e in excess["direct"] + excess["taylor"])
        d, t = excess["direct"], excess["taylor"]
        assert d[1] / d[0] > 0.4 and d[2] / d[1] > 0.4        # halves: first order
        assert t[1] / t[0] < 0.3 and t[2] / t[1] < 0.3        # quarters: second order
        assert t[2] < d[2] / 10

    def test_taylor_form_gives_way_across_a_kink_and_near_z_e(self):
        sat = ShapingFunction("saturation", (1.0,), (0.2,), (1.0,))
        fn = RatioFunction([sp.sin(q1) - sp.sin(A_RATIO)], [q1 - A_RATIO], (q1,), [A_RATIO],
                           sigma=_AxisShaping(sat, 0))
        assert fn.taylor_upper(Box([0.6], [0.8])) == math.inf      # q1 - a = 0.2 inside
        assert math.isfinite(fn.taylor_upper(Box([0.8], [0.9])))   # wholly flat
        assert math.isfinite(fn.taylor_upper(Box([0.6], [0.65])))   # wholly linear
        assert fn.taylor_upper(Box([0.45], [0.55])) == math.inf    # about z_e: (b)'s job
        assert math.isfinite(fn.ratio_upper(Box([0.45], [0.55])))

    def test_nonzero_numerator_at_singular_point_is_rejected(self):
        with pytest.raises(ValueError, match="N\\(z_e\\) is not 0"):
            RatioFunction([sp.cos(q1)], [q1], (q1,), [0], sigma=IdentityShaping())


# ----------------------------------------------------------------------------- maximize
class TestMaximize:
    def test_lambda_max_M_on_paper_box(self, fn_M):
        res = sup_lambda_max(fn_M, Region(PAPER_BOX, Q))
        exact = sup_M_closed_form(1.0)                   # q1 = q2 lies in the box
        assert res.converged and res.upper >= exact >= res.lower
        assert res.gap <= 1e-3 and res.lower_rigorous
        assert Region(PAPER_BOX, Q).contains_point(res.witness)

    def test_half_space_region(self, fn_M):
        region = Region(PAPER_BOX, Q, (half_space(Q, (1, -1), R(1, 10)),))
        res = sup_lambda_max(fn_M, region)
        exact = sup_M_closed_form(math.cos(0.1))         # |q2 - q1| >= 0.1 in the region
        assert res.converged and res.upper >= exact >= res.lower
        assert res.gap <= 1e-3 and region.contains_point(res.witness)

    def test_lambda_min_M(self, fn_M):
        res = inf_lambda_min(fn_M, Region(PAPER_BOX, Q))
        exact = 4.8 - math.sqrt(1.6**2 + 3.2**2)
        assert res.converged and res.lower <= exact <= res.upper

    def test_norm_Jhat_inv(self, fn_Jinv):
        region = Region(PAPER_BOX, Q, (half_space(Q, (1, -1), R(3, 10)),))
        res = sup_lambda_max(fn_Jinv, region)
        Z = dense_sample(PAPER_BOX, n_grid=201)
        Z = Z[region.feasible_mask(Z)]
        assert res.converged and np.max(fn_Jinv.lambda_max_values(Z)) <= res.upper
        assert res.gap <= 1e-3

    def test_pole_outside_region_gives_finite_bound(self):
        fn = SymmetricMatrixFunction(sp.Matrix([[1 / sp.sin(q1 - q2)]]), Q)
        region = Region(Box([0.0, 0.0], [1.0, 1.0]), Q, (half_space(Q, (1, -1), R(1, 10)),))
        res = sup_lambda_max(fn, region, rel_tol=1e-2, box_budget=3000)
        Z = dense_sample(region.box, n_grid=201)
        Z = Z[region.feasible_mask(Z)]
        assert res.upper is not None and np.max(fn.lambda_max_values(Z)) <= res.upper
        assert res.upper >= 1 / math.sin(0.1) >= res.lower

    def test_pole_inside_region_gives_no_finite_bound(self):
        fn = SymmetricMatrixFunction(sp.Matrix([[1 / sp.sin(q1 - q2)]]), Q)
        region = Region(Box([0.0, 0.0], [1.0, 1.0]), Q)
        res = sup_lambda_max(fn, region, box_budget=300)
        assert res.upper is None and not res.converged
        assert "no finite rigorous upper bound" in res.message

    def test_generic_maximize_with_sampling_only(self):
        # f(z) = -(z - 0.3)^2 with an interval-arithmetic bound written by hand.
        def bound(box):
            lo, hi = box.lower[0] - 0.3, box.upper[0] - 0.3
            return 0.0 if lo <= 0 <= hi else -min(lo * lo, hi * hi)

        res = maximize(bound, lambda Z: -(Z[:, 0] - 0.3) ** 2,
                       Region(Box([-1.0], [1.0]), (q1,)), abs_tol=1e-8)
        assert res.converged and res.upper == 0.0 and res.lower <= 0.0

    def test_empty_region(self, fn_M):
        region = Region(PAPER_BOX, Q, (q1 - 5,))
        res = sup_lambda_max(fn_M, region)
        assert res.upper == -math.inf and res.witness is None


class TestLocalRefine:
    def test_ipopt_reaches_the_ridge(self, fn_M):
        region = Region(PAPER_BOX, Q)
        z = local_maximize_lambda_max(fn_M.casadi, region, np.array([1.0, 0.2]))
        assert region.contains_point(z)
        assert fn_M.lambda_max_values(z[None])[0] == pytest.approx(
            sup_M_closed_form(1.0), rel=1e-8)

    def test_respects_constraints(self, fn_M):
        region = Region(PAPER_BOX, Q, (half_space(Q, (1, -1), R(1, 10)),))
        refine = LambdaMaxRefiner(fn_M.casadi, region)
        z = refine(np.array([1.2, 0.5]))
        assert region.contains_point(z)
        assert fn_M.lambda_max_values(z[None])[0] == pytest.approx(
            sup_M_closed_form(math.cos(0.1)), rel=1e-6)

    def test_failure_falls_back_to_start(self):
        fn = SymmetricMatrixFunction(sp.Matrix([[sp.log(q1)]]), (q1,))
        region = Region(Box([-1.0], [1.0]), (q1,))
        z0 = np.array([-0.5])                            # log of a negative: NaN start
        assert np.array_equal(LambdaMaxRefiner(fn.casadi, region)(z0), z0)
