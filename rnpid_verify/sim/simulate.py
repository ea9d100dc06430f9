"""``simulate``: one closed-loop run of one scheme in one scenario, as a :class:`SimResult`.

The grids: outputs every ``simulation.dt_output`` from 0 to ``t_final`` (t_final included).
On the sampled path the integration grid is the union of the output times and the instants
where a held input changes (the disturbance and noise sample instants); outputs are picked
from it. Errors in the arguments raise (misuse); a failed integration is a status.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..derivations.model import ArmModel
from .closed_loop import ClosedLoop, PlantSwitches, build_closed_loop, initial_state
from .controllers import SCHEMES
from .integrators import RawTrajectory, integrate_continuous, integrate_sampled
from .metrics import compute_metrics
from .result import SimResult
from .signals import generate_inputs, switching_times
from .tolerances import ROSENBROCK_SUBSTEPS, SAMPLED_RETRY_SUBSTEPS, TIME_GRID_TOL

__all__ = ["SimOptions", "simulate", "output_grid", "evaluate_outputs", "SCENARIOS"]

SCENARIOS = ("nominal", "perturbed")


@dataclass(frozen=True)
class SimOptions:
    """Settings of the numerical method (the physics is in the config and the switches).

    ``sampled_method``: "rodas4" (fixed step, default) or "cvodes" (restarted per hold
    interval, error-controlled). ``substeps``: Rodas4 steps per hold interval. ``jit``: compile
    the Rodas4 step with the system C compiler (None: when one is available).
    ``t_final``/``rtol``/``atol``: override the config's values when not None.
    """

    sampled_method: str = "rodas4"
    substeps: int = ROSENBROCK_SUBSTEPS
    jit: bool | None = None
    t_final: float | None = None
    rtol: float | None = None
    atol: float | None = None


def output_grid(t_final: float, dt: float) -> np.ndarray:
    """0, dt, 2 dt, ... up to t_final, with t_final itself as the last point."""
    k = int(math.floor(t_final / dt + TIME_GRID_TOL / dt))
    t = np.arange(k + 1) * dt
    if t_final - t[-1] > TIME_GRID_TOL:
        t = np.append(t, t_final)
    return t


def _union(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    merged = np.sort(np.concatenate([a, b]))
    keep = np.append(True, np.diff(merged) > TIME_GRID_TOL)
    return merged[keep]


def _pick(grid: np.ndarray, times: np.ndarray) -> np.ndarray:
    idx = np.searchsorted(grid, times - TIME_GRID_TOL)
    return np.minimum(idx, grid.size - 1)


def simulate(model: ArmModel, config: Config, scheme: str, scenario: str = "nominal", *,
             seed: int | None = None, switches: PlantSwitches | None = None,
             options: SimOptions | None = None) -> SimResult:
    """Simulate ``scheme`` (a :data:`~.controllers.SCHEMES` name) in ``scenario``.

    ``seed`` defaults to ``config.simulation.seed``; ``switches`` override the scenario's
    plant switches (e.g. saturation off for a cross-check). Returns a frozen
    :class:`SimResult`; an integration failure is its ``status``, never an exception.
    """
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; expected one of {list(SCHEMES)}")
    if scenario not in SCENARIOS and switches is None:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of {list(SCENARIOS)}")
    options = options or SimOptions()
    sim = config.simulation
    seed = sim.seed if seed is None else int(seed)
    if seed < 0:
        raise ValueError(f"seed must be non-negative, got {seed}")
    switches = switches or PlantSwitches.for_scenario(scenario)
    t_final = options.t_final if options.t_final is not None else sim.t_final
    rtol = options.rtol if options.rtol is not None else sim.rtol
    atol = options.atol if options.atol is not None else sim.atol
    loop = build_closed_loop(model, config, scheme, switches)
    xi0 = initial_state(model, config, loop)
    t_out = output_grid(t_final, sim.dt_output)
    sampled = _has_sampled_inputs(config, switches)
    if sampled:
        grid = _union(t_out, switching_times(config, t_final, disturbance=switches.disturbance,
                                             noise=switches.noise))
        inputs = generate_inputs(config, grid[:-1], seed, disturbance=switches.disturbance,
                                 noise=switches.noise)
        U = inputs.stacked()
        raw = _integrate_sampled_robustly(loop, xi0, grid, U, rtol, atol, options)
        picks = _pick(grid, t_out)
        U_full = np.hstack([U, U[:, -1:]])            # the last point shows the last input
    else:
        grid, picks = t_out, np.arange(t_out.size)
        raw = integrate_continuous(loop, xi0, t_out, rtol, atol)
        U_full = np.zeros((loop.nu, t_out.size))
    return _result(model, config, loop, raw, grid, picks, U_full, scheme, scenario, seed,
                   switches, t_final)


def _integrate_sampled_robustly(loop, xi0, grid, U, rtol, atol, options: SimOptions
                                ) -> RawTrajectory:
    """The fixed-step Rodas4 run, and when it fails (a fixed step can be too long for a stiff
    friction transient), the same run with SAMPLED_RETRY_SUBSTEPS times the steps, then the
    error-controlled CVODES restarted per hold interval. Every attempt is recorded in the
    statistics; the last one's status is the run's."""
    attempts = [(options.sampled_method, options.substeps)]
    if options.sampled_method == "rodas4":
        attempts += [("rodas4", options.substeps * SAMPLED_RETRY_SUBSTEPS), ("cvodes", 1)]
    tried = []
    for method, substeps in attempts:
        raw = integrate_sampled(loop, xi0, grid, U, rtol, atol, method=method,
                                substeps=substeps, jit=options.jit)
        tried.append(f"{method} ({substeps} step(s) per sample): {raw.status.name}")
        if raw.status.success:
            break
    stats = dict(raw.stats)
    stats["attempts"] = tried
    message = raw.message if len(tried) == 1 else f"{raw.message} (after {'; '.join(tried)})"
    return RawTrajectory(raw.xi, raw.status, message, stats)


def _has_sampled_inputs(config: Config, switches: PlantSwitches) -> bool:
    sim = config.simulation
    dist = switches.disturbance and any(
        np.any(v != 0) for v in config.disturbance_amplitudes().values())
    nz = sim.noise
    noise = switches.noise and any(v != 0 for v in (nz.q_std, nz.qd_std, nz.x_std))
    return bool(dist or noise)


def evaluate_outputs(loop: ClosedLoop, xi_rows: np.ndarray, u_rows: np.ndarray) -> np.ndarray:
    """The closed-loop outputs y = [x, τ_cmd, τ_app (17), s_I(w) (21), τ_f (56)] at k points.

    ``xi_rows`` (k, nx) and ``u_rows`` (k, nu) hold one state and input per row; the result
    is (k, 5n). One call of ``loop.output_map(k)`` evaluates all k columns; it reads and
    writes these NumPy arrays in place (a C-ordered (k, m) array is the column-major (m, k)
    matrix CasADi works on), so nothing is converted on the way in or out.
    """
    xi_rows = np.ascontiguousarray(xi_rows, dtype=float)
    u_rows = np.ascontiguousarray(u_rows, dtype=float)
    k = xi_rows.shape[0]
    if xi_rows.shape != (k, loop.nx) or u_rows.shape != (k, loop.nu):
        raise ValueError(f"expected states ({k}, {loop.nx}) and inputs ({k}, {loop.nu}), got "
                         f"{xi_rows.shape} and {u_rows.shape}")
    y = np.empty((k, loop.outputs.size1_out(0)))
    if k == 0:
        return y
    buffer, evaluate = loop.output_map(k).buffer()
    buffer.set_arg(0, memoryview(xi_rows))
    buffer.set_arg(1, memoryview(u_rows))
    buffer.set_res(0, memoryview(y))
    evaluate()
    if buffer.ret() != 0:
        raise RuntimeError(f"evaluating the closed-loop outputs failed (code {buffer.ret()})")
    return y


def _result(model, config, loop, raw: RawTrajectory, grid, picks, U_full, scheme, scenario,
            seed, switches, t_final) -> SimResult:
    n = loop.n
    computed = raw.xi.shape[1]
    picks = picks[picks < computed]
    k = picks.size
    xi_rows = raw.xi.T[picks]                      # (k, nx), one output time per row
    u_rows = U_full.T[picks]
    y = evaluate_outputs(loop, xi_rows, u_rows)
    x, tau_cmd, tau_app, s_I_w, tau_f = (np.ascontiguousarray(y[:, b * n:(b + 1) * n])
                                         for b in range(5))
    t = np.ascontiguousarray(grid[picks])
    q, qd, w = (np.ascontiguousarray(xi_rows[:, loop.slices[s]]) for s in ("q", "qd", "w"))
    tau_d = np.ascontiguousarray(u_rows[:, :n]) if switches.disturbance else np.zeros((k, n))
    metrics = compute_metrics(model, t, q, x, np.asarray(config.task.x_d), tau_cmd,
                              np.asarray(loop.spec.tau_max), w)
    stats = dict(raw.stats)
    stats["n_outputs"] = int(k)
    return SimResult(
        status=raw.status, message=raw.message, scheme=scheme, scenario=scenario, seed=seed,
        t=t, q=q, qd=qd, x=x, tau_cmd=tau_cmd, tau_app=tau_app, w=w, s_I_w=s_I_w,
        tau_d=tau_d, tau_f=tau_f, metrics=metrics, stats=stats,
        switches=dict(switches.__dict__), t_final=float(t_final), config_name=config.name)
