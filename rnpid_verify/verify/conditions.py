"""Theorem 1's conditions and the tuning conditions of Section 2.3, decided soundly.

The formulas are those of :mod:`rnpid_verify.theorem1`; this module decides them. A
condition HOLDS only when it is proved with the rigorous (upper) bounds of the constants and
ball arithmetic; it FAILS only when it fails already with the values attained in Ω (every
constant enters with :data:`~rnpid_verify.theorem1.CONSTANT_EFFECT`, so failing with the
attained values implies failing with the true suprema) re-evaluated in ball arithmetic;
otherwise it is INCONCLUSIVE. Margins are positive when a condition holds.

Each result also says what the design must beat and what it has (``required``, ``actual``,
``ratio`` = actual/required, above 1 where it holds; see each function), in the terms of
its :class:`~rnpid_verify.theorem1.ConditionSpec`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
import sympy as sp
from flint import arb, arb_mat

from .. import theorem1 as t1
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

__all__ = ["applicable", "at_equilibrium", "integral_levels", "condition_28",
           "condition_48", "condition_33", "q33_template", "condition_34", "actuator_margin",
           "condition_32", "kv_factor_33", "not_positive_definite", "ball", "ball_matrix"]

# p_max of (34) for full gain matrices: bisection steps on p (each a ball PD test of R).
_P_MAX_STEPS = 60


def ball(x: float) -> arb:
    """A configuration number as the ball of its decimal value (the number the user wrote)."""
    return arb(repr(float(x)))


def ball_matrix(A) -> arb_mat:
    return arb_mat([[ball(x) for x in row] for row in np.asarray(A, dtype=float)])


def _rows(M: arb_mat) -> list[list[arb]]:
    return [[M[i, j] for j in range(M.ncols())] for i in range(M.nrows())]


def _eye(n: int) -> arb_mat:
    return arb_mat(n, n, [arb(1) if i == j else arb(0) for i in range(n) for j in range(n)])


def _status(proved: bool, refuted: bool) -> Status:
    return Status.HOLDS if proved else Status.FAILS if refuted else Status.INCONCLUSIVE


def _ratio(actual: float | None, required: float | None) -> float | None:
    """actual/required (> 1 where the condition holds); None where it is not a number."""
    if actual is None or required is None or not (math.isfinite(actual)
                                                  and math.isfinite(required)):
        return None
    return actual / required if required > 0 else None


def applicable(config: Config, p_swept: bool = False) -> list[str]:
    """The ids of the conditions that apply to ``config``, in the certificate's order."""
    law = config.controller.law
    ids = []
    if law != "rnpid_gravity":
        ids.append("28")
    if law == "rnpid_gravity" or max(config.vector(config.verify.disturbance_bound)) > 0:
        ids.append("48_50" if law == "rnpid_gravity" else "48_49")
    if config.estimate.p != "derive" or p_swept:
        ids.append("32")
    return ids + ["33", "34_damping", "34", "53" if law == "rnpid_gravity" else "52"]


def kv_factor_33(config: Config):
    """κ of :func:`rnpid_verify.theorem1.q33_combine`: 1 as printed, α as (36) implies."""
    return exact(config.controller.alpha) if config.verify.kv_term_33 == "alpha" else 1


def _result(spec_id: str, status: Status, margin, witness_q, detail: str, *, required=None,
            actual=None, ratio=None, margin_attained=None) -> ConditionResult:
    s = t1.spec(spec_id)
    return ConditionResult(s.equation, status, margin, witness_q, detail, unit=s.unit,
                           name=s.name, id=s.id, required=required, actual=actual,
                           ratio=ratio, margin_attained=margin_attained)


# --- at the equilibrium: (27)-(28), (48)-(50), (52)-(54) ---------------------------------------
def at_equilibrium(model: ArmModel, q_e_balls) -> tuple[arb_mat, arb_mat]:
    """Ĵ(q_e) and g(q_e) as ball matrices, enclosing the values at the true q_e."""
    n = model.n
    J = to_arb(model.q, model.Jhat)(*q_e_balls)
    g = to_arb(model.q, model.g)(*q_e_balls)
    return arb_mat(n, n, J), arb_mat(n, 1, g)


