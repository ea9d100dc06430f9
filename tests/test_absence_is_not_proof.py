"""Absence is not proof: "no sample found", an overflow, a NaN or an exception never makes a
condition HOLD, a set empty, an audit step OK or a paper claim reproduced.

Each test plants one such absence where the code would once have read it as a proof.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import sympy as sp

from rnpid_verify.certificate import ConstantBound, Status
from rnpid_verify.config import parse_config
from rnpid_verify.errors import ConfigError
from rnpid_verify.verify.batched import BatchedBound
from rnpid_verify.verify.boxes import Box, Region
from rnpid_verify.verify.branch_and_bound import inf_lambda_min, maximize, minimize
from rnpid_verify.verify.enclosure import BoxBound, SymmetricMatrixFunction
from tests.conftest import load_example_dict

q1, q2 = sp.symbols("q1 q2")
SQUARE = Region(Box([0.0, 0.0], [1.0, 1.0]), (q1, q2))


def test_an_overflowed_upper_bound_does_not_drop_a_box():
    """An upper bound of -inf (a float overflow of a huge negative ball) once emptied the
    search, and "sup = -inf" read as "the region is empty"."""
    res = maximize(lambda box: -math.inf, lambda Z: np.zeros(len(Z)), SQUARE, box_budget=50)
    assert res.upper is None  # no finite rigorous bound, not -inf
    assert res.lower == 0.0 and res.witness is not None


def test_an_underflowed_lower_bound_does_not_prove_an_infimum():
    res = minimize(lambda box: math.inf, lambda Z: np.ones(len(Z)), SQUARE, box_budget=50)
    assert res.lower is None
    assert res.upper == 1.0


def test_nan_values_everywhere_find_no_witness_and_prove_nothing():
    res = maximize(lambda box: math.nan, lambda Z: np.full(len(Z), np.nan), SQUARE,
                   box_budget=50)
    assert res.witness is None and res.upper is None and res.lower == -math.inf
    assert not res.converged


def test_only_the_rigorous_classification_empties_a_region():
    empty = Region(Box([0.0, 0.0], [1.0, 1.0]), (q1, q2), (q1 + q2 - 3,))  # q1 + q2 ≥ 3
    res = maximize(lambda box: 1.0, lambda Z: np.ones(len(Z)), empty, box_budget=50)
    assert res.upper == -math.inf and res.witness is None  # proved empty: sup over ∅ is -∞
    assert res.converged and "proven" in res.message


def _lambda_min_lower_overflows(self, box, sign, region=None):
    """The one ball enclosure behind lambda_min_lower / lambda_min_bound (sign −1) returning
    the +inf of an overflow as the lower bound (and lambda_max's as no bound)."""
    return BoxBound(-math.inf if sign < 0 else math.inf)


def _batched_lambda_min_lower_overflows(self, lo, hi, sign, polytopes):
    """The same overflow in the many-boxes enclosure (BatchedBound._bound)."""
    return np.full(lo.shape[0], -math.inf if sign < 0 else math.inf), np.full(lo.shape[0], -1)


def _overflowing(monkeypatch):
    monkeypatch.setattr(SymmetricMatrixFunction, "_upper", _lambda_min_lower_overflows)
    monkeypatch.setattr(BatchedBound, "_bound", _batched_lambda_min_lower_overflows)


@pytest.mark.parametrize("batched", [True, False])
def test_a_lambda_min_that_overflows_is_not_positive(monkeypatch, batched):
    S = SymmetricMatrixFunction(sp.Matrix([[1 + q1, 0], [0, 1 + q2]]), (q1, q2))
    _overflowing(monkeypatch)
    res = inf_lambda_min(S, SQUARE, local=False, box_budget=50, samples=64, batched=batched)
    assert res.lower is None


def test_condition_33_abstains_when_every_bound_and_sample_overflows(
        certified_context, monkeypatch):
    """(33) was once reported HOLDS, "this part of Ω is empty (proved)", when an overflow left
    the search without a point although q(0) and q_e lie in Ω."""
    from rnpid_verify.verify.conditions import condition_33

    ctx = certified_context
    _overflowing(monkeypatch)
    monkeypatch.setattr(SymmetricMatrixFunction, "lambda_min_values",
                        lambda self, Z: np.full(len(Z), np.nan))
    res = condition_33(ctx.config, ctx.model, ctx.quantities, ctx.region, ctx.q_e,
                       ctx.constants["mu_bar"])
    assert res.status is Status.INCONCLUSIVE
    assert "empty" not in res.detail or "proved" not in res.detail


def test_a_constant_without_a_bound_decides_no_condition(certified_context):
    from rnpid_verify import theorem1 as t1
    from rnpid_verify.verify.certify import decide_conditions

    ctx = certified_context
    nothing = {k: ConstantBound(None, None, None, "planted", False) for k in ctx.constants}
    nan = {k: ConstantBound(math.nan, math.nan, None, "planted", True) for k in ctx.constants}
    for constants in (nothing, nan):
        out = decide_conditions(ctx.config, ctx.model, ctx.quantities, ctx.region,
                                ctx.equilibrium, constants)
        workspace_wide = [c for c in out if t1.spec(c.id).constants]
        assert {c.id for c in workspace_wide} == {"33", "34_damping", "34"}
        assert all(c.status is not Status.HOLDS for c in workspace_wide), \
            [(c.id, c.status) for c in workspace_wide]


def test_a_map_with_an_unbounded_constant_certifies_no_cell(certified_context):
    from rnpid_verify.design import MapAxis, MapSpec, feasibility_map

    ctx = certified_context
    planted = dict(ctx.constants) | {"mu_bar": ConstantBound(math.nan, None, None, "planted",
                                                             True)}
    bad = dataclasses.replace(ctx, constants=planted, cache={})
    kp, kv = ctx.config.gains()["K_p"][0, 0], ctx.config.gains()["K_v"][0, 0]
    spec = MapSpec("planted", MapAxis.log("K_p", kp / 2, 2 * kp, 3),
                   MapAxis.log("K_v", kv / 2, 2 * kv, 3))
    res = feasibility_map(bad, spec)
    assert not np.any(res.certified)
    assert not np.any(res.statuses["33"] == Status.HOLDS.value)


def test_an_objective_that_never_evaluates_finds_nothing_and_says_so():
    import casadi as ca

    from rnpid_verify.audit.search import falsify

    z = ca.SX.sym("z", 2)
    nan_everywhere = ca.Function("f", [z], [ca.sqrt(-1 - z[0] ** 2)])
    res = falsify(nan_everywhere, [0, 0], [1, 1], samples=200, starts=2)
    assert res.best_z is None and math.isnan(res.best_value)
    assert not res.best_value <= 0 and not res.best_value < 0  # no "OK" can follow
    none_feasible = ca.Function("h", [z], [z[0] - 5])
    res = falsify(ca.Function("f", [z], [z[0]]), [0, 0], [1, 1], samples=50,
                  constraints=none_feasible)
    assert res.best_z is None and math.isnan(res.best_value)


@pytest.mark.parametrize("where, key", [
    ({"constraints": [{"a": [1.0, -1.0], "b": 0.3}, {"a": [1.0, 0.0], "b": 5.0}]},
     "workspace.constraints"),
    ({"singularity_margin": 100.0}, "workspace.singularity_margin"),
])
def test_an_empty_workspace_is_bad_input_not_a_vacuous_proof(where, key):
    """With Ω = ∅, "J nonsingular on Ω" and every supremum over Ω would hold vacuously."""
    from rnpid_verify.derivations.model import build_model
    from rnpid_verify.verify.certify import verify

    data = load_example_dict("certified_two_link.toml")
    data["workspace"].update(where)
    config = parse_config(data)
    with pytest.raises(ConfigError) as err:
        verify(config, build_model(config), [])
    assert err.value.path == key
    assert "empty" in str(err.value)


def _run(status_name: str, saturation: float | None, settling: float | None = 1.0):
    from rnpid_verify.sim.result import SimStatus

    metrics = None if saturation is None else type("M", (), {
        "total_saturation_time": saturation, "settling_time": settling,
        "steady_state_error": 0.0, "initial_error": 1.0, "error_envelope_ratio": 1.0,
        "max_overshoot": 0.0, "windup_time": 0.0})()
    status = SimStatus[status_name]
    return type("R", (), {"status": status, "success": status.success, "metrics": metrics})()


def test_a_failed_run_is_no_evidence_of_calm_actuators_or_of_instability():
    from rnpid_verify.sim.paper import _unsaturated, _unstable

    assert _unsaturated(_run("SUCCESS", 0.0))
    assert not _unsaturated(_run("SOLVER_ERROR", 0.0))  # stopped early: saturation unknown
    assert not _unsaturated(_run("SOLVER_ERROR", None))
    assert not _unsaturated(None)
    assert _unstable(_run("DIVERGED", None))
    assert not _unstable(_run("STEP_LIMIT", None))  # the solver gave up: nothing shown
    assert not _unstable(_run("SOLVER_ERROR", None))
