"""Performance indices of a run; the definitions are in :class:`~.result.Metrics`."""

from __future__ import annotations

import numpy as np

from ..derivations.model import ArmModel
from .result import Metrics, RunFacts, SimResult
from .tolerances import RISE_HIGH, RISE_LOW, SATURATION_REL_TOL, SETTLING_BAND, STEADY_STATE_WINDOW

__all__ = ["compute_metrics", "saturated_mask", "windup_time", "min_abs_det_Jhat",
           "run_facts", "decay_time_constant"]


def saturated_mask(tau_cmd: np.ndarray, tau_max: np.ndarray) -> np.ndarray:
    """(k, n) booleans: |τ_cmd,i| > τ̄_i at each output time (17)."""
    return np.abs(tau_cmd) > np.asarray(tau_max) * (1 + SATURATION_REL_TOL)


def _first_time(t: np.ndarray, mask: np.ndarray) -> float | None:
    return float(t[int(np.argmax(mask))]) if mask.any() else None


def _durations(t: np.ndarray) -> np.ndarray:
    """Left-rectangle weights: the interval each output point stands for (last: 0)."""
    return np.append(np.diff(t), 0.0)


def windup_time(t: np.ndarray, x_err: np.ndarray, saturated_any: np.ndarray) -> float:
    """Largest time an actuator stays saturated after an axis of x̃ first changes sign."""
    best = 0.0
    for j in range(x_err.shape[1]):
        e0 = x_err[0, j]
        if e0 == 0:
            continue
        crossed = np.sign(x_err[:, j]) == -np.sign(e0)
        if not crossed.any():
            continue
        kc = int(np.argmax(crossed))
        if not saturated_any[kc]:
            continue
        after = saturated_any[kc:]
        ke = kc + (int(np.argmin(after)) if not after.all() else after.size - 1)
        best = max(best, float(t[ke] - t[kc]))
    return best


def min_abs_det_Jhat(model: ArmModel, q: np.ndarray) -> float:
    """min over the path of |det Ĵ(q)| (q of shape (k, n))."""
    if q.shape[0] == 0:
        return float("nan")
    Jh = model.numpy("Jhat")(*q.T)                                    # (n, n, k)
    return float(np.min(np.abs(np.linalg.det(np.moveaxis(Jh, -1, 0)))))


def _envelope_ratio(t: np.ndarray, err: np.ndarray) -> float:
    if t.size < 8:
        return float("nan")
    t0, t1 = t[0], t[-1]
    last = t >= t0 + 0.75 * (t1 - t0)
    prev = (t >= t0 + 0.5 * (t1 - t0)) & ~last
    den = err[prev].max() if prev.any() else 0.0
    return float(err[last].max() / den) if den > 0 else float("inf")


def compute_metrics(model: ArmModel, t: np.ndarray, q: np.ndarray, x: np.ndarray,
                    x_d: np.ndarray, tau_cmd: np.ndarray, tau_max: np.ndarray,
                    w: np.ndarray) -> Metrics | None:
    """The :class:`Metrics` of one trajectory (None when it has no point)."""
    if t.size == 0:
        return None
    x_err = x - np.asarray(x_d)[None, :]
    err = np.linalg.norm(x_err, axis=1)
    e0 = err[0]
    if e0 > 0:
        t_hi = _first_time(t, err <= (1 - RISE_LOW) * e0)
        t_lo = _first_time(t, err <= (1 - RISE_HIGH) * e0)
        rise = (t_lo - t_hi) if (t_hi is not None and t_lo is not None) else None
        outside = err > SETTLING_BAND * e0
        if outside[-1]:
            settling = None
        elif not outside.any():
            settling = float(t[0])
        else:
            last_out = outside.size - 1 - int(np.argmax(outside[::-1]))
            settling = float(t[last_out + 1])
    else:
        rise, settling = 0.0, float(t[0])
    step = -x_err[0]                                     # x_d − x(0)
    overshoot = []
    for j in range(x.shape[1]):
        if step[j] == 0:
            overshoot.append(0.0)
            continue
        beyond = np.max(x_err[:, j] * np.sign(step[j]))
        overshoot.append(float(max(beyond, 0.0) / abs(step[j]) * 100.0))
    window = t >= t[-1] - STEADY_STATE_WINDOW * (t[-1] - t[0])
    sat = saturated_mask(tau_cmd, tau_max)
    dur = _durations(t)
    return Metrics(
        rise_time=rise,
        overshoot=tuple(overshoot),
        settling_time=settling,
        steady_state_error=float(err[window].mean()),
        final_error=float(err[-1]),
        saturation_time=tuple(float(v) for v in (sat * dur[:, None]).sum(axis=0)),
        peak_abs_w=tuple(float(v) for v in np.abs(w).max(axis=0)),
        windup_time=windup_time(t, x_err, sat.any(axis=1)),
        min_abs_det_Jhat=min_abs_det_Jhat(model, q),
        final_branch=model.elbow_branch(q[-1]),
        error_envelope_ratio=_envelope_ratio(t, err),
        initial_error=float(e0),
    )


def decay_time_constant(t: np.ndarray, err: np.ndarray) -> float | None:
    """τ of a least-squares fit log ‖x̃‖ = a − t/τ over the second half of the run; None when
    the error does not decay there (slope ≥ 0) or is zero."""
    half = t >= t[0] + 0.5 * (t[-1] - t[0])
    e = err[half]
    if e.size < 8 or np.any(e <= 0) or not np.all(np.isfinite(e)):
        return None
    slope = np.polyfit(t[half], np.log(e), 1)[0]
    return float(-1.0 / slope) if slope < 0 else None


def run_facts(result: SimResult, x_d, inside, references: dict[str, np.ndarray]
              ) -> RunFacts | None:
    """The :class:`RunFacts` of a run; ``inside`` maps q rows (k, n) to booleans (q ∈ Ω),
    ``references`` names the configurations to compare q(t_end) with."""
    t, q = result.t, result.q
    if t.size == 0:
        return None
    mask = np.asarray(inside(q), bool)
    dur = _durations(t)
    total = float(t[-1] - t[0])
    frac = float((mask * dur).sum() / total) if total > 0 else float(mask[0])
    exit_t = _first_time(t, ~mask)
    dist = {name: float(np.linalg.norm(q[-1] - np.asarray(ref, float)))
            for name, ref in references.items() if ref is not None}
    nearest = min(dist, key=dist.get) if dist else ""
    err = np.linalg.norm(result.x - np.asarray(x_d, float)[None, :], axis=1)
    m = result.metrics
    converged = bool(result.success and m is not None and m.settling_time is not None)
    return RunFacts(frac, exit_t, tuple(float(v) for v in q[-1]), nearest, dist, converged,
                    decay_time_constant(t, err))
