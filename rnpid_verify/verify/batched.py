"""Rigorous bounds of ``sup lambda_max(S)`` over many boxes in one call, in float intervals.

:class:`BatchedBound` computes, for N boxes at once, the bound that
:meth:`~.enclosure.SymmetricMatrixFunction.lambda_max_bound` computes for one: the smaller of
the naive bound of the interval matrix ``S(box)`` and the second-order Taylor form about the
box centre, over the box or over the polytope a region's linear constraints leave of it,
with the axis whose bisection cuts the Taylor remainder most. The arithmetic is
:class:`~.interval.Interval` (outward-rounded IEEE doubles, see that module for the proof
that each operation encloses the exact one; only functions with proved enclosures are
accepted, sin and cos among them), vectorised over the boxes with NumPy, instead of one
``arb`` ball operation at a time in Python. The formulas are the function's own entries and
derivatives, compiled by :func:`~rnpid_verify.derivations.codegen.to_intervals`, never
retyped. The branch and bound (:func:`.branch_and_bound.maximize`) bounds the children of
many boxes per call with it (``SymmetricMatrixFunction.batched``).

:func:`lambda_max_upper_batch` bounds ``lambda_max`` of a batch of symmetric interval
matrices: a closed form for n <= 2, and for n > 2 a float ``eigvalsh`` guess ``t`` proved by
an interval LDL^T of ``t I - A`` (all pivots > 0 proves ``lambda_max < t`` for every member),
else the Gershgorin bound. Any NaN or infinite end point gives ``+inf``: a finite bound never
comes from an unknown value. A norm embedding ``[[0, B], [B^T, 0]]`` (how every spectral norm
of the certificate is posed) is bounded through ``sigma_max(B)^2 = lambda_max(B^T B)``, a 2x2
closed form for a 2x2 ``B``.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import sympy as sp

from ..derivations.codegen import to_intervals
from .boxes import Box, LinearPiece
from .enclosure import _MAX_TAYLOR_VERTICES, BoxBound, SymmetricMatrixFunction
from .interval import Interval
from .rigorous_linalg import _SLACK_GROWTH, _SLACK_RADIUS, _SLACK_TRIES, _SLACK_ULPS

__all__ = ["BatchedBound", "lambda_max_upper_batch"]

_EPS = float(np.finfo(float).eps)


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
    many boxes per call: the mathematics of
    :meth:`~.enclosure.SymmetricMatrixFunction.lambda_max_bound`, polytopes of a region's
    linear constraints included, in float intervals.

    Parameters
    ----------
    fn : SymmetricMatrixFunction
        The function; its entries and their derivatives (:attr:`~.enclosure.
        SymmetricMatrixFunction.derivatives`) are compiled with
        :func:`~rnpid_verify.derivations.codegen.to_intervals` (``proved=True``).

    Raises
    ------
    ValueError
        If an entry uses a function whose interval enclosure is not proved (``exp``,
        ``tanh``, a fractional power, ...; see :mod:`.interval`): a certificate does not
        rest on libm's documented accuracy.

    Notes
    -----
    Entries that are identically zero, and zero derivatives, are not evaluated. Entries
    with a non-smooth function (Abs, ...) get only the naive bound, as in ``fn``. When both
    diagonal blocks of ``S`` are identically zero (a :func:`~.enclosure.norm_embedding`),
    every ``lambda_max`` is bounded by :func:`_embedding_lambda_max`.
    """

    def __init__(self, fn: SymmetricMatrixFunction):
        syms, params = tuple(fn.symbols), fn.parameters
        entries, grads, hess = fn.derivatives
        n, d = fn.size, len(syms)
        self._n, self._d = n, d
        self._m = m = len(entries)
        self._taylor = grads is not None
        self._pairs = [(j, k) for j in range(d) for k in range(j, d)]
        # Only the non-zero formulas are compiled: the entries, the gradient entries
        # (k, e) = dS_e/dz_k at the centre and the Hessian entries (p, e) over the box, p
        # indexing the pairs j <= k.
        self._nz_entries = [e for e in range(m) if entries[e] != 0]
        values = [entries[e] for e in self._nz_entries]
        if not self._taylor:  # (the Taylor forms evaluate the entries themselves)
            self._values = to_intervals(syms, values, proved=True, parameters=params)
        else:
            self._nz_grad = [(k, e) for k in range(d) for e in range(m) if grads[k][e] != 0]
            self._nz_hess = [(p, e) for p in range(len(self._pairs)) for e in range(m)
                             if hess[p][e] != 0]
            self._at_point = to_intervals(
                syms, values + [grads[k][e] for k, e in self._nz_grad], proved=True,
                parameters=params)
            self._at_box = to_intervals(
                syms, values + [hess[p][e] for p, e in self._nz_hess], proved=True,
                parameters=params)
        self._embedding = _embedding_blocks(entries, n)
        self._choices = (np.array(list(itertools.product((0, 1), repeat=d)), dtype=bool)
                         if 2**d <= _MAX_TAYLOR_VERTICES else None)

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

    def _deltas(self, d_lo: list[Interval], d_hi: list[Interval], C: list[Interval],
                polytopes: Sequence[np.ndarray | None] | None) -> list[Interval] | None:
        """The offsets ``vertex - c`` of every vertex of every box, each an Interval of shape
        (V, N): the 2^d corners of a box, or the vertices of its polytope (``polytopes[i]``,
        shape (V_i, d, 2): enclosures of the exact vertices), repeated to a common V."""
        if self._choices is None:  # too many corners: the caller takes the Weyl bound
            return None
        d, N = self._d, d_lo[0].lo.shape[0]
        poly = [] if polytopes is None else [(i, P) for i, P in enumerate(polytopes)
                                              if P is not None]
        V = max([2**d] + [P.shape[0] for _, P in poly])
        lo = np.empty((V, N, d))
        hi = np.empty((V, N, d))
        ch = np.tile(self._choices, (-(-V // 2**d), 1))[:V, None, :]   # (V, 1, d)
        for k in range(d):
            lo[:, :, k] = np.where(ch[:, :, k], d_hi[k].lo, d_lo[k].lo)
            hi[:, :, k] = np.where(ch[:, :, k], d_hi[k].hi, d_lo[k].hi)
        for i, P in poly:
            rows = np.resize(np.arange(P.shape[0]), V)              # repeat to V vertices
            for k in range(d):
                off = Interval(P[rows, k, 0], P[rows, k, 1]) - C[k][i]
                lo[:, i, k], hi[:, i, k] = off.lo, off.hi
        return [Interval(lo[:, :, k], hi[:, :, k]) for k in range(d)]

    def _bound(self, lo: np.ndarray, hi: np.ndarray, sign: int,
               polytopes) -> tuple[np.ndarray, np.ndarray]:
        n, m, d = self._n, self._m, self._d
        N = lo.shape[0]
        none = np.full(N, -1)
        X = [Interval(lo[:, k], hi[:, k]) for k in range(d)]
        k_nz = len(self._nz_entries)
        if not self._taylor:
            return self._lambda_max(self._scatter(self._values(*X), sign)), none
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
        # Remainder R2 = 1/2 sum_jk H_jk(xi) delta_j delta_k, entrywise over the box; the
        # share of each pair (largest |H_jk| times |delta_j delta_k|) picks the axis to cut.
        weights = []
        for j, k in self._pairs:
            if j == k:
                top = np.maximum(_abs_upper(d_lo[j]), _abs_upper(d_hi[j]))
                weights.append(Interval(0.0, _up(_up(top * top) * 0.5)))
            else:
                weights.append(d_all[j] * d_all[k])
        rem: list[Interval] = [Interval(0.0)] * m
        h_top = np.zeros((len(self._pairs), N))
        for (p, e), h in zip(self._nz_hess, at_box[k_nz:]):
            rem[e] = rem[e] + (-h if sign < 0 else h) * weights[p]
            h_top[p] = np.maximum(h_top[p], _abs_upper(h))
        rem_bound = _norm_upper_batch(rem, n)
        shares = h_top * np.stack([_abs_upper(w) for w in weights])
        # Affine part: lambda_max is convex in the matrix, so over the box (or the polytope)
        # of delta its maximum is at a vertex; all vertices of all boxes in one batch.
        deltas = self._deltas(d_lo, d_hi, C, polytopes)
        if deltas is not None:
            ent = []
            for e in range(m):
                x = s_c[e]
                for k in range(d):
                    if grad[k][e] is not None:
                        x = x + grad[k][e] * deltas[k]
                ent.append(x)
            V = deltas[0].lo.shape[0]
            flat = [Interval(*(np.broadcast_to(a, (V, N)).reshape(-1) for a in (x.lo, x.hi)))
                    for x in ent]
            lin = self._lambda_max(flat).reshape(V, N).max(axis=0)
        else:  # first-order Weyl bound of the linear part, over the whole box
            lin = self._lambda_max(s_c)
            for k in range(d):
                gk = [Interval(0.0) if g is None else g * d_all[k] for g in grad[k]]
                lin = _add_up(lin, _norm_upper_batch(gk, n))
        taylor = _add_up(lin, rem_bound)
        better = np.isfinite(taylor) & (taylor < naive)
        split = np.where(better, _remainder_axis(shares, self._pairs, d), -1)
        return np.where(better, taylor, naive), split

    def _checked(self, lower, upper, sign: int, polytopes=None
                 ) -> tuple[np.ndarray, np.ndarray]:
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        if lower.ndim != 2 or lower.shape != upper.shape or lower.shape[1] != self._d:
            raise ValueError(f"BatchedBound: lower and upper must both have shape (N, "
                             f"{self._d}), got {lower.shape} and {upper.shape}")
        if np.any(lower > upper):
            raise ValueError("BatchedBound: lower must be <= upper in every box")
        out = np.full(lower.shape[0], np.inf)
        split = np.full(lower.shape[0], -1)
        good = np.all(np.isfinite(lower) & np.isfinite(upper), axis=1)
        if good.any():
            rows = np.flatnonzero(good)
            polys = None if polytopes is None else [polytopes[i] for i in rows]
            with np.errstate(all="ignore"):
                b, s = self._bound(lower[good], upper[good], sign, polys)
            ok = np.isfinite(b)
            out[good] = np.where(ok, b, np.inf)
            split[good] = np.where(ok, s, -1)
        return out, split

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
            finite bound is found (a pole, an overflow, a NaN).

        Raises
        ------
        ValueError
            If the shapes are wrong or some ``lower > upper``.
        """
        return self._checked(lower, upper, 1)[0]

    def lambda_min_lower(self, lower, upper) -> np.ndarray:
        """Rigorous lower bounds of ``inf_{z in box_i} lambda_min(S(z))`` for N boxes (the
        same two forms applied to ``-S``); ``-inf`` where no finite bound is found."""
        return -self._checked(lower, upper, -1)[0]

    def box_bounds(self, boxes: Sequence[Box], pieces: Sequence[LinearPiece | None],
                   sign: int = 1) -> list[BoxBound]:
        """The bounds of :meth:`SymmetricMatrixFunction.lambda_max_bound` (``sign`` 1) or
        :meth:`~SymmetricMatrixFunction.lambda_min_bound` (``sign`` -1: bounds of
        ``sup -lambda_min``) of many boxes, each with the axis to bisect next.

        ``pieces[i]``, when not None, is the part of ``boxes[i]`` that satisfies a
        region's linear constraints (:meth:`Region.linear_piece`, whose ``box`` is
        ``boxes[i]``): the affine part of the Taylor form is then maximised over the
        polytope's vertices (enclosed from their exact rational coordinates), which bounds
        ``S`` over the polytope only, as the ball bound with a region does.
        """
        lower = np.array([b.lower for b in boxes], dtype=float).reshape(-1, self._d)
        upper = np.array([b.upper for b in boxes], dtype=float).reshape(-1, self._d)
        polytopes = [None if p is None else _vertex_enclosures(p) for p in pieces]
        values, split = self._checked(lower, upper, sign, polytopes)
        return [BoxBound(float(v), None if s < 0 else int(s)) for v, s in zip(values, split)]


def _vertex_enclosures(piece: LinearPiece) -> np.ndarray:
    """The exact rational vertices of a linear piece as float enclosures, (V, d, 2)."""
    out = np.empty((len(piece.vertices), len(piece.vertices[0]), 2))
    for i, v in enumerate(piece.vertices):
        for k, x in enumerate(v):
            iv = Interval.rational(int(x.p), int(x.q))
            out[i, k] = float(iv.lo), float(iv.hi)
    return out


def _remainder_axis(shares: np.ndarray, pairs: Sequence[tuple[int, int]],
                    d: int) -> np.ndarray:
    """:func:`~.enclosure.remainder_split` of every box: ``shares`` (pairs, N) -> the axis
    per box, -1 where nothing is known (a non-finite share or no remainder at all)."""
    gain = np.zeros((d, shares.shape[1]))
    for (j, k), m in zip(pairs, shares):
        if j == k:
            gain[j] += 0.75 * m
        else:
            gain[j] += 0.5 * m
            gain[k] += 0.5 * m
    best = np.argmax(gain, axis=0)
    known = np.all(np.isfinite(shares), axis=0) & (np.max(gain, axis=0) > 0)
    return np.where(known, best, -1)
