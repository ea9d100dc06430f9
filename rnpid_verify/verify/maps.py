"""Feasibility maps: Theorem 1's conditions and Section 2.3's tuning conditions over grids
of p, the gains and the shaping parameters (issue 5).

A map sweeps one or two of :data:`~.map_result.MAP_PARAMETERS`. A gain is swept as
K = k·K̂ with K̂ = K_config / λ_max(K_config); a per-axis vector (ρ, ε, m of s, ε_I of s_I)
as v = k·v̂ with v̂ = v_config / max(v_config), so a configured scalar sweeps the scalar
itself. For every grid point the map holds the status of every condition of the certificate
(same labels, same soundness rules: HOLDS only with rigorous bounds, FAILS only when the
condition fails with values attained in Ω), its margin (in the certificate's units), the
binding condition and, when p is not an axis, the largest certifiable p.

How each condition is decided at a grid point (the ``notes`` of a result repeat this with
the counts of the points each test decided):

* Constants that do not depend on the swept parameters are computed once per
  configuration (:class:`MapContext`); those that do are recomputed per distinct value and
  cached: μ̄ per ε of s (branch and bound), scaled exactly as 1/ρ with the ρ scale (s is
  linear in ρ); λ̄ = sup λ_max(Ĵ⁻ᵀK_vĴ⁻¹) = k_v·λ̄(K̂_v); η composed from its parts (affine
  in p, linear in ρ̄, affine in ε̄).
* (28)/(48) and (52)/(53): closed forms in K_I and ε_I (s_I(w_0) ∝ 1/k_I, the integral
  torque ∝ k_I·ε_I), from ball enclosures at q_e computed once.
* (34) and K_v − αηI > 0: for diagonal gains R of (42) splits into 2×2 blocks, decided in
  closed form; for full gains a sufficient reduction (λ_min of K̂) and a necessary test
  (Rayleigh quotients), the certificate's own ``condition_34`` where they disagree.
* The largest certifiable p: (34) is f_i(p) = 4α(k_p,i − μ̄)(k_v,i − αa − αρ̄‖Ĵ⁻ᵀM‖_M p) −
  p²(λ_M{K_p} + αλ̄ + μ̄)² > 0 per axis, a concave quadratic in p: its positive root in
  closed form, with the rigorous constants (a rigorous lower bound of the supremum).
* (33), saturation with ``T_s_set = "decoupled"``: with K_p = a·K̂_p, K_v = b·K̂_v,
  ρ = r·ρ̂, Q = r[aP̂ + bŴ(q) − μ̄T̂ − α²rĜ(q)] with P̂ = sym(K̂_pT̂), Ŵ = sym(Ĵ⁻ᵀK̂_vĴ⁻¹T̂),
  Ĝ = T̂Ĵ⁻ᵀMĴ⁻¹T̂, T̂ = diag(ρ̂). inf_q λ_min(Q/r) ≥ λ_min(aP̂ − μ̄T̂) + b·φ(α²r/b) with
  φ(t) = inf_Ω λ_min(Ŵ − tĜ), exact when aP̂ − μ̄T̂ is a multiple of I (scalar K_p and ρ).
  φ is concave and non-increasing in t: rigorous lower bounds of it come from
  φ(0) ≥ λ_min(K̂_v)/sup‖Ĵ‖² (scalar ρ) and sup λ_max(Ĝ) (Weyl), and from exact branch and
  bound at a few t (chords between them); upper bounds from witness pairs (q, v) in Ω,
  vᵀ(Ŵ − tĜ)v (affine in t). Points the cheap tests leave undecided get branch-and-bound
  values of φ at their t (scalar case: one run decides a whole column up to the gaps of μ̄
  and of the run; the t are spread in log t so that the chords between them are short) or,
  in the general case, the exact branch and bound of Q at the point, up to
  ``exact_budget`` runs in all; the rest stays INCONCLUSIVE. Other readings of (33) call
  the certificate's ``condition_33`` per distinct point (within the same budget).

Every per-point formula is evaluated in interval arithmetic with outward rounding (one ulp
per operation), so float rounding never turns an undecided point into a decided one.
"""

from __future__ import annotations

import io
import itertools
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from flint import arb, arb_mat

from ..certificate import (
    AssumptionResult,
    ConditionResult,
    ConstantBound,
    ModelCheck,
    Status,
    jsonable,
)
from ..config import SHAPE_M_FACTOR, Config
from ..derivations.codegen import to_arb, to_numpy
from ..derivations.model import ArmModel, exact
from ..derivations.quantities import Quantities
from ..errors import ConfigError
from ..scaleout import (
    Executor,
    SerialExecutor,
    _store_in_process_cache,
    config_key,
    process_cache,
)
from .boxes import Region, point_balls
from .branch_and_bound import inf_lambda_min, sup_lambda_max
from .conditions import MARGIN_FLOOR, condition_33, condition_34, equilibrium_integral
from .enclosure import SymmetricMatrixFunction
from .map_result import MAP_PARAMETERS, MapResult
from .rigorous_linalg import float_lower, float_upper, lambda_max_upper, lambda_min_lower

__all__ = ["MapAxis", "MapSpec", "MapContext", "feasibility_map", "default_map_specs",
           "default_maps", "config_at", "map_to_npz", "map_to_csv", "map_summary",
           "condition_labels", "UNITS", "DEFAULT_EXACT_BUDGET"]

Progress = Callable[[float, str], None]

# Units of the swept parameters (a gain K = k·K̂: the unit of k is that of K).
UNITS = {
    "p": "m/rad (bound on ‖J − Ĵ‖, (32))",
    "K_p": "N (task-space force per unit of s(x̃))",
    "K_v": "N·m·s/rad",
    "K_I": "N (task-space force per unit of s_I(w))",
    "alpha": "1/s",
    "eps_I": "m·s (units of w, (21))",
    "rho": "1 (slope of s at 0)",
    "eps": "m (linear zone of s)",
    "m": "1 (lower slope of Definition 1)",
}
_GAINS = ("K_p", "K_v", "K_I")
_VECTORS = {"eps_I": ("s_I", "eps"), "rho": ("s", "rho"), "eps": ("s", "eps"),
            "m": ("s", "m")}
# Which parameters each condition depends on (the rest are constant over a map).
_DEPENDS = {
    "integral": {"K_I", "eps_I"},
    "(32)": {"p"},
    "(33)": {"K_p", "K_v", "alpha", "rho", "eps"},
    "(34)": {"p", "K_p", "K_v", "alpha", "rho", "eps"},
    "margin": {"K_I", "eps_I"},
    "(22)": {"m", "rho"},
}
_LABEL_34A = "(34): K_v − αηI > 0"
_ASSUMPTION = "Assumption 1"
# Default number of branch-and-bound runs a map may spend on points of (33) that the cheap
# tests leave undecided (each run is a few seconds for a two-link arm).
DEFAULT_EXACT_BUDGET = 2
# Cap on the points of a full-matrix map decided one by one by the certificate's
# condition_34 (about a millisecond each).
_FULL_34_BUDGET = 5000
# Relative padding of quantities formed from configuration floats: covers both the binary
# and the decimal reading of a number (the certificate reads repr(x) exactly) and the
# rounding of k·K̂ in the variant configuration (a few ulps; far below MARGIN_FLOOR).
_PAD = 16 * np.finfo(float).eps
# Samples of Ω per dimension for witness pairs of (33).
_WITNESS_GRID = {1: 401, 2: 41, 3: 13}
_STATUS_DTYPE = "<U12"


# --- interval arithmetic with outward rounding --------------------------------------------
def _dn(x):
    return np.nextafter(x, -np.inf)


def _up(x):
    return np.nextafter(x, np.inf)


