"""The closed-loop outputs at many points in one call (``simulate.evaluate_outputs``)."""

from __future__ import annotations

import numpy as np
import pytest

from rnpid_verify.sim import PlantSwitches, build_closed_loop
from rnpid_verify.sim.simulate import evaluate_outputs


def _random_points(loop, k, seed=0):
    rng = np.random.default_rng(seed)
    half_widths = (1.5, 3.0, 6.0, 1.0)[:loop.nx // loop.n]       # q, q̇, w, z̄ blocks
    xi = rng.uniform(-1.0, 1.0, (k, loop.nx)) * np.repeat(half_widths, loop.n)
    u = rng.normal(0.0, 1e-3, (k, loop.nu))
    return xi, u


@pytest.mark.parametrize("scheme, scenario", [("rnpid_simplified", "perturbed"),
                                              ("rnpid", "nominal"),
                                              ("npid_conditional_integration", "perturbed")])
def test_rows_equal_the_output_function_at_each_point(case1_model, case1_config, scheme,
                                                      scenario):
    loop = build_closed_loop(case1_model, case1_config, scheme,
                             PlantSwitches.for_scenario(scenario))
    xi, u = _random_points(loop, 40)
    y = evaluate_outputs(loop, xi, u)
    one_by_one = np.array([loop.outputs(xi[j], u[j]).full().ravel() for j in range(40)])
    assert y.shape == (40, 5 * loop.n)
    assert np.array_equal(y, one_by_one)


def test_strided_inputs_and_no_points(case1_model, case1_config):
    loop = build_closed_loop(case1_model, case1_config, "rnpid_simplified",
                             PlantSwitches.for_scenario("perturbed"))
    xi, u = _random_points(loop, 30, seed=1)
    columns_xi, columns_u = np.asfortranarray(xi.T), np.asfortranarray(u.T)
    assert np.array_equal(evaluate_outputs(loop, columns_xi.T, columns_u.T),
                          evaluate_outputs(loop, xi, u))
    assert evaluate_outputs(loop, xi[:0], u[:0]).shape == (0, 5 * loop.n)


def test_mismatched_shapes_are_refused(case1_model, case1_config):
    loop = build_closed_loop(case1_model, case1_config, "rnpid_simplified", PlantSwitches())
    xi, u = _random_points(loop, 5)
    with pytest.raises(ValueError, match="expected states"):
        evaluate_outputs(loop, xi, u[:4])
    with pytest.raises(ValueError, match="expected states"):
        evaluate_outputs(loop, xi.T, u)
