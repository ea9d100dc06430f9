"""What the closed loop actually does, independent of Theorem 1 and its proof.

For the configured law (:data:`COVERED_LAWS`) on the certificate's model, without friction,
disturbance or noise:

1. every resting point over a joint box (:mod:`.resting`): equilibria (x̃ = 0) and rests
   with drift (x̃ ≠ 0 while w runs off with s_I at its bound), each isolated by the Krawczyk
   test, and a proof (or not) that there is no other;
2. the local exponential stability of each (:mod:`.local`): a Lyapunov matrix proved in
   ball arithmetic, the spectral abscissa enclosed, the slowest time constant;
3. a rigorous region of attraction of each stable equilibrium in Ω (:mod:`.attraction`);
4. an empirical basin map (:mod:`.basin`): where simulated starts over Ω go.

None of it changes Theorem 1's verdict.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from .result import (
    BasinMap,
    ClosedLoopResult,
    LocalStability,
    RegionOfAttraction,
    RestingPoint,
    RestKind,
    StabilityStatus,
)

if TYPE_CHECKING:
    from ..config import Config
    from ..derivations.model import ArmModel

__all__ = ["analyse", "basin_duration", "ClosedLoopResult", "RestingPoint", "LocalStability",
           "RegionOfAttraction", "BasinMap", "StabilityStatus", "RestKind", "COVERED_LAWS"]

# The RN-PID laws and the NPID baseline with the unbounded integral (Sch.-B). Back-calculation
# and conditional integration change ẇ wherever an actuator saturates, which the field does
# not model.
COVERED_LAWS = ("rnpid", "rnpid_simplified", "rnpid_gravity", "npid_unbounded")
# The basin map's default duration: BASIN_TIME_CONSTANTS slowest time constants of the
# intended equilibrium (or the slowest proved rest), within this range [s].
BASIN_T_FINAL_RANGE = (20.0, 600.0)
BASIN_TIME_CONSTANTS = 5.0

Progress = Callable[[float, str], None]


def _quiet(fraction: float, message: str) -> None:
    pass


def analyse(config: Config, model: ArmModel, verification, *, executor=None,
            progress: Progress = _quiet, basin: bool = True) -> ClosedLoopResult:
    """The stability stage for ``config.controller.law`` (see the module's docstring)."""
    from ..sim.controllers import ControllerSpec
    from .field import loop_field
    from .resting import find_resting_points

    st = config.stability
    law = config.controller.law
    lo = np.broadcast_to(np.asarray(config.vector(st.joint_lower), float), (model.n,))
    hi = np.broadcast_to(np.asarray(config.vector(st.joint_upper), float), (model.n,))
    box = (tuple(map(float, lo)), tuple(map(float, hi)))
    if law not in COVERED_LAWS:
        return ClosedLoopResult(law, box, (), False, 0,
                                f"the stage covers the laws {list(COVERED_LAWS)}, not {law}",
                                covered=False)
    seconds = {}
    t0 = time.perf_counter()
    field = loop_field(model, ControllerSpec.from_config(config, law))
    progress(0.0, f"resting points of {law} over the joint box")
    search = find_resting_points(field, lo, hi, st.box_budget)
    seconds["resting_points"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    points = _resting_points(field, search.rests, verification)
    seconds["local_stability"] = time.perf_counter() - t0
    progress(0.3, f"{len(points)} resting points; local stability decided")

    t0 = time.perf_counter()
    records = _with_regions(config, model, field, verification.region, points, progress)
    seconds["region_of_attraction"] = time.perf_counter() - t0

    basin_map = None
    if basin and records:
        t0 = time.perf_counter()
        basin_map = _basin(config, model, verification.region, records, executor, progress)
        seconds["basin"] = time.perf_counter() - t0
    progress(1.0, f"{len(records)} resting points, search "
                  f"{'complete' if search.complete else 'incomplete'}")
    return ClosedLoopResult(law, box, tuple(records), search.complete, search.boxes,
                            "; ".join(search.notes[:5]), basin_map, seconds)


def _resting_points(field, rests, verification) -> list[tuple]:
    """(state, record) of each resting point with its local stability, the intended
    equilibrium first, then the equilibria, then by task error."""
    from .local import local_stability, state_point
    from .resting import in_region

    eq = verification.equilibrium
    q_e = None if eq is None or not eq.balls else np.asarray(eq.center, float)
    flat_zone = field.s_I.shape != "tanh"
    n = field.n
    out = []
    for rest in rests:
        state = state_point(field, rest.q_balls, rest.s_I, rest.drifting)
        if state is None:
            local = LocalStability(StabilityStatus.INCONCLUSIVE, "q, qd, w",
                                   detail="the integrator state is not isolated here")
        else:
            local = local_stability(field, state, reduced_exact=flat_zone or not rest.drifting)
        inside = in_region(verification.region, rest.q_balls)
        kind = RestKind.RESTING_WITH_DRIFT if rest.drifting else RestKind.EQUILIBRIUM
        intended = kind is RestKind.EQUILIBRIUM and (
            bool(np.max(np.abs(rest.q - q_e)) < 1e-6) if q_e is not None else inside is True)
        w = [None] * n
        if state is not None:
            for b, i in enumerate(state.free):
                w[i] = float(state.balls[2 * n + b].mid())
        xt = [float(v.mid()) for v in rest.x_error]
        out.append((state, RestingPoint(
            kind=kind, q=tuple(map(float, rest.q)), w=tuple(w),
            s_I=tuple(float(v.mid()) for v in rest.s_I),
            drifting_axes=tuple(sorted(rest.drifting)), x_error=tuple(xt),
            x_error_m=float(np.linalg.norm(xt)), intended=intended, in_workspace=inside,
            enclosure_radius=max(float(b.rad()) for b in rest.q_balls),
            local_stability=local)))
    out.sort(key=lambda p: (not p[1].intended, p[1].kind is not RestKind.EQUILIBRIUM,
                            p[1].x_error_m))
    return out


def _with_regions(config, model, field, region, points, progress) -> list[RestingPoint]:
    """The records with a region of attraction for each stable equilibrium in Ω (and the
    reason none is sought for the others)."""
    from ..sim.closed_loop import PlantSwitches, build_closed_loop, initial_state
    from .attraction import RoaDomain, region_of_attraction

    st = config.stability
    loop = build_closed_loop(model, config, config.controller.law, PlantSwitches())
    zeros = np.zeros(loop.nu)

    def f_float(Z: np.ndarray) -> np.ndarray:
        return np.asarray(loop.ode.map(Z.shape[1])(Z, np.tile(zeros[:, None], Z.shape[1])))

    domain = RoaDomain(region=region, half_spaces=tuple(
        (tuple(map(float, c.a)), float(c.b)) for c in config.workspace.constraints),
        speed=st.velocity_bound, integrator=st.integrator_bound,
        nonlinear=config.workspace.singularity_margin > 0)
    z0 = initial_state(model, config, loop)[:3 * model.n]
    records = []
    for k, (state, rec) in enumerate(points):
        roa = _roa_reason(rec)
        if roa is None:
            progress(0.3 + 0.3 * k / max(len(points), 1),
                     f"region of attraction of the equilibrium at q = "
                     f"{np.round(rec.q, 4).tolist()}")
            roa = region_of_attraction(field, state, rec.local_stability.P, domain, f_float,
                                       st.box_budget, q0_state=z0, seed=config.simulation.seed)
        records.append(dataclasses.replace(rec, region_of_attraction=roa))
    return records


def _basin(config, model, region, records, executor, progress) -> BasinMap:
    from .basin import basin_map

    st = config.stability
    t_basin = basin_duration(st.basin_t_final, records)
    progress(0.6, f"basin map: simulated starts over Ω, {t_basin:.4g} s each")
    cfg = config.model_copy(update={"stability": st.model_copy(
        update={"basin_t_final": t_basin})})
    intended = next((k for k, r in enumerate(records) if r.intended), None)
    return basin_map(cfg, model, region, [np.asarray(r.q) for r in records],
                     intended=intended, executor=executor,
                     progress=lambda f, m: progress(0.6 + 0.4 * f, m))


def basin_duration(configured: float | None, records) -> float:
    """``stability.basin_t_final``, or by default five slowest time constants of the
    intended equilibrium (else of the slowest proved rest), within BASIN_T_FINAL_RANGE."""
    if configured is not None:
        return float(configured)
    lo, hi = BASIN_T_FINAL_RANGE
    proved = [r for r in records if r.local_stability.status is StabilityStatus.PROVED
              and r.local_stability.slowest_time_constant_s is not None]
    intended = [r for r in proved if r.intended]
    pool = intended or proved
    if not pool:
        return lo
    tau = max(r.local_stability.slowest_time_constant_s for r in pool)
    return float(min(hi, max(lo, BASIN_TIME_CONSTANTS * tau)))


def _roa_reason(rec: RestingPoint) -> RegionOfAttraction | None:
    """Why no region of attraction is sought for ``rec`` (None: seek one)."""
    if rec.kind is not RestKind.EQUILIBRIUM:
        return RegionOfAttraction(StabilityStatus.NOT_ATTEMPTED,
                                  detail="a rest with drift: the integrator state runs off")
    if rec.local_stability.status is not StabilityStatus.PROVED:
        return RegionOfAttraction(StabilityStatus.NOT_ATTEMPTED,
                                  detail="local stability is not proved")
    if rec.in_workspace is not True:
        return RegionOfAttraction(StabilityStatus.NOT_ATTEMPTED,
                                  detail="the equilibrium is not inside Ω")
    return None
