"""SimResult data export, immutability, and the Section 4 claims table plumbing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rnpid_verify.sim import SimOptions, paper_case, paper_claims, run_paper_section4, simulate
from rnpid_verify.sim.paper import FIG9_VARIANT, fig9_config


@pytest.fixture(scope="module")
def short_nominal(case1_model, case1_config):
    return simulate(case1_model, case1_config, "rnpid_simplified",
                    options=SimOptions(t_final=0.2))


def test_result_is_frozen(short_nominal):
    with pytest.raises(dataclasses.FrozenInstanceError):
        short_nominal.status = None
    with pytest.raises(ValueError):
        short_nominal.q[0, 0] = 1.0


def test_arrays_and_csv(short_nominal):
    arrays = short_nominal.to_arrays()
    assert {"t", "q", "qd", "x", "tau_cmd", "tau_app", "w", "s_I_w", "tau_d",
            "seed", "status"} <= set(arrays)
    assert arrays["q"].shape == (201, 2)
    text = short_nominal.csv_text()
    lines = text.splitlines()
    assert lines[1].startswith("t,q1,q2,qd1,qd2,x1,x2,tau_cmd1")
    assert len(lines) == 2 + 201
    assert float(lines[2].split(",")[1]) == pytest.approx(0.3)


def test_initial_state_and_task_position(short_nominal, case1_config):
    """x(0) = [0.2364 1.5643] m of Section 4 for q(0) = (0.3, 0)."""
    np.testing.assert_allclose(short_nominal.x[0], [0.2364, 1.5643], atol=5e-5)
    np.testing.assert_allclose(short_nominal.q[0], case1_config.task.q0)


def test_paper_case_detection(case1_config, case2_config):
    assert paper_case(case1_config) == 1
    assert paper_case(case2_config) == 2
    ctrl = case1_config.controller.model_copy(update={"K_p": 4.0})
    assert paper_case(case1_config.model_copy(update={"controller": ctrl})) is None


def test_fig9_variant_rotates_the_estimate(case1_config):
    from rnpid_verify.derivations.model import build_model
    cfg = fig9_config(case1_config)
    assert cfg.estimate.orientation_offset_deg == 10.0
    assert case1_config.estimate.orientation_offset_deg == 0.0     # the original is untouched
    q = np.array([1.0, 0.4])
    J0 = build_model(case1_config).numpy("Jhat")(*q)
    J9 = build_model(cfg).numpy("Jhat")(*q)
    c, s = np.cos(np.radians(10)), np.sin(np.radians(10))
    np.testing.assert_allclose(J9, np.array([[c, -s], [s, c]]) @ J0, atol=1e-12)


def test_claims_table_plumbing(case1_model, case1_config):
    """A 1 s version of the Section 4 runs: every claim is present and has a verdict."""
    results = run_paper_section4(case1_model, case1_config,
                                 options=SimOptions(t_final=1.0, jit=False))
    assert any(r.variant == FIG9_VARIANT for r in results)
    assert all(r.paper_case == 1 for r in results)
    claims = paper_claims(results)
    assert [c.figure for c in claims] == ["Fig. 4", "Fig. 5", "Fig. 6", "Fig. 9"]
    for c in claims:
        assert c.verdict in ("reproduced", "not reproduced")
        assert c.reason and c.evidence


def test_section4_runs_in_forked_children_are_the_runs_made_here(case1_model, case1_config,
                                                                 monkeypatch):
    """The runs go to forked children (each seeds its noise from the configuration): every
    trajectory, in plan order, bit for bit as computed in this process."""
    from rnpid_verify import scaleout

    opts = SimOptions(t_final=1.0, jit=False)
    forked = run_paper_section4(case1_model, case1_config, options=opts)
    monkeypatch.setattr(scaleout, "_may_fork", lambda: False)
    here = run_paper_section4(case1_model, case1_config, options=opts)
    assert [(r.scheme, r.scenario, r.variant) for r in forked] == \
        [(r.scheme, r.scenario, r.variant) for r in here]
    for a, b in zip(forked, here):
        assert a.status == b.status
        for key, arr in a.to_arrays().items():
            np.testing.assert_array_equal(arr, b.to_arrays()[key], err_msg=key)


@pytest.mark.slow
@pytest.mark.parametrize("case", [1, 2])
def test_full_section4_claims(case, case1_model, case1_config, case2_model, case2_config):
    model, config = (case1_model, case1_config) if case == 1 else (case2_model, case2_config)
    results = run_paper_section4(model, config)
    assert all(r.success for r in results)
    claims = paper_claims(results)
    assert len(claims) == (4 if case == 1 else 3)
