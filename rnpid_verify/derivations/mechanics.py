"""Planar n-link revolute arm: forward kinematics, analytic Jacobian (5), M(q) by
Euler-Lagrange, g(q) from the potential energy, C(q, q̇) from the Christoffel symbols.

Conventions (see :class:`rnpid_verify.config.Kinematics`): the link angles θ_i are q_i
("absolute") or q_1 + ... + q_i ("relative"); with the paper's convention a link of angle θ
points along (sin θ, cos θ), with the standard one along (cos θ, sin θ).

An arm read from a URDF (:mod:`rnpid_verify.urdf`) adds two things the hand-written planar
arms do not need: a constant offset β_i of each link angle (the direction of link i at
q = 0) and a sign s_k = ±1 per joint (−1 for an axis opposite to the first joint's), so that
θ_i = β_i + Σ_{k≤i} s_k q_k; and a centre of mass off the line of its link. Without them
every function below builds the same expressions as before.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import sympy as sp

from ..user_cache import cached_value

__all__ = ["link_angles", "link_points", "forward_kinematics", "jacobian", "planar_dynamics",
           "christoffel_C", "rotation"]


def link_angles(q: Sequence[sp.Symbol], angles: str, offsets: Sequence[sp.Expr] | None = None,
                signs: Sequence[int] | None = None) -> list[sp.Expr]:
    """The angle θ_i of each link: q_i ("absolute") or q_1 + ... + q_i ("relative"), with
    each joint's term multiplied by ``signs[k]`` and ``offsets[i]`` added (URDF arms)."""
    terms = [q_k if signs is None else signs[k] * q_k for k, q_k in enumerate(q)]
    if angles == "absolute":
        thetas = terms
    else:
        thetas = [sum(terms[: i + 1], sp.S.Zero) for i in range(len(q))]
    if offsets is not None:
        thetas = [theta + offset for theta, offset in zip(thetas, offsets)]
    return thetas


def _direction(theta: sp.Expr, convention: str) -> sp.Matrix:
    if convention == "paper":
        return sp.Matrix([sp.sin(theta), sp.cos(theta)])
    return sp.Matrix([sp.cos(theta), sp.sin(theta)])


def _across(theta: sp.Expr, convention: str) -> sp.Matrix:
    """The unit vector across a link of angle θ, towards increasing θ (d/dθ of its
    direction)."""
    if convention == "paper":
        return sp.Matrix([sp.cos(theta), -sp.sin(theta)])
    return sp.Matrix([-sp.sin(theta), sp.cos(theta)])


def rotation(angle: sp.Expr) -> sp.Matrix:
    """Rotation of the task plane by ``angle`` (from +x towards +y)."""
    return sp.Matrix([[sp.cos(angle), -sp.sin(angle)], [sp.sin(angle), sp.cos(angle)]])


def link_points(lengths: Sequence[sp.Expr], q: Sequence[sp.Symbol], angles: str,
                convention: str, frame_rotation: sp.Expr = sp.S.Zero,
                offsets: Sequence[sp.Expr] | None = None,
                signs: Sequence[int] | None = None) -> sp.Matrix:
    """The planar positions of the base, each joint and the tip, as the columns of a
    2×(n+1) matrix (the tip is the last column); ``offsets`` and ``signs`` as in
    :func:`link_angles`."""
    thetas = link_angles(q, angles, offsets, signs)
    points = [sp.zeros(2, 1)]
    for length, theta in zip(lengths, thetas):
        points.append(points[-1] + length * _direction(theta, convention))
    if frame_rotation != 0:
        points = [rotation(frame_rotation) * p for p in points]
    return sp.Matrix.hstack(*points)


def forward_kinematics(lengths: Sequence[sp.Expr], q: Sequence[sp.Symbol], angles: str,
                       convention: str, frame_rotation: sp.Expr = sp.S.Zero,
                       offsets: Sequence[sp.Expr] | None = None,
                       signs: Sequence[int] | None = None) -> sp.Matrix:
    """Task coordinates x(q): (x) for one link, (x, y) for two, (x, y, θ_n) for three.

    ``frame_rotation`` rotates the measured position (Fig. 3(b)) and adds to θ_n;
    ``offsets`` and ``signs`` as in :func:`link_angles`.
    """
    thetas = link_angles(q, angles, offsets, signs)
    tip = link_points(lengths, q, angles, convention, frame_rotation, offsets, signs)[:, -1]
    n = len(q)
    if n == 1:
        return sp.Matrix([tip[0]])
    if n == 2:
        return tip
    return sp.Matrix([tip[0], tip[1], thetas[-1] + frame_rotation])


