"""Schema tests: every bad input is a ConfigError that names the key."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rnpid_verify.config import MAX_CONFIG_BYTES, load_config, parse_config
from rnpid_verify.errors import ConfigError
from tests.conftest import EXAMPLES


def test_paper_case1_parses_with_the_papers_numbers(paper_case1):
    c = paper_case1
    # Section 4: K_p = 3I, K_v = 30I, K_I = I, α = 2, m = ρ = 20, ε = 0.5, m_I = ρ_I = 3,
    # ε_I = 5 (Case 1), τ̄ = 85 N m, x_d = [1.2 0.9] m.
    g = c.gains()
    np.testing.assert_array_equal(g["K_p"], 3 * np.eye(2))
    np.testing.assert_array_equal(g["K_v"], 30 * np.eye(2))
    np.testing.assert_array_equal(g["K_I"], np.eye(2))
    assert c.controller.alpha == 2.0
    s, s_i = c.shaping("s"), c.shaping("s_I")
    np.testing.assert_array_equal(s["m"], [20, 20])
    np.testing.assert_array_equal(s["eps"], [0.5, 0.5])
    np.testing.assert_array_equal(s_i["rho"], [3, 3])
    np.testing.assert_array_equal(s_i["eps"], [5, 5])
    np.testing.assert_array_equal(c.vector(c.controller.tau_max), [85, 85])
    assert c.task.x_d == (1.2, 0.9)


def test_paper_case2_numbers(paper_case2):
    g = paper_case2.gains()
    np.testing.assert_array_equal(np.diag(g["K_p"]), [1.5, 1.5])
    np.testing.assert_array_equal(np.diag(g["K_v"]), [25, 25])
    np.testing.assert_array_equal(np.diag(g["K_I"]), [2, 2])
    np.testing.assert_array_equal(paper_case2.shaping("s_I")["eps"], [2.3, 2.3])


def _expect(data, path, match):
    with pytest.raises(ConfigError, match=match) as info:
        parse_config(data)
    assert str(info.value).startswith(path), str(info.value)


def test_missing_key(paper_case1_dict):
    del paper_case1_dict["controller"]["K_v"]
    _expect(paper_case1_dict, "controller.K_v", "missing")


def test_unknown_key_suggests(paper_case1_dict):
    paper_case1_dict["controller"]["K_pp"] = 3.0
    _expect(paper_case1_dict, "controller.K_pp", "did you mean 'K_p'")


def test_unknown_section_suggests(paper_case1_dict):
    paper_case1_dict["workspce"] = {}
    _expect(paper_case1_dict, "workspce", "did you mean 'workspace'")


def test_wrong_shape(paper_case1_dict):
    paper_case1_dict["task"]["x_d"] = [1.2, 0.9, 0.1]
    _expect(paper_case1_dict, "task.x_d", "expected 2 entries")


def test_gain_matrix_wrong_shape(paper_case1_dict):
    paper_case1_dict["controller"]["K_v"] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    _expect(paper_case1_dict, "controller.K_v", "2x2")


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_nan_and_inf_rejected(paper_case1_dict, bad):
    paper_case1_dict["controller"]["alpha"] = bad
    _expect(paper_case1_dict, "controller.alpha", "finite")


def test_eps_I_may_be_infinite(paper_case1_dict):
    paper_case1_dict["controller"]["s_I"]["eps"] = math.inf
    c = parse_config(paper_case1_dict)
    assert np.all(np.isinf(c.shaping("s_I")["eps"]))


def test_eps_of_s_must_be_finite(paper_case1_dict):
    paper_case1_dict["controller"]["s"]["eps"] = math.inf
    _expect(paper_case1_dict, "controller.s.eps", "finite")


def test_negative_mass(paper_case1_dict):
    arm = paper_case1_dict["arm"]
    for k in ("M", "g", "C_printed", "C_source"):
        arm.pop(k)
    arm.update(model="planar", masses=[1.0, -2.0], com=[0.4, 0.4], inertias=[0.1, 0.1])
    _expect(paper_case1_dict, "arm.masses", r"in \(0, 1e5\] kg .*entry 1 is -2\.0")


def test_gain_not_positive_definite(paper_case1_dict):
    paper_case1_dict["controller"]["K_p"] = [[1.0, 0.0], [0.0, -1.0]]
    _expect(paper_case1_dict, "controller.K_p", "positive definite, got eigenvalue -1")


def test_gain_not_symmetric(paper_case1_dict):
    paper_case1_dict["controller"]["K_p"] = [[1.0, 0.5], [0.0, 1.0]]
    _expect(paper_case1_dict, "controller.K_p", "symmetric")


def test_workspace_order(paper_case1_dict):
    paper_case1_dict["workspace"]["q_upper"] = [0.1, 0.9]
    _expect(paper_case1_dict, "workspace.q_upper", "must exceed")


def test_m_larger_than_definition_allows(paper_case1_dict):
    paper_case1_dict["controller"]["s"].update(shape="tanh", m=20.0)
    _expect(paper_case1_dict, "controller.s.m", "Definition 1")


def test_initial_state_needs_one_form(paper_case1_dict):
    paper_case1_dict["task"]["x0"] = [0.2364, 1.5643]
    _expect(paper_case1_dict, "task.q0", "exactly one")


def test_oversized_file(tmp_path):
    p = tmp_path / "big.toml"
    p.write_text("#" * (MAX_CONFIG_BYTES + 1))
    with pytest.raises(ConfigError, match="limit"):
        load_config(p)


def test_non_utf8(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_bytes(b"name = \"\xff\xfe\"\n")
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_config(p)


def test_toml_syntax_error(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[controller\nK_p = 3\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(p)


def test_malicious_expression_is_rejected_before_building_the_model(paper_case1_dict):
    from rnpid_verify.derivations.model import build_model

    paper_case1_dict["arm"]["g"] = ["__import__('os').system('true')", "4*sin(q2)"]
    c = parse_config(paper_case1_dict)  # formulas are strings to the schema
    with pytest.raises(ConfigError, match=r"arm\.g\.0: .*not allowed"):
        build_model(c)


def test_disturbance_follows_section_4_on_any_number_of_joints(paper_case1):
    """Section 4's τ_d: random on joint 1, square wave and chirp on joint 2; an arm of three
    joints gets the same with 0 on joint 3 (and keeps it through a configuration's copy),
    and its simulation inputs have one column per joint."""
    from rnpid_verify.sim.signals import generate_inputs

    amp = paper_case1.disturbance_amplitudes()
    assert [list(amp[k]) for k in ("random_std", "square_amplitude", "chirp_amplitude")] \
        == [[1, 0], [0, 1], [0, 1]]
    three = load_config(EXAMPLES / "three_link.toml")
    for cfg in (three, parse_config(three.model_dump(mode="python"))):
        amp = cfg.disturbance_amplitudes()
        assert [list(amp[k]) for k in ("random_std", "square_amplitude", "chirp_amplitude")] \
            == [[1, 0, 0], [0, 1, 0], [0, 1, 0]]
    t = np.linspace(0.0, 2.0, 2001)
    tau_d = generate_inputs(three, t, seed=0, disturbance=True, noise=False).tau_d
    assert tau_d.shape == (t.size, 3)
    assert np.std(tau_d[:, 0]) > 0.5 and np.all(tau_d[:, 2] == 0)


def test_disturbance_amplitude_of_the_wrong_length(paper_case1_dict):
    paper_case1_dict.setdefault("simulation", {})["disturbance"] = {
        "random_std": [1.0, 0.0, 0.0]}
    _expect(paper_case1_dict, "simulation.disturbance.random_std", "2 numbers")
    paper_case1_dict["simulation"]["disturbance"] = {"chirp_amplitude": [2.0]}
    assert list(parse_config(paper_case1_dict).disturbance_amplitudes()["chirp_amplitude"]) \
        == [2.0, 2.0]
