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
from ..errors import ConfigError, ModelError
from ..expressions import parse_expression
from .codegen import casadi_function, to_numpy
from .deadline import simplification_deadline
from .formula_checks import (
    SamplePoints,
    entry_keys,
    require_differentiable_terms,
    require_nonzero_denominators,
    require_positive_definite,
    require_real_finite,
    require_symmetric,
)
from .mechanics import (
    christoffel_C,
    forward_kinematics,
    jacobian,
    link_angles,
    link_points,
    planar_dynamics,
)

__all__ = ["ArmModel", "ModelFunctions", "build_model", "joint_symbols", "exact",
           "exact_angle"]


def joint_symbols(n: int) -> tuple[tuple[sp.Symbol, ...], tuple[sp.Symbol, ...]]:
    """The symbols q1..qn and dq1..dqn (q̇) used in every formula."""
    q = sp.symbols(f"q1:{n + 1}", real=True)
    qd = sp.symbols(f"dq1:{n + 1}", real=True)
    return tuple(q), tuple(qd)


def exact(value: float) -> sp.Rational:
    """The decimal a user wrote (0.8) as an exact rational (4/5), not its binary double."""
    return sp.Rational(repr(float(value)))


# An angle within this of a multiple of π/12 (15°) is that multiple: the direction of a URDF
# link at q = 0 comes from atan2 of rotated frames, -π/2 + 2e-16 for a link hanging down.
ANGLE_SNAP = 1e-12


def exact_angle(value: float) -> sp.Expr:
    """A link's angle offset [rad] as an exact multiple of π/12 when it is one up to
    rounding (so that cos(q - π/2) is sin(q)), else the exact rational of its double."""
    k = round(value / (math.pi / 12))
    if abs(value - k * math.pi / 12) < ANGLE_SNAP:
        return sp.Rational(k, 12) * sp.pi
    return exact(value)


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
    angle_offsets: tuple[sp.Expr, ...] | None = None   # β_i of a URDF arm [rad]
    joint_signs: tuple[int, ...] | None = None         # s_k of a URDF arm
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

    def memo(self, key, build):
        """``build()`` once per model and ``key``: for what depends on the model alone (the
        compiled matrices, the bound quantities, the solutions of an inverse kinematics)."""
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def numpy(self, name: str):
        """A vectorised NumPy function of q (and q̇ for ``C``) for a model matrix."""
        args = list(self.q) + (list(self.qd) if name == "C" else [])
        return self.memo(name, lambda: to_numpy(args, getattr(self, name)))

    def link_points(self, q) -> np.ndarray:
        """Base, joints and tip of the true arm at configuration q (shape (n,)): an array
        (n + 1, 2) [m], from the same kinematics as x(q) (planar arms; the paper's or the
        standard convention)."""
        def build():
            lengths = [exact(v) for v in self.lengths]
            P = link_points(lengths, self.q, self.angles, self.convention,
                            offsets=self.angle_offsets, signs=self.joint_signs)
            return to_numpy(list(self.q), P)

        return np.asarray(self.memo("link_points", build)(*np.asarray(q, float)), float).T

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
        # every stage asks for the same targets (x_d, x(0)); the search is answered once
        key = ("inverse_kinematics", tuple(x_target.ravel().tolist()), branch, tol)
        found = self.memo(key, lambda: self._newton_solutions(x_target, branch, tol))
        return [z.copy() for z in found]

    def _newton_solutions(self, x_target: np.ndarray, branch: str | None,
                          tol: float) -> list[np.ndarray]:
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
        if self.angle_offsets is None and self.joint_signs is None:
            theta2_rel = q[1] - q[0] if self.angles == "absolute" else q[1]
        else:
            thetas = link_angles([float(v) for v in q[:2]], self.angles,
                                 self.angle_offsets[:2] if self.angle_offsets else None,
                                 self.joint_signs[:2] if self.joint_signs else None)
            theta2_rel = float(thetas[1] - thetas[0])
        return "positive" if math.sin(theta2_rel) > 0 else "negative"


def _formula_matrix(rows, symbols, path: str) -> sp.Matrix:
    return sp.Matrix([[parse_expression(t, symbols, f"{path}.{i}.{j}")
                       for j, t in enumerate(row)] for i, row in enumerate(rows)])


