"""Monte-Carlo campaigns: the closed loop over random Jacobian errors, initial conditions and
noise seeds, run through the project's executor (this machine's cores or a Dask cluster).

Run k draws everything from its own seed ``task_seed(seed, k)``, so a campaign gives the same
runs whichever executor runs it and in whatever order.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..config import Config
from ..scaleout import Executor, task_seed

__all__ = ["CampaignSpec", "CampaignRun", "CampaignResult", "campaign_configs",
           "run_campaign"]


@dataclass(frozen=True)
class CampaignSpec:
    """``runs`` random variants of a configuration: each estimated length l̂_i scaled by
    1 + N(0, length_error²), the task-frame offset Δθ shifted by N(0, orientation_std_deg²),
    each q_i(0) shifted by U(−q0_spread, q0_spread) [rad], and a fresh noise seed."""

    runs: int
    length_error: float = 0.05
    orientation_std_deg: float = 2.0
    q0_spread: float = 0.05
    scheme: str = "rnpid"
    scenario: str = "perturbed"
    seed: int = 0


@dataclass(frozen=True)
class CampaignRun:
    index: int
    seed: int
    lengths_hat: tuple[float, ...]
    orientation_offset_deg: float
    q0: tuple[float, ...]
    status: str
    steady_state_error: float | None
    settling_time: float | None
    windup_time: float | None
    min_abs_det_Jhat: float | None


@dataclass(frozen=True)
class CampaignResult:
    spec: CampaignSpec
    runs: tuple[CampaignRun, ...]
    summary: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        from ..certificate import jsonable

        return jsonable({"spec": asdict(self.spec), "summary": self.summary,
                         "runs": [asdict(r) for r in self.runs]})


def campaign_configs(config: Config, spec: CampaignSpec) -> list[tuple[int, int, Config]]:
    """(index, seed, variant config) of every run."""
    return list(_variants(config, spec, range(spec.runs)))


def _variants(config: Config, spec: CampaignSpec, indices):
    """(index, seed, variant config) of the runs ``indices``: run k depends on k alone."""
    base_q0 = None if config.task.q0 is None else np.asarray(config.task.q0, float)
    for k in indices:
        seed = task_seed(spec.seed, k)
        rng = np.random.default_rng(seed)
        lengths = np.asarray(config.estimate.lengths, float) * (
            1 + spec.length_error * rng.standard_normal(config.n))
        lengths = np.maximum(lengths, 1e-3)
        offset = config.estimate.orientation_offset_deg + spec.orientation_std_deg * \
            float(rng.standard_normal())
        estimate = config.estimate.model_copy(update={
            "lengths": tuple(float(v) for v in lengths), "orientation_offset_deg": offset,
            "jacobian_printed": None})
        task = config.task
        if base_q0 is not None:
            q0 = base_q0 + rng.uniform(-spec.q0_spread, spec.q0_spread, config.n)
            task = task.model_copy(update={"q0": tuple(float(v) for v in q0)})
        sim = config.simulation.model_copy(update={"seed": seed})
        yield k, seed, config.model_copy(update={"estimate": estimate, "task": task,
                                                 "simulation": sim})


CAMPAIGN_BATCH = 64


def _run_one(index: int, seed: int, variant: Config, scheme: str, scenario: str
             ) -> CampaignRun:
    from ..derivations.model import build_model
    from .simulate import simulate

    # Every variant has its own estimate, so its model is used once: not cached, which would
    # keep one model per run in every worker.
    res = simulate(build_model(variant), variant, scheme, scenario, seed=seed)
    m = res.metrics
    q0 = variant.task.q0 if variant.task.q0 is not None else tuple(res.q[0]) if len(res.q) \
        else ()
    return CampaignRun(index=index, seed=seed, lengths_hat=tuple(variant.estimate.lengths),
                       orientation_offset_deg=float(variant.estimate.orientation_offset_deg),
                       q0=tuple(float(v) for v in q0), status=res.status.name,
                       steady_state_error=m.steady_state_error, settling_time=m.settling_time,
                       windup_time=m.windup_time, min_abs_det_Jhat=m.min_abs_det_Jhat)


def _quantiles(values) -> dict:
    v = np.array([x for x in values if x is not None and math.isfinite(x)], float)
    if not v.size:
        return {"n": 0}
    return {"n": int(v.size), "median": float(np.median(v)),
            "p95": float(np.quantile(v, 0.95)), "max": float(v.max())}


def run_campaign(config: Config, spec: CampaignSpec, executor: Executor | None = None,
                 progress=None) -> CampaignResult:
    """Every run of the campaign (in index order) and a summary: the fraction that
    succeeded and converged, and quantiles of the steady-state error, settling time and
    windup time."""
    executor = executor or Executor.serial()
    # Batches bound the configurations and futures alive at once (memory stays flat in the
    # number of runs); each batch keeps every worker busy.
    batch = max(CAMPAIGN_BATCH, 8 * executor.workers)
    runs: list[CampaignRun] = []
    for start in range(0, spec.runs, batch):
        idx = range(start, min(start + batch, spec.runs))
        tasks = [(k, seed, cfg, spec.scheme, spec.scenario)
                 for k, seed, cfg in _variants(config, spec, idx)]
        done = len(runs)
        runs += executor.map(_run_one, tasks, progress=None if progress is None else
                             (lambda d, t, done=done: progress(done + d, spec.runs)))
    runs = tuple(runs)
    ok = [r for r in runs if r.status == "SUCCESS"]
    summary = {
        "runs": len(runs), "succeeded": len(ok),
        "steady_state_error_m": _quantiles(r.steady_state_error for r in ok),
        "settling_time_s": _quantiles(r.settling_time for r in ok),
        "settled": sum(r.settling_time is not None for r in ok),
        "windup_time_s": _quantiles(r.windup_time for r in ok),
        "min_abs_det_Jhat": _quantiles(r.min_abs_det_Jhat for r in ok),
    }
    return CampaignResult(spec, runs, summary)