class _Iv:
    """Vectorised intervals [lo, hi]: each operation rounds its end points outwards by one
    ulp (an IEEE round-to-nearest result is within half an ulp of the exact one), so the
    interval always contains the exact real result. NaN end points mean "unknown"."""

    __slots__ = ("lo", "hi")

    def __init__(self, lo, hi=None):
        self.lo = np.asarray(lo, dtype=float)
        self.hi = self.lo if hi is None else np.asarray(hi, dtype=float)

    @staticmethod
    def ball(b: arb) -> _Iv:
        return _Iv(float_lower(b), float_upper(b))

    @staticmethod
    def wide(x) -> _Iv:
        """A configuration number: its float and its decimal reading, plus a few ulps."""
        x = np.asarray(x, dtype=float)
        return _Iv(x - np.abs(x) * _PAD, x + np.abs(x) * _PAD)

    def pad(self) -> _Iv:
        return _Iv(self.lo - np.abs(self.lo) * _PAD, self.hi + np.abs(self.hi) * _PAD)

    def __add__(self, o):
        o = _iv(o)
        return _Iv(_dn(self.lo + o.lo), _up(self.hi + o.hi))

    __radd__ = __add__

    def __sub__(self, o):
        o = _iv(o)
        return _Iv(_dn(self.lo - o.hi), _up(self.hi - o.lo))

    def __rsub__(self, o):
        return _iv(o) - self

    def __neg__(self):
        return _Iv(-self.hi, -self.lo)

    def __mul__(self, o):
        o = _iv(o)
        if np.all(self.lo >= 0) and np.all(o.lo >= 0):  # the common case: no sign cases
            return _Iv(_dn(self.lo * o.lo), _up(self.hi * o.hi))
        with np.errstate(invalid="ignore"):
            p = np.stack(np.broadcast_arrays(self.lo * o.lo, self.lo * o.hi,
                                             self.hi * o.lo, self.hi * o.hi))
        return _Iv(_dn(p.min(axis=0)), _up(p.max(axis=0)))

    __rmul__ = __mul__

    def recip(self) -> _Iv:
        ok = (self.lo > 0) | (self.hi < 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            lo = np.where(ok, _dn(1.0 / self.hi), -np.inf)
            hi = np.where(ok, _up(1.0 / self.lo), np.inf)
        return _Iv(lo, hi)

    def __truediv__(self, o):
        return self * _iv(o).recip()

    def __rtruediv__(self, o):
        return _iv(o) * self.recip()

    def sq(self) -> _Iv:
        a, b = self.lo * self.lo, self.hi * self.hi
        lo = np.where(self.lo >= 0, a, np.where(self.hi <= 0, b, 0.0))
        return _Iv(np.maximum(_dn(lo), 0.0), _up(np.maximum(a, b)))

    def sqrt(self) -> _Iv:
        with np.errstate(invalid="ignore"):
            return _Iv(np.maximum(_dn(np.sqrt(np.maximum(self.lo, 0.0))), 0.0),
                       _up(np.sqrt(self.hi)))

    def abs(self) -> _Iv:
        lo = np.where(self.lo >= 0, self.lo, np.where(self.hi <= 0, -self.hi, 0.0))
        return _Iv(lo, np.maximum(np.abs(self.lo), np.abs(self.hi)))

    @staticmethod
    def minimum(items: Sequence[_Iv]) -> _Iv:
        return _Iv(np.min(np.stack(np.broadcast_arrays(*[i.lo for i in items])), axis=0),
                   np.min(np.stack(np.broadcast_arrays(*[i.hi for i in items])), axis=0))

    @staticmethod
    def maximum(items: Sequence[_Iv]) -> _Iv:
        return _Iv(np.max(np.stack(np.broadcast_arrays(*[i.lo for i in items])), axis=0),
                   np.max(np.stack(np.broadcast_arrays(*[i.hi for i in items])), axis=0))


def _iv(x) -> _Iv:
    return x if isinstance(x, _Iv) else _Iv(x)


def _pad_up(x):
    return np.asarray(x, dtype=float) + np.abs(x) * _PAD


def _pad_dn(x):
    return np.asarray(x, dtype=float) - np.abs(x) * _PAD


def _at(x, shape, idx) -> float:
    """Element ``idx`` of an array that broadcasts to ``shape``."""
    return float(np.broadcast_to(np.asarray(x, dtype=float), shape)[idx])


def _const(c: ConstantBound, side: str) -> _Iv:
    """The rigorous upper bound (``side="upper"``) or the attained value of a constant as a
    point interval; NaN when it is missing."""
    v = getattr(c, side)
    return _Iv(np.nan if v is None or not math.isfinite(v) else float(v))


# --- axes, specs and the parameter basis ---------------------------------------------------
@dataclass(frozen=True, eq=False)
class MapAxis:
    """One axis of a map: a parameter of :data:`MAP_PARAMETERS` and its grid values
    (positive, finite, increasing)."""

    param: str
    values: np.ndarray
    spacing: str = "custom"

    def __post_init__(self) -> None:
        if self.param not in MAP_PARAMETERS:
            raise ConfigError(f"unknown map parameter {self.param!r}; expected one of "
                              f"{list(MAP_PARAMETERS)}", "maps")
        v = np.array(self.values, dtype=float).ravel()
        if v.size == 0 or not np.all(np.isfinite(v)) or np.any(v <= 0):
            raise ConfigError(f"axis {self.param}: values must be positive finite numbers",
                              "maps")
        if np.any(np.diff(v) <= 0):
            raise ConfigError(f"axis {self.param}: values must increase", "maps")
        v.setflags(write=False)
        object.__setattr__(self, "values", v)

    @classmethod
    def linear(cls, param: str, lo: float, hi: float, n: int) -> MapAxis:
        return cls(param, np.linspace(lo, hi, int(n)), "linear")

    @classmethod
    def log(cls, param: str, lo: float, hi: float, n: int) -> MapAxis:
        return cls(param, np.geomspace(lo, hi, int(n)), "log")


@dataclass(frozen=True, eq=False)
class MapSpec:
    """A map: a name, the x axis and, for a 2-D map, the y axis (``None``: a 1-D slice)."""

    name: str
    x: MapAxis
    y: MapAxis | None = None

    def __post_init__(self) -> None:
        if self.y is not None and self.y.param == self.x.param:
            raise ConfigError(f"map {self.name!r}: the two axes sweep the same parameter "
                              f"{self.x.param!r}", "maps")


@dataclass(frozen=True, eq=False)
class _Basis:
    """The swept forms of a configuration: K = k·K̂ and v = k·v̂, with the config's k."""

    K_hat: dict[str, np.ndarray]
    k0: dict[str, float]
    structure: dict[str, str]          # "scalar" | "diagonal" | "full"
    v_hat: dict[str, np.ndarray]
    v0: dict[str, float]
    alpha0: float


def _gain_structure(spec) -> str:
    if isinstance(spec, tuple) and spec and isinstance(spec[0], tuple):
        return "full"
    return "diagonal" if isinstance(spec, tuple) and len(set(spec)) > 1 else "scalar"


def _basis(config: Config) -> _Basis:
    g = config.gains()
    K_hat, k0, structure = {}, {}, {}
    for k in _GAINS:
        spec = getattr(config.controller, k)
        structure[k] = _gain_structure(spec)
        if structure[k] == "full":
            lam = float(np.linalg.eigvalsh(g[k]).max())
        else:
            lam = float(np.max(np.diag(g[k])))
        K_hat[k], k0[k] = g[k] / lam, lam
        if structure[k] == "scalar":
            K_hat[k] = np.eye(config.n)
    v_hat, v0 = {}, {}
    for name, (part, key) in _VECTORS.items():
        shp = config.shaping(part)
        vec = np.asarray(shp[key], dtype=float)
        if not np.all(np.isfinite(vec)):
            v_hat[name], v0[name] = np.ones(config.n), math.inf
            continue
        top = float(vec.max())
        v_hat[name], v0[name] = vec / top, top
    return _Basis(K_hat, k0, structure, v_hat, v0, float(config.controller.alpha))


def config_at(config: Config, **values: float) -> Config:
    """The configuration at a map point: ``config_at(cfg, K_p=50.0, K_v=20.0)`` sets
    K_p = 50·K̂_p and K_v = 20·K̂_v (a scalar config gain stays a scalar, a diagonal a
    diagonal); ``p`` sets ``estimate.p``; ``rho``, ``eps``, ``m``, ``eps_I`` scale the
    vectors of s and s_I; ``alpha`` sets α. The result is re-validated."""
    basis = _basis(config)
    ctrl = config.controller
    upd_ctrl: dict = {}
    upd_s: dict = {}
    upd_sI: dict = {}
    upd: dict = {}
    for name, value in values.items():
        if name not in MAP_PARAMETERS:
            raise ConfigError(f"unknown map parameter {name!r}", "maps")
        value = float(value)
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"{name} must be a positive finite number, got {value}", "maps")
        if name in _GAINS:
            st = basis.structure[name]
            Kh = basis.K_hat[name]
            if st == "scalar":
                upd_ctrl[name] = value
            elif st == "diagonal":
                upd_ctrl[name] = tuple(float(value * x) for x in np.diag(Kh))
            else:
                M = value * Kh
                M = (M + M.T) / 2
                upd_ctrl[name] = tuple(tuple(float(x) for x in row) for row in M)
        elif name == "alpha":
            upd_ctrl["alpha"] = value
        elif name == "p":
            upd["estimate"] = config.estimate.model_copy(update={"p": value})
        else:
            part, key = _VECTORS[name]
            current = getattr(getattr(ctrl, part), key)
            v_hat = basis.v_hat[name]
            if isinstance(current, tuple) or not np.all(v_hat == 1.0):
                new = tuple(float(value * x) for x in v_hat)
            else:
                new = value
            (upd_s if part == "s" else upd_sI)[key] = new
    if upd_s:
        upd_ctrl["s"] = ctrl.s.model_copy(update=upd_s)
    if upd_sI:
        upd_ctrl["s_I"] = ctrl.s_I.model_copy(update=upd_sI)
    if upd_ctrl:
        upd["controller"] = ctrl.model_copy(update=upd_ctrl)
    variant = config.model_copy(update=upd)
    from ..config import parse_config

    return parse_config(variant.model_dump(mode="python"))


def condition_labels(config: Config, swept: Sequence[str] = ()) -> list[str]:
    """The labels a map of ``config`` sweeping ``swept`` reports, in the certificate's order
    (plus "(22)" when m must stay within Definition 1's bound, and "Assumption 1")."""
    law = config.controller.law
    labels = []
    if law != "rnpid_gravity":
        labels.append("(28)")
    if law == "rnpid_gravity" or max(config.vector(config.verify.disturbance_bound)) > 0:
        labels.append("(48)/(50)" if law == "rnpid_gravity" else "(48)/(49)")
    if config.estimate.p != "derive" or "p" in swept:
        labels.append("(32)")
    labels += ["(33)", _LABEL_34A, "(34)", "(53)" if law == "rnpid_gravity" else "(52)"]
    if "m" in swept or ("rho" in swept and config.controller.s.m is not None):
        labels.append("(22)")
    labels.append(_ASSUMPTION)
    return labels


def _depends(label: str) -> set[str]:
    if label in ("(28)", "(48)/(49)", "(48)/(50)"):
        return _DEPENDS["integral"]
    if label in ("(52)", "(53)"):
        return _DEPENDS["margin"]
    if label in (_LABEL_34A, "(34)"):
        return _DEPENDS["(34)"]
    if label == _ASSUMPTION:
        return set()
    return _DEPENDS[label]


# --- the per-process state of the heavy per-value computations -----------------------------
@dataclass(frozen=True)
class _BB:
    """A branch-and-bound answer shipped back from a task: rigorous bound, attained value,
    witness."""

    bound: float | None
    attained: float | None
    witness: tuple[float, ...] | None
    message: str = ""


class _State:
    """What a task needs to compute per-value constants of one configuration: the model,
    its quantities, Ω and q_e (rebuilt once per process, see :func:`_worker_state`)."""

    def __init__(self, config: Config, model: ArmModel, quantities: Quantities,
                 region: Region, q_e: np.ndarray | None):
        self.config, self.model, self.quantities, self.region = config, model, quantities, region
        self.q_e = None if q_e is None else np.asarray(q_e, dtype=float)
        self._shapes: dict = {}
        v = config.verify
        self.bb = dict(rel_tol=v.relative_tolerance, box_budget=v.box_budget,
                       samples=max(256, 64 * v.multistart), seed=config.simulation.seed)

    @classmethod
    def build(cls, config: Config) -> _State:
        from ..derivations.model import build_model
        from ..derivations.quantities import bound_quantities
        from .assumptions import find_equilibrium
        from .workspace import workspace_region

        model = build_model(config)
        quantities = bound_quantities(model)
        region = workspace_region(config, model, quantities)
        eq = find_equilibrium(model, region, config.task.x_d, config.verify.box_budget)
        ok = math.isfinite(eq.radius) and eq.balls
        return cls(config, model, quantities, region, eq.center if ok else None)

    def engine(self, cfg: Config):
        from .constants import ConstantsEngine

        return ConstantsEngine(cfg, self.model, self.quantities, self.region, self.q_e)

    def shape(self, K_v_hat: tuple, rho_hat: tuple) -> _Shape33:
        key = (K_v_hat, rho_hat)
        if key not in self._shapes:
            self._shapes[key] = _Shape33(self.quantities, self.model.q, np.array(K_v_hat),
                                         np.array(rho_hat))
        return self._shapes[key]

    def compute(self, kind: str, payload: tuple):
        if kind == "mu_bar":
            (eps,) = payload
            cfg = _with_s(self.config, eps=eps)
            return self.engine(cfg).mu_bar()
        if kind == "lam_bar":
            (K_v,) = payload
            cfg = _with_gain(self.config, "K_v", K_v)
            return self.engine(cfg).sup_lambda_max_Jhat_invT_Kv_Jhat_inv()
        if kind == "g_sup":
            K_v, rho = payload
            fn = self.shape(K_v, rho).G_fn
            res = sup_lambda_max(fn, self.region, **self.bb)
            return _BB(res.upper, float(res.lower), _tuple(res.witness), res.message)
        if kind in ("w_inf", "phi"):
            K_v, rho, t = payload
            sh = self.shape(K_v, rho)
            fn = SymmetricMatrixFunction(sh.W - sp.Rational(float(t)) * sh.G, self.model.q)
            res = inf_lambda_min(fn, self.region, **self.bb)
            return _BB(res.lower, float(res.upper), _tuple(res.witness), res.message)
        if kind == "exact33":
            K_p, K_v, rho, a, b, mu, beta = payload
            sh = self.shape(K_v, rho)
            P = _sym_exact(_exact_matrix(np.array(K_p)) * sp.diag(*[exact(x) for x in rho]))
            T = sp.diag(*[exact(x) for x in rho])
            Q = (sp.Rational(float(a)) * P + sp.Rational(float(b)) * sh.W
                 - sp.Rational(float(mu)) * T - sp.Rational(float(beta)) * sh.G)
            fn = SymmetricMatrixFunction(Q, self.model.q)
            res = inf_lambda_min(fn, self.region, **self.bb)
            return _BB(res.lower, float(res.upper), _tuple(res.witness), res.message)
        if kind == "cond33":
            cfg, mu = payload
            return condition_33(cfg, self.model, self.quantities, self.region, self.q_e, mu)
        raise ValueError(f"unknown map task {kind!r}")


