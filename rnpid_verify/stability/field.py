"""The closed-loop vector field without friction, disturbance or noise, and its Jacobian,
enclosed in ball arithmetic over boxes of the state.

State z = (q, q̇, w_F): joint angles, velocities and the integrator entries on the *free*
axes F; on the other (*held*) axes s_I is held at a constant (its bound, for a rest with
drift). With x̃ = x(q) − x_d and the configured law ((20)/(21), (46) or (51)):

    τ   = −K_v q̇ − Ĵᵀ(q) (K_p σ(x̃) + K_I s_I) + ĝ(q),     σ = s ((20), (51)) or id ((46))
    q̈   = M(q)⁻¹ (sat(τ) − C(q, q̇) q̇ − g(q))               (3), (17)
    ẇ_F = (Ĵ(q) q̇ + α s(x̃))_F                               (21)

The Jacobian is assembled by the chain rule from SymPy derivatives of the model (∂M/∂q_k,
∂g/∂q, ∂Ĵ/∂q_k, ∂(C q̇)/∂q, ∂(C q̇)/∂q̇, J), never retyped, and from enclosures of the slopes
of the non-smooth parts: sat, s and s_I are monotone and Lipschitz, and over a ball their
derivative enclosure is {1}/{ρ} inside the linear zone, {0} beyond it and [0, 1]/[0, ρ]
where the ball straddles a kink. These are enclosures of Clarke's generalised Jacobian, so
the mean-value inclusion f(z) − f(z') ∈ J_f(Z)(z − z') holds for all z, z' in a box Z
(Lebourg's mean-value theorem, row by row), which is all that the Krawczyk test, the
Lyapunov proof and the region of attraction use.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import sympy as sp
from flint import arb, arb_mat

from ..derivations.codegen import to_arb
from ..derivations.model import ArmModel
from ..sim.controllers import ControllerSpec
from ..theorem1 import gravity_integral_term

__all__ = ["LoopField", "Enclosure", "ball", "slope_ball"]


def ball(lo: float, hi: float | None = None) -> arb:
    """The ball [lo, hi] (a point when ``hi`` is None)."""
    if hi is None:
        return arb(lo)
    return arb(lo).union(arb(hi))


def slope_ball(shape: str, rho: float, eps: float, x: arb) -> arb:
    """An enclosure of the derivative of one entry of a shaping function (Definition 1)
    over the ball ``x``: the slopes of :mod:`rnpid_verify.derivations.shaping`."""
    r = arb(repr(rho))
    if math.isinf(eps):
        return r
    e = arb(repr(eps))
    if shape == "saturation":
        a_lo, a_hi = x.abs_lower(), x.abs_upper()
        if a_hi < e:
            return r
        if a_lo > e:
            return arb(0)
        return ball(0.0, rho)
    if shape == "tanh":
        return r / (x / e).cosh() ** 2
    u = (x / e).min(arb(1)).max(arb(-1))          # sine: ρ cos(π/2 · clip(x/ε)), 0 beyond
    return r * (arb.pi() / 2 * u).cos()


def _sat_slope(tau: arb, limit: float) -> arb:
    a_lo, a_hi = tau.abs_lower(), tau.abs_upper()
    lim = arb(repr(limit))
    if a_hi < lim:
        return arb(1)
    if a_lo > lim:
        return arb(0)
    return ball(0.0, 1.0)


def _sat(tau: arb, limit: float) -> arb:
    lim = arb(repr(limit))
    return tau.min(lim).max(-lim)


def _mat(rows) -> arb_mat:
    return arb_mat([[v for v in row] for row in rows])


def _col(values) -> arb_mat:
    return arb_mat([[v] for v in values])


@dataclass(frozen=True)
class Enclosure:
    """f and J_f over a box of z, as ball matrices (f a column)."""

    f: arb_mat
    J: arb_mat


class LoopField:
    """The vector field of the nominal closed loop and its derivatives, in ball arithmetic.

    ``free``: the integrator axes that are state; ``held``: {axis: s_I value} for the
    others. ``rest_*`` methods evaluate the rest equations (q̇ = 0) used by the search
    for resting points."""

    def __init__(self, model: ArmModel, spec: ControllerSpec):
        if spec.anti_windup != "none" or spec.is_open_loop:
            raise ValueError(f"the stability stage covers no anti-windup term: {spec.scheme}")
        self.model, self.spec, self.n = model, spec, model.n
        n, q, qd = model.n, list(model.q), list(model.qd)
        self._x = to_arb(q, model.x)
        self._J = to_arb(q, model.J)
        self._Jh = to_arb(q, model.Jhat)
        self._dJh = to_arb(q, sp.Matrix.vstack(*[model.Jhat.diff(qk) for qk in q]))
        self._g = to_arb(q, model.g)
        self._dg = to_arb(q, model.g.jacobian(q))
        self._M = to_arb(q, model.M)
        self._dM = to_arb(q, sp.Matrix.vstack(*[model.M.diff(qk) for qk in q]))
        Cv = sp.Matrix(model.C) * sp.Matrix(qd)
        self._Cv = to_arb(q + qd, Cv)
        self._dCv_q = to_arb(q + qd, Cv.jacobian(q))
        self._dCv_v = to_arb(q + qd, Cv.jacobian(qd))
        s, sI = spec.s, spec.s_I
        self.s, self.s_I = s, sI
        self.K_p = _mat([[arb(repr(v)) for v in row] for row in spec.K_p])
        self.K_v = _mat([[arb(repr(v)) for v in row] for row in spec.K_v])
        self.K_I = _mat([[arb(repr(v)) for v in row] for row in spec.K_I])
        self.alpha = arb(repr(spec.alpha))
        self.x_d = [arb(repr(v)) for v in spec.x_d]
        self.tau_max = spec.tau_max
        self.gravity_scale = None if spec.gravity_scale is None else arb(repr(spec.gravity_scale))
        self.linear_p = spec.proportional == "linear"
        self._eye = arb_mat(n, n)
        for i in range(n):
            self._eye[i, i] = 1

    # pieces ---------------------------------------------------------------------------
    def _square(self, values) -> arb_mat:
        n = self.n
        return arb_mat(n, n, values)

    def task_error(self, q: list[arb]) -> list[arb]:
        return [v - t for v, t in zip(self._x(*q), self.x_d)]

    def s_values(self, xt: list[arb]) -> list[arb]:
        return [self.s.ball(i, v) for i, v in enumerate(xt)]

    def s_I_values(self, w: list[arb]) -> list[arb]:
        return [self.s_I.ball(i, v) for i, v in enumerate(w)]

    def s_I_bound(self, i: int) -> float:
        return float(self.s_I.bound[i])

    def _p_term(self, xt: list[arb]) -> list[arb]:
        return xt if self.linear_p else self.s_values(xt)

    def _p_slopes(self, xt: list[arb]) -> list[arb]:
        if self.linear_p:
            return [arb(1)] * self.n
        return [slope_ball(self.s.shape, self.s.rho[i], self.s.eps[i], v)
                for i, v in enumerate(xt)]

    def _torque_rest(self, q, xt, sI):
        """τ at q̇ = 0 and the pieces it is made of."""
        Jh = self._square(self._Jh(*q))
        P = self.K_p * _col(self._p_term(xt)) + self.K_I * _col(sI)
        tau = -(Jh.transpose() * P)
        g = _col(self._g(*q))
        if self.gravity_scale is not None:
            tau = tau + g * self.gravity_scale
        return tau, Jh, P, g

    # rest equations -------------------------------------------------------------------
    def rest_residual(self, q: list[arb], sI: list[arb], *, saturate: bool = True):
        """(x̃, sat(τ) − g or τ − g) at q̇ = 0 for the integral term s_I = ``sI``."""
        xt = self.task_error(q)
        tau, _, _, g = self._torque_rest(q, xt, sI)
        r = []
        for j in range(self.n):
            t = _sat(tau[j, 0], self.tau_max[j]) if saturate else tau[j, 0]
            r.append(t - g[j, 0])
        return xt, r, [tau[j, 0] for j in range(self.n)]

    def needed_integral(self, q: list[arb]):
        """h(q) = K_I⁻¹(Ĵ⁻ᵀ(ĝ − g) − K_p σ(x̃)): the integral term s_I with which the loop
        rests at q (τ = g; its first part is (27)'s, :func:`~rnpid_verify.theorem1.
        gravity_integral_term`), and its Jacobian ∂h/∂q; None where Ĵ or K_I is not proved
        nonsingular over the balls. Also x̃ and g."""
        n = self.n
        xt = self.task_error(q)
        g = _col(self._g(*q))
        b = -g if self.gravity_scale is None else g * (self.gravity_scale - 1)
        Jh = self._square(self._Jh(*q))
        try:
            h = (gravity_integral_term(Jh, g, self.K_I, self.gravity_scale)
                 - self.K_I.solve(self.K_p * _col(self._p_term(xt))))
            Ups = Jh.transpose().solve(b)          # Ĵ⁻ᵀ(ĝ − g), for the derivative
        except ZeroDivisionError:
            return None, None, xt, g
        J = self._square(self._J(*q))
        dg = self._square(self._dg(*q))
        db = -dg if self.gravity_scale is None else dg * (self.gravity_scale - 1)
        dJh = self._dJh(*q)
        Ts = self._p_slopes(xt)
        dUps = arb_mat(n, n)
        for k in range(n):
            dJk = arb_mat(n, n, dJh[k * n * n:(k + 1) * n * n])
            col = _col([db[j, k] for j in range(n)]) - dJk.transpose() * Ups
            for j in range(n):
                dUps[j, k] = col[j, 0]
        TJ = arb_mat(n, n)
        for i in range(n):
            for k in range(n):
                TJ[i, k] = Ts[i] * J[i, k]
        try:
            dh = self.K_I.solve(Jh.transpose().solve(dUps) - self.K_p * TJ)
        except ZeroDivisionError:
            return None, None, xt, g
        return h, dh, xt, g

    def _dtau_dq(self, q, xt, J, Jh, P) -> arb_mat:
        """∂τ/∂q at fixed q̇, s_I: −(∂Ĵ/∂q_k)ᵀP − ĴᵀK_p T_σ J (+ scale ∂g/∂q)."""
        n = self.n
        dJh = self._dJh(*q)
        Ts = self._p_slopes(xt)
        TJ = arb_mat(n, n)
        for i in range(n):
            for k in range(n):
                TJ[i, k] = Ts[i] * J[i, k]
        out = -(Jh.transpose() * self.K_p * TJ)
        for k in range(n):
            dJk = arb_mat(n, n, dJh[k * n * n:(k + 1) * n * n])
            col = dJk.transpose() * P
            for j in range(n):
                out[j, k] -= col[j, 0]
        if self.gravity_scale is not None:
            out = out + self._square(self._dg(*q)) * self.gravity_scale
        return out

    # the vector field -----------------------------------------------------------------
    def enclose(self, z: list[arb], free: tuple[int, ...], held: dict[int, float],
                jacobian: bool = True) -> Enclosure:
        """f and J_f over the box of balls ``z`` = (q, q̇, w_F)."""
        n = self.n
        q, v, wF = z[:n], z[n:2 * n], z[2 * n:]
        sI, TI = [None] * n, [arb(0)] * n
        for b, i in enumerate(free):
            sI[i] = self.s_I.ball(i, wF[b])
            TI[i] = slope_ball(self.s_I.shape, self.s_I.rho[i], self.s_I.eps[i], wF[b])
        for i, val in held.items():
            sI[i] = arb(repr(val))
        xt = self.task_error(q)
        tau_rest, Jh, P, g = self._torque_rest(q, xt, sI)
        V = _col(v)
        tau = tau_rest - self.K_v * V
        sat_tau = _col([_sat(tau[j, 0], self.tau_max[j]) for j in range(n)])
        Cv = _col(self._Cv(*q, *v))
        M = self._square(self._M(*q))
        r = sat_tau - Cv - g
        a = M.solve(r)
        sx = self.s_values(xt)
        wdot = Jh * V + _col(sx) * self.alpha
        f = arb_mat(2 * n + len(free), 1)
        for i in range(n):
            f[i, 0] = v[i]
            f[n + i, 0] = a[i, 0]
        for b, i in enumerate(free):
            f[2 * n + b, 0] = wdot[i, 0]
        if not jacobian:
            return Enclosure(f, arb_mat(0, 0))
        D = arb_mat(n, n)
        for j in range(n):
            D[j, j] = _sat_slope(tau[j, 0], self.tau_max[j])
        J = self._square(self._J(*q))
        dtau_q = self._dtau_dq(q, xt, J, Jh, P)
        dr_q = D * dtau_q - self._square(self._dCv_q(*q, *v)) - self._square(self._dg(*q))
        dM = self._dM(*q)
        for k in range(n):
            col = arb_mat(n, n, dM[k * n * n:(k + 1) * n * n]) * a
            for j in range(n):
                dr_q[j, k] -= col[j, 0]
        dr_v = -(D * self.K_v) - self._square(self._dCv_v(*q, *v))
        B = Jh.transpose() * self.K_I
        m = len(free)
        dr_w = arb_mat(n, m)
        for b, i in enumerate(free):
            for j in range(n):
                dr_w[j, b] = -(D[j, j] * B[j, i] * TI[i])
        da_q, da_v = M.solve(dr_q), M.solve(dr_v)
        da_w = M.solve(dr_w) if m else arb_mat(n, 0)
        size = 2 * n + m
        Jf = arb_mat(size, size)
        for i in range(n):
            Jf[i, n + i] = 1
            for k in range(n):
                Jf[n + i, k] = da_q[i, k]
                Jf[n + i, n + k] = da_v[i, k]
            for b in range(m):
                Jf[n + i, 2 * n + b] = da_w[i, b]
        Ts = [slope_ball(self.s.shape, self.s.rho[i], self.s.eps[i], x)
              for i, x in enumerate(xt)]
        dJh = self._dJh(*q)
        for b, i in enumerate(free):
            for k in range(n):
                dJk_v = sum((dJh[k * n * n + i * n + c] * v[c] for c in range(n)), arb(0))
                Jf[2 * n + b, k] = dJk_v + self.alpha * Ts[i] * J[i, k]
                Jf[2 * n + b, n + k] = Jh[i, k]
        return Enclosure(f, Jf)


@functools.lru_cache(maxsize=8)
def loop_field(model: ArmModel, spec: ControllerSpec) -> LoopField:
    """The field of ``spec`` on ``model`` (its SymPy derivatives built once)."""
    return LoopField(model, spec)


def point(values) -> list[arb]:
    return [arb(float(v)) for v in np.asarray(values, float)]
