"""Checks that refuse a model the derivation cannot use, before SymPy works on it.

The parser (:mod:`rnpid_verify.expressions`) bounds how a formula may be written; these
checks bound what it is on the workspace. Every formula (M, g, a printed C, a printed Ĵ) and
the M of a planar arm is evaluated at the centre and the corners of the box
[workspace.q_lower, workspace.q_upper], with q̇ = 0 and q̇ = ±:data:`PROBE_VELOCITY` on every
joint where q̇ appears. There each value must be real, finite and at most
:data:`MAX_MODEL_VALUE` in size, M must be symmetric (decided symbolically) and positive
definite, and no denominator may simplify to 0. Each refusal is a
:class:`~rnpid_verify.errors.ConfigError` naming the config key and the point.

These are refusals of bad input; the model checks of :mod:`.checks` report, as statuses,
whether a usable model has the properties the paper claims for it.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from ..errors import ConfigError
from .codegen import to_numpy
from .deadline import simplification_deadline

__all__ = ["PROBE_VELOCITY", "MAX_MODEL_VALUE", "MIN_EIGENVALUE_RATIO", "SYMMETRY_RTOL",
           "SamplePoints", "entry_keys", "require_real_finite", "require_nonzero_denominators",
           "require_symmetric", "require_positive_definite", "require_differentiable_terms"]

PROBE_VELOCITY = 0.5      # rad/s: q̇ probed in C(q, q̇), both signs; C is linear in q̇ for arms
# Largest |value| of a model entry: the verifier squares entries (norms, eigenvalues,
# Ĵ⁻ᵀMĴ⁻¹), and a square beyond 1e308 overflows double precision.
MAX_MODEL_VALUE = 1e150
# M is refused at a point where λ_min(M) ≤ this × λ_max(M): there M is singular to double
# precision, and M⁻¹ in the dynamics has no correct digit.
MIN_EIGENVALUE_RATIO = 1e-12
# M[i][j] and M[j][i] whose values differ by more than this × max|M| at a sample point are
# different functions; rounding of formulas of a few terms is far below it.
SYMMETRY_RTOL = 1e-9
# A denominator whose value is at most this × the sum of its terms' sizes at every sample
# point is suspected to be 0 and simplified (cancellation of a few terms leaves ~1e-16).
ZERO_DENOMINATOR_RTOL = 1e-12
# The functions the back ends of codegen evaluate; a derivative of M outside them (sign(x)
# from abs(x)) means M is not differentiable.
_GENERATED_FUNCTIONS = (sp.sin, sp.cos, sp.tan, sp.exp, sp.tanh, sp.atan, sp.Abs)


@dataclass(frozen=True, eq=False)
class SamplePoints:
    """Where user formulas are evaluated: ``q`` holds the centre and the 2ⁿ corners of a box
    of joint space [rad], shape (n, 1 + 2ⁿ); ``q_qd`` the same points with the probe
    velocities 0, +v and −v on every joint [rad/s] below them, shape (2n, 3(1 + 2ⁿ))."""

    q: np.ndarray
    q_qd: np.ndarray

    @classmethod
    def of_box(cls, lower: Sequence[float], upper: Sequence[float]) -> SamplePoints:
        """The points of the box [lower, upper] (workspace.q_lower, workspace.q_upper)."""
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        corners = np.array(list(itertools.product(*zip(lower, upper)))).T
        q = np.column_stack([(lower + upper) / 2, corners])
        n, k = q.shape
        probes = [np.full((n, k), s * PROBE_VELOCITY) for s in (0.0, 1.0, -1.0)]
        return cls(q=q, q_qd=np.vstack([np.tile(q, 3), np.hstack(probes)]))


def entry_keys(path: str, rows: int, cols: int, vector: bool = False) -> list[str]:
    """The config keys of the entries of a matrix in row-major order: ``arm.M.0.1`` for a
    list of rows, ``arm.g.1`` for a vector (kept as a column)."""
    if vector:
        return [f"{path}.{i}" for i in range(rows)]
    return [f"{path}.{i}.{j}" for i in range(rows) for j in range(cols)]


def _point_text(point: np.ndarray, n_q: int) -> str:
    fmt = lambda v: ", ".join(f"{x:.6g}" for x in v)  # noqa: E731
    if len(point) == n_q:
        return f"q = ({fmt(point)})"
    return f"(q, q̇) = ({fmt(point[:n_q])}; {fmt(point[n_q:])})"


def _values(exprs, symbols, points: np.ndarray, dtype=float) -> np.ndarray | None:
    """The values of ``exprs`` at the columns of ``points`` (entries first, points last), or
    None when a constant is too large for a double (Python's int to float conversion)."""
    with np.errstate(all="ignore"):
        try:
            return to_numpy(list(symbols), exprs, dtype)(*points)
        except (OverflowError, ZeroDivisionError):
            return None


def _why_not_finite(expr: sp.Expr, symbols, point: np.ndarray, value: float) -> tuple[str, str]:
    """Why ``expr`` has no usable real value at ``point``: what it is there, and what that
    means (the two halves of the message around the point)."""
    if np.isfinite(value):
        return (f"is {value:.4g}", f"; the most a model value may be in size is "
                f"{MAX_MODEL_VALUE:g} (the verifier squares model values)")
    try:  # complex arithmetic only says why: a failure of it leaves the plainer words
        z = _values(expr, symbols, point[:, None], dtype=complex)
    except (TypeError, ValueError):
        z = None
    z = None if z is None else complex(np.ravel(z)[0])
    if z is not None and np.isfinite(z) and z.imag != 0:
        return ("is not real", f": its value there is {z.real:.4g}{z.imag:+.4g}j (e.g. the "
                "square root of a negative number); formulas must be real on the whole box "
                "[workspace.q_lower, workspace.q_upper]")
    if np.isinf(value) or (z is not None and np.isinf(z)):
        return ("is infinite", " (a division by zero, or a value too large for double "
                "precision)")
    return "is undefined", " (NaN: e.g. 0/0 or infinity minus infinity)"


def require_real_finite(exprs: sp.Matrix, symbols, points: np.ndarray, keys: Sequence[str],
                        what: str = "the formula") -> np.ndarray:
    """The values of ``exprs`` at ``points`` (shape (rows, cols, k)), after refusing an entry
    that is complex, infinite, NaN or larger than :data:`MAX_MODEL_VALUE` at one of them.

    Parameters
    ----------
    exprs : sympy.Matrix
        The entries (a vector as a column).
    symbols : sequence of sympy.Symbol
        The arguments (q, or q then q̇), in the order of the rows of ``points``.
    points : numpy.ndarray
        Shape (len(symbols), k).
    keys : sequence of str
        The config key of each entry, row-major (:func:`entry_keys`).
    what : str
        The words for ``exprs`` in the message.

    Raises
    ------
    ConfigError
        Naming the entry's key and the point.
    """
    n_q = sum(not str(s).startswith("dq") for s in symbols)
    flat = list(exprs)
    values = _values(exprs, symbols, points)
    if values is None:
        overflowing = [key for key, entry in zip(keys, flat)
                       if _values(entry, symbols, points) is None] or list(keys[:1])
        raise ConfigError(f"{what} has a constant too large for double precision (above "
                          "1.8e308)", overflowing[0])
    values = values.reshape(exprs.shape + (points.shape[1],))
    bad = ~np.isfinite(values) | (np.abs(values) > MAX_MODEL_VALUE)
    if bad.any():
        i, j, k = (int(v) for v in np.argwhere(bad)[0])
        state, detail = _why_not_finite(exprs[i, j], symbols, points[:, k], values[i, j, k])
        raise ConfigError(f"{what} {state} at {_point_text(points[:, k], n_q)}{detail}",
                          keys[i * exprs.cols + j])
    return values


def _denominators(expr: sp.Expr) -> list[sp.Expr]:
    """The expressions ``expr`` divides by: bases of negative powers, cosines under tan."""
    found = []
    for node in sp.preorder_traversal(expr):
        if node.is_Pow and node.exp.is_negative:
            found.append(node.base)
        elif isinstance(node, sp.tan):
            found.append(sp.cos(node.args[0]))
    return found


def require_nonzero_denominators(expr: sp.Expr, symbols, points: np.ndarray, path: str) -> None:
    """Refuse a formula that divides by an expression that is 0 for every q, such as
    ``1/(sin(q1)**2 + cos(q1)**2 - 1)``: SymPy keeps it unevaluated, and its floating-point
    values are rounding noise rather than infinity.

    A denominator is simplified (under the time limit of :mod:`.deadline`) only when its
    values at every sample point are below :data:`ZERO_DENOMINATOR_RTOL` times the larger
    of 1 and the sum of the sizes of its terms, which keeps the usual case free of symbolic
    work.
    """
    for den in _denominators(expr):
        terms = sp.Add.make_args(den)
        sizes = _values(sp.Matrix([den] + [sp.Abs(t) for t in terms]), symbols, points)
        if sizes is None:
            continue  # its constants overflow: require_real_finite says so
        value, scale = np.abs(sizes[0]), np.sum(sizes[1:], axis=0)
        if not np.all(value <= ZERO_DENOMINATOR_RTOL * np.maximum(scale, 1.0)):
            continue
        with simplification_deadline(path):
            zero = sp.simplify(den) == 0
        if zero:
            raise ConfigError(f"division by zero: the denominator {den} is 0 for every q "
                              "(it simplifies to 0)", path)


def require_symmetric(M: sp.Matrix, values: np.ndarray, q_points: np.ndarray,
                      path: str = "arm.M") -> sp.Matrix:
    """M with each lower entry replaced by the upper one, after proving them equal.

    Entries that differ at a sample point (beyond :data:`SYMMETRY_RTOL` × max|M| there) are
    refused at once; entries equal at every point are confirmed by simplifying their
    difference to 0 (under the time limit), so the M the derivation uses is symmetric term
    by term, as the enclosures of M require.
    """
    n = M.rows
    scale = np.max(np.abs(values), axis=(0, 1))
    sym = M.copy()
    for i, j in itertools.combinations(range(n), 2):
        a, b = M[i, j], M[j, i]
        if a == b:
            continue
        gap = np.abs(values[i, j] - values[j, i])
        upper, lower = f"{path}.{i}.{j}", f"{path}.{j}.{i}"
        if np.any(gap > SYMMETRY_RTOL * np.maximum(scale, np.finfo(float).tiny)):
            k = int(np.argmax(gap))
            raise ConfigError(
                f"M(q) must be symmetric, but {upper} = {a} and {lower} = {b} differ: "
                f"{values[i, j, k]:.6g} against {values[j, i, k]:.6g} at "
                f"{_point_text(q_points[:, k], q_points.shape[0])}", path)
        with simplification_deadline(path):
            difference = sp.simplify(a - b)
        if difference != 0:
            raise ConfigError(
                f"M(q) must be symmetric, but {upper} = {a} and {lower} = {b} differ: their "
                f"difference {difference} does not simplify to 0", path)
        sym[j, i] = a
    return sym


def require_positive_definite(values: np.ndarray, q_points: np.ndarray, path: str,
                              hint: str = "") -> None:
    """Refuse an M (values of shape (n, n, k) at ``q_points``) that is not positive definite
    at a sample point: its smallest eigenvalue is at most :data:`MIN_EIGENVALUE_RATIO` times
    its largest. ``hint`` is appended to the message (what to change)."""
    stack = np.moveaxis(values, -1, 0)
    try:
        eig = np.linalg.eigvalsh((stack + np.swapaxes(stack, 1, 2)) / 2)
    except np.linalg.LinAlgError as exc:
        raise ConfigError(f"the eigenvalues of M(q) could not be computed ({exc})", path) from None
    lowest, highest = eig[:, 0], eig[:, -1]
    bad = lowest <= MIN_EIGENVALUE_RATIO * np.abs(highest)
    if bad.any():
        k = int(np.argmax(bad))
        raise ConfigError(
            f"M(q) must be positive definite, but at "
            f"{_point_text(q_points[:, k], q_points.shape[0])} its eigenvalues range from "
            f"{lowest[k]:.4g} to {highest[k]:.4g}" + (f"; {hint}" if hint else ""), path)


def require_differentiable_terms(derived: sp.Matrix, path: str) -> None:
    """Refuse an M whose derivatives (in ``derived``, the Christoffel C) are undefined or use
    a function the tool cannot evaluate (abs(x) in M gives sign(x), which has no derivative
    at 0 and no code in the back ends)."""
    undefined = (sp.S.ComplexInfinity, sp.S.NaN, sp.S.Infinity, sp.S.NegativeInfinity)
    for (i, j), entry in zip(itertools.product(range(derived.rows), range(derived.cols)),
                             derived):
        if entry.has(*undefined):
            raise ConfigError(f"the Coriolis matrix C derived from M(q) is undefined in "
                              f"entry ({i}, {j}): {entry}", path)
        rough = [f for f in entry.atoms(sp.Function) if not isinstance(f, _GENERATED_FUNCTIONS)]
        if rough or entry.has(sp.Piecewise):
            found = rough[0] if rough else "a piecewise function"
            raise ConfigError(
                f"M(q) must be differentiable, but the Coriolis matrix C derived from it has "
                f"{found} in entry ({i}, {j}); write M without abs() (e.g. x**2 rather than "
                "abs(x)**2)", path)
