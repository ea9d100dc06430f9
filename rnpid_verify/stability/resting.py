"""Every configuration at which the nominal closed loop can stay at rest, over a joint box.

At rest q̇ = 0 for ever, so q̈ = 0: sat(τ) = g(q), with τ = −Ĵᵀ(K_p σ(x̃) + K_I s_I) + ĝ.
The integrator moves as ẇ = α s(x̃), so on every axis i either

* x̃_i = 0 and w_i (hence s_I,i = u_i, an unknown in [−S_i, S_i], S_i = sup |s_I,i|) stays, or
* x̃_i ≠ 0, w_i runs off to the side σ_i = sign x̃_i, and the torque can stay constant only
  with s_I,i at its bound σ_i S_i (a flat zone of s_I; for tanh the bound is approached in
  the limit): a *rest with drift* on axis i (Section 4's Case 1 under (46) settles so).

Each choice of (still, +drift, −drift) per axis is a *mode*; with N the still axes, the
unknowns (q, u_N) and the equations (x̃_N = 0, sat(τ) = g) are square. Each mode is solved
by branch and bound over joint box × [−S, S]^N: a box is dropped when an enclosure of an
equation excludes 0 (or a drifting axis has x̃ of the wrong sign throughout); a root is
isolated by the Krawczyk test on the smooth system τ = g (where |τ| < τ̄ is proved) around a
Newton point; a box neither dropped nor inside a proved Krawczyk box is split. When every
box of every mode is decided, no other resting point exists in the searched set.

In the mode with no drifting axis (x̃ = 0) the branch and bound runs in q alone on x(q) = x_d
and the balance is then linear in u: Ĵᵀ K_I u = ĝ − g, solved in ball arithmetic.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from flint import arb, arb_mat

from ..verify.boxes import Box, Classification, Region
from ..verify.rigorous_linalg import float_lower, float_upper
from .field import LoopField, ball

__all__ = ["Rest", "RestSearch", "find_resting_points", "krawczyk"]

# Relative box widths (to the searched ranges) at which a Newton point is tried, and below
# which an undecided box is given up (the search is then incomplete).
NEWTON_WIDTH = 1.0 / 16
MIN_WIDTH = 1e-9
# Half-widths of the Krawczyk boxes tried around a Newton point, relative to the ranges.
KRAWCZYK_RADII = (1e-3, 1e-5, 1e-7, 1e-9)


@dataclass(frozen=True)
class Rest:
    """A resting point proved to be the unique solution of its mode's equations in the box
    ``lo``..``hi`` of (q, u_N); ``s_I`` encloses the integral term on every axis."""

    drifting: dict[int, int]
    q: np.ndarray
    q_balls: tuple
    s_I: tuple
    tau: tuple
    x_error: tuple


@dataclass
class RestSearch:
    rests: list[Rest] = field(default_factory=list)
    boxes: int = 0
    complete: bool = True
    notes: list[str] = field(default_factory=list)
    per_mode: dict = field(default_factory=dict)


def krawczyk(F, JF, lo: np.ndarray, hi: np.ndarray) -> bool:
    """True when the Krawczyk operator maps the box [lo, hi] into its interior: exactly one
    zero of F lies in the box (F: balls -> column of balls, JF: balls -> ball matrix
    enclosing F's generalised Jacobian over the balls)."""
    d = lo.size
    c = (lo + hi) / 2
    X = [ball(a, b) for a, b in zip(lo, hi)]
    C = [arb(float(v)) for v in c]
    Fc = F(C)
    Jc = JF(C)
    try:
        Y = np.linalg.inv(np.array([[float(Jc[i, j].mid()) for j in range(d)]
                                    for i in range(d)]))
    except np.linalg.LinAlgError:
        return False
    if not np.all(np.isfinite(Y)):
        return False
    Ym = arb_mat([[float(v) for v in row] for row in Y])
    R = arb_mat(d, d)
    for i in range(d):
        R[i, i] = 1
    R = R - Ym * JF(X)
    dX = arb_mat([[X[i] - C[i]] for i in range(d)])
    K = arb_mat([[v] for v in C]) - Ym * Fc + R * dX
    return all(K[i, 0].lower() > lo[i] and K[i, 0].upper() < hi[i] for i in range(d))


def _newton(F, JF, y0: np.ndarray, scale: np.ndarray, iterations: int = 40):
    y = y0.copy()
    for _ in range(iterations):
        pt = [arb(float(v)) for v in y]
        f = F(pt)
        J = JF(pt)
        d = y.size
        fv = np.array([float(f[i, 0].mid()) for i in range(d)])
        Jv = np.array([[float(J[i, j].mid()) for j in range(d)] for i in range(d)])
        try:
            step = np.linalg.solve(Jv, fv)
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(step)):
            return None
        y = y - step
        if np.all(np.abs(step) <= 1e-15 * np.maximum(scale, np.abs(y))):
            break
    return y


