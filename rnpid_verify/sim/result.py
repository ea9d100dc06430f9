"""The outcome of one simulation run: a status, the time series and the metrics.

A failed integration is a status with a message, never an exception and never a silent
trajectory (SciPy ``OdeResult`` / diffrax style): the time series stop at the last point that
was computed, and ``success`` is False.
"""

from __future__ import annotations

import enum
import io
from dataclasses import dataclass, field

import numpy as np

from ..errors import RnpidError

__all__ = ["SimStatus", "Metrics", "RunFacts", "SimResult", "SimulationFailed"]


class SimStatus(enum.Enum):
    """The integration outcome; each value is the user-facing sentence."""

    SUCCESS = "the integration reached t_final"
    STEP_LIMIT = "the integrator reached its step limit before t_final"
    NONFINITE = "the state became non-finite (inf or nan)"
    DIVERGED = "the state left the divergence bound"
    SOLVER_ERROR = "the integrator reported an error"

    @property
    def success(self) -> bool:
        return self is SimStatus.SUCCESS


class SimulationFailed(RnpidError):
    """Raised by :meth:`SimResult.raise_for_status` for a failed run."""


@dataclass(frozen=True)
class Metrics:
    """Performance indices of one run (Section 3.2 names them; definitions here).

    All use the true task error x̃ = x(q) − x_d (not the noisy measurement), on the output grid.

    rise_time [s]: t(‖x̃‖ ≤ 10 % ‖x̃(0)‖) − t(‖x̃‖ ≤ 90 % ‖x̃(0)‖); None if not reached.
    overshoot [%] per task axis j: max_t (x_j − x_d,j)·sign(x_d,j − x_j(0)), clipped at 0,
        relative to |x_d,j − x_j(0)| (0 for an axis that starts at its target).
    settling_time [s]: the first time after which ‖x̃‖ stays within 2 % of ‖x̃(0)‖; None if
        it is outside the band at the end of the run.
    steady_state_error [m]: mean ‖x̃‖ over the last 10 % of the run; final_error: ‖x̃(t_end)‖.
    saturation_time [s] per joint: time with |τ_cmd,i| > τ̄_i (left-rectangle rule).
    peak_abs_w per axis: max_t |w_i| of (21).
    windup_time [s]: for each task axis j, let t_c,j be the first time x̃_j changes sign
        (the first crossing of the set point, i.e. the start of an overshoot). The windup
        time of axis j is the length of the interval [t_c,j, t_e) over which at least one
        actuator stays saturated without interruption (0 when none is saturated at t_c,j);
        windup_time is the largest over the axes (0 when no axis crosses). It measures how
        long the torque stays at its limit after the error has already changed sign.
    min_abs_det_Jhat: min_t |det Ĵ(q(t))| along the path (Assumption 1; back-calculation
        needs it away from 0).
    final_branch: ``model.elbow_branch(q(t_end))``.
    initial_error [m]: ‖x̃(0)‖, the reference of the relative indices.
    error_envelope_ratio: max ‖x̃‖ over the last quarter of the run divided by max ‖x̃‖ over
        the quarter before; ≥ 1 means the error is not decaying (used for "tends to
        instability").
    """

    rise_time: float | None
    overshoot: tuple[float, ...]
    settling_time: float | None
    steady_state_error: float
    final_error: float
    saturation_time: tuple[float, ...]
    peak_abs_w: tuple[float, ...]
    windup_time: float
    min_abs_det_Jhat: float
    final_branch: str | None
    error_envelope_ratio: float
    initial_error: float

    @property
    def max_overshoot(self) -> float:
        return max(self.overshoot) if self.overshoot else 0.0

    @property
    def total_saturation_time(self) -> float:
        return max(self.saturation_time) if self.saturation_time else 0.0

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class RunFacts:
    """Where a run went, against the workspace and the configurations it could rest at.

    fraction_in_workspace: share of the run's time with q(t) in Ω (left-rectangle rule);
    first_exit_time [s]: the first output time with q(t) outside Ω (None: never leaves);
    final_q [rad]: q(t_end); nearest: the reference configuration (``"q_e"``, ``"mirror"``,
    ...) closest to q(t_end), and distances [rad] to each, ‖q(t_end) − q_ref‖;
    converged: the integration reached t_final, ‖x̃‖ settled into 2 % of ‖x̃(0)‖ and stays
    there (``Metrics.settling_time`` is set); decay_time_constant [s]: τ of a fitted
    ‖x̃(t)‖ ∝ exp(−t/τ) over the last half of the run (None when ‖x̃‖ does not decay there).
    """

    fraction_in_workspace: float
    first_exit_time: float | None
    final_q: tuple[float, ...]
    nearest: str
    distances: dict[str, float]
    converged: bool
    decay_time_constant: float | None