def integral_levels(config: Config, model: ArmModel, q_e_balls, spec_id: str,
                    K_I=None) -> list[arb]:
    """|s′_I,i| of the integral condition ``spec_id`` ("28", "48_49" or "48_50"), per axis
    (:func:`rnpid_verify.theorem1.integral_requirement`), for the config's K_I or ``K_I``."""
    J, g = at_equilibrium(model, q_e_balls)
    KI = ball_matrix(config.gains()["K_I"] if K_I is None else K_I)
    if spec_id == "28":
        d = [arb(0)] * model.n
    else:
        d = [ball(x) for x in config.vector(config.verify.disturbance_bound)]
    scale = ball(config.controller.gravity_estimate.scale) if spec_id == "48_50" else None
    return t1.integral_requirement(J, g, KI, d, scale)


def condition_28(config: Config, model: ArmModel, q_e_balls) -> ConditionResult:
    """(28): |s_I,i(w₀)| ≤ m_I,i ε_I,i with s_I(w₀) = −K_I⁻¹Ĵ⁻ᵀ(q_e)g(q_e), (27)."""
    return _integral_condition("28", config, integral_levels(config, model, q_e_balls, "28"),
                               "s_I(w₀) = −K_I⁻¹Ĵ⁻ᵀ(q_e)g(q_e) of (27)")


def condition_48(config: Config, model: ArmModel, q_e_balls) -> ConditionResult:
    """(48) with (49), or with (50) under gravity compensation (51): |s′_I,i| ≤ m_I,i ε_I,i
    for every constant disturbance with |τ_d,j| ≤ d_j."""
    gravity = config.controller.law == "rnpid_gravity"
    sid = "48_50" if gravity else "48_49"
    what = ("s′_I = K_I⁻¹Ĵ⁻ᵀ(q_e)[τ_d + ĝ(q_e) − g(q_e)] of (50)" if gravity
            else "s′_I = K_I⁻¹Ĵ⁻ᵀ(q_e)[τ_d − g(q_e)] of (49)")
    d = list(map(float, config.vector(config.verify.disturbance_bound)))
    return _integral_condition(sid, config, integral_levels(config, model, q_e_balls, sid),
                               f"{what}, worst case over |τ_d,i| ≤ {d} N·m")


def _integral_condition(spec_id: str, config: Config, levels: list[arb], what: str
                        ) -> ConditionResult:
    """required = |s′_I,i| (upper ends), actual = m_I,i ε_I,i, ratio = min_i actual/required."""
    s_I = config.shaping("s_I")
    n = len(levels)
    required = [float_upper(v) for v in levels]
    shown = ", ".join(f"{float(v.mid()):.6g}" for v in levels)
    if np.all(np.isinf(s_I["eps"])):
        return _result(spec_id, Status.HOLDS, None, None,
                       f"ε_I = ∞: m_I ε_I is infinite and the condition holds trivially; "
                       f"{what} = [{shown}]", required=required,
                       actual=[math.inf] * n, ratio=None)
    bounds = [t1.integral_bound(ball(s_I["m"][i]), ball(s_I["eps"][i])) for i in range(n)]
    margins = [bounds[i] - levels[i] for i in range(n)]
    lo = [float_lower(m) for m in margins]
    hi = [float_upper(m) for m in margins]
    actual = [float_lower(b) for b in bounds]
    k = int(np.argmin(lo))
    top = max(a for a in actual if math.isfinite(a))
    proved = min(lo) > MARGIN_FLOOR * max(1.0, top)
    refuted = min(hi) < 0
    ratios = [a / r if r > 0 else math.inf for a, r in zip(actual, required)]
    ratio = min(ratios)
    return _result(
        spec_id, _status(proved, refuted), min(lo), None,
        f"{what} = [{shown}]; m_I ε_I = {[float(s_I['m'][i] * s_I['eps'][i]) for i in range(n)]}"
        f"; tightest on axis {k + 1}. Margin = min_i (m_I,i ε_I,i − |s_I,i|), in the units of "
        f"s_I (K_I s_I is a task-space force).",
        required=required, actual=actual, ratio=ratio if math.isfinite(ratio) else None,
        margin_attained=min(hi))