class _Mode:
    """The rest equations of one mode in q alone.

    With h(q) the integral term needed to rest at q (:meth:`LoopField.needed_integral`),
    G_i(q) = x̃_i on the still axes and G_i(q) = h_i(q) − σ_i S_i on the drifting ones; a
    zero of G is a rest when also |g| < τ̄ (then sat(τ) = g means τ = g), σ_i x̃_i > 0 on
    the drifting axes and |h_i| < S_i on the still ones."""

    def __init__(self, field: LoopField, drifting: dict[int, int]):
        self.field, self.n = field, field.n
        self.drifting = drifting
        self.still = tuple(i for i in range(self.n) if i not in drifting)
        self.S = [arb(repr(field.s_I_bound(i))) for i in range(self.n)]
        self.limits = [arb(repr(t)) for t in field.tau_max]

    def _G(self, h, xt) -> arb_mat:
        return arb_mat([[xt[i] if i not in self.drifting else
                         h[i, 0] - self.drifting[i] * self.S[i]] for i in range(self.n)])

    def F(self, q) -> arb_mat:
        h, _, xt, _ = self.field.needed_integral(q)
        if h is None:
            return arb_mat([[arb("0 +/- inf")] for _ in range(self.n)])
        return self._G(h, xt)

    def JF(self, q) -> arb_mat:
        return self._jacobian(q, self.field.needed_integral(q)[1])

    def _jacobian(self, q, dh) -> arb_mat:
        """∂G/∂q over the balls: J's rows on the still axes, ∂h/∂q's on the drifting ones."""
        n = self.n
        out = arb_mat(n, n)
        J = arb_mat(n, n, self.field._J(*q)) if self.still else None
        for i in range(n):
            for k in range(n):
                if i in self.drifting:
                    out[i, k] = arb("0 +/- inf") if dh is None else dh[i, k]
                else:
                    out[i, k] = J[i, k]
        return out

    def excluded(self, q) -> bool:
        """No rest of this mode in the box ``q``: gravity beyond the torque limit, x̃ not
        0 on a still axis or of the wrong side on a drifting one, the balance sat(τ) = g
        with s_I anywhere in its range excluding 0 (valid where Ĵ is singular too), or,
        where |g| < τ̄ on the whole box (so that a rest has τ = g), the needed integral
        term off its value or range, or the mean-value form of G excluding 0."""
        f = self.field
        xt = f.task_error(q)
        if any(not xt[i].contains(0) for i in self.still):
            return True
        if any((sgn * xt[i]).upper() <= 0 for i, sgn in self.drifting.items()):
            return True
        g = f._g(*q)
        if any(gj.abs_lower() > t for gj, t in zip(g, self.limits)):
            return True
        sI = [self.drifting[i] * self.S[i] if i in self.drifting else
              ball(-float(f.s_I_bound(i)), float(f.s_I_bound(i))) for i in range(self.n)]
        _, r, _ = f.rest_residual(q, sI)
        if any(not v.contains(0) for v in r):
            return True
        if not all(gj.abs_upper() < t for gj, t in zip(g, self.limits)):
            # a joint may hold gravity at its torque limit here (τ beyond τ̄, sat(τ) = g):
            # the tests below assume τ = g, so only the saturating residual decides
            return False
        if self.still and self._balance_has_no_integral_term(q):
            return True
        h, dh, _, _ = f.needed_integral(q)
        if h is None:
            return False
        for i in range(self.n):
            hi = h[i, 0]
            if i in self.drifting and not hi.contains(self.drifting[i] * self.S[i]):
                return True
            if i not in self.drifting and hi.abs_lower() > self.S[i]:
                return True
        c = [arb(b.mid()) for b in q]
        enclosure = self.F(c) + self._jacobian(q, dh) * arb_mat([[b - m] for b, m in zip(q, c)])
        return any(not enclosure[k, 0].contains(0) for k in range(self.n))

    def _balance_has_no_integral_term(self, q) -> bool:
        """τ − g = a(q) + B(q) u_N is linear in the still axes' integral term u_N; contract
        u_N ∈ [−S, S] row by row (interval Gauss-Seidel) and drop the box when nothing is
        left. Needs no inverse of Ĵ, so it decides boxes at Ĵ's singularities too."""
        f, n = self.field, self.n
        zero = [self.drifting[i] * self.S[i] if i in self.drifting else arb(0)
                for i in range(n)]
        _, a, _ = f.rest_residual(q, zero, saturate=False)
        B = -(arb_mat(n, n, f._Jh(*q)).transpose() * f.K_I)
        u = {i: ball(-float(f.s_I_bound(i)), float(f.s_I_bound(i))) for i in self.still}
        for _ in range(2):
            for j in range(n):
                for k in self.still:
                    bjk = B[j, k]
                    if bjk.contains(0):
                        continue
                    rest = a[j] + sum((B[j, m] * u[m] for m in self.still if m != k), arb(0))
                    new = -rest / bjk
                    if not new.is_finite():
                        continue
                    lo = max(float_lower(new), float_lower(u[k]))
                    hi = min(float_upper(new), float_upper(u[k]))
                    if not new.overlaps(u[k]) or lo > hi:
                        return True
                    u[k] = ball(lo, hi) if lo < hi else arb(lo)
        return False

    def valid(self, q) -> bool | None:
        """Over a Krawczyk box: is its zero a rest (True), not one (False), or undecided?"""
        f = self.field
        h, _, xt, g = f.needed_integral(q)
        if h is None:
            return None
        verdicts = [True if g[j, 0].abs_upper() < t else
                    False if g[j, 0].abs_lower() > t else None
                    for j, t in enumerate(self.limits)]
        for i in range(self.n):
            if i in self.drifting:
                v = self.drifting[i] * xt[i]
                verdicts.append(True if v.lower() > 0 else False if v.upper() <= 0 else None)
            else:
                verdicts.append(True if h[i, 0].abs_upper() < self.S[i] else
                                False if h[i, 0].abs_lower() > self.S[i] else None)
        if False in verdicts:
            return False
        return None if None in verdicts else True