def jacobian(x: sp.Matrix, q: Sequence[sp.Symbol]) -> sp.Matrix:
    """Analytic Jacobian (5): J(q) = ∂x/∂q."""
    return x.jacobian(sp.Matrix(q))


def planar_dynamics(lengths, masses, com, inertias, gravity, q, angles, convention,
                    offsets=None, signs=None, com_lateral=None):
    """M(q) and g(q) of a planar arm of rigid links by Euler-Lagrange.

    Link i has mass m_i at distance com_i along the link (and ``com_lateral[i]`` across it,
    towards increasing θ_i) and inertia I_i about its centre of mass; ``gravity`` is the
    gravity acceleration vector in the task frame; ``offsets`` and ``signs`` as in
    :func:`link_angles`. Returns (M, g) with g = ∂P/∂q, P = -Σ m_i gravityᵀ r_ci.

    Simplifying M is most of a model's derivation (5.6 of 7.2 s for the three-link
    example, 0.8 of 1.0 s for the Pelican one), so (M, g) are kept on disk for later runs
    (:func:`rnpid_verify.user_cache.cached_value`, ``dynamics/``), named by these
    arguments, this module's code and SymPy's version.
    """
    args = tuple(tuple(a) if isinstance(a, (list, tuple)) else a
                 for a in (lengths, masses, com, inertias, gravity, q, angles, convention,
                           offsets, signs, com_lateral))
    return cached_value("dynamics", "planar", __file__, sp.srepr(args),
                        lambda: _planar_dynamics(*args))


def _planar_dynamics(lengths, masses, com, inertias, gravity, q, angles, convention,
                     offsets, signs, com_lateral):
    thetas = link_angles(q, angles, offsets, signs)
    qv = sp.Matrix(q)
    n = len(q)
    M = sp.zeros(n, n)
    potential = sp.S.Zero
    joint = sp.zeros(2, 1)
    grav = sp.Matrix(gravity)
    for i in range(n):
        r_c = joint + com[i] * _direction(thetas[i], convention)
        if com_lateral is not None and com_lateral[i] != 0:
            r_c += com_lateral[i] * _across(thetas[i], convention)
        Jv = r_c.jacobian(qv)
        Jw = sp.Matrix([[sp.diff(thetas[i], qk) for qk in q]])
        M += masses[i] * Jv.T * Jv + inertias[i] * Jw.T * Jw
        potential += -masses[i] * (grav.T * r_c)[0]
        joint = joint + lengths[i] * _direction(thetas[i], convention)
    M = M.applyfunc(lambda e: sp.simplify(sp.trigsimp(e)))
    g = sp.Matrix([sp.simplify(sp.diff(potential, qk)) for qk in q])
    return M, g


def christoffel_C(M: sp.Matrix, q: Sequence[sp.Symbol], qd: Sequence[sp.Symbol],
                  simplify: Callable[[sp.Expr], sp.Expr] = sp.simplify) -> sp.Matrix:
    """C(q, q̇) from the Christoffel symbols of the first kind of M:
    C_kj = Σ_i ½ (∂M_kj/∂q_i + ∂M_ki/∂q_j − ∂M_ij/∂q_k) q̇_i.
    With this C, Ṁ − 2C is skew-symmetric, property (7). ``simplify`` is applied to each
    entry (a time-limited one for user formulas). With SymPy's own ``simplify`` (a pure
    function of its input) C is kept on disk as M is (:func:`planar_dynamics`)."""
    if simplify is sp.simplify:
        # named by the structure (srepr): pickles of equal matrices differ in how they
        # share subexpressions (a fresh M and one read back from disk)
        key = sp.srepr((sp.ImmutableMatrix(M), tuple(q), tuple(qd)))
        return sp.Matrix(cached_value("dynamics", "christoffel", __file__, key,
                                      lambda: sp.ImmutableMatrix(_christoffel(M, q, qd,
                                                                              simplify))))
    return _christoffel(M, q, qd, simplify)


def _christoffel(M, q, qd, simplify) -> sp.Matrix:
    n = len(q)
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = simplify(sum(
                sp.Rational(1, 2) * (sp.diff(M[k, j], q[i]) + sp.diff(M[k, i], q[j])
                                     - sp.diff(M[i, j], q[k])) * qd[i]
                for i in range(n)))
    return C
