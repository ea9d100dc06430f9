"""How the verdict moves with the workspace and with the Jacobian error p.

* Ω shrunk about q_e: Ω_s = q_e + s(Ω − q_e) for the scales of :data:`SCALES` (the box
  scaled about q_e, each half-space a·q ≥ b moved to a·q ≥ s·b + (1 − s)·a·q_e), each a
  fresh certificate (at the looser tolerance :data:`ROW_TOLERANCE`: still rigorous, with
  wider gaps).
* The limit Ω → {q_e}: every workspace constant is a supremum over Ω, so its value in
  the limit is a lower bound for every Ω with q_e in its interior. Those limits are bounded
  from below in ball arithmetic at q_e (μ̄ along the direction that maximises
  ‖DΥ h‖ / ‖T_s(0) J h‖, k_c along the worst unit velocity, the norms at q_e), and a
  condition that fails with them fails on every such Ω — no workspace certifies the design.
* p: the largest p for which (34) holds with these gains ((34)'s ``actual``) beside the
  design's p, and (34) at a few multiples of p.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
import sympy as sp
from flint import arb, arb_mat

from ..certificate import ConstantBound, Status, jsonable
from ..config import Config, parse_config
from ..derivations.codegen import to_arb
from ..derivations.model import ArmModel
from ..errors import ConfigError
from ..verify.boxes import point_balls
from ..verify.certify import Verification, verdict_of, verify
from ..verify.conditions import ball, condition_34, not_positive_definite, q33_template
from ..verify.constants import compose_eta
from ..verify.rigorous_linalg import float_lower, vector_norm_lower, vector_norm_upper

__all__ = ["SCALES", "ROW_TOLERANCE", "P_FACTORS", "scaled_workspace", "workspace_rows",
           "limit_at_equilibrium", "p_rows", "sensitivity", "workspace_fix"]

Progress = Callable[[float, str], None]

SCALES = (0.5, 0.25, 0.1)          # besides 1 (the certificate itself)
# The tolerance of the rows' constants: sound at any value; 1e-2 keeps each row cheap.
ROW_TOLERANCE = 1e-2
P_FACTORS = (0.0, 0.5, 1.0, 2.0, 4.0)
_ROW_IDS = ("28", "48_49", "48_50", "33", "34_damping", "34")


def scaled_workspace(config: Config, q_e: Sequence[float], scale: float) -> Config:
    """``config`` with Ω replaced by q_e + scale·(Ω − q_e) (and the looser row tolerance)."""
    q_e = np.asarray(q_e, float)
    ws = config.workspace
    lo = q_e + scale * (np.asarray(ws.q_lower) - q_e)
    hi = q_e + scale * (np.asarray(ws.q_upper) - q_e)
    cons = [{"a": list(h.a), "b": float(scale * h.b + (1 - scale) * np.dot(h.a, q_e))}
            for h in ws.constraints]
    data = config.model_dump(mode="python")
    data["workspace"] = {"q_lower": lo.tolist(), "q_upper": hi.tolist(), "constraints": cons,
                         "singularity_margin": ws.singularity_margin}
    data["verify"]["relative_tolerance"] = max(config.verify.relative_tolerance, ROW_TOLERANCE)
    return parse_config(data)


def _row(scale: float, v: Verification, contains_q0: bool) -> dict:
    conds = {c.id: c for c in v.conditions if c.id in _ROW_IDS}
    # the verdict of Assumption 1 without "q(0) ∈ Ω" and of the conditions
    rest = [a for a in v.assumptions if a.id != "q0_in_workspace"]
    return {"scale": scale, "contains_q0": contains_q0, "verdict": v.verdict.value,
            "verdict_without_q0": verdict_of(rest, v.conditions).value,
            "statuses": {k: c.status.value for k, c in conds.items()},
            "margins": {k: c.margin for k, c in conds.items()},
            "ratios": {k: c.ratio for k, c in conds.items()},
            "constants": {k: v.constants[k].upper for k in ("mu_bar", "eta", "p")
                          if k in v.constants}}


def workspace_rows(config: Config, model: ArmModel, verification: Verification, checks,
                   scales: Sequence[float] = SCALES, progress: Progress | None = None
                   ) -> list[dict]:
    """One row per scale of Ω (1 is the certificate itself)."""
    say = progress or (lambda f, m: None)
    q_e = verification.equilibrium.center
    rows = [_row(1.0, verification, True)]
    q0 = verification.assumption("q0_in_workspace")
    rows[0]["contains_q0"] = q0 is not None and q0.status is Status.HOLDS
    for k, s in enumerate(scales):
        say(k / len(scales), f"Ω scaled by {s} about q_e")
        cfg_s = scaled_workspace(config, q_e, s)
        try:
            v = verify(cfg_s, model, checks)
        except ConfigError:  # the scaled Ω lost every point (q_e on its boundary): stop here
            break
        a = v.assumption("q0_in_workspace")
        rows.append(_row(s, v, a is not None and a.status is Status.HOLDS))
    return rows


# --- the limit Ω → {q_e} ------------------------------------------------------------------------
def _mat_balls(symbols, expr: sp.Matrix, at) -> arb_mat:
    vals = to_arb(symbols, expr)(*at)
    return arb_mat(expr.rows, expr.cols, vals)


def _mid(A: arb_mat) -> np.ndarray:
    return np.array([[float(A[i, j].mid()) for j in range(A.ncols())] for i in range(A.nrows())])


def _apply(A: arb_mat, v: np.ndarray) -> list[arb]:
    vb = [arb(float(x)) for x in v]
    return [sum((A[i, j] * vb[j] for j in range(A.ncols())), arb(0)) for i in range(A.nrows())]


def _norm_lower(A: arb_mat) -> float:
    """A rigorous lower bound of ‖A‖ (at the float top right-singular vector)."""
    M = _mid(A)
    if not np.all(np.isfinite(M)):
        return 0.0
    v = np.linalg.svd(M)[2][0]
    return float_lower(arb(vector_norm_lower(_apply(A, v))) / arb(float(np.linalg.norm(v))))


def limit_at_equilibrium(config: Config, model: ArmModel, verification: Verification) -> dict:
    """Lower bounds of the constants in the limit Ω → {q_e}, valid for every Ω with q_e in its
    interior, and the conditions that fail with them (on every such Ω)."""
    qt = verification.quantities
    q_e = np.asarray(verification.equilibrium.center, float)
    qe_exact = {s: sp.Rational(float(v)) for s, v in zip(qt.qe, q_e)}
    at = point_balls(q_e)
    q = model.q
    n = model.n
    s = config.shaping("s")
    J = _mat_balls(q, model.J, at)
    Jh = _mat_balls(q, model.Jhat, at)
    lows: dict[str, float] = {}
    # μ̄: ‖DΥ h‖ / ‖T_s(0) J h‖ with T_s(0) = diag(ρ), h from the float generalised SVD.
    DU = _mat_balls(q, qt.upsilon.subs(qe_exact).jacobian(sp.Matrix(q)), at)
    TJ = arb_mat(n, n, [ball(s["rho"][i]) * J[i, j] for i in range(n) for j in range(n)])
    try:
        h = np.linalg.solve(_mid(TJ), np.linalg.svd(_mid(DU) @ np.linalg.inv(_mid(TJ)))[2][0])
        lows["mu_bar"] = float_lower(arb(vector_norm_lower(_apply(DU, h)))
                                     / arb(vector_norm_upper(_apply(TJ, h))))
    except np.linalg.LinAlgError:
        lows["mu_bar"] = 0.0
    # k_c: ‖C(q_e, v)v‖ at the worst unit v of a dense set of directions.
    Cv = model.C * sp.Matrix(model.qd)
    fC = to_arb(list(q) + list(model.qd), Cv)
    dirs = _unit_directions(n)
    Cf = np.array([[float(x.mid()) for x in fC(*at, *[arb(float(t)) for t in d])]
                   for d in dirs])
    d = [arb(float(t)) for t in dirs[int(np.argmax(np.linalg.norm(Cf, axis=1)))]]
    # C(q, v)v is quadratic in v: its norm over ‖d‖² is the value at the unit d/‖d‖
    lows["k_c"] = float_lower(arb(vector_norm_lower(fC(*at, *d)))
                              / sum((t * t for t in d), arb(0)))
    lows["sup_norm_Jhat_inv"] = _norm_lower(_mat_balls(q, qt.Jhat_inv, at))
    lows["sup_norm_Jhat_T"] = _norm_lower(Jh.transpose())
    lows["sup_norm_Jhat_invT_M"] = _norm_lower(_mat_balls(q, qt.Jhat_invT_M, at))
    if config.estimate.p == "derive":
        lows["p"] = _norm_lower(J - Jh)
    else:
        lows["p"] = float(config.estimate.p)
    Kv = sp.Matrix([[sp.Rational(repr(float(x))) for x in row]
                    for row in config.gains()["K_v"]])
    KvJ = qt.Jhat_invT * Kv * qt.Jhat_inv
    S = _mat_balls(q, (KvJ + KvJ.T) / 2, at)
    w, V = np.linalg.eigh(_mid(S))
    top = V[:, -1]
    lows["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"] = float_lower(
        sum((arb(float(top[i])) * x for i, x in enumerate(_apply(S, top))), arb(0)))
    consts = {k: ConstantBound(None, v, None, "limit at q_e", False) for k, v in lows.items()}
    consts["eta"] = replace(compose_eta(config, consts), upper=None)
    conditions: dict[str, str] = {}
    for c in condition_34(config, consts):
        conditions[c.id] = Status.FAILS.value if c.status is Status.FAILS else "NOT_EXCLUDED"
    T = sp.diag(*[sp.Rational(repr(float(r))) for r in s["rho"]])
    Q = q33_template(config, qt, T, sp.Rational(lows["mu_bar"]))
    Qb = _mat_balls(q, Q, at)
    conditions["33"] = Status.FAILS.value if not_positive_definite(Qb) else "NOT_EXCLUDED"
    return {"constants_lower": lows, "eta_lower": consts["eta"].lower,
            "conditions": conditions,
            "meaning": "each constant's limit as Ω shrinks to q_e is at least this value for "
                       "every Ω with q_e in its interior; a condition marked FAILS fails on "
                       "every such Ω"}


def _unit_directions(n: int, k: int = 720) -> np.ndarray:
    if n == 1:
        return np.array([[1.0]])
    if n == 2:
        t = np.linspace(0, np.pi, k, endpoint=False)
        return np.stack([np.cos(t), np.sin(t)], axis=1)
    rng = np.random.default_rng(0)
    V = rng.standard_normal((4 * k, n))
    return V / np.linalg.norm(V, axis=1, keepdims=True)


# --- p -------------------------------------------------------------------------------------------
def p_rows(config: Config, verification: Verification, factors=P_FACTORS) -> dict:
    """(34) and K_v − αηI > 0 at multiples of the design's p (η recomposed at each p)."""
    c = verification.constants
    p = c["p"].upper
    c34 = verification.condition("34")
    rows = []
    if p is not None:
        for f in factors:
            pb = ConstantBound(f * p, f * p, None, "sensitivity", True)
            consts = dict(c) | {"p": pb}
            consts["eta"] = compose_eta(config, consts)
            res = {r.id: r for r in condition_34(config, consts)}
            rows.append({"p": f * p, "statuses": {k: r.status.value for k, r in res.items()},
                         "margins": {k: r.margin for k, r in res.items()}})
    return {"p": p, "p_max": None if c34 is None else c34.actual,
            "ratio": None if c34 is None else c34.ratio, "rows": rows}


def sensitivity(config: Config, model: ArmModel, verification: Verification, checks, *,
                scales: Sequence[float] = SCALES, progress: Progress | None = None) -> dict:
    """The ``sensitivity`` entry of the certificate (see the module notes)."""
    eq = verification.equilibrium
    if eq is None or not eq.balls or not math.isfinite(eq.radius) or \
            verification.constants.get("mu_bar") is None or \
            verification.constants["mu_bar"].upper is None:
        return {"note": "not computed: Assumption 1 is not established, so the constants "
                        "do not exist"}
    out = {"workspace": workspace_rows(config, model, verification, checks, scales, progress),
           "limit": limit_at_equilibrium(config, model, verification),
           "p": p_rows(config, verification)}
    return jsonable(out)


def workspace_fix(rows: list[dict], limit: dict, cid: str) -> tuple[float | None, bool]:
    """(the largest tested scale at which ``cid`` holds, whether it fails even in the limit)."""
    holding = [r["scale"] for r in rows if r["statuses"].get(cid) == Status.HOLDS.value]
    return (max(holding) if holding else None,
            limit.get("conditions", {}).get(cid) == Status.FAILS.value)

