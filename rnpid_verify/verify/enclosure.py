"""Rigorous enclosures over boxes of extreme eigenvalues, norms and removable-singularity
ratios of functions given as SymPy expressions.

* :class:`SymmetricMatrixFunction` -- ``z -> S(z)`` symmetric; rigorous upper bounds of
  ``sup_{z in box} lambda_max(S(z))`` (and lower bounds of ``inf lambda_min``) by the better
  of a naive ball evaluation and a second-order Taylor form; fast NumPy values for sampling;
  a CasADi function for local optimisation. Scalars are 1x1 matrices and norms are
  ``lambda_max`` of :func:`norm_embedding`.
* :class:`RatioFunction` -- ``z -> ||N(z)|| / ||sigma(D(z))||`` with a removable 0/0 at a
  point ``z_e``, bounded by the best of direct ball evaluation, a mean-value form and a
  second-order Taylor form of ``||N||^2 - t ||sigma(D)||^2``.

Every formula is compiled once, at construction, through
:mod:`rnpid_verify.derivations.codegen`; no SymPy work happens per box.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np
import sympy as sp
from flint import arb, arb_mat

from ..derivations.calculus import gradients_and_hessians
from ..derivations.codegen import casadi_function, to_arb, to_numpy
from .boxes import Box, Region, point_balls
from .rigorous_linalg import (
    float_lower,
    float_upper,
    lambda_max_upper_from_guess,
    lambda_max_upper_sym,
    matrix_norm_upper,
    proves_lambda_max_below,
    vector_norm_lower,
    vector_norm_upper,
)

__all__ = [
    "BoxBound", "PointBounds", "SymmetricMatrixFunction", "norm_embedding", "Shaping",
    "IdentityShaping", "RatioFunction",
]

# The Taylor form maximises over the 2**d vertices of the box; beyond this many it falls
# back to a first-order Weyl bound of the linear part (d <= 8 covers every arm we model).
_MAX_TAYLOR_VERTICES = 2**8
_NOT_BUILT = object()
# Functions whose derivatives the Taylor form cannot use (not C^2, or not printable).
_NON_SMOOTH = (sp.Abs, sp.Min, sp.Max, sp.Piecewise, sp.sign, sp.Heaviside, sp.floor,
               sp.ceiling)


@dataclass(frozen=True)
class BoxBound:
    """A rigorous bound over a box, and the axis whose bisection should shrink its
    overestimate most (``None``: no preference, bisect the widest)."""

    value: float
    split: int | None = None


def remainder_split(magnitudes: Sequence[float], pairs: Sequence[tuple[int, int]],
                    d: int) -> int | None:
    """The axis to bisect for a Taylor form whose remainder is ``sum_p magnitudes[p]`` over
    the pairs ``(j, k)``, ``j <= k`` (each term already weighted by the box's
    ``|delta_j delta_k|``): halving axis k cuts its diagonal term by 3/4 and its
    off-diagonal terms by 1/2. ``None`` when nothing is known."""
    gain = [0.0] * d
    for m, (j, k) in zip(magnitudes, pairs):
        if not math.isfinite(m):
            return None
        if j == k:
            gain[j] += 0.75 * m
        else:
            gain[j] += 0.5 * m
            gain[k] += 0.5 * m
    best = max(range(d), key=gain.__getitem__)
    return best if gain[best] > 0 else None


@dataclass(frozen=True)
class PointBounds:
    """A value at one point: the float estimate and a rigorous enclosure of the exact one.

    Attributes
    ----------
    value : float
        Floating-point value (NumPy).
    lower, upper : float
        ``lower <= exact value <= upper``, proven in ball arithmetic at the float point
        (``-inf`` / ``inf`` when nothing could be proven).
    """

    value: float
    lower: float
    upper: float


def _add_up(a: float, b: float) -> float:
    """``a + b`` rounded upwards (inf-safe)."""
    if math.isnan(a) or math.isnan(b) or math.inf in (a, b):
        return math.inf
    if -math.inf in (a, b):
        return -math.inf
    return float_upper(arb(a) + arb(b))


def norm_embedding(A: sp.MatrixBase) -> sp.Matrix:
    """The symmetric embedding ``[[0, A], [A^T, 0]]`` of a rectangular SymPy matrix.

    Its eigenvalues are ``+-`` the singular values of ``A`` (and zeros), so its
    ``lambda_max`` is the spectral norm ``||A||`` (the Euclidean norm for a vector).
    """
    A = sp.Matrix(A)
    r, c = A.shape
    E = sp.zeros(r + c, r + c)
    E[:r, r:] = A
    E[r:, :r] = A.T
    return E


def _check_symmetric(S: sp.Matrix) -> None:
    n = S.rows
    for i in range(n):
        for j in range(i):
            a, b = S[i, j], S[j, i]
            if a != b and sp.simplify(a - b) != 0:
                raise ValueError(f"SymmetricMatrixFunction: S[{i},{j}] != S[{j},{i}]")


class SymmetricMatrixFunction:
    """A symmetric matrix function ``z -> S(z)``, compiled for sampling and enclosure.

    Parameters
    ----------
    S : sympy.Matrix
        Square, symmetric (checked) matrix of expressions in ``symbols``; a scalar is
        accepted as 1x1.
    symbols : sequence of sympy.Symbol
        The variables ``z``; boxes given to the methods are in this order.
    parameters : mapping of sympy.Symbol to float, optional
        Further symbols of ``S`` held at fixed values (each exactly its float): a gain, μ̄,
        a sweep variable. The code is compiled, and ``S`` differentiated, for the symbol,
        so the function of another value of the same parameters costs no SymPy work.

    Notes
    -----
    The constructor differentiates ``S`` twice symbolically and compiles: NumPy code for
    ``S`` (sampling), ``arb`` code for the lower triangle of ``S`` with its gradient (at a
    point) and with its Hessian (over a box), and a CasADi function ``S(z)``. Entries must
    be C^2 for the Taylor form; if an entry uses a non-smooth function (Abs, Min, Max, ...)
    only the naive ball bound is used.
    """

    def __init__(self, S, symbols: Sequence[sp.Symbol],
                 parameters: Mapping[sp.Symbol, float] | None = None):
        S = sp.Matrix(S) if not isinstance(S, sp.Expr) else sp.Matrix([[S]])
        syms = tuple(symbols)
        params = dict(parameters or {})
        if S.rows != S.cols or S.rows == 0:
            raise ValueError(f"SymmetricMatrixFunction: S must be square, got {S.shape}")
        extra = S.free_symbols - set(syms) - set(params)
        if extra:
            raise ValueError(f"SymmetricMatrixFunction: S uses unknown symbols "
                             f"{sorted(map(str, extra))}")
        _check_symmetric(S)
        n, d = S.rows, len(syms)
        self._S = S
        self._symbols = syms
        self._parameters = params
        self._n, self._d = n, d
        tri = [(i, j) for i in range(n) for j in range(i + 1)]
        index = {p: k for k, p in enumerate(tri)}
        self._full_rows = [[index[(max(i, j), min(i, j))] for j in range(n)] for i in range(n)]
        self._full_index = np.array(self._full_rows, dtype=int)
        entries = [S[i, j] for i, j in tri]
        self._m = len(entries)
        self._taylor = not any(e.has(*_NON_SMOOTH) for e in entries)
        self._np = to_numpy(syms, S, parameters=params)
        self._arb_values = to_arb(syms, entries, parameters=params)
        self._pairs = [(j, k) for j in range(d) for k in range(j, d)]
        self._entries, self._grads, self._hess = entries, None, None
        if self._taylor:
            self._grads, self._hess = gradients_and_hessians(entries, syms, tuple(params))
        # Compiled on first use: a search bounds its boxes either here (ball arithmetic) or
        # in the batched bound, and refines locally (CasADi) only when asked to.
        self._arb_taylor: tuple | None = None
        self._casadi: ca.Function | None = None
        self._batched: object = _NOT_BUILT

    # ------------------------------------------------------------------ properties
    @property
    def matrix(self) -> sp.Matrix:
        """The SymPy matrix ``S`` (with the :attr:`parameters` as symbols)."""
        return self._S

    @property
    def symbols(self) -> tuple[sp.Symbol, ...]:
        """The variables ``z``."""
        return self._symbols

    @property
    def parameters(self) -> dict[sp.Symbol, float]:
        """The other symbols of :attr:`matrix` and their values."""
        return dict(self._parameters)

    @property
    def size(self) -> int:
        """Matrix size n."""
        return self._n

    @property
    def dim(self) -> int:
        """Number of variables d."""
        return self._d

    @property
    def casadi(self) -> ca.Function:
        """CasADi function ``S(z)`` (input ``z`` of length d, output n x n)."""
        if self._casadi is None:
            self._casadi = casadi_function("S", [self._symbols], self._S, input_names=["z"],
                                           output_name="S", parameters=self._parameters)
        return self._casadi

    def _arb_forms(self) -> tuple[Callable, Callable]:
        """The ball evaluations of the Taylor form: entries and gradients at a point,
        entries and Hessians over a box."""
        if self._arb_taylor is None:
            syms, entries, params = self._symbols, self._entries, self._parameters
            self._arb_taylor = (
                to_arb(syms, entries + [g for gk in self._grads for g in gk],
                       parameters=params),
                to_arb(syms, entries + [h for hk in self._hess for h in hk],
                       parameters=params))
        return self._arb_taylor

    @property
    def derivatives(self) -> tuple[list, list | None, list | None]:
        """The lower-triangle entries (row-major), their gradients ``grads[k][e]`` and their
        Hessians ``hess[p][e]`` over the pairs ``j <= k`` (None when an entry is not
        smooth): what both box bounds expand, differentiated once."""
        return self._entries, self._grads, self._hess

    @property
    def arithmetic(self) -> str:
        """How a search bounds this function's boxes, in words for a certificate's
        ``method`` (the batched float intervals where they apply, else ball arithmetic)."""
        if self.batched is not None:
            return ("second-order Taylor forms in outward-rounded float intervals, many "
                    "boxes per call (sin and cos proved from IEEE arithmetic)")
        return "arb ball arithmetic with second-order Taylor forms"

    @property
    def batched(self):
        """The many-boxes bound of this function (:class:`.batched.BatchedBound`), or None
        when an entry uses a function whose interval enclosure is not proved (then only
        the ball bounds of this class apply). Built on first use."""
        if self._batched is _NOT_BUILT:
            from .batched import BatchedBound

            try:
                self._batched = BatchedBound(self)
            except ValueError:
                self._batched = None
        return self._batched

    # ------------------------------------------------------------------ helpers
    def _full(self, tri_balls: Sequence[arb], sign: int = 1) -> list[list[arb]]:
        if sign < 0:
            tri_balls = [-x for x in tri_balls]
        return [[tri_balls[k] for k in row] for row in self._full_rows]

    def matrix_values(self, Z: np.ndarray) -> np.ndarray:
        """``S`` at many points: ``Z`` of shape (N, d) gives an array (N, n, n)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=float))
        if Z.shape[1] != self._d:
            raise ValueError(f"points must have {self._d} coordinates, got {Z.shape[1]}")
        with np.errstate(all="ignore"):
            arr = self._np(*Z.T)
        arr = np.broadcast_to(arr, (self._n, self._n, Z.shape[0]))
        return np.moveaxis(arr, -1, 0)

    def _eig_values(self, Z: np.ndarray, largest: bool) -> np.ndarray:
        mats = self.matrix_values(Z)
        out = np.full(mats.shape[0], np.nan)
        ok = np.all(np.isfinite(mats), axis=(1, 2))
        if np.any(ok):
            ev = np.linalg.eigvalsh(mats[ok])
            out[ok] = ev[:, -1] if largest else ev[:, 0]
        return out

    def lambda_max_values(self, Z: np.ndarray) -> np.ndarray:
        """Float ``lambda_max(S(z))`` at the rows of ``Z`` (N, d); NaN where ``S`` is not
        finite. Vectorised (one batched ``eigvalsh``)."""
        return self._eig_values(Z, largest=True)

    def lambda_min_values(self, Z: np.ndarray) -> np.ndarray:
        """Float ``lambda_min(S(z))`` at the rows of ``Z`` (N, d); NaN where not finite."""
        return self._eig_values(Z, largest=False)

    def _at(self, z, sign: int) -> PointBounds:
        z = np.asarray(z, dtype=float).ravel()
        mat = sign * self.matrix_values(z[None, :])[0]
        balls = self._full(self._arb_values(*point_balls(z)), sign)
        upper = lambda_max_upper_sym(balls)
        if not np.all(np.isfinite(mat)):
            return PointBounds(math.nan, -math.inf, upper)
        w, V = np.linalg.eigh(mat)
        v = [arb(float(x)) for x in V[:, -1]]
        num = arb(0)
        for i in range(self._n):
            for j in range(self._n):
                num = num + v[i] * balls[i][j] * v[j]
        den = sum((x * x for x in v), arb(0))
        lower = float_lower(num / den) if (den > 0 and num.is_finite()) else -math.inf
        return PointBounds(float(w[-1]), lower, upper)

    def lambda_max_at(self, z) -> PointBounds:
        """``lambda_max(S(z))`` at one point: float value and a rigorous enclosure.

        The lower bound is the Rayleigh quotient of the float eigenvector evaluated in ball
        arithmetic (``lambda_max >= v^T S v / v^T v`` for every ``v``); the upper bound is
        :func:`~rnpid_verify.verify.rigorous_linalg.lambda_max_upper` of ``S`` at the point.
        """
        return self._at(z, 1)

    def lambda_min_at(self, z) -> PointBounds:
        """``lambda_min(S(z))`` at one point: float value and a rigorous enclosure."""
        pb = self._at(z, -1)
        return PointBounds(-pb.value, -pb.upper, -pb.lower)

    # ------------------------------------------------------------------ bounds
    def _upper(self, box: Box, sign: int, region: Region | None) -> BoxBound:
        if box.dim != self._d:
            raise ValueError(f"box has dimension {box.dim}, expected {self._d}")
        vertices = None
        if region is not None and region.has_linear_constraints:
            piece = region.linear_piece(box)
            if piece is None:
                return BoxBound(-math.inf)  # no point of the region: sup of nothing
            box, vertices = piece.box, piece.vertex_balls()
        bb = box.arb()
        if not self._taylor:
            return BoxBound(lambda_max_upper_sym(self._full(self._arb_values(*bb), sign)))
        m, d = self._m, self._d
        arb_point, arb_box = self._arb_forms()
        at_box = arb_box(*bb)
        naive = lambda_max_upper_sym(self._full(at_box[:m], sign))
        if not all(x.is_finite() for x in at_box):
            return BoxBound(naive)
        c = box.mid
        cb = point_balls(c)
        at_c = arb_point(*cb)
        if not all(x.is_finite() for x in at_c):
            return BoxBound(naive)
        s_c = at_c[:m]
        grad = [at_c[m * (k + 1): m * (k + 2)] for k in range(d)]
        d_lo = [arb(float(box.lower[k])) - cb[k] for k in range(d)]
        d_hi = [arb(float(box.upper[k])) - cb[k] for k in range(d)]
        d_all = [arb.union(a, b) for a, b in zip(d_lo, d_hi)]
        # Remainder R2 = 1/2 sum_jk H_jk(xi) delta_j delta_k, entrywise over the box.
        half = arb(1) / 2
        rem = [arb(0)] * m
        shares = []
        for p, (j, k) in enumerate(self._pairs):
            h = at_box[m * (p + 1): m * (p + 2)]
            if j == k:
                lo, hi = d_lo[j].abs_upper(), d_hi[j].abs_upper()
                top = lo if lo > hi else hi
                w = half * arb.union(arb(0), top * top)
            else:
                w = d_all[j] * d_all[k]
            rem = [r + hk * w for r, hk in zip(rem, h)]
            shares.append(max(float(x.abs_upper()) for x in h) * float(w.abs_upper()))
        rem_bound = _symmetric_norm_upper(self._full(rem))
        # Affine part: lambda_max is convex in the matrix, so its maximum over the box (or
        # over the polytope of a linear piece) of delta is at a vertex.
        if vertices is not None:
            deltas = [[v[k] - cb[k] for k in range(d)] for v in vertices]
        elif 2**d <= _MAX_TAYLOR_VERTICES:
            deltas = [[d_hi[k] if ch else d_lo[k] for k, ch in enumerate(choice)]
                      for choice in itertools.product((0, 1), repeat=d)]
        else:
            deltas = None
        if deltas is not None:
            # Float estimates of every vertex matrix in one batched eigvalsh; then prove the
            # largest, and for the others only that they stay below the running bound.
            s_mid = np.array([float(x.mid()) for x in s_c])
            g_mid = np.array([[float(x.mid()) for x in gk] for gk in grad])
            d_mid = np.array([[float(x.mid()) for x in delta] for delta in deltas])
            mats = sign * (s_mid + d_mid @ g_mid)[:, self._full_index]
            ev = np.linalg.eigvalsh(mats)
            guesses = ev[:, -1]
            scale = float(np.max(np.abs(ev)))
            lin = -math.inf
            for i in np.argsort(-guesses, kind="stable"):
                delta = deltas[i]
                ent = list(s_c)
                for k in range(d):
                    ent = [e + g * delta[k] for e, g in zip(ent, grad[k])]
                full = self._full(ent, sign)
                if lin > -math.inf and proves_lambda_max_below(full, lin):
                    continue
                lin = max(lin, lambda_max_upper_from_guess(full, float(guesses[i]), scale))
                if lin >= naive:
                    return BoxBound(naive)
        else:
            lin = lambda_max_upper_sym(self._full(s_c, sign))
            for k in range(d):
                gk = self._full([g * d_all[k] for g in grad[k]])
                lin = _add_up(lin, _symmetric_norm_upper(gk))
        taylor = _add_up(lin, rem_bound)
        if naive <= taylor:
            return BoxBound(naive)
        return BoxBound(taylor, remainder_split(shares, self._pairs, d))

    def lambda_max_upper(self, box: Box, region: Region | None = None) -> float:
        """Rigorous upper bound of ``sup_{z in box} lambda_max(S(z))``.

        Parameters
        ----------
        box : Box
        region : Region, optional
            If given and it has affine constraints, the bound is over the polytope
            ``box ∩ {affine constraints}`` only (see :meth:`Region.linear_piece`), which is
            much sharper on boxes that straddle a slanted boundary; ``-inf`` if the
            polytope is empty. Non-affine constraints are ignored (a superset is bounded).

        Returns
        -------
        float
            The smaller of (a) the naive bound, ``lambda_max_upper`` of the ball matrix
            ``S(box)``, and (b) the second-order Taylor form about the float point
            ``c = box.mid``::

                max_{delta in vertices} lambda_max(S(c) + sum_k dS/dz_k(c) delta_k)
                    + ||R2||,   R2 = 1/2 sum_jk d2S/dz_j dz_k(box) delta_j delta_k

            with ``delta`` ranging over ``[lower - c, upper - c]`` (ball arithmetic, so
            ``c`` need not be the exact centre). It is valid because entrywise Taylor with
            Lagrange remainder puts ``S(z)`` in ``S(c) + L(delta) + [R2]``, ``lambda_max`` is
            convex so the affine part peaks at a vertex of the box (or of the polytope),
            and Weyl's inequality adds ``lambda_max(R2) <= ||R2||_2``, bounded by the
            smaller of the Frobenius norm and the Gershgorin radius of the entrywise
            absolute upper bounds. ``S(c)`` and ``dS/dz_k(c)`` are ball evaluations at the
            exact float point. ``inf`` when no finite bound is found (e.g. a pole in the
            box).
        """
        return self._upper(box, 1, region).value

    def lambda_max_bound(self, box: Box, region: Region | None = None) -> BoxBound:
        """:meth:`lambda_max_upper` with the axis to bisect next (:class:`BoxBound`)."""
        return self._upper(box, 1, region)

    def lambda_min_bound(self, box: Box, region: Region | None = None) -> BoxBound:
        """The bound of :meth:`lambda_min_lower` negated, i.e. an upper bound of
        ``sup -lambda_min``, with the axis to bisect next."""
        return self._upper(box, -1, region)

    def lambda_min_lower(self, box: Box, region: Region | None = None) -> float:
        """Rigorous lower bound of ``inf_{z in box} lambda_min(S(z))`` (the same two forms
        applied to ``-S``); ``-inf`` when no finite bound is found, ``inf`` when ``region``
        is given and its affine constraints leave no point of the box."""
        return -self._upper(box, -1, region).value


