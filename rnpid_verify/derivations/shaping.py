"""Shaping function vectors s(·) ∈ F(m, ρ, ε, ·) of Definition 1, and T_s of (1).

This module is the one home of the three shapes; it evaluates them in every back end the
project uses (NumPy, CasADi, SymPy, arb balls). Each entry has slope ρ_i at 0 and linear
zone |x| < ε_i:

* ``saturation``: s(x) = ρ sat(x; ε) = ρ·max(−ε, min(ε, x));
* ``tanh``:       s(x) = ρ ε tanh(x / ε);
* ``sine``:       Arimoto's sine, s(x) = (2ρε/π) sin(πx / 2ε) for |x| ≤ ε, ±2ρε/π beyond.

With ε = ∞ (allowed for s_I, the paper's Sch.-B) every shape is the line ρx.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
import sympy as sp
from flint import arb

__all__ = ["ShapingFunction"]


@dataclass(frozen=True)
class ShapingFunction:
    """A function vector of Definition 1 (per-axis ρ_i, ε_i, m_i; SI units of its input)."""

    shape: str
    rho: tuple[float, ...]
    eps: tuple[float, ...]
    m: tuple[float, ...]

    @classmethod
    def from_config(cls, spec: dict) -> ShapingFunction:
        return cls(spec["shape"], tuple(map(float, spec["rho"])), tuple(map(float, spec["eps"])),
                   tuple(map(float, spec["m"])))

    @property
    def n(self) -> int:
        return len(self.rho)

    @property
    def bound(self) -> np.ndarray:
        """sup |s_i| per axis: ρε (saturation, tanh), 2ρε/π (sine); inf when ε = inf."""
        factor = 2.0 / math.pi if self.shape == "sine" else 1.0
        return np.array([factor * r * e for r, e in zip(self.rho, self.eps)])

    @property
    def pi(self) -> np.ndarray:
        """π_i = ρ_{I,i} ε_{I,i} of (54): the paper's bound of |s_{I,i}| (from (2))."""
        return np.array([r * e for r, e in zip(self.rho, self.eps)])

    def with_eps(self, eps) -> ShapingFunction:
        return ShapingFunction(self.shape, self.rho, tuple(map(float, eps)), self.m)

    # NumPy ------------------------------------------------------------------------------
    def values(self, x: np.ndarray) -> np.ndarray:
        """s(x) with axis 0 of ``x`` indexing the entries."""
        x = np.asarray(x, dtype=float)
        out = np.empty_like(x)
        for i, (r, e) in enumerate(zip(self.rho, self.eps)):
            out[i] = _np_entry(self.shape, x[i], r, e)
        return out

    def slopes(self, x: np.ndarray) -> np.ndarray:
        """Diagonal of T_s(x), (1); at the kinks of saturation the left-sided value 0."""
        x = np.asarray(x, dtype=float)
        out = np.empty_like(x)
        for i, (r, e) in enumerate(zip(self.rho, self.eps)):
            if math.isinf(e):
                out[i] = r
            elif self.shape == "saturation":
                out[i] = np.where(np.abs(x[i]) < e, r, 0.0)
            elif self.shape == "tanh":
                out[i] = r / np.cosh(x[i] / e) ** 2
            else:
                out[i] = np.where(np.abs(x[i]) < e, r * np.cos(np.pi * x[i] / (2 * e)), 0.0)
        return out

    def inverse(self, y: np.ndarray) -> np.ndarray:
        """A point x with s(x) = y (the smallest |x|); NaN where |y| ≥ sup |s|."""
        y = np.asarray(y, dtype=float)
        out = np.full_like(y, np.nan)
        for i, (r, e) in enumerate(zip(self.rho, self.eps)):
            b = self.bound[i]
            ok = np.abs(y[i]) < b
            if self.shape == "saturation" or math.isinf(e):
                out[i] = np.where(ok, y[i] / r, np.nan)
            elif self.shape == "tanh":
                out[i] = np.where(ok, e * np.arctanh(np.clip(y[i] / b, -1, 1)), np.nan)
            else:
                out[i] = np.where(ok, 2 * e / np.pi * np.arcsin(np.clip(y[i] / b, -1, 1)),
                                  np.nan)
        return out

    # CasADi -----------------------------------------------------------------------------
    def casadi(self, x):
        """s(x) for a CasADi column vector."""
        return ca.vertcat(*[_ca_entry(self.shape, x[i], r, e)
                            for i, (r, e) in enumerate(zip(self.rho, self.eps))])

    # SymPy ------------------------------------------------------------------------------
    def sympy(self, x) -> sp.Matrix:
        return sp.Matrix([_sp_entry(self.shape, x[i], r, e)
                          for i, (r, e) in enumerate(zip(self.rho, self.eps))])

    def sympy_slope(self, i: int, x: sp.Expr) -> sp.Expr:
        """ds_i/dx at x, the i-th diagonal entry of T_s (1), as a SymPy expression."""
        t = sp.Dummy("t")
        return sp.diff(_sp_entry(self.shape, t, self.rho[i], self.eps[i]), t).subs(t, x)

    # Balls ------------------------------------------------------------------------------
    def ball(self, i: int, x: arb) -> arb:
        """An enclosure of s_i over the ball x (s_i is increasing: evaluate the ends)."""
        lo, hi = arb(x.lower()), arb(x.upper())
        return _arb_entry(self.shape, lo, self.rho[i], self.eps[i]).union(
            _arb_entry(self.shape, hi, self.rho[i], self.eps[i]))

    def secant_ball(self, i: int, x: arb) -> arb:
        """An enclosure of s_i(x)/x over the ball x, with the value ρ_i at x = 0.

        For every shape the secant is even and non-increasing in |x| (s_i is concave on
        x ≥ 0 with s_i(0) = 0), so its range is [sec(max|x|), sec(min|x|)]."""
        r, e = self.rho[i], self.eps[i]
        a_hi, a_lo = x.abs_upper(), x.abs_lower()
        return _arb_secant(self.shape, arb(a_hi), r, e).union(
            _arb_secant(self.shape, arb(a_lo), r, e))

    def jet_ball(self, i: int, x: arb) -> tuple[arb, arb, arb] | None:
        """Enclosures of s_i, s_i′ and s_i″ over the ball x, or ``None`` when x holds a
        point where s_i is not twice differentiable (a kink of saturation, the ends
        |x| = ε of sine's zone): what a second-order Taylor form of s_i∘D needs."""
        r, e = arb(repr(self.rho[i])), self.eps[i]
        if math.isinf(e):
            return r * x, r, arb(0)
        e_ = arb(repr(e))
        if self.shape == "tanh":
            th = (x / e_).tanh()
            return r * e_ * th, r * (1 - th * th), -2 * r / e_ * th * (1 - th * th)
        if x > e_ or x < -e_:  # wholly in a flat zone
            return arb(_arb_entry(self.shape, x, self.rho[i], e)), arb(0), arb(0)
        if not (x < e_ and x > -e_):  # x straddles a kink
            return None
        if self.shape == "saturation":
            return r * x, r, arb(0)
        k = arb.pi() / (2 * e_)
        return (r / k * (k * x).sin(), r * (k * x).cos(), -r * k * (k * x).sin())

    def slope_set(self, i: int) -> tuple[float, ...] | tuple[str, float, float]:
        """The values the i-th diagonal entry of T_s can take: a finite set for saturation
        ({0, ρ}), an interval ("interval", lo, hi) otherwise (tanh: (0, ρ]; sine: [0, ρ])."""
        r, e = self.rho[i], self.eps[i]
        if math.isinf(e):
            return (r,)
        if self.shape == "saturation":
            return (0.0, r)
        return ("interval", 0.0, r)


