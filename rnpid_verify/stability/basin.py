"""The basin map: where simulated starts of the nominal closed loop come to rest.

Independent of Theorem 1 and of any proof: an empirical picture beside the rigorous region
of attraction. Starts q(0) lie on a grid over Ω's box in the joints ``axes = (0, 1)`` (with
n > 2 joints the others are held at the intended resting point's values), with q̇(0) = 0 and
w(0) = 0. Each start is simulated for ``stability.basin_t_final`` seconds with the configured
law (``controller.law``) on the nominal plant (:class:`~rnpid_verify.sim.PlantSwitches`:
actuator saturation (17) on; no friction, disturbance or noise), by the integrator the
simulation stage uses for that plant (CVODES, ``simulation.rtol``/``atol``), with outputs
every :data:`BASIN_DT_OUTPUT` seconds.

Outcome of a start (``BasinMap.outcome``)
-----------------------------------------
``k >= 0``
    converged to ``resting_q[k]`` (index 0 is the intended equilibrium q_e): the run reached
    t_final, every joint of the final q is within :data:`BASIN_ANGLE_TOL` of
    ``resting_q[k]`` modulo 2π, every |q̇_i| at t_final is at most :data:`BASIN_SPEED_TOL`
    and, for k = 0, the final task error ‖x(q) − x_d‖ is below ``stability.basin_tolerance``.
    When several resting points pass, the nearest (largest joint distance, modulo 2π) wins.
``-1`` (:attr:`BasinOutcome.NOT_SETTLED`)
    the run reached t_final, but at rest at none of the resting points (still moving, still
    drifting toward one, or resting elsewhere).
``-2`` (:attr:`BasinOutcome.FAILED`)
    the integration failed before t_final (step limit, non-finite or diverged state, solver
    error: :class:`~rnpid_verify.sim.SimStatus`).
``-3`` (:attr:`BasinOutcome.START_OUTSIDE`)
    the grid point lies in Ω's box but outside Ω (a half-space or the singularity margin cuts
    it off); it is not simulated and should not count in the map's fractions.

Per start also: ``final_error`` ‖x(q(t_final)) − x_d‖ [m] (NaN for −2 and −3);
``left_workspace``, whether some output sample of q lies outside Ω; ``time_in_workspace``,
the share of the run's time with q in Ω (left-rectangle rule over the output samples, as the
simulation stage's ``RunFacts``; over the computed part of a failed run). For −3 both are
False and 0. Membership is the floating-point test :meth:`Region.feasible_mask` (an
empirical map, not a proof).

The runs go through the project's executor (:mod:`rnpid_verify.scaleout`), a few starts per
task and a bounded number of tasks per sweep, so memory stays flat in the grid size; a task
is a pure function of its arguments, so every executor gives the same map.
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..derivations.model import ArmModel, build_model
from ..scaleout import Executor, SerialExecutor, config_key, process_cache, seed_process_cache
from ..sim.closed_loop import PlantSwitches, build_closed_loop
from ..sim.integrators import integrate_continuous
from ..sim.result import SimStatus
from ..sim.simulate import output_grid
from ..verify.boxes import Region
from .result import BasinMap, BasinOutcome

__all__ = ["BasinOutcome", "basin_map", "basin_csv", "basin_starts", "start_outcome",
           "basin_output_step", "BASIN_DT_OUTPUT", "BASIN_MAX_INTERVALS", "BASIN_ANGLE_TOL",
           "BASIN_SPEED_TOL", "BASIN_TASK_STARTS", "BASIN_BATCH_STARTS"]

Progress = Callable[[float, str], None]

# Output spacing of a basin run [s]. Only the final state and the time in Ω are used, so the
# 1 ms grid of the simulation stage is not needed: at 10 ms a 20 s run of the certified
# two-link example costs 4 ms instead of 12 ms (CVODES interpolates every output), and the
# time in Ω is still resolved to 0.05 % of a 20 s run.
BASIN_DT_OUTPUT = 0.01

# At most this many output intervals per run: a long basin_t_final coarsens the grid
# instead of growing the samples kept per start (the memory of a batch, the data a worker
# sends back).
BASIN_MAX_INTERVALS = 4000

# A final q is "at" a resting point when every joint is within this angle of it, modulo 2π
# [rad]. 0.01 rad is 4-8 mm at the tip of the example arms, coarser than the default task
# tolerance of 1 mm, so for q_e the task error is the binding test and this one only tells
# resting points apart (q_e and its mirror, rests with drift are tenths of a radian apart).
BASIN_ANGLE_TOL = 1e-2

# "At rest": every |q̇_i(t_final)| at most this [rad/s]. A joint this slow needs at least
# 10 s to cross the angle tolerance, so a start passing through a resting point's
# neighbourhood mid-swing at t_final is not counted as resting there.
BASIN_SPEED_TOL = 1e-3

# Starts per executor task: a task of 8 runs takes 30-100 ms on the two-link examples,
# long against the executor's per-task overhead, short enough to balance two workers and to
# report progress often.
BASIN_TASK_STARTS = 8

# Starts per executor sweep: their output samples (at most BASIN_MAX_INTERVALS + 1 per run)
# are all that is held at once.
BASIN_BATCH_STARTS = 256




@dataclass(frozen=True, eq=False)
class _Run:
    """What a worker sends back for one start: the integration status (a
    :class:`SimStatus` name), q at the computed output times (k, n), q̇ at the last one and
    the final task error (NaN unless the run reached t_final)."""

    status: str
    q: np.ndarray
    qd_final: tuple[float, ...]
    final_error: float


def _model(config: Config) -> ArmModel:
    return process_cache(("rnpid-basin-model", config_key(config)),
                         lambda: build_model(config))


def _simulate_starts(config: Config, starts: tuple[tuple[float, ...], ...], t_final: float,
                     dt_output: float) -> tuple[_Run, ...]:
    """A task of a basin sweep (top level, picklable): the nominal runs of ``config``'s law
    from q(0) = each of ``starts``, q̇(0) = 0, w(0) = 0."""
    model = _model(config)
    loop = build_closed_loop(model, config, config.controller.law, PlantSwitches())
    t_out = output_grid(t_final, dt_output)
    sim = config.simulation
    x_d = np.asarray(config.task.x_d, dtype=float)
    runs = []
    for q0 in starts:
        xi0 = np.zeros(loop.nx)
        xi0[loop.slices["q"]] = q0
        raw = integrate_continuous(loop, xi0, t_out, sim.rtol, sim.atol)
        q = np.ascontiguousarray(raw.xi[loop.slices["q"]].T)
        qd_final = tuple(float(v) for v in raw.xi[loop.slices["qd"], -1])
        error = math.nan
        if raw.status.success:
            error = float(np.linalg.norm(np.asarray(model.functions.x(q[-1])).ravel() - x_d))
        runs.append(_Run(raw.status.name, q, qd_final, error))
    return tuple(runs)


def basin_output_step(t_final: float) -> float:
    """The output spacing of a basin run of ``t_final`` seconds [s]:
    :data:`BASIN_DT_OUTPUT`, coarsened to ``t_final / BASIN_MAX_INTERVALS`` for long runs."""
    return max(BASIN_DT_OUTPUT, float(t_final) / BASIN_MAX_INTERVALS)


def basin_starts(config: Config, region: Region, resting_q: Sequence[np.ndarray],
                 intended: int | None = 0) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
    """The grid of the basin map and its starts.

    Parameters
    ----------
    config : Config
        ``stability.basin_resolution`` points per axis.
    region : Region
        Ω; the grid spans ``region.box`` in joints 0 and 1, end points included.
    resting_q : sequence of array_like
        The resting points; with n > 2 joints, joints 2.. of every start are those of the
        intended equilibrium ``resting_q[intended]`` (of the middle of Ω's box when there is
        none).

    Returns
    -------
    (values0, values1), starts
        The grid values of joints 0 and 1 [rad] and the starts q(0), shape (R·R, n), in row
        order: start ``i·R + j`` has q_0 = values0[i], q_1 = values1[j].
    """
    n = region.dim
    if n < 2:
        raise ValueError(f"basin map: needs at least two joints, got {n}")
    if n > 2 and intended is not None and not len(resting_q):
        raise ValueError("basin map: with more than two joints the other joints are held at "
                         "the intended resting point, but no resting point was given")
    res = config.stability.basin_resolution
    lo, hi = region.box.lower, region.box.upper
    values = (np.linspace(lo[0], hi[0], res), np.linspace(lo[1], hi[1], res))
    if n == 2:
        base = np.zeros(n)
    elif intended is not None:
        base = np.asarray(resting_q[intended], dtype=float).ravel()
    else:                                   # no equilibrium at x_d: the middle of Ω's box
        base = (np.asarray(lo, float) + np.asarray(hi, float)) / 2
    starts = np.tile(base, (res * res, 1))
    starts[:, 0] = np.repeat(values[0], res)
    starts[:, 1] = np.tile(values[1], res)
    return values, starts


def _wrapped(d: np.ndarray) -> np.ndarray:
    """Angle differences mapped to [−π, π)."""
    return np.mod(d + math.pi, 2 * math.pi) - math.pi


def start_outcome(final_q: Sequence[float], final_qd: Sequence[float], final_error: float,
                  resting_q: Sequence[np.ndarray], tolerance: float,
                  intended: int | None = 0) -> int:
    """The outcome of a run that reached t_final: the index of the resting point it rests at,
    or −1 (:attr:`BasinOutcome.NOT_SETTLED`).

    Parameters
    ----------
    final_q, final_qd : array_like, shape (n,)
        q [rad] and q̇ [rad/s] at t_final.
    final_error : float
        ‖x(q(t_final)) − x_d‖ [m].
    resting_q : sequence of array_like, shape (n,)
        The resting points.
    tolerance : float
        The task tolerance [m] for the intended equilibrium (``stability.basin_tolerance``).
    intended : int or None
        The index of the intended equilibrium q_e in ``resting_q`` (None: there is none).

    Returns
    -------
    int
        k when every |q̇_i| ≤ :data:`BASIN_SPEED_TOL`, every joint of ``final_q`` is within
        :data:`BASIN_ANGLE_TOL` of ``resting_q[k]`` modulo 2π and, for k = ``intended``,
        ``final_error < tolerance`` (the nearest such k); −1 otherwise.
    """
    q = np.asarray(final_q, dtype=float).ravel()
    if not np.all(np.abs(np.asarray(final_qd, dtype=float)) <= BASIN_SPEED_TOL):
        return int(BasinOutcome.NOT_SETTLED)
    best, best_distance = int(BasinOutcome.NOT_SETTLED), math.inf
    for k, r in enumerate(resting_q):
        distance = float(np.max(np.abs(_wrapped(q - np.asarray(r, dtype=float).ravel()))))
        if distance > BASIN_ANGLE_TOL or (k == intended and not final_error < tolerance):
            continue
        if distance < best_distance:
            best, best_distance = k, distance
    return best


def _time_in_region(t: np.ndarray, inside: np.ndarray) -> float:
    """Share of [t_0, t_end] with q in Ω, each sample standing for the interval after it."""
    total = float(t[-1] - t[0])
    if total <= 0:
        return float(inside[0])
    return float(np.sum(inside[:-1] * np.diff(t)) / total)


def basin_map(config: Config, model: ArmModel, region: Region,
              resting_q: Sequence[np.ndarray], *, intended: int | None = 0,
              executor: Executor | None = None, progress: Progress | None = None) -> BasinMap:
    """Simulate the nominal closed loop from a grid of starts over Ω's box and record where
    each one comes to rest.

    Parameters
    ----------
    config : Config
        The law (``controller.law``), the plant, the solver tolerances
        (``simulation.rtol``/``atol``) and the grid (``stability.basin_resolution``,
        ``basin_t_final`` [s], ``basin_tolerance`` [m]).
    model : ArmModel
        ``build_model(config)``; used as it is by a serial run, rebuilt by each worker of a
        process pool or a Dask cluster.
    region : Region
        Ω (:func:`rnpid_verify.verify.workspace.workspace_region`): the grid spans its box,
        and it decides whether a start or a sample lies in Ω.
    resting_q : sequence of array_like, shape (n,)
        The configurations the loop can rest at [rad]; the outcome of a start is an index
        into it (see the module docstring). May be empty for two joints (then every settled
        start is −1).
    intended : int or None
        The index of the intended equilibrium q_e in ``resting_q`` (None: x_d is no
        equilibrium); only there must the final task error be below ``basin_tolerance``.
    executor : Executor, optional
        Where the runs go (default: this process, one after the other).
    progress : callable, optional
        ``progress(fraction, message)`` as runs finish.

    Returns
    -------
    BasinMap
        ``outcome``, ``final_error``, ``left_workspace`` and ``time_in_workspace`` per start,
        ``[i][j]`` for q_0 = ``values[0][i]``, q_1 = ``values[1][j]``.

    Raises
    ------
    ValueError
        When the region, the model and the resting points disagree in the number of joints,
        or when n > 2 and no resting point is given.
    """
    n = model.n
    if region.dim != n:
        raise ValueError(f"basin map: Ω has {region.dim} coordinates for a {n}-joint model")
    rest = [np.asarray(r, dtype=float).ravel() for r in resting_q]
    for k, r in enumerate(rest):
        if r.shape != (n,) or not np.all(np.isfinite(r)):
            raise ValueError(f"basin map: resting_q[{k}] must be {n} finite joint angles, "
                             f"got {r.tolist()}")
    say = progress or (lambda fraction, message: None)
    st = config.stability
    if st.basin_t_final is None:
        raise ValueError("basin map: stability.basin_t_final is not set (the stage sets it "
                         "from the proved time constants, see stability.basin_duration)")
    t_final, tolerance = float(st.basin_t_final), float(st.basin_tolerance)
    dt_output = basin_output_step(t_final)
    t_out = output_grid(t_final, dt_output)
    values, starts = basin_starts(config, region, rest, intended)
    total = starts.shape[0]
    inside = region.feasible_mask(starts)
    outcome = np.full(total, int(BasinOutcome.START_OUTSIDE), dtype=int)
    final_error = np.full(total, math.nan)
    left = np.zeros(total, dtype=bool)
    share = np.zeros(total)

    executor = executor or SerialExecutor()
    seed_process_cache(("rnpid-basin-model", config_key(config)), model)
    todo = np.flatnonzero(inside)
    batch = max(BASIN_BATCH_STARTS, 2 * BASIN_TASK_STARTS * executor.workers)
    say(0.0, f"basin map: {todo.size} start(s) in Ω of {total}, {t_final:g} s each")
    for first in range(0, todo.size, batch):
        part = todo[first:first + batch]
        chunks = [part[k:k + BASIN_TASK_STARTS] for k in range(0, part.size,
                                                               BASIN_TASK_STARTS)]
        tasks = [(config, tuple(tuple(float(v) for v in starts[i]) for i in chunk), t_final,
                  dt_output) for chunk in chunks]

        def report(done: int, count: int, first: int = first, size: int = part.size) -> None:
            runs = min(first + round(size * done / count), todo.size)
            say(runs / todo.size, f"basin map: {runs}/{todo.size} runs")

        results = executor.map(_simulate_starts, tasks, progress=report)
        for chunk, runs in zip(chunks, results):
            for i, run in zip(chunk, runs):
                k = run.q.shape[0]
                in_omega = region.feasible_mask(run.q)
                left[i] = not bool(in_omega.all())
                share[i] = _time_in_region(t_out[:k], in_omega)
                if run.status != SimStatus.SUCCESS.name:
                    outcome[i] = int(BasinOutcome.FAILED)
                    continue
                final_error[i] = run.final_error
                outcome[i] = start_outcome(run.q[-1], run.qd_final, run.final_error, rest,
                                           tolerance, intended)
    res = values[0].size

    def grid(a: np.ndarray, kind: type) -> tuple:
        return tuple(tuple(kind(v) for v in row) for row in a.reshape(res, res))

    return BasinMap(axes=(0, 1), values=tuple(tuple(float(v) for v in a) for a in values),
                    outcome=grid(outcome, int), final_error=grid(final_error, float),
                    left_workspace=grid(left, bool), time_in_workspace=grid(share, float),
                    t_final=t_final, tolerance=tolerance, intended=intended)


def basin_csv(basin: BasinMap) -> str:
    """The basin map as CSV text (``basin.csv``): a comment line, a header row, then one row
    per start in row order: the start's two grid joint angles [rad], ``outcome`` (see the
    module docstring), ``final_error_m``, ``left_workspace`` (0/1) and
    ``time_in_workspace`` (a share of the run, 0..1). Numbers are written in full
    (shortest round-trip form); a missing final error is ``nan``."""
    a, b = basin.axes
    buf = io.StringIO()
    buf.write(f"# basin map over q{a + 1}, q{b + 1} ({basin.grid[0]} x {basin.grid[1]}), "
              f"{basin.t_final:g} s runs, tolerance {basin.tolerance:g} m; outcome: k >= 0 "
              f"converged to resting point k (0: q_e), -1 not settled, -2 failed run, -3 "
              f"start outside the workspace (not simulated)\n")
    buf.write(f"q{a + 1},q{b + 1},outcome,final_error_m,left_workspace,time_in_workspace\n")
    for i, u in enumerate(basin.values[0]):
        for j, v in enumerate(basin.values[1]):
            buf.write(f"{u!r},{v!r},{basin.outcome[i][j]},{basin.final_error[i][j]!r},"
                      f"{int(basin.left_workspace[i][j])},{basin.time_in_workspace[i][j]!r}\n")
    return buf.getvalue()
