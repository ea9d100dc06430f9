"""Theorem 1 and the tuning conditions of Section 2.3, each formula written once.

Every consumer evaluates these definitions and none retypes them: the certificate
(:mod:`.verify.conditions`), the feasibility maps, the gain synthesis and the ε_I tuning
assistant (:mod:`.design`), the fixes of the certificate, and the audit of the proof
(:mod:`.audit`). The formulas are written over duck-typed arithmetic:

* scalar parts use only +, −, ×, / (and a square root where a closed form needs one), so one
  definition evaluates over python-flint balls (the certificate's proofs), outward-rounded
  float intervals (:class:`.verify.interval.Interval`, the maps), floats and cvxpy
  expressions (the synthesis) and CasADi or mpmath numbers (the audit);
* matrix parts use only +, −, scalar ×, ``@`` and transposition, so one definition builds
  the SymPy template of a matrix function of q (which :mod:`.derivations.codegen` compiles
  to ball arithmetic), a batch of NumPy matrices, a cvxpy expression or a CasADi matrix.

Each condition also has a frozen :class:`ConditionSpec`: a stable id, the equation label,
the unit of its margin and of its required/actual values, and the direction in which each
design parameter moves its margin. Every workspace constant it uses is a supremum over Ω and
enters with :attr:`Effect.LOWER` (a larger supremum never helps), which fixes once that
HOLDS is decided with the rigorous upper bounds and FAILS with the attained values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

__all__ = [
    "Effect", "ConditionSpec", "CONDITIONS", "spec", "CONSTANT_EFFECT",
    "eta", "eta_terms", "eta_affine_in_p",
    "coupling_42", "damping_34", "r42_blocks", "r42_axis_margin", "vdot_bound_42",
    "schur_34", "largest_p_34",
    "q33", "q33_parts", "q33_combine", "h37_blocks", "sym",
    "integral_requirement", "integral_bound", "pi_54", "torque_matrix_52",
    "integral_torque", "torque_available", "actuator_margin",
    "margin_32",
]


class Effect(StrEnum):
    """How raising one quantity, the others fixed, moves a condition's margin."""

    RAISE = "raise"                # raising it never lowers the margin
    LOWER = "lower"                # lowering it never lowers the margin
    NOT_MONOTONE = "not monotone"  # the condition can hold on an interval only


# Every workspace constant is a supremum over Ω: raising it never helps.
CONSTANT_EFFECT = Effect.LOWER


@dataclass(frozen=True)
class ConditionSpec:
    """What a condition is: the record the certificate, maps, fixes and reports share.

    Attributes
    ----------
    id : str
        Stable identifier (results are looked up by it, never by their English name).
    equation : str
        The paper's label, e.g. ``"(33)"``.
    name : str
        A few words on what the condition secures.
    unit : str
        Unit of the margin.
    required, actual : str
        What the design must beat and what it has (``ConditionResult.required`` /
        ``.actual``); ``ratio`` = actual/required, above 1 where the condition holds.
    quantity_unit : str
        Unit of ``required`` and ``actual``.
    parameters : tuple of (config key, Effect)
        The design parameters the condition depends on, each with its effect (for
        diagonal gains and a ρ shared by every axis; see the notes of the conditions).
    constants : tuple of str
        The workspace constants it uses (each with :data:`CONSTANT_EFFECT`).
    """

    id: str
    equation: str
    name: str
    unit: str
    required: str
    actual: str
    quantity_unit: str
    parameters: tuple[tuple[str, Effect], ...]
    constants: tuple[str, ...] = ()

    def effect(self, parameter: str) -> Effect | None:
        return dict(self.parameters).get(parameter)

    @property
    def parameter_keys(self) -> tuple[str, ...]:
        return tuple(k for k, _ in self.parameters)


_INTEGRAL = (("controller.K_I", Effect.RAISE), ("controller.s_I.eps", Effect.RAISE))
_MARGIN = (("controller.K_I", Effect.LOWER), ("controller.s_I.eps", Effect.LOWER),
           ("controller.tau_max", Effect.RAISE))
_ETA_PARTS = ("k_c", "p", "sup_norm_Jhat_inv", "sup_norm_Jhat_T", "sup_norm_Jhat_invT_M")

