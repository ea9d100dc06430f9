"""Running the closed-loop ODE: CVODES on the continuous path, Rodas4 on the sampled path.

* Continuous path (no sampled input is active, e.g. the ``nominal`` scenario, or friction
  alone): CVODES (variable-order BDF, Newton with the exact CasADi Jacobian) over the output
  grid, in segments of ``CVODES_SEGMENT_OUTPUTS`` points so that a failure keeps what was
  computed before it.
* Sampled path (τ_d or noise on: the inputs are piecewise constant on the sample grid, with
  a jump at every sample): one fixed-step Rodas4 step per hold interval
  (:mod:`.rosenbrock`), the steps chained by CasADi ``mapaccum`` and, when a C compiler is
  available, the step compiled once per closed loop (CasADi JIT). Alternatively
  ``method="cvodes"``: CVODES restarted on every hold interval (error-controlled, ~30×
  slower; used as the reference in the tests).

Why: restarting an adaptive multistep method at every 1 ms sample costs ~25 steps per
sample (order 1 and a tiny first step after each restart); CasADi's own ``u`` input does not
restart CVODES at the jumps and fails its error test there. The Rodas4 step is L-stable
(σ0 = 1e5 is harmless) and costs one Jacobian, one factorisation of a dense matrix of the
state's size and six right-hand sides per sample. Numbers: ``benchmarks/bench_sim.py``.

Every failure is mapped to a :class:`~.result.SimStatus` at once.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .closed_loop import ClosedLoop
from .compiled import compile_function, compiler_available
from .result import SimStatus
from .rosenbrock import rodas4_step
from .tolerances import CVODES_MAX_STEPS, CVODES_SEGMENT_OUTPUTS, DIVERGENCE_BOUND, TIME_GRID_TOL

__all__ = ["RawTrajectory", "integrate_continuous", "integrate_sampled", "jit_available"]

_CVODES_STATS = ("nsteps", "nfevals", "nlinsetups", "netfails", "nniters", "nncfails")


@dataclass(frozen=True, eq=False)
class RawTrajectory:
    """States at the first ``xi.shape[1]`` grid times, the status and the statistics."""

    xi: np.ndarray
    status: SimStatus
    message: str
    stats: dict = field(default_factory=dict)


def _cvodes_status(exc: Exception) -> tuple[SimStatus, str]:
    text = str(exc)
    if "CV_TOO_MUCH_WORK" in text:
        return SimStatus.STEP_LIMIT, "CVODES: too much work (CV_TOO_MUCH_WORK)"
    for flag in ("CV_ERR_FAILURE", "CV_CONV_FAILURE", "CV_RHSFUNC_FAIL", "CV_LSETUP_FAIL",
                 "CV_LSOLVE_FAIL", "CV_REPTD_RHSFUNC_ERR", "CV_UNREC_RHSFUNC_ERR",
                 "CV_TOO_CLOSE", "CV_ILL_INPUT"):
        if flag in text:
            return SimStatus.SOLVER_ERROR, f"CVODES returned {flag}"
    last = text.strip().splitlines()[-1] if text.strip() else type(exc).__name__
    return SimStatus.SOLVER_ERROR, f"CVODES failed: {last[:200]}"


def _first_bad(xi: np.ndarray) -> tuple[int, SimStatus] | None:
    """Index of the first column that is non-finite or beyond the divergence bound."""
    finite = np.isfinite(xi).all(axis=0)
    big = ~(np.abs(np.where(np.isfinite(xi), xi, 0.0)) <= DIVERGENCE_BOUND).all(axis=0)
    bad = ~finite | big
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    return k, (SimStatus.NONFINITE if not finite[k] else SimStatus.DIVERGED)


def _bad_message(status: SimStatus, t: float) -> str:
    if status is SimStatus.NONFINITE:
        return f"non-finite state at t = {t:.6g} s"
    return f"|state| exceeded {DIVERGENCE_BOUND:.0e} at t = {t:.6g} s"


@functools.lru_cache(maxsize=128)
def _cvodes(loop: ClosedLoop, rel_grid: tuple[float, ...], rtol: float, atol: float,
            scaled: bool, max_steps: int) -> ca.Function:
    """CVODES over a relative grid; with ``scaled`` the time is τ ∈ [0, 1] scaled by p_h."""
    xi = ca.SX.sym("xi", loop.nx)
    u = ca.SX.sym("u", loop.nu)
    opts = dict(abstol=atol, reltol=rtol, max_num_steps=max_steps,
                disable_internal_warnings=True)
    if scaled:
        h = ca.SX.sym("h")
        dae = {"x": xi, "p": ca.vertcat(u, h), "ode": h * loop.ode(xi, u)}
    else:
        dae = {"x": xi, "p": u, "ode": loop.ode(xi, u)}
    return ca.integrator("cvodes_closed_loop", "cvodes", dae, 0.0, list(rel_grid), opts)


def _integrate(fn: ca.Function, x0: np.ndarray, p: np.ndarray, count: int
               ) -> tuple[np.ndarray, dict]:
    """The states (nx, count) of the integrator ``fn`` from ``x0`` with parameters ``p``,
    and the solver's statistics.

    Through a FunctionBuffer on NumPy memory: a C-ordered (count, nx) array is the
    column-major (nx, count) matrix CasADi writes, so the result needs no conversion
    (about a quarter of a 20 s run's integration time went to converting the DM). On
    failure the call is repeated the ordinary way, for CVODES's message."""
    x0 = np.ascontiguousarray(x0, dtype=float)
    p = np.ascontiguousarray(p, dtype=float)
    out = np.empty((count, x0.size))
    buffer, evaluate = fn.buffer()
    buffer.set_arg(fn.index_in("x0"), memoryview(x0))
    buffer.set_arg(fn.index_in("p"), memoryview(p))
    buffer.set_res(fn.index_out("xf"), memoryview(out))
    try:
        evaluate()
        ok = buffer.ret() == 0
    except RuntimeError:
        ok = False
    if not ok:  # again the ordinary way: it raises with CVODES's message and statistics
        return np.asarray(fn(x0=x0, p=p)["xf"]), fn.stats()
    return out.T, buffer.stats()


def _add_stats(total: dict, fn: ca.Function | dict) -> None:
    st = fn if isinstance(fn, dict) else fn.stats()
    for key in _CVODES_STATS:
        if key in st:
            total[key] = total.get(key, 0) + int(st[key])


def integrate_continuous(loop: ClosedLoop, xi0: np.ndarray, t_out: np.ndarray, rtol: float,
                         atol: float, u: np.ndarray | None = None) -> RawTrajectory:
    """CVODES from ξ(t_out[0]) = xi0 over the output grid ``t_out`` with a constant input."""
    u = np.zeros(loop.nu) if u is None else np.asarray(u, dtype=float)
    t_out = np.asarray(t_out, dtype=float)
    cols = [np.asarray(xi0, dtype=float)[:, None]]
    stats: dict = {"method": "cvodes (BDF)", "segments": 0}
    start = time.perf_counter()
    status, message = SimStatus.SUCCESS, SimStatus.SUCCESS.value
    k, build = 0, 0.0
    while k < t_out.size - 1:
        stop = min(k + CVODES_SEGMENT_OUTPUTS, t_out.size - 1)
        rel = tuple(np.round(t_out[k + 1:stop + 1] - t_out[k], 12).tolist())
        t_build = time.perf_counter()
        fn = _cvodes(loop, rel, rtol, atol, False, CVODES_MAX_STEPS)
        build += time.perf_counter() - t_build
        try:
            res, solver_stats = _integrate(fn, cols[-1][:, -1], u, len(rel))
        except RuntimeError as exc:
            status, message = _cvodes_status(exc)
            message += f" in the segment from t = {t_out[k]:.6g} s"
            _add_stats(stats, fn)
            break
        _add_stats(stats, solver_stats)
        stats["segments"] += 1
        bad = _first_bad(res)
        if bad is not None:
            idx, status = bad
            cols.append(res[:, :idx])
            message = _bad_message(status, t_out[k + 1 + idx])
            break
        cols.append(res)
        k = stop
    stats["build_time"] = build
    stats["wall_time"] = time.perf_counter() - start - build
    return RawTrajectory(np.hstack(cols), status, message, stats)


def jit_available() -> bool:
    """True when the Rodas4 step can be compiled with the system C compiler."""
    return compiler_available()


@functools.lru_cache(maxsize=64)
def _rodas4_step(loop: ClosedLoop, substeps: int, rtol: float, atol: float,
                 jit: bool) -> ca.Function:
    """The (optionally compiled) Rodas4 step of a closed loop: built once per loop (and
    compiled once per machine, see :mod:`.compiled`)."""
    step = rodas4_step(loop.ode, loop.nx, loop.nu, substeps, rtol, atol)
    return compile_function(step) if jit else step


@functools.lru_cache(maxsize=64)
def _rodas4_accumulator(loop: ClosedLoop, count: int, substeps: int, rtol: float,
                        atol: float, jit: bool) -> ca.Function:
    return _rodas4_step(loop, substeps, rtol, atol, jit).mapaccum("rodas4_run", count,
                                                                   [0], [0])


def integrate_sampled(loop: ClosedLoop, xi0: np.ndarray, t_grid: np.ndarray, U: np.ndarray,
                      rtol: float, atol: float, *, method: str = "rodas4", substeps: int = 1,
                      jit: bool | None = None) -> RawTrajectory:
    """ξ at every point of ``t_grid`` with input column U[:, k] held on [t_k, t_{k+1})."""
    t_grid = np.asarray(t_grid, dtype=float)
    h = np.diff(t_grid)
    if h.size != U.shape[1] or np.any(h <= TIME_GRID_TOL):
        raise ValueError("t_grid must be increasing with one input column per interval")
    start = time.perf_counter()
    if method == "cvodes":
        raw = _sampled_cvodes(loop, xi0, h, U, rtol, atol)
    elif method == "rodas4":
        use_jit = jit_available() if jit is None else (jit and jit_available())
        acc = _rodas4_accumulator(loop, h.size, substeps, rtol, atol, use_jit)
        built = time.perf_counter()
        xi_next, err = acc(np.asarray(xi0, dtype=float), U, h[None, :])
        xi = np.hstack([np.asarray(xi0, dtype=float)[:, None], np.asarray(xi_next)])
        err = np.asarray(err).ravel()
        stats = {"method": f"rodas4 fixed step ({substeps} per hold interval)",
                 "jit": use_jit, "build_time": built - start, "nsteps": int(h.size * substeps),
                 "nfevals": int(6 * h.size * substeps),
                 "njacevals": int(h.size * substeps)}
        bad = _first_bad(xi)
        if bad is None:
            status, message = SimStatus.SUCCESS, SimStatus.SUCCESS.value
        else:
            idx, status = bad
            xi = xi[:, :idx]
            message = _bad_message(status, t_grid[idx])
            err = err[:max(idx - 1, 0)]
        finite_err = err[np.isfinite(err)]
        stats["max_local_error_ratio"] = float(finite_err.max()) if finite_err.size else 0.0
        raw = RawTrajectory(xi, status, message, stats)
    else:
        raise ValueError(f"unknown sampled-path method {method!r}; expected 'rodas4' or "
                         f"'cvodes'")
    raw.stats["wall_time"] = time.perf_counter() - start - raw.stats.get("build_time", 0.0)
    return raw


def _sampled_cvodes(loop: ClosedLoop, xi0, h: np.ndarray, U: np.ndarray, rtol: float,
                    atol: float) -> RawTrajectory:
    """CVODES restarted on every hold interval (time scaled to [0, 1] by the interval)."""
    fn = _cvodes(loop, (1.0,), rtol, atol, True, CVODES_MAX_STEPS)
    cols = [np.asarray(xi0, dtype=float)[:, None]]
    stats: dict = {"method": "cvodes (BDF) restarted per hold interval"}
    status, message = SimStatus.SUCCESS, SimStatus.SUCCESS.value
    seg = CVODES_SEGMENT_OUTPUTS
    for k in range(0, h.size, seg):
        m = min(seg, h.size - k)
        acc = fn.mapaccum("cvodes_run", m)
        P = np.vstack([U[:, k:k + m], h[None, k:k + m]])
        try:
            res = np.asarray(acc(x0=cols[-1][:, -1], p=P)["xf"])
        except RuntimeError as exc:
            status, message = _cvodes_status(exc)
            message += f" in the segment from sample {k}"
            break
        _add_stats(stats, acc)
        bad = _first_bad(res)
        if bad is not None:
            idx, status = bad
            cols.append(res[:, :idx])
            message = _bad_message(status, float(np.sum(h[:k + idx + 1])))
            break
        cols.append(res)
    return RawTrajectory(np.hstack(cols), status, message, stats)
