"""The Lyapunov argument of Theorem 1, (35)-(43), as CasADi graphs for the audit.

Everything is a function of the closed-loop state (q, q̇, w) of (3) with the RN-PID law
(20)/(21), taken from :mod:`rnpid_verify.sim` (``build_closed_loop`` with the saturation
switched off, as the theorem assumes) and differentiated by CasADi's automatic
differentiation. Model matrices come from ``model.functions``, Υ of (13) from
``quantities.upsilon``, s(·) and s_I(·) from :class:`ShapingFunction`; T_s of (1) is the
derivative of s computed by AD. Nothing of the model is retyped here; what is written out
are the proof's own formulas, (26), (36)-(42), which are what the audit checks.

Two readings of V:

* **the proof's gradient field**: V0 of (36) as the proof differentiates it, treating the
  line integrals ∫Fᵀdx̃ as functions with gradient F. Its "derivative" V̇_G is exact when F
  is a gradient field and is the derivative the proof computes in (38) otherwise;
* **the path-integral V**: V0 with each line integral taken along the straight joint-space
  segment from q_e to q (dx̃ = J(q) dq; Ω is convex, so the segment stays in Ω). This is a
  genuine function of the state whatever F is, and V̇_path is its exact time derivative.
  The segment integral is Gauss-Legendre on pieces split where the segment crosses a kink
  |x̃_i| = ε_i of s (:func:`~.fields.split_segment_integral`), so it is exact to
  rounding for the smooth pieces and stays differentiable; the 50-digit re-checks use
  adaptive quadrature split at the same kinks.

U(ϖ) of (29) is, for diagonal K_I, the sum of one-dimensional integrals of Ψ_i split at
the kinks ±ε_I of s_I. Where (27) has no solution w_0 (condition (28) fails), U is taken
relative to w = 0 and is unbounded below: the audit reports that separately.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .. import theorem1 as t1
from ..config import Config
from ..derivations.codegen import to_casadi
from ..derivations.model import ArmModel
from ..derivations.shaping import ShapingFunction
from ..sim.closed_loop import PlantSwitches, build_closed_loop
from .fields import gauss_legendre, one_form, split_segment_integral

__all__ = ["LyapunovSetup", "build_lyapunov", "STATE_TERMS", "LIGHT_TERMS", "spectral_norm",
           "sym_lambda_max", "CONSTANT_KEYS"]

# Constants of the certificate the bounds (40)-(42) use (their rigorous upper bounds).
CONSTANT_KEYS = ("p", "k_c", "mu_bar", "eta", "sup_lambda_max_Jhat_invT_Kv_Jhat_inv",
                 "sup_norm_Jhat_invT_M", "sup_norm_Jhat_T", "sup_norm_Jhat_inv")

# Scalars of one state, in the order of the ``terms`` function's output.
STATE_TERMS = (
    "Vdot_G",          # derivative of V as the proof differentiates (36) (gradient field G)
    "Vdot_path",       # exact derivative of the path-integral V
    "V38_printed",     # (38) with U̇ = [ẋ + αs]ᵀK_IΨ as printed (q̈, Ṁ read for q̇, M)
    "V38_wdot",        # (38) with U̇ = Ψᵀ K_I ẇ, ẇ = Ĵq̇ + αs of (21)
    "V39",             # (39)
    "missing_cross",   # α sᵀ d(Ĵ⁻ᵀM)/dt q̇: the q-derivative of the cross term, not in (38)
    "U_discrepancy",   # q̇ᵀ(J − Ĵ)ᵀK_IΨ = printed U̇ − Ψᵀ K_I ẇ
    "lhs40", "rhs40",  # ẋᵀT_sĴ⁻ᵀMq̇ and ρ̄[p + ‖Ĵᵀ(q)‖]‖Ĵ⁻ᵀM‖_M‖q̇‖²
    "lhs41", "rhs41_printed",  # |q̇ᵀCᵀĴ⁻¹s| and k_c ρ̄ ε̄ √n ‖Ĵ⁻¹(q)‖
    "rhs42",           # −q̇ᵀ[K_v − αηI]q̇ − αsᵀ[K_p − μ̄I]s + p[λ_M{K_p} + αλ̄ + μ̄]‖q̇‖‖s‖
    "V_path",          # the path-integral V
    "qdd_residual",    # ‖q̈ of the tool's closed loop − q̈ of (24)‖
    "dVdot_dw",        # ‖∂V̇_G/∂w‖: V̇ does not depend on ϖ when the Ψ terms cancel
    "qd_sq", "s_sq",   # ‖q̇‖², ‖s(x̃)‖²
    "xt_sq",           # ‖x̃‖²
)


# The state scalars that need no line integral (cheaper to evaluate and differentiate).
LIGHT_TERMS = tuple(k for k in STATE_TERMS if k not in ("Vdot_path", "V_path"))


def spectral_norm(A) -> ca.SX:
    """‖A‖₂ = sqrt(λ_max(AᵀA)) of an SX matrix with at most 3 columns (closed forms)."""
    return ca.sqrt(ca.fmax(sym_lambda_max(ca.mtimes(A.T, A)), 0))


def sym_lambda_max(S) -> ca.SX:
    """Largest eigenvalue of a symmetric SX matrix of size 1, 2 or 3 (closed forms; the 3x3
    one is the trigonometric solution of the characteristic cubic)."""
    n = S.shape[0]
    if n == 1:
        return S[0, 0]
    if n == 2:
        a, b, d = S[0, 0], S[0, 1], S[1, 1]
        return (a + d) / 2 + ca.sqrt(((a - d) / 2) ** 2 + b**2)
    if n == 3:
        m = ca.trace(S) / 3
        K = S - m * ca.SX.eye(3)
        p2 = ca.sumsqr(K) / 6
        pp = ca.sqrt(ca.fmax(p2, 1e-300))
        r = ca.det(K / pp) / 2
        phi = ca.acos(ca.fmin(1, ca.fmax(-1, r))) / 3
        return m + 2 * pp * ca.cos(phi)
    raise ValueError("sym_lambda_max: size 1, 2 or 3 only")


@dataclass(frozen=True, eq=False)
class LyapunovSetup:
    """The closed loop, V and its derivatives for one configuration (see the module notes).

    Functions (CasADi, numeric inputs):

    ``terms(q, qd, w)``      -> the scalars of :data:`STATE_TERMS`;
    ``quad_G(q)``, ``quad_path(q)`` -> (a, b, Q): V̇ = a + bᵀq̇ + q̇ᵀQq̇ at ϖ = 0;
    ``V0min(q)``             -> (min over q̇ of V0_path, attained at q̇ = −αĴ⁻¹s, and that
                                value / ‖q − q_e‖²); ``qd_min_V0(q)`` -> that q̇;
    ``V_grad(q, qd, w)``     -> ∇V_path with respect to the state (q, q̇, w);
    ``hessians(q)``          -> H_true, M, MĴ⁻¹, Ĵ⁻ᵀK_vĴ⁻¹, Ĵ⁻ᵀMĴ⁻¹, diag T_s at q̇ = 0, and
                                ``hessian_path(q)`` -> H_path (see :func:`build_lyapunov`);
    fields ``F_Kps``, ``F_Ups``, ``F_Kv``, ``F_Ups_J``, ``F_Kv_J``, ``F_total`` of q and the
    1-form ``omega`` = JᵀF_total.
    """

    config: Config
    model: ArmModel
    n: int
    q_e: np.ndarray
    x_d: np.ndarray
    w0: np.ndarray                # w_0 of (27); NaN on axes where (27) has no solution
    w_ref: np.ndarray             # w_0 where it exists, else 0: the base point of U
    psi_offset: np.ndarray        # K_I⁻¹Ĵ⁻ᵀ(q_e)g(q_e) of (26)
    gravity_at_qe: np.ndarray     # Ĵ⁻ᵀ(q_e) g(q_e)
    alpha: float
    K_p: np.ndarray
    K_v: np.ndarray
    K_I: np.ndarray
    s: ShapingFunction
    s_I: ShapingFunction
    constants: dict
    functions: dict = field(default_factory=dict)
    rule: tuple = ()
    K_I_diagonal: bool = True

    @property
    def w0_exists(self) -> bool:
        """Whether (27) has a solution w_0 (which (28) guarantees)."""
        return bool(np.all(np.isfinite(self.w0)))

    def f(self, name: str) -> ca.Function:
        return self.functions[name]

    def terms(self, q, qd, w, *, light: bool = False) -> dict[str, np.ndarray]:
        """The scalars of :data:`STATE_TERMS` (:data:`LIGHT_TERMS` with ``light``) at states
        given as rows (N, n) of q, q̇, w."""
        Q, D, W = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, w))
        N = Q.shape[0]
        names = LIGHT_TERMS if light else STATE_TERMS
        fun = self.functions["terms_light" if light else "terms"].map(N)
        out = np.asarray(fun(Q.T, D.T, W.T))
        return {k: out[i].ravel() for i, k in enumerate(names)}


def _diag_is(A: np.ndarray) -> bool:
    return bool(np.allclose(A, np.diag(np.diag(A)), rtol=0, atol=0))


def build_lyapunov(config: Config, model: ArmModel, q_e: np.ndarray, constants: dict,
                   upsilon_expr, upsilon_symbols, *, nodes: int = 8,
                   panels: int = 4) -> LyapunovSetup:
    """Assemble :class:`LyapunovSetup`.

    ``constants`` maps the names of :data:`CONSTANT_KEYS` to rigorous upper bounds (None when
    not established: the bounds that need them are NaN). ``upsilon_expr`` is Υ of (13) as a
    SymPy matrix in ``upsilon_symbols`` = q then q_e (``quantities.upsilon``).
    """
    n = model.n
    fn = model.functions
    gains = config.gains()
    Kp, Kv, KI = (np.asarray(gains[k], dtype=float) for k in ("K_p", "K_v", "K_I"))
    alpha = float(config.controller.alpha)
    s = ShapingFunction.from_config(config.shaping("s"))
    s_I = ShapingFunction.from_config(config.shaping("s_I"))
    q_e = np.asarray(q_e, dtype=float)
    x_d = np.asarray(config.task.x_d, dtype=float)
    Jh_e = np.asarray(fn.Jhat(q_e))
    g_e = np.asarray(fn.g(q_e)).ravel()
    c_e = np.linalg.solve(Jh_e.T, g_e)                     # Ĵ⁻ᵀ(q_e) g(q_e)
    psi_offset = np.linalg.solve(KI, c_e)
    w0 = s_I.inverse(-psi_offset)                           # (27)
    w_ref = np.where(np.isfinite(w0), w0, 0.0)
    rho_bar, eps_bar = max(s.rho), max(s.eps)
    c = {k: (float(v) if v is not None and math.isfinite(v) else float("nan"))
         for k, v in constants.items()}

    q, qd, w = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("w", n)
    xs = ca.SX.sym("xs", n)
    s_fun = ca.Function("s", [xs], [s.casadi(xs), ca.diag(ca.jacobian(s.casadi(xs), xs))])
    M, J, Jh, g = fn.M(q), fn.J(q), fn.Jhat(q), fn.g(q)
    Jhi = ca.inv(Jh)
    xt = fn.x(q) - ca.DM(x_d)
    S, ts = s_fun(xt)
    Ts = ca.diag(ts)
    Kp_, Kv_, KI_ = ca.DM(Kp), ca.DM(Kv), ca.DM(KI)
    Ups = to_casadi(list(upsilon_symbols), upsilon_expr,
                    [q[i] for i in range(n)] + [float(v) for v in q_e])
    Jinv = ca.inv(J)
    F_Kps = ca.mtimes(Kp_, S)
    F_Kv = ca.mtimes(Jhi.T, ca.mtimes(Kv_, ca.mtimes(Jhi, S)))
    F1 = F_Kps + Ups
    F_total = F1 + alpha * F_Kv
    # The special case Ĵ = J: Υ_J = J⁻ᵀg − J⁻ᵀ(q_e)g(q_e), and J⁻ᵀK_vJ⁻¹s.
    J_e = np.asarray(fn.J(q_e))
    Ups_J = ca.mtimes(Jinv.T, g) - ca.DM(np.linalg.solve(J_e.T, g_e))
    F_Kv_J = ca.mtimes(Jinv.T, ca.mtimes(Kv_, ca.mtimes(Jinv, S)))
    funcs = {
        "F_Kps": ca.Function("F_Kps", [q], [F_Kps]),
        "F_Ups": ca.Function("F_Ups", [q], [Ups]),
        "F_Kv": ca.Function("F_Kv", [q], [F_Kv]),
        "F_Ups_J": ca.Function("F_Ups_J", [q], [Ups_J]),
        "F_Kv_J": ca.Function("F_Kv_J", [q], [F_Kv_J]),
        "F_total": ca.Function("F_total", [q], [F_total]),
    }
    omega = one_form(funcs["F_total"], fn.J)
    funcs["omega"] = omega
    rule = gauss_legendre(nodes, panels)
    x_err = ca.Function("x_error", [q], [xt])
    kinks = [None if (math.isinf(e) or s.shape == "tanh") else float(e) for e in s.eps]
    Phi = split_segment_integral(omega, q_e, q, x_err, fn.J, kinks, grid=panels,
                                 nodes=nodes)
    # V0: the genuine parts ½q̇ᵀMq̇ + α sᵀĴ⁻ᵀMq̇ and the line integrals.
    f_gen = 0.5 * ca.dot(qd, ca.mtimes(M, qd)) + alpha * ca.dot(S, ca.mtimes(Jhi.T,
                                                                           ca.mtimes(M, qd)))
    # U(ϖ) of (29): ∇U = K_IΨ, Ψ = s_I(w) + K_I⁻¹Ĵ⁻ᵀ(q_e)g(q_e) (26).
    Psi = s_I.casadi(w) + ca.DM(psi_offset)
    K_I_diag = _diag_is(KI)
    U = _potential_U(s_I, KI, w_ref, psi_offset, w, K_I_diag, rule)
    V_path = Phi + f_gen + U
    funcs["U"] = ca.Function("U", [w], [U])
    funcs["Phi"] = ca.Function("Phi", [q], [Phi])
    # Closed loop (3) + (20)/(21), saturation off, no friction, disturbance or noise.
    loop = build_closed_loop(model, config, "rnpid", PlantSwitches(saturation=False))
    xi = ca.vertcat(q, qd, w)
    rates = loop.ode(xi, ca.DM.zeros(loop.nu))
    qdd = rates[n:2 * n]
    wdot = rates[2 * n:3 * n]
    xdot = ca.mtimes(J, qd)
    dfdq, dfdqd = ca.gradient(f_gen, q), ca.gradient(f_gen, qd)
    Vdot_G = (ca.dot(dfdq, qd) + ca.dot(dfdqd, qdd) + ca.dot(F_total, xdot)
              + ca.dot(ca.mtimes(KI_, Psi), wdot))
    Vdot_path = ca.dot(ca.gradient(V_path, xi), rates)
    # The proof's printed formulas.
    C = fn.C(q, qd)
    Mdot = ca.reshape(ca.mtimes(ca.jacobian(ca.vec(M), q), qd), n, n)
    JhiT_M = ca.mtimes(Jhi.T, M)
    JhiT_M_dot = ca.reshape(ca.mtimes(ca.jacobian(ca.vec(JhiT_M), q), qd), n, n)
    KvJ = ca.mtimes(Jhi.T, ca.mtimes(Kv_, Jhi))
    KIPsi = ca.mtimes(KI_, Psi)
    common38 = (ca.dot(qd + alpha * ca.mtimes(Jhi, S), ca.mtimes(M, qdd))
                + alpha * ca.dot(xdot, ca.mtimes(Ts, ca.mtimes(JhiT_M, qd)))
                + ca.dot(xdot, F1) + 0.5 * ca.dot(qd, ca.mtimes(Mdot, qd))
                + alpha * ca.dot(xdot, ca.mtimes(KvJ, S)))
    V38_printed = common38 + ca.dot(xdot + alpha * S, KIPsi)
    V38_wdot = common38 + ca.dot(ca.mtimes(Jh, qd) + alpha * S, KIPsi)
    dJ = J - Jh
    V39 = (-ca.dot(qd, ca.mtimes(Kv_, qd)) - alpha * ca.dot(ca.mtimes(C, qd),
                                                            ca.mtimes(Jhi, S))
           + alpha * ca.dot(xdot, ca.mtimes(Ts, ca.mtimes(JhiT_M, qd)))
           + ca.dot(ca.mtimes(dJ, qd), F1) - alpha * ca.dot(S, ca.mtimes(Kp_, S))
           + alpha * ca.dot(ca.mtimes(dJ, qd), ca.mtimes(KvJ, S)) - alpha * ca.dot(S, Ups))
    missing = alpha * ca.dot(S, ca.mtimes(JhiT_M_dot, qd))
    U_disc = ca.dot(ca.mtimes(dJ, qd), KIPsi)
    qd_sq, s_sq = ca.dot(qd, qd), ca.dot(S, S)
    lhs40 = ca.dot(xdot, ca.mtimes(Ts, ca.mtimes(JhiT_M, qd)))
    # The right sides of (41) and (40) are η's two terms with the norms at q.
    rhs41, cross40 = t1.eta_terms(c["k_c"], c["p"], spectral_norm(Jhi), spectral_norm(Jh.T),
                                  c["sup_norm_Jhat_invT_M"], rho_bar, eps_bar, math.sqrt(n))
    rhs40 = cross40 * qd_sq
    lhs41 = ca.fabs(ca.dot(ca.mtimes(C, qd), ca.mtimes(Jhi, S)))
    lam_Kp = float(np.linalg.eigvalsh((Kp + Kp.T) / 2).max())
    cst = t1.coupling_42(c["p"], lam_Kp, alpha, c["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"],
                         c["mu_bar"])
    (R11, _), (_, R22) = t1.r42_blocks(Kv_, Kp_, alpha, c["eta"], c["mu_bar"], cst,
                                        ca.DM.eye(n))
    rhs42 = t1.vdot_bound_42(ca.dot(qd, ca.mtimes(R11, qd)), ca.dot(S, ca.mtimes(R22, S)), cst,
                             ca.sqrt(qd_sq), ca.sqrt(s_sq))
    # (24): M q̈ = −Cq̇ − K_vq̇ − Ĵᵀ(K_p s + Υ + K_IΨ), against the tool's closed loop.
    qdd24 = ca.solve(M, -ca.mtimes(C, qd) - ca.mtimes(Kv_, qd)
                     - ca.mtimes(Jh.T, F1 + KIPsi))
    qdd_res = ca.norm_2(qdd - qdd24)
    dVdw = ca.norm_2(ca.gradient(Vdot_G, w))
    out = [Vdot_G, Vdot_path, V38_printed, V38_wdot, V39, missing, U_disc, lhs40, rhs40,
           lhs41, rhs41, rhs42, V_path, qdd_res, dVdw, qd_sq, s_sq, ca.dot(xt, xt)]
    funcs["terms"] = ca.Function("terms", [q, qd, w], out)
    light = dict(zip(STATE_TERMS, out))
    funcs["terms_light"] = ca.Function("terms_light", [q, qd, w],
                                       [light[k] for k in LIGHT_TERMS])
    # V̇ = a + bᵀq̇ + q̇ᵀQq̇ (at ϖ = 0): every cubic term cancels by (7).
    at0 = {"qd": ca.DM.zeros(n), "w": ca.DM(w_ref)}
    for name, Vd in (("G", Vdot_G), ("path", Vdot_path)):
        a = ca.substitute(ca.substitute(Vd, qd, at0["qd"]), w, at0["w"])
        b = ca.substitute(ca.substitute(ca.gradient(Vd, qd), qd, at0["qd"]), w, at0["w"])
        Hq = ca.substitute(ca.substitute(ca.hessian(Vd, qd)[0], qd, at0["qd"]), w, at0["w"])
        Qm = 0.5 * (Hq + Hq.T) / 2
        funcs[f"quad_{name}"] = ca.Function(f"quad_{name}", [q], [a, b, Qm])
        sup = a - 0.25 * ca.dot(b, ca.solve(Qm, b))
        dq2 = ca.dot(q - ca.DM(q_e), q - ca.DM(q_e))
        funcs[f"sup_qd_{name}"] = ca.Function(f"sup_qd_{name}", [q],
                                              [sup / dq2, sym_lambda_max(Qm), sup])
    # min over q̇ of V0_path at fixed q: q̇* = −αĴ⁻¹s, value Φ − ½α² sᵀĴ⁻ᵀMĴ⁻¹s.
    MJ = ca.mtimes(Jhi.T, ca.mtimes(M, Jhi))
    V0min = Phi - 0.5 * alpha**2 * ca.dot(S, ca.mtimes(MJ, S))
    dq2 = ca.dot(q - ca.DM(q_e), q - ca.DM(q_e))
    funcs["V0min"] = ca.Function("V0min", [q], [V0min, V0min / dq2])
    # Hessians at q̇ = 0: the Jacobian of the proof's G = (∂V0/∂q̇, ∂V0/∂x̃), and the true
    # Hessian of the path-integral V0, both in (q̇, x̃) coordinates (∂/∂x̃ = ∂/∂q J⁻¹).
    G_qd = dfdqd
    G_x = ca.mtimes(Jinv.T, dfdq) + F_total
    V0_path = Phi + f_gen
    P_qd = ca.gradient(V0_path, qd)
    P_x = ca.mtimes(Jinv.T, ca.gradient(V0_path, q))

    def block(Gq, Gx):
        top = ca.horzcat(ca.jacobian(Gq, qd), ca.mtimes(ca.jacobian(Gq, q), Jinv))
        bot = ca.horzcat(ca.jacobian(Gx, qd), ca.mtimes(ca.jacobian(Gx, q), Jinv))
        return ca.substitute(ca.vertcat(top, bot), qd, ca.DM.zeros(n))

    H_true, H_path = block(G_qd, G_x), block(P_qd, P_x)
    funcs["hessians"] = ca.Function("hessians", [q], [H_true, M, ca.mtimes(M, Jhi), KvJ, MJ,
                                                     ts])
    funcs["hessian_path"] = ca.Function("hessian_path", [q], [H_path])
    funcs["x_error"] = x_err
    funcs["qd_min_V0"] = ca.Function("qd_min_V0", [q], [-alpha * ca.mtimes(Jhi, S)])
    funcs["V_grad"] = ca.Function("V_grad", [q, qd, w], [ca.gradient(V_path, xi)])
    return LyapunovSetup(config=config, model=model, n=n, q_e=q_e, x_d=x_d, w0=w0,
                         w_ref=w_ref, psi_offset=psi_offset,
                         gravity_at_qe=c_e, alpha=alpha, K_p=Kp, K_v=Kv, K_I=KI, s=s,
                         s_I=s_I, constants=c, functions=funcs, rule=rule,
                         K_I_diagonal=K_I_diag)


def _potential_U(s_I: ShapingFunction, KI: np.ndarray, w_ref: np.ndarray,
                 psi_offset: np.ndarray, w, diagonal: bool, rule) -> ca.SX:
    """U of (29), ∇U = K_IΨ with Ψ(w) = s_I(w) + K_I⁻¹Ĵ⁻ᵀ(q_e)g(q_e) of (26), and U = 0 at
    ``w_ref`` (w_0 of (27) where it exists). With K_I diagonal, U = Σ_i K_I,ii
    ∫_{w_ref,i}^{w_i} Ψ_i(ω) dω, each integral split at the kinks ±ε_I,i (Gauss-Legendre is
    exact to rounding on each smooth piece). Otherwise (K_IΨ is then no gradient in general)
    the straight-line integral in w from w_ref."""
    n = KI.shape[0]
    t, wt = rule

    def entry(i, v):
        e = ca.SX.zeros(n)
        e[i] = v
        return s_I.casadi(e)[i] + float(psi_offset[i])

    if not diagonal:
        d = w - ca.DM(w_ref)
        Psi_at = lambda v: s_I.casadi(v) + ca.DM(psi_offset)
        return sum(float(wk) * ca.dot(ca.mtimes(ca.DM(KI),
                                                Psi_at(ca.DM(w_ref) + float(tk) * d)), d)
                   for tk, wk in zip(t, wt))
    clip = lambda x, lo, hi: ca.fmin(ca.fmax(x, lo), hi)
    total = ca.SX(0)
    for i in range(n):
        a, b = float(w_ref[i]), w[i]
        eps = s_I.eps[i]
        # Oriented pieces a -> kinks -> b (widths carry the sign of b − a), so that AD gives
        # ∂U/∂w_i = K_I,ii Ψ_i(w) everywhere, also at w = w_ref.
        if math.isinf(eps):
            cuts = [ca.SX(a), b]
        else:
            up = b >= a
            cuts = [ca.SX(a), ca.if_else(up, clip(-eps, a, b), clip(eps, b, a)),
                    ca.if_else(up, clip(eps, a, b), clip(-eps, b, a)), b]
        part = ca.SX(0)
        for left, right in zip(cuts[:-1], cuts[1:]):
            width = right - left
            part += sum(float(wk) * width * entry(i, left + float(tk) * width)
                        for tk, wk in zip(t, wt))
        total += float(KI[i, i]) * part
    return total
