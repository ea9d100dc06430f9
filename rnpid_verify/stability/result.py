"""What the stability stage answers, as records with stable fields (``certificate.json``'s
``closed_loop``). Prose about them is built in :mod:`rnpid_verify.explain`, never here."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum, StrEnum
from typing import Any

__all__ = ["StabilityStatus", "RestKind", "LocalStability", "RegionOfAttraction",
           "RestingPoint", "BasinOutcome", "BasinMap", "ClosedLoopResult"]


class BasinOutcome(IntEnum):
    """The negative outcome codes of a basin start; an outcome k >= 0 is the index of the
    resting point it converged to."""

    NOT_SETTLED = -1
    FAILED = -2
    START_OUTSIDE = -3      # a grid point outside Ω, not simulated


START_OUTSIDE = BasinOutcome.START_OUTSIDE


class StabilityStatus(StrEnum):
    PROVED = "PROVED"
    REFUTED = "REFUTED"
    INCONCLUSIVE = "INCONCLUSIVE"
    NOT_ATTEMPTED = "NOT_ATTEMPTED"


class RestKind(StrEnum):
    EQUILIBRIUM = "equilibrium"                  # q̇ = 0, ẇ = 0: x̃ = 0
    RESTING_WITH_DRIFT = "resting_with_drift"    # q̇ = 0, x̃ ≠ 0, s_I at its bound


@dataclass(frozen=True)
class LocalStability:
    """Local exponential stability of a resting point, from the linearisation A enclosed
    in ball arithmetic over the point's enclosure.

    ``state``: the coordinates of A ("q, qd, w" or the reduced "q, qd, w_N" with s_I held at
    its bound on the drifting axes); ``P``: the Lyapunov matrix (AᵀP + PA = −I solved in
    floating point, then P ≻ 0 and AᵀP + PA ≺ 0 proved in ball arithmetic for every A in
    the enclosure); ``spectral_abscissa`` [lo, hi] encloses max Re λ(A) (None when the
    eigenvalues could not be isolated); ``slowest_time_constant_s`` = −1/max Re λ [s]."""

    status: StabilityStatus
    state: str
    spectral_abscissa: tuple[float, float] | None = None
    slowest_time_constant_s: float | None = None
    P: tuple[tuple[float, ...], ...] | None = None
    detail: str = ""


@dataclass(frozen=True)
class RegionOfAttraction:
    """{z : (z − z_e)ᵀ P (z − z_e) ≤ level} on which V̇ < 0 except at z_e, proved by branch
    and bound (``boxes``); ``semi_axes`` of the ellipsoid's projection on the joint angles
    [rad] and on the task coordinates (first order) [m]; ``contains_q0``: whether the
    config's initial state (q(0), q̇(0), w(0)) lies in it; ``cap``: the largest level whose
    ellipsoid fits Ω × velocity × integrator bounds. ``semi_axes`` has the keys
    ``joint_rad``, ``task_m`` and ``velocity_rad_s`` (one entry per joint);
    ``refuted_level``: a level at which a sample has V̇ ≥ 0 (no larger level can hold)."""

    status: StabilityStatus
    level: float | None = None
    semi_axes: dict[str, list[float]] = field(default_factory=dict)
    contains_q0: bool = False
    boxes: int = 0
    method: str = ""
    cap: float | None = None
    refuted_level: float | None = None
    detail: str = ""


@dataclass(frozen=True)
class RestingPoint:
    """A configuration at which the closed loop can stay at rest (q̇ = 0 for ever).

    ``kind``: an equilibrium of the full state (x̃ = 0, ẇ = 0) or a rest with drift (x̃ ≠ 0
    on ``drifting_axes``, where w runs off while s_I sits at its bound); ``q`` [rad] and ``w``
    (None on drifting axes and where s_I is flat) are the centres of enclosures of radius
    ``enclosure_radius`` proved (Krawczyk) to hold exactly one solution; ``s_I`` the integral
    term's value there; ``x_error`` = x(q) − x_d [m] and ``x_error_m`` its norm."""

    kind: RestKind
    q: tuple[float, ...]
    w: tuple[float | None, ...]
    s_I: tuple[float, ...]
    drifting_axes: tuple[int, ...]
    x_error: tuple[float, ...]
    x_error_m: float
    intended: bool
    in_workspace: bool | None
    enclosure_radius: float
    local_stability: LocalStability
    region_of_attraction: RegionOfAttraction | None = None


