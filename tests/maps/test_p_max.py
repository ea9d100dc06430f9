"""The largest certifiable p of a map point against two independent computations.

(34) for scalar gains K_p = aI, K_v = bI reads, by Lemma A1 on R of (42),
4α(a − μ̄)(b − αη(p)) > p²(a + αλ̄ + μ̄)² with η(p) = k_c ρ̄ ε̄ √n ‖Ĵ⁻¹‖ + ρ̄(p + ‖Ĵᵀ‖)‖Ĵ⁻ᵀM‖_M
(Theorem 1) and λ̄ = b·sup λ_max(Ĵ⁻ᵀĴ⁻¹). The tests solve it here with a float root finder,
and also by bisection over the certificate's own ``condition_34``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from rnpid_verify.certificate import ConstantBound, Status
from rnpid_verify.design import MapAxis, MapSpec, feasibility_map
from rnpid_verify.verify.conditions import condition_34
from rnpid_verify.verify.constants import compose_eta

POINTS = [(40.0, 5.0), (100.0, 30.0), (150.0, 12.0), (60.0, 80.0)]


@pytest.fixture(scope="module")
def small_map(certified_context):
    xs = sorted({a for a, _ in POINTS})
    ys = sorted({b for _, b in POINTS})
    spec = MapSpec("p_max check", MapAxis("K_p", xs), MapAxis("K_v", ys))
    return feasibility_map(certified_context, spec, exact_budget=0)


def _at(result, a, b):
    return list(result.y).index(b), list(result.x).index(a)


def _root_by_hand(ctx, a, b):
    """The positive root of the (34) quadratic, by brentq on float arithmetic."""
    c, cfg = ctx.constants, ctx.config
    s = cfg.shaping("s")
    rho, eps, n, alpha = max(s["rho"]), max(s["eps"]), cfg.n, cfg.controller.alpha
    mu = c["mu_bar"].upper
    lam = b * c["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"].upper / 30.0  # config K_v = 30·I
    a0 = (c["k_c"].upper * rho * eps * math.sqrt(n) * c["sup_norm_Jhat_inv"].upper
          + rho * c["sup_norm_Jhat_T"].upper * c["sup_norm_Jhat_invT_M"].upper)
    slope = rho * c["sup_norm_Jhat_invT_M"].upper

    def f(p):
        return 4 * alpha * (a - mu) * (b - alpha * (a0 + slope * p)) - p**2 * (
            a + alpha * lam + mu) ** 2

    if f(0.0) <= 0 or a <= mu:
        return math.nan
    hi = 1.0
    while f(hi) > 0:
        hi *= 2
    return brentq(f, 0.0, hi, xtol=1e-15, rtol=1e-14)


def _certificate_holds(ctx, a, b, p) -> bool:
    """(34) and K_v − αηI > 0 by the certificate's condition_34 at (a, b) and a given p."""
    cfg = ctx.config_at(K_p=a, K_v=b, p=p)
    c = dict(ctx.constants)
    lam = c["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"]
    c["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"] = dataclasses.replace(
        lam, upper=lam.upper * b / 30.0 * (1 + 1e-15), lower=lam.lower * b / 30.0 * (1 - 1e-15))
    c["p"] = ConstantBound(p, p, None, "given", True)
    c["eta"] = compose_eta(cfg, c)
    return all(r.status is Status.HOLDS for r in condition_34(cfg, c))


@pytest.mark.parametrize("a, b", POINTS)
def test_p_max_matches_the_root_of_the_quadratic(certified_context, small_map, a, b):
    expected = _root_by_hand(certified_context, a, b)
    got = small_map.p_max[_at(small_map, a, b)]
    if math.isnan(expected):
        assert math.isnan(got)
    else:
        assert got == pytest.approx(expected, rel=1e-9)
        assert got <= expected * (1 + 1e-12)  # a rigorous lower bound of the supremum


@pytest.mark.parametrize("a, b", POINTS)
def test_p_max_is_the_threshold_of_the_certificates_condition_34(certified_context, small_map,
                                                                 a, b):
    got = small_map.p_max[_at(small_map, a, b)]
    if math.isnan(got):
        assert not _certificate_holds(certified_context, a, b, 1e-6)
        return
    # bisection on the certificate's own decision, independent of the closed form
    lo, hi = 0.0, 1.0
    assert _certificate_holds(certified_context, a, b, got * (1 - 1e-9))
    assert not _certificate_holds(certified_context, a, b, hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _certificate_holds(certified_context, a, b, mid) else (lo, mid)
    assert got == pytest.approx(lo, rel=1e-7)


def test_a_slice_over_p_switches_at_p_max(certified_context, small_map):
    """A 1-D map over p at the design gains: (34) holds below p_max, fails above it, and
    (32) holds exactly from the derived bound of sup ‖J − Ĵ‖ on."""
    p_max = small_map.p_max[_at(small_map, 100.0, 30.0)]
    derived = certified_context.p_derived()
    ps = np.sort(np.r_[np.linspace(0.002, 0.15, 60), p_max * (1 - 1e-6), p_max * (1 + 1e-6)])
    res = feasibility_map(certified_context, MapSpec("p slice", MapAxis("p", ps)),
                          exact_budget=0)
    st34 = res.statuses["34"]
    assert np.all(st34[ps < p_max * (1 - 1e-7)] == "HOLDS")
    # above p_max nothing holds; beyond the constants' gaps (1e-3 each) it is proved to fail,
    # and only a narrow band next to p_max stays undecided
    assert np.all(st34[ps > p_max * (1 + 1e-7)] != "HOLDS")
    assert np.all(st34[ps > p_max * 1.02] == "FAILS")
    assert np.any(st34 == "FAILS")
    assert res.p_max is None  # p is an axis
    st32 = res.statuses["32"]
    assert np.all(st32[ps >= derived.upper] == "HOLDS")
    assert np.all(st32[ps < derived.lower] == "FAILS")
    cert = res.certified
    assert np.all(~cert[ps < derived.lower]) and np.all(~cert[ps > p_max])
    assert np.any(cert)


def test_the_design_point_agrees_with_its_contour(certified_context, small_map):
    """The config's p lies below p_max at the certified design point, so the design point
    sits inside the p = config_p contour of the default map."""
    i = _at(small_map, 100.0, 30.0)
    assert small_map.config_p == certified_context.p_config.upper
    assert small_map.p_max[i] > small_map.config_p
    assert small_map.certified[i]
