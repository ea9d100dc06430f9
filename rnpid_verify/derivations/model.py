"""The arm model as SymPy objects, built once from a validated configuration.

Everything numeric in the project (CasADi integrators, NLPs, ball enclosures) is generated
from the matrices held here; no formula is typed twice.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import sympy as sp

from ..config import Config
from ..errors import ModelError
from ..expressions import parse_expression
from .codegen import casadi_function, to_numpy
from .mechanics import (
    christoffel_C,
    forward_kinematics,
    jacobian,
    link_points,
    planar_dynamics,
)

__all__ = ["ArmModel", "ModelFunctions", "build_model", "joint_symbols", "exact"]


def joint_symbols(n: int) -> tuple[tuple[sp.Symbol, ...], tuple[sp.Symbol, ...]]:
    """The symbols q1..qn and dq1..dqn (q̇) used in every formula."""
    q = sp.symbols(f"q1:{n + 1}", real=True)
    qd = sp.symbols(f"dq1:{n + 1}", real=True)
    return tuple(q), tuple(qd)


def exact(value: float) -> sp.Rational:
    """The decimal a user wrote (0.8) as an exact rational (4/5), not its binary double."""
    return sp.Rational(repr(float(value)))


@dataclass(frozen=True)
class ModelFunctions:
    """CasADi functions of the model: M(q), C(q, q̇), g(q), x(q), J(q), Ĵ(q)."""

    M: ca.Function
    C: ca.Function
    g: ca.Function
    x: ca.Function
    J: ca.Function
    Jhat: ca.Function


@dataclass(frozen=True, eq=False)
class ArmModel:
    """The manipulator (3) and its kinematics, as SymPy matrices in q and q̇.

    ``C`` is the Coriolis matrix the tool uses (the Christoffel one unless the config asks
    for the printed one); ``C_christoffel`` and ``C_printed`` are kept for the checks.
    ``x``/``J`` are the true kinematics, ``x_hat`` the controller's estimated kinematics and
    ``Jhat`` the Ĵ the controller uses: ``Jhat_derived`` = ∂x̂/∂q unless
    ``estimate.jacobian_source = "printed"`` selects ``Jhat_printed``.
    """

    n: int
    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    M: sp.Matrix
    C: sp.Matrix
    g: sp.Matrix
    x: sp.Matrix
    J: sp.Matrix
    x_hat: sp.Matrix
    Jhat: sp.Matrix
    C_christoffel: sp.Matrix
    C_printed: sp.Matrix | None = None
    Jhat_printed: sp.Matrix | None = None
    Jhat_derived: sp.Matrix | None = None
    source: str = "planar"
    lengths: tuple[float, ...] = ()
    gravity: tuple[float, float] = (0.0, 9.8)
    angles: str = "absolute"
    convention: str = "paper"
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @functools.cached_property
    def functions(self) -> ModelFunctions:
        q, qd = self.q, self.qd
        return ModelFunctions(
            M=casadi_function("M", [q], self.M, ["q"], "M"),
            C=casadi_function("C", [q, qd], self.C, ["q", "dq"], "C"),
            g=casadi_function("g", [q], self.g, ["q"], "g"),
            x=casadi_function("x", [q], self.x, ["q"], "x"),
            J=casadi_function("J", [q], self.J, ["q"], "J"),
            Jhat=casadi_function("Jhat", [q], self.Jhat, ["q"], "Jhat"),
        )

    def numpy(self, name: str):
        """A vectorised NumPy function of q (and q̇ for ``C``) for a model matrix."""
        if name not in self._cache:
            args = list(self.q) + (list(self.qd) if name == "C" else [])
            self._cache[name] = to_numpy(args, getattr(self, name))
        return self._cache[name]

    def link_points(self, q) -> np.ndarray:
        """Base, joints and tip of the true arm at configuration q (shape (n,)): an array
        (n + 1, 2) [m], from the same kinematics as x(q) (planar arms; the paper's or the
        standard convention)."""
        if "link_points" not in self._cache:
            lengths = [exact(v) for v in self.lengths]
            P = link_points(lengths, self.q, self.angles, self.convention)
            self._cache["link_points"] = to_numpy(list(self.q), P)
        return np.asarray(self._cache["link_points"](*np.asarray(q, float)), float).T

    def forward(self, q: np.ndarray) -> np.ndarray:
        """True task position x(q) for q of shape (n,) or (n, k)."""
        q = np.asarray(q, dtype=float)
        return self.numpy("x")(*q)[:, 0] if q.ndim == 1 else self.numpy("x")(*q)[:, 0, :]

    def inverse_kinematics(self, x_target, branch: str | None = None,
                           tol: float = 1e-12) -> list[np.ndarray]:
        """All solutions q in (−π, π]^n of x(q) = x_target found by Newton's method from a
        grid of starts (deduplicated), optionally only the given elbow branch (sign of
        sin(θ_2 − θ_1) for two links)."""
        x_target = np.asarray(x_target, dtype=float)
        fx, fJ = self.numpy("x"), self.numpy("J")
        grid = np.linspace(-math.pi, math.pi, 9)[:-1]
        starts = np.stack(np.meshgrid(*([grid] * self.n), indexing="ij")).reshape(self.n, -1)
        found: list[np.ndarray] = []
        for z in starts.T:
            z = z.copy()
            for _ in range(60):
                r = fx(*z)[:, 0] - x_target
                if np.linalg.norm(r) < tol:
                    break
                Jz = fJ(*z)
                try:
                    z = z - np.linalg.solve(Jz, r)
                except np.linalg.LinAlgError:
                    break
            if np.linalg.norm(fx(*z)[:, 0] - x_target) < 1e-10:
                z = (z + math.pi) % (2 * math.pi) - math.pi
                if not any(np.allclose(z, f, atol=1e-8) for f in found):
                    found.append(z)
        if branch is not None:
            found = [z for z in found if self.elbow_branch(z) == branch]
        return sorted(found, key=lambda z: tuple(z))

    def elbow_branch(self, q) -> str | None:
        """"positive"/"negative": the sign of sin(θ_2 − θ_1) (two or more links)."""
        if self.n < 2:
            return None
        theta2_rel = q[1] - q[0] if self.angles == "absolute" else q[1]
        return "positive" if math.sin(theta2_rel) > 0 else "negative"


def _formula_matrix(rows, symbols, path: str) -> sp.Matrix:
    return sp.Matrix([[parse_expression(t, symbols, f"{path}.{i}.{j}")
                       for j, t in enumerate(row)] for i, row in enumerate(rows)])


def build_model(config: Config) -> ArmModel:
    """Derive the model of a configuration: kinematics, Ĵ, M, g, and C by Christoffel."""
    n = config.n
    q, qd = joint_symbols(n)
    kin, est, arm = config.kinematics, config.estimate, config.arm
    lengths = [exact(v) for v in kin.lengths]
    x = forward_kinematics(lengths, q, kin.angles, kin.convention)
    J = jacobian(x, q)
    offset = exact(est.orientation_offset_deg) * sp.pi / 180
    x_hat = forward_kinematics([exact(v) for v in est.lengths], q, kin.angles, kin.convention,
                               frame_rotation=offset)
    Jhat = jacobian(x_hat, q).applyfunc(sp.simplify)
    names_q = {str(s): s for s in q}
    names_qqd = names_q | {str(s): s for s in qd}
    if arm.model == "planar":
        M, g = planar_dynamics(lengths, [exact(v) for v in arm.masses],
                               [exact(v) for v in arm.com], [exact(v) for v in arm.inertias],
                               [exact(v) for v in arm.gravity], q, kin.angles, kin.convention)
    else:
        M = _formula_matrix(arm.M, names_q, "arm.M")
        g = sp.Matrix([parse_expression(t, names_q, f"arm.g.{i}") for i, t in enumerate(arm.g)])
        if any(e.free_symbols - set(q) for e in M) or any(e.free_symbols - set(q) for e in g):
            raise ModelError("arm.M and arm.g may depend on q only")
    C_ch = christoffel_C(M, q, qd)
    C_printed = (_formula_matrix(arm.C_printed, names_qqd, "arm.C_printed")
                 if arm.C_printed is not None else None)
    Jhat_printed = (_formula_matrix(est.jacobian_printed, names_q, "estimate.jacobian_printed")
                    if est.jacobian_printed is not None else None)
    C = C_printed if arm.C_source == "printed" else C_ch
    used = Jhat_printed if est.jacobian_source == "printed" else Jhat
    return ArmModel(n=n, q=q, qd=qd, M=M, C=C, g=g, x=x, J=J, x_hat=x_hat, Jhat=used,
                    C_christoffel=C_ch, C_printed=C_printed, Jhat_printed=Jhat_printed,
                    Jhat_derived=Jhat,
                    source=arm.model, lengths=tuple(kin.lengths), gravity=tuple(arm.gravity),
                    angles=kin.angles, convention=kin.convention)
