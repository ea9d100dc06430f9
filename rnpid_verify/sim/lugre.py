"""LuGre friction per joint, Section 4 (56), and the scaling of its bristle state.

The paper prints, for joint i with velocity q̇_i,

    τ_f,i = σ0 z + σ1 dz/dt + σ2 q̇_i,
    dz/dt = q̇_i − |q̇_i| z / h(q̇_i),
    σ0 h(q̇_i) = f_c + (f_s − f_c) exp(−(q̇_i / v_s)²).

Each function below is written once with backend-neutral operations, so that the CasADi
closed loop and the NumPy/SciPy cross-checks evaluate the same formula.

The bristle deflection z is O(f_s/σ0) = 6e-5 rad for the paper's parameters; the integrators
carry the scaled state z̄ = σ0 z / f_s instead, which stays in [−1, 1] (|z| ≤ f_s/σ0 is
invariant when it holds initially) and so suits one absolute tolerance for the whole state.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..config import LuGre

__all__ = ["stribeck_level", "bristle_rate", "friction_torque", "steady_state_friction",
           "bristle_scale"]


def _is_casadi(x) -> bool:
    return isinstance(x, (ca.SX, ca.MX, ca.DM))


def _exp(x):
    return ca.exp(x) if _is_casadi(x) else np.exp(x)


def _abs(x):
    return ca.fabs(x) if _is_casadi(x) else np.abs(x)


def stribeck_level(v, p: LuGre):
    """σ0 h(v) = f_c + (f_s − f_c) exp(−(v/v_s)²) [N m], (56)."""
    return p.f_c + (p.f_s - p.f_c) * _exp(-((v / p.v_s) ** 2))


def bristle_rate(v, z, p: LuGre):
    """dz/dt = v − σ0 |v| z / (σ0 h(v)) [rad/s], (56); z is the unscaled deflection [rad]."""
    return v - p.sigma0 * _abs(v) * z / stribeck_level(v, p)


def friction_torque(v, z, p: LuGre):
    """τ_f = σ0 z + σ1 dz/dt + σ2 v [N m], (56)."""
    return p.sigma0 * z + p.sigma1 * bristle_rate(v, z, p) + p.sigma2 * v


def steady_state_friction(v, p: LuGre):
    """Friction at constant sliding velocity v ≠ 0 (dz/dt = 0): sign(v) σ0 h(v) + σ2 v."""
    return np.sign(v) * stribeck_level(v, p) + p.sigma2 * v


def bristle_scale(p: LuGre) -> float:
    """z = bristle_scale · z̄: the factor f_s/σ0 between the deflection and the scaled state."""
    return p.f_s / p.sigma0
