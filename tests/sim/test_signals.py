"""Exogenous signals of Section 4 and reproducibility: same seed → bit-identical results."""

from __future__ import annotations

import numpy as np
import pytest

from rnpid_verify.sim import SimOptions, simulate
from rnpid_verify.sim.signals import chirp, generate_inputs, square_wave

SHORT = SimOptions(t_final=0.5, jit=False)


def test_disturbance_matches_section4(case1_config):
    """Joint 1: zero-mean, variance 1 (N m)²; joint 2: square wave (1, 0.5 Hz) + chirp."""
    t = np.arange(20000) / 1000.0
    sig = generate_inputs(case1_config, t, seed=3, disturbance=True, noise=False)
    d1 = sig.tau_d[:, 0]
    assert abs(d1.mean()) < 0.05 and abs(d1.var() - 1.0) < 0.05
    dist = case1_config.simulation.disturbance
    expected2 = square_wave(t, 1.0, 0.5) + chirp(t, 1.0, dist.chirp_f0, dist.chirp_f1,
                                                 dist.chirp_duration)
    np.testing.assert_allclose(sig.tau_d[:, 1], expected2, atol=1e-12)
    assert not np.any(sig.noise_q)


def test_square_wave_and_chirp():
    assert list(square_wave(np.array([0.0, 0.5, 0.999, 1.0, 1.999, 2.0]), 1.0, 0.5)) == \
        [1, 1, 1, -1, -1, 1]
    # instantaneous frequency f0 at t = 0: the first zero crossing is near 1 / (2 f0)
    t = np.linspace(0, 6, 60001)
    c = chirp(t, 1.0, 0.1, 0.1, 20.0)
    zero = t[2:][np.diff(np.sign(c[1:])) != 0][0]          # skip sin(0) = 0
    assert zero == pytest.approx(5.0, abs=1e-3)


def test_same_seed_gives_bit_identical_results(case1_model, case1_config):
    a = simulate(case1_model, case1_config, "rnpid_simplified", "perturbed", seed=7,
                 options=SHORT)
    b = simulate(case1_model, case1_config, "rnpid_simplified", "perturbed", seed=7,
                 options=SHORT)
    assert a.seed == b.seed == 7
    for name in ("t", "q", "qd", "x", "tau_cmd", "tau_app", "w", "s_I_w", "tau_d", "tau_f"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_different_seed_gives_different_noise(case1_model, case1_config):
    a = simulate(case1_model, case1_config, "rnpid_simplified", "perturbed", seed=1,
                 options=SHORT)
    b = simulate(case1_model, case1_config, "rnpid_simplified", "perturbed", seed=2,
                 options=SHORT)
    assert not np.array_equal(a.tau_d, b.tau_d)
    assert not np.array_equal(a.q, b.q)


def test_default_seed_is_the_configs(case1_model, case1_config):
    res = simulate(case1_model, case1_config, "rnpid_simplified", "perturbed", options=SHORT)
    assert res.seed == case1_config.simulation.seed


def test_channels_are_independent_streams(case1_config):
    t = np.arange(100) / 1000.0
    with_noise = generate_inputs(case1_config, t, 5, disturbance=True, noise=True)
    without = generate_inputs(case1_config, t, 5, disturbance=True, noise=False)
    np.testing.assert_array_equal(with_noise.tau_d, without.tau_d)
    assert not np.array_equal(with_noise.noise_q[:, 0], with_noise.noise_q[:, 1])
