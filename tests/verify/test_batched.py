"""Batched interval enclosures (rnpid_verify.verify.batched) and the interval functions and
code generation they are built on (rnpid_verify.verify.interval, derivations.codegen).

Every enclosure is checked against python-flint's ``arb`` at high precision (an independent
rigorous reference), every box bound against a dense float sample and against the ball
bound ``SymmetricMatrixFunction.lambda_max_upper`` of the same box (STYLE.md, pattern 7).
"""

from __future__ import annotations

import math
from fractions import Fraction

import flint
import numpy as np
import pytest
import sympy as sp
from flint import arb

from rnpid_verify.derivations.codegen import to_arb, to_intervals, to_numpy
from rnpid_verify.derivations.model import build_model
from rnpid_verify.derivations.quantities import bound_quantities
from rnpid_verify.verify.batched import BatchedBound, lambda_max_upper_batch
from rnpid_verify.verify.boxes import Box, Classification, Region
from rnpid_verify.verify.branch_and_bound import inf_lambda_min, maximize, sup_lambda_max
from rnpid_verify.verify.enclosure import SymmetricMatrixFunction, norm_embedding
from rnpid_verify.verify.interval import PROVED_FUNCTIONS, TRIG_MAX_ARG, Interval
from rnpid_verify.verify.rigorous_linalg import exact_positive_definite
from rnpid_verify.verify.workspace import workspace_region

q1, q2, q3 = sp.symbols("q1 q2 q3", real=True)
R = sp.Rational


@pytest.fixture
def precise():
    """arb at 256 bits: its balls are then far narrower than any float interval."""
    old = flint.ctx.prec
    flint.ctx.prec = 256
    try:
        yield
    finally:
        flint.ctx.prec = old


def _assert_holds(iv: Interval, i: int, y: arb, what: str,
                  bounds: tuple[float, float] = (-math.inf, math.inf)) -> None:
    """The exact value (the ball ``y``) lies in interval ``i`` of ``iv``. ``bounds`` is the
    function's range: an end point on it holds every value (cos 1e-300 is below 1 by less
    than any ball can resolve)."""
    lo, hi = float(iv.lo[i]), float(iv.hi[i])
    assert not (math.isnan(lo) or math.isnan(hi)), f"{what}: NaN for a defined value"
    assert lo <= bounds[0] or arb(lo) <= y, f"{what}: lower end {lo!r} above {y}"
    assert hi >= bounds[1] or y <= arb(hi), f"{what}: upper end {hi!r} below {y}"


def _log_uniform(rng, lo: float, hi: float, n: int) -> np.ndarray:
    return np.exp(rng.uniform(math.log(lo), math.log(hi), n))