CONDITIONS: tuple[ConditionSpec, ...] = (
    ConditionSpec(
        "28", "(28)", "integral bound covers the equilibrium", "units of s_I",
        "|s_I,i(w₀)|, s_I(w₀) = −K_I⁻¹Ĵ⁻ᵀ(q_e)g(q_e) of (27)", "m_I,i ε_I,i",
        "units of s_I", _INTEGRAL),
    ConditionSpec(
        "48_49", "(48)/(49)", "integral bound covers equilibrium and disturbance",
        "units of s_I", "|s′_I,i|, (49), worst case over |τ_d| ≤ verify.disturbance_bound",
        "m_I,i ε_I,i", "units of s_I", _INTEGRAL),
    ConditionSpec(
        "48_50", "(48)/(50)", "integral bound covers the gravity-compensation error",
        "units of s_I", "|s′_I,i|, (50), worst case over |τ_d| ≤ verify.disturbance_bound",
        "m_I,i ε_I,i", "units of s_I", _INTEGRAL),
    ConditionSpec(
        "32", "(32)", "given p bounds the Jacobian error", "m/rad",
        "sup over Ω of ‖J(q) − Ĵ(q)‖", "the configured p (estimate.p)", "m/rad",
        (("estimate.p", Effect.RAISE),), ("p_derived",)),
    ConditionSpec(
        "33", "(33)", "V_0 convex (Lemma A1 on (37))", "λ_min, units of K_p ρ",
        "μ̄ (16)", "the largest μ̄ the gains tolerate in (33)", "units of K_p",
        (("controller.K_p", Effect.RAISE), ("controller.K_v", Effect.RAISE),
         ("controller.alpha", Effect.LOWER), ("controller.s.rho", Effect.NOT_MONOTONE),
         ("controller.s.eps", Effect.RAISE), ("workspace", Effect.LOWER)), ("mu_bar",)),
    ConditionSpec(
        "34_damping", "(34): K_v − αηI > 0", "damping dominates αη", "N·m·s/rad",
        "αη", "λ_min(K_v)", "N·m·s/rad",
        (("controller.K_v", Effect.RAISE), ("controller.alpha", Effect.LOWER),
         ("controller.s.rho", Effect.LOWER), ("controller.s.eps", Effect.LOWER),
         ("estimate.p", Effect.LOWER), ("workspace", Effect.LOWER)), _ETA_PARTS + ("eta",)),
    ConditionSpec(
        "34", "(34)", "Lyapunov derivative negative (Lemma A1 on R)",
        "N·m·s/rad (λ_min(R)/2, (42))",
        "p, the bound (32) on the Jacobian error",
        "the largest p for which R of (42) is positive definite", "m/rad",
        (("controller.K_p", Effect.NOT_MONOTONE), ("controller.K_v", Effect.NOT_MONOTONE),
         ("controller.alpha", Effect.NOT_MONOTONE), ("controller.s.rho", Effect.NOT_MONOTONE),
         ("controller.s.eps", Effect.NOT_MONOTONE), ("estimate.p", Effect.LOWER),
         ("workspace", Effect.LOWER)),
        _ETA_PARTS + ("mu_bar", "sup_lambda_max_Jhat_invT_Kv_Jhat_inv", "eta")),
    ConditionSpec(
        "52", "(52)", "actuator margin", "N·m",
        "integral torque Σ_j |(Ĵᵀ(q_e)K_I)_ij| π_j + δ_i per joint", "τ̄_i", "N·m", _MARGIN),
    ConditionSpec(
        "53", "(53)", "actuator margin with gravity compensation", "N·m",
        "integral torque + sup_Ω |ĝ_i| + δ_i per joint", "τ̄_i", "N·m", _MARGIN,
        ("sup_abs_g_hat",)),
)
_BY_ID = {c.id: c for c in CONDITIONS}


def spec(condition_id: str) -> ConditionSpec:
    """The :class:`ConditionSpec` of a stable id ("28", "33", "34_damping", ...)."""
    return _BY_ID[condition_id]


# --- helpers of the duck-typed matrix arithmetic --------------------------------------------
def _transpose(A):
    """Aᵀ; for a NumPy batch (…, n, n) the transpose of each matrix."""
    return np.swapaxes(A, -1, -2) if isinstance(A, np.ndarray) else A.T


def sym(A):
    """The symmetric part (A + Aᵀ)/2 (Lemma A1 is applied to symmetric matrices)."""
    return (A + _transpose(A)) / 2


def _sqrt(x):
    if hasattr(x, "sqrt"):
        return x.sqrt()
    if isinstance(x, np.ndarray):
        return np.sqrt(x)
    return math.sqrt(x)


