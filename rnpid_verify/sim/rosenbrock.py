"""A fixed-step Rodas4 stepper built as one CasADi function, for piecewise-constant inputs.

Rodas4 (Hairer & Wanner, Solving ODEs II, Sect. IV.7; the coefficients as tabulated in
KPP's Rosenbrock integrator): six stages, order 4, L-stable and stiffly accurate, with an
embedded order-3 solution. For the autonomous system ξ̇ = f(ξ, u) with u held over the step:

    G = I/(γh) − ∂f/∂ξ(ξ0),   ξ_i = ξ0 + Σ_{j<i} a_ij k_j,
    G k_i = f(ξ_i, u) + Σ_{j<i} (c_ij / h) k_j,
    ξ1 = ξ0 + Σ m_j k_j,   local error estimate k_6.

One Jacobian and one factorisation per step, no Newton iteration: the LuGre bristle
dynamics (stiffness σ0 = 1e5) are handled by the L-stability, and a step costs a fixed,
small number of operations, which is what makes the sampled runs (one hold interval per
noise sample) cheap.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["RODAS4_GAMMA", "RODAS4_A", "RODAS4_C", "RODAS4_M", "rodas4_step"]

RODAS4_GAMMA = 0.25
_A = [1.544, 0.9466785280815826, 0.2557011698983284, 3.314825187068521, 2.896124015972201,
      0.9986419139977817, 1.221224509226641, 6.019134481288629, 12.53708332932087,
      -0.687886036105895, 1.221224509226641, 6.019134481288629, 12.53708332932087,
      -0.687886036105895, 1.0]
_C = [-5.6688, -2.430093356833875, -0.2063599157091915, -0.1073529058151375,
      -9.594562251023355, -20.47028614809616, 7.496443313967647, -10.24680431464352,
      -33.99990352819905, 11.7089089320616, 8.083246795921522, -7.981132988064893,
      -31.52159432874371, 16.31930543123136, -6.058818238834054]


def _lower(values) -> np.ndarray:
    out = np.zeros((6, 6))
    k = 0
    for i in range(1, 6):
        for j in range(i):
            out[i, j] = values[k]
            k += 1
    return out


RODAS4_A = _lower(_A)
RODAS4_C = _lower(_C)
RODAS4_M = np.array(_A[6:10] + [1.0, 1.0])


def rodas4_step(ode: ca.Function, nx: int, nu: int, substeps: int, rtol: float,
                atol: float, opts: dict | None = None) -> ca.Function:
    """``step(xi, u, h) -> (xi_next, err)``: ``substeps`` Rodas4 steps of length h/substeps.

    ``err`` is the largest weighted local error estimate max_i |k_6,i| / (atol + rtol |ξ_i|)
    over the sub-steps (1 means "at the tolerance"); it is reported, not used for control.
    ``opts`` are CasADi function options (e.g. JIT compilation).
    """
    xi0, u, h = ca.SX.sym("xi", nx), ca.SX.sym("u", nu), ca.SX.sym("h")
    xi_s, u_s = ca.SX.sym("xi_s", nx), ca.SX.sym("u_s", nu)
    f_expr = ode(xi_s, u_s)
    f = ca.Function("f", [xi_s, u_s], [f_expr])
    jac = ca.Function("dfdxi", [xi_s, u_s], [ca.jacobian(f_expr, xi_s)])
    hs = h / substeps
    y, err = xi0, ca.SX(0)
    for _ in range(substeps):
        G = ca.SX.eye(nx) / (RODAS4_GAMMA * hs) - jac(y, u)
        G_inv = ca.solve(G, ca.SX.eye(nx))
        k: list = []
        for i in range(6):
            yi = y
            ri = ca.SX.zeros(nx)
            for j in range(i):
                if RODAS4_A[i, j]:
                    yi = yi + RODAS4_A[i, j] * k[j]
                ri = ri + (RODAS4_C[i, j] / hs) * k[j]
            k.append(ca.mtimes(G_inv, f(yi, u) + ri))
        y = y + sum((RODAS4_M[j] * k[j] for j in range(6)), ca.SX.zeros(nx))
        err = ca.fmax(err, ca.mmax(ca.fabs(k[5]) / (atol + rtol * ca.fabs(y))))
    return ca.Function("rodas4_step", [xi0, u, h], [y, err], ["xi", "u", "h"],
                       ["xi_next", "err"], opts or {})