def actuator_margin(config: Config, model: ArmModel, q_e_balls,
                    g_hat_sup: Sequence[float | None] | None = None) -> ConditionResult:
    """(52) τ̃ = τ̄ − Ĵᵀ(q_e)K_I π ≥ δ, or (53) with |ĝ(q)|_max subtracted, π_i = ρ_I,i ε_I,i
    (54), in the worst case over the signs of s_I (or signed, as printed).
    required_i = integral torque + δ_i (+ sup|ĝ_i|), actual_i = τ̄_i."""
    n = model.n
    J, _ = at_equilibrium(model, q_e_balls)
    KI = ball_matrix(config.gains()["K_I"])
    s_I = config.shaping("s_I")
    tau = config.vector(config.controller.tau_max)
    delta = config.vector(config.verify.delta)
    sid = "53" if g_hat_sup is not None else "52"
    worst_case = config.verify.actuator_margin_form == "worst_case"
    A = t1.torque_matrix_52(J, KI, worst_case)
    if np.any(np.isinf(s_I["eps"])):
        rows_nonzero = [i for i in range(n) if any(not A[i][j].contains(0) for j in range(n)
                                                   if math.isinf(s_I["eps"][j]))]
        status = Status.FAILS if rows_nonzero else Status.INCONCLUSIVE
        return _result(sid, status, None, None,
                       "ε_I = ∞: π = ρ_I ε_I is infinite, so no torque margin is left for the "
                       "integral action (the unbounded integral of Sch.-B)",
                       required=[math.inf] * n, actual=tau.tolist(), ratio=0.0)
    pi = [t1.pi_54(ball(s_I["rho"][j]), ball(s_I["eps"][j])) for j in range(n)]
    used = t1.integral_torque(A, pi)
    ghat = [None] * n if g_hat_sup is None else [
        arb("inf") if u is None else ball(u) for u in g_hat_sup]
    margins = [t1.actuator_margin(ball(tau[i]), used[i], ball(delta[i]), ghat[i])
               for i in range(n)]
    lo = [float_lower(m) for m in margins]
    hi = [float_upper(m) for m in margins]
    # With (53) the attained side subtracts no ĝ (its sup is only bounded above here).
    if g_hat_sup is not None:
        hi = [float_upper(t1.actuator_margin(ball(tau[i]), used[i], ball(delta[i])))
              for i in range(n)]
    required = [float_upper(ball(tau[i]) - m) for i, m in enumerate(margins)]  # torque needed
    k = int(np.argmin(lo))
    proved = min(lo) > MARGIN_FLOOR * float(np.max(tau))
    refuted = min(hi) < 0
    form = "Σ_j |(Ĵᵀ(q_e)K_I)_ij| π_j" if worst_case else "(Ĵᵀ(q_e)K_I π)_i"
    ratio = min(t / r if r > 0 else math.inf for t, r in zip(tau, required))
    return _result(
        sid, _status(proved, refuted), min(lo), q_e_list(q_e_balls),
        f"τ̄_i − {form}{' − sup|ĝ_i|' if g_hat_sup is not None else ''} − δ_i per joint: "
        f"{[round(v, 6) for v in lo]} N·m (δ = {delta.tolist()}); tightest on joint {k + 1}",
        required=required, actual=tau.tolist(), ratio=ratio if math.isfinite(ratio) else None,
        margin_attained=min(hi))


def q_e_list(q_e_balls) -> list[float]:
    return [float(b.mid()) for b in q_e_balls]


# --- (32) -----------------------------------------------------------------------------------------
def condition_32(p_given: float, derived: ConstantBound) -> ConditionResult:
    """(32): the configured p bounds ‖J(q) − Ĵ(q)‖ on Ω. required = sup ‖J − Ĵ‖ (its rigorous
    upper bound), actual = p."""
    proved = derived.upper is not None and t1.margin_32(p_given, derived.upper) >= 0
    refuted = derived.lower is not None and t1.margin_32(p_given, derived.lower) < 0
    return _result(
        "32", _status(proved, refuted),
        None if derived.upper is None else t1.margin_32(p_given, derived.upper),
        derived.witness_q,
        f"the configured p = {p_given} against sup ‖J − Ĵ‖ over Ω ∈ [{derived.lower}, "
        f"{derived.upper}]", required=derived.upper, actual=float(p_given),
        ratio=_ratio(float(p_given), derived.upper))


