"""50-digit re-evaluation of the audit's quantities at single states (mpmath).

The CasADi graphs of :mod:`.lyapunov` are double precision and build q̈ from the
tool's control law; this module rebuilds the same quantities independently from the SymPy
model (M, C, g, x, J, Ĵ of ``model``; Ĵ⁻¹ and Υ of ``quantities``; s, s_I of the shaping
functions) with q̈ from the proof's closed loop (24), and evaluates them with mpmath at
``digits`` significant digits. Line integrals use mpmath's Gauss–Legendre quadrature (its
degree raised until the error estimate meets the precision) on [0, 1] split where the
segment crosses a kink |x̃_i| = ε_i of s (bracketed on a grid and solved at full
precision), and the kinks ±ε_I of s_I for U: between kinks the integrands are analytic,
where Gauss–Legendre needs about half the evaluations of tanh-sinh (whose strength,
singular end points, the splitting removes) for the same 50-digit value.

A value here is high-precision floating point, not a ball enclosure: the audit reports it
as "re-checked at 50 digits" and accepts a re-checked violation only above a relative floor
(:data:`~.search.RECHECK_RELATIVE_FLOOR`) far above the arithmetic's error.
"""

from __future__ import annotations

import functools
import math

import mpmath
import numpy as np
import sympy as sp

from .. import theorem1 as t1
from ..derivations.model import ArmModel
from ..derivations.quantities import Quantities
from .lyapunov import LyapunovSetup

__all__ = ["HighPrecision", "RECHECK_DIGITS"]

# Working precision of every re-check [significant decimal digits].
RECHECK_DIGITS = 50
# Grid on which a segment is scanned for kinks of s (a kink crossed twice between two grid
# points 1/KINK_SCAN apart would be missed; x̃ varies on the scale of Ω, far slower).
KINK_SCAN = 200
# mpmath's quadrature rule for the piecewise-analytic line integrals (module notes).
_QUADRATURE = "gauss-legendre"


def _R(v: float) -> sp.Rational:
    """The exact binary value of a float (what the CasADi side computes with)."""
    return sp.Rational(float(v))


def _mat(A) -> sp.Matrix:
    A = np.atleast_2d(np.asarray(A, dtype=float))
    return sp.Matrix([[_R(x) for x in row] for row in A])