def _tuple(w) -> tuple[float, ...] | None:
    return None if w is None else tuple(float(x) for x in np.asarray(w).ravel())


def _worker_state(config: Config) -> _State:
    return process_cache(("rnpid-map-state", config_key(config)), lambda: _State.build(config))


def _map_task(config: Config, kind: str, payload: tuple):
    """A task of a map sweep (top level, picklable): one per-value constant of ``config``."""
    return _worker_state(config).compute(kind, payload)


def _with_s(config: Config, **update) -> Config:
    ctrl = config.controller
    return config.model_copy(update={"controller": ctrl.model_copy(
        update={"s": ctrl.s.model_copy(update=update)})})


def _with_gain(config: Config, name: str, K) -> Config:
    K = tuple(tuple(float(x) for x in row) for row in np.asarray(K, dtype=float))
    ctrl = config.controller
    return config.model_copy(update={"controller": ctrl.model_copy(update={name: K})})


def _exact_matrix(A: np.ndarray) -> sp.Matrix:
    return sp.Matrix([[exact(v) for v in row] for row in np.asarray(A, float)])


def _sym_exact(A: sp.Matrix) -> sp.Matrix:
    return ((A + A.T) / 2).applyfunc(sp.simplify)


class _Shape33:
    """Ŵ(q) = sym(Ĵ⁻ᵀK̂_vĴ⁻¹T̂) and Ĝ(q) = T̂Ĵ⁻ᵀMĴ⁻¹T̂ of (33), T̂ = diag(ρ̂), compiled."""

    def __init__(self, quantities: Quantities, q, K_v_hat: np.ndarray, rho_hat: np.ndarray):
        T = sp.diag(*[exact(x) for x in rho_hat])
        Kv = _exact_matrix(K_v_hat)
        KvJ = (quantities.Jhat_invT * Kv * quantities.Jhat_inv).applyfunc(sp.simplify)
        B = quantities.Jhat_invT_M_Jhat_inv
        self.W = _sym_exact(KvJ * T)
        self.G = _sym_exact(T * B * T)
        self.q = q
        self._G_fn = None
        n = self.W.rows
        self._tri = [(i, j) for i in range(n) for j in range(i + 1)]
        self.W_np, self.G_np = to_numpy(q, self.W), to_numpy(q, self.G)
        self.W_arb = to_arb(q, [self.W[i, j] for i, j in self._tri])
        self.G_arb = to_arb(q, [self.G[i, j] for i, j in self._tri])

    @property
    def G_fn(self) -> SymmetricMatrixFunction:
        if self._G_fn is None:
            self._G_fn = SymmetricMatrixFunction(self.G, self.q)
        return self._G_fn

    def values(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ŵ and Ĝ at the rows of Z, arrays (N, n, n)."""
        n = self.W.rows
        with np.errstate(all="ignore"):
            W = np.broadcast_to(self.W_np(*Z.T), (n, n, Z.shape[0]))
            G = np.broadcast_to(self.G_np(*Z.T), (n, n, Z.shape[0]))
        return np.moveaxis(W, -1, 0), np.moveaxis(G, -1, 0)

    def balls(self, z) -> tuple[list[list[arb]], list[list[arb]]]:
        n = self.W.rows
        pb = point_balls(z)
        out = []
        for f in (self.W_arb, self.G_arb):
            tri = f(*pb)
            full = [[arb(0)] * n for _ in range(n)]
            for k, (i, j) in enumerate(self._tri):
                full[i][j] = full[j][i] = tri[k]
            out.append(full)
        return out[0], out[1]


def _rayleigh(A: list[list], v: np.ndarray) -> arb:
    """vᵀAv / vᵀv in ball arithmetic for a float vector v (A a list of lists of balls or
    floats)."""
    vb = [arb(float(x)) for x in v]
    n = len(vb)
    num = sum((vb[i] * (A[i][j] if isinstance(A[i][j], arb) else arb(float(A[i][j]))) * vb[j]
               for i in range(n) for j in range(n)), arb(0))
    return num / sum((x * x for x in vb), arb(0))


# --- the map context ------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class MapContext:
    """The gain-independent state of one configuration: the model, Ω, q_e, Assumption 1 and
    the workspace constants (computed once), plus caches of the per-value constants.

    Build it with :meth:`build` (Assumption 1 and the constants, as the certificate computes
    them, without the conditions) or :meth:`from_verification` (reuses a certificate run,
    including its conditions for the parts of a map that do not vary).
    """

    config: Config
    model: ArmModel
    checks: tuple[ModelCheck, ...]
    quantities: Quantities
    region: Region
    equilibrium: object | None
    assumptions: tuple[AssumptionResult, ...]
    constants: dict[str, ConstantBound]
    conditions: tuple[ConditionResult, ...] = ()
    cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        q_e = self.q_e
        _store_in_process_cache(("rnpid-map-state", config_key(self.config)),
                                _State(self.config, self.model, self.quantities, self.region,
                                       q_e))

    # -- construction -----------------------------------------------------------------
    @classmethod
    def build(cls, config: Config, model: ArmModel | None = None,
              checks: Sequence[ModelCheck] | None = None,
              progress: Progress | None = None) -> MapContext:
        from ..derivations.checks import model_checks
        from ..derivations.model import build_model
        from ..derivations.quantities import bound_quantities
        from .certify import assumption_1, model_properties
        from .constants import ConstantsEngine
        from .workspace import workspace_region

        say = progress or (lambda f, m: None)
        say(0.0, "model")
        model = model or build_model(config)
        if checks is None:
            checks = model_checks(model, list(zip(config.workspace.q_lower,
                                                  config.workspace.q_upper)))
        quantities = bound_quantities(model)
        region = workspace_region(config, model, quantities)
        say(0.1, "Assumption 1")
        assumptions, eq = assumption_1(config, model, quantities, region)
        singular = any(a.status is not Status.HOLDS for a in assumptions[:2])
        if (eq.result.status is Status.FAILS and not eq.balls) or not math.isfinite(eq.radius) \
                or singular:
            return cls(config, model, tuple(checks), quantities, region, None,
                       tuple(assumptions), {})
        say(0.2, "workspace constants")
        engine = ConstantsEngine(config, model, quantities, region, eq.center)
        constants = engine.all(lambda m: say(0.5, f"constant {m}"))
        assumptions.append(model_properties(list(checks), constants["lambda_min_M"],
                                             config.arm.C_source))
        ctx = cls(config, model, tuple(checks), quantities, region, eq, tuple(assumptions),
                  constants)
        ctx.cache["engine"] = engine
        say(1.0, "map context ready")
        return ctx

    @classmethod
    def from_verification(cls, config: Config, model: ArmModel, verification) -> MapContext:
        """Reuse a :class:`~.certify.Verification` of ``config`` (its constants, q_e,
        Assumption 1 and, for the conditions a map does not vary, its conditions)."""
        eq = verification.equilibrium
        ready = eq is not None and math.isfinite(eq.radius) and bool(eq.balls) and all(
            c.upper is not None for k, c in verification.constants.items()
            if k in ("mu_bar", "eta"))
        return cls(config, model, tuple(verification.model_checks), verification.quantities,
                   verification.region, eq if ready else None,
                   tuple(verification.assumptions),
                   dict(verification.constants) if ready else {},
                   tuple(verification.conditions))

    # -- accessors ----------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        """Whether the constants exist (Ĵ, J nonsingular and q_e isolated in Ω)."""
        return self.equilibrium is not None and bool(self.constants)

    @property
    def q_e(self) -> np.ndarray | None:
        eq = self.equilibrium
        return None if eq is None else np.asarray(eq.center, dtype=float)

    @property
    def basis(self) -> _Basis:
        if "basis" not in self.cache:
            self.cache["basis"] = _basis(self.config)
        return self.cache["basis"]

    def engine(self):
        if "engine" not in self.cache:
            from .constants import ConstantsEngine

            eng = ConstantsEngine(self.config, self.model, self.quantities, self.region,
                                  self.q_e)
            eng.cache.update(self.constants)
            self.cache["engine"] = eng
        return self.cache["engine"]

    def config_at(self, **values: float) -> Config:
        return config_at(self.config, **values)

    @property
    def p_config(self) -> ConstantBound:
        """p as the certificate uses it (given, or the derived bound of sup ‖J − Ĵ‖)."""
        return self.constants["p"]

    def p_derived(self) -> ConstantBound:
        if "p_derived" in self.constants:
            return self.constants["p_derived"]
        if self.config.estimate.p == "derive":
            return self.constants["p"]
        return self.engine().get("p_derived")

    def condition(self, label: str) -> ConditionResult | None:
        return next((c for c in self.conditions if c.equation == label), None)

    def assumption_status(self) -> Status:
        st = [a.status for a in self.assumptions]
        if any(s is Status.FAILS for s in st):
            return Status.FAILS
        return Status.HOLDS if st and all(s is Status.HOLDS for s in st) else \
            Status.INCONCLUSIVE

    def run(self, executor: Executor, kind: str, payloads: list[tuple],
            progress: Progress | None = None) -> list:
        """Per-value constants through ``executor``, cached here by (kind, payload)."""
        store = self.cache.setdefault("values", {})
        todo = [p for p in dict.fromkeys(payloads) if (kind, p) not in store]
        if todo:
            say = progress or (lambda f, m: None)
            results = executor.map(_map_task, [(self.config, kind, p) for p in todo],
                                   progress=lambda d, t: say(d / t, f"{kind} {d}/{t}"))
            for p, r in zip(todo, results):
                store[(kind, p)] = r
        return [store[(kind, p)] for p in payloads]


# --- the evaluation of a map ----------------------------------------------------------------
def _status_array(holds: np.ndarray, fails: np.ndarray) -> np.ndarray:
    out = np.full(holds.shape, Status.INCONCLUSIVE.value, dtype=_STATUS_DTYPE)
    both = holds & fails  # cannot happen when the bounds are sound; stay silent if it does
    out[fails & ~both] = Status.FAILS.value
    out[holds & ~both] = Status.HOLDS.value
    return out


def _broadcast_result(res: ConditionResult, shape) -> tuple[np.ndarray, np.ndarray]:
    st = np.full(shape, res.status.value, dtype=_STATUS_DTYPE)
    m = np.full(shape, np.nan if res.margin is None else float(res.margin))
    return st, m


class _Affine33:
    """(33) for saturation, decoupled reading, at fixed K̂_p, K̂_v, ρ̂: Q/r = aP̂ + bŴ − μ̄T̂ −
    α²rĜ, with φ(t) = inf_Ω λ_min(Ŵ − tĜ) bounded from below (branch and bound at a few t,
    chords, Weyl) and from above (witness pairs)."""

    def __init__(self, ctx: MapContext, executor: Executor, K_p_hat, K_v_hat, rho_hat):
        self.ctx, self.executor = ctx, executor
        n = ctx.config.n
        self.Kp, self.Kv, self.rho = (np.asarray(K_p_hat, float), np.asarray(K_v_hat, float),
                                      np.asarray(rho_hat, float))
        self.key_v = tuple(tuple(float(x) for x in row) for row in self.Kv)
        self.key_r = tuple(float(x) for x in self.rho)
        self.key_p = tuple(tuple(float(x) for x in row) for row in self.Kp)
        T = np.diag(self.rho)
        P = (self.Kp @ T + T @ self.Kp) / 2
        self.P = P
        self.scalar = bool(np.array_equal(self.Kp, np.eye(n)) and np.all(self.rho == 1.0))
        self.diagonal = bool(np.count_nonzero(P - np.diag(np.diag(P))) == 0)
        state = _worker_state(ctx.config)
        self.shape = state.shape(self.key_v, self.key_r)
        self.lam_min_M_pos = (ctx.constants["lambda_min_M"].lower or 0.0) > 0
        # sup λ_max(Ĝ): one branch and bound (fast: Ĝ has an isolated maximiser).
        (g,) = ctx.run(executor, "g_sup", [(self.key_v, self.key_r)])
        self.g_up = _Iv(np.inf if g.bound is None else g.bound)
        # φ(0) = inf λ_min(Ŵ): for ρ̂ = 1, Ŵ = Ĵ⁻ᵀK̂_vĴ⁻¹ ⪰ λ_min(K̂_v)/‖Ĵ‖² I, from the
        # constant sup‖Ĵᵀ‖; otherwise one branch and bound.
        self.points: dict[float, float] = {}
        self.witnesses: list[tuple[_Iv, _Iv, _Iv, _Iv]] = []
        if np.all(self.rho == 1.0):
            kv_lo = float(lambda_min_lower(_ball_matrix(self.Kv)))
            JT = ctx.constants["sup_norm_Jhat_T"].upper
            w0 = (_Iv(kv_lo) / (_Iv(JT).sq() if JT is not None else _Iv(np.nan))).lo
            self.points[0.0] = float(w0) if np.isfinite(w0) else -np.inf
        else:
            (w,) = ctx.run(executor, "w_inf", [(self.key_v, self.key_r, 0.0)])
            self.points[0.0] = -np.inf if w.bound is None else float(w.bound)
            self._add_witness_from(w, 0.0)
        self._add_witness_from(g, None)
        # the (33) λ_min of the constant part: exact per axis for diagonal P̂, Weyl otherwise
        self.P_diag = _Iv.wide(np.diag(P))
        self.T_diag = _Iv.wide(self.rho)
        self.P_lmin = _Iv(_pad_dn(float(lambda_min_lower(_ball_matrix(P)))))
        self.runs = 0
        self._samples = None

    # -- witnesses ------------------------------------------------------------------------
    def _coefficients(self, z: np.ndarray, v: np.ndarray) -> tuple[_Iv, _Iv, _Iv, _Iv]:
        W, G = self.shape.balls(z)
        T = [[float(self.rho[i]) if i == j else 0.0 for j in range(len(v))]
             for i in range(len(v))]
        cW, cG = _Iv.ball(_rayleigh(W, v)), _Iv.ball(_rayleigh(G, v))
        cP = _Iv.ball(_rayleigh(self.P.tolist(), v)).pad()
        cT = _Iv.ball(_rayleigh(T, v)).pad()
        return cP, cT, cW, cG

    def _add_witness(self, z, v) -> None:
        z = np.asarray(z, float)
        if not self.ctx.region.contains_point(z):
            return
        v = np.asarray(v, float)
        if not np.all(np.isfinite(v)) or np.linalg.norm(v) == 0:
            return
        self.witnesses.append(self._coefficients(z, v))

    def _add_witness_from(self, res: _BB, t: float | None) -> None:
        if res.witness is None:
            return
        z = np.asarray(res.witness)
        W, G = self.shape.values(z[None, :])
        M = W[0] - (t or 0.0) * G[0] if t is not None else G[0]
        if not np.all(np.isfinite(M)):
            return
        w, V = np.linalg.eigh(M)
        self._add_witness(z, V[:, 0] if t is not None else V[:, -1])

    def samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._samples is None:
            region = self.ctx.region
            k = _WITNESS_GRID.get(region.dim, 9)
            axes = [np.linspace(lo, hi, k) for lo, hi in zip(region.box.lower,
                                                             region.box.upper)]
            Z = np.stack(np.meshgrid(*axes, indexing="ij")).reshape(region.dim, -1).T
            Z = Z[region.feasible_mask(Z)]
            W, G = self.shape.values(Z) if Z.shape[0] else (np.zeros((0, 1, 1)),) * 2
            ok = np.all(np.isfinite(W), axis=(1, 2)) & np.all(np.isfinite(G), axis=(1, 2))
            self._samples = (Z[ok], W[ok], G[ok])
        return self._samples

    def add_sample_witnesses(self, ts: np.ndarray, combos=()) -> None:
        """Witness pairs (q, v): the sampled minimiser of λ_min(Ŵ − tĜ) for each t (and of
        the full aP̂ − μ̄T̂ + b(Ŵ − tĜ) for a few (a, b, μ̄, t) when P̂, T̂ are not scalar)."""
        Z, W, G = self.samples()
        if Z.shape[0] == 0:
            return
        for t in ts:
            M = W - t * G
            ev, V = np.linalg.eigh(M)
            k = int(np.argmin(ev[:, 0]))
            self._add_witness(Z[k], V[k][:, 0])
        T = np.diag(self.rho)
        for a, b, mu, t in combos:
            M = a * self.P - mu * T + b * (W - t * G)
            ev, V = np.linalg.eigh(M)
            k = int(np.argmin(ev[:, 0]))
            self._add_witness(Z[k], V[k][:, 0])

    # -- φ ----------------------------------------------------------------------------------
    def add_phi(self, ts: Sequence[float]) -> None:
        ts = [float(t) for t in ts if float(t) not in self.points]
        if not ts:
            return
        res = self.ctx.run(self.executor, "phi", [(self.key_v, self.key_r, t) for t in ts])
        self.runs += len(ts)
        for t, r in zip(ts, res):
            self.points[t] = -np.inf if r.bound is None else float(r.bound)
            self._add_witness_from(r, t)

    def phi_lower(self, t: _Iv) -> np.ndarray:
        """Rigorous lower bounds of φ over the intervals ``t`` (t > 0).

        With Ĝ ⪰ 0 (λ_m{M} > 0 proved) φ is non-increasing, so φ(t) ≥ φ(t.hi), bounded at
        the float point t.hi by the largest of: Weyl from the computed point t_j ≤ t.hi
        (φ(t_j) − (t − t_j) sup λ_max(Ĝ)), the chord to the next computed point t_{j+1}
        (φ is concave) and φ(t_{j+1}) (monotone). Without that proof only the Weyl bound
        from the left of t.lo, over the whole interval, is used."""
        ts = np.array(sorted(self.points))
        lows = np.array([self.points[x] for x in ts])
        if not self.lam_min_M_pos:
            j = np.clip(np.searchsorted(ts, t.lo, side="right") - 1, 0, len(ts) - 1)
            out = (_Iv(lows[j]) - (t - ts[j]) * self.g_up).lo
            return np.where(np.isnan(out), -np.inf, out)
        x = t.hi
        j = np.clip(np.searchsorted(ts, x, side="right") - 1, 0, len(ts) - 1)
        tj, lj = ts[j], lows[j]
        best = (_Iv(lj) - (_Iv(x) - tj) * self.g_up).lo
        has_right = j + 1 < len(ts)
        jr = np.minimum(j + 1, len(ts) - 1)
        tr, lr = ts[jr], lows[jr]
        with np.errstate(invalid="ignore", divide="ignore"):
            slope = (_Iv(lr) - lj) / (_Iv(tr) - tj)
            chord = (_Iv(lj) + (_Iv(x) - tj) * slope).lo
        chord = np.where(has_right & np.isfinite(lj) & np.isfinite(lr), chord, -np.inf)
        mono = np.where(has_right, lr, -np.inf)
        out = np.fmax(np.fmax(best, chord), mono)
        return np.where(np.isnan(out), -np.inf, out)

    def phi_upper(self, t: _Iv) -> np.ndarray:
        """Upper bounds of φ over the intervals ``t``: min over the witness pairs of
        vᵀ(Ŵ(q) − tĜ(q))v (each an upper bound of λ_min at q, q ∈ Ω)."""
        if not self.witnesses:
            return np.full(np.shape(t.hi), np.inf)
        vals = [(cW - t * cG).hi for cP, cT, cW, cG in self.witnesses]
        return np.min(np.stack(np.broadcast_arrays(*vals)), axis=0)

    # -- the bounds of inf_q λ_min(Q/r) -------------------------------------------------------
    def bounds(self, a: _Iv, b: _Iv, mu_up: _Iv, mu_lo: _Iv, t: _Iv
               ) -> tuple[np.ndarray, np.ndarray]:
        """Lower (rigorous constants) and upper (attained μ̄, witnesses) bounds of
        inf_Ω λ_min(Q/r) at every point."""
        phi_lo = self.phi_lower(t)
        if self.scalar:
            const_lo = (a - mu_up).lo
        elif self.diagonal:
            parts = [(a * _Iv(self.P_diag.lo[i], self.P_diag.hi[i])
                      - mu_up * _Iv(self.T_diag.lo[i], self.T_diag.hi[i])).lo
                     for i in range(len(self.rho))]
            const_lo = np.min(np.stack(np.broadcast_arrays(*parts)), axis=0)
        else:
            const_lo = (a * self.P_lmin - mu_up * _Iv.wide(float(np.max(self.rho)))).lo
        lower = (_Iv(const_lo) + b * _Iv(phi_lo)).lo
        if self.scalar:
            upper = ((a - mu_lo) + b * _Iv(self.phi_upper(t))).hi
        elif self.witnesses:
            vals = [(a * cP - mu_lo * cT + b * (cW - t * cG)).hi
                    for cP, cT, cW, cG in self.witnesses]
            upper = np.min(np.stack(np.broadcast_arrays(*vals)), axis=0)
        else:
            upper = np.full(np.shape(lower), np.inf)
        return (np.where(np.isnan(lower), -np.inf, lower),
                np.where(np.isnan(upper), np.inf, upper))


def _spread_picks(cand: np.ndarray, known: np.ndarray, k: int) -> np.ndarray:
    """Up to k of the candidate t (> 0), each the farthest in log t from the values of φ
    already known and from the earlier picks (the chords between known values are then
    as short as the budget allows)."""
    cand = np.unique(cand[np.isfinite(cand) & (cand > 0)])
    if cand.size <= k:
        return cand
    lc = np.log(cand)
    ref = [np.log(x) for x in known if x > 0]
    picks: list[int] = []
    for _ in range(k):
        if ref:
            dist = np.min(np.abs(lc[:, None] - np.array(ref)[None, :]), axis=1)
            dist[picks] = -1.0
            j = int(np.argmax(dist))
        else:
            j = len(cand) - 1  # the largest t first: its Weyl bound from 0 is the loosest
        picks.append(j)
        ref.append(lc[j])
    return cand[sorted(set(picks))]


def _ball_matrix(A: np.ndarray) -> list[list[arb]]:
    return [[arb(repr(float(x))) for x in row] for row in np.asarray(A, float)]


@dataclass
class _Grid:
    shape: tuple
    values: dict            # param -> float array of the grid shape (swept) or float
    swept: tuple[str, ...]


class _Evaluation:
    def __init__(self, ctx: MapContext, spec: MapSpec, executor: Executor, exact_budget: int,
                 progress: Progress | None):
        self.ctx, self.spec, self.executor = ctx, spec, executor
        self.budget = int(exact_budget)
        self.say = progress or (lambda f, m: None)
        self.cfg = ctx.config
        self.basis = ctx.basis
        self.notes: list[str] = []
        self.grid = self._grid()
        self.labels = condition_labels(self.cfg, self.grid.swept)
        self.statuses: dict[str, np.ndarray] = {}
        self.margins: dict[str, np.ndarray] = {}
        self.scales: dict[str, np.ndarray] = {}

    # -- the grid ------------------------------------------------------------------------
    def _grid(self) -> _Grid:
        spec, b = self.spec, self.basis
        xs = spec.x.values
        if spec.y is None:
            shape = (len(xs),)
            arrays = {spec.x.param: xs.copy()}
        else:
            X, Y = np.meshgrid(xs, spec.y.values)
            shape = X.shape
            arrays = {spec.x.param: X, spec.y.param: Y}
        values: dict = {}
        for name in MAP_PARAMETERS:
            if name in arrays:
                values[name] = arrays[name]
            elif name in _GAINS:
                values[name] = b.k0[name]
            elif name == "alpha":
                values[name] = b.alpha0
            elif name == "p":
                values[name] = None
            else:
                values[name] = b.v0[name]
        swept = tuple(arrays)
        if "eps_I" in swept and not math.isfinite(b.v0["eps_I"]):
            self.notes.append("ε_I is infinite in the configuration: the map sweeps a common "
                              "finite ε_I on every axis.")
        return _Grid(shape, values, swept)

    def full(self, name) -> np.ndarray:
        v = self.grid.values[name]
        return np.broadcast_to(np.asarray(v, dtype=float), self.grid.shape)

    def varies(self, label: str) -> bool:
        return bool(_depends(label) & set(self.grid.swept))

    def set(self, label, holds, fails, margin, scale=None) -> None:
        shape = self.grid.shape
        holds = np.broadcast_to(np.asarray(holds, bool), shape)
        fails = np.broadcast_to(np.asarray(fails, bool), shape)
        self.statuses[label] = _status_array(holds, fails)
        self.margins[label] = np.array(np.broadcast_to(np.asarray(margin, float), shape))
        if scale is not None:
            self.scales[label] = np.broadcast_to(np.asarray(scale, float), shape)

    def reuse(self, label: str) -> bool:
        """A condition that the map does not vary: the certificate's own result."""
        if self.varies(label):
            return False
        res = self.ctx.condition(label)
        if res is None:
            return False
        self.statuses[label], self.margins[label] = _broadcast_result(res, self.grid.shape)
        return True

    # -- run ---------------------------------------------------------------------------------
    def run(self) -> MapResult:
        # Interval end points may overflow to ±inf or meet 0·inf: they then read as
        # "unknown" (the tests compare with > and <, which are False for NaN).
        with np.errstate(all="ignore"):
            return self._run()

    def _run(self) -> MapResult:
        shape = self.grid.shape
        a_st = self.ctx.assumption_status()
        self.statuses[_ASSUMPTION] = np.full(shape, a_st.value, dtype=_STATUS_DTYPE)
        self.margins[_ASSUMPTION] = np.full(shape, np.nan)
        p_max = None
        if not self.ctx.ready:
            self.notes.append("the workspace constants were not computed (Ĵ or J is not "
                              "proved nonsingular on Ω, or q_e is not isolated): every "
                              "condition is INCONCLUSIVE.")
            for lab in self.labels:
                if lab != _ASSUMPTION:
                    self.set(lab, False, False, np.nan)
            if "p" not in self.grid.swept:
                p_max = np.full(shape, np.nan)
        else:
            self.say(0.02, "integral action (28)/(48), actuator margin (52)/(53)")
            self._integral_conditions()
            self._condition_22()
            self._condition_32()
            self.say(0.1, "constants per value")
            cst = self._constants()
            self.say(0.3, "(34)")
            p_star = self._condition_34(cst)
            self.say(0.4, "(33)")
            self._condition_33(cst)
            if "p" not in self.grid.swept:
                ok33 = self.statuses["(33)"] == Status.HOLDS.value
                p_max = np.where(ok33 & np.isfinite(p_star) & (p_star > 0), p_star, np.nan)
        self.say(0.95, "binding conditions")
        return self._result(p_max)

    # -- (28)/(48), (52)/(53) -----------------------------------------------------------------
    def _integral_vectors(self):
        ctx = self.ctx
        if "integral" in ctx.cache:
            return ctx.cache["integral"]
        cfg, model, n = self.cfg, ctx.model, self.cfg.n
        balls = ctx.equilibrium.balls
        K_hat = self.basis.K_hat["K_I"]
        cfg_hat = _with_gain(cfg, "K_I", K_hat)
        J = arb_mat(n, n, to_arb(model.q, model.Jhat)(*balls))
        g = arb_mat(n, 1, to_arb(model.q, model.g)(*balls))
        v28 = equilibrium_integral(cfg_hat, model, balls, -g)
        mag28 = [_Iv.ball(abs(v28[i, 0])).pad() for i in range(n)]
        law = cfg.controller.law
        scale = arb(repr(float(cfg.controller.gravity_estimate.scale)))
        f0 = (scale - 1) * g if law == "rnpid_gravity" else -g
        center = equilibrium_integral(cfg_hat, model, balls, f0)
        KI = arb_mat([[arb(repr(float(x))) for x in row] for row in K_hat])
        Gm = KI.solve(J.transpose().inv())
        d = cfg.vector(cfg.verify.disturbance_bound)
        mag48 = [_Iv.ball(abs(center[i, 0]) + sum((abs(Gm[i, j]) * arb(repr(float(d[j])))
                                                   for j in range(n)), arb(0))).pad()
                 for i in range(n)]
        JK = J.transpose() * KI
        s_I = cfg.shaping("s_I")
        eps_hat = self.basis.v_hat["eps_I"]
        worst = cfg.verify.actuator_margin_form == "worst_case"
        u52 = []
        for i in range(n):
            terms = [JK[i, j] * arb(repr(float(s_I["rho"][j]))) * arb(repr(float(eps_hat[j])))
                     for j in range(n)]
            used = sum((abs(t) for t in terms), arb(0)) if worst else sum(terms, arb(0))
            u52.append(_Iv.ball(used).pad())
        g_hat = None
        if law == "rnpid_gravity":
            eng = ctx.engine()
            eng.sup_abs_g_hat()
            g_hat = [math.inf if u is None else float(u) for u in eng.g_hat_per_joint]
        out = (mag28, mag48, u52, g_hat)
        ctx.cache["integral"] = out
        return out

    def _integral_conditions(self) -> None:
        cfg, n = self.cfg, self.cfg.n
        labels = [lab for lab in self.labels if lab in ("(28)", "(48)/(49)", "(48)/(50)",
                                                        "(52)", "(53)")]
        todo = [lab for lab in labels if not self.reuse(lab)]
        if not todo:
            return
        mag28, mag48, u52, g_hat = self._integral_vectors()
        kI, eI = self.full("K_I"), self.full("eps_I")
        s_I = cfg.shaping("s_I")
        eps_hat = self.basis.v_hat["eps_I"]
        inf_eps = not math.isfinite(self.basis.v0["eps_I"]) and "eps_I" not in self.grid.swept
        for lab in todo:
            if lab in ("(28)", "(48)/(49)", "(48)/(50)"):
                mags = mag28 if lab == "(28)" else mag48
                if inf_eps:
                    self.set(lab, True, False, np.nan)
                    continue
                lo_parts, hi_parts, bounds = [], [], []
                for i in range(n):
                    bound = _Iv.wide(s_I["m"][i]) * _Iv.wide(eps_hat[i]) * _Iv.wide(eI)
                    val = mags[i] / _Iv.wide(kI)
                    lo_parts.append((bound - val).lo)
                    hi_parts.append((bound - val).hi)
                    bounds.append(bound.hi)
                m_lo = np.min(np.stack(lo_parts), axis=0)
                m_hi = np.min(np.stack(hi_parts), axis=0)
                bmax = np.max(np.stack(bounds), axis=0)
                holds = m_lo > MARGIN_FLOOR * np.maximum(1.0, bmax)
                self.set(lab, holds, m_hi < 0, m_lo, scale=bmax)
            else:
                tau = cfg.vector(cfg.controller.tau_max)
                delta = cfg.vector(cfg.verify.delta)
                if inf_eps:
                    from .conditions import actuator_margin

                    res = actuator_margin(cfg, self.ctx.model, self.ctx.equilibrium.balls,
                                          g_hat_sup=g_hat)
                    self.statuses[lab], self.margins[lab] = _broadcast_result(
                        res, self.grid.shape)
                    continue
                lo_parts, hi_parts = [], []
                for i in range(n):
                    used = u52[i] * _Iv.wide(kI) * _Iv.wide(eI)
                    margin = _Iv.wide(tau[i]) - used - _Iv.wide(delta[i])
                    lo = margin.lo - (g_hat[i] if g_hat is not None else 0.0)
                    lo_parts.append(_dn(lo) if g_hat is not None else lo)
                    hi_parts.append(margin.hi)
                m_lo = np.min(np.stack(lo_parts), axis=0)
                m_hi = np.min(np.stack(hi_parts), axis=0)
                holds = m_lo > MARGIN_FLOOR * float(np.max(tau))
                self.set(lab, holds, m_hi < 0, m_lo, scale=float(np.max(tau)))

    # -- (22), (32) --------------------------------------------------------------------------
    def _condition_22(self) -> None:
        if "(22)" not in self.labels:
            return
        cfg = self.cfg
        s = cfg.shaping("s")
        factor = SHAPE_M_FACTOR[s["shape"]]
        r, mm = self.full("rho"), self.full("m")
        rho_hat, m_hat = self.basis.v_hat["rho"], self.basis.v_hat["m"]
        if "m" not in self.grid.swept and cfg.controller.s.m is not None:
            m_hat, mm = s["m"] / max(s["m"]), np.full(self.grid.shape, max(s["m"]))
        margins = [(factor * r * rho_hat[i] - mm * m_hat[i]) for i in range(cfg.n)]
        margin = np.min(np.stack(margins), axis=0)
        top = factor * r * rho_hat.max()
        ok = margin >= -1e-12 * top
        self.set("(22)", ok, ~ok, margin, scale=top)

    def _condition_32(self) -> None:
        if "(32)" not in self.labels or self.reuse("(32)"):
            return
        derived = self.ctx.p_derived()
        p = self.full("p") if "p" in self.grid.swept else np.full(self.grid.shape,
                                                                  float(self.cfg.estimate.p))
        up = np.nan if derived.upper is None else derived.upper
        lo = np.nan if derived.lower is None else derived.lower
        self.set("(32)", up <= p, lo > p, p - up, scale=p)

    # -- per-point constants ------------------------------------------------------------------
    def _constants(self) -> dict:
        ctx, cfg, basis = self.ctx, self.cfg, self.basis
        c = ctx.constants
        shape = self.grid.shape
        r, e = self.full("rho"), self.full("eps")
        r0 = basis.v0["rho"]
        # μ̄ per ε (branch and bound per distinct value), times r0/r (s is linear in ρ)
        if "eps" in self.grid.swept:
            uniq = np.unique(e)
            payloads = [(tuple(float(u * x) for x in basis.v_hat["eps"]),) for u in uniq]
            base_eps = tuple(float(x) for x in cfg.shaping("s")["eps"])
            res = []
            need = [p for p in payloads if p[0] != base_eps]
            got = dict(zip(need, ctx.run(self.executor, "mu_bar", need,
                                         lambda f, m: self.say(0.1 + 0.15 * f, m))))
            for p in payloads:
                res.append(c["mu_bar"] if p[0] == base_eps else got[p])
            idx = np.searchsorted(uniq, e)
            mu_u = np.array([np.nan if m.upper is None else m.upper for m in res])[idx]
            mu_l = np.array([np.nan if m.lower is None else m.lower for m in res])[idx]
            self.notes.append(f"μ̄ by branch and bound for {len(uniq)} value(s) of ε "
                              f"({len(need)} new).")
        else:
            mu_u = np.full(shape, np.nan if c["mu_bar"].upper is None else c["mu_bar"].upper)
            mu_l = np.full(shape, np.nan if c["mu_bar"].lower is None else c["mu_bar"].lower)
        rr = _Iv(r0) / _Iv(r) if "rho" in self.grid.swept else _Iv(1.0)
        mu_U, mu_L = _Iv(mu_u) * rr, _Iv(mu_l) * rr
        # λ̄ = k_v·λ̄(K̂_v)
        b = self.full("K_v")
        if basis.structure["K_v"] == "scalar":
            lb = c["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"]
            k0 = _Iv.wide(basis.k0["K_v"])
            lam1_U = _Iv((_const(lb, "upper") / k0).hi)
            lam1_L = _Iv((_const(lb, "lower") / k0).lo)
        else:
            (lb,) = ctx.run(self.executor, "lam_bar",
                            [(tuple(tuple(float(x) for x in row)
                                    for row in basis.K_hat["K_v"]),)])
            lam1_U, lam1_L = _const(lb, "upper"), _const(lb, "lower")
        lam_U, lam_L = lam1_U * _Iv.wide(b), lam1_L * _Iv.wide(b)
        # p and η = k_c ρ̄ ε̄ √n ‖Ĵ⁻¹‖ + ρ̄ (p + ‖Ĵᵀ‖) ‖Ĵ⁻ᵀM‖_M, with ρ̄ = r, ε̄ = e
        if "p" in self.grid.swept:
            p_U = p_L = _Iv(self.full("p"))
        else:
            p_U, p_L = _const(c["p"], "upper"), _const(c["p"], "lower")
        sqrt_n = _Iv.ball(arb(cfg.n).sqrt())
        rbar, ebar = _Iv.wide(r), _Iv.wide(e)

        def eta_parts(side):
            kc, ji, jt, jm = (_const(c[k], side) for k in (
                "k_c", "sup_norm_Jhat_inv", "sup_norm_Jhat_T", "sup_norm_Jhat_invT_M"))
            a0 = kc * rbar * ebar * sqrt_n * ji + rbar * jt * jm   # η at p = 0
            slope = rbar * jm                                      # ∂η/∂p
            return a0, slope

        a0_U, sl_U = eta_parts("upper")
        a0_L, sl_L = eta_parts("lower")
        return dict(mu_U=mu_U, mu_L=mu_L, lam_U=lam_U, lam_L=lam_L, p_U=p_U, p_L=p_L,
                    eta_U=a0_U + sl_U * p_U, eta_L=a0_L + sl_L * p_L, a0_U=a0_U, sl_U=sl_U)

    # -- (34) -----------------------------------------------------------------------------------
    def _gains(self, name: str, axes: int):
        """Per-axis gain intervals k·K̂_ii (diagonal structure; with scalar K_p and K_v
        every axis is alike and one is computed)."""
        K_hat = self.basis.K_hat[name]
        k = _Iv.wide(self.full(name))
        return [k * _Iv.wide(K_hat[i, i]) for i in range(axes)]

    def _condition_34(self, cst) -> np.ndarray:
        shape = self.grid.shape
        need = [lab for lab in (_LABEL_34A, "(34)") if not self.reuse(lab)]
        al = _Iv.wide(self.full("alpha"))
        a = self.full("K_p")
        full = "full" in (self.basis.structure["K_p"], self.basis.structure["K_v"])
        if not full:
            alike = self.basis.structure["K_p"] == self.basis.structure["K_v"] == "scalar"
            axes = 1 if alike else self.cfg.n
            kp, kv = self._gains("K_p", axes), self._gains("K_v", axes)
            lamKp = _Iv.maximum(kp)
            n_ax = len(kp)
        else:
            Kp_hat, Kv_hat = self.basis.K_hat["K_p"], self.basis.K_hat["K_v"]
            kpl = float(lambda_min_lower(_ball_matrix(Kp_hat)))
            kvl = float(lambda_min_lower(_ball_matrix(Kv_hat)))
            kpu = float(lambda_max_upper(_ball_matrix(Kp_hat)))
            kp = [_Iv.wide(a) * _Iv(_pad_dn(kpl))]
            kv = [_Iv.wide(self.full("K_v")) * _Iv(_pad_dn(kvl))]
            lamKp = _Iv.wide(a) * _Iv(_pad_up(kpu))
            n_ax = 1

        def blocks(side):
            mu, lam, p, eta = (cst[f"mu_{side}"], cst[f"lam_{side}"], cst[f"p_{side}"],
                               cst[f"eta_{side}"])
            c = p * (lamKp + al * lam + mu)
            Kd = [kv[i] - al * eta for i in range(n_ax)]
            Cp = [al * (kp[i] - mu) for i in range(n_ax)]
            lam_min = [(Kd[i] + Cp[i]) * 0.5
                       - (((Kd[i] - Cp[i]) * 0.5).sq() + c.sq() * 0.25).sqrt()
                       for i in range(n_ax)]
            S = [Cp[i] * 4.0 - c.sq() / Kd[i] for i in range(n_ax)]
            return Kd, Cp, c, lam_min, S

        Kd_U, Cp_U, c_U, lm_U, _ = blocks("U")
        Kd_L, Cp_L, c_L, lm_L, S_L = blocks("L")
        kd_lo = np.min(np.stack(np.broadcast_arrays(*[k.lo for k in Kd_U])), axis=0)
        lm_lo = np.min(np.stack(np.broadcast_arrays(*[x.lo for x in lm_U])), axis=0)
        kd_fail = np.any(np.stack(np.broadcast_arrays(*[k.hi <= 0 for k in Kd_L])), axis=0)
        s_fail = np.any(np.stack(np.broadcast_arrays(*[(Kd_L[i].lo > 0) & (S_L[i].hi <= 0)
                                                      for i in range(n_ax)])), axis=0)
        kvmax = np.max(np.stack(np.broadcast_arrays(*[k.hi for k in kv])), axis=0)
        kpmax = lamKp.hi
        if full:
            kd_fail, s_fail = self._necessary_34_full(cst, al, kd_fail, s_fail)
        scale34 = 0.5 * (np.abs(kvmax) + np.abs((al * kpmax).hi)) + 0.5 * np.abs(c_U.hi)
        if _LABEL_34A in need:
            self.set(_LABEL_34A, kd_lo > 0, kd_fail & ~(kd_lo > 0), kd_lo, scale=kvmax)
        if "(34)" in need:
            holds = (lm_lo > 0) & (kd_lo > 0)
            self.set("(34)", holds, (kd_fail | s_fail) & ~holds, lm_lo, scale=scale34)
            if full:
                self._exact_34_full(cst)
        # largest certifiable p: positive root of γ − βp − C²p² per axis (rigorous constants)
        mu, lam = cst["mu_U"], cst["lam_U"]
        c1 = lamKp + al * lam + mu
        roots = []
        for i in range(n_ax):
            Cp = al * (kp[i] - mu)
            Kd0 = kv[i] - al * cst["a0_U"]
            gam = Cp * Kd0 * 4.0
            beta = Cp * al * cst["sl_U"] * 4.0
            C2 = c1.sq()
            den = beta + (beta.sq() + C2 * gam * 4.0).sqrt()
            root = (gam * 2.0 / den).lo
            ok = (Cp.lo > 0) & (Kd0.lo > 0) & (beta.lo >= 0)
            roots.append(np.where(ok, root, np.nan))
        p_star = np.min(np.stack(np.broadcast_arrays(*roots)), axis=0)
        return np.broadcast_to(p_star, shape)

    def _necessary_34_full(self, cst, al, kd_fail, s_fail):
        """Full gains: (34) fails if a unit u (eigenvectors of K̂_p, K̂_v) gives a 2×2 form
        [[2(uᵀK_vu − αη), c], [c, 2α(uᵀK_pu − μ̄)]] that is not positive definite (then
        yᵀRy ≤ 0 for y = [xu; zu]); K_v − αηI > 0 fails if uᵀK_vu ≤ αη."""
        Kp_hat, Kv_hat = self.basis.K_hat["K_p"], self.basis.K_hat["K_v"]
        a, b = _Iv.wide(self.full("K_p")), _Iv.wide(self.full("K_v"))
        top = np.linalg.eigh(Kp_hat)[1][:, -1]
        lam_kp_lo = _Iv.ball(_rayleigh(Kp_hat.tolist(), top)).pad().lo   # ≤ λ_max(K̂_p)
        us = list(np.linalg.eigh(Kp_hat)[1].T) + list(np.linalg.eigh(Kv_hat)[1].T)
        mu, lam, p, eta = cst["mu_L"], cst["lam_L"], cst["p_L"], cst["eta_L"]
        c = p * (a * _Iv(lam_kp_lo) + al * lam + mu)
        for u in us:
            up = _Iv.ball(_rayleigh(Kp_hat.tolist(), u)).pad()
            uv = _Iv.ball(_rayleigh(Kv_hat.tolist(), u)).pad()
            Kd = b * uv - al * eta
            Cp = al * (a * up - mu)
            det = Kd * Cp * 4.0 - c.sq()
            kd_fail = kd_fail | (Kd.hi <= 0)
            s_fail = s_fail | (Cp.hi <= 0) | (det.hi <= 0)
        return kd_fail, s_fail

    def _exact_34_full(self, cst) -> None:
        """Undecided points of a full-gain map: the certificate's condition_34 per point."""
        st = self.statuses["(34)"]
        und = np.argwhere(st == Status.INCONCLUSIVE.value)
        if und.size == 0:
            return
        c = self.ctx.constants
        done = 0
        for idx in und[:_FULL_34_BUDGET]:
            idx = tuple(idx)
            vals = {k: float(self.full(k)[idx]) for k in self.grid.swept}
            try:
                cfg = config_at(self.cfg, **vals)
            except ConfigError:  # e.g. m beyond Definition 1's bound: (22) fails there
                continue
            consts = dict(c)
            for name, side_u, side_l in (("mu_bar", "mu_U", "mu_L"),
                                         ("sup_lambda_max_Jhat_invT_Kv_Jhat_inv", "lam_U",
                                          "lam_L"), ("eta", "eta_U", "eta_L"),
                                         ("p", "p_U", "p_L")):
                consts[name] = ConstantBound(_at(cst[side_u].hi, self.grid.shape, idx),
                                             _at(cst[side_l].lo, self.grid.shape, idx), None,
                                             "map", True)
            res = condition_34(cfg, consts)
            for r in res:
                lab = r.equation
                self.statuses[lab][idx] = r.status.value
                if r.margin is not None:
                    self.margins[lab][idx] = r.margin
            done += 1
        self.notes.append(f"(34) with full gain matrices: {done} points decided by the "
                          f"certificate's condition_34 (Lemma A1 on R in ball arithmetic); "
                          f"{max(0, len(und) - done)} left INCONCLUSIVE.")

    # -- (33) -----------------------------------------------------------------------------------
    def _condition_33(self, cst) -> None:
        if self.reuse("(33)"):
            self.notes.append("(33) does not vary over this map: the certificate's result.")
            return
        cfg = self.cfg
        s = cfg.shaping("s")
        if cfg.verify.T_s_set == "decoupled" and s["shape"] == "saturation":
            self._affine_33(cst)
        else:
            self._generic_33(cst)

    def _affine_33(self, cst) -> None:
        ctx, basis, shape = self.ctx, self.basis, self.grid.shape
        key = ("affine33", basis.K_hat["K_p"].tobytes(), basis.K_hat["K_v"].tobytes(),
               basis.v_hat["rho"].tobytes())
        if key not in ctx.cache:
            ctx.cache[key] = _Affine33(ctx, self.executor, basis.K_hat["K_p"],
                                       basis.K_hat["K_v"], basis.v_hat["rho"])
        aff: _Affine33 = ctx.cache[key]
        a, b, r = self.full("K_p"), self.full("K_v"), self.full("rho")
        al = self.full("alpha")
        beta = _Iv.wide(al).sq() * _Iv.wide(r)             # α²r
        t_iv = beta / _Iv.wide(b)
        t = np.broadcast_to(t_iv.hi, shape)   # where φ is bounded below (φ non-increasing)
        tpos = t[np.isfinite(t) & (t > 0)]
        if tpos.size:
            ts = np.geomspace(tpos.min(), tpos.max(), 12) if tpos.max() > tpos.min() else \
                tpos[:1]
            combos = []
            if not aff.scalar:
                for ai, bi in itertools.product(np.quantile(a, [0.1, 0.5, 0.9]),
                                                np.quantile(b, [0.1, 0.5, 0.9])):
                    combos.append((ai, bi, float(np.nanmedian(cst["mu_U"].hi)),
                                   float(np.median(tpos))))
            aff.add_sample_witnesses(np.r_[0.0, ts], combos)
        mu_U, mu_L = cst["mu_U"], cst["mu_L"]
        rr = _Iv.wide(r)
        a_iv, b_iv = _Iv.wide(a), _Iv.wide(b)
        Z, W, _ = aff.samples()
        w_max = float(np.max(np.abs(W))) if W.size else 0.0
        scale = (rr * (a_iv * float(np.max(np.abs(aff.P))) + b_iv * w_max + mu_U)).hi

        def evaluate():
            lo, up = aff.bounds(a_iv, b_iv, mu_U, mu_L, t_iv)
            m_lo = np.array(np.broadcast_to((rr * _Iv(lo)).lo, shape))
            m_up = np.broadcast_to((rr * _Iv(up)).hi, shape)
            holds = np.array(m_lo > MARGIN_FLOOR * np.maximum(1.0, scale))
            return m_lo, np.broadcast_to(holds, shape).copy(), np.array(m_up < 0)

        m_lo, holds, fails = evaluate()
        cheap = (int(holds.sum()), int(fails.sum()))
        runs_before = aff.runs
        budget = self.budget
        # refinement: branch and bound of φ at the t of undecided points
        while budget > 0:
            und = ~holds & ~fails
            if not und.any():
                break
            cand = np.unique(t[und])
            cand = cand[np.isfinite(cand)]
            cand = np.array([x for x in cand if float(x) not in aff.points])
            if cand.size == 0:
                break
            k = min(budget, max(1, self.executor.workers))
            pick = _spread_picks(cand, np.array(sorted(aff.points)), k)
            self.say(0.5, f"(33): branch and bound of φ at {len(pick)} value(s) of t")
            aff.add_phi(pick)
            budget -= len(pick)
            m_lo, holds, fails = evaluate()
        refined = aff.runs - runs_before
        exact_pts = 0
        if budget > 0 and not aff.scalar:
            und = np.argwhere(~holds & ~fails)
            if und.size:
                exact_pts = self._exact_33_points(aff, und[:budget], cst, a, b, r, al,
                                                  holds, fails, m_lo, scale)
        self.set("(33)", holds, fails, m_lo, scale=scale)
        n_und = int((~holds & ~fails).sum())
        form = ("exact when K̂_p = I and ρ̂ = 1 (here: yes)" if aff.scalar else
                "a sufficient split (Weyl) since aP̂ − μ̄T̂ is not a multiple of I")
        self.notes.append(
            f"(33) (saturation, decoupled T_s): inf_Ω λ_min(Q) ≥ r[λ_min(aP̂ − μ̄T̂) + "
            f"b·φ(α²r/b)], {form}; φ bounded below by φ(0) ≥ "
            f"{aff.points.get(0.0, float('nan')):.6g}, sup λ_max(Ĝ) ≤ {aff.g_up.hi:.6g} "
            f"(Weyl) and branch-and-bound values of φ at {len(aff.points) - 1} t (chords, "
            f"φ concave); above by {len(aff.witnesses)} witness pairs (q, v) in Ω. Cheap tests "
            f"decided {cheap[0]} HOLDS and {cheap[1]} FAILS of {holds.size} points; "
            f"{refined} branch-and-bound run(s) of φ"
            + (f" and {exact_pts} exact point run(s)" if exact_pts else "")
            + f" this map; {n_und} point(s) left INCONCLUSIVE.")

    def _exact_33_points(self, aff, idxs, cst, a, b, r, al, holds, fails, m_lo,
                         scale) -> int:
        """Branch and bound of Q itself at single points (non-scalar K̂_p or ρ̂): HOLDS with
        the rigorous μ̄ and the largest α²r of the point; FAILS when, at the branch and
        bound's witness, a Rayleigh quotient with the attained μ̄ and the smallest α²r is
        proved negative."""
        shape = self.grid.shape
        payloads, keys = [], []
        for idx in idxs:
            idx = tuple(idx)
            beta = _Iv.wide(float(al[idx])).sq() * _Iv.wide(float(r[idx]))
            payloads.append((aff.key_p, aff.key_v, aff.key_r, float(a[idx]), float(b[idx]),
                             _at(cst["mu_U"].hi, shape, idx), float(beta.hi)))
            keys.append((idx, beta))
        res = self.ctx.run(self.executor, "exact33", payloads)
        for (idx, beta), rr_, pay in zip(keys, res, payloads):
            rr = _Iv.wide(float(r[idx]))
            if rr_.bound is not None:
                lo = float((rr * _Iv(rr_.bound)).lo)
                if lo > MARGIN_FLOOR * max(1.0, float(np.broadcast_to(scale, shape)[idx])):
                    holds[idx] = True
                    m_lo[idx] = max(m_lo[idx], lo)
                    continue
            if rr_.witness is None:
                continue
            z = np.asarray(rr_.witness)
            mu_lo = _at(cst["mu_L"].lo, shape, idx)
            W, G = aff.shape.values(z[None, :])
            M = pay[3] * aff.P + pay[4] * W[0] - mu_lo * np.diag(aff.rho) - beta.lo * G[0]
            if not np.all(np.isfinite(M)):
                continue
            v = np.linalg.eigh(M)[1][:, 0]
            cP, cT, cW, cG = aff._coefficients(z, v)
            a_iv, b_iv = _Iv.wide(pay[3]), _Iv.wide(pay[4])
            up = (a_iv * cP - cT * mu_lo + b_iv * cW - beta * cG).hi
            if float(up) < 0:
                fails[idx] = True
        return len(keys)

    def _generic_33(self, cst) -> None:
        """Other readings of (33): the certificate's condition_33 per distinct point (within
        the budget); INCONCLUSIVE beyond it."""
        shape = self.grid.shape
        holds = np.zeros(shape, bool)
        margin = np.full(shape, np.nan)
        cfg = self.cfg
        swept33 = [k for k in self.grid.swept if k in _DEPENDS["(33)"]]
        s = cfg.shaping("s")
        if cfg.verify.T_s_set == "decoupled" and s["shape"] != "saturation":
            res = condition_33(cfg, self.ctx.model, self.ctx.quantities, self.ctx.region,
                               self.ctx.q_e, self.ctx.constants["mu_bar"])
            self.statuses["(33)"], self.margins["(33)"] = _broadcast_result(res, shape)
            self.notes.append(f"(33): {res.detail}")
            return
        flat = {k: self.full(k).ravel() for k in swept33}
        combos = sorted({tuple(flat[k][i] for k in swept33) for i in range(holds.size)})
        chosen = combos[: self.budget] if swept33 else [()]
        payloads = []
        for combo in chosen:
            vals = dict(zip(swept33, combo))
            i = next(i for i in range(holds.size)
                     if all(flat[k][i] == vals[k] for k in swept33)) if swept33 else 0
            idx = np.unravel_index(i, shape)
            mu = ConstantBound(_at(cst["mu_U"].hi, shape, idx), _at(cst["mu_L"].lo, shape, idx),
                               None, "map", True)
            try:
                payloads.append((config_at(cfg, **vals) if vals else cfg, mu))
            except ConfigError:  # an invalid point (see (22)) stays INCONCLUSIVE
                payloads.append(None)
        todo = [pl for pl in payloads if pl is not None]
        done = iter(self.ctx.run(self.executor, "cond33", todo) if todo else [])
        results = [next(done) if pl is not None else None for pl in payloads]
        st = np.full(shape, Status.INCONCLUSIVE.value, dtype=_STATUS_DTYPE)
        for combo, res in zip(chosen, results):
            if res is None:
                continue
            mask = np.ones(shape, bool)
            for k, v in zip(swept33, combo):
                mask &= self.full(k) == v
            st[mask] = res.status.value
            margin[mask] = np.nan if res.margin is None else res.margin
        self.statuses["(33)"], self.margins["(33)"] = st, margin
        self.notes.append(f"(33) ({cfg.verify.T_s_set} T_s, {s['shape']}): the certificate's "
                          f"condition_33 at {len(chosen)} of {len(combos)} distinct points "
                          f"(exact_budget); the rest INCONCLUSIVE.")

    # -- the result ------------------------------------------------------------------------------
    def _result(self, p_max) -> MapResult:
        shape = self.grid.shape
        labels = [lab for lab in self.labels if lab in self.statuses]
        scores = []
        for lab in labels:
            st = self.statuses[lab]
            r = np.where(st == Status.FAILS.value, 0.0,
                         np.where(st == Status.INCONCLUSIVE.value, 1.0, 2.0))
            m = self.margins[lab]
            sc = self.scales.get(lab)
            with np.errstate(invalid="ignore", divide="ignore"):
                nm = m / np.abs(sc) if sc is not None else m
            nm = np.where(np.isfinite(nm), np.tanh(nm), 0.0)
            if lab == _ASSUMPTION:  # binding only when it does not hold
                nm = np.ones(shape)
            scores.append(4 * r + nm)
        S = np.stack(scores)
        k = np.argmin(S, axis=0)
        binding = np.array(labels, dtype="<U32")[k]
        certified = np.all(np.stack([self.statuses[lab] == Status.HOLDS.value
                                     for lab in labels]), axis=0)
        spec, basis = self.spec, self.basis
        cfg_p = None
        if self.ctx.ready:
            cfg_p = self.ctx.p_config.upper
        elif self.cfg.estimate.p != "derive":
            cfg_p = float(self.cfg.estimate.p)

        def design(param):
            if param is None:
                return None
            if param in _GAINS:
                return basis.k0[param]
            if param == "alpha":
                return basis.alpha0
            if param == "p":
                return float("nan") if cfg_p is None else cfg_p
            return basis.v0[param]

        units = {spec.x.param: UNITS[spec.x.param]}
        if spec.y is not None:
            units[spec.y.param] = UNITS[spec.y.param]
        units.update({lab: _margin_unit(lab) for lab in labels if lab != _ASSUMPTION})
        if p_max is not None:
            units["p_max"] = UNITS["p"]
        notes = [f"Statuses follow the certificate's rules (HOLDS only with rigorous "
                 f"bounds; FAILS only when a condition fails with values attained in Ω). "
                 f"Gains are swept as K = k·K̂ (K̂ = K_config/λ_max), vectors as "
                 f"k·v/max(v). Binding: the failing, else undecided, else smallest "
                 f"relative margin. Assumption 1 does not vary over a map "
                 f"({self.ctx.assumption_status().value}). (28)/(48), (52)/(53), (32) and "
                 f"(34) (with K_v − αηI > 0) are decided at every point by their closed "
                 f"forms in interval arithmetic from the rigorous (HOLDS) and attained "
                 f"(FAILS) constants; conditions that do not vary over the map take the "
                 f"certificate's result when the context has one."]
        if p_max is not None:
            notes.append("p_max: the largest p for which (33) and (34) hold (closed-form root "
                         "of (34) per axis with the rigorous constants; NaN where (33) is not "
                         "proved or no p ≥ 0 works); the certified points also need the "
                         "p-independent conditions.")
        notes += self.notes
        return MapResult(
            name=spec.name, x_param=spec.x.param, x=np.array(spec.x.values),
            y_param=None if spec.y is None else spec.y.param,
            y=None if spec.y is None else np.array(spec.y.values),
            statuses={lab: self.statuses[lab] for lab in labels},
            margins={lab: self.margins[lab] for lab in labels},
            binding=binding.reshape(shape), certified=certified.reshape(shape),
            p_max=None if p_max is None else np.asarray(p_max, dtype=float).reshape(shape),
            design_point=(float(design(spec.x.param)),
                          None if spec.y is None else float(design(spec.y.param))),
            config_p=cfg_p, units=units, notes=" ".join(notes))


def _margin_unit(label: str) -> str:
    return {"(28)": "units of s_I", "(48)/(49)": "units of s_I", "(48)/(50)": "units of s_I",
            "(32)": "m/rad", "(33)": "λ_min, units of K_p ρ", _LABEL_34A: "N·m·s/rad",
            "(34)": "N·m·s/rad (λ_min(R)/2, (42))", "(52)": "N·m", "(53)": "N·m",
            "(22)": "1"}.get(label, "")


# --- public entry points --------------------------------------------------------------------
def feasibility_map(context: MapContext, spec: MapSpec, *, executor: Executor | None = None,
                    exact_budget: int = DEFAULT_EXACT_BUDGET,
                    progress: Progress | None = None) -> MapResult:
    """The conditions of Theorem 1 and Section 2.3 over the grid of ``spec``.

    Parameters
    ----------
    context : MapContext
        The configuration with its gain-independent constants (built once, reused by every
        map of the configuration; per-value constants are cached in it).
    spec : MapSpec
        The axes.
    executor : Executor, optional
        Where the per-value branch-and-bound runs go (μ̄ per ε, φ of (33), exact points);
        in this process by default.
    exact_budget : int
        Branch-and-bound runs this map may spend on points of (33) the cheap tests leave
        undecided (0: cheap tests only).
    progress : callable (fraction, message), optional

    Returns
    -------
    MapResult
    """
    if not isinstance(context, MapContext):
        raise TypeError(f"feasibility_map: context must be a MapContext, got "
                        f"{type(context).__name__}")
    if not isinstance(spec, MapSpec):
        raise TypeError(f"feasibility_map: spec must be a MapSpec, got {type(spec).__name__}")
    if int(exact_budget) < 0:
        raise ValueError("feasibility_map: exact_budget must be >= 0")
    return _Evaluation(context, spec, executor or SerialExecutor(), exact_budget,
                       progress).run()


def default_map_specs(config: Config, resolution: int | None = None) -> list[MapSpec]:
    """The two maps of every configuration (log-spaced axes over ``config.maps``):
    (1) the largest certifiable p over (K_p, K_v); (2) (28)/(48) and the actuator margin
    (52)/(53) over (K_I, ε_I), Section 2.3's tuning band."""
    m = config.maps
    n = int(resolution or m.resolution)
    return [
        MapSpec("largest certifiable p over (K_p, K_v)",
                MapAxis.log("K_p", *m.K_p_range, n), MapAxis.log("K_v", *m.K_v_range, n)),
        MapSpec("integral bound and actuator margin over (K_I, ε_I)",
                MapAxis.log("K_I", *m.K_I_range, n), MapAxis.log("eps_I", *m.eps_I_range, n)),
    ]


def default_maps(context: MapContext, *, executor: Executor | None = None,
                 resolution: int | None = None, exact_budget: int = DEFAULT_EXACT_BUDGET,
                 progress: Progress | None = None) -> list[MapResult]:
    """:func:`feasibility_map` of each of :func:`default_map_specs`."""
    specs = default_map_specs(context.config, resolution)
    out = []
    for k, spec in enumerate(specs):
        sub = (lambda f, msg, k=k, spec=spec: progress((k + f) / len(specs),
                                                       f"{spec.name}: {msg}")) \
            if progress else None
        out.append(feasibility_map(context, spec, executor=executor, exact_budget=exact_budget,
                                   progress=sub))
    return out


# --- data out (no file I/O: bytes, strings, dicts) ----------------------------------------------
_SLUGS = {"(28)": "28", "(48)/(49)": "48_49", "(48)/(50)": "48_50", "(32)": "32",
          "(33)": "33", _LABEL_34A: "34_damping", "(34)": "34", "(52)": "52", "(53)": "53",
          "(22)": "22", _ASSUMPTION: "assumption_1"}


def _slug(label: str) -> str:
    return _SLUGS.get(label) or "".join(ch if ch.isalnum() else "_" for ch in label).strip("_")


def map_to_npz(result: MapResult) -> bytes:
    """The map as a compressed NPZ (no pickled objects): ``x``, ``y``, ``certified``,
    ``binding``, ``p_max``, ``status_<slug>``, ``margin_<slug>``, ``labels`` (the equation
    label of each slug), ``meta`` (a JSON string: names, units, design point, notes)."""
    arrays = {"x": np.asarray(result.x, float), "certified": result.certified,
              "binding": np.asarray(result.binding, dtype="<U32")}
    if result.y is not None:
        arrays["y"] = np.asarray(result.y, float)
    if result.p_max is not None:
        arrays["p_max"] = np.asarray(result.p_max, float)
    labels = list(result.statuses)
    for lab in labels:
        arrays[f"status_{_slug(lab)}"] = np.asarray(result.statuses[lab], dtype=_STATUS_DTYPE)
        arrays[f"margin_{_slug(lab)}"] = np.asarray(result.margins[lab], float)
    arrays["labels"] = np.array([[_slug(lab), lab] for lab in labels], dtype="<U64")
    arrays["meta"] = np.array(json.dumps(_meta(result), ensure_ascii=False, allow_nan=False))
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def map_to_csv(result: MapResult) -> str:
    """One row per grid point: the axis values, ``certified``, ``binding``, ``p_max`` and the
    status and margin of every condition (empty cells for NaN)."""
    shape = result.certified.shape
    if result.y is None:
        cols = {result.x_param: np.asarray(result.x, float)}
    else:
        X, Y = np.meshgrid(result.x, result.y)
        cols = {result.x_param: X.ravel(), result.y_param: Y.ravel()}
    header = list(cols) + ["certified", "binding"] + (["p_max"] if result.p_max is not None
                                                     else [])
    labels = list(result.statuses)
    for lab in labels:
        header += [f"status {lab}", f"margin {lab}"]
    flat = {lab: (result.statuses[lab].ravel(), result.margins[lab].ravel()) for lab in labels}
    cert, bind = result.certified.ravel(), result.binding.ravel()
    pm = None if result.p_max is None else result.p_max.ravel()

    def num(v: float) -> str:
        return "" if not math.isfinite(v) else repr(float(v))

    def quote(s: str) -> str:
        return f'"{s}"' if ("," in s or '"' in s) else s

    lines = [",".join(quote(h) for h in header)]
    for i in range(int(np.prod(shape))):
        row = [num(v[i]) for v in cols.values()] + [str(bool(cert[i])).lower(), quote(bind[i])]
        if pm is not None:
            row.append(num(pm[i]))
        for lab in labels:
            row += [flat[lab][0][i], num(flat[lab][1][i])]
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def _meta(result: MapResult) -> dict:
    return jsonable({"name": result.name, "x_param": result.x_param,
                     "y_param": result.y_param, "design_point": list(result.design_point),
                     "config_p": result.config_p, "units": result.units,
                     "labels": list(result.statuses), "notes": result.notes})


def map_summary(result: MapResult) -> dict:
    """A JSON-ready summary: axes, counts of each status per condition, the certified
    fraction, the range of p_max, and the values at the grid point nearest the design
    point."""
    shape = result.certified.shape
    counts = {lab: {s.value: int(np.sum(st == s.value)) for s in Status}
              for lab, st in result.statuses.items()}
    out = _meta(result)
    out.update({
        "x": {"min": float(result.x[0]), "max": float(result.x[-1]), "n": int(len(result.x))},
        "y": None if result.y is None else {"min": float(result.y[0]),
                                            "max": float(result.y[-1]),
                                            "n": int(len(result.y))},
        "points": int(np.prod(shape)), "certified_points": int(result.certified.sum()),
        "certified_fraction": float(result.certified.mean()) if result.certified.size else 0.0,
        "status_counts": counts,
        "binding_counts": {str(k): int(v) for k, v in zip(*np.unique(result.binding,
                                                                    return_counts=True))},
    })
    if result.p_max is not None:
        finite = result.p_max[np.isfinite(result.p_max)]
        out["p_max"] = {"min": float(finite.min()) if finite.size else None,
                        "max": float(finite.max()) if finite.size else None,
                        "defined_points": int(finite.size)}
    dx, dy = result.design_point
    if dx is not None and math.isfinite(dx):
        ix = int(np.argmin(np.abs(np.log(result.x) - math.log(dx)))) if dx > 0 else 0
        idx: tuple = (ix,)
        near = {result.x_param: float(result.x[ix])}
        if result.y is not None and dy is not None and math.isfinite(dy) and dy > 0:
            iy = int(np.argmin(np.abs(np.log(result.y) - math.log(dy))))
            idx = (iy, ix)
            near[result.y_param] = float(result.y[iy])
        if len(idx) == len(shape):
            out["nearest_design_point"] = {
                "values": near, "certified": bool(result.certified[idx]),
                "binding": str(result.binding[idx]),
                "statuses": {lab: str(st[idx]) for lab, st in result.statuses.items()},
                "p_max": None if result.p_max is None else float(result.p_max[idx])}
    return jsonable(out)
