"""Axis-aligned boxes and constrained regions, with rigorous (ball-arithmetic) membership.

A :class:`Box` is the closed set ``{z : lower <= z <= upper}`` with float end points. A
:class:`Region` is a box cut by scalar constraints ``h_k(z) >= 0`` written as SymPy
expressions in the box variables. Region membership is decided with python-flint ``arb``
balls, so ``INSIDE`` and ``OUTSIDE`` are proofs; everything undecided is ``BOUNDARY``.
"""

from __future__ import annotations

import enum
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from flint import arb, fmpq

from ..derivations.codegen import to_arb, to_casadi, to_numpy

__all__ = ["Box", "Region", "Classification", "LinearPiece", "point_balls", "half_space"]

# Entries kept in a region's memo of linear pieces before it is cleared (a B&B run asks for
# each boundary box twice: once to contract it, once inside the bound).
_PIECE_CACHE_SIZE = 8192


def point_balls(z: Sequence[float]) -> list[arb]:
    """Exact balls (radius 0) of the float coordinates of a point."""
    return [arb(float(x)) for x in np.asarray(z, dtype=float).ravel()]


def _interval_ball(lo: float, hi: float) -> arb:
    """A ball that contains the closed interval ``[lo, hi]`` of two floats.

    ``arb.union`` of the two exact end points is, by Arb's contract, a ball that contains
    both, hence (being convex) the whole interval. The check below is belt and braces.
    """
    a, b = arb(lo), arb(hi)
    if lo == hi:
        return a
    ball = arb.union(a, b)
    if not (ball.contains(a) and ball.contains(b)):  # pragma: no cover - Arb contract
        raise ArithmeticError(f"ball enclosure of [{lo!r}, {hi!r}] failed")
    return ball


