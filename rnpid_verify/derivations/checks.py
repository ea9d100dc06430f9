"""Checks of the model (DESIGN.md: "the tool checks the paper's printed model rather than
trusting it"). Each check is exact (SymPy simplification to zero) where it says PASS, and a
FAIL carries a configuration at which the failure is evaluated.

Simplification of formulas the user wrote (a ``matrices`` arm, a printed C or Ĵ) runs under
the time limit of :mod:`.deadline`; past it, or when a residual simplifies to an undefined
value, the check raises a :class:`~rnpid_verify.errors.ConfigError` naming the key.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable

import numpy as np
import sympy as sp

from ..certificate import CheckStatus, ModelCheck
from ..errors import ConfigError
from .deadline import simplification_deadline
from .mechanics import planar_dynamics
from .model import ArmModel, exact

__all__ = ["model_checks", "skew_symmetry_residual", "inertial_fit"]

_PROBE_SEED = 20240613  # probe points of the checks: the same in every run and call order


def _probe() -> np.random.Generator:
    return np.random.default_rng(_PROBE_SEED)


def _user_formulas(model: ArmModel, key: str):
    """The time limit for simplifying the formulas of ``key`` when the user wrote them; no
    limit for the M and g a planar arm's parameters give."""
    if key in ("arm.M", "arm.g") and model.source != "matrices":
        return contextlib.nullcontext()
    return simplification_deadline(key)


def _simplifier(model: ArmModel, key: str) -> Callable[[sp.Expr], sp.Expr]:
    """``sp.simplify`` for expressions built from the formulas of ``key``: each call under
    the time limit when the user wrote them, and a result that is undefined (a division by
    zero in disguise) refused."""
    undefined = (sp.S.ComplexInfinity, sp.S.NaN, sp.S.Infinity, sp.S.NegativeInfinity)

    def simplify(expr: sp.Expr) -> sp.Expr:
        with _user_formulas(model, key):
            out = sp.simplify(expr)
        if out.has(*undefined):
            raise ConfigError(f"the formulas are undefined once simplified ({expr} simplifies "
                              f"to {out}: a division by an expression that is 0 for every q)",
                              key)
        return out

    return simplify


def _is_zero(expr: sp.Expr) -> bool:
    expr = sp.expand_trig(sp.simplify(expr))
    return sp.simplify(expr) == 0


def _worst_point(expr_matrix: sp.Matrix, symbols, ranges, samples: int = 400):
    """Largest |entry| of ``expr_matrix`` on random points (for FAIL details)."""
    from .codegen import to_numpy

    f = to_numpy(list(symbols), expr_matrix)
    rng = _probe()
    pts = np.array([rng.uniform(lo, hi, samples) for lo, hi in ranges])
    vals = np.abs(f(*pts)).reshape(-1, samples).max(axis=0)
    k = int(np.argmax(vals))
    return float(vals[k]), pts[:, k]


def skew_symmetry_residual(M: sp.Matrix, C: sp.Matrix, q, qd,
                           simplify: Callable[[sp.Expr], sp.Expr] = sp.simplify) -> sp.Matrix:
    """N + Nᵀ for N = Ṁ − 2C; property (7) holds for every y iff this is zero. ``simplify``
    is applied to each entry."""
    Mdot = sum((sp.diff(M, qi) * qdi for qi, qdi in zip(q, qd)), sp.zeros(*M.shape))
    N = Mdot - 2 * C
    return (N + N.T).applyfunc(simplify)