def _checked_formulas(exprs: sp.Matrix, keys: list[str], symbols, points) -> np.ndarray:
    """The values of user formulas at the sample points, after refusing a formula that
    divides by zero or is not a finite real number at one of them."""
    for key, expr in zip(keys, exprs):
        require_nonzero_denominators(expr, symbols, points, key)
    return require_real_finite(exprs, symbols, points, keys)


def _printed_dynamics(arm, q, samples: SamplePoints) -> tuple[sp.Matrix, sp.Matrix]:
    """M(q) and g(q) from the formulas of a ``matrices`` arm, refused unless M is symmetric
    and positive definite and both are finite and real on the workspace box."""
    names_q = {str(s): s for s in q}
    n = len(q)
    M = _formula_matrix(arm.M, names_q, "arm.M")
    g = sp.Matrix([parse_expression(t, names_q, f"arm.g.{i}") for i, t in enumerate(arm.g)])
    if any(e.free_symbols - set(q) for e in M) or any(e.free_symbols - set(q) for e in g):
        raise ModelError("arm.M and arm.g may depend on q only")
    M_values = _checked_formulas(M, entry_keys("arm.M", n, n), q, samples.q)
    _checked_formulas(g, entry_keys("arm.g", n, 1, vector=True), q, samples.q)
    M = require_symmetric(M, M_values, samples.q, "arm.M")
    require_positive_definite(M_values, samples.q, "arm.M",
                              "the inertia matrix of an arm is positive definite everywhere")
    return M, g


def _require_usable_planar_model(arm, M: sp.Matrix, g: sp.Matrix, q,
                                 samples: SamplePoints) -> None:
    """Refuse link parameters whose M(q) is singular (a last link with neither a
    centre-of-mass offset nor an inertia) or whose M or g overflows double precision."""
    n = len(q)
    if arm.model == "urdf":
        chain = arm.chain
        if chain.com[-1] == chain.com_lateral[-1] == chain.inertias[-1] == 0:
            raise ConfigError(f"link {chain.links[-1]!r} has its centre of mass on the axis of "
                              f"joint {chain.joints[-1]!r} and no inertia about it, so M(q) "
                              f"is singular", "arm.urdf")
        what = "M(q) and g(q) from the <inertial> elements of arm.urdf"
        values = require_real_finite(M, q, samples.q, ["arm.urdf"] * n * n, what)
        require_real_finite(g, q, samples.q, ["arm.urdf"] * n, what)
        require_positive_definite(values, samples.q, "arm.urdf",
                                  "check the <inertial> elements of the moving links")
        return
    if arm.com[-1] == 0 and arm.inertias[-1] == 0:
        # Joint n moves link n alone: without inertia about the joint, M's last column is 0.
        raise ConfigError("the last link has arm.com = 0 and arm.inertias = 0, so nothing "
                          "resists the acceleration of its joint and M(q) is singular; give "
                          "it a positive inertia or centre-of-mass distance",
                          f"arm.inertias.{n - 1}")
    what = "M(q) from arm.masses, arm.com, arm.inertias and kinematics.lengths"
    values = require_real_finite(M, q, samples.q, ["arm"] * n * n, what)
    require_real_finite(g, q, samples.q, ["arm"] * n,
                        "g(q) from arm.masses, arm.com, arm.gravity and kinematics.lengths")
    require_positive_definite(values, samples.q, "arm",
                              "check arm.masses, arm.com and arm.inertias")


def _simplify_formulas_of_M(expr: sp.Expr) -> sp.Expr:
    """``sp.simplify`` under the time limit, for expressions built from arm.M."""
    with simplification_deadline("arm.M"):
        return sp.simplify(expr)


def _christoffel_of_formulas(M: sp.Matrix, q, qd) -> sp.Matrix:
    """The Christoffel C of a user's M, each entry simplified under the time limit, refused
    when M is not differentiable or SymPy fails on it (the failure is the formula's: name
    its key)."""
    try:
        C = christoffel_C(M, q, qd, simplify=_simplify_formulas_of_M)
    except ConfigError:
        raise
    except (ArithmeticError, ValueError, RecursionError) as exc:
        raise ConfigError(f"SymPy could not derive the Coriolis matrix from M(q) "
                          f"({type(exc).__name__}: {exc})", "arm.M") from exc
    require_differentiable_terms(C, "arm.M")
    return C