@dataclass(frozen=True)
class BasinMap:
    """Where simulated starts go: q(0) on a grid over Ω's box in the joints ``axes`` (others
    at q_e), q̇(0) = 0, w(0) = 0, the nominal loop (no friction, disturbance or noise).

    ``outcome[i][j]`` for start (q_axes[0] = values[0][i], q_axes[1] = values[1][j]):
    the index of the resting point it converged to, −1 for not settled, −2 for a failed
    run, −3 for a grid point outside Ω (not simulated); ``final_error`` [m];
    ``left_workspace`` whether it left Ω; ``time_in_workspace`` the fraction of the run
    spent in Ω. The fractions count the simulated starts only."""

    axes: tuple[int, int]
    values: tuple[tuple[float, ...], tuple[float, ...]]
    outcome: tuple[tuple[int, ...], ...]
    final_error: tuple[tuple[float, ...], ...]
    left_workspace: tuple[tuple[bool, ...], ...]
    time_in_workspace: tuple[tuple[float, ...], ...]
    t_final: float
    tolerance: float
    file: str = "basin.csv"
    intended: int | None = None     # the outcome that is the intended equilibrium, if any

    @property
    def grid(self) -> tuple[int, int]:
        return (len(self.values[0]), len(self.values[1]))

    def _simulated(self):
        return [(o, left) for orow, lrow in zip(self.outcome, self.left_workspace)
                for o, left in zip(orow, lrow) if o != START_OUTSIDE]

    @property
    def fraction_converged(self) -> float:
        """The share of simulated starts that reached the intended equilibrium (0 when
        there is none)."""
        runs = self._simulated()
        if not runs or self.intended is None:
            return 0.0
        return sum(o == self.intended for o, _ in runs) / len(runs)

    @property
    def fraction_left_workspace(self) -> float:
        runs = self._simulated()
        return sum(bool(left) for _, left in runs) / len(runs) if runs else 0.0

    def summary(self) -> dict[str, Any]:
        return {"grid": list(self.grid), "axes": list(self.axes),
                "intended": self.intended, "fraction_converged": self.fraction_converged,
                "fraction_left_workspace": self.fraction_left_workspace,
                "t_final_s": self.t_final, "tolerance_m": self.tolerance, "file": self.file}


@dataclass(frozen=True)
class ClosedLoopResult:
    """The closed loop's resting points over ``joint_box``, their local stability and
    regions of attraction, and the basin map; independent of Theorem 1.

    ``equilibria_complete``: proved that no other resting point exists in the searched set
    (joint box × the range of s_I), by a branch and bound of ``search_boxes`` boxes."""

    law: str
    joint_box: tuple[tuple[float, ...], tuple[float, ...]]
    equilibria: tuple[RestingPoint, ...]
    equilibria_complete: bool
    search_boxes: int
    search_detail: str = ""
    basin: BasinMap | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    covered: bool = True        # False: the configured law is not one the stage analyses

    @property
    def intended(self) -> RestingPoint | None:
        return next((e for e in self.equilibria if e.intended), None)

    def to_json(self) -> dict[str, Any]:
        """``closed_loop`` of certificate.json (the basin's grid data goes to its own file)."""
        from ..certificate import jsonable

        def point(e: RestingPoint) -> dict[str, Any]:
            d = {k: getattr(e, k) for k in ("kind", "q", "w", "s_I", "drifting_axes",
                                            "x_error", "x_error_m", "intended",
                                            "in_workspace", "enclosure_radius")}
            d["local_stability"] = vars(e.local_stability)
            d["region_of_attraction"] = (None if e.region_of_attraction is None
                                         else vars(e.region_of_attraction))
            return d

        return jsonable({
            "law": self.law, "covered": self.covered, "independent_of_theorem_1": True,
            "joint_box": {"lower": self.joint_box[0], "upper": self.joint_box[1]},
            "equilibria": [point(e) for e in self.equilibria],
            "equilibria_complete": self.equilibria_complete,
            "search_boxes": self.search_boxes, "search_detail": self.search_detail,
            "basin": None if self.basin is None else self.basin.summary(),
            "seconds": self.seconds})
