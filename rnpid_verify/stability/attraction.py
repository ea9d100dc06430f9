"""A rigorous region of attraction: the largest level c found such that V̇ < 0 on
{0 < V ≤ c} for the full nonlinear loop with its saturations, V = ‖Lᵀ(z − z_e)‖², P = LLᵀ
the Lyapunov matrix of :mod:`.local` (L its Cholesky factor; the proof uses LLᵀ exactly).

In the coordinates y = Lᵀ(z − z_e) the sublevel set is the ball ‖y‖² ≤ c and V̇ = 2yᵀLᵀf(z).
It is covered by boxes Y, each proved by one of two tests in ball arithmetic:

* near z_e (where V̇ → 0 and no plain enclosure can be negative): the mean-value form
  f(z) = f(z) − f(z_e) ∈ J_f(Z₀)(z − z_e) over Z₀ = z_e + L⁻ᵀ hull(Y ∪ {0}) gives
  V̇ = yᵀ(S + Sᵀ)y with S = Lᵀ J_f(Z₀) L⁻ᵀ; proving −(S + Sᵀ) ≻ 0 for every member
  (ball LDLᵀ) shows V̇ < 0 on Y ∖ {0} (J_f encloses Clarke's generalised Jacobian, so the
  kinks of the saturations are covered);
* away from it, the centred form V̇(Y) ⊆ V̇(y_c) + ∇V̇(Y)·(Y − y_c), ∇V̇ = 2Lᵀf + 2(LᵀJ_fL⁻ᵀ)ᵀy,
  must be < 0.

Boxes outside the ball are dropped; the others are split until proved, or until a box is
too small (then its centre is checked in floating point: V̇ ≥ 0 there refutes the level).
The level is capped by the largest c whose ellipsoid fits Ω × velocity × integrator
bounds and by every sampled point where V̇ ≥ 0; the largest level that the mean-value test
proves in a single box is found by bisection, and larger levels are then tried by branch and
bound, sharing the stage's box budget. INCONCLUSIVE when no level is proved.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from flint import arb, arb_mat

from ..verify.boxes import Box, Classification, Region
from ..verify.rigorous_linalg import float_upper, lambda_max_upper
from .field import LoopField, ball
from .local import StatePoint
from .result import RegionOfAttraction, StabilityStatus

__all__ = ["RoaDomain", "region_of_attraction", "lyapunov_factor"]

SAMPLES = 4000           # floating-point samples that bound the level from above
SINGLE_BOX_DECADES = 30  # levels tried in one box: down to 1e-30 of the largest
SINGLE_BOX_STEPS = 24    # bisection steps in log c for the one-box level
GROWTH = 2.0             # each branch and bound tries this multiple of the proved level
ATTEMPTS = 2             # branch-and-bound attempts
GROWTH_BOXES = 1000      # boxes shared by those attempts (6-D boxes grow as (1/width)^5)
MIN_WIDTH = 1e-4         # smallest box half-width, relative to the ball's radius
TOLERANCE = 0.05         # the bisection stops when the proved level is this close


@dataclass(frozen=True)
class RoaDomain:
    """Where the ellipsoid must lie: Ω (its box and half-spaces a·q ≥ b analytically; any
    other constraint box by box), |q̇_i| ≤ ``speed`` and |w_i − w_e,i| ≤ ``integrator``."""

    region: Region
    half_spaces: tuple[tuple[tuple[float, ...], float], ...]
    speed: float
    integrator: float
    nonlinear: bool


def lyapunov_factor(P) -> np.ndarray:
    """L with P = LLᵀ (floating point); the proofs use the exact product of this L."""
    return np.linalg.cholesky(np.asarray(P, float))


def _ball_mat(A: np.ndarray) -> arb_mat:
    return arb_mat([[float(v) for v in row] for row in A])


def _level_cap(z_e: list, Lb: arb_mat, n: int, free: int, domain: RoaDomain
               ) -> float:
    """The largest c (rounded down) with {‖Lᵀδ‖² ≤ c} inside the box of Ω, its half-spaces,
    and the velocity and integrator bounds: for a face aᵀδ ≤ m the ellipsoid fits iff
    c·aᵀP⁻¹a ≤ m², with aᵀP⁻¹a = ‖L⁻¹a‖² enclosed in ball arithmetic."""
    Linv = Lb.inv()
    d = 2 * n + free
    lo, hi = domain.region.box.lower, domain.region.box.upper
    caps = []

    def face(a: np.ndarray, margin: arb):
        v = Linv * arb_mat([[float(x)] for x in a])
        quad = sum((v[i, 0] * v[i, 0] for i in range(d)), arb(0))   # ** is NaN on 0-balls
        cap = margin * margin / quad if margin > 0 else arb(0)
        caps.append(float(cap.lower()) if cap.is_finite() and margin > 0 else 0.0)

    for i in range(n):
        e = np.zeros(d)
        e[i] = 1
        face(e, z_e[i] - arb(float(lo[i])))
        face(e, arb(float(hi[i])) - z_e[i])
        e = np.zeros(d)
        e[n + i] = 1
        face(e, arb(repr(domain.speed)))
    for b in range(free):
        e = np.zeros(d)
        e[2 * n + b] = 1
        face(e, arb(repr(domain.integrator)))
    for a, b in domain.half_spaces:
        e = np.zeros(d)
        e[:n] = a
        face(e, sum((arb(repr(float(ai))) * zi for ai, zi in zip(a, z_e[:n])),
                    arb(0)) - arb(repr(float(b))))
    return max(min(caps), 0.0)


def _dist2_lower(Y: list[tuple[float, float]]) -> float:
    s = 0.0
    for lo, hi in Y:
        if lo > 0:
            s += lo * lo
        elif hi < 0:
            s += hi * hi
    return s * (1 - 1e-12)


def region_of_attraction(field: LoopField, point: StatePoint, P, domain: RoaDomain,
                         f_float: Callable[[np.ndarray], np.ndarray], budget: int,
                         q0_state: np.ndarray | None = None, seed: int = 0
                         ) -> RegionOfAttraction:
    """The largest proved level of V = ‖Lᵀ(z − z_e)‖² (see the module's docstring).

    ``f_float(Z)``: the field at the columns of Z in floating point (for sampling only);
    ``q0_state``: the config's initial state z(0), tested for membership in ball
    arithmetic."""
    n = field.n
    free = len(point.free)
    d = 2 * n + free
    z_e = point.center
    L = lyapunov_factor(P)
    T = np.linalg.inv(L.T)                  # δ = T y (float), enclosed below
    Lb = _ball_mat(L)
    LTb = Lb.transpose()
    Tb = LTb.inv()                          # a ball of the exact inverse of the float Lᵀ
    ze_b = [b for b in point.balls]
    cap = _level_cap(ze_b, Lb, n, free, domain)
    method = ("branch and bound in y = Lᵀ(z − z_e): mean-value form of f about z_e near it, "
              "centred form of V̇ elsewhere (ball arithmetic)")
    if not cap > 0:
        return RegionOfAttraction(StabilityStatus.INCONCLUSIVE, method=method, cap=0.0,
                                  detail="the equilibrium lies on the boundary of the domain")
    # Samples: V̇ ≥ 0 at a point of level v bounds every provable level by v.
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(d, SAMPLES))
    u /= np.linalg.norm(u, axis=0)
    radii = math.sqrt(cap) * rng.uniform(size=SAMPLES) ** (1.0 / d)
    Ys = u * radii
    Zs = z_e[:, None] + T @ Ys
    Vdot = 2 * np.sum(Ys * (L.T @ f_float(Zs)), axis=0)
    bad = Vdot >= 0
    refuted = float(np.min(radii[bad] ** 2)) if np.any(bad) else None
    c_hi = cap if refuted is None else min(cap, refuted)
    # The largest level the mean-value test proves in one box (bisection in log c), then
    # larger levels by branch and bound, each attempt with the budget's share.
    c_lo, total = 0.0, 0
    a, b = math.log(c_hi) - SINGLE_BOX_DECADES * math.log(10), math.log(c_hi)
    if _single_box(field, point, ze_b, LTb, Tb, c_hi):
        c_lo = c_hi
    else:
        for _ in range(SINGLE_BOX_STEPS):
            m = (a + b) / 2
            total += 1
            if _single_box(field, point, ze_b, LTb, Tb, math.exp(m)):
                a, c_lo = m, math.exp(m)
            else:
                b = m
    attempts = 0
    c = min(c_hi, GROWTH * c_lo) if c_lo > 0 else 0.0
    while c_lo > 0 and c > c_lo * (1 + TOLERANCE) and attempts < ATTEMPTS:
        attempts += 1
        ok, boxes, witness = _prove(field, point, ze_b, LTb, Tb, T, L, c, domain,
                                    f_float, max(min(budget, GROWTH_BOXES) // ATTEMPTS, 1))
        total += boxes
        if ok:
            c_lo = c
            c = min(c_hi, GROWTH * c)
        else:
            if witness is not None:
                refuted = witness if refuted is None else min(refuted, witness)
                c_hi = min(c_hi, witness)
            c_hi = min(c_hi, c)
            c = math.sqrt(c_lo * c_hi)
    if c_lo <= 0:
        return RegionOfAttraction(StabilityStatus.INCONCLUSIVE, method=method, cap=cap,
                                  boxes=total, refuted_level=refuted,
                                  detail=f"no level down to {math.exp(a):.3g} was proved "
                                         f"(the domain allows V ≤ {cap:.4g})")
    inside = False
    if q0_state is not None:
        y0 = LTb * arb_mat([[arb(float(a)) - b] for a, b in zip(q0_state, ze_b)])
        v0 = sum((y0[i, 0] * y0[i, 0] for i in range(d)), arb(0))
        inside = bool(v0 <= arb(repr(c_lo)))
    return RegionOfAttraction(
        StabilityStatus.PROVED, level=c_lo, semi_axes=_semi_axes(field, point, L, c_lo),
        contains_q0=inside, boxes=total, method=method, cap=cap, refuted_level=refuted,
        detail=f"V̇ < 0 proved on {{0 < V ≤ {c_lo:.4g}}} (the domain allows V ≤ {cap:.4g}"
               + ("" if refuted is None else f"; V̇ ≥ 0 found at V = {refuted:.4g}") + ")")


def _semi_axes(field: LoopField, point: StatePoint, L: np.ndarray, c: float) -> dict:
    """Half-extents of the ellipsoid along each joint angle [rad] and, to first order, each
    task coordinate [m] (J(q_e) maps δq to δx)."""
    n = field.n
    Pinv = np.linalg.inv(L @ L.T)
    Sq = Pinv[:n, :n]
    J = field.model.numpy("J")(*point.center[:n]).reshape(n, n)
    Sx = J @ Sq @ J.T
    return {"joint_rad": [math.sqrt(c * Sq[i, i]) for i in range(n)],
            "task_m": [math.sqrt(c * Sx[i, i]) for i in range(n)],
            "velocity_rad_s": [math.sqrt(c * Pinv[n + i, n + i]) for i in range(n)]}


def _single_box(field, point, ze_b, LTb, Tb, c: float) -> bool:
    """The mean-value test on the whole ball ‖y‖² ≤ c at once. The ball's image in z is
    enclosed by its bounding box z_e ± √c‖row_k(L⁻ᵀ)‖₂ (exact for a ball, where the box
    [−√c, √c]^d would give ‖row_k‖₁ and its corners), and the ball is convex with 0 in
    it, so every segment from z_e stays in that box."""
    d = len(ze_b)
    R = arb(c).sqrt()
    Z0 = []
    for k in range(d):
        norm = sum((Tb[k, j] * Tb[k, j] for j in range(d)), arb(0)).sqrt()
        reach = float_upper(R * norm)
        Z0.append(ze_b[k] + ball(-reach, reach))
    J = field.enclose(Z0, point.free, point.held).J
    S = LTb * J * Tb
    return negative_definite(S + S.transpose())


def _prove(field, point, ze_b, LTb, Tb, T, L, c, domain, f_float, budget):
    """(proved, boxes used, level of a point where V̇ ≥ 0 or None)."""
    n = field.n
    d = len(ze_b)
    R = float_upper(arb(c).sqrt())
    stack = [[(-R, R)] * d]
    boxes = 0
    while stack:
        Y = stack.pop()
        if _dist2_lower(Y) > c:
            continue
        boxes += 1
        if boxes > budget:
            return False, boxes, None
        Yb = [ball(a, b) for a, b in Y]
        contains_0 = all(a <= 0 <= b for a, b in Y)
        if domain.nonlinear:
            Z = _to_z(Tb, ze_b, Yb)
            qbox = Box(np.array([float(b.lower()) for b in Z[:n]]),
                       np.array([float(b.upper()) for b in Z[:n]]))
            if domain.region.classify(qbox) is not Classification.INSIDE:
                if _too_small(Y, R):
                    return False, boxes, None
                stack.extend(_split(Y))
                continue
        if not contains_0 and _centred_negative(field, point, ze_b, LTb, Tb, Y, Yb):
            continue
        width = max(b - a for a, b in Y)
        near = _dist2_lower(Y) <= (2 * width) ** 2
        if (contains_0 or near) and _mean_value_negative(field, point, ze_b, LTb, Tb, Y):
            continue
        if _too_small(Y, R):
            yc = np.array([(a + b) / 2 for a, b in Y])
            zc = point.center + T @ yc
            vdot = float(2 * yc @ (L.T @ f_float(zc[:, None])[:, 0]))
            return False, boxes, (float(yc @ yc) if vdot >= 0 else None)
        stack.extend(_split(Y))
    return True, boxes, None


def _too_small(Y, R) -> bool:
    return max(b - a for a, b in Y) < MIN_WIDTH * R


def _split(Y):
    k = int(np.argmax([b - a for a, b in Y]))
    a, b = Y[k]
    m = (a + b) / 2
    left, right = list(Y), list(Y)
    left[k], right[k] = (a, m), (m, b)
    return [right, left]


def _to_z(Tb: arb_mat, ze_b, Yb) -> list[arb]:
    dz = Tb * arb_mat([[y] for y in Yb])
    return [ze_b[i] + dz[i, 0] for i in range(len(ze_b))]


def _centred_negative(field, point, ze_b, LTb, Tb, Y, Yb) -> bool:
    """The centred form of V̇ = 2yᵀLᵀf(z) over Y is < 0."""
    d = len(Y)
    Z = _to_z(Tb, ze_b, Yb)
    enc = field.enclose(Z, point.free, point.held)
    yc = [arb((a + b) / 2) for a, b in Y]
    zc = _to_z(Tb, ze_b, yc)
    fc = field.enclose(zc, point.free, point.held, jacobian=False).f
    ycol = arb_mat([[v] for v in yc])
    vc = (ycol.transpose() * (LTb * fc))[0, 0] * 2
    # ∇V̇ over Y: 2Lᵀf(Z) + 2(LᵀJ(Z)T)ᵀ y
    S = LTb * enc.J * Tb
    Ycol = arb_mat([[v] for v in Yb])
    grad = (LTb * enc.f + S.transpose() * Ycol) * 2
    dy = arb_mat([[Yb[i] - yc[i]] for i in range(d)])
    val = vc + (grad.transpose() * dy)[0, 0]
    if val < 0:
        return True
    natural = (Ycol.transpose() * (LTb * enc.f))[0, 0] * 2
    return bool(natural < 0)


def _mean_value_negative(field, point, ze_b, LTb, Tb, Y) -> bool:
    """−(S + Sᵀ) ≻ 0 for S = Lᵀ J_f(Z₀) L⁻ᵀ over Z₀ = z_e + L⁻ᵀ hull(Y ∪ {0})."""
    Yh = [ball(min(a, 0.0), max(b, 0.0)) for a, b in Y]
    Z0 = _to_z(Tb, ze_b, Yh)
    J = field.enclose(Z0, point.free, point.held).J
    S = LTb * J * Tb
    return negative_definite(S + S.transpose())


def negative_definite(S: arb_mat) -> bool:
    """Every symmetric member of the ball matrix S is negative definite: λ_max of the
    midpoint matrix (proved on that point matrix) plus the Frobenius norm of the radii
    (Weyl: |λ(M + E) − λ(M)| ≤ ‖E‖₂ ≤ ‖E‖_F) is < 0. Tighter than a ball LDLᵀ when the
    radii are large."""
    d = S.nrows()
    if not all(S[i, j].is_finite() for i in range(d) for j in range(d)):
        return False
    mid = [[arb(S[i, j].mid()) for j in range(d)] for i in range(d)]
    rad2 = sum((arb(S[i, j].rad()) * arb(S[i, j].rad()) for i in range(d) for j in range(d)),
               arb(0))
    bound = arb(lambda_max_upper(mid)) + rad2.sqrt()
    return bool(bound < 0)
