"""The control laws compared in Section 4, as CasADi expressions of the measured signals.

Schemes (``scheme`` names are those of :class:`~rnpid_verify.config.Controller`):

``rnpid``            (20)/(21): τ = −K_v q̇ − Ĵᵀ(q) K_p s(x̃) − Ĵᵀ(q) K_I s_I(w),
                      ẇ = Ĵ(q) q̇ + α s(x̃).
``rnpid_simplified`` (46): K_p x̃ in place of K_p s(x̃); ẇ as in (21). Section 4's Sch.-A.
``rnpid_gravity``    (51): (20) plus the gravity estimate ĝ(q) = scale · g(q).
``npid_unbounded``   Sch.-B of Section 4: "ε_I = ∞, other parameters the same as Sch.-A",
                      i.e. the Sch.-A law with s_I linear, s_I(w) = ρ_I w.
``npid_back_calculation``  the same NPID plus back-calculation (below).
``npid_conditional_integration``  the same NPID plus conditional integration (below).
``open_loop``        τ = 0 (no controller; used to check the plant alone).

"Sch.-A law" for the three NPID schemes is ``controller.law`` when that is one of the RN-PID
laws (20), (46), (51), and (46) otherwise (Section 4's Sch.-A), so that Sch.-B differs from
Sch.-A only in ε_I, as Section 4 says.

Back-calculation (the classical form, Åström & Hägglund): the torque excess
e = τ_cmd − τ_app is fed back into the integrator so that the integral torque
τ_I = −Ĵᵀ K_I s_I(w) moves toward the actuator limit at the rate K_t e:
dτ_I/dt ⊇ −K_t e. With s_I linear (T_sI = diag ρ_I) this gives

    ẇ = Ĵ q̇ + α s(x̃) + K_t (Ĵᵀ K_I T_sI)⁻¹ (τ_cmd − τ_app),

exact in joint space (each joint's excess decays with time constant 1/K_t through the
integral action alone); it needs Ĵ nonsingular, which Assumption 1 asks on Ω, and the
result records min |det Ĵ| along the path.

Conditional integration (clamping): entry i of ẇ is frozen (set to 0) while some actuator j
is saturated (|τ_cmd,j| > τ̄_j) and entry i's contribution to τ_cmd,j,
−(Ĵᵀ K_I T_sI)_{ji} ẇ_i, has the sign of τ_cmd,j (it would push further into saturation).
The switch is given a thin boundary layer: the freeze goes from 0 at |τ_cmd,j| = τ̄_j to
complete at τ̄_j (1 + CONDITIONAL_INTEGRATION_LAYER). A hard switch makes the loop slide
along |τ_cmd,j| = τ̄_j (a Filippov sliding mode), on which an adaptive integrator chatters
until its step limit; the layer makes the right-hand side continuous (its sign test only
multiplies ẇ_i, which vanishes where the test flips) and the sliding motion a stiff but
smooth one, within 0.1 % of the limit.

Every law reads the measured signals: q_m = q + n_q, q̇_m = q̇ + n_q̇ and x_m = x(q) + n_x
with the true kinematics x(q) (the controller never sees the true J; it uses Ĵ(q_m)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..config import Config
from ..derivations.model import ModelFunctions
from ..derivations.shaping import ShapingFunction
from .tolerances import CONDITIONAL_INTEGRATION_LAYER

__all__ = ["SCHEMES", "SCHEME_LABELS", "ControllerSpec", "commanded_torque",
           "integrator_rate", "saturate"]

SCHEMES = ("rnpid", "rnpid_simplified", "rnpid_gravity", "npid_unbounded",
           "npid_back_calculation", "npid_conditional_integration", "open_loop")

SCHEME_LABELS = {
    "rnpid": "RN-PID (20)/(21)",
    "rnpid_simplified": "RN-PID (46) (Sch.-A)",
    "rnpid_gravity": "RN-PID with gravity estimate (51)",
    "npid_unbounded": "NPID, ε_I = ∞ (Sch.-B)",
    "npid_back_calculation": "NPID + back-calculation",
    "npid_conditional_integration": "NPID + conditional integration",
    "open_loop": "no control (τ = 0)",
}

_RNPID_LAWS = ("rnpid", "rnpid_simplified", "rnpid_gravity")


def _mat(a) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in np.asarray(a, dtype=float))


@dataclass(frozen=True)
class ControllerSpec:
    """Everything a scheme needs, in SI units, as hashable values.

    ``proportional``: "shaped" (K_p s(x̃), (20)/(51)) or "linear" (K_p x̃, (46)).
    ``s_I``: the integral shaping actually used (ε_I = ∞ for the NPID schemes).
    ``gravity_scale``: the scale of ĝ = scale · g in (51), or None.
    ``anti_windup``: "none", "back_calculation" or "conditional_integration".
    """

    scheme: str
    proportional: str
    s: ShapingFunction
    s_I: ShapingFunction
    gravity_scale: float | None
    anti_windup: str
    K_p: tuple[tuple[float, ...], ...]
    K_v: tuple[tuple[float, ...], ...]
    K_I: tuple[tuple[float, ...], ...]
    alpha: float
    tau_max: tuple[float, ...]
    K_t: float
    x_d: tuple[float, ...]
    base_law: str

    @classmethod
    def from_config(cls, config: Config, scheme: str) -> ControllerSpec:
        if scheme not in SCHEMES:
            raise ValueError(f"unknown scheme {scheme!r}; expected one of {list(SCHEMES)}")
        c = config.controller
        base = c.law if c.law in _RNPID_LAWS else "rnpid_simplified"
        law = scheme if scheme in _RNPID_LAWS else base
        s = ShapingFunction.from_config(config.shaping("s"))
        s_I = ShapingFunction.from_config(config.shaping("s_I"))
        if scheme.startswith("npid_"):
            s_I = s_I.with_eps([math.inf] * config.n)
        gains = config.gains()
        return cls(
            scheme=scheme,
            proportional="linear" if law == "rnpid_simplified" else "shaped",
            s=s, s_I=s_I,
            gravity_scale=c.gravity_estimate.scale if law == "rnpid_gravity" else None,
            anti_windup={"npid_back_calculation": "back_calculation",
                         "npid_conditional_integration": "conditional_integration"}.get(
                             scheme, "none"),
            K_p=_mat(gains["K_p"]), K_v=_mat(gains["K_v"]), K_I=_mat(gains["K_I"]),
            alpha=float(c.alpha), tau_max=tuple(map(float, config.vector(c.tau_max))),
            K_t=float(c.back_calculation_gain), x_d=tuple(map(float, config.task.x_d)),
            base_law=base)

    @property
    def is_open_loop(self) -> bool:
        return self.scheme == "open_loop"


def _slopes_I(spec: ControllerSpec, w) -> ca.SX:
    """T_sI(w) as a column: the slopes of s_I (constant ρ_I for the linear NPID integral)."""
    out = []
    for i, (r, e) in enumerate(zip(spec.s_I.rho, spec.s_I.eps)):
        if math.isinf(e):
            out.append(ca.SX(r))
        elif spec.s_I.shape == "saturation":
            out.append(ca.if_else(ca.fabs(w[i]) < e, r, 0.0))
        elif spec.s_I.shape == "tanh":
            out.append(r / ca.cosh(w[i] / e) ** 2)
        else:
            out.append(ca.if_else(ca.fabs(w[i]) < e, r * ca.cos(math.pi * w[i] / (2 * e)), 0.0))
    return ca.vertcat(*out)


def commanded_torque(spec: ControllerSpec, fn: ModelFunctions, q_m, qd_m, x_m, w):
    """τ_cmd of (20), (46) or (51) from the measured q, q̇, x and the integrator state w."""
    n = q_m.shape[0]
    if spec.is_open_loop:
        return ca.SX.zeros(n)
    x_err = x_m - ca.DM(spec.x_d)
    Jh = fn.Jhat(q_m)
    p_term = x_err if spec.proportional == "linear" else spec.s.casadi(x_err)
    tau = (-ca.mtimes(ca.DM(spec.K_v), qd_m)
           - ca.mtimes(Jh.T, ca.mtimes(ca.DM(spec.K_p), p_term))
           - ca.mtimes(Jh.T, ca.mtimes(ca.DM(spec.K_I), spec.s_I.casadi(w))))
    if spec.gravity_scale is not None:
        tau = tau + spec.gravity_scale * fn.g(q_m)
    return tau


def saturate(tau, tau_max) -> ca.SX:
    """Actuator saturation (17): τ_app,i = max(−τ̄_i, min(τ̄_i, τ_cmd,i))."""
    lim = ca.DM(tau_max)
    return ca.fmin(lim, ca.fmax(-lim, tau))


def integrator_rate(spec: ControllerSpec, fn: ModelFunctions, q_m, qd_m, x_m, w,
                    tau_cmd, tau_app):
    """ẇ of (21), with the back-calculation or clamping term of the NPID anti-windup schemes."""
    n = q_m.shape[0]
    if spec.is_open_loop:
        return ca.SX.zeros(n)
    x_err = x_m - ca.DM(spec.x_d)
    Jh = fn.Jhat(q_m)
    w_dot = ca.mtimes(Jh, qd_m) + spec.alpha * spec.s.casadi(x_err)
    if spec.anti_windup == "none":
        return w_dot
    # ∂τ_cmd/∂w = −Ĵᵀ K_I T_sI: how each entry of w moves each joint torque.
    gain = ca.mtimes(Jh.T, ca.mtimes(ca.DM(spec.K_I), ca.diag(_slopes_I(spec, w))))
    if spec.anti_windup == "back_calculation":
        return w_dot + spec.K_t * ca.solve(gain, tau_cmd - tau_app)
    lim = ca.DM(spec.tau_max)
    layer = CONDITIONAL_INTEGRATION_LAYER * lim
    frozen = []
    for i in range(n):
        freeze = ca.SX(0)
        for j in range(n):
            effect = -gain[j, i] * w_dot[i]          # d τ_cmd,j / dt from ẇ_i
            depth = ca.fmin(1.0, ca.fmax(0.0, (ca.fabs(tau_cmd[j]) - lim[j]) / layer[j]))
            freeze = ca.fmax(freeze, ca.if_else(ca.sign(tau_cmd[j]) * effect > 0, depth, 0.0))
        frozen.append((1 - freeze) * w_dot[i])
    return ca.vertcat(*frozen)
