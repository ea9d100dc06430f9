"""Section 2.3's tuning band: the (K_I, ε_I) map and the ε_I tuning assistant against the
certificate's own condition_28 / condition_48 / actuator_margin on the modified
configurations (exact ball arithmetic at q_e, no branch and bound: cheap)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rnpid_verify.certificate import Status
from rnpid_verify.design import MapAxis, MapSpec, default_map_specs, feasibility_map
from rnpid_verify.design.tuning import TuningStatus, eps_I_interval, tune_eps_I
from rnpid_verify.verify.conditions import (
    actuator_margin,
    condition_28,
    condition_48,
    integral_levels,
)


@pytest.fixture(scope="module")
def integral_map(certified_context):
    spec = default_map_specs(certified_context, resolution=40)[1]
    return feasibility_map(certified_context, spec)


def test_default_integral_map_axes(certified_context, integral_map):
    """The axes come from the design (K_I = 10, ε_I = 2) and from what (28) needs
    (ε_I ≥ 1.30 on axis 2): both lie inside, a decade from either end."""
    assert integral_map.x_param == "K_I" and integral_map.y_param == "eps_I"
    assert integral_map.x[0] == pytest.approx(10.0 / 30)
    assert integral_map.x[-1] == pytest.approx(300.0)
    ctx = certified_context
    need = max(float(v.mid()) for v in integral_levels(ctx.config, ctx.model,   # m_I = 1
                                                      ctx.equilibrium.balls, "28"))
    assert need == pytest.approx(1.3026, abs=1e-4)
    assert integral_map.y[0] == pytest.approx(need / 10, rel=1e-6)
    assert integral_map.y[-1] == pytest.approx(20.0)
    assert integral_map.design_point == (10.0, 2.0)
    assert set(integral_map.statuses) >= {"28", "52", "33", "34"}


def test_integral_map_agrees_with_the_certificate_functions(certified_context, integral_map):
    ctx = certified_context
    rng = np.random.default_rng(5)
    ny, nx = integral_map.certified.shape
    picks = list(zip(rng.integers(0, ny, 12), rng.integers(0, nx, 12)))
    # and points on both sides of each boundary
    for lab in ("28", "52"):
        st = integral_map.statuses[lab]
        change = np.argwhere(st[:, 1:] != st[:, :-1])
        for iy, ix in change[:: max(1, len(change) // 4)][:4]:
            picks += [(iy, ix), (iy, ix + 1)]
    for iy, ix in picks:
        kI, eI = float(integral_map.x[ix]), float(integral_map.y[iy])
        cfg = ctx.config_at(K_I=kI, eps_I=eI)
        balls = ctx.equilibrium.balls
        for res in (condition_28(cfg, ctx.model, balls), actuator_margin(cfg, ctx.model, balls)):
            assert integral_map.statuses[res.id][iy, ix] == res.status.value, \
                (res.id, kI, eI)
            assert integral_map.margins[res.id][iy, ix] == pytest.approx(
                res.margin, rel=1e-9, abs=1e-12)


def test_the_certified_band_is_where_both_conditions_hold(integral_map):
    both = (integral_map.statuses["28"] == "HOLDS") & (integral_map.statuses["52"] == "HOLDS")
    assert np.array_equal(integral_map.certified, both)  # everything else holds here
    assert both.any() and (~both).any()
    binding = integral_map.binding[~both]
    assert set(np.unique(binding)) <= {"28", "52"}


def _holds(ctx, K_I, eps):
    cfg = ctx.config_at(K_I=K_I)
    cfg = cfg.model_copy(update={"controller": cfg.controller.model_copy(update={
        "s_I": cfg.controller.s_I.model_copy(update={"eps": tuple(eps)})})})
    balls = ctx.equilibrium.balls
    return (condition_28(cfg, ctx.model, balls).status is Status.HOLDS,
            actuator_margin(cfg, ctx.model, balls).status is Status.HOLDS)


@pytest.mark.parametrize("K_I", [2.0, 10.0, 50.0])
def test_tuning_interval_is_exact_against_the_certificate(certified_context, K_I):
    ctx = certified_context
    r = tune_eps_I(ctx, K_I=K_I)
    assert r.status is TuningStatus.FEASIBLE and r.integral_condition == "(28)"
    lo, up = np.array(r.lower), np.array(r.upper)
    inside = 1 + 1e-6
    for i in range(2):
        # each per-axis limit is sharp: just inside holds, just outside does not
        e = lo.copy()
        e[i] = lo[i] * inside
        e[1 - i] = lo[1 - i] * inside
        assert _holds(ctx, K_I, e) == (True, True)
        e2 = e.copy()
        e2[i] = lo[i] / inside
        assert _holds(ctx, K_I, e2)[0] is False
        e3 = e.copy()
        e3[i] = up[i] / inside
        e3[1 - i] = lo[1 - i] * inside
        assert _holds(ctx, K_I, e3) == (True, True)
        e4 = e3.copy()
        e4[i] = up[i] * inside
        assert _holds(ctx, K_I, e4)[1] is False
    # the box and the common interval
    b_lo, b_hi = map(np.array, r.box)
    assert _holds(ctx, K_I, b_hi / inside) == (True, True)
    assert _holds(ctx, K_I, b_lo * inside) == (True, True)
    c_lo, c_hi = r.common
    assert _holds(ctx, K_I, [c_lo * inside] * 2) == (True, True)
    assert _holds(ctx, K_I, [c_hi / inside] * 2) == (True, True)
    assert _holds(ctx, K_I, [c_hi * inside] * 2)[1] is False


def test_torque_at_the_limit_does_not_depend_on_a_scalar_K_I(certified_context):
    t = [tune_eps_I(certified_context, K_I=k).torque_at_lower for k in (0.5, 5.0, 500.0)]
    np.testing.assert_allclose(t[0], t[1], rtol=1e-12)
    np.testing.assert_allclose(t[0], t[2], rtol=1e-12)


def test_tuning_with_a_disturbance_uses_48(certified_context):
    ctx = certified_context
    d = [1.0, 0.5]
    r = tune_eps_I(ctx, disturbance_bound=d)
    assert r.integral_condition == "(48)/(49)"
    assert all(x > y for x, y in zip(r.lower, tune_eps_I(ctx).lower))
    cfg = ctx.config.model_copy(update={"verify": ctx.config.verify.model_copy(
        update={"disturbance_bound": tuple(d)})})
    for scale, expect in ((1 + 1e-6, Status.HOLDS), (1 - 1e-6, Status.FAILS)):
        eps = tuple(float(x) * scale for x in r.lower)
        c2 = cfg.model_copy(update={"controller": cfg.controller.model_copy(update={
            "s_I": cfg.controller.s_I.model_copy(update={"eps": eps})})})
        assert condition_48(c2, ctx.model, ctx.equilibrium.balls).status is expect


def test_no_interval_says_which_side_fails(paper_case1, paper_model):
    """Section 4, Case 1: holding the heavy arm at q_e needs more worst-case integral torque
    than (52) leaves with τ̄ = 85 N·m and δ = 1 N·m."""
    from rnpid_verify.derivations.quantities import bound_quantities
    from rnpid_verify.verify.assumptions import find_equilibrium
    from rnpid_verify.verify.workspace import workspace_region

    region = workspace_region(paper_case1, paper_model, bound_quantities(paper_model))
    eq = find_equilibrium(paper_model, region, paper_case1.task.x_d)
    r = eps_I_interval(paper_case1, paper_model, eq.balls)
    assert r.status is TuningStatus.INFEASIBLE and r.failing == "(52)"
    assert r.box is None and r.common is None
    assert "joint 1" in r.message and "(28)" in r.message
    assert r.torque_at_lower[0] > r.torque_available[0] == pytest.approx(84.0)
    # (28) with the paper's ε_I = 5 fails, as the certificate says
    assert all(lo > 5.0 for lo in r.lower)
    assert not math.isinf(r.lower[0])


def test_map_over_a_single_axis_is_a_slice(certified_context):
    res = feasibility_map(certified_context,
                          MapSpec("slice", MapAxis.log("eps_I", 0.1, 20.0, 30)))
    assert res.y is None and res.certified.shape == (30,)
    lo = tune_eps_I(certified_context).common
    eps = res.x
    st = res.statuses["28"]
    assert np.all(st[eps > lo[0] * 1.001] == "HOLDS") and np.all(st[eps < lo[0] * 0.999]
                                                                 == "FAILS")
    assert np.all(res.statuses["52"][eps < lo[1] * 0.999] == "HOLDS")
    assert np.all(res.statuses["52"][eps > lo[1] * 1.001] == "FAILS")
