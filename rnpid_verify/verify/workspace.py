"""Ω of Assumption 1 as a :class:`~rnpid_verify.verify.boxes.Region` in joint space."""

from __future__ import annotations

import sympy as sp

from ..config import Config
from ..derivations.model import ArmModel, exact
from ..derivations.quantities import Quantities
from .boxes import Box, Region, half_space

__all__ = ["workspace_region"]


def workspace_region(config: Config, model: ArmModel, quantities: Quantities) -> Region:
    """The box [q_lower, q_upper] cut by the half-spaces a·q ≥ b and, with a singularity
    margin m > 0, by det(J)² ≥ m² and det(Ĵ)² ≥ m²."""
    ws = config.workspace
    constraints = [half_space(model.q, [exact(a) for a in hs.a], exact(hs.b))
                   for hs in ws.constraints]
    if ws.singularity_margin > 0:
        m2 = exact(ws.singularity_margin) ** 2
        constraints += [sp.expand(quantities.det_J**2 - m2),
                        sp.expand(quantities.det_Jhat**2 - m2)]
    return Region(Box(ws.q_lower, ws.q_upper), model.q, tuple(constraints))


def is_convex(config: Config) -> bool:
    """Ω is convex (a box cut by half-spaces) unless a singularity margin cuts it."""
    return config.workspace.singularity_margin == 0
