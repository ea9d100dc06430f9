"""Gradient-field checks of the line integrals of (36) (issue 7, step 1).

Positive controls: fields that are gradients in task coordinates by construction show no
asymmetry and no circulation. Negative controls: fields known not to be gradients.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from rnpid_verify.audit.fields import (
    field_asymmetry,
    gauss_legendre,
    loop_integral,
    one_form,
    task_jacobian,
)
from rnpid_verify.config import parse_config
from rnpid_verify.derivations.model import build_model
from tests.conftest import load_example_dict

# A gradient's task Jacobian is symmetric to rounding: AD Jacobians and one 2x2 inverse.
ROUNDING = 1e-12


@pytest.fixture(scope="module")
def arm():
    return build_model(parse_config(load_example_dict("certified_two_link.toml")))


@pytest.fixture(scope="module")
def points():
    rng = np.random.default_rng(3)
    Z = np.array([0.6, 0.0]) + 0.6 * rng.random((400, 2))
    return Z[Z[:, 0] - Z[:, 1] >= 0.3]


def _field(fun) -> ca.Function:
    q = ca.SX.sym("q", 2)
    return ca.Function("F", [q], [fun(q)])


def test_gradient_of_a_function_of_x_is_symmetric(arm, points):
    """F = ∇ψ(x) at x = x(q) for ψ(x) = x1² x2 + sin x1: A = ∇²ψ is symmetric."""
    fx = arm.functions.x

    def grad_psi(q):
        x = fx(q)
        return ca.vertcat(2 * x[0] * x[1] + ca.cos(x[0]), x[0] ** 2)

    a = field_asymmetry(_field(grad_psi), arm.functions.J, points)
    assert a.points == points.shape[0]
    assert a.relative < ROUNDING
    assert a.is_gradient(ROUNDING)


def test_task_gradient_of_a_joint_function_is_symmetric(arm, points):
    """F = J(q)⁻ᵀ∇_q φ(q) is ∇_x φ(q(x)) for any φ; here φ = sin q1 cos q2 + q1² q2."""
    J = arm.functions.J

    def field(q):
        phi = ca.sin(q[0]) * ca.cos(q[1]) + q[0] ** 2 * q[1]
        return ca.solve(J(q).T, ca.gradient(phi, q))

    a = field_asymmetry(_field(field), J, points)
    assert a.relative < ROUNDING


def _rotated(fx, angle: float) -> ca.Function:
    """R(angle) ∇(x1² + 3 x2²) at x = x(q): not a gradient, constant curl 8 sin(angle)."""
    c, s = np.cos(angle), np.sin(angle)
    R = ca.DM([[c, -s], [s, c]])
    return _field(lambda q: ca.mtimes(R, ca.vertcat(2 * fx(q)[0], 6 * fx(q)[1])))


def test_rotated_gradient_is_not_a_gradient(arm, points):
    """A = R diag(2, 6) everywhere, so ‖A − Aᵀ‖₂ = |A_12 − A_21| = 8 sin 0.3."""
    a = field_asymmetry(_rotated(arm.functions.x, 0.3), arm.functions.J, points)
    assert a.absolute == pytest.approx(8 * np.sin(0.3), rel=1e-9)
    assert not a.is_gradient(1e-6)


def test_circulation_vanishes_for_a_gradient_and_follows_stokes_otherwise(arm):
    """∮ Fᵀdx = 0 around a closed path for a gradient; for the rotated field (curl 8 sin 0.3)
    it is 8 sin 0.3 times the enclosed area, itself the circulation of ½(−x2, x1)."""
    fx, J = arm.functions.x, arm.functions.J
    tri = np.array([[0.9, 0.3], [1.1, 0.1], [0.8, 0.45]])
    grad = _field(lambda q: ca.vertcat(2 * fx(q)[0] * fx(q)[1], fx(q)[0] ** 2))
    assert abs(loop_integral(one_form(grad, J), tri)) < 1e-12
    area_form = _field(lambda q: 0.5 * ca.vertcat(-fx(q)[1], fx(q)[0]))
    area = loop_integral(one_form(area_form, J), tri)
    circ = loop_integral(one_form(_rotated(fx, 0.3), J), tri)
    assert abs(area) > 1e-4
    assert circ == pytest.approx(8 * np.sin(0.3) * area, rel=1e-10)


def test_orientation_error_breaks_the_gravity_gradient():
    """With length errors only and absolute angles Ĵ = J·diag(l̂/l), so Ĵ⁻ᵀg is a gradient;
    an orientation error of the task frame (Fig. 3(b)) makes it a rotated one, which is not."""
    data = load_example_dict("certified_two_link.toml")
    model = build_model(parse_config(data))
    data["estimate"]["orientation_offset_deg"] = 10.0
    rotated = build_model(parse_config(data))
    Z = np.array([[0.9, 0.3], [0.7, 0.2], [1.1, 0.5], [1.0, 0.1]])
    for m, gradient in ((model, True), (rotated, False)):
        fn = m.functions

        def field(q, fn=fn):
            return ca.solve(fn.Jhat(q).T, fn.g(q))

        a = field_asymmetry(_field(field), fn.J, Z)
        assert a.is_gradient(ROUNDING) is gradient, a


def test_gauss_legendre_integrates_polynomials_exactly():
    t, w = gauss_legendre(4, 3)
    assert w.sum() == pytest.approx(1.0)
    assert np.dot(w, t**7) == pytest.approx(1 / 8, rel=1e-14)


def test_task_jacobian_checks_shapes(arm):
    q = ca.SX.sym("q", 2)
    bad = ca.Function("F", [q], [ca.vertcat(q, q[0])])
    with pytest.raises(ValueError, match="entries"):
        task_jacobian(bad, arm.functions.J)
