"""The performance indices on trajectories with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from rnpid_verify.sim.metrics import compute_metrics, windup_time


def _first_order(t, tau):
    """x from 0 to 1 (axis 1) with time constant tau; axis 2 stays at its target 0."""
    x = np.stack([1 - np.exp(-t / tau), np.zeros_like(t)], axis=1)
    return x, np.array([1.0, 0.0])


def test_first_order_step(case1_model):
    t = np.linspace(0, 10, 100001)
    x, x_d = _first_order(t, 1.0)
    zeros = np.zeros_like(x)
    q = np.tile([1.28, 0.57], (t.size, 1))
    m = compute_metrics(case1_model, t, q, x, x_d, zeros, np.array([85.0, 85.0]), zeros)
    assert m.rise_time == pytest.approx(np.log(9), abs=1e-3)      # 10-90 %: ln 9 τ
    assert m.settling_time == pytest.approx(np.log(50), abs=1e-3)  # 2 %: ln 50 τ
    assert m.overshoot == (0.0, 0.0)
    assert m.saturation_time == (0.0, 0.0)
    assert m.windup_time == 0.0
    assert m.final_branch == "negative"
    assert m.initial_error == pytest.approx(1.0)


def test_overshoot_and_saturation_time(case1_model):
    t = np.linspace(0, 10, 10001)
    x = np.stack([1 - np.exp(-t) * np.cos(3 * t), np.zeros_like(t)], axis=1)
    tau = np.zeros((t.size, 2))
    tau[t < 2.0, 0] = 90.0                                         # saturated for 2 s
    q = np.tile([1.28, 0.57], (t.size, 1))
    m = compute_metrics(case1_model, t, q, x, np.array([1.0, 0.0]), tau,
                        np.array([85.0, 85.0]), np.zeros_like(x))
    peak = np.max(x[:, 0]) - 1.0
    assert m.overshoot[0] == pytest.approx(100 * peak)
    assert m.saturation_time[0] == pytest.approx(2.0, abs=2e-3)
    assert m.saturation_time[1] == 0.0
    # first crossing of x_d at t = π/6 (cos 3t = 0); saturated until t = 2
    assert m.windup_time == pytest.approx(2.0 - np.pi / 6, abs=2e-3)


def test_windup_time_is_zero_without_saturation_at_the_crossing():
    t = np.linspace(0, 4, 401)
    err = np.cos(t)[:, None]                                      # crosses at π/2
    sat = t < 1.0                                                 # ends before the crossing
    assert windup_time(t, err, sat) == 0.0
    assert windup_time(t, err, t < 3.0) == pytest.approx(3.0 - 1.57, abs=0.02)


def test_unsettled_run_has_no_settling_time(case1_model):
    t = np.linspace(0, 10, 1001)
    x = np.stack([0.5 * np.ones_like(t), np.zeros_like(t)], axis=1)
    zeros = np.zeros_like(x)
    q = np.tile([1.28, 0.57], (t.size, 1))
    m = compute_metrics(case1_model, t, q, x, np.array([1.0, 0.0]), zeros,
                        np.array([85.0, 85.0]), zeros)
    assert m.settling_time is None and m.rise_time is None
    assert m.steady_state_error == pytest.approx(0.5)