def _jacobian_and_hessians(exprs: list[sp.Expr], syms) -> tuple[sp.Matrix, list[sp.Expr]]:
    """The Jacobian (rows: the expressions) and, expression by expression, the second
    derivatives over the pairs ``j <= k``."""
    grads, hess = gradients_and_hessians(exprs, syms)
    J = sp.Matrix([[grads[k][i] for k in range(len(syms))] for i in range(len(exprs))])
    return J, [hess[p][i] for i in range(len(exprs)) for p in range(len(hess))]


def _symmetric_norm_upper(S: list[list[arb]]) -> float:
    """``||S||_2`` for every symmetric member, by ``min(Frobenius, max row sum)`` of the
    entrywise absolute upper bounds (cheap: for remainders and first-order terms)."""
    frob = arb(0)
    rows = []
    for row in S:
        r = arb(0)
        for x in row:
            a = x.abs_upper()
            frob = frob + a * a
            r = r + a
        rows.append(float_upper(r))
    return min(float_upper(frob.sqrt()), max(rows))


class Shaping(Protocol):
    """A componentwise odd, increasing shaping function ``sigma`` (R -> R).

    ``ball(x)`` must contain ``sigma(t)`` for every ``t`` in ``x``; ``secant_ball(x)`` must
    contain ``sigma(t)/t`` for every ``t`` in ``x`` (``sigma'(0)`` at ``t = 0``), and be
    ``> 0`` to be useful; ``values(x)`` evaluates ``sigma`` on a NumPy array.
    """

    def ball(self, x: arb) -> arb: ...

    def secant_ball(self, x: arb) -> arb: ...

    def values(self, x: np.ndarray) -> np.ndarray: ...

    # Optional: ``jet_ball(x)`` -> enclosures of (sigma, sigma', sigma'') over ``x``, or
    # ``None`` where sigma is not C^2 on ``x``; without it the Taylor form is not used.


