"""The result of a feasibility map (a 2-D grid, or a 1-D slice when ``y_param`` is None)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["MapResult", "MAP_PARAMETERS"]

# Parameters a map may sweep. A gain K is swept as K = k·K̂ with K̂ the configured matrix
# divided by its largest eigenvalue (so a configured scalar gain k0·I sweeps k·I).
MAP_PARAMETERS = ("p", "K_p", "K_v", "K_I", "alpha", "eps_I", "rho", "eps", "m")


@dataclass(frozen=True, eq=False)
class MapResult:
    """Conditions of Theorem 1 and Section 2.3 over a grid of two (or one) parameters.

    Arrays have shape ``(len(y), len(x))`` (``(len(x),)`` for a slice). ``statuses`` maps a
    row id (a condition's stable id "28", "33", "34_damping", ..., or "22" and
    "assumption_1") to an array of "HOLDS"/"FAILS"/"INCONCLUSIVE"; ``margins`` to float
    margins (NaN where none); ``labels`` to the equation label shown to readers;
    ``binding`` holds the id of the row that decides each point (the failing or the
    smallest-margin one);
    ``certified`` is True only where every condition HOLDS with rigorous constants;
    ``p_max`` is the largest certifiable p per point (NaN where none exists), when p is a
    free quantity of the map.
    """

    name: str
    x_param: str
    x: np.ndarray
    y_param: str | None
    y: np.ndarray | None
    statuses: dict[str, np.ndarray]
    margins: dict[str, np.ndarray]
    binding: np.ndarray
    certified: np.ndarray
    p_max: np.ndarray | None = None
    design_point: tuple[float, float | None] = (float("nan"), None)
    config_p: float | None = None
    units: dict[str, str] = field(default_factory=dict)
    notes: str = ""
    labels: dict[str, str] = field(default_factory=dict)
