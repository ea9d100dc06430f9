"""Symbolic forms of the quantities whose workspace suprema Theorem 1 uses.

Each is a SymPy expression in the joint symbols q and, where the paper's definition involves
the equilibrium q_e, in the symbols ``qe1..qen``: the verifier substitutes an enclosure of
q_e (a ball) for them, so the bounds hold for the true q_e and not only for a rounded one.
Numerators of the ratios (9), (11), (15) vanish at q = q_e for every q_e, which is what the
mean-value enclosures near q_e rely on.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import sympy as sp

from ..user_cache import cached_value
from .deadline import simplification_deadline
from .model import ArmModel

__all__ = ["Quantities", "bound_quantities", "inverse", "equilibrium_symbols", "symmetric_part"]


def equilibrium_symbols(n: int) -> tuple[sp.Symbol, ...]:
    return tuple(sp.symbols(f"qe1:{n + 1}", real=True))


def symmetric_part(A: sp.Matrix) -> sp.Matrix:
    """(A + Aᵀ)/2: equal to A when A is symmetric, and symmetric term by term as SymPy sees
    it (products such as Ĵ⁻ᵀMĴ⁻¹ are symmetric only after simplification)."""
    return (A + A.T) / 2


def inverse(A: sp.Matrix) -> sp.Matrix:
    """A⁻¹ as adjugate / determinant (no pivoting branches, one rational form)."""
    det = sp.simplify(A.det())
    return A.adjugate() / det


@dataclass(frozen=True, eq=False)
class Quantities:
    """The bound quantities of (8)-(16), (32), (33), (34) and η, in q (and q_e symbols)."""

    q: tuple[sp.Symbol, ...]
    qe: tuple[sp.Symbol, ...]
    Jhat_inv: sp.Matrix          # Ĵ⁻¹(q)
    Jhat_invT: sp.Matrix         # Ĵ⁻ᵀ(q)
    jacobian_error: sp.Matrix    # J(q) − Ĵ(q), (32)
    Jhat_invT_M: sp.Matrix       # Ĵ⁻ᵀ(q) M(q), in η
    Jhat_invT_M_Jhat_inv: sp.Matrix  # Ĵ⁻ᵀ M Ĵ⁻¹, (33)
    gravity_term: sp.Matrix      # Ĵ⁻ᵀ(q)[g(q) − g(q_e)], (9)-(10)
    jacobian_term: sp.Matrix     # Ĵ⁻ᵀ(q)[I − Ĵᵀ(q)Ĵ⁻ᵀ(q_e)]g(q_e), (11)-(12)
    jacobian_term_printed: sp.Matrix  # the same with Ĵ(q) as printed in (11)-(12)
    upsilon: sp.Matrix           # Υ = Ĵ⁻ᵀ(q)g(q) − Ĵ⁻ᵀ(q_e)g(q_e), (13)
    x_error: sp.Matrix           # x̃ = x(q) − x(q_e) (= x(q) − x_d at the true q_e), (4)
    det_J: sp.Expr
    det_Jhat: sp.Expr

    def at_equilibrium(self, expr: sp.Matrix) -> sp.Matrix:
        """``expr`` with q replaced by the q_e symbols."""
        return expr.subs(dict(zip(self.q, self.qe)), simultaneous=True)


def bound_quantities(model: ArmModel) -> Quantities:
    """The quantities of :class:`Quantities` for ``model``; a printed Ĵ is inverted under the
    time limit of :mod:`.deadline` (raising ``ConfigError`` for
    ``estimate.jacobian_printed`` past it). Derived once per model: they do not depend on
    the workspace, the gains or q_e. The simplified determinants are most of the work (0.2 s
    of a two-link certificate's 2 s), so the quantities are kept on disk for later runs
    (:func:`rnpid_verify.user_cache.cached_value`, ``symbolic/``), named by the structure of
    what they are made of (J, Ĵ, M, g, x and q), this module's code and SymPy's version."""
    return model.memo("quantities", lambda: cached_value(
        "symbolic", "quantities", __file__, _source(model), lambda: _derived_quantities(model)))


def _source(model: ArmModel) -> str:
    """What :func:`_derived_quantities` reads of ``model``, as a name: ``srepr`` (pickles of
    equal matrices differ in how they share subexpressions)."""
    return sp.srepr((*(sp.ImmutableMatrix(m) for m in (model.J, model.Jhat, model.M, model.g,
                                                        model.x)), tuple(model.q)))


def _derived_quantities(model: ArmModel) -> Quantities:
    q, n = model.q, model.n
    qe = equilibrium_symbols(n)
    to_e = dict(zip(q, qe))
    printed = model.Jhat_printed is not None and model.Jhat is model.Jhat_printed
    with (simplification_deadline("estimate.jacobian_printed") if printed
          else contextlib.nullcontext()):
        Jhat_inv = inverse(model.Jhat)
        det_Jhat = sp.simplify(model.Jhat.det())
    Jhat_invT = Jhat_inv.T
    Jhat_invT_e = Jhat_invT.subs(to_e, simultaneous=True)
    g_e = model.g.subs(to_e, simultaneous=True)
    eye = sp.eye(n)
    # Products stay unsimplified: code generation shares subexpressions (cse), and SymPy's
    # trigonometric simplification of these rational forms costs seconds for nothing.
    Jhat_invT_M = Jhat_invT * model.M
    return Quantities(
        q=q, qe=qe,
        Jhat_inv=Jhat_inv,
        Jhat_invT=Jhat_invT,
        jacobian_error=model.J - model.Jhat,
        Jhat_invT_M=Jhat_invT_M,
        Jhat_invT_M_Jhat_inv=symmetric_part(Jhat_invT_M * Jhat_inv),
        gravity_term=Jhat_invT * (model.g - g_e),
        jacobian_term=Jhat_invT * (eye - model.Jhat.T * Jhat_invT_e) * g_e,
        jacobian_term_printed=Jhat_invT * (eye - model.Jhat * Jhat_invT_e) * g_e,
        upsilon=Jhat_invT * model.g - Jhat_invT_e * g_e,
        x_error=model.x - model.x.subs(to_e, simultaneous=True),
        det_J=sp.simplify(model.J.det()),
        det_Jhat=det_Jhat,
    )