# --- η of Theorem 1 ----------------------------------------------------------------------------
def eta_terms(k_c, p, norm_Jhat_inv, norm_Jhat_T, norm_Jhat_invT_M, rho_bar, eps_bar, sqrt_n):
    """The two terms of η: k_c ρ̄ ε̄ √n ‖Ĵ⁻¹‖, the bound (41) of the Coriolis term, and
    ρ̄ [p + ‖Ĵᵀ‖] ‖Ĵ⁻ᵀM‖_M, the bound (40). With q-dependent norms they are the right sides
    of (41) and (40) at q; with the suprema over Ω they make η."""
    return (k_c * rho_bar * eps_bar * sqrt_n * norm_Jhat_inv,
            rho_bar * (p + norm_Jhat_T) * norm_Jhat_invT_M)


def eta(k_c, p, sup_norm_Jhat_inv, sup_norm_Jhat_T, sup_norm_Jhat_invT_M, rho_bar, eps_bar,
        sqrt_n):
    """η of Theorem 1: η = k_c ρ̄ ε̄ √n ‖Ĵ⁻¹‖ + ρ̄ [p + ‖Ĵᵀ‖] ‖Ĵ⁻ᵀM‖_M, each norm replaced by
    its supremum over Ω. Increasing in every argument (all are ≥ 0)."""
    coriolis, cross = eta_terms(k_c, p, sup_norm_Jhat_inv, sup_norm_Jhat_T,
                                sup_norm_Jhat_invT_M, rho_bar, eps_bar, sqrt_n)
    return coriolis + cross


def eta_affine_in_p(k_c, sup_norm_Jhat_inv, sup_norm_Jhat_T, sup_norm_Jhat_invT_M, rho_bar,
                    eps_bar, sqrt_n):
    """η = η₀ + η₁ p: returns (η₀, η₁) = (η at p = 0, η at p = 1 − η at p = 0). In interval
    or ball arithmetic the difference encloses the true slope, so η₀ + η₁p encloses η."""
    args = (sup_norm_Jhat_inv, sup_norm_Jhat_T, sup_norm_Jhat_invT_M, rho_bar, eps_bar, sqrt_n)
    at0 = eta(k_c, 0, *args)
    return at0, eta(k_c, 1, *args) - at0


# --- (34) and R of (42) ------------------------------------------------------------------------
def coupling_42(p, lambda_max_K_p, alpha, lambda_bar, mu_bar):
    """The off-diagonal coefficient of R in (42): p[λ_M{K_p} + αλ̄ + μ̄], with
    λ̄ = sup_Ω λ_M{Ĵ⁻ᵀK_vĴ⁻¹}."""
    return p * (lambda_max_K_p + alpha * lambda_bar + mu_bar)


def damping_34(K_v, alpha, eta_value, eye):
    """K_v − αηI, which (34) inverts and requires positive definite."""
    return K_v - alpha * eta_value * eye


def r42_blocks(K_v, K_p, alpha, eta_value, mu_bar, coupling, eye):
    """R of (42) as blocks ((R₁₁, R₁₂), (R₂₁, R₂₂)):
    R = [[2(K_v − αηI), cI], [cI, 2α(K_p − μ̄I)]], c = :func:`coupling_42`, so that
    V̇ ≤ −½ yᵀRy for y = [‖q̇‖; ‖s(x̃)‖] (on the direction of each). Assemble them with
    ``np.block``, ``cvxpy.bmat``, a SymPy block matrix or an arb matrix."""
    off = coupling * eye
    return ((2 * damping_34(K_v, alpha, eta_value, eye), off),
            (off, 2 * alpha * (K_p - mu_bar * eye)))


def schur_34(K_p, mu_bar, alpha, coupling, damping_inverse, eye):
    """(34) as the Schur complement of Lemma A1 in R:
    4α[K_p − μ̄I] − p²[λ_M{K_p} + αλ̄ + μ̄]²[K_v − αηI]⁻¹ (positive definite iff (34))."""
    return 4 * alpha * (K_p - mu_bar * eye) - coupling * coupling * damping_inverse


def r42_axis_margin(k_v, k_p, alpha, eta_value, mu_bar, coupling):
    """λ_min(R)/2 of (42) for diagonal gains, on one axis: R splits into the 2×2 blocks
    [[2d, c], [c, 2a]] with d = k_v − αη, a = α(k_p − μ̄), whose smallest eigenvalue halved
    is (d + a)/2 − √(((d − a)/2)² + c²/4). The margin of (34) is the least over the axes."""
    d = k_v - alpha * eta_value
    a = alpha * (k_p - mu_bar)
    half = (d - a) * 0.5
    return (d + a) * 0.5 - _sqrt(half * half + coupling * coupling * 0.25)