@dataclass(frozen=True, eq=False)
class Box:
    """The closed box ``{z in R^d : lower <= z <= upper}`` (componentwise).

    Parameters
    ----------
    lower, upper : array_like of float, shape (d,)
        Finite end points with ``lower <= upper``. Stored as read-only float arrays.

    Notes
    -----
    Boxes compare by identity (``eq=False``): they hold arrays and live in heaps.
    """

    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        lo = np.array(self.lower, dtype=float).ravel()
        hi = np.array(self.upper, dtype=float).ravel()
        if lo.shape != hi.shape or lo.size == 0:
            raise ValueError(f"Box: lower and upper must be non-empty vectors of one length, "
                             f"got shapes {lo.shape} and {hi.shape}")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError("Box: end points must be finite")
        if np.any(lo > hi):
            raise ValueError(f"Box: lower must be <= upper, got {lo} and {hi}")
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @property
    def dim(self) -> int:
        """Number of dimensions d."""
        return int(self.lower.size)

    @property
    def mid(self) -> np.ndarray:
        """A float point of the box near its centre (``lower + (upper - lower)/2``).

        Not necessarily the exact centre; it always lies in the box. Rigorous code that needs
        offsets from it computes ``[lower - mid, upper - mid]`` in ball arithmetic.
        """
        m = self.lower + 0.5 * (self.upper - self.lower)
        return np.clip(m, self.lower, self.upper)

    @property
    def widths(self) -> np.ndarray:
        """``upper - lower`` (float; rounded to nearest)."""
        return self.upper - self.lower

    def split(self, scale: Sequence[float] | np.ndarray | None = None,
              axis: int | None = None) -> tuple[Box, Box]:
        """Bisect the widest dimension (or ``axis``).

        Parameters
        ----------
        scale : array_like of float, optional
            Per-dimension scale: the dimension with the largest ``widths / scale`` is cut.
            Non-positive scales are treated as 1.
        axis : int, optional
            The dimension to cut instead.

        Returns
        -------
        (Box, Box)
            The lower and the upper half; they share the cutting face and their union is
            this box.
        """
        w = self.widths
        if scale is not None:
            s = np.asarray(scale, dtype=float).ravel()
            if s.shape != w.shape:
                raise ValueError(f"Box.split: scale has shape {s.shape}, expected {w.shape}")
            s = np.where(s > 0, s, 1.0)
            w = w / s
        k = int(np.argmax(w)) if axis is None else int(axis)
        cut = float(self.mid[k])
        up1 = self.upper.copy()
        up1[k] = cut
        lo2 = self.lower.copy()
        lo2[k] = cut
        return Box(self.lower, up1), Box(lo2, self.upper)

    def vertices(self) -> np.ndarray:
        """The ``2**d`` corners, shape ``(2**d, d)``."""
        pairs = list(zip(self.lower, self.upper))
        return np.array(list(itertools.product(*pairs)), dtype=float).reshape(-1, self.dim)

    def contains(self, z: Sequence[float] | np.ndarray) -> bool:
        """Whether the float point ``z`` lies in the closed box (exact float comparison)."""
        z = np.asarray(z, dtype=float).ravel()
        return bool(z.shape == self.lower.shape
                    and np.all(z >= self.lower) and np.all(z <= self.upper))

    def contains_box(self, other: Box) -> bool:
        """Whether ``other`` is a subset of this box."""
        return bool(np.all(other.lower >= self.lower) and np.all(other.upper <= self.upper))

    def intersects(self, other: Box) -> bool:
        """Whether the two closed boxes meet."""
        return bool(np.all(other.lower <= self.upper) and np.all(other.upper >= self.lower))

    def hull(self, z: Sequence[float] | np.ndarray) -> Box:
        """The smallest box containing this box and the float point ``z``."""
        z = np.asarray(z, dtype=float).ravel()
        return Box(np.minimum(self.lower, z), np.maximum(self.upper, z))

    def arb(self) -> list[arb]:
        """One ``arb`` ball per coordinate, each containing ``[lower_k, upper_k]``."""
        return [_interval_ball(float(a), float(b)) for a, b in zip(self.lower, self.upper)]

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` uniform random points of the box, shape ``(n, d)``."""
        u = rng.random((int(n), self.dim))
        return np.clip(self.lower + u * self.widths, self.lower, self.upper)

    def __repr__(self) -> str:
        return f"Box(lower={self.lower.tolist()}, upper={self.upper.tolist()})"


class Classification(enum.Enum):
    """Where a box lies relative to a region; INSIDE and OUTSIDE are proofs."""

    INSIDE = "inside"      # every point of the box is in the region
    OUTSIDE = "outside"    # no point of the box is in the region
    BOUNDARY = "boundary"  # undecided (may straddle the boundary, or the enclosure is loose)


def half_space(symbols: Sequence[sp.Symbol], a: Sequence[Any], b: Any) -> sp.Expr:
    """The constraint expression ``a . z - b`` (the half-space is ``a . z - b >= 0``).

    Coefficients are converted exactly: Python floats become the rational of their binary
    value, ints and SymPy numbers stay as they are.
    """
    if len(a) != len(symbols):
        raise ValueError(f"half_space: {len(a)} coefficients for {len(symbols)} variables")

    def exact(x):
        return sp.Rational(x) if isinstance(x, float) else sp.sympify(x)

    return sp.Add(*(exact(ai) * s for ai, s in zip(a, symbols))) - exact(b)


def _exact(f: float) -> fmpq:
    """The exact rational value of a float."""
    return fmpq(*float(f).as_integer_ratio())


def _frac_down(x: fmpq) -> float:
    f = float(x)
    return math.nextafter(f, -math.inf) if _exact(f) > x else f


def _frac_up(x: fmpq) -> float:
    f = float(x)
    return math.nextafter(f, math.inf) if _exact(f) < x else f


def _solve_exact(A: list[list[fmpq]], b: list[fmpq]) -> list[fmpq] | None:
    """Exact Gaussian elimination; ``None`` if ``A`` is singular."""
    k = len(b)
    M = [row[:] + [bi] for row, bi in zip(A, b)]
    for c in range(k):
        p = next((r for r in range(c, k) if M[r][c] != 0), None)
        if p is None:
            return None
        M[c], M[p] = M[p], M[c]
        for r in range(k):
            if r != c and M[r][c] != 0:
                f = M[r][c] / M[c][c]
                M[r] = [x - f * y for x, y in zip(M[r], M[c])]
    return [M[r][k] / M[r][r] for r in range(k)]


def _polytope_vertices(lo: list[fmpq], hi: list[fmpq], A: list[list[fmpq]],
                       b: list[fmpq]) -> list[tuple[fmpq, ...]]:
    """Exact vertices of ``{lo <= z <= hi, A z >= b}``.

    Every vertex has d linearly independent active constraints: k rows of ``A`` and d - k
    box faces on distinct coordinates, whose k x k block on the remaining coordinates is
    then non-singular. All such choices are enumerated and the feasible solutions kept,
    over the rows that cut the box (the others hold on all of it, or none of it).
    """
    zero = fmpq(0)
    # A constraint that holds at the box's lowest corner for it holds on the whole box and
    # cannot be active at a vertex; one that fails at the highest corner empties the box.
    active = []
    for row, br in zip(A, b):
        least = sum((a * (lo[j] if a > 0 else hi[j]) for j, a in enumerate(row)), zero)
        if least >= br:
            continue
        most = sum((a * (hi[j] if a > 0 else lo[j]) for j, a in enumerate(row)), zero)
        if most < br:
            return []
        active.append((row, br))
    A, b = [row for row, _ in active], [br for _, br in active]
    d, m = len(lo), len(A)
    found: dict[tuple, tuple[fmpq, ...]] = {}
    for k in range(min(m, d) + 1):
        for rows in itertools.combinations(range(m), k):
            for free in itertools.combinations(range(d), k):
                fixed = [j for j in range(d) if j not in free]
                for choice in itertools.product((0, 1), repeat=d - k):
                    z: list = [None] * d
                    for j, ch in zip(fixed, choice):
                        z[j] = hi[j] if ch else lo[j]
                    if k:
                        rhs = [b[r] - sum((A[r][j] * z[j] for j in fixed), zero)
                               for r in rows]
                        x = _solve_exact([[A[r][j] for j in free] for r in rows], rhs)
                        if x is None:
                            continue
                        for j, xj in zip(free, x):
                            z[j] = xj
                    if any(not (lo[j] <= z[j] <= hi[j]) for j in range(d)):
                        continue
                    if all(sum((a * zj for a, zj in zip(row, z)), zero) >= br
                           for row, br in zip(A, b)):
                        found[tuple((int(x.p), int(x.q)) for x in z)] = tuple(z)
    return [found[key] for key in sorted(found)]


@dataclass(frozen=True, eq=False)
class LinearPiece:
    """The part of a box that satisfies a region's linear constraints, described exactly.

    Attributes
    ----------
    box : Box
        A float box containing the polytope ``P = box ∩ {a_k . z >= b_k}`` (its exact
        bounding box rounded outwards).
    vertices : tuple of tuple of flint.fmpq
        The exact (rational) vertices of ``P``; ``P`` is their convex hull.
    """

    box: Box
    vertices: tuple[tuple[fmpq, ...], ...]

    def vertex_balls(self) -> list[list[arb]]:
        """The vertices as ``arb`` balls (each containing the exact coordinate)."""
        return [[arb(x) for x in v] for v in self.vertices]

    def vertex_points(self) -> np.ndarray:
        """The vertices rounded to the nearest floats, shape (number of vertices, d)."""
        return np.array([[float(x) for x in v] for v in self.vertices], dtype=float)


def _as_fraction(c: sp.Expr) -> fmpq | None:
    if c.is_Rational:
        return fmpq(int(c.p), int(c.q))
    if c.is_Float:
        # the decimal string that codegen's arb back end encloses for this Float
        r = sp.Rational(str(c))
        return fmpq(int(r.p), int(r.q))
    return None


@dataclass(frozen=True, eq=False)
class Region:
    """A box cut by constraints: ``{z in box : h_k(z) >= 0 for every k}``.

    Parameters
    ----------
    box : Box
        The bounding box (its variables are ``symbols`` in order).
    symbols : sequence of sympy.Symbol
        The box variables; length ``box.dim``.
    constraints : sequence of sympy.Expr
        Scalar expressions ``h_k`` in ``symbols``; the region keeps ``h_k(z) >= 0``.

    Notes
    -----
    The constraint functions are compiled once (``arb`` for proofs, NumPy for sampling, and
    CasADi on demand for local optimisation).
    """

    box: Box
    symbols: tuple[sp.Symbol, ...]
    constraints: tuple[sp.Expr, ...] = ()
    _h_arb: Any = field(init=False, repr=False)
    _h_np: Any = field(init=False, repr=False)
    _linear: Any = field(init=False, repr=False)
    _pieces: dict = field(init=False, repr=False)

    def __post_init__(self) -> None:
        syms = tuple(self.symbols)
        if len(syms) != self.box.dim:
            raise ValueError(f"Region: {len(syms)} symbols for a box of dimension "
                             f"{self.box.dim}")
        if len(set(syms)) != len(syms):
            raise ValueError("Region: symbols must be distinct")
        cons = tuple(sp.sympify(h) for h in self.constraints)
        for h in cons:
            extra = h.free_symbols - set(syms)
            if extra:
                raise ValueError(f"Region: constraint {h} uses unknown symbols "
                                 f"{sorted(map(str, extra))}")
        object.__setattr__(self, "symbols", syms)
        object.__setattr__(self, "constraints", cons)
        object.__setattr__(self, "_h_arb", to_arb(syms, list(cons)) if cons else None)
        object.__setattr__(self, "_h_np", to_numpy(syms, list(cons)) if cons else None)
        rows, rhs = [], []
        for h in cons:
            lin = self._linear_form(h, syms)
            if lin is not None:
                rows.append(lin[0])
                rhs.append(lin[1])
        object.__setattr__(self, "_linear", (rows, rhs) if rows else None)
        object.__setattr__(self, "_pieces", {})

    @staticmethod
    def _linear_form(h: sp.Expr, syms) -> tuple[list[fmpq], fmpq] | None:
        """``(a, b)`` with ``h = a . z - b`` exactly, or ``None`` if ``h`` is not affine with
        rational (or decimal) coefficients."""
        if not h.is_polynomial(*syms):
            return None
        poly = sp.Poly(h, *syms)
        if poly.total_degree() > 1:
            return None
        a = [_as_fraction(poly.coeff_monomial(s)) for s in syms]
        c = _as_fraction(poly.coeff_monomial(1))
        if c is None or any(x is None for x in a):
            return None
        return a, -c

    @property
    def has_linear_constraints(self) -> bool:
        """Whether some constraint is affine (then :meth:`linear_piece` is informative)."""
        return self._linear is not None

    def linear_piece(self, box: Box) -> LinearPiece | None:
        """The exact polytope ``box ∩ {affine constraints}``; ``None`` if it is empty.

        Non-affine constraints are ignored here (the piece contains ``box ∩ region``). With
        no affine constraint the piece is the box itself with its corners.
        """
        key = (box.lower.tobytes(), box.upper.tobytes())
        if key in self._pieces:
            return self._pieces[key]
        lo = [_exact(x) for x in box.lower]
        hi = [_exact(x) for x in box.upper]
        rows, rhs = self._linear if self._linear is not None else ([], [])
        verts = _polytope_vertices(lo, hi, rows, rhs)
        if not verts:
            piece = None
        else:
            vlo = [_frac_down(min(v[j] for v in verts)) for j in range(box.dim)]
            vhi = [_frac_up(max(v[j] for v in verts)) for j in range(box.dim)]
            tight = Box(np.maximum(vlo, box.lower), np.minimum(vhi, box.upper))
            piece = LinearPiece(tight, tuple(verts))
        if len(self._pieces) >= _PIECE_CACHE_SIZE:
            self._pieces.clear()
        self._pieces[key] = piece
        if piece is not None:
            self._pieces[(piece.box.lower.tobytes(), piece.box.upper.tobytes())] = piece
        return piece

    @property
    def dim(self) -> int:
        """Number of variables."""
        return self.box.dim

    def constraint_balls(self, balls: Sequence[arb]) -> list[arb]:
        """Ball enclosures of every ``h_k`` over the given coordinate balls."""
        if self._h_arb is None:
            return []
        return self._h_arb(*balls)

    def classify(self, box: Box) -> Classification:
        """Classify ``box`` against the region, rigorously.

        Returns
        -------
        Classification
            ``OUTSIDE`` if the box misses the bounding box or some ``h_k`` enclosure is
            entirely negative; ``INSIDE`` if the box lies in the bounding box and every
            enclosure is entirely ``>= 0``; ``BOUNDARY`` otherwise (also when an enclosure
            is not finite).
        """
        if not self.box.intersects(box):
            return Classification.OUTSIDE
        within = self.box.contains_box(box)
        if self._h_arb is None:
            return Classification.INSIDE if within else Classification.BOUNDARY
        inside = within
        for h in self._h_arb(*box.arb()):
            if h < 0:
                return Classification.OUTSIDE
            if not h >= 0:
                inside = False
        return Classification.INSIDE if inside else Classification.BOUNDARY

    def contains_point(self, z: Sequence[float] | np.ndarray) -> bool:
        """Rigorous membership of the float point ``z`` (every ``h_k`` proven ``>= 0``)."""
        z = np.asarray(z, dtype=float).ravel()
        if not self.box.contains(z):
            return False
        if self._h_arb is None:
            return True
        return all(h >= 0 for h in self._h_arb(*point_balls(z)))

    def feasible_mask(self, Z: np.ndarray) -> np.ndarray:
        """Float (not rigorous) membership of many points, for sampling; ``Z`` is (N, d).

        Points where a constraint evaluates to NaN count as outside.
        """
        Z = np.atleast_2d(np.asarray(Z, dtype=float))
        mask = np.all((Z >= self.box.lower) & (Z <= self.box.upper), axis=1)
        if self._h_np is not None and Z.shape[0]:
            with np.errstate(all="ignore"):
                h = self._h_np(*Z.T).reshape(len(self.constraints), Z.shape[0])
            mask &= np.all(h >= 0, axis=0)
        return mask

    def casadi_constraints(self, z) -> list:
        """The constraint expressions as CasADi expressions of the vector ``z`` (SX/MX)."""
        if not self.constraints:
            return []
        args = [z[i] for i in range(self.dim)]
        return [to_casadi(self.symbols, h, args) for h in self.constraints]
