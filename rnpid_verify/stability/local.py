"""Local exponential stability of a resting point by Lyapunov's indirect method, proved in
ball arithmetic.

A encloses the Jacobian of the closed-loop field at the point (over its Krawczyk
enclosure, :class:`~rnpid_verify.stability.field.LoopField`). P solves AᵀP + PA = −I for the
midpoint of A in floating point; then P ≻ 0 and AᵀP + PA ≺ 0 are proved for every matrix
in the enclosure (ball LDLᵀ, :mod:`rnpid_verify.verify.rigorous_linalg`), so V = δᵀPδ
decreases along the linearisation and the point is locally exponentially stable. The
eigenvalues of A are enclosed with Arb's rigorous eigenvalue solver (``acb_mat.eig``); an
eigenvalue whose real part is proved positive refutes stability, when the field is smooth
at the point (no kink of sat, s or s_I straddled), since then the linearisation decides.

For a rest with drift the state is reduced: the drifting axes' s_I are held at their bound
(exact in a flat zone of s_I, as long as w stays there, which the drift keeps), so A is the
Jacobian in (q, q̇, w_N).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from flint import acb_mat, arb, arb_mat

from ..verify.rigorous_linalg import float_lower, float_upper, is_positive_definite
from .field import LoopField
from .result import LocalStability, StabilityStatus

__all__ = ["StatePoint", "local_stability", "state_point"]


@dataclass(frozen=True)
class StatePoint:
    """A resting point in the coordinates of its (possibly reduced) state: balls of
    z = (q, q̇ = 0, w_F), the free integrator axes and the held s_I values."""

    balls: tuple
    free: tuple[int, ...]
    held: dict
    kinks: tuple[str, ...]

    @property
    def center(self) -> np.ndarray:
        return np.array([float(b.mid()) for b in self.balls])

    @property
    def state(self) -> str:
        n = len(self.balls) - len(self.free)
        n //= 2
        if len(self.free) == n:
            return "q, qd, w"
        return "q, qd" + "".join(f", w_{i + 1}" for i in self.free)


def s_I_inverse(field: LoopField, i: int, u: arb) -> arb | None:
    """A ball of the w with s_I,i(w) = u for every u in the ball (None at the bound, where
    a flat zone leaves w undetermined)."""
    sI = field.s_I
    r, e = arb(repr(sI.rho[i])), arb(repr(sI.eps[i]))
    S = arb(repr(float(sI.bound[i])))
    if not u.abs_upper() < S:
        return None
    if np.isinf(sI.eps[i]) or sI.shape == "saturation":
        return u / r
    if sI.shape == "tanh":
        return e * (u / S).atanh()
    return 2 * e / arb.pi() * (u / S).asin()


def state_point(field: LoopField, q_balls, s_I, drifting: dict[int, int]) -> StatePoint | None:
    """The state of a resting point; None when some w cannot be enclosed."""
    n = field.n
    free = tuple(i for i in range(n) if i not in drifting)
    w = []
    for i in free:
        b = s_I_inverse(field, i, s_I[i])
        if b is None:
            return None
        w.append(b)
    held = {i: float(drifting[i] * field.s_I_bound(i)) for i in drifting}
    balls = tuple(q_balls) + tuple(arb(0) for _ in range(n)) + tuple(w)
    return StatePoint(balls, free, held, _kinks(field, balls, free))


def _kinks(field: LoopField, balls, free) -> tuple[str, ...]:
    """The kinks of sat, s and s_I that the point's enclosure straddles."""
    n = field.n
    out = []
    xt = field.task_error(list(balls[:n]))
    for i, x in enumerate(xt):
        if field.s.shape == "saturation" and not np.isinf(field.s.eps[i]):
            if x.abs_upper() >= arb(repr(field.s.eps[i])) >= x.abs_lower():
                out.append(f"s on axis {i + 1}")
    for b, i in enumerate(free):
        e = field.s_I.eps[i]
        w = balls[2 * n + b]
        if field.s_I.shape != "tanh" and not np.isinf(e) and \
                w.abs_upper() >= arb(repr(e)) >= w.abs_lower():
            out.append(f"s_I on axis {i + 1}")
    return tuple(out)


def _mid(A: arb_mat) -> np.ndarray:
    return np.array([[float(A[i, j].mid()) for j in range(A.ncols())]
                     for i in range(A.nrows())])


