"""Assumption 1, checked rigorously: J and Ĵ nonsingular on Ω, exactly one equilibrium
configuration q_e of x_d in Ω, and the initial configuration in Ω.

Existence and uniqueness of q_e in a small box is proved with the Krawczyk operator in ball
arithmetic; the absence of other solutions in Ω with a branch-and-bound exclusion (boxes
whose enclosure of x(q) − x_d excludes 0).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import sympy as sp
from flint import arb

from ..certificate import AssumptionResult, Status
from ..derivations.codegen import to_arb
from ..derivations.model import ArmModel
from .boxes import Box, Classification, Region, point_balls

__all__ = ["Equilibrium", "find_equilibrium", "nonsingular", "initial_in_workspace"]


@dataclass(frozen=True)
class Equilibrium:
    """q_e of Assumption 1: ``center`` and a ball ``balls`` (radius ``radius``) proved to
    hold the unique solution of x(q) = x_d in it."""

    center: np.ndarray
    balls: tuple
    radius: float
    result: AssumptionResult
    others: tuple[np.ndarray, ...] = ()


def _ball(lo: float, hi: float) -> arb:
    return arb(lo).union(arb(hi))


def _krawczyk(fx, fJ, x_d, center: np.ndarray, r: float) -> bool:
    """True when the Krawczyk operator maps the box center ± r into its interior, which
    proves exactly one solution of x(q) = x_d in that box."""
    n = center.size
    X = [_ball(c - r, c + r) for c in center]
    c = point_balls(center)
    fc = [v - arb(repr(t)) for v, t in zip(fx(*c), x_d)]
    JX = np.array(fJ(*X), dtype=object).reshape(n, n)
    Jc = np.array([[float(v.mid()) for v in row] for row in
                   np.array(fJ(*c), dtype=object).reshape(n, n)])
    try:
        Y = np.linalg.inv(Jc)
    except np.linalg.LinAlgError:
        return False
    for i in range(n):
        k = c[i] - sum(arb(Y[i, j]) * fc[j] for j in range(n))
        for j in range(n):
            row = (arb(1) if i == j else arb(0)) - sum(arb(Y[i, m]) * JX[m, j] for m in range(n))
            k += row * (X[j] - c[j])
        lo, hi = center[i] - r, center[i] + r
        if not (k.lower() > lo and k.upper() < hi):
            return False
    return True


def _task_error_excludes_zero(fx, x_d, box: Box) -> bool:
    vals = fx(*box.arb())
    return any(not (v - arb(repr(t))).contains(0) for v, t in zip(vals, x_d))


def find_equilibrium(model: ArmModel, region: Region, x_d, box_budget: int = 20000
                     ) -> Equilibrium:
    """Prove that x(q) = x_d has exactly one solution q_e in Ω (``region``)."""
    fx = to_arb(model.q, model.x)
    fJ = to_arb(model.q, model.J)
    x_d = [float(v) for v in x_d]
    lo, hi = region.box.lower, region.box.upper
    # Numerical solutions, with their 2π copies inside the box.
    candidates = []
    for z in model.inverse_kinematics(x_d):
        shifts = [range(math.floor((lo[i] - z[i]) / (2 * math.pi)) - 1,
                        math.ceil((hi[i] - z[i]) / (2 * math.pi)) + 2) for i in range(model.n)]
        for ks in itertools.product(*shifts):
            zz = z + 2 * math.pi * np.array(ks)
            if np.all(zz >= lo - 1e-9) and np.all(zz <= hi + 1e-9):
                candidates.append(zz)
    proven: list[tuple[np.ndarray, float]] = []   # (center, radius of the uniqueness box)
    for z in candidates:
        radius = None
        for r in (1e-2, 3e-3, 1e-3, 1e-4, 1e-6, 1e-9):
            if _krawczyk(fx, fJ, x_d, z, r):
                radius = r
                break
        if radius is None:
            res = AssumptionResult("unique equilibrium q_e in Ω", Status.INCONCLUSIVE,
                                   f"a numerical solution q = {z.round(6).tolist()} of "
                                   f"x(q) = x_d could not be isolated by the Krawczyk test",
                                   z.tolist(), id="unique_equilibrium")
            return Equilibrium(z, tuple(point_balls(z)), math.inf, res)
        proven.append((z, radius))
    inside, outside, undecided = [], [], []
    for z, r in proven:
        tiny = Box(z - 1e-12, z + 1e-12)
        cls = region.classify(tiny)
        (inside if cls is Classification.INSIDE else
         outside if cls is Classification.OUTSIDE else undecided).append((z, r))
    # Exclude every other solution: cover Ω by boxes that are outside Ω, inside a proven
    # uniqueness box, or whose enclosure of x(q) − x_d excludes 0.
    uniq = [Box(z - r, z + r) for z, r in proven]
    stack = [region.box]
    boxes = 0
    complete = True
    while stack:
        box = stack.pop()
        boxes += 1
        if boxes > box_budget:
            complete = False
            break
        if any(u.contains_box(box) for u in uniq):
            continue
        if region.classify(box) is Classification.OUTSIDE:
            continue
        if _task_error_excludes_zero(fx, x_d, box):
            continue
        stack.extend(box.split())
    name = "unique equilibrium q_e in Ω"
    if undecided:
        z = undecided[0][0]
        res = AssumptionResult(name, Status.INCONCLUSIVE,
                               f"a solution of x(q) = x_d lies on the boundary of Ω at "
                               f"q = {z.round(6).tolist()}", z.tolist(),
                               id="unique_equilibrium")
        return Equilibrium(z, tuple(point_balls(z)), math.inf, res)
    if len(inside) > 1:
        zs = [z.round(6).tolist() for z, _ in inside]
        res = AssumptionResult(name, Status.FAILS, f"x(q) = x_d has {len(inside)} solutions in "
                               f"Ω (each proved by the Krawczyk test): {zs}", inside[1][0].tolist(),
                               id="unique_equilibrium")
        return Equilibrium(inside[0][0], (), inside[0][1], res)
    if not inside:
        res = AssumptionResult(name, Status.FAILS if complete else Status.INCONCLUSIVE,
                               "no solution of x(q) = x_d in Ω" + (
                                   " (every box of a cover of Ω excludes one)" if complete
                                   else " was found, and the exclusion ran out of boxes"), None,
                               id="unique_equilibrium")
        return Equilibrium(np.full(model.n, np.nan), (), math.inf, res)
    z, r = inside[0]
    balls = _tight_balls(fx, fJ, x_d, z)
    others = tuple(zz for zz, _ in outside)
    data = _solutions(model, fx, fJ, x_d, region, z)
    listing = _listing(data["solutions"])
    if not complete:
        res = AssumptionResult(name, Status.INCONCLUSIVE,
                               f"q_e = {z.round(8).tolist()} is a proved solution in Ω, but the "
                               f"exclusion of other solutions ran out of boxes ({box_budget}). "
                               f"{listing}", z.tolist(), id="unique_equilibrium", data=data)
    else:
        rad = max(float(b.rad()) for b in balls)
        res = AssumptionResult(
            name, Status.HOLDS,
            f"q_e = {np.round(z, 8).tolist()} (enclosed to radius {rad:.1e} by the Krawczyk "
            f"test); {boxes} boxes prove no other solution in Ω. {listing}", z.tolist(),
            id="unique_equilibrium", data=data | {"exclusion_boxes": boxes})
    return Equilibrium(z, tuple(balls), max(float(b.rad()) for b in balls), res, others)


# Joint box in which every solution of x(q) = x_d is listed (one turn of every joint).
JOINT_BOX = (-math.pi, math.pi)


def _solutions(model: ArmModel, fx, fJ, x_d, region: Region, q_e: np.ndarray) -> dict:
    """Every solution of x(q) = x_d in the joint box [−π, π]ⁿ (Newton from a grid, each
    isolated by the Krawczyk test), with whether it lies in Ω and on which elbow branch;
    ``role``: "q_e", "mirror" (the other elbow branch) or "other"."""
    wrap = lambda z: (np.asarray(z) + math.pi) % (2 * math.pi) - math.pi  # noqa: E731
    branch_e = model.elbow_branch(q_e)
    out = []
    for z in model.inverse_kinematics(x_d):
        is_qe = bool(np.allclose(wrap(z), wrap(q_e), atol=1e-8))
        zz = np.asarray(q_e, float) if is_qe else z
        proved = any(_krawczyk(fx, fJ, x_d, zz, rr) for rr in (1e-6, 1e-9))
        br = model.elbow_branch(zz)
        role = "q_e" if is_qe else ("mirror" if br is not None and br != branch_e else "other")
        out.append({"q": [float(v) for v in zz], "in_workspace": bool(
            region.contains_point(zz)), "role": role, "branch": br,
            "isolated": bool(proved)})
    out.sort(key=lambda d: ("q_e", "mirror", "other").index(d["role"]))
    return {"joint_box": [list(JOINT_BOX)] * model.n, "solutions": out}


def _listing(solutions: list[dict]) -> str:
    n = len(solutions[0]["q"]) if solutions else 0
    parts = []
    for s in solutions:
        label = {"q_e": "q_e", "mirror": "the mirror configuration (other elbow branch)",
                 "other": "another solution"}[s["role"]]
        parts.append(f"{label} {np.round(s['q'], 4).tolist()} "
                     f"{'in' if s['in_workspace'] else 'outside'} Ω")
    return (f"x(q) = x_d has {len(solutions)} solution(s) in the joint box [−π, π]^{n}: "
            + "; ".join(parts))


def _tight_balls(fx, fJ, x_d, z: np.ndarray) -> list[arb]:
    """The smallest Krawczyk box found around z, as balls."""
    r = 1e-9
    while r > 1e-15 and _krawczyk(fx, fJ, x_d, z, r / 10):
        r /= 10
    if not _krawczyk(fx, fJ, x_d, z, r):
        r = 1e-6
    return [_ball(c - r, c + r) for c in z]


def nonsingular(name: str, det_expr: sp.Expr, q, region: Region, margin: float,
                convex: bool, box_budget: int = 20000) -> AssumptionResult:
    """Prove |det| > max(margin, 0) on Ω by enclosure on a cover of Ω, or find two points of
    Ω with determinants of opposite sign (then det = 0 on the segment between them when
    Ω is convex, i.e. without a singularity margin)."""
    f = to_arb(q, det_expr)
    stack = [region.box]
    boxes, sign_seen = 0, {}
    while stack:
        box = stack.pop()
        boxes += 1
        if boxes > box_budget:
            return AssumptionResult(name, Status.INCONCLUSIVE,
                                    f"the cover of Ω ran out of boxes ({box_budget}) before "
                                    f"|det| could be bounded away from {margin}",
                                    box.mid.tolist())
        cls = region.classify(box)
        if cls is Classification.OUTSIDE:
            continue
        d = f(*box.arb())[0]
        if d.lower() > margin or d.upper() < -margin:
            continue
        c = box.mid
        if region.contains_point(c):
            dc = f(*point_balls(c))[0]
            if dc.lower() > 0:
                sign_seen.setdefault(1, c)
            elif dc.upper() < 0:
                sign_seen.setdefault(-1, c)
            if convex and len(sign_seen) == 2:
                a, b = sign_seen[1], sign_seen[-1]
                return AssumptionResult(
                    name, Status.FAILS,
                    f"det changes sign between q = {np.round(a, 6).tolist()} (det > 0) and "
                    f"q = {np.round(b, 6).tolist()} (det < 0), both in the convex Ω "
                    f"(signs proved in ball arithmetic), so it vanishes between them",
                    ((a + b) / 2).tolist())
            if abs(float(dc.mid())) < margin and dc.abs_upper() < margin:
                return AssumptionResult(name, Status.FAILS,
                                        f"|det| = {abs(float(dc.mid())):.3g} < margin "
                                        f"{margin} at q = {np.round(c, 6).tolist()} in Ω",
                                        c.tolist())
        if max(box.widths) < 1e-9:
            return AssumptionResult(name, Status.INCONCLUSIVE if margin else Status.FAILS,
                                    f"det is not bounded away from 0 near q = "
                                    f"{np.round(c, 6).tolist()} in Ω", c.tolist())
        stack.extend(box.split())
    return AssumptionResult(name, Status.HOLDS,
                            f"|det| > {margin:g} on all of Ω: ball enclosures on a cover of "
                            f"{boxes} boxes exclude it", None)


def initial_in_workspace(q0, region: Region) -> AssumptionResult:
    name = "initial configuration q(0) in Ω"
    if region.contains_point(q0):
        return AssumptionResult(name, Status.HOLDS, f"q(0) = {np.round(q0, 6).tolist()} ∈ Ω",
                                list(map(float, q0)))
    cls = region.classify(Box(np.asarray(q0) - 1e-12, np.asarray(q0) + 1e-12))
    status = Status.FAILS if cls is Classification.OUTSIDE else Status.INCONCLUSIVE
    return AssumptionResult(name, status, f"q(0) = {np.round(q0, 6).tolist()} is "
                            f"{'outside' if status is Status.FAILS else 'on the boundary of'} Ω",
                            list(map(float, q0)))