def build_model(config: Config) -> ArmModel:
    """Derive the model of a configuration: kinematics, Ĵ, M, g, and C by Christoffel.

    User formulas are checked first, before any symbolic work on them: at the centre and
    the corners of the workspace box they must be finite and real, M symmetric and positive
    definite (:mod:`.formula_checks`); their simplification runs under the time limit of
    :mod:`.deadline`. Each refusal is a :class:`~rnpid_verify.errors.ConfigError` naming
    the config key.
    """
    n = config.n
    q, qd = joint_symbols(n)
    kin, est, arm = config.kinematics, config.estimate, config.arm
    samples = SamplePoints.of_box(config.workspace.q_lower, config.workspace.q_upper)
    names_q = {str(s): s for s in q}
    names_qqd = names_q | {str(s): s for s in qd}
    lengths = [exact(v) for v in kin.lengths]
    C_printed = Jhat_printed = None
    if arm.C_printed is not None:
        C_printed = _formula_matrix(arm.C_printed, names_qqd, "arm.C_printed")
        _checked_formulas(C_printed, entry_keys("arm.C_printed", n, n), list(q) + list(qd),
                          samples.q_qd)
    if est.jacobian_printed is not None:
        Jhat_printed = _formula_matrix(est.jacobian_printed, names_q, "estimate.jacobian_printed")
        _checked_formulas(Jhat_printed, entry_keys("estimate.jacobian_printed", n, n), q,
                          samples.q)
    offsets = signs = None
    gravity = arm.gravity
    if arm.model == "planar":
        M, g = planar_dynamics(lengths, [exact(v) for v in arm.masses],
                               [exact(v) for v in arm.com], [exact(v) for v in arm.inertias],
                               [exact(v) for v in arm.gravity], q, kin.angles, kin.convention)
        _require_usable_planar_model(arm, M, g, q, samples)
        C_ch = christoffel_C(M, q, qd)
    elif arm.model == "urdf":
        # The URDF's planar arm (rnpid_verify.urdf): the planar model with the angle
        # offsets and joint signs of the file, and centres of mass off the link lines.
        chain = arm.chain
        offsets = tuple(exact_angle(v) for v in chain.angle_offsets)
        signs = tuple(chain.joint_signs)
        gravity = chain.gravity
        M, g = planar_dynamics(lengths, [exact(v) for v in chain.masses],
                               [exact(v) for v in chain.com],
                               [exact(v) for v in chain.inertias],
                               [exact(v) for v in gravity], q, kin.angles, kin.convention,
                               offsets=offsets, signs=signs,
                               com_lateral=[exact(v) for v in chain.com_lateral])
        _require_usable_planar_model(arm, M, g, q, samples)
        C_ch = christoffel_C(M, q, qd)
    else:
        M, g = _printed_dynamics(arm, q, samples)
        C_ch = _christoffel_of_formulas(M, q, qd)
        require_real_finite(C_ch, list(q) + list(qd), samples.q_qd, ["arm.M"] * n * n,
                            "the Coriolis matrix C(q, q̇) from the derivatives of M(q)")
    x = forward_kinematics(lengths, q, kin.angles, kin.convention, offsets=offsets,
                           signs=signs)
    J = jacobian(x, q)
    offset = exact(est.orientation_offset_deg) * sp.pi / 180
    x_hat = forward_kinematics([exact(v) for v in est.lengths], q, kin.angles, kin.convention,
                               frame_rotation=offset, offsets=offsets, signs=signs)
    Jhat = jacobian(x_hat, q).applyfunc(sp.simplify)
    C = C_printed if arm.C_source == "printed" else C_ch
    used = Jhat_printed if est.jacobian_source == "printed" else Jhat
    return ArmModel(n=n, q=q, qd=qd, M=M, C=C, g=g, x=x, J=J, x_hat=x_hat, Jhat=used,
                    C_christoffel=C_ch, C_printed=C_printed, Jhat_printed=Jhat_printed,
                    Jhat_derived=Jhat,
                    source=arm.model, lengths=tuple(kin.lengths), gravity=tuple(gravity),
                    angles=kin.angles, convention=kin.convention, angle_offsets=offsets,
                    joint_signs=signs)