@dataclass(frozen=True)
class IdentityShaping:
    """``sigma(x) = x``: secant 1 everywhere."""

    def ball(self, x: arb) -> arb:
        """``x`` itself."""
        return x

    def secant_ball(self, x: arb) -> arb:
        """Exactly 1."""
        return arb(1)

    def jet_ball(self, x: arb) -> tuple[arb, arb, arb]:
        """``(x, 1, 0)``."""
        return x, arb(1), arb(0)

    def values(self, x: np.ndarray) -> np.ndarray:
        """``x`` itself."""
        return np.asarray(x, dtype=float)


def _split(values: list, *shapes: tuple[int, ...]) -> list:
    """Consecutive pieces of a flat list: a list for a 1-tuple shape, a list of rows for a
    2-tuple."""
    out, o = [], 0
    for shape in shapes:
        if len(shape) == 1:
            out.append(values[o:o + shape[0]])
        else:
            out.append([values[o + i * shape[1]:o + (i + 1) * shape[1]]
                        for i in range(shape[0])])
        o += math.prod(shape)
    return out


def _smallest_nonpositive(phi: Callable[[float], float], alpha: float, beta: float
                          ) -> float | None:
    """The smallest ``t >= 0`` with ``phi(t) <= 0``, to :data:`_TAYLOR_T_REL`, for the
    convex ``phi(t) = alpha - beta t + (piecewise linear)`` of
    :meth:`RatioFunction.taylor_upper` (floats; the caller proves the result), or
    ``None`` when there is none."""
    if not (math.isfinite(alpha) and beta > 0):
        return None
    if phi(0.0) <= 0:
        return 0.0
    hi = max(alpha / beta, 1e-300)
    for _ in range(16):
        if phi(hi) <= 0:
            break
        hi *= 2
    else:
        return None
    lo = 0.0
    while hi - lo > _TAYLOR_T_REL * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if phi(mid) <= 0 else (mid, hi)
    return hi


