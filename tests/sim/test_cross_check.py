"""CasADi closed loop against an independent SciPy integration (STYLE.md pattern 7).

The SciPy right-hand side is written here from the NumPy-evaluated model matrices and the
control laws as printed in the paper, not from the simulator's CasADi graph.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rnpid_verify.sim import PlantSwitches, SimOptions, simulate

T_FINAL = 3.0   # s: covers the fast transient of both paper cases
Q_TOL = 1e-6    # rad, issue 4


def _sat(x, eps):
    return np.clip(x, -eps, eps)


def _scipy_law(model, config, scheme):
    """The RHS of (3) with (20)/(21), (46), (51) or Sch.-B, written from the paper."""
    M, C, g, X, Jh = (model.numpy(k) for k in ("M", "C", "g", "x", "Jhat"))
    G = config.gains()
    c = config.controller
    rho, eps = config.shaping("s")["rho"], config.shaping("s")["eps"]
    rho_I, eps_I = config.shaping("s_I")["rho"], config.shaping("s_I")["eps"]
    x_d = np.asarray(config.task.x_d)
    n = config.n

    def s(x):
        return rho * _sat(x, eps)

    def s_I(w):
        return rho_I * w if scheme == "npid_unbounded" else rho_I * _sat(w, eps_I)

    def rhs(t, y):
        q, qd, w = y[:n], y[n:2 * n], y[2 * n:]
        x_err = X(*q)[:, 0] - x_d
        J = Jh(*q)
        p_term = x_err if scheme in ("rnpid_simplified", "npid_unbounded") else s(x_err)
        tau = -G["K_v"] @ qd - J.T @ (G["K_p"] @ p_term) - J.T @ (G["K_I"] @ s_I(w))
        if scheme == "rnpid_gravity":
            tau = tau + c.gravity_estimate.scale * g(*q)[:, 0]
        qdd = np.linalg.solve(M(*q), tau - C(*q, *qd) @ qd - g(*q)[:, 0])
        return np.concatenate([qd, qdd, J @ qd + c.alpha * s(x_err)])

    return rhs


@pytest.mark.parametrize("scheme", ["rnpid_simplified", "rnpid", "rnpid_gravity",
                                    "npid_unbounded"])
def test_matches_scipy_without_saturation_friction_disturbance_noise(case1_model,
                                                                      case1_config, scheme):
    res = simulate(case1_model, case1_config, scheme,
                   switches=PlantSwitches(saturation=False),
                   options=SimOptions(t_final=T_FINAL, rtol=1e-10, atol=1e-12))
    assert res.success, res.message
    y0 = np.concatenate([case1_config.task.q0, [0, 0, 0, 0]])
    sol = solve_ivp(_scipy_law(case1_model, case1_config, scheme), (0, T_FINAL), y0,
                    method="DOP853", rtol=1e-11, atol=1e-12, t_eval=res.t)
    assert sol.success
    assert np.max(np.abs(sol.y[:2].T - res.q)) < Q_TOL
    assert np.max(np.abs(sol.y[2:4].T - res.qd)) < 10 * Q_TOL


def test_sampled_rodas4_matches_error_controlled_cvodes(case1_model, case1_config):
    """The fixed-step sampled path against CVODES restarted on every hold interval."""
    opts = dict(t_final=1.0)
    fast = simulate(case1_model, case1_config, "rnpid_simplified", "perturbed",
                    options=SimOptions(jit=False, **opts))
    ref = simulate(case1_model, case1_config, "rnpid_simplified", "perturbed",
                   options=SimOptions(sampled_method="cvodes", **opts))
    assert fast.success and ref.success
    np.testing.assert_array_equal(fast.t, ref.t)
    assert np.max(np.abs(fast.q - ref.q)) < 1e-5
    np.testing.assert_array_equal(fast.tau_d, ref.tau_d)