# --- (34) and K_v − αηI > 0 ---------------------------------------------------------------------
def _gain_scalars(c: dict[str, ConstantBound], side: str) -> dict[str, arb] | None:
    """(p, μ̄, λ̄, η and η's parts) as arb balls at their rigorous upper bounds (``side =
    "upper"``) or attained values (``"lower"``); None where one is missing."""
    vals = {}
    for name in ("p", "mu_bar", "sup_lambda_max_Jhat_invT_Kv_Jhat_inv", "eta", "k_c",
                 "sup_norm_Jhat_inv", "sup_norm_Jhat_T", "sup_norm_Jhat_invT_M"):
        v = getattr(c[name], side) if name in c else None
        if v is None or not math.isfinite(v):
            if name in ("p", "mu_bar", "sup_lambda_max_Jhat_invT_Kv_Jhat_inv", "eta"):
                return None
            vals[name] = None
            continue
        vals[name] = arb(v)
    return vals


def _assemble(blocks, n: int) -> arb_mat:
    R = arb_mat(2 * n, 2 * n)
    for bi, row in enumerate(blocks):
        for bj, B in enumerate(row):
            for i in range(n):
                for j in range(n):
                    R[bi * n + i, bj * n + j] = B[i, j]
    return R


def _r42(config: Config, vals: dict[str, arb], lam_Kp: arb, p: arb | None = None,
         eta_value: arb | None = None) -> tuple[arb_mat, arb_mat | None, arb_mat]:
    """(K_v − αηI, the Schur form of (34) or None where K_v − αηI is singular, R of (42))."""
    n = config.n
    g = config.gains()
    Kp, Kv = ball_matrix(g["K_p"]), ball_matrix(g["K_v"])
    alpha, eye = ball(config.controller.alpha), _eye(n)
    p = vals["p"] if p is None else p
    eta_value = vals["eta"] if eta_value is None else eta_value
    mu, lam = vals["mu_bar"], vals["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"]
    c = t1.coupling_42(p, lam_Kp, alpha, lam, mu)
    D = t1.damping_34(Kv, alpha, eta_value, eye)
    try:
        S = t1.schur_34(Kp, mu, alpha, c, D.inv(), eye)
    except ZeroDivisionError:
        S = None
    return D, S, _assemble(t1.r42_blocks(Kv, Kp, alpha, eta_value, mu, c, eye), n)


def _eta_in_p(config: Config, vals: dict[str, arb]) -> tuple[arb, arb] | None:
    """(η₀, η₁) with η = η₀ + η₁p, from the rigorous parts (None if one is missing)."""
    parts = [vals.get(k) for k in ("k_c", "sup_norm_Jhat_inv", "sup_norm_Jhat_T",
                                   "sup_norm_Jhat_invT_M")]
    if any(v is None for v in parts):
        return None
    s = config.shaping("s")
    return t1.eta_affine_in_p(parts[0], *parts[1:], ball(max(s["rho"])), ball(max(s["eps"])),
                              arb(config.n).sqrt())