def inertial_fit(model: ArmModel) -> dict:
    """Fit the link parameters of a planar arm with the model's lengths to the printed M(q)
    and g(q).

    M and g are linear in the parameters θ = (m_i, h_i = m_i c_i, j_i = I_i + m_i c_i²), so
    the fits are linear least squares on the values at random configurations. Returns the
    residual of fitting M alone, of fitting M and g together, the parameters fitted to M
    (minimum norm), and for each g_i that M determines (its row is orthogonal to the null
    space of the M equations) the g_i that M predicts.
    """
    n, q = model.n, model.q
    m = sp.symbols(f"m1:{n + 1}")
    h = sp.symbols(f"h1:{n + 1}")
    j = sp.symbols(f"j1:{n + 1}")
    c = sp.symbols(f"c1:{n + 1}", positive=True)
    inertia = sp.symbols(f"I1:{n + 1}")
    M_sym, g_sym = planar_dynamics([exact(v) for v in model.lengths], m, c, inertia,
                                   [exact(v) for v in model.gravity], q, model.angles,
                                   model.convention)
    subs = {c[i]: h[i] / m[i] for i in range(n)} | {inertia[i]: j[i] - h[i] ** 2 / m[i]
                                                     for i in range(n)}
    M_lin = M_sym.subs(subs).applyfunc(sp.simplify)
    g_lin = g_sym.subs(subs).applyfunc(sp.simplify)
    params = list(m) + list(h) + list(j)
    coeffs = lambda e: [sp.lambdify(list(q), sp.expand(e).coeff(p), "numpy") for p in params]  # noqa: E731
    cM = {(a, b): coeffs(M_lin[a, b]) for a in range(n) for b in range(a, n)}
    cg = [coeffs(g_lin[i]) for i in range(n)]
    fM = sp.lambdify(list(q), model.M, "numpy")
    fg = sp.lambdify(list(q), model.g, "numpy")
    A, yM, G, yg = [], [], [[] for _ in range(n)], [[] for _ in range(n)]
    rng = _probe()
    for _ in range(16):
        qv = rng.uniform(-np.pi, np.pi, n)
        Mv, gv = np.asarray(fM(*qv), float), np.asarray(fg(*qv), float).ravel()
        for (a, b), cs in cM.items():
            A.append([float(f(*qv)) for f in cs])
            yM.append(Mv[a, b])
        for i in range(n):
            G[i].append([float(f(*qv)) for f in cg[i]])
            yg[i].append(gv[i])
    A, yM = np.array(A), np.array(yM)
    theta, *_ = np.linalg.lstsq(A, yM, rcond=None)
    resid_M = float(np.max(np.abs(A @ theta - yM)))
    Gall, ygall = np.vstack([np.array(Gi) for Gi in G]), np.concatenate(yg)
    both = np.vstack([A, Gall])
    theta2, *_ = np.linalg.lstsq(both, np.concatenate([yM, ygall]), rcond=None)
    resid_joint = float(np.max(np.abs(both @ theta2 - np.concatenate([yM, ygall]))))
    _, sv, vt = np.linalg.svd(A)
    null = vt[int(np.sum(sv > 1e-9 * sv[0])):].T
    determined = {}
    for i in range(n):
        if np.max(np.abs(np.array(G[i]) @ null), initial=0.0) < 1e-9:
            pred = sum(sp.Float(v, 10) * sp.expand(g_lin[i]).coeff(p)
                       for p, v in zip(params, theta))
            with _user_formulas(model, "arm.g"):  # the fitted values come from the user's M
                determined[i] = sp.nsimplify(sp.simplify(pred), tolerance=1e-8,
                                             rational=False)
    return {"params": dict(zip(params, theta)), "residual_M": resid_M,
            "residual_joint": resid_joint, "determined_g": determined}


