"""Symbolic checks of the proof's algebra, (38)-(39), for generic matrices.

Every model quantity is an independent symbol: M (symmetric), C, Ĵ, J and the time
derivative of Ĵ are generic n x n matrices; s, T_s = diag(t), Υ, Ψ, q̇ are generic vectors;
K_p, K_v, K_I generic symmetric matrices and α a symbol. The only property of the arm used
is (7) in its ∀y form, Ṁ = C + Cᵀ, and the closed loop enters only through (24) as
M q̈ = −Cq̇ − K_vq̇ − Ĵᵀ(K_p s + Υ + K_IΨ). An identity proved here therefore holds for every
arm, every Ĵ and every shaping function; it is exact (rational-function cancellation).

The derivative of V = V0 + U "as the proof differentiates it" (the line integrals of (36)
treated as functions with gradients K_p s + Υ and αĴ⁻ᵀK_vĴ⁻¹s; U̇ = (∇U)ᵀϖ̇ with ϖ̇ = ẇ of
(21)) is

    V̇_G = (K_p s + Υ)ᵀẋ + q̇ᵀMq̈ + ½q̇ᵀṀq̇ + α d/dt[sᵀĴ⁻ᵀMq̇] + αẋᵀĴ⁻ᵀK_vĴ⁻¹s + ΨᵀK_Iẇ,

with ẋ = Jq̇, ṡ = T_sẋ, ẇ = Ĵq̇ + αs and d(Ĵ⁻ᵀ)/dt = −Ĵ⁻ᵀ(dĴ/dt)ᵀĴ⁻ᵀ.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import sympy as sp

from ..user_cache import cached_value

__all__ = ["DerivativeIdentities", "derivative_identities"]


@dataclass(frozen=True)
class DerivativeIdentities:
    """What the exact cancellation shows (each ``True`` is an identity for all symbols).

    ``v38_gap``: V̇_G − (38) printed = α sᵀ d(Ĵ⁻ᵀM)/dt q̇ − q̇ᵀ(J − Ĵ)ᵀK_IΨ;
    ``v39_gap``: V̇_G − (39) = α sᵀ d(Ĵ⁻ᵀM)/dt q̇;
    ``psi_cancels``: V̇_G does not depend on Ψ;
    ``v38_wdot_gap``: V̇_G − (38 with U̇ = ΨᵀK_Iẇ) = α sᵀ d(Ĵ⁻ᵀM)/dt q̇;
    ``missing_nonzero``: the term α sᵀ d(Ĵ⁻ᵀM)/dt q̇ is not identically zero;
    ``u_discrepancy_nonzero``: q̇ᵀ(J − Ĵ)ᵀK_IΨ is not identically zero.
    """

    n: int
    v38_gap: bool
    v39_gap: bool
    psi_cancels: bool
    v38_wdot_gap: bool
    missing_nonzero: bool
    u_discrepancy_nonzero: bool

    @property
    def all_hold(self) -> bool:
        return all((self.v38_gap, self.v39_gap, self.psi_cancels, self.v38_wdot_gap,
                    self.missing_nonzero, self.u_discrepancy_nonzero))


def _gen(name: str, n: int, symmetric: bool = False) -> sp.Matrix:
    if symmetric:
        s = {(i, j): sp.Symbol(f"{name}{min(i, j)}{max(i, j)}", real=True)
             for i in range(n) for j in range(n)}
        return sp.Matrix(n, n, lambda i, j: s[(i, j)])
    return sp.Matrix(n, n, lambda i, j: sp.Symbol(f"{name}{i}{j}", real=True))


def _vec(name: str, n: int) -> sp.Matrix:
    return sp.Matrix([sp.Symbol(f"{name}{i}", real=True) for i in range(n)])


_DET = sp.Symbol("det_Jhat")


def _zero(expr: sp.Expr, det: sp.Expr) -> bool:
    """Whether ``expr`` (a polynomial in the symbols and 1/det_Jhat, degree <= 2 in the
    latter) vanishes identically once det_Jhat is replaced by det(Ĵ)."""
    poly = sp.expand(expr * _DET**2)
    return sp.expand(poly.subs(_DET, det)) == 0


@functools.lru_cache(maxsize=4)
def derivative_identities(n: int) -> DerivativeIdentities:
    """Prove the identities of :class:`DerivativeIdentities` for n x n generic matrices.

    They depend on n alone: proved once per n and kept for the process and on disk for
    later runs (:mod:`rnpid_verify.user_cache`, ``identities/``: the answer of this
    module's code and SymPy's version for this n; 0.5 s for n = 2, about 7 s for n = 3)."""
    return cached_value("identities", "derivative", __file__, n, lambda: _prove(n))


def _prove(n: int) -> DerivativeIdentities:
    """The exact cancellations of :class:`DerivativeIdentities` for n x n generic matrices."""
    M, C, Jh, J, dJh = (_gen("m", n, True), _gen("c", n), _gen("jh", n), _gen("j", n),
                        _gen("djh", n))
    Kp, Kv, KI = (_gen(k, n, True) for k in ("kp", "kv", "ki"))
    qd, s, Ups, Psi, t = (_vec(k, n) for k in ("qd", "s", "u", "psi", "t"))
    alpha = sp.Symbol("alpha", positive=True)
    T = sp.diag(*t)
    det = Jh.det()
    P = Jh.adjugate() / _DET                          # Ĵ⁻¹, with det Ĵ as a symbol
    dP = -P * dJh * P                                 # d(Ĵ⁻¹)/dt
    Mdot = C + C.T                                    # (7), ∀y form
    N = -C * qd - Kv * qd - Jh.T * (Kp * s + Ups + KI * Psi)   # M q̈ from (24)
    xdot = J * qd
    sdot = T * xdot
    wdot = Jh * qd + alpha * s                        # (21)
    d = lambda a, b: (a.T * b)[0, 0]
    F1 = Kp * s + Ups
    cross_dot = d(sdot, P.T * M * qd) + d(s, dP.T * M * qd) + d(s, P.T * Mdot * qd) \
        + d(s, P.T * N)
    Vdot_G = (d(F1, xdot) + d(qd, N) + d(qd, Mdot * qd) / 2 + alpha * cross_dot
              + alpha * d(xdot, P.T * Kv * P * s) + d(Psi, KI * wdot))
    missing = alpha * (d(s, dP.T * M * qd) + d(s, P.T * Mdot * qd))
    common38 = (d(qd + alpha * P * s, N) + alpha * d(xdot, T * P.T * M * qd) + d(xdot, F1)
                + d(qd, Mdot * qd) / 2 + alpha * d(xdot, P.T * Kv * P * s))
    V38 = common38 + d(xdot + alpha * s, KI * Psi)
    V38w = common38 + d(wdot, KI * Psi)
    V39 = (-d(qd, Kv * qd) - alpha * d(C * qd, P * s) + alpha * d(xdot, T * P.T * M * qd)
           + d((J - Jh) * qd, F1) - alpha * d(s, Kp * s) + alpha * d((J - Jh) * qd,
                                                                   P.T * Kv * P * s)
           - alpha * d(s, Ups))
    u_disc = d((J - Jh) * qd, KI * Psi)
    return DerivativeIdentities(
        n=n,
        v38_gap=_zero(Vdot_G - V38 - missing + u_disc, det),
        v39_gap=_zero(Vdot_G - V39 - missing, det),
        psi_cancels=all(_zero(sp.diff(Vdot_G, p), det) for p in Psi),
        v38_wdot_gap=_zero(Vdot_G - V38w - missing, det),
        missing_nonzero=not _zero(missing, det),
        u_discrepancy_nonzero=not _zero(u_disc, det),
    )
