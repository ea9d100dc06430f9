"""The Rodas4 stepper: order 4 on a smooth problem, L-stable on a stiff one."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from rnpid_verify.sim.rosenbrock import RODAS4_A, RODAS4_C, RODAS4_M, rodas4_step


def _ode():
    x, u = ca.SX.sym("x", 2), ca.SX.sym("u", 1)
    # a mildly nonlinear oscillator driven by a held input
    f = ca.vertcat(x[1], -x[0] - 0.1 * x[1] ** 3 + u)
    return ca.Function("f", [x, u], [f])


def _run(step, x0, h, count, u=0.3):
    acc = step.mapaccum("acc", count, [0], [0])
    xs, _ = acc(x0, np.full((1, count), u), np.full((1, count), h))
    return np.asarray(xs)[:, -1]


def test_order_four():
    f = _ode()
    step = rodas4_step(f, 2, 1, 1, 1e-8, 1e-10)
    ref = _run(rodas4_step(f, 2, 1, 8, 1e-8, 1e-10), [1.0, 0.0], 1 / 256, 512)
    errs = [np.linalg.norm(_run(step, [1.0, 0.0], 2.0 / k, k) - ref) for k in (16, 32, 64)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.7), orders


@pytest.mark.parametrize("lam", [1e6, 1e8, 1e10])
def test_stiff_decay_is_damped(lam):
    """y' = −λ (y − 1) with λh ≫ 1: L-stability, |R(z)| = O(1/|z|) as z = −λh → −∞, so one
    step lands within 10/(λh) of the slow manifold y = 1 and five steps on it."""
    x, u = ca.SX.sym("x", 1), ca.SX.sym("u", 1)
    f = ca.Function("f", [x, u], [-lam * (x - u)])
    step = rodas4_step(f, 1, 1, 1, 1e-8, 1e-10)
    h = 1e-3
    assert abs(_run(step, [0.0], h, 1, u=1.0)[0] - 1.0) < 10 / (lam * h)
    assert abs(_run(step, [0.0], h, 5, u=1.0)[0] - 1.0) < 1e-9


def test_tableau_is_stiffly_accurate():
    # the last row of A plus the last stage reproduce the solution weights (Rodas4 property)
    np.testing.assert_allclose(np.append(RODAS4_A[5, :5], 1.0), RODAS4_M)
    assert RODAS4_C.shape == (6, 6) and not np.any(np.triu(RODAS4_C))
