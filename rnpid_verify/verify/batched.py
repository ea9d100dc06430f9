"""Rigorous bounds of ``sup lambda_max(S)`` over many boxes in one call, in float intervals.

:class:`BatchedBound` computes, for N boxes at once, the bound that
:meth:`~.enclosure.SymmetricMatrixFunction.lambda_max_upper` computes for one: the smaller of
the naive bound of the interval matrix ``S(box)`` and the second-order Taylor form about the
box centre. The arithmetic is :class:`~.interval.Interval` (outward-rounded IEEE doubles,
see that module for the proof that each operation encloses the exact one), vectorised over
the boxes with NumPy, instead of one ``arb`` ball operation at a time in Python. The
formulas are compiled from the SymPy matrix by
:func:`~rnpid_verify.derivations.codegen.to_intervals`, never retyped.

:func:`lambda_max_upper_batch` bounds ``lambda_max`` of a batch of symmetric interval
matrices: a closed form for n <= 2, and for n > 2 a float ``eigvalsh`` guess ``t`` proved by
an interval LDL^T of ``t I - A`` (all pivots > 0 proves ``lambda_max < t`` for every member),
else the Gershgorin bound. Any NaN or infinite end point gives ``+inf``: a finite bound never
comes from an unknown value. A norm embedding ``[[0, B], [B^T, 0]]`` (how every spectral norm
of the certificate is posed) is bounded through ``sigma_max(B)^2 = lambda_max(B^T B)``, a 2x2
closed form for a 2x2 ``B``.

:func:`maximize_batched` is the best-first search of :func:`.branch_and_bound.maximize` that
bounds the children of up to ``batch`` boxes per call.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np
import sympy as sp

from ..derivations.codegen import to_intervals
from .boxes import Box, Classification, Region
from .branch_and_bound import (
    _CENTRE_BATCH,
    _MIN_REL_WIDTH,
    LambdaMaxRefiner,
    SupResult,
    _check_symbols,
    _close,
    _finish,
    _safe_bound,
    _safe_values,
    _start,
)
from .enclosure import _MAX_TAYLOR_VERTICES, _NON_SMOOTH, SymmetricMatrixFunction
from .interval import Interval
from .rigorous_linalg import _SLACK_GROWTH, _SLACK_RADIUS, _SLACK_TRIES, _SLACK_ULPS

__all__ = ["BatchedBound", "lambda_max_upper_batch", "maximize_batched",
           "sup_lambda_max_batched"]

_EPS = float(np.finfo(float).eps)
# Boxes bounded per call by default in maximize_batched: large enough that NumPy's per-call
# overhead is spread thin, small enough that best-first order is kept (bench_enclosure.py).
_DEFAULT_BATCH = 64


def _up(x):
    return np.nextafter(x, np.inf)


def _tri_index(n: int) -> np.ndarray:
    """``index[i, j]`` of entry (max(i,j), min(i,j)) in the row-major lower triangle."""
    tri = [(i, j) for i in range(n) for j in range(i + 1)]
    pos = {p: k for k, p in enumerate(tri)}
    return np.array([[pos[(max(i, j), min(i, j))] for j in range(n)] for i in range(n)])


def _ends(tri: Sequence[Interval]) -> tuple[np.ndarray, np.ndarray]:
    """End points of a list of broadcastable Interval arrays, stacked: two (m, B) arrays."""
    shape = np.broadcast_shapes(*(np.shape(x) for t in tri for x in (t.lo, t.hi)))
    lo = np.stack([np.broadcast_to(t.lo, shape) for t in tri])
    hi = np.stack([np.broadcast_to(t.hi, shape) for t in tri])
    return lo, hi


def _abs_upper(x: Interval) -> np.ndarray:
    return np.maximum(np.abs(x.lo), np.abs(x.hi))


def _gershgorin_upper(lo: np.ndarray, hi: np.ndarray, n: int) -> np.ndarray:
    """``max_i (a_ii + sum_{j != i} |a_ij|)`` over every member, rounded up; (m, B) ends."""
    idx = _tri_index(n)
    amax = np.maximum(np.abs(lo), np.abs(hi))
    best = None
    for i in range(n):
        r = hi[idx[i, i]]
        for j in range(n):
            if j != i:
                r = _up(r + amax[idx[i, j]])
        best = r if best is None else np.maximum(best, r)
    return best


def _proves_below(tri: Sequence[Interval], t: np.ndarray, n: int) -> np.ndarray:
    """Whether ``t I - A`` is proven positive definite for every member (then
    ``lambda_max(A) < t``), by interval LDL^T without pivoting: each interval holds the
    corresponding Schur complement entry of every member, so pivots with lower ends > 0
    prove every member's pivots positive (the scheme of :func:`.rigorous_linalg.ldl_pivots`).
    """
    idx = _tri_index(n)
    T = Interval(t)
    S = [[(T - tri[idx[i, k]]) if i == k else -tri[idx[i, k]] for k in range(i + 1)]
         for i in range(n)]
    ok = np.ones(np.shape(t), dtype=bool)
    for j in range(n):
        d = S[j][j]
        ok &= d.lo > 0
        if j == n - 1 or not ok.any():
            break
        inv = d.recip()
        for i in range(j + 1, n):
            sij = S[i][j]
            S[i][i] = S[i][i] - sij.sq() * inv
            f = sij * inv
            for k in range(j + 1, i):
                S[i][k] = S[i][k] - f * S[k][j]
    return ok


def _lambda_max_ldl(tri: list[Interval], lo: np.ndarray, hi: np.ndarray,
                    n: int) -> np.ndarray:
    """n > 2: the smallest proven ``t = lambda_max(mid) + ||rad||_F + slack`` (slack growing
    geometrically, as :func:`.rigorous_linalg.lambda_max_upper_sym`), else Gershgorin."""
    idx = _tri_index(n)
    mid = (0.5 * lo + 0.5 * hi)[idx]          # (n, n, B); only a guess: rigour is the LDL^T
    rad = (0.5 * hi - 0.5 * lo)[idx]
    ev = np.linalg.eigvalsh(np.moveaxis(mid, -1, 0))
    lam = ev[:, -1]
    rnorm = np.sqrt(np.sum(rad * rad, axis=(0, 1)))
    scale = np.maximum(np.abs(ev[:, 0]), np.abs(ev[:, -1])) + rnorm
    slack = np.maximum(_SLACK_ULPS * n * _EPS * scale + _SLACK_RADIUS * rnorm,
                       np.finfo(float).tiny)
    best = _gershgorin_upper(lo, hi, n)
    todo = np.ones(lam.shape, dtype=bool)
    for _ in range(_SLACK_TRIES):
        t = lam + rnorm + slack
        todo &= np.isfinite(t) & (t < best)
        if not todo.any():
            break
        rows = np.flatnonzero(todo)
        ok = _proves_below([x[rows] for x in tri], t[rows], n)
        best[rows[ok]] = t[rows[ok]]
        todo[rows[ok]] = False
        slack = slack * _SLACK_GROWTH
    return best


def lambda_max_upper_batch(tri: Sequence[Interval], n: int) -> np.ndarray:
    """Rigorous upper bounds of ``lambda_max`` of a batch of symmetric interval matrices.

    Parameters
    ----------
    tri : sequence of Interval
        The ``n(n+1)/2`` entries of the lower triangle in row-major order ((0,0), (1,0),
        (1,1), (2,0), ...), each an Interval array of one broadcast shape (B,) (or scalar).
    n : int
        Matrix size.

    Returns
    -------
    ndarray, shape (B,)
        ``t_b >= lambda_max(A)`` for every symmetric ``A`` whose entries lie in the
        intervals of matrix b; ``+inf`` where an end point is NaN or infinite.

    Notes
    -----
    n = 1: the upper end. n = 2: ``(a+c)/2 + sqrt(((a-c)/2)^2 + b^2)`` evaluated in interval
    arithmetic, which holds the eigenvalue of every member by inclusion isotonicity. n > 2:
    a float guess (``eigvalsh`` of the midpoints plus the Frobenius norm of the radii, which
    bounds the members by Weyl's inequality, plus a rounding slack) proved by interval LDL^T
    of ``t I - A``, retried with a growing slack; the Gershgorin bound (rounded up) is
    always valid and taken where it is smaller or nothing is proved.
    """
    tri = list(tri)
    if len(tri) != n * (n + 1) // 2:
        raise ValueError(f"lambda_max_upper_batch: {len(tri)} entries for n = {n}")
    with np.errstate(all="ignore"):
        lo, hi = _ends(tri)
        out = np.full(lo.shape[1:], np.inf)
        finite = np.all(np.isfinite(lo) & np.isfinite(hi), axis=0)
        if not finite.any():
            return out
        lo, hi = lo[:, finite], hi[:, finite]
        sub = [Interval(lo[k], hi[k]) for k in range(len(tri))]
        if n == 1:
            res = sub[0].hi
        elif n == 2:
            a, b, c = sub
            half = Interval(0.5)
            res = ((a + c) * half + (((a - c) * half).sq() + b.sq()).sqrt()).hi
        else:
            res = _lambda_max_ldl(sub, lo, hi, n)
        out[finite] = np.where(np.isfinite(res), res, np.inf)
    return out


def _embedding_blocks(entries: Sequence[sp.Expr], n: int) -> int | None:
    """The size r of the leading zero block if the lower triangle ``entries`` (row-major) is
    that of ``[[0_r, B], [B^T, 0_(n-r)]]`` (both diagonal blocks identically zero), else
    None."""
    idx = _tri_index(n)
    for r in range(1, n):
        if all(entries[idx[i, j]] == 0 for i in range(n) for j in range(i + 1)
               if (i < r) == (j < r)):
            return r
    return None


def _embedding_lambda_max(tri: Sequence[Interval], n: int, r: int) -> np.ndarray:
    """Rigorous ``lambda_max`` of a batch of interval matrices ``[[0_r, B], [B^T, 0]]``.

    Every member's eigenvalues are ``±`` the singular values of its ``B_m`` (and zeros), so
    ``lambda_max = sigma_max(B_m) = sqrt(lambda_max(G_m))`` with ``G_m`` the smaller of
    ``B_m^T B_m`` and ``B_m B_m^T``. ``G_m`` lies in the interval matrix ``[G]`` computed from
    ``[B]`` (sharp squares on the diagonal), so the bound of :func:`lambda_max_upper_batch`
    on ``[G]`` (a closed form when ``B`` has two columns or rows), square-rooted upwards,
    bounds every member.
    """
    idx = _tri_index(n)
    c = n - r
    # B[a][b] = S[a, r + b], stored in the lower triangle at (r + b, a).
    B = [[tri[idx[r + b, a]] for b in range(c)] for a in range(r)]
    if c > r:
        B = [list(col) for col in zip(*B)]     # work with the transpose: G = B B^T
    rows, g = len(B), len(B[0])
    G = []
    for i in range(g):
        for j in range(i + 1):
            acc = None
            for a in range(rows):
                term = B[a][i].sq() if i == j else B[a][i] * B[a][j]
                acc = term if acc is None else acc + term
            G.append(acc)
    lam = lambda_max_upper_batch(G, g)
    with np.errstate(invalid="ignore"):
        out = _up(np.sqrt(np.maximum(lam, 0.0)))
    return np.where(np.isfinite(out), out, np.inf)


def _norm_upper_batch(tri: Sequence[Interval], n: int) -> np.ndarray:
    """``||A||_2`` of every symmetric member, by ``min(Frobenius, max row sum)`` of the
    entrywise absolute upper bounds, rounded up; ``+inf`` where an end point is not finite."""
    idx = _tri_index(n)
    lo, hi = _ends(tri)
    finite = np.all(np.isfinite(lo) & np.isfinite(hi), axis=0)
    amax = np.maximum(np.abs(lo), np.abs(hi))
    frob = np.zeros(lo.shape[1:])
    rows = None
    for i in range(n):
        r = np.zeros(lo.shape[1:])
        for j in range(n):
            a = amax[idx[i, j]]
            frob = _up(frob + _up(a * a))
            r = _up(r + a)
        rows = r if rows is None else np.maximum(rows, r)
    out = np.minimum(_up(np.sqrt(frob)), rows)
    return np.where(finite & np.isfinite(out), out, np.inf)


def _add_up(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a + b`` rounded up; ``+inf`` unless both are finite."""
    s = _up(a + b)
    return np.where(np.isfinite(a) & np.isfinite(b) & np.isfinite(s), s, np.inf)


class BatchedBound:
    """Upper bounds of ``sup lambda_max(S)`` (and lower bounds of ``inf lambda_min(S)``) over
    many boxes per call; the mathematics of
    :meth:`~.enclosure.SymmetricMatrixFunction.lambda_max_upper` without its ``region``.

    Parameters
    ----------
    fn : SymmetricMatrixFunction
        The function; its SymPy matrix is differentiated twice here (once, at construction)
        and compiled with :func:`~rnpid_verify.derivations.codegen.to_intervals`.

    Raises
    ------
    ValueError
        If an entry uses a function with no interval enclosure (see ``to_intervals``).

    Notes
    -----
    Entries that are identically zero, and zero derivatives, are not evaluated. Entries
    with a non-smooth function (Abs, ...) get only the naive bound, as in ``fn``. When both
    diagonal blocks of ``S`` are identically zero (a :func:`~.enclosure.norm_embedding`),
    every ``lambda_max`` is bounded by :func:`_embedding_lambda_max`.
    """

    def __init__(self, fn: SymmetricMatrixFunction):
        S, syms = fn.matrix, tuple(fn.symbols)
        n, d = S.rows, len(syms)
        self._n, self._d = n, d
        entries = [S[i, j] for i in range(n) for j in range(i + 1)]
        self._m = m = len(entries)
        self._taylor = not any(e.has(*_NON_SMOOTH) for e in entries)
        self._pairs = [(j, k) for j in range(d) for k in range(j, d)]
        # Only the non-zero formulas are compiled: the entries, the gradient entries
        # (k, e) = dS_e/dz_k at the centre and the Hessian entries (p, e) over the box, p
        # indexing the pairs j <= k.
        self._nz_entries = [e for e in range(m) if entries[e] != 0]
        self._values = to_intervals(syms, [entries[e] for e in self._nz_entries])
        if self._taylor:
            grads = [[sp.diff(x, z) for x in entries] for z in syms]
            hess = [[sp.diff(grads[j][e], syms[k]) for e in range(m)] for j, k in self._pairs]
            self._nz_grad = [(k, e) for k in range(d) for e in range(m) if grads[k][e] != 0]
            self._nz_hess = [(p, e) for p in range(len(self._pairs)) for e in range(m)
                             if hess[p][e] != 0]
            self._at_point = to_intervals(
                syms, [entries[e] for e in self._nz_entries]
                + [grads[k][e] for k, e in self._nz_grad])
            self._at_box = to_intervals(
                syms, [entries[e] for e in self._nz_entries]
                + [hess[p][e] for p, e in self._nz_hess])
        self._embedding = _embedding_blocks(entries, n)
        V = 2**d
        self._choices = (np.array(list(itertools.product((0, 1), repeat=d)), dtype=bool)
                         if V <= _MAX_TAYLOR_VERTICES else None)

    @property
    def size(self) -> int:
        """Matrix size n."""
        return self._n

    @property
    def dim(self) -> int:
        """Number of variables d."""
        return self._d

    # ------------------------------------------------------------------ helpers
    def _lambda_max(self, tri: Sequence[Interval]) -> np.ndarray:
        """:func:`lambda_max_upper_batch`, or for a norm embedding ``[[0, B], [B^T, 0]]``
        (detected at construction) the same bound through ``sigma_max(B)``."""
        if self._embedding is None:
            return lambda_max_upper_batch(tri, self._n)
        return _embedding_lambda_max(tri, self._n, self._embedding)

    def _scatter(self, vals: Sequence[Interval], sign: int) -> list[Interval]:
        """The m lower-triangle entries from the values of the non-zero ones (times sign)."""
        out = [Interval(0.0)] * self._m
        for e, v in zip(self._nz_entries, vals):
            out[e] = -v if sign < 0 else v
        return out

    def _bound(self, lo: np.ndarray, hi: np.ndarray, sign: int) -> np.ndarray:
        n, m, d = self._n, self._m, self._d
        X = [Interval(lo[:, k], hi[:, k]) for k in range(d)]
        k_nz = len(self._nz_entries)
        if not self._taylor:
            return self._lambda_max(self._scatter(self._values(*X), sign))
        at_box = self._at_box(*X)
        naive = self._lambda_max(self._scatter(at_box[:k_nz], sign))
        # Taylor form about the float point c (not necessarily the exact centre: the offsets
        # [lower - c, upper - c] are enclosed in interval arithmetic).
        c = np.clip(lo + 0.5 * (hi - lo), lo, hi)
        C = [Interval(c[:, k]) for k in range(d)]
        at_c = self._at_point(*C)
        s_c = self._scatter(at_c[:k_nz], sign)
        grad: list[list[Interval | None]] = [[None] * m for _ in range(d)]
        for (k, e), v in zip(self._nz_grad, at_c[k_nz:]):
            grad[k][e] = -v if sign < 0 else v
        d_lo = [Interval(lo[:, k]) - C[k] for k in range(d)]
        d_hi = [Interval(hi[:, k]) - C[k] for k in range(d)]
        d_all = [Interval(a.lo, b.hi) for a, b in zip(d_lo, d_hi)]
        # Remainder R2 = 1/2 sum_jk H_jk(xi) delta_j delta_k, entrywise over the box.
        weights = []
        for j, k in self._pairs:
            if j == k:
                top = np.maximum(_abs_upper(d_lo[j]), _abs_upper(d_hi[j]))
                weights.append(Interval(0.0, _up(_up(top * top) * 0.5)))
            else:
                weights.append(d_all[j] * d_all[k])
        rem: list[Interval] = [Interval(0.0)] * m
        for (p, e), h in zip(self._nz_hess, at_box[k_nz:]):
            rem[e] = rem[e] + (-h if sign < 0 else h) * weights[p]
        rem_bound = _norm_upper_batch(rem, n)
        # Affine part: lambda_max is convex in the matrix, so over the box of delta its
        # maximum is at one of the 2^d vertices; all vertices of all boxes in one batch.
        N = lo.shape[0]
        if self._choices is not None:
            ch = self._choices[:, :, None]                        # (V, d, 1)
            deltas = [Interval(np.where(ch[:, k], d_hi[k].lo, d_lo[k].lo),
                               np.where(ch[:, k], d_hi[k].hi, d_lo[k].hi)) for k in range(d)]
            ent = []
            for e in range(m):
                x = s_c[e]
                for k in range(d):
                    if grad[k][e] is not None:
                        x = x + grad[k][e] * deltas[k]
                ent.append(x)
            V = self._choices.shape[0]
            flat = [Interval(*(np.broadcast_to(a, (V, N)).reshape(-1) for a in (x.lo, x.hi)))
                    for x in ent]
            lin = self._lambda_max(flat).reshape(V, N).max(axis=0)
        else:  # first-order Weyl bound of the linear part
            lin = self._lambda_max(s_c)
            for k in range(d):
                gk = [Interval(0.0) if g is None else g * d_all[k] for g in grad[k]]
                lin = _add_up(lin, _norm_upper_batch(gk, n))
        taylor = _add_up(lin, rem_bound)
        return np.where(np.isfinite(taylor), np.minimum(naive, taylor), naive)

    def _checked(self, lower, upper, sign: int) -> np.ndarray:
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        if lower.ndim != 2 or lower.shape != upper.shape or lower.shape[1] != self._d:
            raise ValueError(f"BatchedBound: lower and upper must both have shape (N, "
                             f"{self._d}), got {lower.shape} and {upper.shape}")
        if np.any(lower > upper):
            raise ValueError("BatchedBound: lower must be <= upper in every box")
        out = np.full(lower.shape[0], np.inf)
        good = np.all(np.isfinite(lower) & np.isfinite(upper), axis=1)
        if good.any():
            with np.errstate(all="ignore"):
                b = self._bound(lower[good], upper[good], sign)
            out[good] = np.where(np.isfinite(b), b, np.inf)
        return out

    # ------------------------------------------------------------------ bounds
    def lambda_max_upper(self, lower, upper) -> np.ndarray:
        """Rigorous upper bounds of ``sup_{z in box_i} lambda_max(S(z))`` for N boxes.

        Parameters
        ----------
        lower, upper : array_like, shape (N, d)
            The boxes ``[lower_i, upper_i]`` (``lower <= upper``; a row with a NaN or
            infinite end point gets ``+inf``).

        Returns
        -------
        ndarray, shape (N,)
            For each box the smaller of (a) the naive bound,
            :func:`lambda_max_upper_batch` of the interval matrix ``S(box)``, and (b) the
            second-order Taylor form about the float point ``c`` near the centre::

                max_{delta in vertices} lambda_max(S(c) + sum_k dS/dz_k(c) delta_k)
                    + ||R2||,   R2 = 1/2 sum_jk d2S/dz_j dz_k(box) delta_j delta_k

            as in :meth:`SymmetricMatrixFunction.lambda_max_upper` (whose notes give the
            proof: entrywise Taylor with Lagrange remainder, convexity of ``lambda_max``,
            Weyl's inequality), in outward-rounded interval arithmetic. ``+inf`` where no
            finite bound is found (a pole, an overflow, a NaN). The region's constraints
            are not used: the bound is over the whole box.

        Raises
        ------
        ValueError
            If the shapes are wrong or some ``lower > upper``.
        """
        return self._checked(lower, upper, 1)

    def lambda_min_lower(self, lower, upper) -> np.ndarray:
        """Rigorous lower bounds of ``inf_{z in box_i} lambda_min(S(z))`` for N boxes (the
        same two forms applied to ``-S``); ``-inf`` where no finite bound is found."""
        return -self._checked(lower, upper, -1)


# ---------------------------------------------------------------------- branch and bound
def _safe_batch(bound: Callable[[np.ndarray, np.ndarray], np.ndarray], lower: np.ndarray,
                upper: np.ndarray) -> np.ndarray:
    """``bound(lower, upper)`` with every non-finite value (or a failure) read as ``inf``:
    the batched counterpart of :func:`.branch_and_bound._safe_bound`."""
    try:
        with np.errstate(all="ignore"):
            u = np.asarray(bound(lower, upper), dtype=float).reshape(-1)
    except ArithmeticError:
        return np.full(lower.shape[0], np.inf)
    if u.shape[0] != lower.shape[0]:
        raise ValueError(f"batch bound returned {u.shape[0]} numbers for {lower.shape[0]} "
                         "boxes")
    return np.where(np.isfinite(u), u, np.inf)


def maximize_batched(batch_upper_bound: Callable[[np.ndarray, np.ndarray], np.ndarray],
                     values: Callable[[np.ndarray], np.ndarray],
                     region: Region, *, batch: int = _DEFAULT_BATCH,
                     rel_tol: float = 1e-3, abs_tol: float = 1e-12, box_budget: int = 20000,
                     samples: int = 4096,
                     local_refine: Callable[[np.ndarray], np.ndarray] | None = None,
                     point_lower: Callable[[np.ndarray], float] | None = None,
                     boundary_upper_bound: Callable[[Box], float] | None = None,
                     seed: int = 0, min_rel_width: float = _MIN_REL_WIDTH) -> SupResult:
    """Rigorous best-first branch and bound for ``sup_{z in region} f(z)`` that bounds the
    children of up to ``batch`` boxes in one call.

    Parameters
    ----------
    batch_upper_bound : callable (lower (N, d), upper (N, d)) -> (N,) ndarray
        Rigorous upper bounds of ``f`` over N boxes (e.g.
        :meth:`BatchedBound.lambda_max_upper`); non-finite values mean no bound.
    values, region, rel_tol, abs_tol, box_budget, samples, local_refine, point_lower, seed,
    min_rel_width
        As in :func:`.branch_and_bound.maximize`.
    batch : int
        At most this many open boxes are split per iteration: the best ones, as long as
        their bounds still keep the gap above the tolerance.
    boundary_upper_bound : callable Box -> float, optional
        Bound used, one box at a time, on boxes classified ``BOUNDARY`` (e.g.
        ``lambda b: fn.lambda_max_upper(b, region)``); without it they get the batched bound
        of the whole box, which bounds a superset and stays sound.

    Returns
    -------
    SupResult
        As :func:`.branch_and_bound.maximize`: ``upper`` the largest bound of the open
        boxes when the search stops (rigorous), ``lower``/``witness`` the best point found.

    Notes
    -----
    The stopping rules are those of ``maximize``: the gap test on the largest open bound
    before each iteration, the box budget (an iteration splits at most as many boxes as
    the remaining budget allows, and at least one), and a largest box too small to split.
    A child's bound is capped by its parent's. Popping several boxes changes only the order
    of the work, never what is proved.
    """
    if not (rel_tol >= 0 and abs_tol >= 0):
        raise ValueError("maximize_batched: rel_tol and abs_tol must be >= 0")
    if int(box_budget) < 1 or int(samples) < 0 or int(batch) < 1:
        raise ValueError("maximize_batched: box_budget and batch must be >= 1 and "
                         "samples >= 0")
    box0 = region.box
    best, refine = _start(values, region, samples, seed, local_refine)

    scale = np.where(box0.widths > 0, box0.widths, 1.0)
    cls0 = region.classify(box0)
    if cls0 is Classification.OUTSIDE:
        return SupResult(upper=-math.inf, lower=-math.inf, witness=None, boxes=0, gap=0.0,
                         converged=True, message="the region is empty (proven)")
    linear = region.has_linear_constraints
    if cls0 is Classification.BOUNDARY and boundary_upper_bound is not None:
        root = _safe_bound(boundary_upper_bound, box0)
    else:
        root = float(_safe_batch(batch_upper_bound, box0.lower[None, :],
                                 box0.upper[None, :])[0])
    heap: list[tuple[float, int, Box, Classification]] = [(-root, 0, box0, cls0)]
    boxes, counter = 1, 1
    pending: list[np.ndarray] = []

    def flush() -> None:
        if pending:
            P = np.array(pending)
            pending.clear()
            P = P[region.feasible_mask(P)]
            if P.shape[0]:
                best.offer(P, _safe_values(values, P))

    def push(bound: float, child: Box, ccls: Classification) -> None:
        nonlocal boxes, counter
        heapq.heappush(heap, (-bound, counter, child, ccls))
        boxes += 1
        counter += 1
        pending.append(child.mid)

    message = ""
    while True:
        if not heap:
            message = "every box was proven outside the region"
            break
        top = -heap[0][0]
        if _close(top, best.value, rel_tol, abs_tol):
            message = "converged"
            break
        if boxes >= box_budget:
            flush()
            message = ("converged" if _close(top, best.value, rel_tol, abs_tol)
                       else f"box budget ({box_budget}) spent")
            break
        take = max(1, min(int(batch), (box_budget - boxes + 1) // 2))
        popped: list[tuple[float, Box, Classification, tuple[Box, Box]]] = []
        too_small = False
        while heap and len(popped) < take:
            bound = -heap[0][0]
            if popped and _close(bound, best.value, rel_tol, abs_tol):
                break  # the rest no longer keeps the gap open
            _, _, box, cls = heapq.heappop(heap)
            children = box.split(scale)
            if (np.max(box.widths / scale) <= min_rel_width
                    or any(np.array_equal(c.widths, box.widths) for c in children)):
                heapq.heappush(heap, (-bound, counter, box, cls))
                counter += 1
                too_small = not popped
                break
            popped.append((bound, box, cls, children))
        if too_small:
            message = "a box too small to split still holds the largest bound"
            break
        to_batch: list[tuple[Box, Classification, float]] = []
        for parent_bound, _, cls, children in popped:
            for child in children:
                ccls = cls if cls is Classification.INSIDE else region.classify(child)
                if ccls is Classification.OUTSIDE:
                    continue
                if ccls is Classification.BOUNDARY:
                    if linear:
                        piece = region.linear_piece(child)
                        if piece is None:
                            continue
                        child = piece.box
                        pending.extend(piece.vertex_points())
                    if boundary_upper_bound is not None:
                        push(min(_safe_bound(boundary_upper_bound, child), parent_bound),
                             child, ccls)
                        continue
                to_batch.append((child, ccls, parent_bound))
        if to_batch:
            L = np.array([c.lower for c, _, _ in to_batch])
            U = np.array([c.upper for c, _, _ in to_batch])
            for (child, ccls, parent_bound), u in zip(to_batch,
                                                      _safe_batch(batch_upper_bound, L, U)):
                push(min(float(u), parent_bound), child, ccls)  # the parent's bound covers it
        if len(pending) >= _CENTRE_BATCH:
            flush()

    flush()
    refine()
    upper = -heap[0][0] if heap else -math.inf
    return _finish(upper, bool(heap), best, point_lower, boxes, message, rel_tol, abs_tol)


def sup_lambda_max_batched(fn: SymmetricMatrixFunction, region: Region, *,
                           bound: BatchedBound | None = None, local: bool = True,
                           **kwargs) -> SupResult:
    """:func:`.branch_and_bound.sup_lambda_max` with :func:`maximize_batched`: the batched
    bound on boxes inside the region, ``fn.lambda_max_upper(box, region)`` on boundary boxes,
    IPOPT refinement (``local=True``) and a rigorous lower bound at the witness. ``bound``
    reuses a compiled :class:`BatchedBound` of ``fn``; other keywords go to
    :func:`maximize_batched`."""
    _check_symbols(fn.symbols, region)
    bound = BatchedBound(fn) if bound is None else bound
    refine = LambdaMaxRefiner(fn.casadi, region, sense="max") if local else None
    return maximize_batched(bound.lambda_max_upper, fn.lambda_max_values, region,
                            local_refine=refine,
                            point_lower=lambda z: fn.lambda_max_at(z).lower,
                            boundary_upper_bound=lambda b: fn.lambda_max_upper(b, region),
                            **kwargs)