def _np_entry(shape, x, r, e):
    if math.isinf(e):
        return r * x
    if shape == "saturation":
        return r * np.clip(x, -e, e)
    if shape == "tanh":
        return r * e * np.tanh(x / e)
    return 2 * r * e / np.pi * np.sin(np.pi / 2 * np.clip(x / e, -1, 1))


def _ca_entry(shape, x, r, e):
    if math.isinf(e):
        return r * x
    if shape == "saturation":
        return r * ca.fmax(-e, ca.fmin(e, x))
    if shape == "tanh":
        return r * e * ca.tanh(x / e)
    return 2 * r * e / np.pi * ca.sin(np.pi / 2 * ca.fmax(-1, ca.fmin(1, x / e)))


def _sp_entry(shape, x, r, e):
    r_, e_ = sp.Rational(repr(r)), sp.Rational(repr(e)) if not math.isinf(e) else sp.oo
    if math.isinf(e):
        return r_ * x
    if shape == "saturation":
        return r_ * sp.Max(-e_, sp.Min(e_, x))
    if shape == "tanh":
        return r_ * e_ * sp.tanh(x / e_)
    return 2 * r_ * e_ / sp.pi * sp.sin(sp.pi / 2 * sp.Max(-1, sp.Min(1, x / e_)))


def _arb_entry(shape, x: arb, r, e) -> arb:
    r_ = arb(repr(r))
    if math.isinf(e):
        return r_ * x
    e_ = arb(repr(e))
    if shape == "saturation":
        return r_ * x.min(e_).max(-e_)
    if shape == "tanh":
        return r_ * e_ * (x / e_).tanh()
    u = (x / e_).min(arb(1)).max(arb(-1))
    return 2 * r_ * e_ / arb.pi() * (arb.pi() / 2 * u).sin()


def _arb_secant(shape, a: arb, r, e) -> arb:
    """s(a)/a for an exact a ≥ 0 (value ρ at 0)."""
    r_ = arb(repr(r))
    if a.is_zero() or math.isinf(e):
        return r_
    return _arb_entry(shape, a, r, e) / a