def local_stability(field: LoopField, point: StatePoint, reduced_exact: bool = True
                    ) -> LocalStability:
    """PROVED / REFUTED / INCONCLUSIVE local exponential stability of ``point``.

    ``reduced_exact``: whether holding s_I at its bound is exact (a flat zone); when not,
    a reduced analysis proves nothing about the full loop and the status is INCONCLUSIVE."""
    A = field.enclose(list(point.balls), point.free, point.held).J
    Am = _mid(A)
    abscissa, eig_note = _abscissa(A)
    P = None
    status, detail = StabilityStatus.INCONCLUSIVE, ""
    Pm = lyapunov_matrix(Am, abscissa)
    if Pm is not None:
        P = tuple(tuple(float(v) for v in row) for row in Pm)
        L = np.linalg.cholesky(Pm)
        Lb = arb_mat(L.tolist())
        Pb = Lb * Lb.transpose()          # the P of the proofs: LLᵀ exactly
        Q = A.transpose() * Pb + Pb * A
        pos = is_positive_definite(Pb)
        neg = is_positive_definite(-Q)
        if pos and neg:
            status = StabilityStatus.PROVED
            detail = ("P ≻ 0 and AᵀP + PA ≺ 0 proved in ball arithmetic for every A in the "
                      "enclosure")
    if abscissa is not None and abscissa[0] > 0:
        if point.kinks:
            detail = (f"an eigenvalue of A has a positive real part, but the point sits on a "
                      f"kink ({', '.join(point.kinks)}), where the linearisation does not "
                      f"decide")
        else:
            status = StabilityStatus.REFUTED
            detail = "an eigenvalue of A is proved to have a positive real part: unstable"
    elif status is not StabilityStatus.PROVED:
        detail = detail or ("the Lyapunov inequalities could not be proved" +
                            (f"; {eig_note}" if eig_note else ""))
    if status is StabilityStatus.PROVED and point.kinks:
        detail += (f"; the enclosure straddles a kink ({', '.join(point.kinks)}) and A covers "
                   f"both one-sided Jacobians")
    if not reduced_exact and status is not StabilityStatus.REFUTED:
        status = StabilityStatus.INCONCLUSIVE
        detail = ("s_I reaches its bound only in the limit (tanh), so the reduced state "
                  "with s_I held there does not describe the loop exactly; " + detail)
    tau = None
    if abscissa is not None and abscissa[1] < 0:
        tau = -1.0 / ((abscissa[0] + abscissa[1]) / 2)
    return LocalStability(status=status, state=point.state, spectral_abscissa=abscissa,
                          slowest_time_constant_s=tau, P=P, detail=detail)


# The decay rate asked of V, as a share of the slowest eigenvalue's: V̇ ≤ −2γV with
# γ = DECAY_SHARE·|max Re λ| leaves room for the nonlinear terms.
DECAY_SHARE = 0.5


def lyapunov_matrix(A: np.ndarray, abscissa) -> np.ndarray | None:
    """A Lyapunov matrix for the Hurwitz matrix A, as round as possible: P with I ≼ P ≼ κI
    and AᵀP + PA + 2γP ≼ 0, κ minimal (an SDP, cvxpy with Clarabel); where the SDP fails,
    the solution of AᵀP + PA = −I. A round P gives the region of attraction its largest
    level for a given decay (the nonlinear terms are weighed by √κ). None when neither
    gives a positive definite P."""
    d = A.shape[0]
    gamma = DECAY_SHARE * -abscissa[1] if abscissa is not None and abscissa[1] < 0 else 0.0
    candidates = []
    if gamma > 0:
        try:
            import cvxpy as cp

            P = cp.Variable((d, d), symmetric=True)
            kappa = cp.Variable()
            s = 1.0 / max(np.abs(A).max(), 1.0)        # scale: entries of order one
            lmi = A.T @ P + P @ A + 2 * gamma * P
            prob = cp.Problem(cp.Minimize(kappa), [P >> np.eye(d), P << kappa * np.eye(d),
                                                    s * (lmi + lmi.T) / 2 << 0])
            with warnings.catch_warnings():     # an inaccurate P is re-checked below
                warnings.simplefilter("ignore")
                prob.solve(solver=cp.CLARABEL)
            if P.value is not None and prob.status in ("optimal", "optimal_inaccurate"):
                candidates.append(P.value)
        except Exception:       # noqa: BLE001 - any solver failure falls back to Lyapunov
            pass
    try:
        candidates.append(scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(d)))
    except (np.linalg.LinAlgError, ValueError):
        pass
    for P in candidates:
        P = (P + P.T) / 2
        if np.all(np.isfinite(P)) and np.linalg.eigvalsh(P).min() > 0:
            return P
    return None


def _abscissa(A: arb_mat) -> tuple[tuple[float, float] | None, str]:
    """[lo, hi] enclosing max Re λ(A) for every A in the enclosure, from Arb's eigenvalue
    enclosures (None with a reason when they cannot be isolated)."""
    eigs = None
    for multiple in (False, True):      # close eigenvalues: enclosures of clusters
        try:
            eigs = acb_mat(A).eig(multiple=multiple)
            break
        except (ValueError, ZeroDivisionError) as exc:
            note = f"the eigenvalues could not be enclosed ({exc})"
    if eigs is None:
        return None, note
    if not all(e.real.is_finite() for e in eigs):
        return None, "the eigenvalues could not be isolated"
    lo = max(float_lower(e.real) for e in eigs)
    hi = max(float_upper(e.real) for e in eigs)
    return (lo, hi), ""
