"""Without control and friction the arm (3) conserves ½ q̇ᵀM q̇ + P(q)."""

from __future__ import annotations

import numpy as np

from rnpid_verify.sim import PlantSwitches, SimOptions, simulate

RTOL, ATOL = 1e-11, 1e-12


def potential(q):
    """P with g = ∂P/∂q for Section 4's g = [78.4 sin q1, 4 sin q2]: P = −78.4 cos q1 − 4 cos q2."""
    return -78.4 * np.cos(q[:, 0]) - 4.0 * np.cos(q[:, 1])


def test_potential_matches_the_configs_g(case1_model):
    q = np.random.default_rng(1).uniform(-3, 3, (50, 2))
    h = 1e-6
    for i in range(2):
        dq = np.zeros(2)
        dq[i] = h
        grad = (potential(q + dq) - potential(q - dq)) / (2 * h)
        np.testing.assert_allclose(grad, case1_model.numpy("g")(*q.T)[i, 0], atol=1e-6)


def test_energy_is_conserved_open_loop(case1_model, case1_config):
    task = case1_config.task.model_copy(update={"qd0": (1.5, -2.0)})
    config = case1_config.model_copy(update={"task": task})
    res = simulate(case1_model, config, "open_loop", switches=PlantSwitches(saturation=False),
                   options=SimOptions(t_final=5.0, rtol=RTOL, atol=ATOL))
    assert res.success, res.message
    M = case1_model.numpy("M")(*res.q.T)                       # (2, 2, k)
    kinetic = 0.5 * np.einsum("ki,ijk,kj->k", res.qd, M, res.qd)
    energy = kinetic + potential(res.q)
    assert np.ptp(kinetic) > 1.0                                # the arm really swings
    assert np.max(np.abs(energy - energy[0])) < 1e-6 * max(1.0, abs(energy[0]))
    assert not np.any(res.tau_app)
