"""The individual checks of the proof audit (see :mod:`rnpid_verify.audit`)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import sympy as sp

from .. import theorem1 as t1
from ..config import Config
from ..derivations.codegen import to_arb
from ..derivations.model import ArmModel, exact
from ..sim.closed_loop import PlantSwitches, build_closed_loop
from ..verify.boxes import point_balls
from ..verify.certify import Verification
from ..verify.conditions import q33_template
from ..verify.rigorous_linalg import lambda_min_lower
from .fields import field_asymmetry, loop_integral
from .lyapunov import (
    CONSTANT_KEYS,
    LIGHT_TERMS,
    STATE_TERMS,
    LyapunovSetup,
    build_lyapunov,
)
from .recheck import HighPrecision
from .result import (
    RIGOROUS,
    SAMPLED,
    SYMBOLIC,
    AuditFinding,
    AuditStatus,
    Counterexample,
)
from .search import RECHECK_RELATIVE_FLOOR, Recheck, falsify
from .symbolic import derivative_identities

__all__ = ["AuditContext", "run_checks", "ASYMMETRY_TOL", "IDENTITY_TOL"]

# Relative asymmetry ‖A − Aᵀ‖/‖A‖ below this counts as a symmetric Jacobian: the AD
# Jacobians are exact to rounding (about 1e-15 relative), and any genuine asymmetry of a
# model field is many orders larger.
ASYMMETRY_TOL = 1e-9
# Relative residual below which two double evaluations of one quantity agree (identities
# checked on samples: rounding of sums of terms of size ~scale).
IDENTITY_TOL = 1e-9
# Normalised searches (value / ‖q − q_e‖²) leave out a ball of this radius, relative to the
# diagonal of Ω's box, around q_e, where the ratio is 0/0 and rounding dominates.
EQUILIBRIUM_EXCLUSION = 1e-4
# Fraction of the Ω samples drawn near q_e (within 5 % of the diagonal), where the sign of
# V̇ is decided by the quadratic terms that (34) is about.
NEAR_EQUILIBRIUM_FRACTION = 0.15
# An increase of V between output samples of a simulation counts when above this, relative
# to V(0): the integrator's tolerances (rtol 1e-8) make V accurate to about 1e-8 relative.
V_INCREASE_TOL = 1e-7
# Simulated time of the audit's own runs [s] and the stride cap (states checked per run).
SIM_T_FINAL = 30.0
SIM_POINTS = 1000
# Points of Ω at which the Hessian of the path-integral V0 is evaluated (it differentiates
# twice through the split quadrature, the costliest function of the audit).
HESSIAN_PATH_POINTS = 300
# Scale factor of q̇ along the positive eigenvector when V̇ is unbounded above in q̇.
UNBOUNDED_QD = 10.0

PATH_V = "path-integral V"
PROOF_G = "proof's gradient field"


def _floats(v) -> list[float]:
    return [float(x) for x in np.asarray(v, dtype=float).ravel()]


@dataclass(eq=False)
class AuditContext:
    """Shared state of one audit run."""

    config: Config
    model: ArmModel
    verification: Verification
    setup: LyapunovSetup | None
    samples: int
    seed: int
    starts: int
    thorough: bool
    qd_max: float
    varpi_max: float
    quadrature: str = ""
    why_unavailable: str = ""
    Q: np.ndarray | None = None
    _hp: HighPrecision | None = None
    seconds: dict = field(default_factory=dict)

    @classmethod
    def create(cls, config: Config, model: ArmModel, verification: Verification, *,
               samples: int, seed: int, starts: int, thorough: bool, qd_max: float,
               varpi_max: float | None) -> AuditContext:
        eps_I = [float(e) for e in config.shaping("s_I")["eps"]]
        vmax = float(varpi_max) if varpi_max is not None else (
            10.0 if any(math.isinf(e) for e in eps_I) else 2.0 * max(eps_I))
        ctx = cls(config, model, verification, None, samples, seed, starts, thorough, qd_max,
                  vmax)
        eq = verification.equilibrium
        if eq is None or not math.isfinite(eq.radius):
            ctx.why_unavailable = "no isolated equilibrium q_e in Ω was established"
            return ctx
        consts = {}
        for k in CONSTANT_KEYS:
            b = verification.constants.get(k)
            consts[k] = None if b is None else b.upper
        t = time.perf_counter()
        nodes, panels = (10, 8) if thorough else (8, 4)
        ctx.quadrature = f"{panels} intervals, split at the kinks of s, {nodes} nodes per piece"
        ctx.setup = build_lyapunov(config, model, eq.center, consts,
                                   verification.quantities.upsilon,
                                   list(verification.quantities.q) +
                                   list(verification.quantities.qe), nodes=nodes,
                                   panels=panels)
        ctx.seconds["build"] = time.perf_counter() - t
        ctx.Q = ctx.omega_samples(samples, seed)
        if ctx.Q.shape[0] == 0:
            ctx.why_unavailable = "no sample point of Ω was found"
        return ctx

    # ------------------------------------------------------------------ helpers
    @property
    def n(self) -> int:
        return self.model.n

    @property
    def region(self):
        return self.verification.region

    @property
    def q_e(self) -> np.ndarray:
        return self.setup.q_e

    @property
    def diameter(self) -> float:
        return float(np.linalg.norm(self.region.box.widths)) or 1.0

    @property
    def hp(self) -> HighPrecision:
        if self._hp is None:
            t = time.perf_counter()
            self._hp = HighPrecision(self.setup, self.model, self.verification.quantities)
            self.seconds["recheck_build"] = time.perf_counter() - t
        return self._hp

    def omega_samples(self, k: int, seed: int) -> np.ndarray:
        """k points of Ω (float membership), a fraction of them near q_e, plus q_e's
        neighbours on the coordinate axes."""
        rng = np.random.default_rng(seed)
        box, n = self.region.box, self.n
        out = []
        for _ in range(20):
            Z = box.lower + box.widths * rng.random((4 * k, n))
            out.append(Z[self.region.feasible_mask(Z)])
            if sum(len(z) for z in out) >= k:
                break
        Z = np.vstack(out)[:k] if out else np.zeros((0, n))
        r = 0.05 * self.diameter
        near = self.q_e + r * (2 * rng.random((int(NEAR_EQUILIBRIUM_FRACTION * k) + 1, n)) - 1)
        near = near[self.region.feasible_mask(near)]
        return np.vstack([Z, near])

    def far_from_qe(self, Q: np.ndarray) -> np.ndarray:
        return np.linalg.norm(Q - self.q_e, axis=1) > EQUILIBRIUM_EXCLUSION * self.diameter

    def constraint_fn(self, dim: int) -> ca.Function | None:
        """The constraints of Ω on the first n of ``dim`` search coordinates."""
        z = ca.MX.sym("z", dim)
        h = self.region.casadi_constraints(z[:self.n])
        if not h:
            return None
        return ca.Function("h", [z], [ca.vertcat(*h)])

    def state(self, q, qd=None, w=None) -> dict:
        q = _floats(q)
        qd = [0.0] * self.n if qd is None else _floats(qd)
        w = _floats(self.setup.w_ref) if w is None else _floats(w)
        varpi = ([a - b for a, b in zip(w, _floats(self.setup.w0))] if self.setup.w0_exists
                 else None)
        return {"q": q, "qd": qd, "w": w, "varpi": varpi}

    def terms_mx(self, q, qd, w=None, *, light: bool = False) -> dict:
        """The state scalars as MX expressions of (q, q̇, w) (w = w_ref by default)."""
        w = ca.DM(self.setup.w_ref) if w is None else w
        out = self.setup.f("terms_light" if light else "terms")(q, qd, w)
        return dict(zip(LIGHT_TERMS if light else STATE_TERMS, out))


def _finding(fid, name, step, status, method, detail, numbers=None, witness=None
             ) -> AuditFinding:
    return AuditFinding(name, step, AuditStatus(status), method, detail, numbers or {},
                        witness, id=fid)


def _unevaluated(fid, name, step, res, numbers=None) -> AuditFinding:
    """INCONCLUSIVE: not one sampled state could be evaluated, so nothing was searched."""
    return _finding(fid, name, step, "INCONCLUSIVE", SAMPLED,
                    f"no state could be evaluated ({'; '.join(res.notes) or 'no sample'}; "
                    f"{res.samples} points): nothing was searched, nothing is known",
                    (numbers or {}) | {"samples": res.samples})


def _lyap_id(base: str, lyap: str) -> str:
    return f"{base}_{'G' if lyap == PROOF_G else 'path'}"


def _fmt(x: float, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return str(x)
    return f"{x:.{digits}g}"


# ---------------------------------------------------------------------------- step 1: (36)
def check_fields(ctx: AuditContext) -> list[AuditFinding]:
    st, Q, J = ctx.setup, ctx.Q, ctx.model.functions.J
    asym = {k: field_asymmetry(st.f(k), J, Q)
            for k in ("F_Kps", "F_Ups", "F_Kv", "F_total", "F_Ups_J", "F_Kv_J")}
    out = []
    Kp_diag = bool(np.allclose(st.K_p, np.diag(np.diag(st.K_p)), rtol=0, atol=0))
    a = asym["F_Kps"]
    out.append(_finding(
        "gradient_kp", "K_p s(x̃) is a gradient field", "(36)",
        "OK" if Kp_diag else ("GAP" if a.relative > ASYMMETRY_TOL else "OK"),
        SYMBOLIC if Kp_diag else SAMPLED,
        ("K_p is diagonal, so K_p s(x̃) = ∇ Σ_i K_p,ii ∫_0^{x̃_i} s_i: its Jacobian K_p T_s is "
         "symmetric for every diagonal T_s." if Kp_diag else
         f"K_p is not diagonal: K_p T_s is symmetric for every T_s only when K_p is diagonal; "
         f"sampled on Ω, ‖A − Aᵀ‖/‖A‖ reaches {_fmt(a.relative)} (0 wherever T_s = ρI with "
         f"equal ρ_i)."),
        {"K_p_diagonal": Kp_diag, "sampled_abs": a.absolute, "sampled_rel": a.relative,
         "points": a.points}))
    w_tot = asym["F_total"].witness_q
    hp_asym = ctx.hp.asymmetry(w_tot) if w_tot is not None else {"total": math.nan}
    for key, name, special, what in (
            ("Ups", "Ĵ⁻ᵀ(q)g(q) − Ĵ⁻ᵀ(q_e)g(q_e) is a gradient field", "F_Ups_J",
             "With Ĵ = J it is one: J⁻ᵀg = ∇_x P(q(x)) for the potential energy P (sampled "
             "relative asymmetry {sp_rel} with Ĵ replaced by J, rounding)."),
            ("Kv", "Ĵ⁻ᵀK_vĴ⁻¹s(x̃) is a gradient field", "F_Kv_J",
             "Even with Ĵ = J the field J⁻ᵀK_vJ⁻¹s(x̃) is not one in general (sampled relative "
             "asymmetry {sp_rel}): its Jacobian carries ∂(J⁻ᵀK_vJ⁻¹)/∂x̃·s, symmetric only when "
             "J⁻ᵀK_vJ⁻¹ is constant (a Cartesian arm) and T_s commutes with it.")):
        a = asym[f"F_{key}"]
        w = a.witness_q
        hp = ctx.hp.asymmetry(w) if w is not None else None
        hp_abs = float(hp[key]) if hp is not None else math.nan
        rel_ok = a.relative <= ASYMMETRY_TOL
        confirmed = hp is not None and hp_abs > RECHECK_RELATIVE_FLOOR * max(
            1.0, a.norm_at_witness)
        status = "OK" if rel_ok else ("GAP" if confirmed else "INCONCLUSIVE")
        sp_rel = asym[special].relative
        extra_numbers = {}
        if key == "Ups" and rel_ok:
            why, diag = _why_gradient(ctx)
            what = what + why
            if diag is not None:
                extra_numbers["J_inv_Jhat_diagonal"] = diag
        detail = (f"A = ∂F/∂x̃ = ∂F/∂q·J⁻¹ on {a.points} points of Ω: largest ‖A − Aᵀ‖₂ = "
                  f"{_fmt(a.absolute)} at q = {np.round(w, 6).tolist() if w else None}, largest "
                  f"relative asymmetry ‖A − Aᵀ‖/‖A‖ = {_fmt(a.relative)}"
                  + (f"; re-checked at 50 digits: ‖A − Aᵀ‖₂ = {_fmt(hp_abs, 8)}. ∫Fᵀdx̃ depends "
                     f"on the path, so it defines no function of x̃." if not rel_ok else
                     ": symmetric to rounding.")
                  + " " + what.format(sp_rel=_fmt(sp_rel)))
        out.append(_finding(f"gradient_{key.lower()}", name, "(36)", status, SAMPLED, detail,
                            {"sampled_abs": a.absolute, "sampled_rel": a.relative,
                             "recheck_abs": hp_abs, "points": a.points,
                             "special_case_J_equals_Jhat_rel": sp_rel} | extra_numbers,
                            ctx.state(w) if w else None))
    KI_diag = st.K_I_diagonal
    out.append(_finding(
        "gradient_psi",
        "K_IΨ(ϖ) is a gradient field (29)", "(29)", "OK" if KI_diag else "GAP", SYMBOLIC,
        "K_I is diagonal, so K_IΨ(ϖ) = ∇ Σ_i K_I,ii ∫ Ψ_i(w) dw_i and a U of (29) exists (its "
        "positivity, Proposition 2, is checked under (30))." if KI_diag else
        "K_I is not diagonal: the Jacobian K_I T_sI of K_IΨ is not symmetric for unequal slopes "
        "of s_I, so (29) defines no U; the audit uses the straight-line integral in ϖ.",
        {"K_I_diagonal": KI_diag}))
    # Summary: is V0 a function, and by how much do two paths disagree?
    tot = asym["F_total"]
    wq = np.asarray(tot.witness_q) if tot.witness_q is not None else None
    numbers = {"sampled_abs": tot.absolute, "sampled_rel": tot.relative,
               "recheck_abs": float(hp_asym["total"])}
    status = "OK"
    detail = "The integrand K_p s + Υ + αĴ⁻ᵀK_vĴ⁻¹s of (36) is a gradient field on Ω."
    witness = None
    if tot.relative > ASYMMETRY_TOL and wq is not None:
        status = "GAP"
        circ, rel, qa = _path_dependence(ctx, wq)
        numbers.update({"circulation": circ, "circulation_rel_to_Phi": rel,
                        "Phi_at_witness": float(ctx.setup.f("Phi")(wq)),
                        "second_path_via": _floats(qa)})
        witness = ctx.state(wq)
        detail = (f"V0 of (36) is not a function of (q̇, x̃): its integrand "
                  f"K_p s + Υ + αĴ⁻ᵀK_vĴ⁻¹s has a non-symmetric Jacobian in x̃ (largest "
                  f"‖A − Aᵀ‖₂ = {_fmt(tot.absolute)}, relative {_fmt(tot.relative)}, re-checked "
                  f"at 50 digits: {_fmt(float(hp_asym['total']), 8)} at q = "
                  f"{np.round(wq, 6).tolist()}). Two paths from q_e to that q disagree: the "
                  f"direct segment and the one through q = {np.round(qa, 4).tolist()} differ by "
                  f"{_fmt(circ)} (N·m, V's units), {_fmt(100 * rel)} % of the line integral "
                  f"along the segment. Hence the Hessian (37), the convexity argument and the "
                  f"derivative (38) refer to no function. The audit defines V0 by the integral "
                  f"along the straight joint-space segment from q_e (Ω is convex) and audits "
                  f"that V; it also evaluates the proof's own derivative (the gradient field G).")
    out.append(_finding("v0_well_defined", "V0 of (36) is well defined", "(36)", status,
                        SAMPLED, detail, numbers,
                        witness))
    return out


def _why_gradient(ctx: AuditContext) -> tuple[str, list[float] | None]:
    """Why Ĵ⁻ᵀg can be a gradient although Ĵ ≠ J: Ĵ = J·D with D constant and diagonal
    (length errors with absolute angles) and g_i depending on q_i alone make
    Ĵ⁻ᵀg = J⁻ᵀ∇_q Σ_i P_i(q_i)/D_ii."""
    fn, Q, n = ctx.model.functions, ctx.Q, ctx.n
    N = Q.shape[0]
    J = _stacked(fn.J.map(N)(Q.T), N)
    Jh = _stacked(fn.Jhat.map(N)(Q.T), N)
    D = np.linalg.solve(J, Jh)
    if np.allclose(D, np.eye(n)[None], rtol=0, atol=1e-12):
        return "", None
    q = ca.SX.sym("q", n)
    dg = ca.Function("dg", [q], [ca.jacobian(fn.g(q), q)])
    G = _stacked(dg.map(N)(Q.T), N)
    off = lambda A: np.max(np.abs(A - np.einsum("kii->ki", A)[:, :, None] * np.eye(n)))
    d_var = float(np.max(np.abs(D - D[0])))
    if d_var < 1e-9 and off(D) < 1e-9 and off(G) < 1e-9:
        diag = [float(v) for v in np.diag(D[0])]
        return (f" Here Ĵ ≠ J, yet J(q)⁻¹Ĵ(q) = D = diag({np.round(diag, 6).tolist()}) is "
                f"constant on Ω (length errors only, absolute joint angles) and each g_i "
                f"depends on q_i alone, so Ĵ⁻ᵀg = J⁻ᵀ∇_q Σ_i P_i(q_i)/D_ii is again a gradient "
                f"in x; an orientation error of the task frame (Fig. 3(b)) breaks this."), diag
    return "", None


def _path_dependence(ctx: AuditContext, q_star: np.ndarray):
    """The largest circulation around triangles (q_e, q*, q_a) with q_a from the Ω samples
    spanning the largest areas, and q_a."""
    Q = ctx.Q
    a, b = ctx.q_e, q_star
    u = b - a
    V = Q - a
    if ctx.n == 1:
        return 0.0, 0.0, a
    # area of the triangle (a, b, q): ½ sqrt(|u|²|v|² − (u·v)²)
    area = 0.5 * np.sqrt(np.maximum(np.dot(u, u) * np.sum(V * V, 1) - (V @ u) ** 2, 0))
    best = np.argsort(-area)[:12]
    omega = ctx.setup.f("omega")
    phi = abs(float(ctx.setup.f("Phi")(b))) or 1.0
    out = (0.0, 0.0, a)
    for i in best:
        c = loop_integral(omega, np.vstack([a, b, Q[i]]))
        if abs(c) > abs(out[0]):
            out = (c, abs(c) / phi, Q[i])
    return out


# ---------------------------------------------------------------------------- step 1: (37)
def _stacked(v, N: int) -> np.ndarray:
    """Matrix outputs of a mapped CasADi function (r, N c) as an array (N, r, c)."""
    v = np.asarray(v)
    rows, cols = v.shape[0], v.shape[1] // N
    return v.reshape(rows, N, cols).transpose(1, 0, 2)


def _hessian_data(ctx: AuditContext, Q: np.ndarray) -> dict:
    n, N = ctx.n, Q.shape[0]
    res = ctx.setup.f("hessians").map(N)(Q.T)
    names = ("H_true", "M", "MJhi", "KvJ", "MJ")
    out = {k: _stacked(v, N) for k, v in zip(names, res)}
    out["ts"] = np.asarray(res[-1]).reshape(n, N).T
    return out


def _sym(A):
    return (A + np.swapaxes(A, -1, -2)) / 2


def _lam_min(A) -> np.ndarray:
    return np.linalg.eigvalsh(_sym(A))[..., 0]


def _h37(d: dict, ctx: AuditContext, T: np.ndarray, kv_factor: float) -> np.ndarray:
    """(37) at the samples with T_s = diag(T) (T of shape (N, n)) and the K_v term times
    ``kv_factor`` (1 as printed, α as (36) implies)."""
    st, n = ctx.setup, ctx.n
    Td = np.einsum("ki,ij->kij", T, np.eye(n))
    (A, B), (C, D) = t1.h37_blocks(d["M"], d["MJhi"], st.K_p, d["KvJ"], st.constants["mu_bar"],
                                   Td, st.alpha, np.eye(n), kv_factor)
    return np.concatenate([np.concatenate([A, B], axis=2), np.concatenate([C, D], axis=2)],
                          axis=1)


def _q33(d: dict, ctx: AuditContext, T: np.ndarray, kv_factor: float) -> np.ndarray:
    """Q of (33) at the samples (:func:`rnpid_verify.theorem1.q33`), T_s = diag(T)."""
    st, n = ctx.setup, ctx.n
    Td = np.einsum("ki,ij->kij", T, np.eye(n))
    return t1.q33(st.K_p, d["KvJ"], Td, d["MJ"], st.constants["mu_bar"], st.alpha, kv_factor)


def check_hessian(ctx: AuditContext) -> list[AuditFinding]:
    """(37): the α factor of the K_v term, (37) against the Jacobian of the proof's gradient
    field and the Hessian of the path-integral V0, and T_s = 0 (see :func:`_check_T_s`)."""
    st = ctx.setup
    Q = ctx.Q
    d = _hessian_data(ctx, Q)
    out = []
    mu = st.constants["mu_bar"]
    if not math.isfinite(mu):
        return [_finding("hessian_37", "(37) is the Hessian of V0", "(37)", "INCONCLUSIVE", SAMPLED,
                         "μ̄ has no rigorous upper bound in the certificate.")]
    rho = np.asarray(st.s.rho)
    T_full = np.tile(rho, (Q.shape[0], 1))
    # The α factor of the K_v term.
    q33_p = np.linalg.eigvalsh(_q33(d, ctx, T_full, 1.0))[:, 0]
    q33_a = np.linalg.eigvalsh(_q33(d, ctx, T_full, st.alpha))[:, 0]
    i_p, i_a = int(np.argmin(q33_p)), int(np.argmin(q33_a))
    rig = _rigorous_q33_at(ctx, Q[i_a])
    numbers = {"alpha": st.alpha, "printed_33_min_lambda": float(q33_p[i_p]),
               "printed_33_witness_q": _floats(Q[i_p]),
               "corrected_33_min_lambda": float(q33_a[i_a]),
               "corrected_33_witness_q": _floats(Q[i_a]),
               "corrected_33_lambda_min_rigorous_lower_at_witness": rig}
    method = SAMPLED
    extra = ""
    if ctx.thorough:
        lo = _rigorous_q33_over_omega(ctx)
        numbers["corrected_33_inf_rigorous_lower"] = lo
        method = RIGOROUS if lo is not None and lo > 0 else SAMPLED
        extra = (f" Branch and bound over Ω: λ_min ≥ {_fmt(lo)} (rigorous)." if lo is not None
                 else " Branch and bound over Ω gave no finite bound.")
    corrected_holds = q33_a[i_a] > 0
    out.append(_finding(
        "alpha_37",
        "α of the K_v term survives into (37)", "(37)", "GAP" if st.alpha != 1 else "OK",
        method if st.alpha != 1 else SYMBOLIC,
        (f"(36) has α∫sᵀĴ⁻ᵀK_vĴ⁻¹dx̃, whose Hessian term is αĴ⁻ᵀK_vĴ⁻¹T_s; (37), and with it "
         f"(33), print Ĵ⁻ᵀK_vĴ⁻¹T_s without α (α = {st.alpha:g}"
         + (", so (33) credits V0 with 1/α = "
            f"{1 / st.alpha:.3g} times the convexity its K_v term gives)." if st.alpha < 1 else
            ")." if st.alpha == 1 else ", so (33) understates the K_v term).")
         + f" On Ω (T_s = diag ρ, μ̄ ≤ {_fmt(mu)}): λ_min of (33) as printed ≥ "
         f"{_fmt(float(q33_p[i_p]))} (sampled min), with α restored "
         f"{_fmt(float(q33_a[i_a]))} at q = {np.round(Q[i_a], 6).tolist()} (ball arithmetic at "
         f"that q: λ_min ≥ {_fmt(rig)}); the corrected condition "
         + ("still holds on the samples." if corrected_holds else "fails there.") + extra)
        if st.alpha != 1 else "α = 1: the printed and the implied K_v terms coincide.",
        numbers, ctx.state(Q[i_a])))
    # (37) against the Jacobian of the proof's gradient field and the Hessian of V_path.
    H37 = _h37(d, ctx, d["ts"], 1.0)
    H37a = _h37(d, ctx, d["ts"], st.alpha)
    Ht = d["H_true"]
    # The Hessian of the path-integral V0 differentiates through the split quadrature: on a
    # subset of the points (the near-q_e ones included).
    sub = np.unique(np.r_[np.linspace(0, Q.shape[0] - 1, HESSIAN_PATH_POINTS).astype(int),
                          np.arange(max(0, Q.shape[0] - 50), Q.shape[0])])
    Hp = _stacked(ctx.setup.f("hessian_path").map(sub.size)(Q[sub].T), sub.size)
    nrm = lambda A: np.linalg.norm(A, 2, axis=(1, 2))
    rel = nrm(Ht - H37) / np.maximum(nrm(H37), 1e-300)
    rel_a = nrm(Ht - H37a) / np.maximum(nrm(H37a), 1e-300)
    lam_t, lam_37, lam_p = _lam_min(Ht), _lam_min(H37), _lam_min(Hp)
    asym_t = nrm(Ht - np.swapaxes(Ht, 1, 2)) / np.maximum(nrm(Ht), 1e-300)
    asym_p = nrm(Hp - np.swapaxes(Hp, 1, 2)) / np.maximum(nrm(Hp), 1e-300)
    k_rel, k_t = int(np.argmax(rel)), int(np.argmin(lam_t))
    k_p = int(sub[int(np.argmin(lam_p))])
    lam_p = np.full(Q.shape[0], np.inf)
    lam_p[sub] = _lam_min(Hp)
    numbers = {"max_rel_difference_H37": float(rel[k_rel]),
               "max_rel_difference_H37_alpha": float(np.max(rel_a)),
               "min_lambda_sym_H37": float(np.min(lam_37)),
               "min_lambda_sym_G_jacobian": float(lam_t[k_t]),
               "min_lambda_sym_G_jacobian_q": _floats(Q[k_t]),
               "min_lambda_H_path": float(lam_p[k_p]),
               "min_lambda_H_path_q": _floats(Q[k_p]),
               "max_rel_asymmetry_G_jacobian": float(np.max(asym_t)),
               "max_rel_asymmetry_H_path": float(np.max(asym_p)),
               "points": int(Q.shape[0]), "points_H_path": int(sub.size)}
    convex = lam_p[k_p] > 0
    out.append(_finding(
        "hessian_37", "(37) is the Hessian of V0", "(37)", "GAP", SAMPLED,
        f"At q̇ = 0 the Jacobian of the proof's gradient field G = (∂V0/∂q̇, ∂V0/∂x̃) is "
        f"[[M, α∂(MĴ⁻¹s)/∂x̃], [·, K_pT_s + ∂Υ/∂x̃ + α∂(Ĵ⁻ᵀK_vĴ⁻¹s)/∂x̃]]: (37) replaces "
        f"∂Υ/∂x̃ by −μ̄T_s (‖Υ‖ ≤ μ̄‖s‖ bounds Υ, not its Jacobian), drops the terms with "
        f"∂(MĴ⁻¹)/∂x̃·s and ∂(Ĵ⁻ᵀK_vĴ⁻¹)/∂x̃·s, and drops α on the K_v term. On {Q.shape[0]} "
        f"points of Ω (T_s = T_s(x̃(q))): ‖J_G − (37)‖/‖(37)‖ up to {_fmt(float(rel[k_rel]))} "
        f"(at q = {np.round(Q[k_rel], 6).tolist()}; {_fmt(float(np.max(rel_a)))} with α "
        f"restored); J_G is not symmetric (relative asymmetry up to "
        f"{_fmt(float(np.max(asym_t)))}), as G is no gradient. Smallest eigenvalues: "
        f"symmetric part of (37) {_fmt(float(np.min(lam_37)))}, of J_G {_fmt(float(lam_t[k_t]))}, "
        f"true Hessian of the path-integral V0 {_fmt(float(lam_p[k_p]))} at q = "
        f"{np.round(Q[k_p], 6).tolist()} (" + ("V0_path is locally convex on the samples)."
                                              if convex else "V0_path is not convex there)."),
        numbers, ctx.state(Q[k_rel])))
    out.append(_check_T_s(ctx, d, Q))
    return out


def _q33_sympy(ctx: AuditContext) -> sp.Matrix:
    """Q of (33) with the K_v term that (36) implies (κ = α), T_s = diag(ρ), as SymPy."""
    st = ctx.setup
    cfg = ctx.config.model_copy(update={"verify": ctx.config.verify.model_copy(
        update={"kv_term_33": "alpha"})})
    return q33_template(cfg, ctx.verification.quantities,
                        sp.diag(*[exact(r) for r in st.s.rho]),
                        sp.Rational(st.constants["mu_bar"]))


def _rigorous_q33_at(ctx: AuditContext, q) -> float:
    """A rigorous lower bound of λ_min of the α-corrected (33) at q (ball arithmetic)."""
    Qs = _q33_sympy(ctx)
    n = ctx.n
    vals = to_arb(ctx.model.q, Qs)(*point_balls(q))
    rows = [[vals[i * n + j] for j in range(n)] for i in range(n)]
    return float(lambda_min_lower(rows))


def _rigorous_q33_over_omega(ctx: AuditContext) -> float | None:
    from ..verify.branch_and_bound import inf_lambda_min
    from ..verify.enclosure import SymmetricMatrixFunction

    v = ctx.config.verify
    fn = SymmetricMatrixFunction(_q33_sympy(ctx), ctx.model.q)
    res = inf_lambda_min(fn, ctx.region, rel_tol=v.relative_tolerance, box_budget=v.box_budget,
                         samples=1024, seed=ctx.seed)
    return None if res.lower is None or not math.isfinite(res.lower) else float(res.lower)


def _check_T_s(ctx: AuditContext, d: dict, Q: np.ndarray) -> AuditFinding:
    st, n = ctx.setup, ctx.n
    rho = np.asarray(st.s.rho)
    ts = d["ts"]
    zero = ts <= 1e-12 * rho
    sat_frac = float(np.mean(np.any(zero, axis=1)))
    reading = ctx.config.verify.T_s_set
    numbers = {"fraction_of_Omega_saturated": sat_frac, "certificate_T_s_set": reading}
    lines = []
    worst_pattern_lambda = math.inf
    if st.s.shape == "saturation":
        for pattern in range(1, 2**n - 1):
            active = np.array([(pattern >> i) & 1 for i in range(n)], dtype=bool)
            T = np.tile(np.where(active, rho, 0.0), (Q.shape[0], 1))
            lam_full = float(np.min(_lam_min(_h37(d, ctx, T, 1.0))))
            sub = _q33(d, ctx, T, 1.0)[:, active][:, :, active]
            lam_sub = float(np.min(np.linalg.eigvalsh(sub)[:, 0]))
            key = "".join("ρ" if a else "0" for a in active)
            numbers[f"T_s_{key}_min_lambda_sym_37"] = lam_full
            numbers[f"T_s_{key}_min_lambda_33_active_axes"] = lam_sub
            worst_pattern_lambda = min(worst_pattern_lambda, lam_full)
            lines.append(f"T_s = diag({', '.join('ρ' if a else '0' for a in active)}): symmetric "
                         f"part of (37) λ_min = {_fmt(lam_full)}, (33) on the active axes "
                         f"λ_min = {_fmt(lam_sub)}")
    numbers["worst_partial_pattern_min_lambda_sym_37"] = (
        worst_pattern_lambda if math.isfinite(worst_pattern_lambda) else None)
    where = ("no sampled point of Ω leaves the linear zone (T_s = diag ρ on Ω), so on this Ω "
             "the issue does not arise" if sat_frac == 0 else
             f"{100 * sat_frac:.3g} % of the sampled points of Ω have a saturated axis")
    detail = (f"Where s_i saturates, T_s,ii = 0: the i-th columns of the x̃ blocks of (37) "
              f"vanish, so (37) is at best positive semidefinite there, and its symmetric part "
              f"is indefinite whenever row i of K_p + Ĵ⁻ᵀK_vĴ⁻¹ − μ̄I has off-diagonal entries. "
              f"Lemma A1 then gives nothing, and 'H_V > 0 ⇒ V0 > 0' covers only the linear "
              f"zone; V0 > 0 beyond it (where V0 grows linearly in the saturated x̃_i) needs an "
              f"argument the proof does not give. The certificate reads (33) for its symmetric "
              f"part, positive definite on the axes where T_s ≠ 0 (principal submatrices; "
              f"verify.T_s_set = '{reading}'). "
              + ("; ".join(lines) + ". " if lines else "") + f"On this configuration {where}.")
    return _finding("ts_zero_33", "T_s = 0 outside the linear zone in (33)/(37)", "(33)",
                    "OK" if sat_frac == 0 else "GAP", SAMPLED, detail, numbers)


# ----------------------------------------------------------------------- step 2: (38)-(39)
def _state_samples(ctx: AuditContext, seed_offset: int = 1):
    rng = np.random.default_rng(ctx.seed + seed_offset)
    Q = ctx.Q
    D = ctx.qd_max * (2 * rng.random(Q.shape) - 1)
    W = ctx.setup.w_ref + ctx.varpi_max * (2 * rng.random(Q.shape) - 1)
    return Q, D, W


def check_derivative(ctx: AuditContext) -> list[AuditFinding]:
    st, n = ctx.setup, ctx.n
    Q, D, W = _state_samples(ctx)
    T = st.terms(Q, D, W, light=True)
    # The algebra of (38)-(39) uses only matrix products, transposes and Ĵ⁻¹, for any n; the
    # exact check costs 0.5 s for 2 x 2 matrices and 8 s for 3 x 3 (thorough only).
    n_sym = n if n <= 2 or ctx.thorough else 2
    ids = derivative_identities(n_sym)
    out = []
    res24 = float(np.max(T["qdd_residual"]))
    out.append(_finding(
        "closed_loop_24", "(24) is the arm (3) under the law (20)", "(24)",
        "OK" if res24 <= 1e-6 * max(1.0, ctx.qd_max**2) else "GAP", SAMPLED,
        f"q̈ of the tool's closed loop (3) + (20)/(21) (CasADi, saturation off) against q̈ of "
        f"(24) written with Υ of (13) and Ψ of (26): largest difference {_fmt(res24)} rad/s² on "
        f"{Q.shape[0]} states.", {"max_qdd_residual": res24, "points": int(Q.shape[0])}))
    scaleG = np.maximum(np.abs(T["Vdot_G"]), 1.0)
    res38 = np.abs(T["Vdot_G"] - T["V38_printed"] - T["missing_cross"] + T["U_discrepancy"])
    res39 = np.abs(T["Vdot_G"] - T["V39"] - T["missing_cross"])
    k_u = int(np.argmax(np.abs(T["U_discrepancy"])))
    k_m = int(np.argmax(np.abs(T["missing_cross"])))
    C_note = ("" if ctx.config.arm.C_source == "christoffel" else
              " The model uses the printed C: the identities need (7), which the model checks "
              "report on.")
    max_vdot = float(np.max(np.abs(T["Vdot_G"])))
    numbers38 = {
        "symbolic_V38_identity": ids.v38_gap, "symbolic_V38_wdot_identity": ids.v38_wdot_gap,
        "symbolic_matrix_size": n_sym,
        "max_abs_missing_cross": float(np.abs(T["missing_cross"][k_m])),
        "max_abs_U_discrepancy": float(np.abs(T["U_discrepancy"][k_u])),
        "max_abs_Vdot": max_vdot, "identity_residual_rel": float(np.max(res38 / scaleG)),
        "qd_max": ctx.qd_max, "varpi_max": ctx.varpi_max, "points": int(Q.shape[0])}
    out.append(_finding(
        "derivative_38", "(38) is the time derivative of (35)-(36)", "(38)", "GAP", SYMBOLIC,
        "Read with the accents the extraction lost ([q̇ + αĴ⁻¹s]ᵀMq̈ and ½q̇ᵀṀq̇), (38) differs "
        "from the derivative of (35)-(36) (the line integrals taken as functions with gradients "
        "K_p s + Υ and αĴ⁻ᵀK_vĴ⁻¹s) by two terms, proved by exact cancellation for generic "
        "matrices with Ṁ = C + Cᵀ: V̇ − (38) = α sᵀ[d(Ĵ⁻ᵀ(q)M(q))/dt]q̇ − q̇ᵀ(J − Ĵ)ᵀK_IΨ. The "
        "first is the q-derivative of the cross term α sᵀĴ⁻ᵀ(q)M(q)q̇, which (38) drops; the "
        "second comes from writing U̇ = [ẋ + αs]ᵀK_IΨ with ẋ = Jq̇, where (21) gives "
        "ϖ̇ = ẇ = Ĵq̇ + αs (with ẇ, (38) misses only the first term). On "
        f"{Q.shape[0]} states (|q̇_i| ≤ {ctx.qd_max:g}, |ϖ_i| ≤ {ctx.varpi_max:g}) the missing "
        f"cross term reaches {_fmt(numbers38['max_abs_missing_cross'])} and the U̇ discrepancy "
        f"{_fmt(numbers38['max_abs_U_discrepancy'])} (|V̇| up to {_fmt(max_vdot)}); the "
        f"identity holds numerically to {_fmt(numbers38['identity_residual_rel'])} relative."
        + C_note + ("" if n_sym == n else
                    f" The exact cancellation was run for generic {n_sym} x {n_sym} matrices "
                    f"(the algebra is the same for every n; thorough runs it for n = {n}); "
                    f"for this {n}-joint arm the identity is checked on the samples."),
        numbers38, ctx.state(Q[k_u], D[k_u], W[k_u])))
    numbers39 = {"symbolic_V39_identity": ids.v39_gap, "symbolic_psi_cancels": ids.psi_cancels,
                 "max_abs_missing_cross": numbers38["max_abs_missing_cross"],
                 "missing_cross_rel_to_max_Vdot": numbers38["max_abs_missing_cross"]
                 / max(max_vdot, 1e-300),
                 "identity_residual_rel": float(np.max(res39 / scaleG)),
                 "max_abs_dVdot_dw": float(np.max(T["dVdot_dw"])),
                 "points": int(Q.shape[0])}
    out.append(_finding(
        "derivative_39", "(39) is V̇ along the closed loop (24)", "(39)", "GAP", SYMBOLIC,
        "With U̇ = ΨᵀK_Iẇ the integral terms cancel exactly (V̇ does not depend on ϖ: "
        "symbolic, and |∂V̇/∂w| ≤ "
        f"{_fmt(numbers39['max_abs_dVdot_dw'])} on the samples), and (39) is V̇ except for the "
        "cross term: V̇ = (39) + α sᵀ[d(Ĵ⁻ᵀM)/dt]q̇ (exact cancellation). The bounds (40)-(42) "
        "that follow never bound that term (it is of size α‖s‖‖∂(Ĵ⁻ᵀM)/∂q‖‖q̇‖², here up to "
        f"{_fmt(numbers38['max_abs_missing_cross'])}, "
        f"{_fmt(100 * numbers39['missing_cross_rel_to_max_Vdot'])} % of max |V̇|).",
        numbers39, ctx.state(Q[k_m], D[k_m], W[k_m])))
    return out


# ----------------------------------------------------------------------- step 2: (40)-(42)
def _objective(ctx: AuditContext, dim: int, build: Callable) -> ca.Function:
    z = ca.MX.sym("z", dim)
    return ca.Function("objective", [z], [build(z)])


def _search_states(ctx: AuditContext, dim_extra: int, lo_extra, hi_extra, build, *,
                   recheck=None, threshold=0.0, exclude=None, seed_offset=0, max_rechecks=2,
                   samples=None):
    n = ctx.n
    box = ctx.region.box
    lo = np.r_[box.lower, lo_extra]
    hi = np.r_[box.upper, hi_extra]
    dim = n + dim_extra
    fun = _objective(ctx, dim, build)
    extra = None
    if dim_extra == 0:
        extra = ctx.Q
    return falsify(fun, lo, hi, samples=samples or ctx.samples, starts=ctx.starts,
                   seed=ctx.seed + seed_offset, constraints=ctx.constraint_fn(dim),
                   recheck=recheck, threshold=threshold, exclude=exclude,
                   max_rechecks=max_rechecks, extra_points=extra)


def check_bounds(ctx: AuditContext) -> tuple[list[AuditFinding], list[Counterexample]]:
    st, n = ctx.setup, ctx.n
    out: list[AuditFinding] = []
    viol: list[Counterexample] = []
    c = st.constants
    missing = [k for k in ("p", "k_c", "eta", "mu_bar", "sup_norm_Jhat_invT_M",
                           "sup_lambda_max_Jhat_invT_Kv_Jhat_inv") if not math.isfinite(c[k])]
    if missing:
        return [_finding("bounds_40_42", "(40)-(42) bound V̇", "(42)", "INCONCLUSIVE", SAMPLED,
                         f"the certificate has no rigorous bound of {', '.join(missing)}")], []
    small_u = lambda Z: np.linalg.norm(Z[:, n:], axis=1) < 0.2
    # (40): lhs/rhs, both of degree 2 in q̇: search over q and a direction u.
    r40 = _search_states(ctx, n, -np.ones(n), np.ones(n),
                         lambda z: (lambda T: T["lhs40"] / T["rhs40"])(
                             ctx.terms_mx(z[:n], z[n:], light=True)), exclude=small_u,
                         seed_offset=11)
    out.append(_finding(
        "bound_40",
        "(40) bounds ẋᵀT_sĴ⁻ᵀMq̇", "(40)", "OK" if r40.best_value <= 1 else "INCONCLUSIVE",
        SAMPLED,
        f"ẋᵀT_sĴ⁻ᵀMq̇ ≤ ρ̄[p + ‖Ĵᵀ(q)‖]‖Ĵ⁻ᵀM‖_M‖q̇‖² (Cauchy-Schwarz, (2), (32)): largest ratio "
        f"of the two sides over Ω and all directions of q̇ = {_fmt(r40.best_value)} "
        f"(sampled with local optimisation).",
        {"max_ratio": r40.best_value, "witness_z": list(r40.best_z or ())},
        ctx.state(r40.best_z[:n], r40.best_z[n:]) if r40.best_z else None))
    # (41): r(q, u) = |uᵀCᵀĴ⁻¹s| / (‖u‖² k_c ρ̄ ε̄ √n ‖Ĵ⁻¹(q)‖).
    r41 = _search_states(ctx, n, -np.ones(n), np.ones(n),
                         lambda z: (lambda T: T["lhs41"] / (T["rhs41_printed"] * T["qd_sq"]))(
                             ctx.terms_mx(z[:n], z[n:], light=True)), exclude=small_u,
                         seed_offset=12)
    r_star = r41.best_value
    if r41.best_z is None or not r_star > 0:
        out.append(_finding("bound_41_printed", "(41) as printed", "(41)", "INCONCLUSIVE", SAMPLED,
                            "no state with q̇ᵀCᵀĴ⁻¹s ≠ 0 was found"))
    else:
        z = np.asarray(r41.best_z)
        q41, u = z[:n], z[n:] / np.linalg.norm(z[n:])
        c_star = 1.0 / math.sqrt(r_star)
        qd_w = 2.0 * c_star * u
        lhs, rhs = (float(v) for v in ctx.hp.bound41(q41, qd_w))
        confirmed = lhs - rhs > RECHECK_RELATIVE_FLOOR * max(1.0, rhs)
        state = ctx.state(q41, qd_w)
        if confirmed:
            viol.append(Counterexample(
                "bound_exceeded", "(41)", PROOF_G, state, lhs - rhs, lhs - rhs,
                "mpmath, 50 digits",
                f"|q̇ᵀCᵀĴ⁻¹s| = {_fmt(lhs, 8)} > k_c ρ̄ ε̄ √n ‖Ĵ⁻¹(q)‖ = {_fmt(rhs, 8)}"))
        out.append(_finding(
        "bound_41_printed",
        "(41) as printed", "(41)", "COUNTEREXAMPLE" if confirmed else "INCONCLUSIVE",
            SAMPLED,
            f"(41) prints ‖q̇ᵀCᵀĴ⁻¹s‖ ≤ k_c ρ̄ ε̄ √n ‖Ĵ⁻¹(q)‖ with no ‖q̇‖²; the left side is "
            f"quadratic in q̇, so it fails for fast enough motion. The largest ratio "
            f"|uᵀCᵀĴ⁻¹s|/(k_c ρ̄ε̄√n‖Ĵ⁻¹‖) over Ω and unit u is r* = {_fmt(r_star)} (sampled with "
            f"local optimisation), so (41) holds for ‖q̇‖ < 1/√r* = {_fmt(c_star)} rad/s and fails "
            f"beyond it somewhere in Ω; at the witness q̇ = 2/√r*·u the ratio is "
            f"{_fmt(lhs / rhs)} (re-checked at 50 digits: {_fmt(lhs, 8)} > {_fmt(rhs, 8)}). η and "
            f"(42) use the bound with the factor ‖q̇‖², which is what the proof needs.",
            {"r_star": r_star, "threshold_qd_norm": c_star, "witness_ratio": lhs / rhs,
             "witness_lhs": lhs, "witness_rhs": rhs}, state))
        out.append(_finding(
        "bound_41", "(41) with the factor ‖q̇‖²", "(41)", "OK" if r_star <= 1 else "INCONCLUSIVE",
            SAMPLED,
            f"|q̇ᵀCᵀĴ⁻¹s| ≤ k_c ρ̄ε̄√n ‖Ĵ⁻¹(q)‖ ‖q̇‖² ((8), (2)): largest ratio of the sides "
            f"{_fmt(r_star)} ≤ 1 on Ω (sampled with local optimisation).",
            {"max_ratio": r_star}, state))
    # (42): V̇ − rhs42, normalised by ‖q̇‖² + ‖s‖².
    tiny = lambda Z: np.linalg.norm(Z[:, :n] - st.q_e, axis=1) < EQUILIBRIUM_EXCLUSION * \
        ctx.diameter
    for key, lyap in (("Vdot_G", PROOF_G), ("Vdot_path", PATH_V)):
        def build(z, key=key):
            T = ctx.terms_mx(z[:n], z[n:], light=(key == "Vdot_G"))
            return (T[key] - T["rhs42"]) / (T["qd_sq"] + T["s_sq"])

        def recheck(z, key=key):
            r = ctx.hp.state(z[:n], z[n:], st.w_ref, path=(key == "Vdot_path"))
            den = r["qd_sq"] + r["s_sq"]
            v = float((r[key] - r["rhs42"]) / den)
            scale = float(r["scale_G"] / den)
            return Recheck(v, v, scale, "mpmath, 50 digits")

        res = _search_states(ctx, n, -ctx.qd_max * np.ones(n), ctx.qd_max * np.ones(n), build,
                             recheck=recheck, exclude=tiny, seed_offset=13)
        z = np.asarray(res.best_z) if res.best_z else None
        numbers = {"max_normalised_excess": res.best_value, "qd_max": ctx.qd_max,
                   "samples": res.samples, "local_starts": res.starts}
        if res.confirmed:
            cnd = res.confirmed[0]
            zz = np.asarray(cnd.z)
            viol.append(Counterexample(
                "bound_exceeded", "(42)", lyap, ctx.state(zz[:n], zz[n:]), cnd.recheck.value,
                cnd.value, cnd.recheck.method,
                "V̇ − rhs(42), divided by ‖q̇‖² + ‖s‖², is positive"))
        status = "COUNTEREXAMPLE" if res.confirmed else ("OK" if res.best_value <= 0 else
                                                        "INCONCLUSIVE")
        which = ("of the path-integral V" if key == "Vdot_path" else
                 "as the proof differentiates (36)")
        detail = (f"The exact V̇ ({which}) "
                  f"against the right side of (42) with the certificate's rigorous constants: "
                  f"largest (V̇ − rhs)/(‖q̇‖² + ‖s‖²) over q ∈ Ω, |q̇_i| ≤ {ctx.qd_max:g} is "
                  f"{_fmt(res.best_value)}"
                  + (" — (42) does not bound V̇ there (re-checked at 50 digits: "
                     f"{_fmt(res.confirmed[0].recheck.value)})." if res.confirmed else
                     " (sampled with local optimisation): (42) holds on the samples despite the "
                     "term (39) misses, which its slack absorbs here." if res.best_value <= 0
                     else "; the re-check did not confirm a violation."))
        out.append(_finding(_lyap_id("bound_42", lyap), f"(42) bounds V̇ ({lyap})", "(42)",
                            status, SAMPLED, detail,
                            numbers, ctx.state(z[:n], z[n:]) if z is not None else None))
    return out, viol


# ------------------------------------------------------------------- falsification (43), (35)
def _cubic_in_qd(ctx: AuditContext, key: str, quad: ca.Function):
    """Whether V̇ differs from its quadratic model a + bᵀq̇ + q̇ᵀQq̇ (the cubic terms cancel
    only by (7)); if so, a state (q, q̇) along which V̇ grows like ‖q̇‖³, else None."""
    st = ctx.setup
    rng = np.random.default_rng(ctx.seed + 25)
    Q = ctx.Q[rng.choice(ctx.Q.shape[0], size=min(8, ctx.Q.shape[0]), replace=False)]
    D = rng.uniform(-1, 1, Q.shape)
    for scale in (1.0, -1.0):
        T = st.terms(Q, scale * D, np.tile(st.w_ref, (Q.shape[0], 1)))
        for k in range(Q.shape[0]):
            a, b, Qm = (np.asarray(v) for v in quad(Q[k]))
            d = scale * D[k]
            model = a.item() + float(b.ravel() @ d) + float(d @ np.atleast_2d(Qm) @ d)
            vd = float(T[key][k])
            if abs(vd - model) > 1e-8 * max(1.0, abs(vd), abs(model)):
                # the cubic part c(d) = V̇ − model is odd in d: grow along the sign that
                # makes it positive
                sign = 1.0 if vd - model > 0 else -1.0
                return Q[k], sign * UNBOUNDED_QD * 10 * d
    return None


def _check_vdot(ctx: AuditContext, tag: str, key: str, lyap: str
                ) -> tuple[AuditFinding, list[Counterexample]]:
    """(43) for one reading of V: V̇ = a + bᵀq̇ + q̇ᵀQq̇ (cubic terms cancel by (7)), so the
    supremum over every q̇ is exact: +∞ where Q(q) is not negative definite, else
    a − ¼bᵀQ⁻¹b at q̇* = −½Q⁻¹b. Searched over Ω relative to ‖q − q_e‖²."""
    st = ctx.setup
    sup_fn, quad = st.f(f"sup_qd_{tag}"), st.f(f"quad_{tag}")
    path = key == "Vdot_path"
    lam = _search_states(ctx, 0, [], [], lambda z: sup_fn(z)[1], seed_offset=21)
    numbers: dict = {"max_lambda_Q": lam.best_value}

    def qd_star(q):
        _, b, Qm = (np.asarray(v) for v in quad(q))
        return -0.5 * np.linalg.solve(np.atleast_2d(Qm), b.ravel())

    cubic = _cubic_in_qd(ctx, key, quad)
    if cubic is not None:
        q, qd = cubic
        r = ctx.hp.state(q, qd, st.w_ref, path=path)
        v = float(r[key])
        ok = v > RECHECK_RELATIVE_FLOOR * max(1.0, float(r["scale_G"]))
        cex = [Counterexample("V_dot_positive", "(43)", lyap, ctx.state(q, qd), v, v,
                              "mpmath, 50 digits",
                              "V̇ has terms cubic in q̇ and is unbounded above")] if ok else []
        return _finding(
            _lyap_id("vdot_43", lyap),
            f"(43) V̇ ≤ 0 ({lyap})", "(43)", "COUNTEREXAMPLE" if ok else "INCONCLUSIVE",
            SAMPLED,
            f"V̇ is not quadratic in q̇: the cubic terms q̇ᵀ(½Ṁ − C)q̇·… do not cancel, so the "
            f"model's C fails (7) (see the model checks) and V̇ is unbounded above along some "
            f"direction of q̇; at q = {np.round(q, 6).tolist()}, q̇ = {np.round(qd, 4).tolist()}"
            f" V̇ = {_fmt(v)} (50 digits).", numbers, ctx.state(q, qd)), cex
    if lam.best_value >= 0:
        q = np.asarray(lam.best_z)
        a, b, Qm = (np.atleast_2d(np.asarray(v)) for v in quad(q))
        lam_q, vecs = np.linalg.eigh(Qm)
        v_dir = vecs[:, -1]
        lam_top = max(float(lam_q[-1]), 1e-12)
        # a + c bᵀv + c² λ > 0 for every c above the positive root; take twice it.
        bv, av = abs(float(b.ravel() @ v_dir)), abs(float(a.ravel()[0]))
        c = max(UNBOUNDED_QD * ctx.qd_max, 2 * (bv + math.sqrt(bv**2 + 4 * lam_top * av))
                / (2 * lam_top))
        qd = c * v_dir
        r = ctx.hp.state(q, qd, st.w_ref, path=path)
        v = float(r[key])
        ok = v > RECHECK_RELATIVE_FLOOR * max(1.0, float(r["scale_G"]))
        cex = [Counterexample("V_dot_positive", "(43)", lyap, ctx.state(q, qd), v, v,
                              "mpmath, 50 digits", "V̇ is unbounded above in q̇ at this q")
               ] if ok else []
        numbers["Vdot_at_witness"] = v
        return _finding(
            _lyap_id("vdot_43", lyap),
            f"(43) V̇ ≤ 0 ({lyap})", "(43)", "COUNTEREXAMPLE" if ok else "INCONCLUSIVE",
            SAMPLED,
            f"V̇ = a(q) + b(q)ᵀq̇ + q̇ᵀQ(q)q̇ and Q(q) has the eigenvalue "
            f"{_fmt(lam.best_value)} ≥ 0 at q = {np.round(q, 6).tolist()}: V̇ is unbounded "
            f"above in q̇; at q̇ = {np.round(qd, 4).tolist()} V̇ = {_fmt(v)} (50 digits).",
            numbers, ctx.state(q, qd)), cex

    def recheck(z):
        q = np.asarray(z)
        r = ctx.hp.state(q, qd_star(q), st.w_ref, path=path)
        dq2 = float(np.dot(q - st.q_e, q - st.q_e))
        scale = float(r["scale_path" if path else "scale_G"]) / dq2
        return Recheck(float(r[key]) / dq2, float(r[key]) / dq2, scale, "mpmath, 50 digits")

    res = _search_states(ctx, 0, [], [], lambda z: sup_fn(z)[0], recheck=recheck,
                         exclude=lambda Z: ~ctx.far_from_qe(Z), seed_offset=22)
    numbers.update({"max_sup_Vdot_over_dq2": res.best_value, "samples": res.samples,
                    "local_starts": res.starts})
    if res.best_z is None:
        return _unevaluated(_lyap_id("vdot_43", lyap), f"(43) V̇ ≤ 0 ({lyap})", "(43)", res,
                            numbers), []
    q = np.asarray(res.best_z)
    qd = qd_star(q)
    cex = []
    found = ""
    if res.confirmed:
        cnd = res.confirmed[0]
        qc = np.asarray(cnd.z)
        dq2 = float(np.dot(qc - st.q_e, qc - st.q_e))
        v = cnd.recheck.value * dq2
        cex.append(Counterexample("V_dot_positive", "(43)", lyap, ctx.state(qc, qd_star(qc)),
                                  v, cnd.value * dq2, cnd.recheck.method,
                                  f"V̇ = {_fmt(v, 8)} > 0 at this state (sup over q̇ at q)"))
        numbers["counterexample_Vdot"] = v
        found = (f"V̇ > 0 at q = {np.round(qc, 6).tolist()}: {_fmt(v, 8)} (re-checked at 50 "
                 f"digits): the conclusion (43) fails in the proof's domain.")
    detail = (f"V̇ is quadratic in q̇ (the cubic terms cancel by (7), checked on samples; "
              f"Q(q) ≺ 0 on the samples of Ω, largest eigenvalue {_fmt(lam.best_value)}), so "
              f"sup over every q̇ of V̇ is "
              f"a − ¼bᵀQ⁻¹b, exact. Its largest value over Ω relative to ‖q − q_e‖² is "
              f"{_fmt(res.best_value)} at q = {np.round(q, 6).tolist()} with q̇ = "
              f"{np.round(qd, 6).tolist()} ({res.samples} points of Ω, {res.starts} local "
              f"starts). " + (found or "No state with V̇ > 0 was found (not a proof)."))
    status = "COUNTEREXAMPLE" if res.confirmed else (
        "OK" if res.best_value <= 0 else "INCONCLUSIVE")
    return _finding(_lyap_id("vdot_43", lyap), f"(43) V̇ ≤ 0 ({lyap})", "(43)", status,
                    SAMPLED, detail, numbers,
                    ctx.state(q, qd)), cex


def check_falsification(ctx: AuditContext) -> tuple[list[AuditFinding], list[Counterexample]]:
    """(43) for both readings of V, (35) V > 0 and (30) U > 0."""
    st, n = ctx.setup, ctx.n
    out: list[AuditFinding] = []
    cex: list[Counterexample] = []
    excl = lambda Z: ~ctx.far_from_qe(Z)
    for tag, key, lyap in (("G", "Vdot_G", PROOF_G), ("path", "Vdot_path", PATH_V)):
        f, c = _check_vdot(ctx, tag, key, lyap)
        out.append(f)
        cex.extend(c)
    # V > 0: min over q̇ and ϖ of V is V0min(q) (q̇* = −αĴ⁻¹s, ϖ = 0).
    V0 = st.f("V0min")
    qdm = st.f("qd_min_V0")

    Phi = st.f("Phi")

    def witness_qd(q):
        """q̇ = 0 when the line integral alone is already ≤ 0 (a plainer witness), else the
        minimiser −αĴ⁻¹s of V0 in q̇."""
        return np.zeros(n) if float(Phi(q)) < 0 else np.asarray(qdm(q)).ravel()

    def recheck_V(z):
        q = np.asarray(z)
        qd = witness_qd(q)
        r = ctx.hp.state(q, qd, st.w_ref, path=True)
        dq2 = float(np.dot(q - st.q_e, q - st.q_e))
        return Recheck(-float(r["V_path"]) / dq2, -float(r["V_path"]) / dq2,
                       float(r["scale_V"]) / dq2, "mpmath, 50 digits")

    res = _search_states(ctx, 0, [], [], lambda z: -V0(z)[1], recheck=recheck_V, exclude=excl,
                         seed_offset=23)
    if res.best_z is None:
        out.append(_unevaluated("v_positive_35", "(35) V > 0 (path-integral V)", "(35)", res))
        f, c = _check_U(ctx)
        return out + [f], cex + c
    q = np.asarray(res.best_z)
    qd = witness_qd(q)
    numbers = {"min_V0_over_dq2": -res.best_value, "samples": res.samples,
               "local_starts": res.starts, "V0_at_witness": float(V0(q)[0])}
    if res.confirmed:
        cnd = res.confirmed[0]
        qc = np.asarray(cnd.z)
        qdc = witness_qd(qc)
        dq2 = float(np.dot(qc - st.q_e, qc - st.q_e))
        cex.append(Counterexample(
            "V_not_positive", "(35)", PATH_V, ctx.state(qc, qdc), cnd.recheck.value * dq2,
            cnd.value * dq2, cnd.recheck.method,
            f"V = {_fmt(-cnd.recheck.value * dq2, 8)} ≤ 0 at a state away from the equilibrium"))
    status = "COUNTEREXAMPLE" if res.confirmed else ("OK" if res.best_value < 0
                                                     else "INCONCLUSIVE")
    out.append(_finding(
        "v_positive_35", "(35) V > 0 (path-integral V)", "(35)", status, SAMPLED,
        f"V = V0 + U with V0 quadratic in q̇ (Hessian M), so min over q̇ of V0 at fixed q is "
        f"V0(q, −αĴ⁻¹s) = Φ(q) − ½α²sᵀĴ⁻ᵀMĴ⁻¹s, Φ the line integral of (36) along the segment "
        f"from q_e; U ≥ 0 is checked separately. Smallest value of that minimum over Ω relative "
        f"to ‖q − q_e‖²: {_fmt(-res.best_value)} at q = {np.round(q, 6).tolist()}. "
        + (f"V ≤ 0 there ({_fmt(-res.confirmed[0].recheck.value)} relative, re-checked at 50 "
           f"digits): V is not positive definite." if res.confirmed else
           "No state with V ≤ 0 was found (not a proof)."),
        numbers, ctx.state(q, qd)))
    f, c = _check_U(ctx)
    out.append(f)
    cex.extend(c)
    return out, cex


def _check_U(ctx: AuditContext) -> tuple[AuditFinding, list[Counterexample]]:
    """Proposition 2: U(ϖ) > 0 for ϖ ≠ 0, which needs w_0 of (27), i.e. (28)."""
    st, n = ctx.setup, ctx.n
    rng = np.random.default_rng(ctx.seed + 24)
    if st.w0_exists:
        P = ctx.varpi_max * (2 * rng.random((ctx.samples, n)) - 1)
        Uv = np.asarray(st.f("U").map(P.shape[0])((st.w0 + P).T)).ravel()
        ratio = Uv / np.maximum(np.sum(P * P, 1), 1e-300)
        k = int(np.argmin(ratio))
        return _finding(
        "u_positive_30",
        "(30) U(ϖ) > 0 (Proposition 2)", "(30)", "OK" if ratio[k] > 0 else "INCONCLUSIVE",
            SAMPLED,
            f"w_0 of (27) exists ({np.round(st.w0, 6).tolist()}); min U/‖ϖ‖² over "
            f"{P.shape[0]} samples with |ϖ_i| ≤ {ctx.varpi_max:g}: {_fmt(float(ratio[k]))}.",
            {"w0": _floats(st.w0), "min_U_over_varpi_sq": float(ratio[k])},
            ctx.state(st.q_e, None, st.w0 + P[k])), []
    bad = [i for i in range(n) if not np.isfinite(st.w0[i])]
    target = -st.psi_offset
    # Ψ_i = s_I,i(w_i) − target_i has the sign of −target_i everywhere on a bad axis, so U
    # decreases without bound as w_i moves in the direction of target_i.
    w = st.w_ref.copy()
    for i in bad:
        w[i] = st.w_ref[i] + np.sign(target[i]) * max(1.0, ctx.varpi_max)
    U_f = float(st.f("U")(w))
    U_hp = float(ctx.hp.U(w))
    cex = []
    ok = U_hp < -RECHECK_RELATIVE_FLOOR * max(1.0, abs(U_hp))
    state = ctx.state(st.q_e, None, w)
    if ok:
        cex.append(Counterexample(
            "V_not_positive", "(30)", PATH_V, state, -U_hp, -U_f, "mpmath, 50 digits",
            f"V = U = {_fmt(U_hp, 8)} < 0 at q = q_e, q̇ = 0: (27) has no solution on axes "
            f"{[i + 1 for i in bad]}, so the closed loop has no equilibrium with x̃ = 0 and U "
            f"of (29) is unbounded below"))
    return _finding(
        "u_positive_30",
        "(30) U(ϖ) > 0 (Proposition 2)", "(30)", "COUNTEREXAMPLE" if ok else "INCONCLUSIVE",
        SAMPLED,
        f"(27) s_I(w_0) = −K_I⁻¹Ĵ⁻ᵀ(q_e)g(q_e) = {np.round(target, 6).tolist()} has no solution "
        f"on axes {[i + 1 for i in bad]} (|target| ≥ sup|s_I|: (28) fails). Ψ of (26) then never "
        f"vanishes there, the loop has no equilibrium with x̃ = 0, and U with ∇U = K_IΨ is "
        f"unbounded below: at q = q_e, q̇ = 0, w = {np.round(w, 4).tolist()}, V = U = "
        f"{_fmt(U_hp, 8)} (50 digits, U = 0 at w = {np.round(st.w_ref, 4).tolist()}).",
        {"target_s_I_w0": _floats(target), "axes_without_w0": [i + 1 for i in bad],
         "U_at_witness": U_hp}, state), cex


# --------------------------------------------------------------------------- simulations
def _own_simulations(ctx: AuditContext) -> list:
    from ..sim import SimOptions, simulate

    opts = SimOptions(t_final=SIM_T_FINAL)
    runs = [simulate(ctx.model, ctx.config, "rnpid", switches=PlantSwitches(saturation=False),
                     options=opts),
            simulate(ctx.model, ctx.config, "rnpid", switches=PlantSwitches(saturation=True),
                     options=opts)]
    if ctx.thorough:
        rng = np.random.default_rng(ctx.seed + 31)
        starts = ctx.Q[rng.choice(ctx.Q.shape[0], size=min(4, ctx.Q.shape[0]), replace=False)]
        for q0 in starts:
            cfg = ctx.config.model_copy(update={"task": ctx.config.task.model_copy(
                update={"q0": tuple(float(v) for v in q0), "x0": None})})
            runs.append(simulate(ctx.model, cfg, "rnpid",
                                 switches=PlantSwitches(saturation=False), options=opts))
    return runs


def _max_in(values: np.ndarray, mask: np.ndarray) -> float | None:
    """max of ``values`` over the states in Ω (None when there is none)."""
    return float(np.max(values[mask])) if np.any(mask) else None


def check_simulations(ctx: AuditContext, simulations: Sequence | None
                      ) -> tuple[list[AuditFinding], list[Counterexample]]:
    """V along simulated trajectories: its largest increase between consecutive output
    states in Ω, dV/dt along the simulated loop (its own switches), and V̇ of the theorem's
    loop (no saturation) at the same states, with any V̇ > 0 re-checked at 50 digits."""
    st = ctx.setup
    runs = list(simulations) if simulations is not None else _own_simulations(ctx)
    out: list[AuditFinding] = []
    cex: list[Counterexample] = []
    tau_max = np.asarray(ctx.config.vector(ctx.config.controller.tau_max), dtype=float)
    for r in runs:
        sw = {k: bool(v) for k, v in dict(r.switches).items()}
        perturbed = sw.get("friction") or sw.get("disturbance") or sw.get("noise")
        label = (f"{r.scheme}, saturation {'on' if sw.get('saturation') else 'off'}"
                 + (", with friction/disturbance/noise" if perturbed else ""))
        name = f"V along the simulation ({label})"
        fid = (f"simulation_{r.scheme}_saturation_{'on' if sw.get('saturation') else 'off'}"
               + ("_perturbed" if perturbed else ""))
        k = r.t.size
        if k < 2:
            out.append(_finding(fid, name, "(43)", "INCONCLUSIVE", SAMPLED, "empty trajectory"))
            continue
        idx = np.arange(0, k, max(1, k // SIM_POINTS))
        Q, D, W = r.q[idx], r.qd[idx], r.w[idx]
        T = st.terms(Q, D, W)
        V = T["V_path"]
        inside = ctx.region.feasible_mask(Q)
        both = inside[:-1] & inside[1:]
        outside = np.where(~inside)[0]
        t_exit = float(r.t[idx[outside[0]]]) if outside.size else None
        numbers: dict = {"t_final": float(r.t[-1]), "states": int(idx.size),
                         "fraction_in_Omega": float(np.mean(inside)),
                         "first_exit_from_Omega_t": t_exit, "V_initial": float(V[0]),
                         "status": r.status.name, "switches": sw}
        j = None
        theorem_loop = r.scheme == "rnpid" and not perturbed
        if np.any(both) and r.scheme == "rnpid":
            incr = np.where(both, np.diff(V), -np.inf)
            j = int(np.argmax(incr))
            last = int(np.where(inside)[0][-1])
            V_ref = abs(float(V[0])) or 1.0
            numbers.update({"V_last_in_Omega": float(V[last]),
                            "max_V_increase": float(incr[j]),
                            "max_V_increase_rel": float(incr[j] / V_ref),
                            "max_V_increase_at_t": float(r.t[idx[j + 1]])})
        with np.errstate(all="ignore"):
            r40 = np.where(T["rhs40"] > 0, T["lhs40"] / T["rhs40"], 0.0)
            r41 = np.where(T["qd_sq"] > 0, T["lhs41"] / (T["rhs41_printed"] * T["qd_sq"]), 0.0)
        numbers["max_ratio_40"] = _max_in(r40, inside)
        numbers["max_ratio_41_with_qd_sq"] = _max_in(r41, inside)
        numbers["max_excess_41_printed"] = _max_in(T["lhs41"] - T["rhs41_printed"], inside)
        for key, arr in (("max_Vdot_path_theorem_loop", T["Vdot_path"]),
                         ("max_Vdot_G_theorem_loop", T["Vdot_G"]),
                         ("max_excess_42_G", T["Vdot_G"] - T["rhs42"]),
                         ("max_excess_42_path", T["Vdot_path"] - T["rhs42"])):
            numbers[key] = _max_in(arr, inside)
        actual = None
        if not perturbed:
            loop = build_closed_loop(ctx.model, ctx.config, r.scheme, PlantSwitches(**sw))
            xi = np.hstack([Q, D, W]).T
            rates = np.asarray(loop.ode.map(xi.shape[1])(xi, np.zeros((loop.nu, xi.shape[1]))))
            grad = np.asarray(st.f("V_grad").map(xi.shape[1])(Q.T, D.T, W.T))
            actual = np.sum(grad * rates, axis=0)
            numbers["max_dVdt_along_run"] = _max_in(actual, inside)
        sat = np.zeros(idx.size, dtype=bool)
        if sw.get("saturation"):
            sat = np.any(np.abs(r.tau_cmd[idx]) > tau_max * (1 + 1e-9), axis=1)
            numbers["fraction_saturated"] = float(np.mean(sat))
        # The theorem's loop at these states: V̇ > 0 anywhere in Ω?
        found = None
        for key, lyap in (("Vdot_path", PATH_V), ("Vdot_G", PROOF_G)):
            cand = np.where(inside & (T[key] > 0))[0]
            if cand.size:
                m = cand[int(np.argmax(T[key][cand]))]
                rr = ctx.hp.state(Q[m], D[m], W[m], path=(key == "Vdot_path"))
                v = float(rr[key])
                if v > RECHECK_RELATIVE_FLOOR * max(1.0, float(rr["scale_G"])):
                    found = Counterexample("V_dot_positive", "(43)", lyap,
                                           ctx.state(Q[m], D[m], W[m]), v, float(T[key][m]),
                                           "mpmath, 50 digits",
                                           f"state of the simulation at t = {r.t[idx[m]]:.4g} s")
                    cex.append(found)
                    break
        status = "COUNTEREXAMPLE" if found else "OK"
        parts = [f"{r.t[-1]:g} s of the {label} loop from q(0) = "
                 f"{np.round(r.q[0], 4).tolist()}, {idx.size} states "
                 f"({100 * numbers['fraction_in_Omega']:.3g} % in Ω)."]
        if j is not None:
            inc = numbers["max_V_increase"]
            significant = inc > V_INCREASE_TOL * (abs(float(V[0])) or 1.0)
            while_sat = bool(sat[j] or sat[j + 1])
            parts.append(f"V_path goes from {_fmt(float(V[0]))} to "
                         f"{_fmt(numbers['V_last_in_Omega'])} (last state in Ω); its largest "
                         f"increase between consecutive states in Ω is {_fmt(inc)} "
                         f"({_fmt(numbers['max_V_increase_rel'])} of V(0)) at t = "
                         f"{numbers['max_V_increase_at_t']:.4g} s"
                         + (" while an actuator saturates (outside the theorem's assumptions)"
                            if significant and while_sat else "")
                         + ("" if significant else ": V decreases along the run") + ".")
            if significant and not while_sat and not found and theorem_loop:
                status = "INCONCLUSIVE"
        elif r.scheme != "rnpid":
            parts.append(f"The run's law is {r.scheme!r}, not (20)/(21): the change of V along it "
                         f"says nothing about Theorem 1; only V̇ of the theorem's loop at the "
                         f"visited states is checked.")
        else:
            parts.append("No two consecutive states lie in Ω, so V is not compared.")
        if actual is not None:
            parts.append(f"dV/dt along the run ≤ {_fmt(numbers['max_dVdt_along_run'])} in Ω.")
        parts.append(f"At these states in Ω the theorem's loop has V̇ ≤ "
                     f"{_fmt(numbers['max_Vdot_path_theorem_loop'])} (path-integral V) and ≤ "
                     f"{_fmt(numbers['max_Vdot_G_theorem_loop'])} (gradient field); the largest "
                     f"excess of V̇ over (42) is {_fmt(numbers['max_excess_42_G'])}; largest "
                     f"ratios of the sides of (40) {_fmt(numbers['max_ratio_40'])} and of (41) "
                     f"with ‖q̇‖² {_fmt(numbers['max_ratio_41_with_qd_sq'])}; largest excess of "
                     f"(41) as printed {_fmt(numbers['max_excess_41_printed'])}.")
        if found:
            parts.append(f"A state with V̇ > 0, re-checked at 50 digits: {found.detail} "
                         f"(V̇ = {_fmt(found.value)}).")
        if t_exit is not None:
            parts.append(f"The run leaves Ω at t = {t_exit:.4g} s; only states in Ω (the proof's "
                         f"domain) count.")
        wj = j + 1 if j is not None else 0
        out.append(_finding(fid, name, "(43)", status, SAMPLED, " ".join(parts), numbers,
                            ctx.state(Q[wj], D[wj], W[wj])))
    return out, cex


# --------------------------------------------------------------------------------- driver
def run_checks(ctx: AuditContext, simulations: Sequence | None):
    """Every check in order; returns (findings, counterexamples, bound violations,
    seconds per group)."""
    seconds = dict(ctx.seconds)
    if ctx.setup is None or ctx.why_unavailable:
        f = _finding("unavailable", "audit of the Lyapunov argument", "(35)-(43)",
                     "INCONCLUSIVE", SAMPLED,
                     f"The audit needs q_e and Ω: {ctx.why_unavailable}.")
        return [f], [], [], seconds
    findings: list[AuditFinding] = []
    cex: list[Counterexample] = []
    viol: list[Counterexample] = []
    if ctx.config.controller.law != "rnpid":
        findings.append(_finding(
        "law", "law audited", "(20)-(21)", "OK", SYMBOLIC,
            f"The configuration's law is {ctx.config.controller.law!r}; Theorem 1 and its proof "
            f"are about (20)/(21), which is what is audited (with the configuration's gains, "
            f"shapings and Ĵ)."))
    for name, fn in (("fields", check_fields), ("hessian", check_hessian),
                     ("derivative", check_derivative)):
        t = time.perf_counter()
        findings.extend(fn(ctx))
        seconds[name] = time.perf_counter() - t
    t = time.perf_counter()
    f, v = check_bounds(ctx)
    findings.extend(f)
    viol.extend(v)
    seconds["bounds"] = time.perf_counter() - t
    t = time.perf_counter()
    f, c = check_falsification(ctx)
    findings.extend(f)
    cex.extend(c)
    seconds["falsification"] = time.perf_counter() - t
    t = time.perf_counter()
    f, c = check_simulations(ctx, simulations)
    findings.extend(f)
    cex.extend(c)
    seconds["simulations"] = time.perf_counter() - t
    seconds.update({k: v for k, v in ctx.seconds.items() if k not in seconds})
    return findings, _unique(cex), _unique(viol), seconds


def _unique(items: list[Counterexample]) -> list[Counterexample]:
    seen, out = set(), []
    for c in items:
        key = (c.kind, c.step, c.lyapunov, tuple(np.round(c.state["q"], 9)),
               tuple(np.round(c.state["qd"], 9)))
        if key not in seen:
            seen.add(key)
            out.append(c)
    return out


__all__ += ["check_fields", "check_hessian", "check_derivative", "check_bounds",
            "check_falsification", "check_simulations"]
