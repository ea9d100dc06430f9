"""Directions along which a matrix function does not change, and the search they save.

Many of Theorem 1's quantities do not depend on every coordinate of q: for a planar arm in
absolute angles, M(q), ‖Ĵ⁻¹(q)‖ and ‖Ĵ⁻ᵀ(q)M(q)‖ depend on q₁ − q₂ only; in relative angles
they do not depend on q₁. When Ω is cut by a slanted constraint such as q₁ − q₂ ≥ 0.1, such
a function takes its extreme value on a whole segment, and a branch and bound over boxes
in q must cover that segment with boxes as narrow as the tolerance: thousands of boxes, or
the whole budget, for what is a one-dimensional question.

:func:`invariant_direction` proves (symbolically) that S(z + s·v) = S(z) for all s, and
:class:`Reduction` turns sup_Ω λ_max(S) into a search over the image of Ω under the linear
map that forgets v: S(z) = S̃(y), y = L(z), so sup_Ω λ_max(S) ≤ sup over any box Y ⊇ L(Ω)
of λ_max(S̃), an upper bound that the search in q uses as a cap (see
:func:`~.branch_and_bound.maximize`). The lower bound and the witness still come from
points of Ω itself, so nothing but the upper bound rests on the reduction.

The proof of invariance is exact: each entry is rewritten with z → z + s·v, and SymPy's
automatic canonicalisation (which cancels s − s in every argument, e.g. cos(q₁ + s − q₂ − s)
→ cos(q₁ − q₂)) must leave no s. An entry written so that s only cancels after
simplification (cos q₁ cos q₂ + sin q₁ sin q₂) is not recognised by that test.

The search needs less than a constant matrix: only λ_max and λ_min matter, so it is enough
that the *spectrum* of S is constant along v. In absolute joint angles Ĵ(q + s·(1, 1)) =
R(s)Ĵ(q) with R(s) a rotation, so Ĵ⁻ᵀAĴ⁻¹ (A constant along v) becomes R(s)Ĵ⁻ᵀAĴ⁻¹R(s)ᵀ:
the matrix moves, its eigenvalues do not. :func:`spectrally_invariant_direction` proves
that the coefficients of the characteristic polynomial (the sums e_k of the principal
k × k minors) do not change along v, by exact algebra: each e_k, with its sines and cosines
expanded into those of single angles, is a rational function N/D over ℚ of the angles x, their
sines S_x and cosines C_x; its derivative along v is Σ_x v_x (∂/∂x + C_x ∂/∂S_x − S_x ∂/∂C_x),
and the numerator D·∂_vN − N·∂_vD must reduce to the zero polynomial modulo the relations
S_x² + C_x² − 1 (a Gröbner basis: their leading terms S_x² are coprime), so that it vanishes
wherever the angles are real. Then along the line z + s·v, e_k is a meromorphic function of s
whose derivative vanishes, hence one constant wherever it is defined: S(z) and S̃(L(z)) have
the same characteristic polynomial and the same eigenvalues. Anything else in the entries
(other functions of q, floats, fractional multiples of an angle) leaves the direction unproved.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass

import numpy as np
import sympy as sp
from flint import fmpq

from ..user_cache import cached_value
from .boxes import Box, Region, _frac_down, _frac_up

__all__ = ["invariant_direction", "spectrally_invariant_direction", "Reduction",
           "reduction_of"]

_S = sp.Symbol("_s_invariance")


def _candidates(d: int) -> list[tuple[int, ...]]:
    """Coordinate axes, then sums and differences of two axes, then the all-ones vector."""
    axes = [tuple(int(i == k) for i in range(d)) for k in range(d)]
    pairs = [tuple(int(i in (j, k)) * (1 if i == j else sign) for i in range(d))
             for j, k in itertools.combinations(range(d), 2) for sign in (1, -1)]
    ones = [tuple([1] * d)] if d > 2 else []
    return axes + pairs + ones


def _constant_along(entries, symbols, v) -> bool:
    shift = {z: z + vk * _S for z, vk in zip(symbols, v) if vk}
    return all(_S not in sp.sympify(e).xreplace(shift).free_symbols for e in entries)


def invariant_direction(S: sp.Matrix, symbols, constants=()) -> tuple[int, ...] | None:
    """An integer direction v with S(z + s·v) ≡ S(z), proved by exact substitution, or None.

    Directions tried, in order: the coordinate axes, e_j ± e_k, and (for three or more
    coordinates) the all-ones vector. An S constant in z (every direction; ``constants``
    are not variables) is not reduced."""
    symbols = tuple(symbols)
    d = len(symbols)
    entries = list(sp.Matrix(S))
    if d < 2 or all(not sp.sympify(e).free_symbols - set(constants) for e in entries):
        return None
    for v in _candidates(d):
        if _constant_along(entries, symbols, v):
            return v
    return None


# The exact algebra is attempted for characteristic polynomials of degree at most this: it
# grows fast with the degree (a 3 × 3 Ĵ⁻ᵀM of the three-link arm took longer than the
# searches it would save), while 2 × 2 matrices and norm embeddings of 2 × 2 blocks take
# 0.01-0.3 s.
MAX_DEGREE = 2


def _spectrum_matrix(S: sp.Matrix) -> sp.Matrix:
    """A matrix whose characteristic polynomial fixes the spectrum of S: for a norm embedding
    [[0, A], [Aᵀ, 0]] (eigenvalues ±σ(A) and zeros) the smaller Gram matrix of A, else S."""
    n = S.rows
    for k in range(1, n):
        if S[:k, :k].is_zero_matrix and S[k:, k:].is_zero_matrix:
            A = S[:k, k:]
            return A * A.T if k <= n - k else A.T * A
    return S


def _characteristic_coefficients(S: sp.Matrix) -> list[sp.Expr]:
    """e_1, ..., e_n of S: the sums of its principal k × k minors (det(λI − S) =
    Σ_k (−1)^k e_k λ^(n−k)), which fix the spectrum."""
    n = S.rows
    return [sp.Add(*[S.extract(list(c), list(c)).det(method="berkowitz")
                     for c in itertools.combinations(range(n), k)])
            for k in range(1, n + 1)]


class _TrigFractions:
    """Expressions in sin and cos of the symbols as fractions of polynomials over ℚ in the
    sines S_x and cosines C_x (numbers sin c, cos c get their own pair), with the relations
    S_x² + C_x² − 1; ``None`` from :meth:`convert` when an expression is not of that kind."""

    def __init__(self, symbols: tuple[sp.Symbol, ...], constants: tuple[sp.Symbol, ...] = ()):
        self.symbols, self.constants = symbols, constants
        self.pairs = {z: (sp.Dummy(f"S_{z}"), sp.Dummy(f"C_{z}")) for z in symbols}

    def convert(self, exprs: list[sp.Expr]):
        from sympy.polys.fields import field
        from sympy.polys.orderings import lex

        exprs = [sp.expand_trig(sp.sympify(e)) for e in exprs]
        if any(e.has(sp.Float) for e in exprs):
            return None
        rep = {}
        pairs = dict(self.pairs)
        for e in exprs:
            for f in e.atoms(sp.sin, sp.cos):
                a = f.args[0]
                if a.free_symbols:
                    if a not in self.pairs:   # sin(q/2), sin(q₁q₂), sin(μ): not an angle sum
                        return None
                elif a not in pairs:
                    pairs[a] = (sp.Dummy("S_c"), sp.Dummy("C_c"))
        for a, (S_a, C_a) in pairs.items():
            rep[sp.sin(a)] = S_a
            rep[sp.cos(a)] = C_a
        exprs = [e.xreplace(rep) for e in exprs]
        # a constant (a parameter of S) is one more indeterminate: an identity in it holds
        # for each of its values
        gens = [*self.symbols, *self.constants] + [g for pair in pairs.values() for g in pair]
        try:
            K, *_ = field(gens, sp.QQ, lex)
            values = [K.from_expr(e) for e in exprs]
        except (sp.polys.polyerrors.PolynomialError, ValueError, TypeError):
            return None      # another function or an irrational number in an entry
        self.relations = [K.from_expr(S_a**2 + C_a**2 - 1).numer for S_a, C_a in pairs.values()]
        self.moving = [(K.from_expr(z).numer, K.from_expr(S_z).numer, K.from_expr(C_z).numer)
                       for z, (S_z, C_z) in self.pairs.items()]
        return values

    def constant_along(self, value, v: tuple[int, ...]) -> bool:
        """Whether the derivative of ``value`` along v reduces to zero on the torus."""
        N, D = value.numer, value.denom
        dN = dD = N.ring.zero
        for vz, (z, s, c) in zip(v, self.moving):
            if vz:   # d/dz of z, sin z, cos z: 1, cos z, −sin z
                dN += vz * (N.diff(z) + c * N.diff(s) - s * N.diff(c))
                dD += vz * (D.diff(z) + c * D.diff(s) - s * D.diff(c))
        return (D * dN - N * dD).rem(self.relations) == 0


def spectrally_invariant_direction(S: sp.Matrix, symbols, constants=()
                                   ) -> tuple[int, ...] | None:
    """An integer direction v along which the spectrum of S is proved constant (see the
    module docstring), or None; ``constants``: other symbols of S (parameters), for every
    value of which the proof holds. The candidates are those of
    :func:`invariant_direction`; matrices whose spectrum needs a characteristic polynomial
    of degree above :data:`MAX_DEGREE` are not tried."""
    symbols = tuple(symbols)
    S = _spectrum_matrix(sp.Matrix(S))
    if len(symbols) < 2 or not S.free_symbols - set(constants) or S.rows > MAX_DEGREE:
        return None
    algebra = _TrigFractions(symbols, tuple(constants))
    coefficients = algebra.convert(_characteristic_coefficients(S))
    if coefficients is None:
        return None
    for v in _candidates(len(symbols)):
        if all(algebra.constant_along(c, v) for c in coefficients):
            return v
    return None


@dataclass(frozen=True)
class Reduction:
    """S(z) ~ S̃(y): the coordinate ``k`` (with v_k ≠ 0) is moved to 0 along v, so
    y_j = z_j − (v_j / v_k) z_k for j ≠ k, and S̃ is S with z_k = 0. ``spectral``: S̃(L(z))
    has the eigenvalues of S(z) (and need not equal it)."""

    direction: tuple[int, ...]
    k: int
    symbols: tuple[sp.Symbol, ...]
    spectral: bool = False

    @property
    def kept(self) -> tuple[sp.Symbol, ...]:
        return tuple(z for j, z in enumerate(self.symbols) if j != self.k)

    def reduce(self, S: sp.Matrix) -> sp.Matrix:
        """S̃(y) in the kept symbols (y_j named as z_j)."""
        return sp.Matrix(S).xreplace({self.symbols[self.k]: sp.S.Zero})

    def image_box(self, region: Region) -> Box | None:
        """A box Y ⊇ L(region), outward-rounded: the exact range of each y_j over the
        vertices of box ∩ {affine constraints} (L is linear and that polytope is the hull of
        its vertices; non-affine constraints only shrink the region, so Y still contains
        its image). None when the polytope is empty."""
        piece = region.linear_piece(region.box)
        if piece is None:
            return None
        v, k = self.direction, self.k
        lo, hi = [], []
        for j in range(len(self.symbols)):
            if j == k:
                continue
            c = fmpq(v[j], v[k])
            ys = [vert[j] - c * vert[k] for vert in piece.vertices]
            lo.append(_frac_down(min(ys)))
            hi.append(_frac_up(max(ys)))
        return Box(np.array(lo, dtype=float), np.array(hi, dtype=float))


def reduction_of(S: sp.Matrix, symbols, constants=()) -> Reduction | None:
    """The :class:`Reduction` of S along its first proved invariant direction (the matrix
    itself, else its spectrum), or None; ``constants``: other symbols of S (parameters).
    Proved once per matrix: kept for the process (the same S is bounded again for other
    values of its parameters, other workspaces and designs) and on disk for later runs
    (:mod:`rnpid_verify.user_cache`, ``invariance/``: the answer of this module's code for
    exactly this S, symbols and constants)."""
    return _reduction_of(sp.ImmutableMatrix(S), tuple(symbols), tuple(constants))


@functools.lru_cache(maxsize=256)
def _reduction_of(S: sp.ImmutableMatrix, symbols: tuple, constants: tuple
                  ) -> Reduction | None:
    v, spectral = cached_value("invariance", "direction", __file__, (S, symbols, constants),
                               lambda: _proved_direction(S, symbols, constants))
    if v is None:
        return None
    k = max(j for j, vj in enumerate(v) if vj)   # eliminate the last moving coordinate
    return Reduction(v, k, tuple(symbols), spectral)


def _proved_direction(S: sp.ImmutableMatrix, symbols: tuple, constants: tuple
                      ) -> tuple[tuple[int, ...] | None, bool]:
    """(the first proved invariant direction or None, whether it is the spectrum's)."""
    v = invariant_direction(S, symbols, constants)
    if v is not None:
        return tuple(int(x) for x in v), False
    v = spectrally_invariant_direction(S, symbols, constants)
    return (None if v is None else tuple(int(x) for x in v)), True
