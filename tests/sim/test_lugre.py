"""LuGre friction (56) with Section 4's parameters: breakaway near f_s, and the steady-state
friction f_c + (f_s − f_c) exp(−(v/v_s)²) + σ2 v at constant sliding velocity v."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from rnpid_verify.config import LuGre
from rnpid_verify.sim.lugre import (
    bristle_rate,
    bristle_scale,
    friction_torque,
    steady_state_friction,
    stribeck_level,
)

P = LuGre()            # σ0 = 1e5, σ1 = √1e5, σ2 = 0.4, f_c = 4, f_s = 6, v_s = 0.001
INERTIA = 1.0          # kg m², a single joint


def _integrate(ode, x, p, x0, t_grid, rtol=1e-10, atol=1e-12):
    F = ca.integrator("F", "cvodes", {"x": x, "p": p, "ode": ode}, 0.0, list(t_grid[1:]),
                      {"abstol": atol, "reltol": rtol, "max_num_steps": 200000})
    return lambda pv: np.hstack([np.asarray(x0)[:, None], np.asarray(F(x0=x0, p=pv)["xf"])])


def test_breakaway_under_a_slowly_increasing_torque_is_near_f_s():
    """Torque ramp u(t) = r t, r = 1 N m/s, from rest: the joint breaks away (velocity beyond
    10 v_s) when u is close to f_s (the stiction level), above the Coulomb level f_c."""
    v, zbar, th = ca.SX.sym("v"), ca.SX.sym("zbar"), ca.SX.sym("t")
    rate = ca.SX.sym("rate")
    z = bristle_scale(P) * zbar
    ode = ca.vertcat((rate * th - friction_torque(v, z, P)) / INERTIA,
                     bristle_rate(v, z, P) / bristle_scale(P), 1.0)
    t = np.linspace(0.0, 8.0, 8001)
    xs = _integrate(ode, ca.vertcat(v, zbar, th), rate, [0.0, 0.0, 0.0], t)(1.0)
    moving = np.abs(xs[0]) > 10 * P.v_s
    assert moving.any()
    u_break = t[int(np.argmax(moving))] * 1.0
    assert P.f_c < u_break
    assert abs(u_break - P.f_s) < 0.05 * P.f_s
    # Before breakaway the motion is pre-sliding: the deflection stays below f_s / σ0.
    assert np.max(np.abs(bristle_scale(P) * xs[1][~moving])) <= P.f_s / P.sigma0 * (1 + 1e-6)


@pytest.mark.parametrize("velocity", [-0.01, -0.001, 0.0005, 0.001, 0.002, 0.01, 0.1, 1.0])
def test_steady_state_friction_at_constant_velocity(velocity):
    """ż = 0 at constant v gives τ_f = sign(v)(f_c + (f_s − f_c)e^{−(v/v_s)²}) + σ2 v."""
    zbar, vv = ca.SX.sym("zbar"), ca.SX.sym("v")
    ode = bristle_rate(vv, bristle_scale(P) * zbar, P) / bristle_scale(P)
    relax = P.sigma0 * abs(velocity) / float(stribeck_level(velocity, P))   # rate of ż [1/s]
    t = np.array([0.0, 40.0 / relax])                                      # 40 time constants
    zf = _integrate(ode, zbar, vv, [0.0], t)(velocity)[0, -1]
    tau = float(friction_torque(velocity, bristle_scale(P) * zf, P))
    expected = np.sign(velocity) * (P.f_c + (P.f_s - P.f_c) * np.exp(-(velocity / P.v_s) ** 2)) \
        + P.sigma2 * velocity
    assert tau == pytest.approx(expected, rel=1e-7, abs=1e-9)
    assert float(steady_state_friction(velocity, P)) == pytest.approx(expected, rel=1e-12)


def test_stribeck_level_limits():
    assert float(stribeck_level(0.0, P)) == pytest.approx(P.f_s)
    assert float(stribeck_level(1.0, P)) == pytest.approx(P.f_c)


def test_casadi_and_numpy_evaluate_the_same_formula():
    v = np.linspace(-0.01, 0.01, 11)
    z = np.linspace(-5e-5, 5e-5, 11)
    vs, zs = ca.SX.sym("v"), ca.SX.sym("z")
    f = ca.Function("f", [vs, zs], [friction_torque(vs, zs, P)])
    np.testing.assert_allclose(np.asarray(f(v[None, :], z[None, :])).ravel(),
                               friction_torque(v, z, P), rtol=1e-14)