# Relative accuracy of the Taylor form's t (well below a search's tolerance of 1e-3 on r)
# and the margins tried when proving it: the first proves it unless rounding intervenes.
_TAYLOR_T_REL = 1e-6
_TAYLOR_SLACKS = (1e-9, 1e-6)


def _column(v, what: str) -> sp.Matrix:
    M = sp.Matrix(v) if not isinstance(v, sp.Expr) else sp.Matrix([v])
    if M.cols != 1:
        M = M.reshape(len(M), 1)
    if len(M) == 0:
        raise ValueError(f"RatioFunction: {what} must be non-empty")
    return M


class RatioFunction:
    """``r(z) = ||N(z)|| / ||sigma(D(z))||`` with a removable 0/0 at ``z_e``.

    Parameters
    ----------
    N : sympy vector (length p)
        Numerator, with ``N(z_e) = 0``.
    D : sympy vector (length d = number of symbols)
        Denominator argument, with ``D(z_e) = 0``.
    symbols : sequence of sympy.Symbol
        The variables ``z``.
    z_e : sequence of numbers or SymPy expressions
        The point of the removable singularity; SymPy numbers (e.g. ``pi/4``) are enclosed
        exactly in balls, floats are taken as their exact binary value. ``N(z_e)`` and
        ``D(z_e)`` must be exactly zero; it is checked that their enclosures contain 0.
    sigma : Shaping or sequence of Shaping, optional
        Componentwise odd increasing shaping (identity by default).

    Notes
    -----
    Upper bound over a box ``B`` (:meth:`ratio_upper`) is the smaller of

    (a) direct ball evaluation ``||N(B)||_upper / ||sigma(D(B))||_lower`` when the
        denominator enclosure excludes 0;
    (b) the mean-value form, valid on any ``B``. Let ``H = hull(B u {z_e})`` and
        ``delta = z - z_e``. By the mean-value theorem applied to each component on the
        segment ``[z_e, z]`` (inside ``H``), ``N(z) = A delta`` and ``D(z) = X delta`` with
        the rows of ``A`` in ``grad N(H)`` and of ``X`` in ``grad D(H)``. As ``sigma`` is odd
        and increasing, ``sigma(D_i) = s_i D_i`` with the secant ``s_i = sigma(D_i)/D_i`` in
        ``[s_i] = secant(D_i(B))``; write ``Sigma = diag(s_i)``. If every matrix of ``[X]`` is
        invertible and every ``s_i > 0``, then ``delta = X^-1 Sigma^-1 sigma(D)`` and

            ``||N(z)|| = ||A X^-1 Sigma^-1 sigma(D(z))|| <= ||[A] [X]^-1 [Sigma]^-1||
            ||sigma(D(z))||``,

        where ``[X]^-1`` is Arb's enclosure of the inverses of all members (``arb_mat.inv``),
        so the spectral-norm bound of the ball product bounds ``r(z)`` for all
        ``z in B, z != z_e`` (and hence its limit at ``z_e``). Otherwise (b) is ``inf``.
    (c) the second-order form, valid on boxes where ``u = N`` and ``v = sigma(D)`` are C^2
        (:meth:`taylor_upper`). For ``t >= 0`` let ``F_t(z) = ||u(z)||^2 - t ||v(z)||^2``.
        Taylor's theorem with Lagrange remainder about the box's float centre ``m``
        (``delta = z - m``) gives ``F_t(z) <= Phi(t)``, where

            ``Phi(t) = [a - t b] + sum_k max_{delta_k} [g_k - t h_k] delta_k
                       + [R_a - t R_b]``,

        ``a = ||u(m)||^2``, ``b = ||v(m)||^2``, ``g = grad ||u||^2 (m)``, ``h = grad
        ||v||^2 (m)`` are ball evaluations at ``m`` and ``R_a``, ``R_b`` the remainders
        ``1/2 sum_jk d^2/dz_j dz_k (.)(B) delta_j delta_k`` with the Hessians
        ``2 sum_i (grad u_i grad u_i^T + u_i Hess u_i)`` enclosed over the box (the same
        for ``v``, by the chain rule through ``sigma'`` and ``sigma''``). ``Phi`` is
        convex in ``t``; if ``Phi(t) <= 0`` (evaluated in ball arithmetic) then
        ``||u|| <= sqrt(t) ||v||`` on the whole box, so ``sqrt(t)`` bounds ``r`` there
        (and its limit at ``z_e``, should the box hold it). Near the maximiser this bound
        exceeds the supremum by ``O(w^2)`` in the box width ``w``, against ``O(w)`` for
        (a): what lets a search close a 1e-3 gap in three dimensions. On boxes near
        ``z_e``, where ``b`` is small against the remainder, it finds no ``t`` and (b)
        applies.
    """

    def __init__(self, N, D, symbols: Sequence[sp.Symbol], z_e: Sequence,
                 sigma: Shaping | None = None):
        syms = tuple(symbols)
        Nm, Dm = _column(N, "N"), _column(D, "D")
        d = len(syms)
        if len(Dm) != d:
            raise ValueError(f"RatioFunction: D has length {len(Dm)}, expected {d} (one "
                             "per variable)")
        if len(z_e) != d:
            raise ValueError(f"RatioFunction: z_e has length {len(z_e)}, expected {d}")
        extra = (Nm.free_symbols | Dm.free_symbols) - set(syms)
        if extra:
            raise ValueError(f"RatioFunction: unknown symbols {sorted(map(str, extra))}")
        self._symbols, self._d, self._p = syms, d, len(Nm)
        sigma = sigma if sigma is not None else IdentityShaping()
        # One shaping for every component, or a sequence with one per component.
        self._sigmas = tuple(sigma) if isinstance(sigma, (list, tuple)) else (sigma,) * d
        if len(self._sigmas) != d:
            raise ValueError(f"RatioFunction: {len(self._sigmas)} shapings for {d} components")
        ze_exprs = [sp.Rational(x) if isinstance(x, float) else sp.sympify(x) for x in z_e]
        if any(e.free_symbols for e in ze_exprs):
            raise ValueError("RatioFunction: z_e must be numbers")
        self._ze_balls = to_arb((), ze_exprs)()
        self._ze_float = np.array([float(e) for e in ze_exprs])
        self._N_np, self._D_np = to_numpy(syms, list(Nm)), to_numpy(syms, list(Dm))
        self._N_arb, self._D_arb = to_arb(syms, list(Nm)), to_arb(syms, list(Dm))
        self._pairs = [(j, k) for j in range(d) for k in range(j, d)]
        self._taylor = (not any(e.has(*_NON_SMOOTH) for e in list(Nm) + list(Dm))
                        and all(hasattr(f, "jet_ball") for f in self._sigmas))
        if self._taylor:
            (JN, HN), (JD, HD) = (_jacobian_and_hessians(list(X), syms) for X in (Nm, Dm))
        else:
            JN, JD = Nm.jacobian(syms), Dm.jacobian(syms)
        self._JN_arb, self._JD_arb = to_arb(syms, JN), to_arb(syms, JD)
        if self._taylor:
            self._taylor_point = to_arb(syms, list(Nm) + list(JN) + list(Dm) + list(JD))
            self._taylor_box = to_arb(syms, list(Nm) + list(JN) + HN + list(Dm) + list(JD)
                                      + HD)
        for name, f in (("N", self._N_arb), ("D", self._D_arb)):
            if not all(b.contains(0) for b in f(*self._ze_balls)):
                raise ValueError(f"RatioFunction: {name}(z_e) is not 0")
        self._N, self._D = Nm, Dm

    @property
    def symbols(self) -> tuple[sp.Symbol, ...]:
        """The variables ``z``."""
        return self._symbols

    @property
    def dim(self) -> int:
        """Number of variables d."""
        return self._d

    @property
    def z_e(self) -> np.ndarray:
        """Float approximation of the singular point."""
        return self._ze_float.copy()

    def ratio_values(self, Z: np.ndarray) -> np.ndarray:
        """Float ``r(z)`` at the rows of ``Z`` (N, d); NaN where the denominator is 0."""
        Z = np.atleast_2d(np.asarray(Z, dtype=float))
        with np.errstate(all="ignore"):
            n = np.broadcast_to(self._N_np(*Z.T), (self._p, Z.shape[0]))
            dd = np.broadcast_to(self._D_np(*Z.T), (self._d, Z.shape[0]))
            s = np.stack([f.values(row) for f, row in zip(self._sigmas, dd)])
            num = np.sqrt(np.sum(n * n, axis=0))
            den = np.sqrt(np.sum(s * s, axis=0))
            out = num / den
        out[~(den > 0)] = np.nan
        return out

    def _direct(self, balls: Sequence[arb]) -> tuple[float, float]:
        nb = self._N_arb(*balls)
        sb = [f.ball(x) for f, x in zip(self._sigmas, self._D_arb(*balls))]
        num_hi, num_lo = vector_norm_upper(nb), vector_norm_lower(nb)
        den_hi, den_lo = vector_norm_upper(sb), vector_norm_lower(sb)
        upper = float_upper(arb(num_hi) / arb(den_lo)) if den_lo > 0 else math.inf
        lower = (float_lower(arb(num_lo) / arb(den_hi))
                 if math.isfinite(den_hi) and den_hi > 0 else -math.inf)
        return lower, upper

    def ratio_at(self, z) -> PointBounds:
        """``r(z)`` at one point ``z != z_e``: float value and rigorous enclosure."""
        z = np.asarray(z, dtype=float).ravel()
        lower, upper = self._direct(point_balls(z))
        return PointBounds(float(self.ratio_values(z[None, :])[0]), lower, upper)

    def mean_value_upper(self, box: Box) -> float:
        """Bound (b) of the class notes: ``||[A] [X]^-1 [Sigma]^-1||`` (``inf`` if ``[X]`` is
        not proven invertible or a secant enclosure is not ``> 0``)."""
        bb = box.arb()
        hull = [arb.union(b, e) for b, e in zip(bb, self._ze_balls)]
        secants = [f.secant_ball(x) for f, x in zip(self._sigmas, self._D_arb(*bb))]
        if not all(s > 0 and s.is_finite() for s in secants):
            return math.inf
        d = self._d
        A = self._JN_arb(*hull)
        X = self._JD_arb(*hull)
        if not all(x.is_finite() for x in A + X):
            return math.inf
        try:
            Xinv = arb_mat([X[i * d:(i + 1) * d] for i in range(d)]).inv()
        except ZeroDivisionError:
            return math.inf
        Am = arb_mat([A[i * d:(i + 1) * d] for i in range(self._p)])
        Sinv = arb_mat([[(1 / secants[i]) if i == j else arb(0) for j in range(d)]
                        for i in range(d)])
        return matrix_norm_upper(Am * Xinv * Sinv)

    def ratio_upper(self, box: Box, region: Region | None = None) -> float:
        """Rigorous upper bound of ``sup_{z in box, z != z_e} r(z)``: the smallest of the
        direct, mean-value and Taylor bounds (see the class notes); ``inf`` if none is
        finite. With ``region``, the box is first shrunk to the bounding box of its part
        that satisfies the region's affine constraints (``-inf`` if that part is empty)."""
        return self.ratio_bound(box, region).value

    def ratio_bound(self, box: Box, region: Region | None = None) -> BoxBound:
        """:meth:`ratio_upper` with the axis to bisect next (:class:`BoxBound`)."""
        if box.dim != self._d:
            raise ValueError(f"box has dimension {box.dim}, expected {self._d}")
        if region is not None and region.has_linear_constraints:
            piece = region.linear_piece(box)
            if piece is None:
                return BoxBound(-math.inf)
            box = piece.box
        direct = self._direct(box.arb())[1]
        taylor = self._taylor_bound(box)
        best = BoxBound(direct) if direct <= taylor.value else taylor
        # (b)'s hull reaches from the box to z_e: worth its cost only on boxes near z_e.
        gap = np.maximum(np.maximum(box.lower - self._ze_float, self._ze_float - box.upper), 0)
        if np.all(gap <= box.widths) or not math.isfinite(best.value):
            mv = self.mean_value_upper(box)
            if mv < best.value:
                best = BoxBound(mv)
        return best

    def _square_jet(self, u, Ju):
        """``||u||^2`` and its gradient from ``u`` and ``grad u`` (rows)."""
        two = arb(2)
        return sum((x * x for x in u), arb(0)), [
            two * sum((ui * row[k] for ui, row in zip(u, Ju)), arb(0)) for k in range(self._d)]

    def _square_hessian(self, u, Ju, Hu):
        """The Hessian of ``||u||^2`` over the pairs ``j <= k``, from ``u``, ``grad u`` and
        ``Hess u`` (rows over the pairs)."""
        two = arb(2)
        return [two * sum((row[j] * row[k] + ui * h[p] for ui, row, h in zip(u, Ju, Hu)),
                          arb(0))
                for p, (j, k) in enumerate(self._pairs)]

    def _shaped(self, D, JD, HD=None):
        """``v = sigma(D)`` with ``grad v`` (and ``Hess v``) by the chain rule; ``None`` where
        some ``sigma_i`` is not C^2 on its ball."""
        v, Jv, Hv = [], [], []
        for i, f in enumerate(self._sigmas):
            jet = f.jet_ball(D[i])
            if jet is None:
                return None
            s0, s1, s2 = jet
            v.append(s0)
            Jv.append([s1 * x for x in JD[i]])
            if HD is not None:
                Hv.append([s2 * JD[i][j] * JD[i][k] + s1 * HD[i][p]
                           for p, (j, k) in enumerate(self._pairs)])
        return v, Jv, Hv

    def taylor_upper(self, box: Box) -> float:
        """Bound (c) of the class notes: ``sqrt(t)`` for the smallest ``t`` found with
        ``Phi(t) <= 0`` (``inf`` where the form does not apply or finds none)."""
        return self._taylor_bound(box).value

    def _taylor_bound(self, box: Box) -> BoxBound:
        if not self._taylor:
            return BoxBound(math.inf)
        p, d, npair = self._p, self._d, len(self._pairs)
        cb = point_balls(box.mid)
        at_m, on_b = self._taylor_point(*cb), self._taylor_box(*box.arb())
        if not all(x.is_finite() for x in at_m + on_b):
            return BoxBound(math.inf)
        parts_m = _split(at_m, (p,), (p, d), (d,), (d, d))
        parts_b = _split(on_b, (p,), (p, d), (p, npair), (d,), (d, d), (d, npair))
        u0, Ju0, D0, JD0 = parts_m
        uB, JuB, HuB, DB, JDB, HDB = parts_b
        shaped0, shapedB = self._shaped(D0, JD0), self._shaped(DB, JDB, HDB)
        if shaped0 is None or shapedB is None:
            return BoxBound(math.inf)
        a, g = self._square_jet(u0, Ju0)
        b, h = self._square_jet(*shaped0[:2])
        Ha = self._square_hessian(uB, JuB, HuB)
        Hb = self._square_hessian(*shapedB)
        d_lo = [arb(float(box.lower[k])) - cb[k] for k in range(d)]
        d_hi = [arb(float(box.upper[k])) - cb[k] for k in range(d)]
        weights = []  # delta_j delta_k over the box, halved on the diagonal
        for j, k in self._pairs:
            if j == k:
                top = arb(max(d_lo[j].abs_upper(), d_hi[j].abs_upper()))
                weights.append(arb.union(arb(0), top * top) / 2)
            else:
                weights.append(arb.union(d_lo[j], d_hi[j]) * arb.union(d_lo[k], d_hi[k]))
        Ra = sum((x * w for x, w in zip(Ha, weights)), arb(0))
        Rb = sum((x * w for x, w in zip(Hb, weights)), arb(0))

        def phi(t: arb) -> arb:
            total = a - t * b + Ra - t * Rb
            for k in range(d):
                gk = g[k] - t * h[k]
                lo, hi = gk * d_lo[k], gk * d_hi[k]
                total += hi if hi.upper() > lo.upper() else lo
            return total

        # The same function in floats, for the search only: phi's upper end for t >= 0.
        alpha = float(a.upper()) + float(Ra.upper())
        beta = float(b.lower()) + float(Rb.lower())
        lin = [(float(g[k].mid()), float(h[k].mid()), float(d_lo[k].mid()),
                float(d_hi[k].mid())) for k in range(d)]

        def phi_float(t: float) -> float:
            return alpha - beta * t + sum(max((gk - t * hk) * lo, (gk - t * hk) * hi)
                                          for gk, hk, lo, hi in lin)

        t = _smallest_nonpositive(phi_float, alpha, beta)
        if t is None:
            return BoxBound(math.inf)
        for slack in _TAYLOR_SLACKS:  # the float search is not rigorous; phi is
            tt = t * (1 + slack) + 1e-300
            if phi(arb(tt)).upper() <= 0:
                shares = [float((x - arb(tt) * y).abs_upper()) * float(w.abs_upper())
                          for x, y, w in zip(Ha, Hb, weights)]
                return BoxBound(float_upper(arb(tt).sqrt()),
                                remainder_split(shares, self._pairs, d))
        return BoxBound(math.inf)