def largest_p_34(k_v, k_p, alpha, eta0, eta1, lambda_max_K_p, lambda_bar, mu_bar):
    """The largest p for which R of (42) is positive definite on one axis of diagonal gains.

    With η = η₀ + η₁p (:func:`eta_affine_in_p`) the determinant condition of the axis block,
    4α(k_p − μ̄)(k_v − αη₀ − αη₁p) − p²c₁² > 0 with c₁ = λ_M{K_p} + αλ̄ + μ̄, is a concave
    quadratic γ − βp − c₁²p² in p; its positive root is 2γ / (β + √(β² + 4c₁²γ)). Valid
    (and R positive definite for every p below it) only where k_p > μ̄ and k_v > αη₀; the
    caller checks those signs."""
    a = alpha * (k_p - mu_bar)
    gamma = 4 * a * (k_v - alpha * eta0)
    beta = 4 * a * alpha * eta1
    c1 = coupling_42(1, lambda_max_K_p, alpha, lambda_bar, mu_bar)
    return 2 * gamma / (beta + _sqrt(beta * beta + 4 * c1 * c1 * gamma))


def vdot_bound_42(qd_R11_qd, s_R22_s, coupling, qd_norm, s_norm):
    """The right side of (42) at a state: −q̇ᵀ[K_v − αηI]q̇ − αsᵀ[K_p − μ̄I]s
    + p[λ_M{K_p} + αλ̄ + μ̄]‖q̇‖‖s‖, given the quadratic forms of R₁₁ and R₂₂
    (:func:`r42_blocks`) at q̇ and s(x̃)."""
    return -qd_R11_qd / 2 - s_R22_s / 2 + coupling * qd_norm * s_norm


# --- (33) and (37) -------------------------------------------------------------------------------
def h37_blocks(M, M_Jhat_inv, K_p, Jhat_invT_Kv_Jhat_inv, mu_bar, T_s, alpha, eye,
               kv_factor=1):
    """The Hessian (37) of V_0 as blocks ((M, αMĴ⁻¹T_s), (αT_sĴ⁻ᵀM, (K_p + κĴ⁻ᵀK_vĴ⁻¹ − μ̄I)T_s)).
    (33) is Lemma A1 on it: the symmetric part of the Schur complement of M,
    (K_p + κĴ⁻ᵀK_vĴ⁻¹ − μ̄I)T_s − α²T_sĴ⁻ᵀMĴ⁻¹T_s, which is :func:`q33`."""
    off = alpha * M_Jhat_inv @ T_s
    return ((M, off), (_transpose(off),
                       (K_p + kv_factor * Jhat_invT_Kv_Jhat_inv - mu_bar * eye) @ T_s))


def q33_parts(K_p, Jhat_invT_Kv_Jhat_inv, T_s, Jhat_invT_M_Jhat_inv):
    """The four matrices (33) is linear in: P = sym(K_pT_s), W = sym(Ĵ⁻ᵀK_vĴ⁻¹T_s), T_s and
    G = T_sĴ⁻ᵀMĴ⁻¹T_s (T_s diagonal)."""
    T = T_s
    return (sym(K_p @ T), sym(Jhat_invT_Kv_Jhat_inv @ T), T,
            T @ Jhat_invT_M_Jhat_inv @ T)


def q33_combine(P, W, T_s, G, mu_bar, alpha_sq, kv_factor=1):
    """Q = P + κW − μ̄T_s − α²G from :func:`q33_parts`: the symmetric part of
    (K_p + κĴ⁻ᵀK_vĴ⁻¹ − μ̄I)T_s − α²T_sĴ⁻ᵀMĴ⁻¹T_s, whose positive definiteness is (33) read
    through Lemma A1 on (37). κ = 1 as printed; κ = α is the K_v term that (36) implies
    (``verify.kv_term_33``)."""
    return P + kv_factor * W - mu_bar * T_s - alpha_sq * G


def q33(K_p, Jhat_invT_Kv_Jhat_inv, T_s, Jhat_invT_M_Jhat_inv, mu_bar, alpha, kv_factor=1):
    """(33): sym[(K_p + κĴ⁻ᵀK_vĴ⁻¹ − μ̄I)T_s] − α²T_sĴ⁻ᵀMĴ⁻¹T_s (see :func:`q33_combine`)."""
    return q33_combine(*q33_parts(K_p, Jhat_invT_Kv_Jhat_inv, T_s, Jhat_invT_M_Jhat_inv),
                       mu_bar, alpha * alpha, kv_factor)


