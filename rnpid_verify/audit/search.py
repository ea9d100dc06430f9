"""Falsification search: find points where a claimed inequality ``objective(z) <= threshold``
fails, and keep only those that a re-evaluation in other arithmetic confirms.

The machinery is generic (the audit of Theorem 1 and its tests use the same one): dense
uniform samples of a box (optionally cut by constraints ``h(z) >= 0``), then a local
optimiser (SciPy SLSQP on the exact CasADi gradient) from the best few distinct samples.
A sampled value is only ever a candidate; a point enters ``confirmed`` only when
``recheck(z)`` (ball arithmetic or 50-digit arithmetic of the same formulas, supplied by the
caller) returns a lower bound above the threshold.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.optimize import minimize

__all__ = ["Recheck", "Candidate", "FalsificationResult", "falsify", "RECHECK_RELATIVE_FLOOR"]

# A re-checked value counts as exceeding the threshold only by more than this, relative to
# the magnitude of the terms it is made of (``Recheck.scale``). q_e is known to ~1e-11 rad
# and enters the formulas as its float centre: any identity that should vanish at q_e is
# off by about that much, and 1e-9 (the certificate's MARGIN_FLOOR) is far above it.
RECHECK_RELATIVE_FLOOR = 1e-9
# Two local optima closer than this (relative to the box diagonal) are the same point.
_DISTINCT = 1e-3
# Iteration cap of each local optimisation (the objectives are smooth and low-dimensional).
_LOCAL_ITERATIONS = 200


@dataclass(frozen=True)
class Recheck:
    """A re-evaluation of the objective at one point.

    ``value``: its value in the re-check arithmetic; ``lower``: a lower bound of the exact
    value (rigorous for ball arithmetic; ``value`` less a margin of ``digits`` for
    high-precision floating point); ``scale``: the magnitude of the terms combined into it
    (for the relative floor); ``method``: how it was obtained.
    """

    value: float
    lower: float
    scale: float
    method: str


@dataclass(frozen=True)
class Candidate:
    """A point with its float objective value and, if re-checked, the re-check."""

    z: tuple[float, ...]
    value: float
    recheck: Recheck | None = None

    def confirmed(self, threshold: float) -> bool:
        r = self.recheck
        return r is not None and r.lower > threshold + RECHECK_RELATIVE_FLOOR * max(1.0, r.scale)


@dataclass(frozen=True)
class FalsificationResult:
    """Outcome of :func:`falsify`: the best value found, the local optima, the confirmed ones.

    ``best_value`` is the largest float objective seen (samples and local optima) at
    ``best_z``, NaN when no sample could be evaluated (then nothing is known, and every
    "no counterexample found" test on it must abstain); ``confirmed`` lists the re-checked
    points that exceed the threshold.
    """

    best_z: tuple[float, ...] | None
    best_value: float
    samples: int
    starts: int
    candidates: tuple[Candidate, ...] = ()
    confirmed: tuple[Candidate, ...] = ()
    threshold: float = 0.0
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def found(self) -> bool:
        return bool(self.confirmed)


def _batched(fun: ca.Function, Z: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """Scalar ``fun`` at the rows of Z (N, d), vectorised with ``Function.map``."""
    out = np.empty(Z.shape[0])
    for a in range(0, Z.shape[0], chunk):
        part = Z[a:a + chunk]
        mapped = fun.map(part.shape[0])
        out[a:a + chunk] = np.asarray(mapped(part.T)).ravel()
    return out


def _distinct(Z: np.ndarray, order: np.ndarray, k: int, scale: float) -> list[int]:
    picked: list[int] = []
    for i in order:
        if all(np.linalg.norm(Z[i] - Z[j]) > _DISTINCT * scale for j in picked):
            picked.append(int(i))
        if len(picked) >= k:
            break
    return picked


def falsify(objective: ca.Function, lower, upper, *, samples: int = 2000, starts: int = 8,
            seed: int = 0, constraints: ca.Function | None = None,
            recheck: Callable[[np.ndarray], Recheck] | None = None, threshold: float = 0.0,
            max_rechecks: int = 3, extra_points: np.ndarray | None = None,
            exclude: Callable[[np.ndarray], np.ndarray] | None = None,
            stop_at_first: bool = True) -> FalsificationResult:
    """Search for ``z`` in ``[lower, upper]`` (and ``constraints(z) >= 0``) where
    ``objective(z) > threshold``.

    Parameters
    ----------
    objective : casadi.Function
        ``z -> scalar`` (one input of length d, SX or MX graph); NaN counts as not found.
    lower, upper : array_like, shape (d,)
        The box searched.
    samples : int
        Uniform random points of the box (points violating the constraints are dropped).
    starts : int
        Local optimisations, started from the best distinct samples.
    seed : int
        Seed of the sampling.
    constraints : casadi.Function, optional
        ``z -> h`` (vector); the feasible set is ``h(z) >= 0``.
    recheck : callable, optional
        ``z -> Recheck``: an independent re-evaluation of the objective; applied to up to
        ``max_rechecks`` distinct local optima whose float value exceeds the threshold.
    threshold : float
        The claimed bound of the objective.
    extra_points : ndarray (k, d), optional
        Points added to the samples (e.g. vertices or known worst cases).
    exclude : callable, optional
        ``Z (N, d) -> bool mask`` of sample points to drop (e.g. a neighbourhood of the
        equilibrium where a normalised objective is 0/0).
    stop_at_first : bool
        Stop re-checking once one point is confirmed (one counterexample settles it).

    Returns
    -------
    FalsificationResult
    """
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    d = lo.size
    if hi.shape != lo.shape or np.any(hi < lo):
        raise ValueError("falsify: lower and upper must be vectors of one length with "
                         "lower <= upper")
    if objective.n_in() != 1 or objective.size1_in(0) != d:
        raise ValueError(f"falsify: the objective must take one input of length {d}")
    rng = np.random.default_rng(seed)
    Z = lo + (hi - lo) * rng.random((samples, d))
    if extra_points is not None and len(extra_points):
        Z = np.vstack([Z, np.asarray(extra_points, dtype=float).reshape(-1, d)])
    if constraints is not None:
        with np.errstate(all="ignore"):
            H = np.atleast_2d(np.asarray(constraints.map(Z.shape[0])(Z.T)))
        Z = Z[np.all(H >= 0, axis=0)]
    if exclude is not None and Z.shape[0]:
        Z = Z[~np.asarray(exclude(Z), dtype=bool)]
    notes: list[str] = []
    if Z.shape[0] == 0:
        return FalsificationResult(None, math.nan, 0, 0, threshold=threshold,
                                   notes=("no feasible sample",))
    with np.errstate(all="ignore"):
        vals = _batched(objective, Z)
    vals = np.where(np.isfinite(vals), vals, -np.inf)
    if not np.any(np.isfinite(vals)):  # an overflow or NaN everywhere: absence proves nothing
        return FalsificationResult(None, math.nan, int(Z.shape[0]), 0, threshold=threshold,
                                   notes=("no sample could be evaluated",))
    scale = float(np.linalg.norm(hi - lo)) or 1.0
    order = np.argsort(-vals)
    picked = _distinct(Z, order, starts, scale)
    z_sym = ca.MX.sym("z", d)
    f_mx = objective(z_sym)
    grad = ca.Function("grad", [z_sym], [ca.gradient(f_mx, z_sym)])
    cons = []
    if constraints is not None:
        h_mx = constraints(z_sym)
        h_jac = ca.Function("h_jac", [z_sym], [ca.jacobian(h_mx, z_sym)])
        cons = [{"type": "ineq",
                 "fun": lambda z: np.asarray(constraints(z)).ravel(),
                 "jac": lambda z: np.asarray(h_jac(z))}]

    def negf(z):
        v = float(objective(z))
        return -v if math.isfinite(v) else 1e300

    def negg(z):
        g = np.asarray(grad(z)).ravel()
        return -np.where(np.isfinite(g), g, 0.0)

    locals_: list[tuple[np.ndarray, float]] = []
    for i in picked:
        z0 = Z[i]
        if not np.isfinite(vals[i]):
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                res = minimize(negf, z0, jac=negg, method="SLSQP", bounds=list(zip(lo, hi)),
                               constraints=cons, options={"maxiter": _LOCAL_ITERATIONS})
                z = np.clip(res.x, lo, hi)
            except (ValueError, ArithmeticError) as exc:  # pragma: no cover - solver guard
                notes.append(f"local optimisation failed: {exc}")
                z = z0
        ok = True
        if constraints is not None:
            ok = bool(np.all(np.asarray(constraints(z)).ravel() >= 0))
        if exclude is not None:
            ok = ok and not bool(np.asarray(exclude(z[None, :])).ravel()[0])
        v = float(objective(z))
        if not ok or not math.isfinite(v) or v < vals[i]:
            z, v = z0, float(vals[i])
        locals_.append((z, v))
    best_i = int(order[0])
    best_z, best_v = Z[best_i], float(vals[best_i])
    for z, v in locals_:
        if v > best_v:
            best_z, best_v = z, v
    locals_.sort(key=lambda t: -t[1])
    cands: list[Candidate] = []
    confirmed: list[Candidate] = []
    checked = 0
    seen: list[np.ndarray] = []
    for z, v in locals_:
        if any(np.linalg.norm(z - s) <= _DISTINCT * scale for s in seen):
            continue
        seen.append(z)
        rc = None
        if recheck is not None and v > threshold and checked < max_rechecks and not (
                stop_at_first and confirmed):
            rc = recheck(z)
            checked += 1
        c = Candidate(tuple(float(x) for x in z), float(v), rc)
        cands.append(c)
        if c.confirmed(threshold):
            confirmed.append(c)
    return FalsificationResult(tuple(float(x) for x in best_z), best_v, int(Z.shape[0]),
                               len(picked), tuple(cands), tuple(confirmed), threshold,
                               tuple(notes))
