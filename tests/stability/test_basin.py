"""The basin map of the stability stage: where simulated starts of the nominal loop rest.

Reference values are independent runs: every simulated start of the map is simulated again
with the simulation stage's own ``simulate`` (its final error and time in Ω from its
outputs and ``run_facts``), and the map is computed again in a local pool and on a Dask
cluster on loopback.

The certified two-link example settles slowly: its integral action (α = 0.05) has a time
constant of about 180 s, so from q_e with w(0) = 0 the arm sags to ‖x̃‖ ≈ 14 mm and comes
back below 1 mm only after about 490 s. The map here runs 600 s (it is still cheap: CVODES
takes large steps once the arm has slowed down).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from rnpid_verify.api import load_config
from rnpid_verify.derivations.model import build_model
from rnpid_verify.derivations.quantities import bound_quantities
from rnpid_verify.scaleout import Executor
from rnpid_verify.sim import SimOptions, SimStatus, simulate
from rnpid_verify.sim.integrators import RawTrajectory
from rnpid_verify.sim.metrics import run_facts
from rnpid_verify.stability import basin as basin_module
from rnpid_verify.stability.basin import (
    BASIN_ANGLE_TOL,
    BASIN_SPEED_TOL,
    BasinOutcome,
    basin_csv,
    basin_map,
    basin_output_step,
    basin_starts,
    start_outcome,
)
from rnpid_verify.verify.assumptions import find_equilibrium
from rnpid_verify.verify.boxes import Box, Region
from rnpid_verify.verify.workspace import workspace_region
from tests.maps.test_scaleout import dask_address  # noqa: F401 - the loopback cluster fixture

ROOT = Path(__file__).resolve().parents[2]
RESOLUTION = 5          # q_e = (0.9, 0.3) is the centre of Ω's box: the middle start
T_FINAL = 600.0         # [s], past the ~490 s the start at q_e needs to reach 1 mm


def _with_basin(config, **update):
    return config.model_copy(update={"stability": config.stability.model_copy(update=update)})


@pytest.fixture(scope="module")
def certified():
    """The certified example as the verification builds it: config, model, Ω, q_e, and the
    mirror solution of x(q) = x_d (outside Ω)."""
    config = load_config(ROOT / "examples" / "certified_two_link.toml")
    model = build_model(config)
    region = workspace_region(config, model, bound_quantities(model))
    q_e = find_equilibrium(model, region, config.task.x_d).center
    mirror = next(q for q in model.inverse_kinematics(config.task.x_d)
                  if np.max(np.abs(q - q_e)) > 0.1)
    return _with_basin(config, basin_resolution=RESOLUTION, basin_t_final=T_FINAL), model, \
        region, np.asarray(q_e, float), np.asarray(mirror, float)


@pytest.fixture(scope="module")
def certified_map(certified):
    config, model, region, q_e, mirror = certified
    seen = []
    result = basin_map(config, model, region, [q_e, mirror],
                       progress=lambda f, m: seen.append((f, m)))
    return result, seen


def _arrays(b):
    return (np.array(b.outcome), np.array(b.final_error), np.array(b.left_workspace),
            np.array(b.time_in_workspace))


def test_the_grid_spans_the_box_and_marks_starts_outside_omega(certified, certified_map):
    config, _, region, _, _ = certified
    b, _ = certified_map
    assert b.axes == (0, 1) and b.grid == (RESOLUTION, RESOLUTION)
    np.testing.assert_allclose(b.values[0], np.linspace(0.6, 1.2, RESOLUTION))
    np.testing.assert_allclose(b.values[1], np.linspace(0.0, 0.6, RESOLUTION))
    outcome, error, left, share = _arrays(b)
    Q = np.array([[u, v] for u in b.values[0] for v in b.values[1]])
    outside = ~region.feasible_mask(Q).reshape(RESOLUTION, RESOLUTION)
    # Ω = box ∩ {q1 − q2 ≥ 0.3} cuts off the corner q1 = 0.6, q2 = 0.6; (0.9, 0.6) is on
    # the line in exact arithmetic, and just outside with the grid's rounded 0.9.
    np.testing.assert_array_equal(np.argwhere(outside), [[0, 3], [0, 4], [1, 4], [2, 4]])
    np.testing.assert_array_equal(outcome == BasinOutcome.START_OUTSIDE, outside)
    assert np.all(np.isnan(error[outside])) and not left[outside].any()
    assert np.all(share[outside] == 0.0)
    assert b.t_final == T_FINAL and b.tolerance == config.stability.basin_tolerance


def test_a_start_at_q_e_converges(certified, certified_map):
    _, _, _, q_e, _ = certified
    b, _ = certified_map
    i = j = RESOLUTION // 2
    assert abs(b.values[0][i] - q_e[0]) < 1e-7 and abs(b.values[1][j] - q_e[1]) < 1e-7
    assert b.outcome[i][j] == 0
    assert 0 < b.final_error[i][j] < b.tolerance
    assert b.left_workspace[i][j] is False and b.time_in_workspace[i][j] == 1.0


def test_every_start_matches_an_independent_simulate_run(certified, certified_map):
    """Each simulated start again through ``simulate`` (the config's q0, the basin's output
    grid): the same outcome, final error and time in Ω (from ``run_facts``)."""
    config, model, region, q_e, mirror = certified
    b, _ = certified_map
    dt = basin_output_step(T_FINAL)
    sim = config.simulation.model_copy(update={"dt_output": dt})
    checked = 0
    for i, u in enumerate(b.values[0]):
        for j, v in enumerate(b.values[1]):
            if b.outcome[i][j] == BasinOutcome.START_OUTSIDE:
                continue
            task = config.task.model_copy(update={"q0": (u, v), "qd0": None, "w0": None})
            run = simulate(model, config.model_copy(update={"task": task, "simulation": sim}),
                           config.controller.law, "nominal",
                           options=SimOptions(t_final=T_FINAL))
            assert run.status is SimStatus.SUCCESS and run.t[-1] == T_FINAL
            error = run.metrics.final_error
            assert b.final_error[i][j] == pytest.approx(error, rel=1e-9, abs=1e-15)
            assert b.outcome[i][j] == start_outcome(run.q[-1], run.qd[-1], error,
                                                    [q_e, mirror], b.tolerance)
            facts = run_facts(run, config.task.x_d, region.feasible_mask, {})
            assert b.time_in_workspace[i][j] == pytest.approx(facts.fraction_in_workspace,
                                                              abs=1e-12)
            assert b.left_workspace[i][j] == (facts.first_exit_time is not None)
            checked += 1
    assert checked == int(np.sum(np.array(b.outcome) != BasinOutcome.START_OUTSIDE)) == 21


def test_every_start_in_omega_reaches_q_e_after_600_s(certified_map):
    outcome, error, left, share = _arrays(certified_map[0])
    simulated = outcome != BasinOutcome.START_OUTSIDE
    assert np.all(outcome[simulated] == 0)
    assert np.all(error[simulated] < 1e-3) and not left.any()
    np.testing.assert_array_equal(share[simulated], 1.0)


def test_the_fractions_are_direct_counts_over_the_simulated_starts(certified_map):
    b, _ = certified_map
    outcome, _, left, _ = _arrays(b)
    simulated = outcome != BasinOutcome.START_OUTSIDE
    assert b.intended == 0                        # resting_q[0] is q_e
    assert dataclasses.replace(b, intended=None).fraction_converged == 0.0
    assert b.fraction_converged == np.sum(outcome[simulated] == 0) / np.sum(simulated)
    assert b.fraction_left_workspace == np.sum(left[simulated]) / np.sum(simulated)


def test_progress_runs_to_one(certified_map):
    _, seen = certified_map
    fractions = [f for f, _ in seen]
    assert fractions[0] == 0.0 and fractions[-1] == 1.0
    assert fractions == sorted(fractions)
    assert seen[-1][1] == "basin map: 21/21 runs"


def test_the_csv_has_one_row_per_start(certified_map):
    b, _ = certified_map
    text = basin_csv(b)
    lines = text.splitlines()
    assert lines[0].startswith("# basin map over q1, q2 (5 x 5), 600 s runs")
    rows = list(csv.DictReader(io.StringIO("\n".join(lines[1:]))))
    assert list(rows[0]) == ["q1", "q2", "outcome", "final_error_m", "left_workspace",
                             "time_in_workspace"]
    assert len(rows) == RESOLUTION ** 2
    for k, row in enumerate(rows):
        i, j = divmod(k, RESOLUTION)
        assert float(row["q1"]) == b.values[0][i] and float(row["q2"]) == b.values[1][j]
        assert int(row["outcome"]) == b.outcome[i][j]
        e = float(row["final_error_m"])
        assert (math.isnan(e) and math.isnan(b.final_error[i][j])) or e == b.final_error[i][j]
        assert int(row["left_workspace"]) == b.left_workspace[i][j]
        assert float(row["time_in_workspace"]) == b.time_in_workspace[i][j]


# --- the outcome of one run ---------------------------------------------------------------
def test_start_outcome_reads_the_resting_point_modulo_two_pi():
    q_e, other = np.array([0.9, 0.3]), np.array([0.2, 1.4])
    rest, tol = [q_e, other], 1e-3
    assert start_outcome(q_e + 2 * np.pi, [0.0, 0.0], 1e-4, rest, tol) == 0
    assert start_outcome(other - [2 * np.pi, 0.0], [0.0, 0.0], 0.3, rest, tol) == 1
    # q_e needs the task error below the tolerance; the other points only need rest there
    assert start_outcome(q_e, [0.0, 0.0], 2e-3, rest, tol) == BasinOutcome.NOT_SETTLED
    # still moving, or resting elsewhere
    assert start_outcome(q_e, [2 * BASIN_SPEED_TOL, 0.0], 1e-4, rest, tol) == -1
    assert start_outcome(q_e + [2 * BASIN_ANGLE_TOL, 0.0], [0.0, 0.0], 1e-4, rest, tol) == -1
    assert start_outcome(q_e, [0.0, 0.0], 1e-4, [], tol) == -1
    # of two resting points within the angle, the nearer
    near = [other, q_e + [0.5 * BASIN_ANGLE_TOL, 0.0], q_e + [0.2 * BASIN_ANGLE_TOL, 0.0]]
    assert start_outcome(q_e, [0.0, 0.0], 0.3, near, tol) == 2


def test_a_failed_run_is_outcome_minus_two(certified, monkeypatch):
    """A run whose integration fails half-way (stubbed): −2, no final error, its time in Ω
    over the part that was computed."""
    config, model, region, q_e, _ = certified
    real = basin_module.integrate_continuous

    def failing(loop, xi0, t_out, rtol, atol):
        raw = real(loop, xi0, t_out, rtol, atol)
        half = raw.xi.shape[1] // 2
        return RawTrajectory(raw.xi[:, :half], SimStatus.DIVERGED, "stub", raw.stats)

    monkeypatch.setattr(basin_module, "integrate_continuous", failing)
    b = basin_map(_with_basin(config, basin_resolution=2, basin_t_final=1.0), model, region,
                  [q_e])
    outcome, error, _, share = _arrays(b)
    simulated = outcome != BasinOutcome.START_OUTSIDE
    assert simulated.sum() == 3
    assert np.all(outcome[simulated] == BasinOutcome.FAILED)
    assert np.all(np.isnan(error)) and np.all(share[simulated] == 1.0)


def test_more_joints_hold_the_others_at_q_e_and_bad_input_raises(certified):
    config, model, region, q_e, _ = certified
    cube = Region(Box([0.0, 0.0, 0.0], [1.0, 2.0, 3.0]), sp.symbols("q1:4"))
    (v0, v1), starts = basin_starts(_with_basin(config, basin_resolution=3), cube,
                                    [np.array([0.5, 0.5, 0.25])])
    np.testing.assert_array_equal(v0, [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(v1, [0.0, 1.0, 2.0])
    assert starts.shape == (9, 3) and np.all(starts[:, 2] == 0.25)
    np.testing.assert_array_equal(starts[5], [0.5, 2.0, 0.25])
    with pytest.raises(ValueError, match="intended resting point"):
        basin_starts(config, cube, [])
    _, centred = basin_starts(_with_basin(config, basin_resolution=3), cube, [], intended=None)
    assert np.all(centred[:, 2] == 1.5)          # no equilibrium at x_d: the box's middle
    with pytest.raises(ValueError, match="resting_q\\[1\\] must be 2 finite"):
        basin_map(config, model, region, [q_e, [0.1, 0.2, 0.3]])
    with pytest.raises(ValueError, match="3 coordinates for a 2-joint model"):
        basin_map(config, model, cube, [q_e])


# --- the same map on every executor --------------------------------------------------------
@pytest.mark.slow
def test_the_map_is_the_same_in_a_pool_and_on_dask(certified, certified_map,
                                                    dask_address):  # noqa: F811
    """The 5 × 5 map in a local pool of two workers and on a Dask cluster (scheduler and
    worker on loopback; each worker rebuilds the model from the config): identical, bit for
    bit, to the one computed in this process."""
    config, model, region, q_e, mirror = certified
    here = _arrays(certified_map[0])
    with Executor.local(max_workers=2) as pool:
        local = basin_map(config, model, region, [q_e, mirror], executor=pool)
    with Executor.from_address(dask_address) as cluster:
        remote = basin_map(config, model, region, [q_e, mirror], executor=cluster)
    for other in (local, remote):
        assert other.values == certified_map[0].values
        for a, b in zip(_arrays(other), here):
            np.testing.assert_array_equal(a, b)


def test_the_map_is_the_same_in_forked_children(certified, certified_map):
    """The run's executor (forked children that inherit the model and its closed loop):
    the 5 × 5 map bit for bit as computed in this process."""
    from rnpid_verify.scaleout import ForkedExecutor

    config, model, region, q_e, mirror = certified
    forked = basin_map(config, model, region, [q_e, mirror], executor=ForkedExecutor(2))
    assert forked.values == certified_map[0].values
    for a, b in zip(_arrays(forked), _arrays(certified_map[0])):
        np.testing.assert_array_equal(a, b)