def _solve(mode: _Mode, lo: np.ndarray, hi: np.ndarray, budget: int, search: RestSearch,
           seeds=()):
    """Branch and bound with Krawczyk isolation over [lo, hi]; the proved roots' boxes.
    ``seeds``: points to start Newton from before the search (known solutions are then
    isolated even when the budget runs out before the search reaches them)."""
    F, JF, excluded = mode.F, mode.JF, mode.excluded
    scale = hi - lo
    start = search.boxes
    roots: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []   # (root, lo, hi)
    for seed in seeds:
        y = _newton(F, JF, np.asarray(seed, float), scale)
        if y is None or not (np.all(y >= lo) and np.all(y <= hi)) or \
                any(np.all(y >= rlo) and np.all(y <= rhi) for _, rlo, rhi in roots):
            continue
        for r in KRAWCZYK_RADII:
            if krawczyk(F, JF, y - r * scale, y + r * scale):
                roots.append((y, y - r * scale, y + r * scale))
                break
    stack = [(lo.copy(), hi.copy(), 0)]
    while stack:
        blo, bhi, tried = stack.pop()
        if any(np.all(blo >= rlo) and np.all(bhi <= rhi) for _, rlo, rhi in roots):
            continue
        search.boxes += 1
        if search.boxes - start > budget:
            search.complete = False
            search.notes.append(f"the search of mode {_mode_name(mode.drifting)} ran out of "
                                f"boxes ({budget})")
            return roots
        balls = [ball(a, b) for a, b in zip(blo, bhi)]
        if excluded(balls):
            continue
        rel = (bhi - blo) / scale
        level = int(math.log(max(rel.max(), 1e-300)) / math.log(NEWTON_WIDTH))
        if level > tried:
            tried = level
            y = _newton(F, JF, (blo + bhi) / 2, scale)
            if y is not None and np.all(y >= lo - 1e-9 * scale) and np.all(y <= hi + 1e-9 * scale) \
                    and not any(np.all(y >= rlo) and np.all(y <= rhi) for _, rlo, rhi in roots):
                for r in KRAWCZYK_RADII:
                    klo, khi = y - r * scale, y + r * scale
                    if krawczyk(F, JF, klo, khi):
                        roots.append((y, klo, khi))
                        break
                if roots and np.all(blo >= roots[-1][1]) and np.all(bhi <= roots[-1][2]):
                    continue
        if rel.max() < MIN_WIDTH:
            c = (blo + bhi) / 2
            search.complete = False
            singular = mode.field.needed_integral([arb(float(v)) for v in c])[0] is None
            note = (f"a box around q = {np.round(c, 6).tolist()} could be neither excluded "
                    f"nor isolated (mode {_mode_name(mode.drifting)})"
                    + ("; Ĵ is singular there" if singular else ""))
            if note not in search.notes:
                search.notes.append(note)
            continue
        k = int(np.argmax(rel))
        mid = (blo[k] + bhi[k]) / 2
        left_hi, right_lo = bhi.copy(), blo.copy()
        left_hi[k], right_lo[k] = mid, mid
        stack.append((right_lo, bhi, tried))
        stack.append((blo, left_hi, tried))
    return roots


