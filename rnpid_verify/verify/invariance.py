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
simplification (cos q₁ cos q₂ + sin q₁ sin q₂) is not recognised; then nothing is reduced.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import sympy as sp
from flint import fmpq

from .boxes import Box, Region, _frac_down, _frac_up

__all__ = ["invariant_direction", "Reduction", "reduction_of"]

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


def invariant_direction(S: sp.Matrix, symbols) -> tuple[int, ...] | None:
    """An integer direction v with S(z + s·v) ≡ S(z), proved by exact substitution, or None.

    Directions tried, in order: the coordinate axes, e_j ± e_k, and (for three or more
    coordinates) the all-ones vector. A constant S (every direction) is not reduced."""
    symbols = tuple(symbols)
    d = len(symbols)
    entries = list(sp.Matrix(S))
    if d < 2 or all(not sp.sympify(e).free_symbols for e in entries):
        return None
    for v in _candidates(d):
        if _constant_along(entries, symbols, v):
            return v
    return None


@dataclass(frozen=True)
class Reduction:
    """S(z) = S̃(y): the coordinate ``k`` (with v_k ≠ 0) is moved to 0 along v, so
    y_j = z_j − (v_j / v_k) z_k for j ≠ k, and S̃ is S with z_k = 0."""

    direction: tuple[int, ...]
    k: int
    symbols: tuple[sp.Symbol, ...]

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


def reduction_of(S: sp.Matrix, symbols) -> Reduction | None:
    """The :class:`Reduction` of S along its first proved invariant direction, or None."""
    v = invariant_direction(S, symbols)
    if v is None:
        return None
    k = max(j for j, vj in enumerate(v) if vj)   # eliminate the last moving coordinate
    return Reduction(v, k, tuple(symbols))