def largest_p(config: Config, vals: dict[str, arb], lam_Kp: arb) -> float | None:
    """The largest p for which R of (42) is proved positive definite with the other
    constants at ``vals`` (η = η₀ + η₁p): a rigorous lower bound of it, 0.0 when no p ≥ 0
    works, None when η's parts are missing. Diagonal gains: the closed form per axis
    (:func:`rnpid_verify.theorem1.largest_p_34`); full gains: bisection on p."""
    e01 = _eta_in_p(config, vals)
    if e01 is None:
        return None
    eta0, eta1 = e01
    g = config.gains()
    alpha = ball(config.controller.alpha)
    mu, lam = vals["mu_bar"], vals["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"]
    if _diagonal(g["K_p"]) and _diagonal(g["K_v"]):
        roots = []
        for kp, kv in zip(np.diag(g["K_p"]), np.diag(g["K_v"])):
            kp_, kv_ = ball(kp), ball(kv)
            if not (kp_ - mu > 0 and kv_ - alpha * eta0 > 0):
                return 0.0
            roots.append(float_lower(t1.largest_p_34(kv_, kp_, alpha, eta0, eta1, lam_Kp,
                                                      lam, mu)))
        return max(0.0, min(roots))

    def holds(p: float) -> bool:
        pb = arb(p)
        _, _, R = _r42(config, vals, lam_Kp, p=pb, eta_value=eta0 + eta1 * pb)
        return is_positive_definite(_rows(R)) is True

    if not holds(0.0):
        return 0.0
    lo, hi = 0.0, 1e-3
    while holds(hi) and hi < 1e6:
        lo, hi = hi, 2 * hi
    for _ in range(_P_MAX_STEPS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return lo


def _diagonal(A: np.ndarray) -> bool:
    return bool(np.count_nonzero(A - np.diag(np.diag(A))) == 0)


def condition_34(config: Config, c: dict[str, ConstantBound]) -> list[ConditionResult]:
    """K_v − αηI > 0 and (34), i.e. R > 0 in (42) by Lemma A1:
    4α[K_p − μ̄I] > p²[λ_M{K_p} + αλ̄ + μ̄]²[K_v − αηI]⁻¹.

    K_v − αηI > 0: required = αη, actual = λ_min(K_v). (34): required = p, actual = the
    largest p for which R is proved positive definite with these gains (the other constants
    at their rigorous bounds; 0 when K_p − μ̄I or K_v − αη(p = 0)I is not positive definite)."""
    g = config.gains()
    alpha = ball(config.controller.alpha)
    lam_Kp = arb(lambda_max_upper(ball_matrix(g["K_p"])))  # an upper bound: sound for HOLDS
    lam_Kp_lo = arb(float(np.linalg.eigvalsh(g["K_p"]).max())).min(lam_Kp)
    lam_min_Kv = (float(np.min(np.diag(g["K_v"]))) if _diagonal(g["K_v"])
                  else lambda_min_lower(ball_matrix(g["K_v"])))
    up, lo = _gain_scalars(c, "upper"), _gain_scalars(c, "lower")
    D_up, S_up, R_up = _r42(config, up, lam_Kp) if up else (None, None, None)
    D_lo, S_lo, R_lo = _r42(config, lo, lam_Kp_lo) if lo else (None, None, None)
    out: list[ConditionResult] = []

    # K_v − αηI > 0
    proved = D_up is not None and is_positive_definite(_rows(D_up)) is True
    refuted = D_lo is not None and not_positive_definite(D_lo)
    margin = lambda_min_lower(_rows(D_up)) if D_up is not None else None
    eta_up, eta_lo = c["eta"].upper, c["eta"].lower
    need = None if eta_up is None else float_upper(alpha * arb(eta_up))
    out.append(_result(
        "34_damping", _status(proved, refuted), margin, None,
        f"λ_m{{K_v}} − αη with η ≤ {eta_up} (attained ≥ {eta_lo}); the smallest eigenvalue of "
        f"K_v must exceed αη = {need} N·m·s/rad" if need is not None else
        "η has no finite rigorous bound", required=need, actual=lam_min_Kv,
        ratio=_ratio(lam_min_Kv, need)))

    # (34) itself, with its margin read off R of (42): V̇ ≤ −½ yᵀRy ≤ −margin·‖y‖².
    refuted = (D_lo is not None and not_positive_definite(D_lo)) or (
        S_lo is not None and not_positive_definite(S_lo))
    proved = (R_up is not None and is_positive_definite(_rows(R_up)) is True
              and S_up is not None and is_positive_definite(_rows(S_up)) is True)
    margin = None if R_up is None else lambda_min_lower(_rows(R_up)) / 2
    mu_up, mu_lo = c["mu_bar"].upper, c["mu_bar"].lower
    detail = (f"Lemma A1 on R of (42) with the rigorous bounds p ≤ {c['p'].upper}, "
              f"μ̄ ≤ {mu_up}, λ̄ = sup λ_M{{Ĵ⁻ᵀK_vĴ⁻¹}} ≤ "
              f"{c['sup_lambda_max_Jhat_invT_Kv_Jhat_inv'].upper}, η ≤ {eta_up}; margin = "
              f"λ_min(R)/2, so that V̇ ≤ −margin·‖[q̇; s(x̃)]‖²")
    if S_up is not None and D_up is not None and is_positive_definite(_rows(D_up)):
        detail += (f"; λ_min of 4α[K_p − μ̄I] − p²[…]²[K_v − αηI]⁻¹ ≥ "
                   f"{lambda_min_lower(_rows(S_up)):.6g}")
    lam_min_Kp = float(np.linalg.eigvalsh(g["K_p"]).min())
    if mu_lo is not None and lam_min_Kp <= mu_lo:
        detail += (f". K_p − μ̄I is not positive definite: λ_m{{K_p}} = {lam_min_Kp:g} ≤ "
                   f"μ̄ (attained {mu_lo:.6g})")
    p_max = largest_p(config, up, lam_Kp) if up else None
    p_up = c["p"].upper
    out.append(_result("34", _status(proved and (margin or 0) > 0, refuted), margin, None,
                       detail, required=p_up, actual=p_max, ratio=_ratio(p_max, p_up)))
    return out


def not_positive_definite(A: arb_mat) -> bool:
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


# --- (33) ---------------------------------------------------------------------------------------
def q33_template(config: Config, quantities: Quantities, T: sp.Matrix, mu_bar,
                 support: Sequence[int] | None = None) -> sp.Matrix:
    """Q of (33) as a SymPy matrix in q (:func:`rnpid_verify.theorem1.q33`) with the config's
    exact gains, T_s = ``T`` and μ̄ = ``mu_bar`` (a number or a symbol); restricted to the
    axes ``support`` (principal submatrices) when given."""
    g = config.gains()
    n = config.n
    Kp, Kv = (sp.Matrix([[exact(v) for v in row] for row in g[k]]) for k in ("K_p", "K_v"))
    KvJ = symmetric_part(quantities.Jhat_invT * Kv * quantities.Jhat_inv)
    B = quantities.Jhat_invT_M_Jhat_inv
    idx = list(range(n)) if support is None else list(support)
    if support is not None:
        Kp, KvJ, B = Kp.extract(idx, idx), KvJ.extract(idx, idx), B.extract(idx, idx)
    return t1.q33(Kp, KvJ, T, B, mu_bar, exact(config.controller.alpha),
                  kv_factor_33(config))


def condition_33(config: Config, model: ArmModel, quantities: Quantities, region: Region,
                 q_e: np.ndarray, mu_bar: ConstantBound) -> ConditionResult:
    """(33) through Lemma A1 on (37): the symmetric part of
    (K_p + Ĵ⁻ᵀK_vĴ⁻¹ − μ̄I)T_s − α²T_sĴ⁻ᵀMĴ⁻¹T_s is positive definite on the axes where T_s
    is non-zero, for every q ∈ Ω and every T_s considered (see ``verify.T_s_set``).

    required = μ̄; actual = the largest μ̄ the gains tolerate (a rigorous lower bound:
    with Q(μ̄) ⪰ λI and T_s between t_min I and t_max I, Q(μ) ⪰ 0 for every
    μ ≤ μ̄ + λ/t_max when λ ≥ 0, μ̄ + λ/t_min when λ < 0)."""
    s = ShapingFunction.from_config(config.shaping("s"))
    n = model.n
    mu_up, mu_lo = mu_bar.upper, mu_bar.lower
    if mu_up is None:
        return _result("33", Status.INCONCLUSIVE, None, None, "μ̄ has no finite rigorous bound")
    mu_sym = sp.Symbol("mu_bar")
    reading = config.verify.T_s_set
    slope_sets = [s.slope_set(i) for i in range(n)]
    finite = all(not (isinstance(t[0], str)) for t in slope_sets)
    if reading == "decoupled" and finite:
        # Saturation: T_s = diag(t), t_i ∈ {0, ρ_i}. The matrix for a support S is the
        # S-principal submatrix of the one with every t_i = ρ_i, so that one decides all.
        tops = [max(v for v in t) for t in slope_sets]
        Q = q33_template(config, quantities, sp.diag(*[exact(x) for x in tops]), mu_sym)
        return _pd_over_region(Q, mu_sym, mu_up, mu_lo, model.q, region, config, tops,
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
            Q = q33_template(config, quantities, T, mu_sym, idx)
            res = _pd_over_region(Q, mu_sym, mu_up, mu_lo, model.q, sub, config,
                                  [s.rho[i] for i in idx],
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
        Q = q33_template(config, quantities, T, mu_sym)
        return _pd_over_region(Q, mu_sym, mu_up, mu_lo, model.q, region, config, None,
                               "coupled T_s(x̃(q))")
    return _result(
        "33", Status.INCONCLUSIVE, None, None,
        f"T_s of a {s.shape} shaping takes every value in (0, ρ_i] per axis, independently of "
        f"q in the decoupled reading; that set is not compact and (33) degenerates as "
        f"t_i → 0, so it cannot be proved in this reading. Set verify.T_s_set = \"coupled\".",
        required=mu_up)


def _rank(res: ConditionResult) -> int:
    return {Status.FAILS: 0, Status.INCONCLUSIVE: 1, Status.HOLDS: 2}[res.status]


def _tolerated_mu(mu_up: float, lam: float | None, slopes: Sequence[float] | None
                  ) -> float | None:
    """A rigorous lower bound of the largest μ̄ for which Q stays positive semidefinite."""
    if lam is None or slopes is None or not math.isfinite(lam):
        return None
    t = min(slopes) if lam < 0 else max(slopes)
    return float_lower(arb(mu_up) + arb(lam) / ball(t))


def _pd_over_region(Q: sp.Matrix, mu_sym, mu_up: float, mu_lo, q, region: Region,
                    config: Config, slopes: Sequence[float] | None, what: str
                    ) -> ConditionResult:
    v = config.verify
    # μ̄ stays a symbol of the compiled code: another μ̄ (another workspace, a design
    # variant) evaluates the same functions
    fn = SymmetricMatrixFunction(Q, q, {mu_sym: mu_up})
    # The sign of the infimum decides (33); its size is reported to a looser tolerance.
    res = inf_lambda_min(fn, region, rel_tol=max(v.relative_tolerance, CONDITION_TOLERANCE),
                         box_budget=v.box_budget, samples=max(256, 64 * v.multistart),
                         seed=config.simulation.seed)
    if res.witness is None:
        # Only a rigorous proof that this part of Ω is empty makes the condition vacuous
        # here; no point found (an overflow, a NaN) proves nothing.
        empty = res.lower is not None and res.lower == math.inf
        return _result("33", Status.HOLDS if empty else Status.INCONCLUSIVE, None, None,
                       f"{what}: this part of Ω is empty (proved)" if empty else
                       f"{what}: no point of Ω could be evaluated ({res.message}); nothing "
                       f"is proved", required=mu_up)
    scale = float(np.max(np.abs(fn.matrix_values(np.asarray(res.witness)[None, :]))))
    proved = res.lower is not None and math.isfinite(scale) and \
        res.lower > MARGIN_FLOOR * max(1.0, scale)
    refuted = False
    wq = [float(x) for x in res.witness]
    if not proved and mu_lo is not None and math.isfinite(mu_lo):
        # With the attained μ̄, is Q still indefinite at the witness? (ball arithmetic)
        k = Q.shape[0]
        at = to_arb(q, Q, parameters={mu_sym: mu_lo})(*point_balls(res.witness))
        refuted = not_positive_definite(arb_mat(k, k, at)) and region.contains_point(res.witness)
    margin = res.lower if res.lower is not None else None
    detail = (f"{what}. inf over Ω of λ_min of the symmetric part with μ̄ ≤ {mu_up:.6g}: "
              f"rigorous lower bound {res.lower}, attained {res.upper:.6g} at q = "
              f"{np.round(res.witness, 6).tolist()}")
    if refuted:
        detail += (f"; with μ̄ = {mu_lo:.6g} (attained) λ_min is still negative at that q "
                   f"(ball arithmetic)")
    actual = _tolerated_mu(mu_up, margin, slopes)
    return ConditionResult(
        "(33)", _status(proved, refuted), margin, wq, detail, unit=t1.spec("33").unit,
        name=t1.spec("33").name, id="33", required=mu_up, actual=actual,
        ratio=_ratio(actual, mu_up) if actual is not None else None,
        margin_attained=float(res.upper))
