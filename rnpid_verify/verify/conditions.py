"""Theorem 1's conditions and the tuning conditions of Section 2.3, decided soundly.

A condition HOLDS only when it is proved with the rigorous (upper) bounds of the constants
and ball arithmetic; it FAILS only when it fails already with the values attained in Ω (the
constants enter every condition monotonically, so failing with the attained values implies
failing with the true suprema) re-evaluated in ball arithmetic; otherwise it is
INCONCLUSIVE. Margins are positive when a condition holds.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
import sympy as sp
from flint import arb, arb_mat

from ..certificate import ConditionResult, ConstantBound, Status
from ..config import Config
from ..derivations.codegen import to_arb
from ..derivations.model import ArmModel, exact
from ..derivations.quantities import Quantities, symmetric_part
from ..derivations.shaping import ShapingFunction
from .boxes import Region, point_balls
from .branch_and_bound import inf_lambda_min
from .enclosure import SymmetricMatrixFunction
from .rigorous_linalg import (
    float_lower,
    float_upper,
    is_positive_definite,
    lambda_max_upper,
    lambda_min_lower,
)
from .tolerances import CONDITION_TOLERANCE, MARGIN_FLOOR

__all__ = ["equilibrium_integral", "condition_28", "condition_48", "condition_33",
           "condition_34", "actuator_margin", "condition_32"]



def _balls(v: Sequence[float]) -> list[arb]:
    return [arb(repr(float(x))) for x in v]


def _mat(A) -> arb_mat:
    A = np.asarray(A, dtype=float)
    return arb_mat([[arb(repr(float(x))) for x in row] for row in A])


def _rows(M: arb_mat) -> list[list[arb]]:
    return [[M[i, j] for j in range(M.ncols())] for i in range(M.nrows())]


def _status(proved: bool, refuted: bool) -> Status:
    return Status.HOLDS if proved else Status.FAILS if refuted else Status.INCONCLUSIVE


def _at_qe(model: ArmModel, q_e_balls) -> tuple[arb_mat, arb_mat]:
    """Ĵ(q_e) and g(q_e) as ball matrices, enclosing the values at the true q_e."""
    n = model.n
    J = to_arb(model.q, model.Jhat)(*q_e_balls)
    g = to_arb(model.q, model.g)(*q_e_balls)
    return arb_mat(n, n, J), arb_mat(n, 1, g)


def equilibrium_integral(config: Config, model: ArmModel, q_e_balls, force) -> arb_mat:
    """K_I⁻¹ Ĵ⁻ᵀ(q_e) f for a task-space force vector f given as an arb column.

    With f = −g(q_e) this is s_I(w_0) of (27); with f = τ_d − g(q_e) it is s′_I of (49)."""
    J, _ = _at_qe(model, q_e_balls)
    KI = _mat(config.gains()["K_I"])
    return KI.solve(J.transpose().solve(force))


def _s_I(config: Config) -> ShapingFunction:
    return ShapingFunction.from_config(config.shaping("s_I"))


def condition_28(config: Config, model: ArmModel, q_e_balls) -> ConditionResult:
    """(28): |s_I,i(w_0)| ≤ m_I,i ε_I,i with s_I(w_0) = −K_I⁻¹Ĵ⁻ᵀ(q_e)g(q_e), (27)."""
    _, g = _at_qe(model, q_e_balls)
    v = equilibrium_integral(config, model, q_e_balls, -g)
    return _integral_bound("(28)", config, [v[i, 0] for i in range(model.n)],
                           "s_I(w_0) = −K_I⁻¹Ĵ⁻ᵀ(q_e)g(q_e) of (27)")


def condition_48(config: Config, model: ArmModel, q_e_balls) -> ConditionResult:
    """(48) with (49), or with (50) under gravity compensation (51): |s′_I,i| ≤ m_I,i ε_I,i
    for every constant disturbance with |τ_d,j| ≤ d_j. s′_I is affine in τ_d, so its
    largest |entry| is |K_I⁻¹Ĵ⁻ᵀ(q_e)f_0|_i + Σ_j |(K_I⁻¹Ĵ⁻ᵀ(q_e))_ij| d_j."""
    n = model.n
    J, g = _at_qe(model, q_e_balls)
    gravity_comp = config.controller.law == "rnpid_gravity"
    scale = arb(repr(float(config.controller.gravity_estimate.scale)))
    f0 = (scale - 1) * g if gravity_comp else -g
    center = equilibrium_integral(config, model, q_e_balls, f0)
    G = _mat(config.gains()["K_I"]).solve(J.transpose().inv())
    d = config.vector(config.verify.disturbance_bound)
    worst = [abs(center[i, 0]) + sum(abs(G[i, j]) * arb(repr(float(d[j]))) for j in range(n))
             for i in range(n)]
    eq = "(48)/(50)" if gravity_comp else "(48)/(49)"
    what = ("s′_I = K_I⁻¹Ĵ⁻ᵀ(q_e)[τ_d + ĝ(q_e) − g(q_e)] of (50)" if gravity_comp
            else "s′_I = K_I⁻¹Ĵ⁻ᵀ(q_e)[τ_d − g(q_e)] of (49)")
    return _integral_bound(eq, config, worst, f"{what}, worst case over |τ_d,i| ≤ "
                           f"{list(map(float, d))} N·m", absolute=True)


def _integral_bound(eq: str, config: Config, values: list[arb], what: str,
                    absolute: bool = False) -> ConditionResult:
    s_I = config.shaping("s_I")
    bound = s_I["m"] * s_I["eps"]
    mags = [v if absolute else abs(v) for v in values]
    if np.all(np.isinf(bound)):
        return ConditionResult(eq, Status.HOLDS, None, None,
                               f"ε_I = ∞: m_I ε_I is infinite and the condition holds "
                               f"trivially; {what} = {[f'{float(v.mid()):.6g}' for v in values]}",
                               unit="", name="integral bound covers the equilibrium")
    margins_lo = [float(bound[i]) - float_upper(mags[i]) for i in range(len(mags))]
    margins_hi = [float(bound[i]) - float_lower(mags[i]) for i in range(len(mags))]
    k = int(np.argmin(margins_lo))
    proved = min(margins_lo) > MARGIN_FLOOR * max(1.0, float(np.max(bound[np.isfinite(bound)])))
    refuted = min(margins_hi) < 0
    vals = ", ".join(f"{float(v.mid()):.6g}" for v in values)
    return ConditionResult(
        eq, _status(proved, refuted), min(margins_lo), None,
        f"{what} = [{vals}]; m_I ε_I = {bound.tolist()}; tightest on axis {k + 1}. "
        f"Margin = min_i (m_I,i ε_I,i − |s_I,i|), in the units of s_I (K_I s_I is a task-space "
        f"force). To hold, ε_I,{k + 1} must be at least {float_upper(mags[k]) / s_I['m'][k]:.6g}"
        f" (with m_I,{k + 1} = {s_I['m'][k]:g}).",
        unit="units of s_I", name="integral bound covers the equilibrium")


def actuator_margin(config: Config, model: ArmModel, q_e_balls,
                    g_hat_sup: Sequence[float | None] | None = None,
                    g_hat_lower: Sequence[float] | None = None) -> ConditionResult:
    """(52) τ̃ = τ̄ − Ĵᵀ(q_e)K_I π ≥ δ, or (53) with |ĝ(q)|_max subtracted, π_i = ρ_I,i ε_I,i
    (54). Worst-case form: the integral torque on joint i is at most Σ_j |(Ĵᵀ(q_e)K_I)_ij| π_j."""
    n = model.n
    J, _ = _at_qe(model, q_e_balls)
    JK = J.transpose() * _mat(config.gains()["K_I"])
    pi = _s_I(config).pi
    tau = config.vector(config.controller.tau_max)
    delta = config.vector(config.verify.delta)
    eq = "(53)" if g_hat_sup is not None else "(52)"
    if np.any(np.isinf(pi)):
        rows_nonzero = [i for i in range(n) if any(not JK[i, j].contains(0)
                                                   for j in range(n) if math.isinf(pi[j]))]
        status = Status.FAILS if rows_nonzero else Status.INCONCLUSIVE
        return ConditionResult(eq, status, None, None,
                               "ε_I = ∞: π = ρ_I ε_I is infinite, so no torque margin is left "
                               "for the integral action (the unbounded integral of Sch.-B)",
                               unit="N·m", name="actuator margin")
    worst_case = config.verify.actuator_margin_form == "worst_case"
    lo_m, hi_m = [], []
    for i in range(n):
        terms = [JK[i, j] * arb(repr(float(pi[j]))) for j in range(n)]
        used = sum((abs(t) for t in terms), arb(0)) if worst_case else sum(terms, arb(0))
        margin = arb(repr(float(tau[i]))) - used - arb(repr(float(delta[i])))
        if g_hat_sup is not None:
            up = g_hat_sup[i]
            lo_val = g_hat_lower[i] if g_hat_lower is not None else 0.0
            m_lo = float_lower(margin) - (math.inf if up is None else up)
            m_hi = float_upper(margin) - lo_val
        else:
            m_lo, m_hi = float_lower(margin), float_upper(margin)
        lo_m.append(m_lo)
        hi_m.append(m_hi)
    k = int(np.argmin(lo_m))
    proved = min(lo_m) > MARGIN_FLOOR * float(np.max(tau))
    refuted = min(hi_m) < 0
    form = "Σ_j |(Ĵᵀ(q_e)K_I)_ij| π_j" if worst_case else "(Ĵᵀ(q_e)K_I π)_i"
    detail = (f"τ̄_i − {form}{' − sup|ĝ_i|' if g_hat_sup is not None else ''} − δ_i per joint: "
              f"{[round(v, 6) for v in lo_m]} N·m (δ = {delta.tolist()}); tightest on joint "
              f"{k + 1}")
    if lo_m[k] < 0:
        detail += (f". To hold, the integral torque on joint {k + 1} must drop by "
                   f"{-lo_m[k]:.6g} N·m (lower K_I or ε_I)")
    return ConditionResult(eq, _status(proved, refuted), min(lo_m), q_e_list(q_e_balls), detail,
                           unit="N·m", name="actuator margin")


def q_e_list(q_e_balls) -> list[float]:
    return [float(b.mid()) for b in q_e_balls]


def _gain_scalars(config: Config, c: dict[str, ConstantBound], use: str):
    """(p, μ̄, λ̄, η) as arb balls: their rigorous upper bounds (``use = "upper"``) or
    attained values (``use = "lower"``); None where a bound is missing."""
    vals = {}
    for name in ("p", "mu_bar", "sup_lambda_max_Jhat_invT_Kv_Jhat_inv", "eta"):
        v = getattr(c[name], use)
        vals[name] = None if v is None or not math.isfinite(v) else arb(v)
    return vals


def condition_34(config: Config, c: dict[str, ConstantBound]) -> list[ConditionResult]:
    """K_v − αηI > 0 and (34), i.e. R > 0 in (42) by Lemma A1:
    4α[K_p − μ̄I] > p²[λ_M{K_p} + αλ_M{Ĵ⁻ᵀK_vĴ⁻¹} + μ̄]²[K_v − αηI]⁻¹."""
    n = config.n
    g = config.gains()
    Kp, Kv = _mat(g["K_p"]), _mat(g["K_v"])
    alpha = arb(repr(float(config.controller.alpha)))
    lam_Kp = arb(lambda_max_upper(_rows(Kp)))  # an upper bound: conservative for HOLDS
    lam_Kp_lo = arb(float(np.linalg.eigvalsh(g["K_p"]).max())).min(lam_Kp)
    eye = arb_mat(n, n, [arb(1) if i == j else arb(0) for i in range(n) for j in range(n)])
    out: list[ConditionResult] = []

    def matrices(vals, lam):
        if any(v is None for v in vals.values()):
            return None, None
        Kd = Kv - alpha * vals["eta"] * eye
        cst = vals["p"] * (lam + alpha * vals["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"]
                           + vals["mu_bar"])
        try:
            inv = Kd.inv()
        except ZeroDivisionError:
            return Kd, None
        S = 4 * alpha * (Kp - vals["mu_bar"] * eye) - cst * cst * inv
        return Kd, S

    up, lo = _gain_scalars(config, c, "upper"), _gain_scalars(config, c, "lower")
    Kd_up, S_up = matrices(up, lam_Kp)
    Kd_lo, S_lo = matrices(lo, lam_Kp_lo)

    # K_v − αηI > 0
    proved = Kd_up is not None and is_positive_definite(_rows(Kd_up)) is True
    refuted = Kd_lo is not None and _not_pd(Kd_lo)
    margin = lambda_min_lower(_rows(Kd_up)) if Kd_up is not None else None
    eta_up, eta_lo = c["eta"].upper, c["eta"].lower
    need = None if eta_up is None else float_upper(alpha * arb(eta_up))
    out.append(ConditionResult(
        "(34): K_v − αηI > 0", _status(proved, refuted), margin, None,
        f"λ_m{{K_v}} − αη with η ≤ {eta_up} (attained ≥ {eta_lo}); the smallest eigenvalue of "
        f"K_v must exceed αη = {need} N·m·s/rad" if need is not None else
        "η has no finite rigorous bound", unit="N·m·s/rad", name="damping dominates αη"))

    # (34) itself, with its margin read off R of (42): V̇ ≤ −½ yᵀRy ≤ −margin·‖y‖².
    refuted = (Kd_lo is not None and _not_pd(Kd_lo)) or (S_lo is not None and _not_pd(S_lo))
    R_up = _R_matrix(Kv, Kp, alpha, up, lam_Kp, eye)
    proved = (R_up is not None and is_positive_definite(_rows(R_up)) is True
              and S_up is not None and is_positive_definite(_rows(S_up)) is True)
    margin = None if R_up is None else lambda_min_lower(_rows(R_up)) / 2
    mu_up, mu_lo = c["mu_bar"].upper, c["mu_bar"].lower
    detail = (f"Lemma A1 on R of (42) with the rigorous bounds p ≤ {c['p'].upper}, "
              f"μ̄ ≤ {mu_up}, λ̄ = sup λ_M{{Ĵ⁻ᵀK_vĴ⁻¹}} ≤ "
              f"{c['sup_lambda_max_Jhat_invT_Kv_Jhat_inv'].upper}, η ≤ {eta_up}; margin = "
              f"λ_min(R)/2, so that V̇ ≤ −margin·‖[q̇; s(x̃)]‖²")
    if S_up is not None and Kd_up is not None and is_positive_definite(_rows(Kd_up)):
        detail += (f"; λ_min of 4α[K_p − μ̄I] − p²[…]²[K_v − αηI]⁻¹ ≥ "
                   f"{lambda_min_lower(_rows(S_up)):.6g}")
    lam_min_Kp = float(np.linalg.eigvalsh(g["K_p"]).min())
    if mu_lo is not None and lam_min_Kp <= mu_lo:
        detail += (f". K_p − μ̄I is not positive definite: λ_m{{K_p}} = {lam_min_Kp:g} ≤ "
                   f"μ̄ (attained {mu_lo:.6g}); K_p must exceed μ̄ ≈ {mu_up:.6g}")
    out.append(ConditionResult("(34)", _status(proved and (margin or 0) > 0, refuted), margin,
                               None, detail, unit="N·m·s/rad (λ_min(R)/2, (42))",
                               name="Lyapunov derivative negative (Lemma A1 on R)"))
    return out


def _R_matrix(Kv, Kp, alpha, vals, lam, eye) -> arb_mat | None:
    """R of (42): [[2(K_v − αηI), cI], [cI, 2α(K_p − μ̄I)]], c = p[λ_M{K_p} + αλ̄ + μ̄]."""
    if any(v is None for v in vals.values()):
        return None
    n = Kv.nrows()
    cst = vals["p"] * (lam + alpha * vals["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"]
                       + vals["mu_bar"])
    A = 2 * (Kv - alpha * vals["eta"] * eye)
    C = 2 * alpha * (Kp - vals["mu_bar"] * eye)
    R = arb_mat(2 * n, 2 * n)
    for i in range(n):
        for j in range(n):
            R[i, j] = A[i, j]
            R[n + i, n + j] = C[i, j]
        R[i, n + i] = cst
        R[n + i, i] = cst
    return R


def _not_pd(A: arb_mat) -> bool:
    """Proved not positive definite: a vector x with xᵀAx < 0 in ball arithmetic (x from
    the float eigenvector of the smallest eigenvalue), or the ball test says so."""
    rows = _rows(A)
    if is_positive_definite(rows) is False:
        return True
    mid = np.array([[float(x.mid()) for x in r] for r in rows])
    if not np.all(np.isfinite(mid)):
        return False
    w, V = np.linalg.eigh((mid + mid.T) / 2)
    x = [arb(float(v)) for v in V[:, 0]]
    n = len(x)
    quad = sum((x[i] * rows[i][j] * x[j] for i in range(n) for j in range(n)), arb(0))
    return bool(quad < 0)


def condition_32(p_given: float, derived: ConstantBound) -> ConditionResult:
    """(32): the configured p bounds ‖J(q) − Ĵ(q)‖ on Ω."""
    proved = derived.upper is not None and derived.upper <= p_given
    refuted = derived.lower is not None and derived.lower > p_given
    return ConditionResult(
        "(32)", _status(proved, refuted),
        None if derived.upper is None else p_given - derived.upper, derived.witness_q,
        f"the configured p = {p_given} against sup ‖J − Ĵ‖ over Ω ∈ [{derived.lower}, "
        f"{derived.upper}]", unit="", name="given p bounds the Jacobian error")


def condition_33(config: Config, model: ArmModel, quantities: Quantities, region: Region,
                 q_e: np.ndarray, mu_bar: ConstantBound) -> ConditionResult:
    """(33) through Lemma A1 on (37): the symmetric part of
    (K_p + Ĵ⁻ᵀK_vĴ⁻¹ − μ̄I)T_s − α²T_sĴ⁻ᵀMĴ⁻¹T_s is positive definite on the axes where T_s
    is non-zero, for every q ∈ Ω and every T_s considered (see ``verify.T_s_set``)."""
    s = ShapingFunction.from_config(config.shaping("s"))
    g = config.gains()
    n = model.n
    alpha = exact(config.controller.alpha)
    Kp, Kv = (sp.Matrix([[exact(v) for v in row] for row in g[k]]) for k in ("K_p", "K_v"))
    B = quantities.Jhat_invT_M_Jhat_inv
    KvJ = symmetric_part(quantities.Jhat_invT * Kv * quantities.Jhat_inv)
    mu_up, mu_lo = mu_bar.upper, mu_bar.lower
    if mu_up is None:
        return ConditionResult("(33)", Status.INCONCLUSIVE, None, None,
                               "μ̄ has no finite rigorous bound", name=_NAME33)
    mu_sym = sp.Symbol("mu_bar")
    A = Kp + KvJ - mu_sym * sp.eye(n)
    reading = config.verify.T_s_set
    slope_sets = [s.slope_set(i) for i in range(n)]
    finite = all(not (isinstance(t[0], str)) for t in slope_sets)
    if reading == "decoupled" and finite:
        # Saturation: T_s = diag(t), t_i ∈ {0, ρ_i}. The matrix for a support S is the
        # S-principal submatrix of the one with every t_i = ρ_i, so that one decides all.
        T = sp.diag(*[max(v for v in t) for t in slope_sets])
        Q = symmetric_part(A * T) - alpha**2 * T * B * T
        return _pd_over_region("(33)", Q, mu_sym, mu_up, mu_lo, model.q, region, config,
                               "T_s = diag(ρ) (saturation: T_s takes the values {0, ρ_i} "
                               "per axis; every support is a principal submatrix of this one)")
    if reading == "coupled" and s.shape == "saturation":
        x_err = quantities.x_error.subs(dict(zip(quantities.qe, [sp.Rational(float(v))
                                                                 for v in q_e])))
        worst = None
        for support in itertools.product([True, False], repeat=n):
            if not any(support):
                continue
            idx = [i for i in range(n) if support[i]]
            cons = list(region.constraints)
            for i in range(n):
                e2 = exact(s.eps[i]) ** 2
                cons.append(e2 - x_err[i] ** 2 if support[i] else x_err[i] ** 2 - e2)
            sub = Region(region.box, region.symbols, tuple(cons))
            T = sp.diag(*[exact(s.rho[i]) for i in idx])
            A_S = A.extract(idx, idx)
            Q = symmetric_part(A_S * T) - alpha**2 * T * B.extract(idx, idx) * T
            res = _pd_over_region("(33)", Q, mu_sym, mu_up, mu_lo, model.q, sub, config,
                                  f"coupled T_s(x̃(q)) on the part of Ω where the linear zone "
                                  f"holds exactly on axes {[i + 1 for i in idx]}")
            if worst is None or _rank(res) < _rank(worst) or (
                    _rank(res) == _rank(worst) and (res.margin or math.inf) <
                    (worst.margin or math.inf)):
                worst = res
        return worst
    if reading == "coupled":
        x_err = quantities.x_error.subs(dict(zip(quantities.qe, [sp.Rational(float(v))
                                                                 for v in q_e])))
        T = sp.diag(*[s.sympy_slope(i, x_err[i]) for i in range(n)])
        Q = symmetric_part(A * T) - alpha**2 * T * B * T
        return _pd_over_region("(33)", Q, mu_sym, mu_up, mu_lo, model.q, region, config,
                               "coupled T_s(x̃(q))")
    return ConditionResult(
        "(33)", Status.INCONCLUSIVE, None, None,
        f"T_s of a {s.shape} shaping takes every value in (0, ρ_i] per axis, independently of "
        f"q in the decoupled reading; that set is not compact and (33) degenerates as "
        f"t_i → 0, so it cannot be proved in this reading. Set verify.T_s_set = \"coupled\".",
        name="V_0 convex (Lemma A1 on (37))")


def _rank(res: ConditionResult) -> int:
    return {Status.FAILS: 0, Status.INCONCLUSIVE: 1, Status.HOLDS: 2}[res.status]


def _pd_over_region(eq: str, Q: sp.Matrix, mu_sym, mu_up: float, mu_lo, q, region: Region,
                    config: Config, what: str) -> ConditionResult:
    v = config.verify
    Q_up = Q.subs(mu_sym, sp.Rational(mu_up))
    fn = SymmetricMatrixFunction(Q_up, q)
    # The sign of the infimum decides (33); its size is reported to a looser tolerance.
    res = inf_lambda_min(fn, region, rel_tol=max(v.relative_tolerance, CONDITION_TOLERANCE),
                         box_budget=v.box_budget, samples=max(256, 64 * v.multistart),
                         seed=config.simulation.seed)
    if res.witness is None:
        return ConditionResult(eq, Status.HOLDS, None, None,
                               f"{what}: this part of Ω is empty (proved)", name=_NAME33)
    scale = float(np.max(np.abs(fn.matrix_values(np.asarray(res.witness)[None, :]))))
    proved = res.lower is not None and res.lower > MARGIN_FLOOR * max(1.0, scale)
    refuted = False
    wq = [float(x) for x in res.witness]
    if not proved and mu_lo is not None and math.isfinite(mu_lo):
        # With the attained μ̄, is Q still indefinite at the witness? (ball arithmetic)
        Q_lo = Q.subs(mu_sym, sp.Rational(mu_lo))
        k = Q_lo.shape[0]
        at = to_arb(q, Q_lo)(*point_balls(res.witness))
        refuted = _not_pd(arb_mat(k, k, at)) and region.contains_point(res.witness)
    margin = res.lower if res.lower is not None else None
    detail = (f"{what}. inf over Ω of λ_min of the symmetric part with μ̄ ≤ {mu_up:.6g}: "
              f"rigorous lower bound {res.lower}, attained {res.upper:.6g} at q = "
              f"{np.round(res.witness, 6).tolist()}")
    if refuted:
        detail += (f"; with μ̄ = {mu_lo:.6g} (attained) λ_min is still negative at that q "
                   f"(ball arithmetic)")
    return ConditionResult(eq, _status(proved, refuted), margin, wq, detail,
                           unit="λ_min, units of K_p ρ", name=_NAME33)


_NAME33 = "V_0 convex (Lemma A1 on (37))"
