"""Ω of Assumption 1 as a :class:`~rnpid_verify.verify.boxes.Region` in joint space."""

from __future__ import annotations

import numpy as np
import sympy as sp

from ..config import Config
from ..derivations.model import ArmModel, exact
from ..derivations.quantities import Quantities
from ..errors import ConfigError
from .boxes import Box, Classification, Region, half_space

__all__ = ["workspace_region", "is_convex", "point_of_workspace"]

# Candidate points tried before the emptiness search, and that search's box budget.
EMPTINESS_SAMPLES = 4096
EMPTINESS_BOXES = 20000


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


def point_of_workspace(config: Config, region: Region, hints=()) -> np.ndarray:
    """A point proved (in ball arithmetic) to lie in Ω, or :class:`ConfigError`.

    Every statement "… on all of Ω" is vacuous on an empty Ω, so an Ω that the constraints
    or the singularity margin empty is bad input, not a certificate. Candidates are the
    ``hints`` (q(0)), the box centre and vertices and random points; when none is in Ω, a
    rigorous cover by boxes proved outside Ω names the key that empties it. When neither a
    point nor a proof is found, Ω is still refused: nothing on it could be checked.
    """
    box = region.box
    rng = np.random.default_rng(config.simulation.seed)
    parts = [np.atleast_2d(np.asarray(h, float)) for h in hints if h is not None]
    parts += [box.mid[None, :], box.vertices(), box.sample(EMPTINESS_SAMPLES, rng)]
    piece = region.linear_piece(box) if region.has_linear_constraints else None
    if piece is not None:  # an Ω thinner than the samples may still have these corners
        parts.append(piece.vertex_points())
    Z = np.vstack(parts)
    for z in Z[region.feasible_mask(Z)]:
        if region.contains_point(z):
            return z
    key = "workspace.constraints" if (region.has_linear_constraints
                                      and region.linear_piece(box) is None) else (
        "workspace.singularity_margin" if config.workspace.singularity_margin > 0
        else "workspace.constraints")
    stack, boxes = [box], 0
    while stack and boxes < EMPTINESS_BOXES:
        b = stack.pop()
        boxes += 1
        cls = region.classify(b)
        if cls is Classification.OUTSIDE:
            continue
        if region.contains_point(b.mid):
            return b.mid
        stack.extend(b.split())
    if not stack:
        what = ("the margin |det| ≥ m excludes every point; lower it"
                if key.endswith("singularity_margin") else "loosen the half-spaces a·q ≥ b")
        raise ConfigError(f"Ω is empty (a cover of [q_lower, q_upper] by {boxes} box(es), "
                          f"each proved outside Ω): {what}", key)
    raise ConfigError(f"no point of Ω was found ({len(Z)} candidates, {boxes} boxes); Ω is "
                      f"empty or too thin to check anything on it", key)
