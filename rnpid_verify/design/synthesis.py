"""Gain synthesis by semidefinite programming: K_p and K_v for which (33) and (34) hold,
and the largest p for which any such gains exist (issue 5).

For fixed α and shaping functions s, s_I (so μ̄, η's parts and T_s = diag(ρ) are fixed
rigorous constants of the workspace), both conditions become linear matrix inequalities in
(K_p, K_v):

* (33) at a sample q_k of Ω: sym((K_p + Ĵ⁻ᵀ(q_k)K_vĴ⁻¹(q_k) − μ̄I)T) − α²TĴ⁻ᵀMĴ⁻¹(q_k)T ⪰
  m₃₃I, affine in (K_p, K_v). The samples are a grid of Ω, its vertices, points on its
  affine faces and the extreme points of the workspace bounds; the margin m₃₃ is meant to
  carry the condition between samples (this part is a *cover*, not a proof).
* (34) by Lemma A1 on R of (42): [[2(K_v − αηI), c̄I], [c̄I, 2α(K_p − μ̄I)]] ⪰ m₃₄I, with the
  epigraph variables t_p ≥ λ_M{K_p} (K_p ⪯ t_pI) and t_λ ≥ λ̄ = sup λ_M{Ĵ⁻ᵀK_vĴ⁻¹}, so
  c̄ = p(t_p + αt_λ + μ̄) ≥ p(λ_M{K_p} + αλ̄ + μ̄) is affine and R grows as c̄ shrinks. With
  ``lambda_bar = "norm"`` (default) t_λ = t_v·sup‖Ĵ⁻¹‖² with K_v ⪯ t_vI, a rigorous bound
  (exact for a scalar K_v); with ``"sampled"`` Ĵ⁻ᵀK_vĴ⁻¹ ⪯ t_λ/(1 + margin)·I at the
  samples. η = a + ρ̄‖Ĵ⁻ᵀM‖_M p uses the rigorous upper bounds, so for fixed p (34) is an
  LMI with rigorous data.

The cost is stated by ``cost``: ``"largest_gain"`` minimises max(λ_M{K_p}, λ_M{K_v});
``"sum"`` minimises λ_M{K_p} + λ_M{K_v}; ``"trace"`` tr K_p + tr K_v. Gains are capped by
``gain_cap`` (default: the upper ends of the K_p and K_v axes of the default maps); the
largest p needs such a cap, since Remark 5's limit is approached only as the gains grow
(for scalar gains p < 1/sup‖Ĵ⁻¹‖).

The SDP answer is a candidate only: :func:`synthesize_gains` re-verifies it with the
rigorous engine (:func:`~.certify.verify`) on the configuration with the new gains, and
reports both.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from .. import theorem1 as t1
from ..certificate import Status, Verdict
from ..config import Config
from ..errors import ConfigError
from ..verify.conditions import kv_factor_33
from .maps import map_ranges

__all__ = ["SynthesisStatus", "GainSynthesis", "LargestP", "synthesize_gains",
           "largest_feasible_p"]

# Relative margin of the LMIs: m₃₃ = margin·μ̄·max(ρ), m₃₄ = margin·α·μ̄ (the natural sizes
# of the terms the gains must beat in (33) and (34)).
DEFAULT_MARGIN = 0.05
# Grid points per dimension of the samples of Ω for (33).
DEFAULT_GRID = 12
# Points per affine face of Ω added to the samples (the minimum of λ_min in (33) often sits
# on a face, e.g. the singularity guard q1 − q2 ≥ c).
_FACE_POINTS = 41


class SynthesisStatus(StrEnum):
    FEASIBLE = "FEASIBLE"
    INFEASIBLE = "INFEASIBLE"
    SOLVER_FAILED = "SOLVER_FAILED"
    UNSUPPORTED = "UNSUPPORTED"


@dataclass(frozen=True, eq=False)
class GainSynthesis:
    """An SDP candidate and, when asked, its rigorous re-verification.

    ``status`` is the SDP's (FEASIBLE: gains found that satisfy the LMIs on the samples with
    the margins); ``verdict`` is the certificate's verdict for ``config`` (the
    configuration with the gains), or None when not re-verified.
    """

    status: SynthesisStatus
    message: str
    p: float
    alpha: float
    structure: str
    cost: str
    K_p: np.ndarray | None = None
    K_v: np.ndarray | None = None
    cost_value: float | None = None
    solver: str | None = None
    solver_status: str | None = None
    samples: np.ndarray | None = None
    lmi_margins: dict[str, float] = field(default_factory=dict)
    config: Config | None = None
    verification: object | None = None
    seconds: float = 0.0

    @property
    def verdict(self) -> Verdict | None:
        return None if self.verification is None else self.verification.verdict

    def summary(self) -> dict:
        """A JSON-ready summary (gains, statuses, the re-verification's conditions)."""
        from ..certificate import jsonable

        out = {"status": self.status.value, "message": self.message, "p": self.p,
               "alpha": self.alpha, "structure": self.structure, "cost": self.cost,
               "cost_value": self.cost_value, "solver": self.solver,
               "solver_status": self.solver_status,
               "K_p": None if self.K_p is None else self.K_p.tolist(),
               "K_v": None if self.K_v is None else self.K_v.tolist(),
               "lmi_margins": self.lmi_margins, "samples": 0 if self.samples is None
               else int(len(self.samples)), "seconds": self.seconds,
               "verdict": None if self.verdict is None else self.verdict.value}
        if self.verification is not None:
            out["conditions"] = [{"equation": c.equation, "status": c.status.value,
                                  "margin": c.margin} for c in self.verification.conditions]
        return jsonable(out)


@dataclass(frozen=True, eq=False)
class LargestP:
    """The largest p for which the SDP finds gains (bisection over its feasibility).

    ``p_max`` is the largest p found feasible, ``p_infeasible`` the smallest p found
    infeasible (the answer lies between them); ``candidate`` the gains at ``p_max``.
    """

    status: SynthesisStatus
    message: str
    p_max: float | None
    p_infeasible: float | None
    iterations: int
    history: tuple[tuple[float, str], ...]
    candidate: GainSynthesis | None
    seconds: float = 0.0


# --- the data of the LMIs ---------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Data:
    n: int
    alpha: float
    T: np.ndarray                 # diag(ρ)
    mu: float                     # μ̄ (upper)
    eta0: float                   # η at p = 0 (upper)
    eta_slope: float              # ρ̄‖Ĵ⁻ᵀM‖_M (upper)
    s_inv2: float                 # sup‖Ĵ⁻¹‖² (upper)
    kv_factor: float              # κ of the K_v term of (33)
    Z: np.ndarray                 # samples of Ω
    Jinv: np.ndarray              # Ĵ⁻¹(q_k), (N, n, n)
    B: np.ndarray                 # Ĵ⁻ᵀMĴ⁻¹(q_k), symmetrised, (N, n, n)


def _samples(context, grid: int) -> np.ndarray:
    region = context.region
    lo, hi = region.box.lower, region.box.upper
    axes = [np.linspace(a, b, int(grid)) for a, b in zip(lo, hi)]
    parts = [np.stack(np.meshgrid(*axes, indexing="ij")).reshape(region.dim, -1).T,
             region.box.vertices()]
    if region.has_linear_constraints:
        piece = region.linear_piece(region.box)
        if piece is not None:
            V = piece.vertex_points()
            parts.append(V)
            # points along the edges between polytope vertices (the faces of Ω in 2-D)
            for i in range(len(V)):
                for j in range(i + 1, len(V)):
                    s = np.linspace(0, 1, _FACE_POINTS)[:, None]
                    parts.append(V[i] + s * (V[j] - V[i]))
    for name in ("sup_norm_Jhat_inv", "sup_norm_Jhat_invT_M", "lambda_max_M",
                 "sup_lambda_max_Jhat_invT_Kv_Jhat_inv", "mu_bar"):
        w = context.constants.get(name)
        if w is not None and w.witness_q is not None:
            parts.append(np.asarray(w.witness_q, float)[None, :])
    Z = np.unique(np.round(np.vstack(parts), 12), axis=0)
    return Z[region.feasible_mask(Z)]


def _data(context, grid: int) -> _Data:
    key = ("synthesis-data", int(grid))
    if key in context.cache:
        return context.cache[key]
    from ..derivations.codegen import to_numpy

    cfg, c = context.config, context.constants
    for name in ("mu_bar", "k_c", "sup_norm_Jhat_inv", "sup_norm_Jhat_T",
                 "sup_norm_Jhat_invT_M"):
        if c[name].upper is None:
            raise ValueError(f"synthesis: the constant {name} has no rigorous bound")
    s = cfg.shaping("s")
    rho_bar, eps_bar, n = float(max(s["rho"])), float(max(s["eps"])), cfg.n
    eta0, eta1 = t1.eta_affine_in_p(c["k_c"].upper, c["sup_norm_Jhat_inv"].upper,
                                    c["sup_norm_Jhat_T"].upper, c["sup_norm_Jhat_invT_M"].upper,
                                    rho_bar, eps_bar, math.sqrt(n))
    Z = _samples(context, grid)
    q = context.model.q
    fJ = to_numpy(q, context.quantities.Jhat_inv)
    fB = to_numpy(q, context.quantities.Jhat_invT_M_Jhat_inv)
    Jinv = np.moveaxis(np.broadcast_to(fJ(*Z.T), (n, n, len(Z))), -1, 0)
    B = np.moveaxis(np.broadcast_to(fB(*Z.T), (n, n, len(Z))), -1, 0)
    B = (B + np.swapaxes(B, 1, 2)) / 2
    ok = np.all(np.isfinite(Jinv), axis=(1, 2)) & np.all(np.isfinite(B), axis=(1, 2))
    d = _Data(n=n, alpha=float(cfg.controller.alpha), T=np.diag(s["rho"]),
              mu=float(c["mu_bar"].upper), eta0=float(eta0) * (1 + 1e-12),
              eta_slope=float(eta1) * (1 + 1e-12), kv_factor=float(kv_factor_33(cfg)),
              s_inv2=float(c["sup_norm_Jhat_inv"].upper) ** 2 * (1 + 1e-12),
              Z=Z[ok], Jinv=np.array(Jinv[ok]), B=np.array(B[ok]))
    context.cache[key] = d
    return d


class _Problem:
    """The SDP with p as a cvxpy Parameter (DPP: re-solved cheaply during the bisection)."""

    def __init__(self, d: _Data, structure: str, cost: str, caps: tuple[float, float],
                 margin: float, lambda_bar: str):
        import cvxpy as cp

        n, al, T, mu = d.n, d.alpha, d.T, d.mu
        I = np.eye(n)  # noqa: E741 - the identity, as in the paper
        if structure == "scalar":
            kp, kv = cp.Variable(nonneg=True), cp.Variable(nonneg=True)
            Kp, Kv = kp * I, kv * I
            vars_ = (kp, kv)
        elif structure == "diagonal":
            kp, kv = cp.Variable(n, nonneg=True), cp.Variable(n, nonneg=True)
            Kp, Kv = cp.diag(kp), cp.diag(kv)
            vars_ = (kp, kv)
        elif structure == "full":
            Kp = cp.Variable((n, n), symmetric=True)
            Kv = cp.Variable((n, n), symmetric=True)
            vars_ = (Kp, Kv)
        else:
            raise ConfigError(f"structure must be 'scalar', 'diagonal' or 'full', got "
                              f"{structure!r}", "synthesis")
        self.p = cp.Parameter(nonneg=True, value=0.0)
        t_p, t_v, t_l = cp.Variable(), cp.Variable(), cp.Variable()
        m33 = margin * mu * float(np.max(np.diag(T)))
        m34 = margin * al * mu
        cons = [t_p * I - Kp >> 0, t_v * I - Kv >> 0, t_p <= caps[0], t_v <= caps[1]]
        if structure == "full":
            cons += [Kp >> 0, Kv >> 0]
        x, gains = _coordinates(structure, vars_, n)
        JiT = np.swapaxes(d.Jinv, 1, 2)
        if lambda_bar == "norm":
            cons.append(t_l == d.s_inv2 * t_v)
        elif lambda_bar == "sampled":
            # t_λ/(1 + margin)·I ⪰ Ĵ⁻ᵀK_vĴ⁻¹ at every sample
            F0, F = _affine_samples(lambda Kp_, Kv_: -(JiT @ Kv_ @ d.Jinv), gains, x.size)
            cons += _lmis_at_samples(F0, F, x, 0.0, t_l / (1 + margin))
        else:
            raise ConfigError(f"lambda_bar must be 'norm' or 'sampled', got {lambda_bar!r}",
                              "synthesis")
        # (33) at every sample
        F0, F = _affine_samples(lambda Kp_, Kv_: t1.q33(Kp_, JiT @ Kv_ @ d.Jinv, T, d.B, mu,
                                                        al, d.kv_factor), gains, x.size)
        cons += _lmis_at_samples(F0, F, x, m33)
        # (34): R of (42) with c̄ = p(t_p + α t_λ + μ̄), η = η0 + slope·p
        c_bar = t1.coupling_42(self.p, t_p, al, t_l, mu)
        eta = d.eta0 + d.eta_slope * self.p
        R = cp.Variable((2 * n, 2 * n), symmetric=True)
        Rexpr = cp.bmat([list(row) for row in t1.r42_blocks(Kv, Kp, al, eta, mu, c_bar, I)])
        cons += [R == Rexpr, R >> m34 * np.eye(2 * n)]
        if cost == "largest_gain":
            t = cp.Variable()
            objective = t
            cons += [t >= t_p, t >= t_v]
        elif cost == "sum":
            objective = t_p + t_v
        elif cost == "trace":
            objective = cp.trace(Kp) + cp.trace(Kv)
        else:
            raise ConfigError(f"cost must be 'largest_gain', 'sum' or 'trace', got {cost!r}",
                              "synthesis")
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        self.vars, self.structure, self.n = vars_, structure, n
        self.Kp_expr, self.Kv_expr = Kp, Kv
        self.m33, self.m34 = m33, m34

    def solve(self, p: float, solver: str | None):
        """Solve at p: (status, solver name, solver status string, K_p, K_v, cost)."""
        import cvxpy as cp

        self.p.value = float(p)
        tried = [solver] if solver else ["CLARABEL", "SCS"]
        last_status, last_solver = "not solved", None
        for name in tried:
            try:
                self.problem.solve(solver=name, warm_start=True)
            except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
                last_status, last_solver = f"solver error: {exc}", name
                continue
            st = self.problem.status
            last_status, last_solver = st, name
            if st in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
                Kp = np.atleast_2d(np.asarray(self.Kp_expr.value, dtype=float))
                Kv = np.atleast_2d(np.asarray(self.Kv_expr.value, dtype=float))
                return (SynthesisStatus.FEASIBLE, name, st, (Kp + Kp.T) / 2, (Kv + Kv.T) / 2,
                        float(self.problem.value))
            if st in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
                return SynthesisStatus.INFEASIBLE, name, st, None, None, None
        return SynthesisStatus.SOLVER_FAILED, last_solver, str(last_status), None, None, None


def _coordinates(structure: str, variables, n: int):
    """The gains' free coordinates x as one cvxpy vector (the entries of ``variables``: k_p
    and k_v, or the upper triangles of K_p and K_v), and ``gains(x)`` (NumPy) giving
    (K_p, K_v) at a coordinate vector, as the problem builds them from the variables."""
    import cvxpy as cp

    a, b = variables
    if structure in ("scalar", "diagonal"):
        k = 1 if structure == "scalar" else n
        x = cp.hstack([cp.reshape(a, (k,), order="C"), cp.reshape(b, (k,), order="C")])

        def gains(v):
            v = np.asarray(v, float)
            return np.eye(n) * v[:k], np.eye(n) * v[k:]   # (n,) or (1,) broadcasts
        return x, gains
    upper = [(i, j) for i in range(n) for j in range(i, n)]
    x = cp.hstack([K[i, j] for K in (a, b) for i, j in upper])

    def gains(v):
        v = np.asarray(v, float)
        out = []
        for part in (v[:len(upper)], v[len(upper):]):
            K = np.zeros((n, n))
            for (i, j), value in zip(upper, part):
                K[i, j] = K[j, i] = value
            out.append(K)
        return tuple(out)
    return x, gains


def _affine_samples(matrices, gains, m: int) -> tuple[np.ndarray, np.ndarray]:
    """``matrices(K_p, K_v)`` (a batch (N, n, n), affine in the gains) as F₀ + Σ_k x_k F_k:
    F₀ (N, n, n) at x = 0 and F (N, n, n, m), read off at the unit coordinate vectors."""
    F0 = np.asarray(matrices(*gains(np.zeros(m))), float)
    F = np.stack([np.asarray(matrices(*gains(np.eye(m)[k])), float) - F0 for k in range(m)],
                 axis=-1)
    return (F0 + np.swapaxes(F0, 1, 2)) / 2, (F + np.swapaxes(F, 1, 2)) / 2


def _lmis_at_samples(F0: np.ndarray, F: np.ndarray, x, level, t=None) -> list:
    """F₀ᵢ + Fᵢx + t·I ⪰ level·I at every sample i (t a scalar expression or None). For
    2 × 2 matrices the cone is one vectorised second-order cone, [[a, b], [b, c]] ⪰ 0 ⇔
    a + c ≥ ‖(a − c, 2b)‖ (one constraint for all samples instead of one LMI each, which
    cvxpy compiles far faster); larger ones are an LMI per sample."""
    import cvxpy as cp

    N, n = F0.shape[0], F0.shape[1]
    shift = -level if t is None else t - level

    def entry(i, j):
        return F[:, i, j, :] @ x + F0[:, i, j]
    if n == 1:
        return [entry(0, 0) + shift >= 0]
    if n == 2:
        a, b, c = entry(0, 0) + shift, entry(0, 1), entry(1, 1) + shift
        return [cp.SOC(a + c, cp.vstack([a - c, 2 * b]), axis=0)]
    cons = []
    for k in range(N):
        Q = cp.Variable((n, n), symmetric=True)
        flat = F[k].reshape(n * n, -1) @ x + F0[k].reshape(-1)
        cons += [cp.reshape(Q, (n * n,), order="C") == flat, Q + shift * np.eye(n) >> 0]
    return cons


def _supported(context) -> str | None:
    cfg = context.config
    if not context.ready:
        return "the workspace constants are missing (Assumption 1 not established)"
    if cfg.controller.s.shape != "saturation" or cfg.verify.T_s_set != "decoupled":
        return ("the LMI form of (33) is implemented for saturation shaping with "
                "verify.T_s_set = 'decoupled' (T_s = diag(ρ))")
    return None


def _gain_spec(K: np.ndarray, structure: str):
    if structure == "scalar":
        return float(K[0, 0])
    if structure == "diagonal":
        return tuple(float(x) for x in np.diag(K))
    K = (K + K.T) / 2
    return tuple(tuple(float(x) for x in row) for row in K)


def _caps(context, gain_cap) -> tuple[float, float]:
    if gain_cap is None:
        r = map_ranges(context)
        return float(r["K_p"][1]), float(r["K_v"][1])
    if isinstance(gain_cap, (int, float)):
        return float(gain_cap), float(gain_cap)
    a, b = gain_cap
    return float(a), float(b)


def _problem(context, structure, cost, caps, margin, lambda_bar, grid) -> _Problem:
    key = ("synthesis-problem", structure, cost, caps, float(margin), lambda_bar, int(grid))
    if key not in context.cache:
        context.cache[key] = _Problem(_data(context, grid), structure, cost, caps, margin,
                                      lambda_bar)
    return context.cache[key]


def synthesize_gains(context, *, p: float | None = None, structure: str = "diagonal",
                     cost: str = "largest_gain", gain_cap=None, grid: int = DEFAULT_GRID,
                     margin: float = DEFAULT_MARGIN, lambda_bar: str = "norm",
                     solver: str | None = None, reverify: bool = True) -> GainSynthesis:
    """K_p and K_v (``structure``: "scalar", "diagonal" or "full") that satisfy (33) and
    (34) as LMIs on the samples of Ω, minimising ``cost``; re-verified rigorously.

    Parameters
    ----------
    context : ~rnpid_verify.design.maps.MapContext
        The configuration and its workspace constants (α, s and s_I are the config's).
    p : float, optional
        The Jacobian error bound; default the certificate's p (given, or the derived
        rigorous bound). A p other than the derived one is written into ``estimate.p`` of
        the re-verified configuration.
    gain_cap : float or (float, float), optional
        Upper limits of λ_M{K_p} and λ_M{K_v}.
    grid, margin, lambda_bar, solver
        Samples per dimension, relative LMI margin, the bound of λ̄ ("norm" or "sampled"),
        and the cvxpy solver (default Clarabel, then SCS).
    reverify : bool
        Run the certificate (:func:`~.certify.verify`) on the synthesised configuration.
    """
    t0 = time.perf_counter()
    cfg = context.config
    derived = context.p_derived() if context.ready else None
    p_val = float(context.p_config.upper) if p is None and context.ready else \
        float(p) if p is not None else math.nan
    common = dict(p=p_val, alpha=float(cfg.controller.alpha), structure=structure, cost=cost)
    why = _supported(context)
    if why is not None:
        return GainSynthesis(SynthesisStatus.UNSUPPORTED, why, **common)
    if not (p_val >= 0 and math.isfinite(p_val)):
        raise ValueError(f"synthesize_gains: p must be a finite number >= 0, got {p_val}")
    caps = _caps(context, gain_cap)
    prob = _problem(context, structure, cost, caps, margin, lambda_bar, grid)
    status, solver_name, solver_status, Kp, Kv, value = prob.solve(p_val, solver)
    d = _data(context, grid)
    if status is not SynthesisStatus.FEASIBLE:
        return GainSynthesis(status, f"the SDP at p = {p_val:.6g} is {solver_status} "
                             f"({solver_name})", **common, solver=solver_name,
                             solver_status=str(solver_status), samples=d.Z,
                             seconds=time.perf_counter() - t0)
    margins = _lmi_margins(d, Kp, Kv, p_val, lambda_bar)
    update = {"controller": cfg.controller.model_copy(update={
        "K_p": _gain_spec(Kp, structure), "K_v": _gain_spec(Kv, structure)})}
    if p is not None and (derived is None or cfg.estimate.p != "derive"
                          or float(p) != derived.upper):
        update["estimate"] = cfg.estimate.model_copy(update={"p": float(p)})
    from ..config import parse_config

    new_cfg = parse_config(cfg.model_copy(update=update).model_dump(mode="python"))
    verification = None
    msg = (f"SDP ({solver_name}, {solver_status}): {cost} = {value:.6g} with {len(d.Z)} "
           f"samples of Ω, margins m33 = {prob.m33:.4g}, m34 = {prob.m34:.4g}")
    if reverify:
        from ..verify.certify import verify
        from ..verify.constants import reusable_constants

        # K_p and K_v changed: only the supremum that reads K_v is computed again
        verification = verify(new_cfg, context.model, list(context.checks),
                              known=reusable_constants(context.config, new_cfg,
                                                       context.constants))
        bad = [f"{c.equation} {c.status.value}" for c in verification.conditions
               if c.status is not Status.HOLDS]
        msg += (f"; rigorous re-verification: {verification.verdict.value}"
                + (f" ({', '.join(bad)})" if bad else ""))
    return GainSynthesis(status, msg, **common, K_p=Kp, K_v=Kv, cost_value=value,
                         solver=solver_name, solver_status=str(solver_status), samples=d.Z,
                         lmi_margins=margins, config=new_cfg, verification=verification,
                         seconds=time.perf_counter() - t0)


def _lmi_margins(d: _Data, Kp, Kv, p, lambda_bar) -> dict[str, float]:
    """The smallest eigenvalues, in floats, of the (33) matrices at the samples and of R,
    at the solution (a check of the solver, not a proof)."""
    n, al, T, mu = d.n, d.alpha, d.T, d.mu
    I = np.eye(n)  # noqa: E741
    A = np.einsum("kji,jl,klm->kim", d.Jinv, Kv, d.Jinv)
    Q = t1.q33(Kp, A, T, d.B, mu, al, d.kv_factor)
    m33 = float(np.linalg.eigvalsh(Q)[:, 0].min())
    lam_kp = float(np.linalg.eigvalsh(Kp).max())
    lam = float(np.linalg.eigvalsh(Kv).max()) * d.s_inv2 if lambda_bar == "norm" else \
        float(np.linalg.eigvalsh(A).max())
    c = t1.coupling_42(p, lam_kp, al, lam, mu)
    eta = d.eta0 + d.eta_slope * p
    R = np.block([list(row) for row in t1.r42_blocks(Kv, Kp, al, eta, mu, c, I)])
    return {"(33) at samples, λ_min": m33, "(34) λ_min(R)/2": float(
        np.linalg.eigvalsh(R)[0] / 2)}


def largest_feasible_p(context, *, structure: str = "diagonal", gain_cap=None,
                       grid: int = DEFAULT_GRID, margin: float = DEFAULT_MARGIN,
                       lambda_bar: str = "norm", rel_tol: float = 1e-3, max_iter: int = 60,
                       solver: str | None = None, reverify: bool = False) -> LargestP:
    """The largest p for which the SDP of :func:`synthesize_gains` is feasible within the
    gain caps, by bisection over its feasibility (feasibility is monotone in p: a smaller p
    shrinks η and c̄). ``candidate`` holds the gains at the largest feasible p found
    (re-verified when ``reverify``, with ``estimate.p`` set to that p)."""
    t0 = time.perf_counter()
    why = _supported(context)
    if why is not None:
        return LargestP(SynthesisStatus.UNSUPPORTED, why, None, None, 0, (), None)
    caps = _caps(context, gain_cap)
    prob = _problem(context, structure, "sum", caps, margin, lambda_bar, grid)
    history: list[tuple[float, str]] = []

    def feasible(p: float) -> bool | None:
        st = prob.solve(p, solver)[0]
        history.append((float(p), st.value))
        if st is SynthesisStatus.SOLVER_FAILED:
            return None
        return st is SynthesisStatus.FEASIBLE

    ok0 = feasible(0.0)
    if not ok0:
        msg = ("no gains within the caps satisfy (33) and (34) even at p = 0" if ok0 is False
               else "the solver failed at p = 0")
        return LargestP(SynthesisStatus.INFEASIBLE if ok0 is False else
                        SynthesisStatus.SOLVER_FAILED, msg, None, 0.0 if ok0 is False else None,
                        1, tuple(history), None, time.perf_counter() - t0)
    d = _data(context, grid)
    lo, hi = 0.0, 2.0 / math.sqrt(d.s_inv2)   # for scalar gains p < 1/sup‖Ĵ⁻¹‖ (Remark 5)
    it = 1
    while it < max_iter:
        it += 1
        r = feasible(hi)
        if r is False:
            break
        if r is None:
            return LargestP(SynthesisStatus.SOLVER_FAILED, f"the solver failed at p = {hi}",
                            lo, None, it, tuple(history), None, time.perf_counter() - t0)
        lo, hi = hi, 2 * hi
    while it < max_iter and hi - lo > rel_tol * hi:
        it += 1
        mid = 0.5 * (lo + hi)
        r = feasible(mid)
        if r is None:
            break
        lo, hi = (mid, hi) if r else (lo, mid)
    cand = synthesize_gains(context, p=lo, structure=structure, gain_cap=gain_cap, grid=grid,
                            margin=margin, lambda_bar=lambda_bar, solver=solver,
                            reverify=reverify)
    msg = (f"largest p with gains within caps {caps}: between {lo:.6g} (feasible) and "
           f"{hi:.6g} (infeasible) after {it} SDP solves")
    if reverify and cand.verification is not None:
        msg += f"; the gains at p = {lo:.6g} re-verified: {cand.verdict.value}"
    return LargestP(SynthesisStatus.FEASIBLE, msg, lo, hi, it, tuple(history), cand,
                    time.perf_counter() - t0)
