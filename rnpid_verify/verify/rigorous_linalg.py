"""Rigorous linear algebra on symmetric matrices of ``arb`` balls, and exact LDL^T.

A *ball matrix* stands for the set of real symmetric matrices whose entries lie in its balls
(only the lower triangle is read, after checking that the two triangles overlap, so the
members are the symmetric matrices ``A`` with ``A[i][j]`` in ``balls[max(i,j)][min(i,j)]``).
Every answer here holds for every member:

* :func:`ldl_pivots` -- balls enclosing the LDL^T pivots of every member;
* :func:`is_positive_definite` -- ``True`` / ``False`` proven for all members, else ``None``;
* :func:`lambda_max_upper`, :func:`lambda_min_lower`, :func:`matrix_norm_upper` -- floats
  rounded outwards that bound the extreme eigenvalue / spectral norm of every member;
* :func:`exact_positive_definite` -- exact rational LDL^T.

Floats returned as bounds are produced from ``arb`` end points by :func:`float_upper` and
:func:`float_lower`, which never round inwards.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

import numpy as np
from flint import arb, arb_mat

__all__ = [
    "ldl_pivots", "is_positive_definite", "lambda_max_upper", "lambda_min_lower",
    "matrix_norm_upper", "exact_positive_definite", "float_upper", "float_lower",
    "as_ball_matrix", "symmetric_balls", "vector_norm_upper", "vector_norm_lower",
    "lambda_max_upper_sym", "lambda_max_upper_from_guess", "proves_lambda_max_below",
]

# Initial slack of the eigenvalue guess, in units of n * eps * (|lambda|_max + radius):
# a ball LDL^T of t*I - A with t = lambda_max + slack succeeds once slack exceeds the
# rounding error of the factorisation, which is a small multiple of n * eps * ||A||.
_SLACK_ULPS = 8.0
# Extra slack proportional to the spectral norm of the radius matrix: the ball LDL^T of an
# interval matrix overestimates the Schur complements by a multiple of the radii.
_SLACK_RADIUS = 2.0**-20
# Geometric growth of the slack after a failed proof, and the number of tries; 4**30
# covers every slack from ~1e-16 relative up to far beyond the Gershgorin bound.
_SLACK_GROWTH = 4.0
_SLACK_TRIES = 30
# Tries of a proof from an outside estimate before the full method takes over (the slack
# grows 16x per try: 4 tries reach ~4e3 times the rounding level).
_GUESS_TRIES = 4


def float_upper(x: arb) -> float:
    """The smallest float found that is ``>=`` every point of the ball (``inf`` if none)."""
    if not x.is_finite():
        return math.inf
    u = x.upper()
    f = float(u)
    for _ in range(4):
        if math.isnan(f):
            return math.inf
        if arb(f) >= u:
            return f
        f = math.nextafter(f, math.inf)
    return math.inf


def float_lower(x: arb) -> float:
    """The largest float found that is ``<=`` every point of the ball (``-inf`` if none)."""
    return -float_upper(-x)


def as_ball_matrix(A) -> list[list[arb]]:
    """A rectangular list-of-lists of ``arb`` from an ``arb_mat``, NumPy array or nested
    sequence of numbers/balls (floats are taken as exact)."""
    if isinstance(A, arb_mat):
        return [[A[i, j] for j in range(A.ncols())] for i in range(A.nrows())]
    if isinstance(A, np.ndarray):
        A = A.tolist()
    rows = [[x if isinstance(x, arb) else arb(x) for x in row] for row in A]
    if not rows or any(len(r) != len(rows[0]) for r in rows) or not rows[0]:
        raise ValueError("ball matrix must be a non-empty rectangular array")
    return rows


def symmetric_balls(A) -> list[list[arb]]:
    """The full symmetric ball matrix built from the lower triangle of ``A``.

    Raises
    ------
    ValueError
        If ``A`` is not square, or some ``A[i][j]`` and ``A[j][i]`` do not overlap (then no
        symmetric matrix lies in the balls).
    """
    B = as_ball_matrix(A)
    n = len(B)
    if any(len(r) != n for r in B):
        raise ValueError(f"symmetric ball matrix must be square, got {n}x{len(B[0])}")
    for i in range(n):
        for j in range(i):
            if not B[i][j].overlaps(B[j][i]):
                raise ValueError(f"entries ({i},{j}) and ({j},{i}) do not overlap: "
                                 "no symmetric member")
    return [[B[max(i, j)][min(i, j)] for j in range(n)] for i in range(n)]


def _sqr(x: arb) -> arb:
    """A ball containing ``{t**2 : t in x}``, tight (and non-negative) when 0 is in ``x``."""
    if x > 0 or x < 0:
        return x * x
    m = x.abs_upper()
    return arb.union(arb(0), m * m)


def ldl_pivots(A) -> list[arb]:
    """Pivots of the LDL^T factorisation without pivoting, in ball arithmetic.

    Parameters
    ----------
    A : arb_mat or sequence of sequences of arb
        A symmetric ball matrix (lower triangle used).

    Returns
    -------
    list of arb
        ``d[j]`` encloses the ``j``-th pivot ``det(A_j) / det(A_{j-1})`` of every member
        whose first ``j-1`` pivots are non-zero. Once a pivot ball contains 0 the
        remaining balls are typically NaN or infinite (undecided).

    Notes
    -----
    Symmetric Gaussian elimination on the Schur complement: ``d_j = S_jj`` and
    ``S_ik -= S_ij S_kj / d_j``, with the diagonal update ``S_ii -= S_ij**2 / d_j`` using a
    sharp square. Each operation encloses the exact one for every member (inclusion
    isotonicity of ball arithmetic), so the pivots enclose every member's pivots.
    """
    S = symmetric_balls(A)
    return _ldl_lower([row[: i + 1] for i, row in enumerate(S)])


def _ldl_lower(S: list[list[arb]]) -> list[arb]:
    """Ball LDL^T pivots of the lower triangle ``S[i][k]`` (k <= i); ``S`` is consumed."""
    n = len(S)
    pivots: list[arb] = []
    for j in range(n):
        d = S[j][j]
        pivots.append(d)
        if j == n - 1:
            break
        if not d > 0 and not d < 0:
            # the pivot ball contains 0: the rest is undefined for some member
            pivots.extend([arb.nan()] * (n - j - 1))
            break
        inv = 1 / d
        for i in range(j + 1, n):
            sij = S[i][j]
            S[i][i] = S[i][i] - _sqr(sij) * inv
            f = sij * inv
            for k in range(j + 1, i):
                S[i][k] = S[i][k] - f * S[k][j]
    return pivots


def is_positive_definite(A) -> bool | None:
    """Decide positive definiteness of every member of a symmetric ball matrix.

    Returns
    -------
    True
        Every member is positive definite (every LDL^T pivot ball is ``> 0``).
    False
        *No* member is positive definite: some diagonal ball is ``<= 0``, some 2x2
        principal minor is ``<= 0``, or the first pivot ball that is not ``> 0`` is entirely
        ``<= 0`` (then every member has a non-positive leading principal minor). "Not
        positive definite" means "has an eigenvalue ``<= 0``", not "negative definite".
    None
        Undecided (the balls straddle the boundary, or the enclosures are too loose).
    """
    S = symmetric_balls(A)
    n = len(S)
    for i in range(n):
        if S[i][i] <= 0:
            return False
    for i in range(n):
        for j in range(i):
            if S[i][i] * S[j][j] - _sqr(S[i][j]) <= 0:
                return False
    for d in ldl_pivots(S):
        if d > 0:
            continue
        if d <= 0:
            return False
        return None
    return True


def _is_finite(S: list[list[arb]]) -> bool:
    return all(x.is_finite() for row in S for x in row)


def _mid_rad(S: list[list[arb]]) -> tuple[np.ndarray, np.ndarray]:
    mid = np.array([[float(x.mid()) for x in row] for row in S])
    rad = np.array([[float(x.rad()) for x in row] for row in S])
    return mid, rad


def _gershgorin_upper(S: list[list[arb]]) -> float:
    """``max_i (a_ii + sum_{j != i} |a_ij|)`` for every member, rounded up."""
    n = len(S)
    best = -math.inf
    for i in range(n):
        r = S[i][i].upper()
        for j in range(n):
            if j != i:
                r = r + S[i][j].abs_upper()
        best = max(best, float_upper(r))
    return best


def lambda_max_upper(A) -> float:
    """Rigorous upper bound of the largest eigenvalue of every member of a symmetric ball
    matrix.

    Parameters
    ----------
    A : arb_mat or sequence of sequences of arb
        Symmetric ball matrix (lower triangle used).

    Returns
    -------
    float
        ``t`` with ``lambda_max(M) <= t`` for every symmetric ``M`` in the balls; ``inf``
        if a ball is not finite.

    Notes
    -----
    The guess ``t = lambda_max(mid) + ||rad||_F + slack`` (float ``eigvalsh`` of the
    midpoint matrix; the Frobenius norm of the radius matrix bounds, by Weyl's inequality,
    the effect of the radii) is *proved* by a ball LDL^T showing that ``t*I - A`` is
    positive definite for every member (``t`` is a float, so ``t*I`` is exact). On failure
    the slack grows geometrically. The Gershgorin bound, computed in ball arithmetic, is
    always valid; the smaller of the two is returned.
    """
    return lambda_max_upper_sym(symmetric_balls(A))


def lambda_max_upper_sym(S: list[list[arb]]) -> float:
    """:func:`lambda_max_upper` for a matrix already given as a full, symmetric list of
    lists of ``arb`` (``S[i][j] is S[j][i]`` or equal balls); no checks are made."""
    n = len(S)
    if not _is_finite(S):
        return math.inf
    if n == 1:
        return float_upper(S[0][0])
    mid, rad = _mid_rad(S)
    ev = np.linalg.eigvalsh(mid)
    rnorm = float(np.sqrt(np.sum(rad * rad)))
    lam = float(ev[-1])
    scale = float(max(abs(ev[0]), abs(ev[-1]))) + rnorm
    slack = _SLACK_ULPS * n * np.finfo(float).eps * scale + _SLACK_RADIUS * rnorm
    slack = max(slack, np.finfo(float).tiny)
    t = lam + rnorm + slack
    if proves_lambda_max_below(S, t):  # the usual case: no Gershgorin needed
        return t
    gersh = _gershgorin_upper(S)
    for _ in range(_SLACK_TRIES - 1):
        slack *= _SLACK_GROWTH
        t = lam + rnorm + slack
        if not math.isfinite(t) or t >= gersh:
            break
        if proves_lambda_max_below(S, t):
            return t
    return gersh


def proves_lambda_max_below(S: list[list[arb]], t: float) -> bool:
    """Whether ``t*I - S`` is proven positive definite for every member (then every
    eigenvalue of every member is ``< t``). ``S``: full symmetric list of lists of ``arb``."""
    if not math.isfinite(t):
        return False
    tb = arb(t)
    n = len(S)
    shifted = [[(tb - S[i][j]) if i == j else -S[i][j] for j in range(i + 1)]
               for i in range(n)]
    return all(d > 0 for d in _ldl_lower(shifted))


def lambda_max_upper_from_guess(S: list[list[arb]], guess: float, scale: float) -> float:
    """:func:`lambda_max_upper_sym` started from a float estimate ``guess`` of the largest
    eigenvalue of the (nearly point) ball matrix ``S``, with ``scale`` ~ its norm.

    Proves ``t = guess + slack`` with a growing slack; after a few failures falls back to
    :func:`lambda_max_upper_sym`. Saves the eigenvalue computation when many matrices'
    estimates come from one batched ``eigvalsh``.
    """
    n = len(S)
    if n == 1:
        return float_upper(S[0][0])
    if math.isfinite(guess) and math.isfinite(scale):
        slack = max(_SLACK_ULPS * n * np.finfo(float).eps * scale, np.finfo(float).tiny)
        for _ in range(_GUESS_TRIES):
            t = guess + slack
            if proves_lambda_max_below(S, t):
                return t
            slack *= _SLACK_GROWTH * _SLACK_GROWTH
    return lambda_max_upper_sym(S)


def lambda_min_lower(A) -> float:
    """Rigorous lower bound of the smallest eigenvalue of every member (``-inf`` if a ball
    is not finite); ``-lambda_max_upper(-A)``."""
    S = symmetric_balls(A)
    return -lambda_max_upper([[-x for x in row] for row in S])


def vector_norm_upper(v: Sequence[arb]) -> float:
    """Upper bound of the Euclidean norm of every vector in the balls ``v``."""
    s = arb(0)
    for x in v:
        m = x.abs_upper()
        s = s + m * m
    return float_upper(s.sqrt()) if s.is_finite() else math.inf


def vector_norm_lower(v: Sequence[arb]) -> float:
    """Lower bound (``>= 0``) of the Euclidean norm of every vector in the balls ``v``."""
    s = arb(0)
    for x in v:
        m = x.abs_lower()
        s = s + m * m
    return max(0.0, float_lower(s.sqrt())) if s.is_finite() else 0.0


def matrix_norm_upper(A) -> float:
    """Rigorous upper bound of the spectral norm of every member of a rectangular ball
    matrix.

    Vectors (one row or one column) use the Euclidean norm directly; otherwise the largest
    eigenvalue of the symmetric embedding ``[[0, A], [A^T, 0]]`` (whose eigenvalues are
    the ``+-`` singular values of ``A``), bounded by :func:`lambda_max_upper`, is returned.
    """
    B = as_ball_matrix(A)
    r, c = len(B), len(B[0])
    if r == 1 or c == 1:
        return vector_norm_upper([x for row in B for x in row])
    zero = arb(0)
    E = [[zero] * (r + c) for _ in range(r + c)]
    for i in range(r):
        for j in range(c):
            E[i][r + j] = B[i][j]
            E[r + j][i] = B[i][j]
    return max(0.0, lambda_max_upper(E))


def exact_positive_definite(F: Sequence[Sequence[Fraction | int]]) -> bool:
    """Exact positive definiteness of a symmetric rational matrix by LDL^T in ``Fraction``.

    Raises
    ------
    ValueError
        If the matrix is not square and exactly symmetric, or has non-rational entries.
    """
    rows = [list(r) for r in F]
    n = len(rows)
    if n == 0 or any(len(r) != n for r in rows):
        raise ValueError("exact_positive_definite: matrix must be square and non-empty")
    for r in rows:
        for x in r:
            if not isinstance(x, (int, Fraction)) or isinstance(x, bool):
                raise ValueError(f"exact_positive_definite: entry {x!r} is not a Fraction "
                                 "or int")
    S = [[Fraction(x) for x in r] for r in rows]
    for i in range(n):
        for j in range(i):
            if S[i][j] != S[j][i]:
                raise ValueError(f"exact_positive_definite: not symmetric at ({i},{j})")
    for j in range(n):
        d = S[j][j]
        if d <= 0:
            return False
        for i in range(j + 1, n):
            f = S[i][j] / d
            for k in range(j + 1, i + 1):
                S[i][k] -= f * S[k][j]
    return True