def _mode_name(drifting: dict[int, int]) -> str:
    if not drifting:
        return "x̃ = 0"
    return ", ".join(f"drift {'+' if s > 0 else '−'} on axis {i + 1}"
                     for i, s in sorted(drifting.items()))


def _tight(F, JF, y: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The smallest Krawczyk box about ``y`` inside the uniqueness box [lo, hi] (the root
    is unique in [lo, hi], so a smaller box that holds a zero holds that one)."""
    scale = np.maximum(np.abs(y), 1.0)
    for r in (1e-13, 1e-11, 1e-9, 1e-7, 1e-5):
        klo, khi = np.maximum(y - r * scale, lo), np.minimum(y + r * scale, hi)
        if krawczyk(F, JF, klo, khi):
            return klo, khi
    return lo, hi


def _modes(field: LoopField):
    """Every assignment of still / +drift / −drift to the axes (drift only where s_I is
    bounded); the all-still mode first."""
    choices = [(0, 1, -1) if math.isfinite(field.s_I_bound(i)) else (0,)
               for i in range(field.n)]
    for combo in itertools.product(*choices):
        yield {i: c for i, c in enumerate(combo) if c != 0}


def find_resting_points(field: LoopField, joint_lo, joint_hi, budget: int) -> RestSearch:
    """Every resting point of the nominal loop in the joint box, each isolated, and whether
    the search proved there is no other (``complete``); ``budget`` boxes per mode. The
    inverse-kinematics solutions of x_d (and their 2π copies in the box) seed the mode
    x̃ = 0."""
    lo, hi = np.asarray(joint_lo, float), np.asarray(joint_hi, float)
    search = RestSearch()
    for drifting in _modes(field):
        mode = _Mode(field, drifting)
        before = search.boxes
        seeds = () if drifting else _ik_seeds(field, lo, hi)
        for y, ulo, uhi in _solve(mode, lo, hi, budget, search, seeds):
            klo, khi = _tight(mode.F, mode.JF, y, ulo, uhi)
            q = [ball(a, b) for a, b in zip(klo, khi)]
            ok = mode.valid(q)
            where = np.round(y, 6).tolist()
            if ok is False:
                continue
            if ok is None:
                search.complete = False
                search.notes.append(f"a solution of the rest equations ({_mode_name(drifting)})"
                                    f" at q = {where} could not be confirmed as a rest "
                                    f"(torque limit, drift side or the range of s_I)")
                continue
            search.rests.append(_rest(field, mode, y, q))
        search.per_mode[_mode_name(drifting)] = search.boxes - before
    return search


def _ik_seeds(field: LoopField, lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    out = []
    for z in field.model.inverse_kinematics([float(v.mid()) for v in field.x_d]):
        z = np.asarray(z, float)
        for ks in itertools.product(*[range(math.floor((lo[i] - z[i]) / (2 * math.pi)),
                                            math.ceil((hi[i] - z[i]) / (2 * math.pi)) + 1)
                                      for i in range(z.size)]):
            zz = z + 2 * math.pi * np.asarray(ks)
            if np.all(zz >= lo) and np.all(zz <= hi):
                out.append(zz)
    return out


def _rest(field: LoopField, mode: _Mode, y: np.ndarray, q) -> Rest:
    h, _, xt, g = field.needed_integral(q)
    sI = tuple(mode.drifting[i] * mode.S[i] if i in mode.drifting else h[i, 0]
               for i in range(field.n))
    return Rest(drifting=dict(mode.drifting), q=np.asarray(y, float), q_balls=tuple(q),
                s_I=sI, tau=tuple(g[j, 0] for j in range(field.n)), x_error=tuple(xt))


def in_region(region: Region, q_balls) -> bool | None:
    """Whether the enclosure of q lies in Ω (True), outside it (False) or on its boundary."""
    lo = np.array([float(b.lower()) for b in q_balls])
    hi = np.array([float(b.upper()) for b in q_balls])
    cls = region.classify(Box(lo, hi))
    return True if cls is Classification.INSIDE else \
        False if cls is Classification.OUTSIDE else None