# --- (27)-(28), (48)-(50) and (52)-(54): at q_e, in ball arithmetic ------------------------------
def gravity_integral_term(Jhat, g, K_I, gravity_scale=None):
    """s_I = K_I⁻¹Ĵ⁻ᵀ(ĝ − g), the integral term with which the loop holds q at rest with
    x̃ = 0: at q_e it is s_I(w₀) of (27) (ĝ = 0) or of (50) (ĝ = ``gravity_scale``·g).
    Arb matrices (Ĵ n×n, g n×1, K_I n×n); raises ZeroDivisionError where Ĵ or K_I is not
    proved nonsingular."""
    f0 = (gravity_scale - 1) * g if gravity_scale is not None else -g
    return K_I.solve(Jhat.transpose().solve(f0))


def integral_requirement(Jhat_e, g_e, K_I, disturbance_bound, gravity_scale=None) -> list:
    """|s′_I,i| per axis: the level the integral action must reach at the equilibrium.

    s′_I = K_I⁻¹Ĵ⁻ᵀ(q_e)[τ_d − g(q_e)] (49), or K_I⁻¹Ĵ⁻ᵀ(q_e)[τ_d + ĝ(q_e) − g(q_e)] (50)
    with ĝ = ``gravity_scale``·g; it is affine in τ_d, so its largest |entry| over
    |τ_d,j| ≤ d_j is |K_I⁻¹Ĵ⁻ᵀ(q_e)f₀|_i + Σ_j |(K_I⁻¹Ĵ⁻ᵀ(q_e))_ij| d_j. With d = 0 and no
    gravity compensation it is |s_I(w₀)| of (27). Arguments are arb matrices (Ĵ(q_e) n×n,
    g(q_e) n×1, K_I n×n) and arb balls d_j; returns arb balls."""
    n = Jhat_e.nrows()
    G = K_I.solve(Jhat_e.transpose().inv())
    center = gravity_integral_term(Jhat_e, g_e, K_I, gravity_scale)
    return [abs(center[i, 0]) + sum((abs(G[i, j]) * disturbance_bound[j] for j in range(n)),
                                    0 * center[i, 0]) for i in range(n)]


def integral_bound(m_I, eps_I):
    """m_I,i ε_I,i, the level (28)/(48) requires |s′_I,i| not to exceed."""
    return m_I * eps_I


def pi_54(rho_I, eps_I):
    """π_i = ρ_I,i ε_I,i of (54): the bound of |s_I,i| that (52)/(53) budget for."""
    return rho_I * eps_I


def torque_matrix_52(Jhat_e, K_I, worst_case: bool = True) -> list[list]:
    """A_ij with Σ_j A_ij π_j the integral torque on joint i in (52)/(53): |(Ĵᵀ(q_e)K_I)_ij|
    in the worst case over the signs of s_I (``worst_case``), the signed (Ĵᵀ(q_e)K_I)_ij as
    printed. Arguments are arb matrices; returns rows of arb balls."""
    JK = Jhat_e.transpose() * K_I
    n = JK.nrows()
    return [[abs(JK[i, j]) if worst_case else JK[i, j] for j in range(n)] for i in range(n)]


def integral_torque(A, pi) -> list:
    """Σ_j A_ij π_j per joint: the torque the bounded integral action can take."""
    return [sum((a * p for a, p in zip(row, pi)), 0 * row[0]) for row in A]


def torque_available(tau_max, delta, g_hat_sup=None):
    """τ̄_i − δ_i (− sup_Ω |ĝ_i| for (53)): what (52)/(53) leave for the integral action."""
    out = tau_max - delta
    return out if g_hat_sup is None else out - g_hat_sup


def actuator_margin(tau_max, used, delta, g_hat_sup=None):
    """τ̃_i − δ_i of (52), or of (53) with sup_Ω |ĝ_i|: τ̄_i − used_i (− |ĝ_i|_max) − δ_i."""
    return torque_available(tau_max, delta, g_hat_sup) - used


# --- (32) ----------------------------------------------------------------------------------------
def margin_32(p_given, sup_jacobian_error):
    """(32): the configured p minus sup over Ω of ‖J − Ĵ‖."""
    return p_given - sup_jacobian_error
