"""Line integrals in task coordinates, and whether they define functions.

The Lyapunov function (36) is built from integrals ``∫ Fᵀ(x̃) dx̃`` of vector fields given as
functions of the joint angles q, with q = q(x̃) through the true inverse kinematics on Ω. Such
an integral defines a function of x̃ (independent of the path) only if F is a gradient field,
i.e. only if its Jacobian with respect to x̃,

    A(q) = ∂F/∂x̃ = ∂F/∂q · J(q)⁻¹,

is symmetric (Ω is simply connected). :func:`field_asymmetry` measures ‖A − Aᵀ‖ over points
of Ω. In joint coordinates the same integral is that of the 1-form ω = J(q)ᵀF(q), and
:func:`segment_integral` evaluates it along the straight joint-space segment from q_e (the
definition the audit uses when F is not a gradient); :func:`loop_integral` gives the
circulation around a closed polygon, the amount by which two paths disagree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["FieldAsymmetry", "task_jacobian", "field_asymmetry", "gauss_legendre",
           "segment_integral", "split_segment_integral", "one_form", "loop_integral"]

# Newton steps that refine the secant estimate of a kink on the segment (quadratic
# convergence from a bracket 1/grid long: three steps reach rounding).
_KINK_NEWTON_STEPS = 3


@dataclass(frozen=True)
class FieldAsymmetry:
    """‖A − Aᵀ‖₂ and ‖A − Aᵀ‖₂ / ‖A‖₂ of A = ∂F/∂x̃ over sample points.

    ``absolute``/``relative``: the largest values over the points; ``witness_q``: the point
    of the largest absolute asymmetry (``relative_witness_q`` of the relative one), where
    ‖A‖₂ = ``norm_at_witness``; ``points``: how many points were used.
    """

    absolute: float
    relative: float
    witness_q: tuple[float, ...] | None
    relative_witness_q: tuple[float, ...] | None
    points: int
    norm_at_witness: float = float("nan")

    def is_gradient(self, tol: float) -> bool:
        """Whether the sampled relative asymmetry stays below ``tol``."""
        return self.relative <= tol


def task_jacobian(F: ca.Function, J: ca.Function) -> ca.Function:
    """``q -> ∂F/∂q · J(q)⁻¹``: the Jacobian with respect to x of a field F(q) when
    q = q(x) through the true kinematics (J = ∂x/∂q nonsingular)."""
    n = J.size1_out(0)
    q = ca.SX.sym("q", F.size1_in(0))
    A = ca.mtimes(ca.jacobian(F(q), q), ca.inv(J(q)))
    if A.shape != (n, n):
        raise ValueError(f"task_jacobian: the field has {F.size1_out(0)} entries and J is "
                         f"{J.size1_out(0)} x {J.size2_out(0)}")
    return ca.Function("A", [q], [A])


def field_asymmetry(F: ca.Function, J: ca.Function, points: np.ndarray) -> FieldAsymmetry:
    """Asymmetry of ∂F/∂x̃ at the rows of ``points`` (N, n).

    Parameters
    ----------
    F : casadi.Function
        The vector field as a function of q (one input, n outputs).
    J : casadi.Function
        The true Jacobian J(q) = ∂x/∂q.
    points : ndarray (N, n)
        Joint configurations (in Ω).
    """
    Z = np.atleast_2d(np.asarray(points, dtype=float))
    A_fun = task_jacobian(F, J)
    n = A_fun.size1_out(0)
    vals = np.asarray(A_fun.map(Z.shape[0])(Z.T))          # (n, n N), column blocks
    A = vals.reshape(n, Z.shape[0], n).transpose(1, 0, 2)
    skew = A - np.swapaxes(A, 1, 2)
    absn = np.linalg.norm(skew, 2, axis=(1, 2))
    norm = np.linalg.norm(A, 2, axis=(1, 2))
    with np.errstate(all="ignore"):
        rel = np.where(norm > 0, absn / norm, 0.0)
    ok = np.isfinite(absn) & np.isfinite(rel)
    if not np.any(ok):
        return FieldAsymmetry(float("nan"), float("nan"), None, None, int(Z.shape[0]))
    ia = int(np.argmax(np.where(ok, absn, -1)))
    ir = int(np.argmax(np.where(ok, rel, -1)))
    return FieldAsymmetry(float(absn[ia]), float(rel[ir]), tuple(map(float, Z[ia])),
                          tuple(map(float, Z[ir])), int(Z.shape[0]), float(norm[ia]))


def gauss_legendre(nodes: int, panels: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre rule on [0, 1]: ``panels`` equal panels of ``nodes`` nodes."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    t = np.concatenate([(k + (x + 1) / 2) / panels for k in range(panels)])
    wt = np.concatenate([w / (2 * panels) for _ in range(panels)])
    return t, wt


def one_form(F: ca.Function, J: ca.Function) -> ca.Function:
    """``q -> J(q)ᵀ F(q)``: the joint-space 1-form of ``∫ Fᵀ dx̃``."""
    q = ca.SX.sym("q", F.size1_in(0))
    return ca.Function("omega", [q], [ca.mtimes(J(q).T, F(q))])


def segment_integral(omega: ca.Function, q_from: Sequence[float], q, rule) -> ca.SX:
    """``∫_0^1 ω(q_from + t (q − q_from))ᵀ (q − q_from) dt`` by the quadrature ``rule``
    (``(t, w)`` of :func:`gauss_legendre`); ``q`` is an SX/MX vector."""
    a = ca.DM(list(map(float, q_from)))
    d = q - a
    t, w = rule
    return sum(float(wk) * ca.dot(omega(a + float(tk) * d), d) for tk, wk in zip(t, w))


def loop_integral(omega: ca.Function, vertices: np.ndarray, nodes: int = 16,
                  panels: int = 16) -> float:
    """Circulation ``∮ ωᵀ dq`` around the closed polygon through ``vertices`` (k, n)."""
    V = np.atleast_2d(np.asarray(vertices, dtype=float))
    t, w = gauss_legendre(nodes, panels)
    total = 0.0
    f = omega.map(t.size)
    for a, b in zip(V, np.roll(V, -1, axis=0)):
        pts = a[:, None] + (b - a)[:, None] * t[None, :]
        vals = np.asarray(f(pts))
        total += float(np.sum(w * (vals.T @ (b - a))))
    return total


def split_segment_integral(omega: ca.Function, q_from: Sequence[float], q,
                           x_error: ca.Function, J: ca.Function, kinks: Sequence[float | None],
                           grid: int, nodes: int) -> ca.SX:
    """:func:`segment_integral` split where the segment crosses a kink |x̃_i| = ε_i of the
    integrand (a saturation s has a jump of T_s there, which costs Gauss-Legendre its order).

    [0, 1] is cut into ``grid`` equal intervals. In each, for every axis i with a kink
    (``kinks[i]`` = ε_i, None for none), a sign change of h(t) = x̃_i(t)² − ε_i² between the
    interval's ends locates a crossing, refined by a secant step and Newton steps on h; the
    interval is integrated with ``nodes`` Gauss-Legendre nodes on each piece between its ends
    and the (sorted) crossings. Without a crossing the split point is the interval's middle.
    At most one crossing per axis and interval is resolved (an interval is 1/grid of the
    segment). The graph is differentiable: the crossing points move with q, and AD of the
    whole expression gives the derivative of the integral including those moving ends.
    """
    a = ca.DM(list(map(float, q_from)))
    d = q - a
    x_gl, w_gl = np.polynomial.legendre.leggauss(nodes)
    x_gl, w_gl = (x_gl + 1) / 2, w_gl / 2
    axes = [i for i, e in enumerate(kinks) if e is not None and math.isfinite(e)]

    def xt(t):
        return x_error(a + t * d)

    def integrate(lo, hi):
        width = hi - lo
        return sum(float(wk) * width * ca.dot(omega(a + (lo + float(tk) * width) * d), d)
                   for tk, wk in zip(x_gl, w_gl))

    total = ca.SX(0) if isinstance(q, ca.SX) else 0
    for k in range(grid):
        t0, t1 = k / grid, (k + 1) / grid
        cuts = []
        for i in axes:
            e2 = float(kinks[i]) ** 2
            h0 = xt(t0)[i] ** 2 - e2
            h1 = xt(t1)[i] ** 2 - e2
            crosses = h0 * h1 < 0
            c = t0 - h0 * (t1 - t0) / ca.if_else(crosses, h1 - h0, 1)
            for _ in range(_KINK_NEWTON_STEPS):
                xc = xt(c)[i]
                dh = 2 * xc * ca.mtimes(J(a + c * d), d)[i]
                c = c - (xc**2 - e2) / ca.if_else(ca.fabs(dh) > 0, dh, 1)
                c = ca.fmin(t1, ca.fmax(t0, c))
            cuts.append(ca.if_else(crosses, c, (t0 + t1) / 2))
        if len(cuts) == 2:
            cuts = [ca.fmin(cuts[0], cuts[1]), ca.fmax(cuts[0], cuts[1])]
        elif len(cuts) > 2:
            cuts = _sorted_sx(cuts)
        pts = [ca.SX(t0)] + cuts + [ca.SX(t1)] if cuts else [ca.SX(t0), ca.SX(t1)]
        for lo, hi in zip(pts[:-1], pts[1:]):
            total = total + integrate(lo, hi)
    return total


def _sorted_sx(values: list) -> list:
    """A sorting network of min/max for a few SX scalars."""
    v = list(values)
    for i in range(len(v)):
        for j in range(len(v) - 1 - i):
            lo, hi = ca.fmin(v[j], v[j + 1]), ca.fmax(v[j], v[j + 1])
            v[j], v[j + 1] = lo, hi
    return v