def model_checks(model: ArmModel, q_ranges) -> list[ModelCheck]:
    """The checks of the derived or printed model (issue: foundation, "Model checks")."""
    q, qd = model.q, model.qd
    checks: list[ModelCheck] = []
    vel_ranges = [(-1.0, 1.0)] * model.n

    asym = (model.M - model.M.T).applyfunc(_simplifier(model, "arm.M"))
    checks.append(ModelCheck(
        "M symmetric", "(3)", "M(q)",
        CheckStatus.PASS if all(e == 0 for e in asym) else CheckStatus.FAIL,
        "M(q) − M(q)ᵀ simplifies to 0" if all(e == 0 for e in asym)
        else f"M − Mᵀ = {asym.tolist()}", id="M_symmetric"))

    gJ = model.g.jacobian(sp.Matrix(q))
    gasym = (gJ - gJ.T).applyfunc(_simplifier(model, "arm.g"))
    conservative = all(e == 0 for e in gasym)
    checks.append(ModelCheck(
        "g is a gradient", "(3)", "g(q)",
        CheckStatus.PASS if conservative else CheckStatus.FAIL,
        "∂g/∂q is symmetric, so g = ∂P/∂q for a potential P" if conservative
        else f"∂g/∂q is not symmetric: ∂g/∂q − (∂g/∂q)ᵀ = {gasym.tolist()}",
        id="g_gradient"))

    for label, C, cid, key in (
            ("Christoffel C", model.C_christoffel, "skew_christoffel", "arm.M"),
            ("printed C", model.C_printed, "skew_printed", "arm.C_printed")):
        if C is None:
            continue
        res = skew_symmetry_residual(model.M, C, q, qd, simplify=_simplifier(model, key))
        if all(e == 0 for e in res):
            checks.append(ModelCheck(f"skew-symmetry of Ṁ − 2C ({label})", "(7)", label,
                                     CheckStatus.PASS,
                                     "(Ṁ − 2C) + (Ṁ − 2C)ᵀ simplifies to 0, so yᵀ(Ṁ − 2C)y = 0 "
                                     "for every y (the paper prints ∃y; ∀y is what the proof "
                                     "uses)", id=cid))
        else:
            worst, at = _worst_point(res, list(q) + list(qd), list(q_ranges) + vel_ranges)
            checks.append(ModelCheck(
                f"skew-symmetry of Ṁ − 2C ({label})", "(7)", label, CheckStatus.FAIL,
                f"(Ṁ − 2C) + (Ṁ − 2C)ᵀ = {res.tolist()} ≠ 0; largest entry {worst:.4g} at "
                f"(q, q̇) = {np.round(at, 4).tolist()}", id=cid))

    if model.C_printed is not None:
        diff = (model.C_printed - model.C_christoffel).applyfunc(
            _simplifier(model, "arm.C_printed"))
        same = all(e == 0 for e in diff)
        if same:
            checks.append(ModelCheck("printed C equals the Christoffel C of M", "(3)",
                                     "printed C", CheckStatus.PASS,
                                     "the printed C(q, q̇) − C from Christoffel symbols is 0",
                                     id="C_printed_matches"))
        else:
            worst, at = _worst_point(diff, list(q) + list(qd), list(q_ranges) + vel_ranges)
            checks.append(ModelCheck(
                "printed C equals the Christoffel C of M", "(3)", "printed C",
                CheckStatus.FAIL,
                f"printed C − Christoffel C = {diff.tolist()}; largest entry {worst:.4g} at "
                f"(q, q̇) = {np.round(at, 4).tolist()}. Christoffel C = "
                f"{model.C_christoffel.tolist()}", id="C_printed_matches"))

    if model.source == "matrices":
        checks.append(_planar_consistency(model))

    if model.Jhat_printed is not None:
        diff = (model.Jhat_printed - model.Jhat_derived).applyfunc(
            _simplifier(model, "estimate.jacobian_printed"))
        same = all(e == 0 for e in diff)
        if same:
            checks.append(ModelCheck("printed Ĵ equals ∂x̂/∂q", "(5)", "Ĵ(q)", CheckStatus.PASS,
                                     "the printed Ĵ(q) is the derivative of the estimated "
                                     f"forward kinematics x̂(q) = {model.x_hat.T.tolist()[0]}",
                                     id="Jhat_printed_matches"))
        else:
            worst, at = _worst_point(diff, q, q_ranges)
            checks.append(ModelCheck(
                "printed Ĵ equals ∂x̂/∂q", "(5)", "Ĵ(q)", CheckStatus.FAIL,
                f"printed Ĵ − ∂x̂/∂q = {diff.tolist()}; largest entry {worst:.4g} at q = "
                f"{np.round(at, 4).tolist()}", id="Jhat_printed_matches"))
    return checks


def _planar_consistency(model: ArmModel) -> ModelCheck:
    fit = inertial_fit(model)
    name = "printed M and g come from one planar arm"
    subject = f"M(q), g(q) with lengths {list(model.lengths)} m, gravity {list(model.gravity)} m/s²"
    scale = 1.0 + float(np.max(np.abs(list(fit["params"].values()))))
    if fit["residual_M"] > 1e-8 * scale:
        return ModelCheck(name, "(3)", subject, CheckStatus.FAIL,
                          f"no planar arm with these lengths has this M(q) (least-squares "
                          f"residual {fit['residual_M']:.3g})", id="planar_consistency")
    if fit["residual_joint"] <= 1e-8 * scale:
        return ModelCheck(name, "(3)", subject, CheckStatus.PASS,
                          "one set of link parameters (m_i, m_i c_i, I_i + m_i c_i²) "
                          "reproduces both M(q) and g(q)", id="planar_consistency")
    with _user_formulas(model, "arm.g"):
        parts = "; ".join(f"g_{i + 1}: printed {model.g[i]}, implied by M {pred}"
                          for i, pred in fit["determined_g"].items()
                          if sp.simplify(model.g[i] - pred) != 0)
    return ModelCheck(name, "(3)", subject, CheckStatus.FAIL,
                      "M(q) fits planar link parameters, but no parameters fit M(q) and g(q) "
                      f"together (residual {fit['residual_joint']:.3g})"
                      + (f". The entries of g that M determines: {parts}" if parts else "")
                      + ". The tool verifies and simulates the printed M and g as given.",
                      id="planar_consistency")


def _max_abs(expr: sp.Expr, model: ArmModel) -> float:
    f = sp.lambdify(list(model.q), expr, "numpy")
    pts = _probe().uniform(-np.pi, np.pi, (model.n, 200))
    return float(np.max(np.abs(np.broadcast_to(f(*pts), (200,)))))
