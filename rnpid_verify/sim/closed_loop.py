"""The closed loop as one CasADi ODE: manipulator (3) or (56), actuator saturation (17),
disturbance (47), measurement noise and a control law of :mod:`.controllers`.

State  ξ = [q, q̇, w, z̄]: joint angles [rad], velocities [rad/s], the integrator w of (21)
[m s] and, with friction on, the scaled LuGre bristle states z̄ = σ0 z / f_s (dimensionless,
see :mod:`.lugre`). Input u = [τ_d, n_q, n_q̇, n_x], held over each sample interval.

Plant: M(q) q̈ + C(q, q̇) q̇ + g(q) + τ_f = τ_app + τ_d, (47)/(56), with M, C, g the CasADi
functions of :mod:`rnpid_verify.derivations.model` (never retyped here). LuGre acts on each
joint's own velocity q̇_i, as (56) prints it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..config import Config, LuGre
from ..derivations.model import ArmModel
from .controllers import ControllerSpec, commanded_torque, integrator_rate, saturate
from .lugre import bristle_rate, bristle_scale, friction_torque

__all__ = ["PlantSwitches", "ClosedLoop", "build_closed_loop", "initial_state",
           "initial_joint_angles"]


@dataclass(frozen=True)
class PlantSwitches:
    """What is switched on besides the arm and the controller.

    Scenarios of Section 4: ``nominal`` (Figs. 4, 5, 7, 9) has no τ_d, noise or friction;
    ``perturbed`` (Figs. 6, 8) has all three. Saturation (17) is on in both.
    """

    saturation: bool = True
    friction: bool = False
    disturbance: bool = False
    noise: bool = False

    @classmethod
    def for_scenario(cls, scenario: str) -> PlantSwitches:
        if scenario == "nominal":
            return cls()
        if scenario == "perturbed":
            return cls(friction=True, disturbance=True, noise=True)
        raise ValueError(f"unknown scenario {scenario!r}; expected 'nominal' or 'perturbed'")


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The closed-loop ODE ξ̇ = f(ξ, u) and its output map, as CasADi functions.

    ``ode(xi, u) -> xi_dot``; ``outputs(xi, u) -> y = [x, τ_cmd, τ_app, s_I(w), τ_f]``
    (stacked, n rows each; x is the true task position). ``slices`` name the blocks of ξ.
    """

    n: int
    nx: int
    nu: int
    ode: ca.Function
    outputs: ca.Function
    slices: dict
    spec: ControllerSpec
    switches: PlantSwitches
    lugre: LuGre

    def output_map(self, count: int) -> ca.Function:
        """``outputs`` mapped over ``count`` columns (cached)."""
        return _output_map(self, count)

    def unscaled_bristle(self, xi: np.ndarray) -> np.ndarray | None:
        """The deflections z [rad] from states of shape (nx, k), or None without friction."""
        if "zbar" not in self.slices:
            return None
        return bristle_scale(self.lugre) * xi[self.slices["zbar"]]


def build_closed_loop(model: ArmModel, config: Config, scheme: str,
                      switches: PlantSwitches) -> ClosedLoop:
    """Assemble the closed loop of ``scheme`` for ``model`` (cached per arguments)."""
    spec = ControllerSpec.from_config(config, scheme)
    return _build(model, spec, switches, config.simulation.lugre)


@functools.lru_cache(maxsize=64)
def _build(model: ArmModel, spec: ControllerSpec, switches: PlantSwitches,
           lugre: LuGre) -> ClosedLoop:
    n = model.n
    fn = model.functions
    q, qd, w = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("w", n)
    u = ca.SX.sym("u", 4 * n)
    tau_d, n_q, n_qd, n_x = (u[k * n:(k + 1) * n] for k in range(4))
    if not switches.disturbance:
        tau_d = ca.SX.zeros(n)
    if not switches.noise:
        n_q = n_qd = n_x = ca.SX.zeros(n)
    q_m, qd_m, x_m = q + n_q, qd + n_qd, fn.x(q) + n_x
    tau_cmd = commanded_torque(spec, fn, q_m, qd_m, x_m, w)
    tau_app = saturate(tau_cmd, spec.tau_max) if switches.saturation else tau_cmd
    w_dot = integrator_rate(spec, fn, q_m, qd_m, x_m, w, tau_cmd, tau_app)
    blocks = [q, qd, w]
    if switches.friction:
        zbar = ca.SX.sym("zbar", n)
        z = bristle_scale(lugre) * zbar
        tau_f = friction_torque(qd, z, lugre)
        zbar_dot = bristle_rate(qd, z, lugre) / bristle_scale(lugre)
        blocks.append(zbar)
    else:
        tau_f = ca.SX.zeros(n)
    rhs = tau_app + tau_d - ca.mtimes(fn.C(q, qd), qd) - fn.g(q) - tau_f
    qdd = ca.solve(fn.M(q), rhs)
    xi = ca.vertcat(*blocks)
    rates = [qd, qdd, w_dot] + ([zbar_dot] if switches.friction else [])
    xi_dot = ca.vertcat(*rates)
    names = ["q", "qd", "w"] + (["zbar"] if switches.friction else [])
    slices = {name: slice(k * n, (k + 1) * n) for k, name in enumerate(names)}
    ode = ca.Function("closed_loop", [xi, u], [xi_dot], ["xi", "u"], ["xi_dot"])
    # cse: the outputs share the kinematics and the law's terms (the same values, fewer
    # operations when they are mapped over every output sample)
    outputs = ca.Function("closed_loop_outputs", [xi, u],
                          [ca.cse(ca.vertcat(fn.x(q), tau_cmd, tau_app, spec.s_I.casadi(w),
                                             tau_f))],
                          ["xi", "u"], ["y"])
    return ClosedLoop(n=n, nx=xi.shape[0], nu=4 * n, ode=ode, outputs=outputs, slices=slices,
                      spec=spec, switches=switches, lugre=lugre)


@functools.lru_cache(maxsize=64)
def _output_map(loop: ClosedLoop, count: int) -> ca.Function:
    return loop.outputs.map(count)


def initial_joint_angles(model: ArmModel, config: Config) -> np.ndarray:
    """q(0): ``task.q0``, or the inverse kinematics of ``task.x0`` on ``task.ik_branch``."""
    task = config.task
    if task.q0 is not None:
        return np.asarray(task.q0, dtype=float)
    sols = model.inverse_kinematics(task.x0, task.ik_branch)
    if not sols:
        raise ValueError(f"task.x0 = {list(task.x0)} has no inverse-kinematics solution on the "
                         f"{task.ik_branch!r} branch")
    return np.asarray(sols[0], dtype=float)


def initial_state(model: ArmModel, config: Config, loop: ClosedLoop) -> np.ndarray:
    """ξ(0) = [q(0), q̇(0), w(0), z̄(0) = 0]."""
    n = loop.n
    task = config.task
    xi0 = np.zeros(loop.nx)
    xi0[loop.slices["q"]] = initial_joint_angles(model, config)
    xi0[loop.slices["qd"]] = np.zeros(n) if task.qd0 is None else task.qd0
    xi0[loop.slices["w"]] = np.zeros(n) if task.w0 is None else task.w0
    return xi0
