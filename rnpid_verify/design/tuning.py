"""Section 2.3's tuning assistant: the integral bound ε_I of s_I that both removes the
steady-state error, (28) (or (48) with a constant disturbance, (49)/(50)), and keeps the
actuator margin (52) (or (53) with gravity compensation (51)).

With K_I and the disturbance bound fixed, both conditions are linear in ε_I:

* (28)/(48): |s′_I,i| ≤ m_I,i ε_I,i, i.e. ε_I,i ≥ L_i = |s′_I,i| / m_I,i per axis;
* (52)/(53), worst-case form: Σ_j A_ij ε_I,j ≤ b_i per joint, with A_ij = |(Ĵᵀ(q_e)K_I)_ij| ρ_I,j
  ≥ 0 and b_i = τ̄_i − δ_i (− sup_Ω |ĝ_i| for (53)).

The feasible set is the polytope {ε ≥ L, Aε ≤ b}. It is non-empty iff its corner ε = L
satisfies (52)/(53); otherwise no ε_I exists for this K_I, and the margin side fails (the
integral side can always be met by a larger ε_I). For a scalar K_I = kI the torque AL that
the integral needs at the corner does not depend on k (A ∝ k, L ∝ 1/k). Every number is
computed in ball arithmetic at the enclosure of q_e; lower limits are rounded up and upper
limits down, so any ε_I strictly inside the reported limits satisfies both conditions (the
certificate proves them with a relative floor of 1e-9).

With ``verify.actuator_margin_form = "printed"`` the signed Ĵᵀ(q_e)K_Iπ is used; its
positive part gives A, which makes the limits sufficient (not necessary) for that form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from flint import arb

from .. import theorem1 as t1
from ..config import Config, gain_matrix
from ..derivations.model import ArmModel
from ..verify.conditions import at_equilibrium, ball_matrix, integral_levels
from ..verify.rigorous_linalg import float_lower, float_upper

__all__ = ["TuningStatus", "EpsIInterval", "eps_I_interval", "tune_eps_I"]


class TuningStatus(StrEnum):
    FEASIBLE = "FEASIBLE"
    INFEASIBLE = "INFEASIBLE"


@dataclass(frozen=True)
class EpsIInterval:
    """Where ε_I may lie for a given K_I and disturbance bound.

    Attributes
    ----------
    status : TuningStatus
    integral_condition, margin_condition : str
        The labels of the two conditions ("(28)" or "(48)/(49)"/"(48)/(50)"; "(52)" or
        "(53)").
    lower : tuple of float
        Per axis: (28)/(48) holds iff ε_I,i ≥ lower_i (rounded up).
    upper : tuple of float
        Per axis: the largest ε_I,i for which (52)/(53) still holds when every other axis
        sits at its lower limit (rounded down; ``inf`` if axis i uses no torque).
    box : (tuple, tuple) or None
        A box [lo, hi] of ε_I in which both conditions hold at every point (lo = lower, hi
        on the segment from lower towards upper); ``None`` when infeasible.
    common : (float, float) or None
        The interval of one ε_I shared by every axis (as in the paper's ε_I = [5 5]);
        ``None`` when there is none.
    failing : str or None
        When infeasible: the condition that fails (the margin condition, with the joints
        in ``message``).
    message : str
    K_I : ndarray
    disturbance_bound : tuple of float
    torque_at_lower : tuple of float
        Per joint, Σ_j A_ij lower_j: the integral torque (N·m) that (28)/(48) needs at least.
    torque_available : tuple of float
        Per joint, b_i = τ̄_i − δ_i (− sup|ĝ_i|).
    """

    status: TuningStatus
    integral_condition: str
    margin_condition: str
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    box: tuple[tuple[float, ...], tuple[float, ...]] | None
    common: tuple[float, float] | None
    failing: str | None
    message: str
    K_I: np.ndarray
    disturbance_bound: tuple[float, ...]
    torque_at_lower: tuple[float, ...]
    torque_available: tuple[float, ...]

    @property
    def feasible(self) -> bool:
        return self.status is TuningStatus.FEASIBLE


def _b(x: float) -> arb:
    return arb(repr(float(x)))


def eps_I_interval(config: Config, model: ArmModel, q_e_balls, *, K_I=None,
                   disturbance_bound=None, g_hat_sup=None) -> EpsIInterval:
    """The ε_I limits of (28)/(48) and (52)/(53) at the equilibrium enclosure ``q_e_balls``.

    Parameters
    ----------
    config : Config
        Supplies s_I (ρ_I, m_I), τ̄, δ, the control law and the margin form.
    model : ArmModel
    q_e_balls : sequence of arb
        Enclosure of q_e (``Equilibrium.balls``).
    K_I : gain spec, optional
        A number, a diagonal or a symmetric positive definite matrix (default: the
        config's).
    disturbance_bound : number or sequence, optional
        |τ_d,i| ≤ d_i of (47)-(49) (default: ``verify.disturbance_bound``).
    g_hat_sup : sequence of float, optional
        sup_Ω |ĝ_i| for (53) (required with ``controller.law = "rnpid_gravity"``).
    """
    n = config.n
    KI = gain_matrix(config.controller.K_I if K_I is None else _spec(K_I), n, "K_I")
    d = config.vector(config.verify.disturbance_bound if disturbance_bound is None
                      else disturbance_bound)
    if np.any(d < 0) or not np.all(np.isfinite(d)):
        raise ValueError("disturbance_bound must be finite and >= 0")
    law = config.controller.law
    gravity = law == "rnpid_gravity"
    if gravity and g_hat_sup is None:
        raise ValueError("eps_I_interval: g_hat_sup (sup over Ω of |ĝ_i|) is required with "
                         "controller.law = 'rnpid_gravity'")
    integral = "(28)"
    sid = "28"
    if gravity or float(np.max(d)) > 0:
        sid = "48_50" if gravity else "48_49"
        integral = t1.spec(sid).equation
    margin_label = "(53)" if gravity else "(52)"
    cfg_d = config.model_copy(update={"verify": config.verify.model_copy(
        update={"disturbance_bound": tuple(float(x) for x in d)})})
    need = integral_levels(cfg_d, model, q_e_balls, sid, K_I=KI)
    s_I = config.shaping("s_I")
    m_I, rho_I = s_I["m"], s_I["rho"]
    L = [need[i] / _b(m_I[i]) for i in range(n)]          # (28)/(48): ε_I,i ≥ L_i
    J, _ = at_equilibrium(model, q_e_balls)
    worst = config.verify.actuator_margin_form == "worst_case"
    T = t1.torque_matrix_52(J, ball_matrix(KI), worst)
    A = [[(T[i][j] if worst else _positive_part(T[i][j])) * _b(rho_I[j]) for j in range(n)]
         for i in range(n)]                                # (52)/(53): Σ_j A_ij ε_I,j ≤ b_i
    tau, delta = config.vector(config.controller.tau_max), config.vector(config.verify.delta)
    ghat = [None] * n if not gravity else [
        _b(u) if u is not None and math.isfinite(u) else arb("inf") for u in g_hat_sup]
    bvec = [t1.torque_available(_b(tau[i]), _b(delta[i]), ghat[i]) for i in range(n)]
    AL = t1.integral_torque(A, L)
    slack = [bvec[i] - AL[i] for i in range(n)]
    lower = tuple(float_upper(x) for x in L)
    # per-axis extents with the other axes at their lower limits
    upper = []
    for j in range(n):
        best = math.inf
        for i in range(n):
            top = arb(A[i][j].upper())   # A_ij ≥ 0 may be as large as this
            if top > 0:
                rest = bvec[i] - sum((A[i][k] * L[k] for k in range(n) if k != j), arb(0))
                best = min(best, float_lower(rest / top))
        upper.append(best)
    upper = tuple(upper)
    feasible = all(x >= 0 for x in slack) and all(u >= lo for u, lo in zip(upper, lower))
    tol = tuple(float_lower(x) for x in AL)
    avail = tuple(float_lower(x) if x.is_finite() else -math.inf for x in bvec)
    box = common = None
    failing = None
    K_txt = _gain_text(KI)
    if feasible:
        # the box [L, L + t(U − L)] with the largest t in [0, 1] that keeps Aε ≤ b
        t = arb(1)
        for i in range(n):
            grow = sum((A[i][j] * (_b(upper[j]) - L[j]) for j in range(n)
                        if math.isfinite(upper[j])), arb(0))
            top = arb(grow.upper())
            if top > 0:
                t = t.min(slack[i] / top)
        t_lo = max(0.0, min(1.0, float_lower(t)))
        hi = tuple(math.inf if not math.isfinite(upper[j]) else
                   max(lower[j], float_lower(L[j] + arb(t_lo) * (_b(upper[j]) - L[j])))
                   for j in range(n))
        box = (lower, hi)
        lc = max(lower)
        rows = [sum((A[i][j] for j in range(n)), arb(0)) for i in range(n)]
        uc = min((float_lower(bvec[i] / arb(rows[i].upper())) for i in range(n)
                  if arb(rows[i].upper()) > 0), default=math.inf)
        common = (lc, uc) if lc <= uc else None
        msg = (f"K_I = {K_txt}: {integral} needs ε_I,i ≥ {_fmt(lower)}; {margin_label} allows "
               f"ε_I,i ≤ {_fmt(upper)} (each with the other axes at their lower limits); "
               f"every ε_I in the box [{_fmt(box[0])}, {_fmt(box[1])}] satisfies both"
               + (f"; a common ε_I on every axis: [{lc:.6g}, {uc:.6g}]" if common else
                  "; no common ε_I on every axis works: choose ε_I per axis"))
    else:
        failing = margin_label
        bad = [i for i in range(n) if not slack[i] >= 0]
        parts = []
        for i in bad:
            if not bvec[i] > 0:
                parts.append(f"joint {i + 1}: τ̄ − δ{' − sup|ĝ|' if gravity else ''} = "
                             f"{avail[i]:.6g} N·m leaves nothing for the integral action")
            else:
                parts.append(f"joint {i + 1}: the integral torque at the {integral} limit is "
                             f"≥ {tol[i]:.6g} N·m but {margin_label} allows {avail[i]:.6g} N·m")
        msg = (f"no ε_I satisfies both {integral} and {margin_label} with K_I = {K_txt}: "
               f"{integral} needs ε_I,i ≥ {_fmt(lower)}, and then " + "; ".join(parts)
               + ". Scaling a scalar K_I does not help (the torque at the limit does not "
                 "depend on it); change ρ_I/m_I, τ̄, δ or the gravity compensation.")
    return EpsIInterval(
        status=TuningStatus.FEASIBLE if feasible else TuningStatus.INFEASIBLE,
        integral_condition=integral, margin_condition=margin_label, lower=lower,
        upper=upper, box=box, common=common, failing=failing, message=msg, K_I=KI,
        disturbance_bound=tuple(float(x) for x in d), torque_at_lower=tol,
        torque_available=avail)


def tune_eps_I(context, *, K_I=None, disturbance_bound=None) -> EpsIInterval:
    """:func:`eps_I_interval` for a :class:`~.maps.MapContext` (its q_e enclosure and, for
    (53), its bound of sup|ĝ_i|)."""
    if not context.ready:
        raise ValueError("tune_eps_I: the context has no isolated q_e (Assumption 1): "
                         "the integral conditions are not defined")
    sup = context.g_hat_sup()
    g_hat = None if sup is None else [math.inf if u is None else float(u) for u in sup]
    return eps_I_interval(context.config, context.model, context.equilibrium.balls, K_I=K_I,
                          disturbance_bound=disturbance_bound, g_hat_sup=g_hat)


def _positive_part(x: arb) -> arb:
    if x >= 0:
        return x
    if x <= 0:
        return arb(0)
    return arb(0).union(x.upper())


def _spec(K):
    if isinstance(K, np.ndarray):
        K = K.tolist()
    if isinstance(K, (list, tuple)):
        return tuple(tuple(float(v) for v in r) if isinstance(r, (list, tuple, np.ndarray))
                     else float(r) for r in K)
    return float(K)


def _gain_text(K: np.ndarray) -> str:
    if np.count_nonzero(K - np.diag(np.diag(K))) == 0:
        d = np.diag(K)
        return f"{d[0]:g}·I" if np.all(d == d[0]) else f"diag({', '.join(f'{x:g}' for x in d)})"
    return np.array2string(K, precision=4)


def _fmt(v) -> str:
    return "[" + ", ".join("∞" if not math.isfinite(x) else f"{x:.6g}" for x in v) + "]"