_SERIES = ("t", "q", "qd", "x", "tau_cmd", "tau_app", "w", "s_I_w", "tau_d", "tau_f")


@dataclass(frozen=True, eq=False)
class SimResult:
    """One run of one scheme in one scenario.

    Time series (read-only arrays, one row per output time): ``t`` (k,) [s], ``q``, ``qd``
    (k, n) [rad, rad/s], ``x`` (k, n) true task position [m], ``tau_cmd``, ``tau_app`` (k, n)
    commanded and applied torque [N m], ``w`` (k, n) and ``s_I_w`` (k, n) the integrator of
    (21) and its shaped value, ``tau_d`` (k, n) the disturbance [N m], ``tau_f`` (k, n) the
    friction torque [N m] (zeros without friction). Inputs held over an interval are shown
    at its start.

    ``metrics`` is None when no output point could be computed. ``stats`` holds the
    integrator's statistics (method, steps, function evaluations, wall time, ...).
    """

    status: SimStatus
    message: str
    scheme: str
    scenario: str
    seed: int
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    x: np.ndarray
    tau_cmd: np.ndarray
    tau_app: np.ndarray
    w: np.ndarray
    s_I_w: np.ndarray
    tau_d: np.ndarray
    tau_f: np.ndarray
    metrics: Metrics | None
    stats: dict = field(default_factory=dict)
    switches: dict = field(default_factory=dict)
    t_final: float = 0.0
    variant: str = "paper"
    paper_case: int | None = None
    config_name: str = ""
    facts: RunFacts | None = None

    def __post_init__(self):
        for name in _SERIES:
            arr = getattr(self, name)
            if arr.flags.writeable:
                arr.setflags(write=False)

    @property
    def success(self) -> bool:
        return self.status.success

    def raise_for_status(self) -> SimResult:
        """Return self, or raise :class:`SimulationFailed` for a failed run (``throw=True``)."""
        if not self.success:
            raise SimulationFailed(f"{self.scheme}/{self.scenario}: {self.message}")
        return self

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The time series plus scalar run data, ready for ``np.savez`` (by the caller)."""
        out = {name: np.asarray(getattr(self, name)) for name in _SERIES}
        out.update(status=np.array(self.status.name), message=np.array(self.message),
                   scheme=np.array(self.scheme), scenario=np.array(self.scenario),
                   variant=np.array(self.variant), seed=np.array(self.seed))
        return out

    def csv_text(self, every: int = 1) -> str:
        """The time series as CSV text (one header row; columns t, q1.., qd1.., ...),
        keeping every ``every``-th output sample."""
        n = self.q.shape[1] if self.q.ndim == 2 else 0
        cols, header = [self.t[::every, None]], ["t"]
        for name in _SERIES[1:]:
            cols.append(getattr(self, name)[::every])
            header += [f"{name}{i + 1}" for i in range(n)]
        buf = io.StringIO()
        buf.write(f"# {self.scheme} {self.scenario} {self.variant} seed={self.seed} "
                  f"status={self.status.name}"
                  + (f" (every {every}th output sample)" if every > 1 else "") + "\n")
        np.savetxt(buf, np.hstack(cols), delimiter=",", header=",".join(header),
                   comments="", fmt="%.10g")
        return buf.getvalue()
