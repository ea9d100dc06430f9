"""A failed integration is a status with a message, never an exception or a silent trajectory."""

from __future__ import annotations

import numpy as np
import pytest

import rnpid_verify.sim.integrators as integrators
from rnpid_verify.sim import PlantSwitches, SimOptions, SimStatus, SimulationFailed, simulate


def _with_task(config, **update):
    return config.model_copy(update={"task": config.task.model_copy(update=update)})


@pytest.mark.parametrize("scenario", ["nominal", "perturbed"])
def test_blow_up_is_a_failed_status(case1_model, case1_config, scenario):
    """q̇(0) = 1e200 rad/s: the Coriolis term overflows at once."""
    config = _with_task(case1_config, qd0=(1e200, -1e200))
    res = simulate(case1_model, config, "npid_unbounded", scenario,
                   options=SimOptions(t_final=0.5, jit=False))
    assert not res.success
    assert res.status in (SimStatus.NONFINITE, SimStatus.DIVERGED, SimStatus.SOLVER_ERROR)
    assert res.message
    assert np.all(np.isfinite(res.q[1:])) if res.q.shape[0] > 1 else True
    with pytest.raises(SimulationFailed, match="npid_unbounded"):
        res.raise_for_status()


def test_divergence_bound_stops_the_run(case1_model, case1_config, monkeypatch):
    """Sch.-A of Case 1 winds w up past 100 (condition (28) fails); with a bound of 50 the
    run stops there, keeps the trajectory up to that point and says why."""
    monkeypatch.setattr(integrators, "DIVERGENCE_BOUND", 50.0)
    res = simulate(case1_model, case1_config, "rnpid_simplified",
                   options=SimOptions(t_final=20.0))
    assert res.status is SimStatus.DIVERGED
    assert "exceeded" in res.message
    assert 0 < res.t[-1] < 20.0
    assert np.max(np.abs(res.w)) <= 50.0
    assert res.metrics is not None


def test_step_limit_is_reported(case1_model, case1_config, monkeypatch):
    monkeypatch.setattr(integrators, "CVODES_MAX_STEPS", 5)
    res = simulate(case1_model, case1_config, "rnpid_simplified",
                   switches=PlantSwitches(friction=True), options=SimOptions(t_final=1.0))
    assert res.status is SimStatus.STEP_LIMIT
    assert "CV_TOO_MUCH_WORK" in res.message


def test_misuse_raises(case1_model, case1_config):
    with pytest.raises(ValueError, match="unknown scheme"):
        simulate(case1_model, case1_config, "pid")
    with pytest.raises(ValueError, match="unknown scenario"):
        simulate(case1_model, case1_config, "rnpid", "windy")