def _trig_arguments(rng) -> np.ndarray:
    """Points of every kind: moderate, tiny, large (up to and beyond TRIG_MAX_ARG) and
    within a hair of the extrema and zeros k pi / 2 of sin and cos."""
    n = 400
    sign = rng.choice([-1.0, 1.0], n)
    k = rng.integers(-2000, 2000, n)
    near = k * (np.pi / 2) + sign * _log_uniform(rng, 1e-17, 1e-3, n)
    return np.concatenate([
        rng.uniform(-10, 10, n),
        sign * _log_uniform(rng, 1e-300, 1.0, n),
        sign * _log_uniform(rng, 1.0, TRIG_MAX_ARG, n),
        sign[: n // 4] * _log_uniform(rng, TRIG_MAX_ARG, 1e300, n // 4),
        near,
    ])


def _intervals_from(rng, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Intervals [x, x + w] of widths from 1e-16 relative to beyond a period, and intervals
    centred on the points (so that those near extrema straddle them)."""
    w = np.abs(x) * _log_uniform(rng, 1e-16, 1e-3, x.size) + _log_uniform(rng, 1e-16, 20,
                                                                          x.size)
    centred = rng.random(x.size) < 0.5
    lo = np.where(centred, x - w / 2, x)
    hi = np.where(centred, x + w / 2, x + w)
    return lo, np.maximum(hi, lo)


# --------------------------------------------------------------------- interval functions
FUNCTIONS = {  # interval function, arb function, range of the function
    "sin": (Interval.sin, arb.sin, (-1.0, 1.0)),
    "cos": (Interval.cos, arb.cos, (-1.0, 1.0)),
    "tan": (Interval.tan, arb.tan, (-math.inf, math.inf)),
    "exp": (Interval.exp, arb.exp, (0.0, math.inf)),
    "log": (Interval.log, arb.log, (-math.inf, math.inf)),
    "atan": (Interval.atan, arb.atan, (-math.inf, math.inf)),
    "tanh": (Interval.tanh, arb.tanh, (-1.0, 1.0)),
    "sinh": (Interval.sinh, arb.sinh, (-math.inf, math.inf)),
    "cosh": (Interval.cosh, arb.cosh, (1.0, math.inf)),
}


def _arguments(name: str, rng) -> np.ndarray:
    if name in ("sin", "cos"):
        return _trig_arguments(rng)
    if name == "tan":  # the poles (k + 1/2) pi and their neighbourhoods too
        t = _trig_arguments(rng)
        return np.concatenate([t, t + np.pi / 2])
    if name == "exp":
        return np.concatenate([rng.uniform(-760, 720, 1500), rng.uniform(-1, 1, 500)])
    if name == "log":
        return np.concatenate([_log_uniform(rng, 1e-320, 1e300, 1500),
                               rng.uniform(0.5, 2.0, 500)])
    if name in ("sinh", "cosh"):
        return np.concatenate([rng.uniform(-720, 720, 1500), rng.uniform(-1, 1, 500)])
    return np.concatenate([rng.uniform(-30, 30, 1000),
                           rng.choice([-1, 1], 1000) * _log_uniform(rng, 1e-300, 1e300, 1000)])


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_elementary_functions_enclose_arb_at_points(name, precise):
    f_iv, f_arb, bounds = FUNCTIONS[name]
    x = _arguments(name, np.random.default_rng(7))
    out = f_iv(Interval(x))
    for i, xi in enumerate(x):
        _assert_holds(out, i, f_arb(arb(float(xi))), f"{name}({xi!r})", bounds)


def test_sin_cos_tan_never_call_libm(monkeypatch, precise):
    """Their enclosures are proved from + - * and rounding alone (interval module notes):
    with NumPy's sin, cos and tan gone they still enclose arb's values."""
    def gone(*args, **kwargs):
        raise AssertionError("libm called")

    x = np.concatenate([np.linspace(-7, 7, 301), [0.0, 1e-300, 2.0**19 + 0.3]])
    ref = {"sin": [arb(float(v)).sin() for v in x], "cos": [arb(float(v)).cos() for v in x],
           "tan": [arb(float(v)).tan() for v in x]}
    for name in ("sin", "cos", "tan"):
        monkeypatch.setattr(np, name, gone)
    for name in ("sin", "cos", "tan"):
        out = FUNCTIONS[name][0](Interval(x))
        for i, y in enumerate(ref[name]):
            _assert_holds(out, i, y, f"{name}({x[i]!r})", FUNCTIONS[name][2])


def test_proved_sin_and_cos_are_a_few_ulps_wide():
    """At joint angles the proved enclosures are a few ulps wide (about 3 typically, 16 at
    worst where |x - kπ/2| nears π/4: interval Horner rounds out at each step), relative to
    the value, or to the argument where the value is near 0 (x - kπ/2 is that exact)."""
    x = np.random.default_rng(3).uniform(-10, 10, 5000)
    for iv in (Interval(x).sin(), Interval(x).cos()):
        scale = np.maximum(np.abs(iv.hi), np.abs(x))
        ulps = (iv.hi - iv.lo) / np.spacing(scale)
        assert np.all(ulps <= 32) and np.median(ulps) <= 6


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_elementary_functions_enclose_arb_on_intervals(name, precise):
    """End points, interior points and (for sin/cos) every extremum inside the interval."""
    f_iv, f_arb, bounds = FUNCTIONS[name]
    rng = np.random.default_rng(11)
    x = _arguments(name, rng)
    lo, hi = _intervals_from(rng, x)
    if name == "log":
        lo = np.maximum(lo, 0.0)
    out = f_iv(Interval(lo, hi))
    frac = rng.random((x.size, 3))
    for i in range(x.size):
        pts = [lo[i], hi[i]] + [lo[i] + f * (hi[i] - lo[i]) for f in frac[i]]
        for p in pts:
            p = float(min(max(p, lo[i]), hi[i]))
            if name == "log" and p == 0.0:
                continue
            _assert_holds(out, i, f_arb(arb(p)), f"{name} on [{lo[i]!r}, {hi[i]!r}] at {p!r}",
                          bounds)


@pytest.mark.parametrize("name, x_max, x_min", [("sin", 0.5, -0.5), ("cos", 0.0, 1.0)])
def test_sin_cos_reach_one_where_an_extremum_is_inside(name, x_max, x_min, precise):
    """If x_max + 2k pi (in units of pi) lies in [lo, hi] (decided in arb), the upper end
    is 1; likewise -1 for a minimum."""
    f_iv = FUNCTIONS[name][0]
    rng = np.random.default_rng(3)
    k = rng.integers(-10**5, 10**5, 3000)
    centre = (x_max + 2 * k) * np.pi
    off = rng.choice([-1, 1], k.size) * _log_uniform(rng, 1e-18, 1e-6, k.size)
    lo = centre + np.minimum(off, 0) - _log_uniform(rng, 1e-18, 1e-9, k.size)
    hi = centre + np.maximum(off, 0) + _log_uniform(rng, 1e-18, 1e-9, k.size)
    out = f_iv(Interval(lo, hi))
    pi = arb.pi()
    for i in range(k.size):
        for x0, edge in ((x_max, 1.0), (x_min, -1.0)):
            kk = math.floor((lo[i] / math.pi - x0) / 2)
            for j in (kk - 1, kk, kk + 1, kk + 2):
                e = (x0 + 2 * j) * pi
                if arb(float(lo[i])) <= e <= arb(float(hi[i])):
                    end = out.hi[i] if edge > 0 else out.lo[i]
                    assert end == edge, f"{name} on [{lo[i]!r}, {hi[i]!r}] misses {edge}"


def test_wide_and_huge_arguments_give_the_whole_range():
    wide = Interval(np.array([0.0, -1e7, 1e300, -np.inf]), np.array([7.0, -1e7, 1e300, 0.0]))
    for f in (Interval.sin, Interval.cos):
        r = f(wide)
        assert np.all(r.lo == -1.0) and np.all(r.hi == 1.0)
    t = Interval(np.array([1.0, 1e7]), np.array([2.0, 1e7])).tan()
    assert np.all(t.lo == -np.inf) and np.all(t.hi == np.inf)


def test_nan_arguments_stay_unknown():
    x = Interval(np.array([np.nan, 0.0]), np.array([1.0, np.nan]))
    for name, (f_iv, _, _) in FUNCTIONS.items():
        r = f_iv(x)
        assert np.all(np.isnan(r.lo) | np.isnan(r.hi)), name


@pytest.mark.parametrize("k", [-4, -3, -2, -1, 0, 1, 2, 3, 4, 5, 7])
def test_integer_powers_enclose_every_member(k, precise):
    rng = np.random.default_rng(k + 100)
    a = rng.standard_normal(600) * _log_uniform(rng, 1e-3, 1e3, 600)
    lo = a - _log_uniform(rng, 1e-16, 10, 600) * rng.random(600)
    hi = a + _log_uniform(rng, 1e-16, 10, 600) * rng.random(600)
    out = Interval(lo, hi).ipow(k)
    for i in range(a.size):
        for p in (lo[i], hi[i], a[i], lo[i] + 0.3 * (hi[i] - lo[i])):
            if k < 0 and p == 0.0:
                continue
            _assert_holds(out, i, arb(float(p)) ** k, f"[{lo[i]!r}, {hi[i]!r}]**{k} at {p!r}")


def test_even_power_through_zero_is_non_negative_and_tight():
    r = Interval(np.array([-2.0, -3.0]), np.array([1.0, 0.5])).ipow(4)
    assert np.all(r.lo == 0.0)
    assert np.all(r.hi >= [16.0, 81.0]) and np.all(r.hi <= [16.0 * (1 + 1e-14), 81.0 * (1 + 1e-14)])
    inv = Interval(-2.0, 1.0).ipow(-2)
    assert float(inv.lo) <= 0.25 and float(inv.lo) > 0.24 and float(inv.hi) == math.inf


@pytest.mark.parametrize("p, q", [(1, 3), (-2, 7), (10**30 + 1, 3), (1, 10**40 + 7),
                                  (3, 4), (2**60 + 1, 1)])
def test_rational_constants_hold_their_exact_value(p, q):
    iv = Interval.rational(p, q)
    exact = Fraction(p, q)
    assert Fraction(float(iv.lo)) <= exact <= Fraction(float(iv.hi))
    assert float(iv.hi) <= np.nextafter(np.nextafter(float(iv.lo), np.inf), np.inf)
    if Fraction(float(exact)) == exact:
        assert float(iv.lo) == float(iv.hi) == float(exact)


@pytest.mark.parametrize("s", ["0.1", "1e-7", "123.456", "-2.3", "0.30000000000000004"])
def test_decimal_constants_hold_their_exact_value(s):
    iv = Interval.decimal(s)
    assert Fraction(float(iv.lo)) <= Fraction(s) <= Fraction(float(iv.hi))


def test_pi_is_enclosed(precise):
    iv = Interval.pi()
    assert arb(float(iv.lo)) < arb.pi() < arb(float(iv.hi))
    assert float(iv.hi) == np.nextafter(float(iv.lo), np.inf)


# ---------------------------------------------------------------------------- to_intervals
EXPRS = [
    R(9, 10) * sp.cos(q1) * sp.sin(q2) / sp.sin(q1 - q2),
    sp.Float("0.1") * q1**3 - R(1, 3) * q2**2 + sp.pi,
    sp.sqrt(2 + sp.sin(q1)) * sp.exp(-q2) + sp.log(3 + q1),
    sp.atan(q1 * q2) + sp.tanh(q2) - sp.cosh(q1) + sp.sinh(q2) + sp.tan(q1 / 3),
    1 / (1 + q1**2) ** 2 + (2 + sp.cos(q2)) ** R(3, 2) + sp.Abs(q1 - q2),
    sp.Integer(0),
]


def test_to_intervals_encloses_arb_over_boxes(precise):
    f_iv, f_arb = to_intervals((q1, q2), EXPRS), to_arb((q1, q2), EXPRS)
    rng = np.random.default_rng(5)
    lo = rng.uniform([0.6, -0.4], [1.4, 0.3], (300, 2))
    hi = lo + _log_uniform(rng, 1e-12, 0.2, 600).reshape(300, 2)
    out = f_iv(Interval(lo[:, 0], hi[:, 0]), Interval(lo[:, 1], hi[:, 1]))
    assert len(out) == len(EXPRS) and all(o.lo.shape == (300,) for o in out)
    for i in range(300):
        for f in (0.0, 1.0, 0.37):
            z = lo[i] + f * (hi[i] - lo[i])
            vals = f_arb(*(arb(float(v)) for v in z))
            for j, y in enumerate(vals):
                _assert_holds(out[j], i, y, f"expression {j} at {z}")


def test_to_intervals_refuses_what_it_cannot_enclose():
    with pytest.raises(ValueError, match="atan2"):
        to_intervals((q1, q2), [sp.atan2(q1, q2)])
    with pytest.raises(ValueError, match="Max"):
        to_intervals((q1, q2), [sp.Max(q1, q2)])


# -------------------------------------------------------------- batched lambda_max bounds
@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
@pytest.mark.parametrize("rad", [0.0, 1e-12, 1e-3, 0.3])
def test_batched_lambda_max_bounds_every_member_exactly(n, rad):
    """``t >= lambda_max(A)`` for sampled members A, proved by exact rational LDL^T of
    ``t' I - A`` with t' the float after t."""
    rng = np.random.default_rng(n * 1000 + int(rad * 1e6))
    B = 40
    mid = rng.standard_normal((B, n, n)) * _log_uniform(rng, 1e-6, 1e6, B)[:, None, None]
    mid = mid + np.swapaxes(mid, 1, 2)
    tri_idx = [(i, j) for i in range(n) for j in range(i + 1)]
    r = rad * np.abs(mid)
    tri = [Interval(mid[:, i, j] - r[:, i, j], mid[:, i, j] + r[:, i, j]) for i, j in tri_idx]
    t = lambda_max_upper_batch(tri, n)
    assert np.all(np.isfinite(t))
    for b in range(B):
        tp = Fraction(float(np.nextafter(t[b], np.inf)))
        for _ in range(3):
            A = [[Fraction(0)] * n for _ in range(n)]
            for (i, j), x in zip(tri_idx, tri):
                v = float(rng.uniform(x.lo[b], x.hi[b]))
                A[i][j] = A[j][i] = Fraction(v)
            shifted = [[(tp if i == j else 0) - A[i][j] for j in range(n)] for i in range(n)]
            assert exact_positive_definite(shifted), (n, rad, b)


def test_batched_lambda_max_of_point_matrices_is_tight():
    rng = np.random.default_rng(2)
    for n in (2, 3, 5):
        A = rng.standard_normal((200, n, n))
        A = A + np.swapaxes(A, 1, 2)
        tri = [Interval(A[:, i, j]) for i in range(n) for j in range(i + 1)]
        ev = np.linalg.eigvalsh(A)[:, -1]
        t = lambda_max_upper_batch(tri, n)
        assert np.all(t >= ev) and np.all(t - ev <= 1e-12 * np.max(np.abs(A), axis=(1, 2)))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_batched_lambda_max_of_unknown_entries_is_inf(bad):
    for n in (1, 2, 3):
        tri = [Interval(np.array([1.0, 1.0])) for _ in range(n * (n + 1) // 2)]
        tri[-1] = Interval(np.array([1.0, bad]), np.array([1.0, 2.0]))
        t = lambda_max_upper_batch(tri, n)
        assert np.isfinite(t[0]) and t[1] == np.inf


# ---------------------------------------------------------- the project's real functions
def _setup(config):
    model = build_model(config)
    quantities = bound_quantities(model)
    region = workspace_region(config, model, quantities)
    M, Jinv = model.M, quantities.Jhat_inv
    mixed = sp.Matrix(sp.BlockMatrix([[M, Jinv], [Jinv.T, M]]))  # a 4x4, not an embedding
    fns = {
        "sup_norm_Jhat_inv": SymmetricMatrixFunction(norm_embedding(Jinv), model.q),
        "sup_norm_Jhat_invT_M": SymmetricMatrixFunction(
            norm_embedding(quantities.Jhat_invT_M), model.q),
        "lambda_max_M": SymmetricMatrixFunction(M, model.q),
        "mixed_4x4": SymmetricMatrixFunction(mixed, model.q),
    }
    return region, fns


@pytest.fixture(scope="module")
def real_functions(paper_case1, certified_config):
    return {"paper_case1": _setup(paper_case1), "certified_two_link": _setup(certified_config)}


def _random_sub_boxes(box: Box, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    w = box.widths * _log_uniform(rng, 1e-4, 0.2, n)[:, None] * rng.uniform(0.5, 1, (n, 2))
    c = rng.uniform(box.lower + w / 2, box.upper - w / 2)
    return c - w / 2, c + w / 2


def _dense_max(fn: SymmetricMatrixFunction, L: np.ndarray, U: np.ndarray, rng) -> np.ndarray:
    N, d = L.shape
    grid = np.array(np.meshgrid(*[np.linspace(0, 1, 5)] * d)).reshape(d, -1).T  # corners too
    frac = np.vstack([grid, rng.random((24, d))])
    Z = L[:, None, :] + (U - L)[:, None, :] * frac[None, :, :]
    Z = np.minimum(np.maximum(Z, L[:, None, :]), U[:, None, :])
    return fn.lambda_max_values(Z.reshape(-1, d)).reshape(N, -1).max(axis=1)


CASES = [(c, f) for c in ("paper_case1", "certified_two_link")
         for f in ("sup_norm_Jhat_inv", "sup_norm_Jhat_invT_M", "lambda_max_M", "mixed_4x4")]


@pytest.mark.parametrize("case, name", CASES)
def test_batched_bound_dominates_the_sample_and_tracks_the_ball_bound(real_functions, case,
                                                                      name):
    region, fns = real_functions[case]
    fn = fns[name]
    bound = BatchedBound(fn)
    rng = np.random.default_rng(CASES.index((case, name)))
    L, U = _random_sub_boxes(region.box, 1500, rng)
    ub = bound.lambda_max_upper(L, U)
    sampled = _dense_max(fn, L, U, rng)
    finite = np.isfinite(sampled)
    assert np.all(ub[finite] >= sampled[finite])
    ball = np.array([fn.lambda_max_upper(Box(lo, hi)) for lo, hi in zip(L, U)])
    both = np.isfinite(ball) & np.isfinite(ub)
    # Where the ball bound is finite the batched one is too (up to rare wide boxes on a pole).
    assert np.mean(np.isfinite(ub[np.isfinite(ball)])) >= 0.99
    ratio = ub[both] / ball[both]
    assert np.all(ratio <= 1.05), f"worst ratio {ratio.max()}"
    assert np.median(ratio) <= 1.0 + 1e-9


@pytest.mark.parametrize("case", ["paper_case1", "certified_two_link"])
def test_batched_bound_dominates_proven_point_values(real_functions, case):
    """Against the ball Rayleigh quotient at points of the boxes (a rigorous lower bound of
    lambda_max there), including boxes of zero width."""
    region, fns = real_functions[case]
    rng = np.random.default_rng(4)
    for fn in fns.values():
        L, U = _random_sub_boxes(region.box, 60, rng)
        L = np.vstack([L, L[:20]])
        U = np.vstack([U, L[:20]])  # degenerate boxes: single points
        ub = BatchedBound(fn).lambda_max_upper(L, U)
        for i in range(L.shape[0]):
            for f in (0.0, 1.0, 0.5, 0.21):
                z = L[i] + f * (U[i] - L[i])
                assert ub[i] >= fn.lambda_max_at(z).lower


@pytest.mark.parametrize("case", ["paper_case1", "certified_two_link"])
def test_batched_lambda_min_lower_is_below_the_sample(real_functions, case):
    region, fns = real_functions[case]
    fn = fns["lambda_max_M"]
    rng = np.random.default_rng(8)
    L, U = _random_sub_boxes(region.box, 500, rng)
    lo = BatchedBound(fn).lambda_min_lower(L, U)
    N, d = L.shape
    Z = L[:, None, :] + (U - L)[:, None, :] * rng.random((N, 30, d))
    sampled = fn.lambda_min_values(Z.reshape(-1, d)).reshape(N, -1).min(axis=1)
    assert np.all(lo <= sampled)
    ball = np.array([fn.lambda_min_lower(Box(a, b)) for a, b in zip(L, U)])
    assert np.all(lo >= ball - 0.05 * np.abs(ball))


def test_one_box_and_many_boxes_agree(real_functions):
    region, fns = real_functions["certified_two_link"]
    bound = BatchedBound(fns["sup_norm_Jhat_invT_M"])
    L, U = _random_sub_boxes(region.box, 50, np.random.default_rng(0))
    many = bound.lambda_max_upper(L, U)
    one = np.array([bound.lambda_max_upper(L[i:i + 1], U[i:i + 1])[0] for i in range(50)])
    assert np.array_equal(many, one)


# ------------------------------------------------------------------ planted float failures
def test_cancellation_fools_float_arithmetic_but_not_the_batched_bound():
    """(q + 1e16)^2 - 1e32 - 2e16 q = q^2 exactly; in floats 1e16 + 1 rounds to 1e16, so at
    q = 1 round-to-nearest arithmetic says -2e16, far below the true maximum 1."""
    big = sp.Integer(10) ** 16
    expr = (q1 + big) ** 2 - big**2 - 2 * big * q1
    assert sp.expand(expr) == q1**2
    fn = SymmetricMatrixFunction(sp.Matrix([[expr]]), (q1,))
    L, U = np.array([[0.5]]), np.array([[1.0]])
    naive = float(np.max(to_numpy((q1,), expr)(np.linspace(0.5, 1.0, 101))))
    assert naive < 1.0  # the float evaluation misses the true maximum q^2 = 1
    assert BatchedBound(fn).lambda_max_upper(L, U)[0] >= 1.0


@pytest.mark.parametrize("n", [1, 2, 3])
def test_a_maximum_just_above_its_float_value_is_bounded(n):
    """lambda_max = 1/3 + q^2, largest (4/3) at q = ±1. float(1/3) lies below 1/3, and so
    does every float computation of the maximum from it; the bound holds 4/3 (n = 3 takes
    the LDL^T path)."""
    third = R(1, 3)
    S = sp.eye(n) * third
    S[0, 0] += q1**2
    fn = SymmetricMatrixFunction(S, (q1,))
    exact = Fraction(4, 3)
    float_max = float(np.max(fn.lambda_max_values(np.array([[1.0], [-1.0]]))))
    assert Fraction(float_max) < exact
    t = BatchedBound(fn).lambda_max_upper(np.array([[-1.0]]), np.array([[1.0]]))[0]
    assert Fraction(t) >= exact


# -------------------------------------------------------------------- unknown means inf
def test_nan_and_infinite_boxes_get_no_bound(real_functions):
    _, fns = real_functions["certified_two_link"]
    bound = BatchedBound(fns["sup_norm_Jhat_inv"])
    L = np.array([[0.7, 0.1], [np.nan, 0.1], [0.7, -np.inf], [0.7, 0.1]])
    U = np.array([[0.8, 0.2], [0.8, 0.2], [0.8, 0.2], [0.8, np.inf]])
    ub = bound.lambda_max_upper(L, U)
    assert np.isfinite(ub[0]) and np.all(ub[1:] == np.inf)
    assert np.all(bound.lambda_min_lower(L, U)[1:] == -np.inf)


@pytest.mark.parametrize("expr, lo, hi", [
    (1 / q1, -1.0, 1.0),                 # a pole in the box
    (q1**400, 1e3, 1e3 + 1),             # overflow of a power
    (sp.sqrt(q1), -1.0, 1.0),            # undefined on part of the box
    (sp.sqrt(q1), -2.0, -1.0),           # undefined on the whole box
    (q1**300 - (q1 + 1)**300, 1e3, 2e3),  # inf - inf inside the formula
    (sp.tan(q1), 1.0, 2.0),              # a pole of tan inside
])
def test_overflow_and_undefined_values_give_inf(expr, lo, hi):
    fn = SymmetricMatrixFunction(sp.Matrix([[expr, 0], [0, 1]]), (q1,))
    ub = BatchedBound(fn).lambda_max_upper(np.array([[lo]]), np.array([[hi]]))
    assert ub[0] == np.inf


@pytest.mark.parametrize("expr", [sp.exp(q1), sp.tanh(q1), sp.log(2 + q1), sp.atan(q1),
                                  (2 + q1) ** R(1, 3)])
def test_functions_without_a_proved_enclosure_are_left_to_ball_arithmetic(expr):
    """exp, tanh, log, atan and fractional powers rest on libm's documented accuracy in
    Interval, not on a proof: a certificate's function using one has no batched bound, and
    its search runs one box at a time in ball arithmetic, with the same answer."""
    fn = SymmetricMatrixFunction(sp.Matrix([[expr, 0], [0, sp.sin(q2)]]), (q1, q2))
    with pytest.raises(ValueError, match="proved"):
        BatchedBound(fn)
    assert fn.batched is None
    region = Region(Box([0.0, 0.0], [1.0, 1.0]), (q1, q2))
    res = sup_lambda_max(fn, region, local=False)
    exact = max(float(expr.subs(q1, 0)), float(expr.subs(q1, 1)), math.sin(1.0))
    assert res.converged and res.upper >= exact >= res.lower


def test_sin_and_cos_are_proved_rather_than_padded():
    assert {"sin", "cos", "tan", "sqrt"} <= PROVED_FUNCTIONS
    assert not {"exp", "log", "tanh", "atan", "sinh", "cosh"} & PROVED_FUNCTIONS


def test_misuse_is_refused(real_functions):
    _, fns = real_functions["certified_two_link"]
    bound = BatchedBound(fns["lambda_max_M"])
    with pytest.raises(ValueError, match="shape"):
        bound.lambda_max_upper(np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="lower must be <= upper"):
        bound.lambda_max_upper(np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]]))


def test_three_variables_and_a_6x6_embedding():
    """d = 3 (eight vertices) and a 3x3 matrix under the embedding (6x6, LDL^T path)."""
    A = sp.Matrix([[sp.cos(q1), sp.sin(q2) * q3, 1], [q1 * q2, sp.cos(q3), sp.sin(q1 + q3)],
                   [R(1, 3), q2**2, sp.sqrt(2 + q3)]])
    fn = SymmetricMatrixFunction(norm_embedding(A), (q1, q2, q3))
    rng = np.random.default_rng(9)
    c = rng.uniform(-1, 1, (400, 3))
    w = _log_uniform(rng, 1e-4, 0.3, 400)[:, None]
    L, U = c - w, c + w
    ub = BatchedBound(fn).lambda_max_upper(L, U)
    assert np.all(ub >= _dense_max(fn, L, U, rng))
    ball = np.array([fn.lambda_max_upper(Box(a, b)) for a, b in zip(L, U)])
    assert np.all(ub <= 1.05 * ball)


# ---------------------------------------------------------------------- branch and bound
@pytest.mark.parametrize("case", ["paper_case1", "certified_two_link"])
@pytest.mark.parametrize("name", ["sup_norm_Jhat_inv", "sup_norm_Jhat_invT_M", "mixed_4x4"])
def test_the_batched_search_matches_the_ball_search(real_functions, case, name):
    """sup_lambda_max and inf_lambda_min bound many boxes per call in float intervals by
    default; one box at a time in ball arithmetic they reach the same values, and both
    dominate a dense sample of Ω (whose slanted boundary the polytope bounds follow)."""
    region, fns = real_functions[case]
    fn = fns[name]
    rel_tol = 1e-3
    rng = np.random.default_rng(1)
    Z = region.box.sample(20000, rng)
    Z = Z[region.feasible_mask(Z)]
    for search, values, sign in ((sup_lambda_max, fn.lambda_max_values, 1),
                                 (inf_lambda_min, fn.lambda_min_values, -1)):
        ref = search(fn, region, rel_tol=rel_tol, local=False, batched=False)
        res = search(fn, region, rel_tol=rel_tol, local=False)
        proved = res.upper if sign > 0 else res.lower
        attained = res.lower if sign > 0 else res.upper
        assert res.converged and ref.converged
        assert sign * (proved - attained) >= 0
        assert sign * (proved - np.nanmax(sign * values(Z)) * sign) >= 0
        want = ref.upper if sign > 0 else ref.lower
        assert abs(proved - want) <= 2 * rel_tol * abs(want)


def test_polytope_bounds_hold_on_the_polytope_and_beat_the_whole_box(real_functions):
    """On boxes cut by Ω's slanted boundary the batched bound over the exact polytope
    dominates a sample of the polytope, is never above the bound of the whole box, and
    is never much above the ball bound of the same polytope (often below it: the norm
    embedding's closed form through the Gram matrix is sharper on wide boxes)."""
    region, fns = real_functions["paper_case1"]
    assert region.has_linear_constraints
    fn = fns["sup_norm_Jhat_invT_M"]
    rng = np.random.default_rng(12)
    boxes, pieces = [], []
    while len(boxes) < 200:
        L, U = _random_sub_boxes(region.box, 1, rng)
        box = Box(L[0], U[0])
        if region.classify(box) is not Classification.BOUNDARY:
            continue
        piece = region.linear_piece(box)
        if piece is None:
            continue
        boxes.append(piece.box)
        pieces.append(piece)
    poly = [b.value for b in fn.batched.box_bounds(boxes, pieces)]
    whole = [b.value for b in fn.batched.box_bounds(boxes, [None] * len(boxes))]
    ball = [fn.lambda_max_upper(b, region) for b in boxes]
    for b, piece, p, w, a in zip(boxes, pieces, poly, whole, ball):
        Z = b.sample(400, rng)
        Z = np.vstack([Z[region.feasible_mask(Z)], piece.vertex_points()])
        Z = Z[region.feasible_mask(Z)]
        if Z.shape[0]:
            assert p >= np.nanmax(fn.lambda_max_values(Z))
        assert p <= w * (1 + 1e-12)
        assert p <= a * 1.05
    poly, ball, whole = np.array(poly), np.array(ball), np.array(whole)
    finite = np.isfinite(poly) & np.isfinite(ball)
    assert np.mean(finite) > 0.5 and np.all(np.isfinite(poly)[np.isfinite(ball)])
    assert np.median(poly[finite] / ball[finite]) <= 1 + 1e-9
    assert np.mean(poly[finite] < whole[finite]) > 0.3  # the polytope is smaller


def test_the_batched_bound_names_the_axis_of_its_remainder():
    """S is curved along q1 and linear in q2: the Taylor remainder (which beats the naive
    bound q1 - q1^2 ⊂ [0.04, 0.44] here) lives along q1, which the bound asks to be cut, as
    the ball bound does."""
    fn = SymmetricMatrixFunction(sp.Matrix([[q1 - q1**2 + q2 / 100]]), (q1, q2))
    box = Box([0.4, 0.2], [0.6, 0.3])
    [b] = fn.batched.box_bounds([box], [None])
    assert b.split == 0 == fn.lambda_max_bound(box).split


def test_maximize_with_the_batched_bound_everywhere():
    """A region without constraints reaches the closed form of sup lambda_max(M)."""
    M = sp.Matrix([[R(32, 5), R(16, 5) * sp.cos(q2 - q1)], [R(16, 5) * sp.cos(q2 - q1), R(16, 5)]])
    fn = SymmetricMatrixFunction(M, (q1, q2))
    region = Region(Box([0.2, -0.3], [1.6, 0.9]), (q1, q2))
    res = maximize(fn.lambda_max_bound, fn.lambda_max_values, region, rel_tol=1e-6,
                   batch_bound=fn.batched.box_bounds, batch=16)
    exact = 4.8 + math.sqrt(1.6**2 + 3.2**2)  # cos(q2 - q1) = 1 on q1 = q2
    assert res.converged and res.upper >= exact - 1e-12
    assert res.upper <= exact * (1 + 1e-6)


def test_batched_maximize_respects_the_budget_and_refuses_bad_options():
    fn = SymmetricMatrixFunction(sp.Matrix([[sp.sin(5 * q1) * sp.cos(3 * q2)]]), (q1, q2))
    region = Region(Box([0.0, 0.0], [3.0, 3.0]), (q1, q2))
    kwargs = dict(batch_bound=fn.batched.box_bounds, batch=64)
    res = maximize(fn.lambda_max_bound, fn.lambda_max_values, region, rel_tol=0.0,
                   abs_tol=0.0, box_budget=300, **kwargs)
    assert not res.converged and "budget" in res.message and res.boxes <= 301
    with pytest.raises(ValueError, match="batch"):
        maximize(fn.lambda_max_bound, fn.lambda_max_values, region, batch=0)


def test_a_failing_batch_bound_bounds_nothing():
    """A batch bound that raises an arithmetic error, or returns NaN or -inf, leaves its
    boxes unbounded (inf): the search never reports a finite bound from them."""
    fn = SymmetricMatrixFunction(sp.Matrix([[sp.sin(q1) + q2]]), (q1, q2))
    region = Region(Box([0.0, 0.0], [1.0, 1.0]), (q1, q2))

    def raising(boxes, pieces):
        raise ZeroDivisionError

    for bad in (raising, lambda bs, ps: [type(b)(math.nan) for b in fn.batched.box_bounds(
            bs, ps)], lambda bs, ps: [type(b)(-math.inf) for b in fn.batched.box_bounds(bs,
                                                                                      ps)]):
        res = maximize(fn.lambda_max_bound, fn.lambda_max_values, region, batch_bound=bad,
                       box_budget=50)
        assert res.upper is None and not res.converged


def test_more_variables_than_vertices_take_the_first_order_bound():
    """Nine variables (2^9 corners, beyond the vertex limit): the linear part is bounded by
    Weyl's inequality, and the bound still dominates a sample of each box."""
    zs = sp.symbols("z0:9", real=True)
    fn = SymmetricMatrixFunction(sp.Matrix([[sum(sp.sin(z) for z in zs)]]), zs)
    rng = np.random.default_rng(5)
    c = rng.uniform(-1, 1, (20, 9))
    L, U = c - 0.05, c + 0.05
    ub = fn.batched.lambda_max_upper(L, U)
    Z = L[:, None, :] + (U - L)[:, None, :] * rng.random((20, 200, 9))
    sampled = np.sin(Z).sum(axis=2).max(axis=1)
    assert np.all(np.isfinite(ub)) and np.all(ub >= sampled)
    assert np.all(ub <= sampled + 0.5)