class HighPrecision:
    """The audit's state quantities in ``digits``-digit arithmetic (see the module notes).

    Build once per configuration (SymPy differentiation takes about a second) and call the
    methods with float states; results are ``mpmath.mpf``.
    """

    def __init__(self, setup: LyapunovSetup, model: ArmModel, quantities: Quantities,
                 digits: int = RECHECK_DIGITS):
        self.setup, self.digits, n = setup, digits, model.n
        self.n = n
        q, qd = list(model.q), list(model.qd)
        w = list(sp.symbols(f"w1:{n + 1}", real=True))
        qe = [_R(v) for v in setup.q_e]
        to_e = dict(zip(quantities.qe, qe))
        x_d = sp.Matrix([_R(v) for v in setup.x_d])
        xt = model.x - x_d
        s = setup.s.sympy(list(xt))
        ts = [setup.s.sympy_slope(i, xt[i]) for i in range(n)]
        Kp, Kv, KI = _mat(setup.K_p), _mat(setup.K_v), _mat(setup.K_I)
        alpha = _R(setup.alpha)
        Jhi = quantities.Jhat_inv
        Ups = quantities.upsilon.subs(to_e, simultaneous=True)
        F1 = Kp * s + Ups
        F_Kv = Jhi.T * Kv * Jhi * s
        parts = [model.J.T * Kp * s, model.J.T * Ups, model.J.T * F_Kv]
        omega = parts[0] + parts[1] + alpha * parts[2]
        f_gen = (sp.Rational(1, 2) * (sp.Matrix(qd).T * model.M * sp.Matrix(qd))[0, 0]
                 + alpha * (s.T * Jhi.T * model.M * sp.Matrix(qd))[0, 0])
        c_e = (quantities.Jhat_invT * model.g).subs(dict(zip(q, qe)), simultaneous=True)
        Psi = setup.s_I.sympy(w) + KI.inv() * c_e
        self._q, self._qd, self._w = q, qd, w
        self._sym = {"M": model.M, "J": model.J, "Jhat": model.Jhat, "Jhi": Jhi, "s": s,
                     "ts": sp.Matrix(ts), "F1": F1, "omega": omega, "xt": xt, "C": model.C,
                     "f_gen": f_gen, "Psi": Psi, "parts": parts}
        self._eps = [None if (math.isinf(e) or setup.s.shape == "tanh") else e
                     for e in setup.s.eps]

    # ------------------------------------------------------- lazily compiled evaluators
    # SymPy differentiation and lambdify cost about a second in all; each group is built
    # on first use, so an audit that needs no re-check of V̇ never builds those.
    @staticmethod
    def _lam(args, exprs):
        return sp.lambdify(args, exprs, modules="mpmath", cse=True)

    @functools.cached_property
    def _d_parts_sym(self) -> list:
        """∂ω/∂q of the three parts of ω = Jᵀ(K_p s + Υ + αĴ⁻ᵀK_vĴ⁻¹s)."""
        return [p.jacobian(self._q) for p in self._sym["parts"]]

    @functools.cached_property
    def _d_parts(self):
        return self._lam(self._q, [self._sym["J"]] + self._d_parts_sym)

    @functools.cached_property
    def _omega(self):
        d = self._d_parts_sym
        alpha = _R(self.setup.alpha)
        return self._lam(self._q, [self._sym["omega"], d[0] + d[1] + alpha * d[2]])

    @functools.cached_property
    def _state_q(self):
        y = self._sym
        return self._lam(self._q, [y["M"], y["J"], y["Jhat"], y["Jhi"], y["s"], y["ts"],
                                   y["F1"], y["omega"], y["xt"]])

    @functools.cached_property
    def _xt(self):
        return self._lam(self._q, list(self._sym["xt"]))

    @functools.cached_property
    def _C(self):
        return self._lam(self._q + self._qd, self._sym["C"])

    @functools.cached_property
    def _f(self):
        f = sp.Matrix([self._sym["f_gen"]])
        return self._lam(self._q + self._qd, [f.jacobian(self._q), f.jacobian(self._qd),
                                              self._sym["f_gen"]])

    @functools.cached_property
    def _Psi(self):
        return self._lam(self._w, self._sym["Psi"])

    @functools.cached_property
    def _jhi_s(self):
        return self._lam(self._q, [self._sym["Jhi"], self._sym["s"]])

    # ------------------------------------------------------------------ helpers
    def _ctx(self):
        return mpmath.workdps(self.digits)

    @staticmethod
    def _mp(v) -> list:
        return [mpmath.mpf(float(x)) for x in np.asarray(v, dtype=float).ravel()]

    @staticmethod
    def _vec(m) -> mpmath.matrix:
        return mpmath.matrix(m)

    def _kink_points(self, a: list, d: list) -> list:
        """Parameters t in (0, 1) where the segment a + t d crosses |x̃_i| = ε_i: bracketed on
        a double-precision grid of KINK_SCAN steps, then solved to full precision by the
        Anderson-Björck bracketing method."""
        out = []
        a_f = np.array([float(v) for v in a])
        d_f = np.array([float(v) for v in d])
        grid = np.linspace(0.0, 1.0, KINK_SCAN + 1)
        X = np.asarray(self.setup.f("x_error").map(grid.size)(
            a_f[:, None] + d_f[:, None] * grid[None, :]))
        for i, eps in enumerate(self._eps):
            if eps is None:
                continue
            e = mpmath.mpf(eps)
            vals = np.abs(X[i]) - eps

            def h(t, i=i, e=e):
                return abs(self._xt(*[a[j] + t * d[j] for j in range(self.n)])[i]) - e

            for k in range(KINK_SCAN):
                if vals[k] == 0:
                    out.append(mpmath.mpf(grid[k]))
                elif vals[k] * vals[k + 1] < 0:
                    lo, hi = mpmath.mpf(grid[k]), mpmath.mpf(grid[k + 1])
                    try:
                        t = mpmath.findroot(h, (lo, hi), solver="anderson")
                    except (ValueError, ZeroDivisionError):
                        t = (lo + hi) / 2
                    out.append(min(max(t, lo), hi))
        return sorted(set(out))

    # ------------------------------------------------------------------ public
    def path_integral(self, q) -> tuple:
        """(Φ_path(q), ∇_q Φ_path(q)) with Φ_path = ∫_0^1 ω(q_e + t d)ᵀ d dt, d = q − q_e."""
        n = self.n
        with self._ctx():
            a = self._mp(self.setup.q_e)
            z = self._mp(q)
            d = [z[j] - a[j] for j in range(n)]
            pts = [mpmath.mpf(0)] + self._kink_points(a, d) + [mpmath.mpf(1)]
            cache: dict = {}

            def at(t):
                key = mpmath.nstr(t, self.digits + 5)
                if key not in cache:
                    om, dom = self._omega(*[a[j] + t * d[j] for j in range(n)])
                    om, dom = mpmath.matrix(om), mpmath.matrix(dom)
                    cache[key] = (om, dom)
                return cache[key]

            def phi(t):
                om, _ = at(t)
                return sum(om[j] * d[j] for j in range(n))

            def grad(j):
                def g(t):
                    om, dom = at(t)
                    return om[j] + t * sum(dom[i, j] * d[i] for i in range(n))
                return g

            Phi = mpmath.quad(phi, pts, method=_QUADRATURE)
            G = [mpmath.quad(grad(j), pts, method=_QUADRATURE) for j in range(n)]
            return Phi, G

    def U(self, w) -> mpmath.mpf:
        """U of (29) with K_I diagonal: Σ K_I,ii ∫_{w_ref,i}^{w_i} Ψ_i (see the setup)."""
        n = self.n
        with self._ctx():
            wr = self._mp(self.setup.w_ref)
            ww = self._mp(w)
            total = mpmath.mpf(0)
            for i in range(n):
                lo, hi = sorted([wr[i], ww[i]])
                eps = self.setup.s_I.eps[i]
                cuts = [lo] + [c for c in ([] if math.isinf(eps) else
                                           [mpmath.mpf(-eps), mpmath.mpf(eps)])
                               if lo < c < hi] + [hi]

                def g(v, i=i):
                    arg = list(wr)
                    arg[i] = v
                    return self._Psi(*arg)[i]

                part = mpmath.quad(g, cuts, method=_QUADRATURE) if hi > lo else mpmath.mpf(0)
                sign = 1 if ww[i] >= wr[i] else -1
                total += mpmath.mpf(float(self.setup.K_I[i, i])) * sign * part
            return total

    def state(self, q, qd, w, *, path: bool = True) -> dict:
        """V̇_G, V̇_path, V_path, (39), the missing cross term, the (41)/(42) sides and the
        scale of the terms at one state (q, q̇, w)."""
        n, st = self.n, self.setup
        with self._ctx():
            z, v, ww = self._mp(q), self._mp(qd), self._mp(w)
            M, J, Jh, Jhi, s, ts, F1, om, xt = (mpmath.matrix(a) for a in
                                                 self._state_q(*z))
            C = mpmath.matrix(self._C(*(z + v)))
            dfq, dfqd, f_gen = self._f(*(z + v))
            dfq, dfqd = mpmath.matrix(dfq).T, mpmath.matrix(dfqd).T
            Psi = mpmath.matrix(self._Psi(*ww))
            Kp, Kv, KI = (mpmath.matrix(np.asarray(A, dtype=float).tolist())
                          for A in (st.K_p, st.K_v, st.K_I))
            alpha = mpmath.mpf(st.alpha)
            qdv = mpmath.matrix(v)
            N = -C * qdv - Kv * qdv - Jh.T * (F1 + KI * Psi)        # (24)
            qdd = mpmath.lu_solve(M, N)
            wdot = Jh * qdv + alpha * s                              # (21)
            xdot = J * qdv
            dot = lambda a, b: sum(a[i] * b[i] for i in range(n))
            KIPsi = KI * Psi
            terms_G = [dot(dfq, qdv), dot(dfqd, qdd), dot(om, qdv), dot(KIPsi, wdot)]
            Vdot_G = sum(terms_G)
            out = {"Vdot_G": Vdot_G, "scale_G": max(abs(t) for t in terms_G)}
            # (39) and the missing term α sᵀ d(Ĵ⁻ᵀM)/dt q̇ = V̇_G − (39).
            Ups = F1 - Kp * s
            dJ = J - Jh
            KvJ = Jhi.T * Kv * Jhi
            Ts = mpmath.diag([ts[i] for i in range(n)])
            V39 = (-dot(qdv, Kv * qdv) - alpha * dot(C * qdv, Jhi * s)
                   + alpha * dot(xdot, Ts * (Jhi.T * M * qdv)) + dot(dJ * qdv, F1)
                   - alpha * dot(s, Kp * s) + alpha * dot(dJ * qdv, KvJ * s)
                   - alpha * dot(s, Ups))
            out["V39"] = V39
            out["missing_cross"] = Vdot_G - V39
            qd_n = mpmath.sqrt(dot(qdv, qdv))
            s_n = mpmath.sqrt(dot(s, s))
            c = st.constants
            rho_bar, eps_bar = max(st.s.rho), max(st.s.eps)
            norm_Jhi = _spec(Jhi, n)
            out["lhs41"] = abs(dot(C * qdv, Jhi * s))
            mp = {k: mpmath.mpf(c[k]) for k in ("k_c", "p", "sup_norm_Jhat_invT_M", "eta",
                                                "mu_bar",
                                                "sup_lambda_max_Jhat_invT_Kv_Jhat_inv")}
            out["rhs41_printed"], _ = t1.eta_terms(mp["k_c"], mp["p"], norm_Jhi, mpmath.mpf(0),
                                                   mp["sup_norm_Jhat_invT_M"], rho_bar,
                                                   eps_bar, mpmath.sqrt(n))
            lam_Kp = float(np.linalg.eigvalsh((st.K_p + st.K_p.T) / 2).max())
            cst = t1.coupling_42(mp["p"], lam_Kp, alpha,
                                 mp["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"], mp["mu_bar"])
            (R11, _), (_, R22) = t1.r42_blocks(Kv, Kp, alpha, mp["eta"], mp["mu_bar"], cst,
                                                mpmath.eye(n))
            out["rhs42"] = t1.vdot_bound_42(dot(qdv, R11 * qdv), dot(s, R22 * s), cst, qd_n,
                                            s_n)
            out["qd_sq"], out["s_sq"] = qd_n**2, s_n**2
            out["xt_sq"] = dot(xt, xt)
            if path:
                Phi, G = self.path_integral(q)
                corr = dot(mpmath.matrix(G), qdv) - dot(om, qdv)
                out["Vdot_path"] = Vdot_G + corr
                out["scale_path"] = max(out["scale_G"], abs(dot(mpmath.matrix(G), qdv)))
                U = self.U(w) if st.K_I_diagonal else mpmath.mpf("nan")
                out["Phi"] = Phi
                out["V_path"] = Phi + f_gen + U
                MJ = Jhi.T * M * Jhi
                out["V0min"] = Phi - alpha**2 / 2 * dot(s, MJ * s)
                out["scale_V"] = max(abs(Phi), abs(alpha**2 / 2 * dot(s, MJ * s)))
            return out

    def bound41(self, q, qd) -> tuple:
        """(|q̇ᵀCᵀĴ⁻¹s|, k_c ρ̄ ε̄ √n ‖Ĵ⁻¹(q)‖) of (41) as printed, at one state."""
        n, st = self.n, self.setup
        with self._ctx():
            z, v = self._mp(q), self._mp(qd)
            Jhi, s = (mpmath.matrix(a) for a in self._jhi_s(*z))
            C = mpmath.matrix(self._C(*(z + v)))
            qdv = mpmath.matrix(v)
            Cq, Js = C * qdv, Jhi * s
            lhs = abs(sum(Cq[i] * Js[i] for i in range(n)))
            rhs = (mpmath.mpf(st.constants["k_c"]) * max(st.s.rho) * max(st.s.eps)
                   * mpmath.sqrt(n) * _spec(Jhi, n))
            return lhs, rhs

    def asymmetry(self, q) -> dict:
        """‖A − Aᵀ‖₂ of A = ∂F/∂x̃ at q for F = K_p s, Υ, Ĵ⁻ᵀK_vĴ⁻¹s and their sum
        K_p s + Υ + αĴ⁻ᵀK_vĴ⁻¹s (keys ``Kps``, ``Ups``, ``Kv``, ``total``).

        With ω = JᵀF, ∂ω/∂q = Jᵀ(∂F/∂x̃)J + Σ_k F_k ∂²x_k/∂q², and the last term is
        symmetric; so A − Aᵀ = J⁻ᵀ(∂ω/∂q − ∂ω/∂qᵀ)J⁻¹."""
        with self._ctx():
            z = self._mp(q)
            J, dKps, dUps, dKv = (mpmath.matrix(a) for a in self._d_parts(*z))
            Ji = mpmath.inverse(J)
            alpha = mpmath.mpf(self.setup.alpha)
            out = {}
            for key, D in (("Kps", dKps), ("Ups", dUps), ("Kv", dKv),
                           ("total", dKps + dUps + alpha * dKv)):
                out[key] = _spec(Ji.T * (D - D.T) * Ji, self.n)
            return out


def _spec(A, n: int):
    """Spectral norm of an mpmath matrix."""
    E, _ = mpmath.eigsy(A.T * A)
    return mpmath.sqrt(max(E[i] for i in range(n)))
