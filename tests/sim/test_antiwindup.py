"""The classical anti-windup schemes on the NPID (Sch.-B) when the actuators do saturate.

With Section 4's τ̄ = 85 N m no scheme saturates in Case 1 (see the claims table); this
clearly named variant lowers τ̄ to 50 N m so that Sch.-B saturates during the transient.
"""

from __future__ import annotations

import pytest

from rnpid_verify.sim import SimOptions, simulate

SCHEMES = ("npid_unbounded", "npid_back_calculation", "npid_conditional_integration")


@pytest.fixture(scope="module")
def runs(case1_model, case1_config):
    ctrl = case1_config.controller.model_copy(update={"tau_max": 50.0})
    config = case1_config.model_copy(update={"controller": ctrl})
    return {s: simulate(case1_model, config, s, options=SimOptions(t_final=8.0))
            for s in SCHEMES}


def test_all_schemes_integrate(runs):
    for scheme, res in runs.items():
        assert res.success, (scheme, res.message)
        assert max(abs(v) for v in res.tau_app.ravel()) <= 50.0 + 1e-12


def test_anti_windup_shortens_saturation(runs):
    base = runs["npid_unbounded"].metrics
    assert base.total_saturation_time > 0.1
    for scheme in SCHEMES[1:]:
        m = runs[scheme].metrics
        assert m.total_saturation_time < base.total_saturation_time, scheme
        assert m.windup_time <= base.windup_time, scheme


def test_conditional_integration_stays_near_the_limit(runs):
    """The freeze is complete 0.1 % above τ̄: the commanded torque never runs far past it."""
    res = runs["npid_conditional_integration"]
    assert abs(res.tau_cmd).max() < 50.0 * 1.2
