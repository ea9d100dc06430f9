"""Feasibility maps: Theorem 1's conditions and Section 2.3's tuning conditions over grids
of p, the gains and the shaping parameters.

A map sweeps one or two of :data:`~.map_result.MAP_PARAMETERS` (see :mod:`.axes`). For every
grid point it holds the status of every condition of the certificate (same ids, same
formulas — :mod:`rnpid_verify.theorem1` — and the same soundness rules: HOLDS only with
rigorous bounds, FAILS only when the condition fails with values attained in Ω), its margin
(in the certificate's units), the binding condition and, when p is not an axis, the largest
certifiable p.

How each condition is decided at a grid point (the ``notes`` of a result repeat this with
the counts of the points each test decided):

* Constants that do not depend on the swept parameters are computed once per
  configuration (:class:`MapContext`); those that do are recomputed per distinct value and
  cached: μ̄ per ε of s (branch and bound), scaled exactly as 1/ρ with the ρ scale (s is
  linear in ρ); λ̄ = sup λ_max(Ĵ⁻ᵀK_vĴ⁻¹) = k_v·λ̄(K̂_v); η from its parts
  (:func:`~rnpid_verify.theorem1.eta_affine_in_p`: affine in p, linear in ρ̄, affine in ε̄).
* (28)/(48) and (52)/(53): the certificate's quantities at q_e
  (:func:`~rnpid_verify.verify.conditions.integral_levels`,
  :func:`~rnpid_verify.theorem1.torque_matrix_52`) for K̂_I, scaled: s′_I ∝ 1/k_I, the
  integral torque ∝ k_I·ε_I.
* (34) and K_v − αηI > 0: for diagonal gains R of (42) splits into 2×2 blocks per axis
  (:func:`~rnpid_verify.theorem1.r42_axis_margin`); for full gains a sufficient reduction
  (λ_min of K̂) and a necessary test (Rayleigh quotients), the certificate's own
  ``condition_34`` where they disagree.
* The largest certifiable p: :func:`~rnpid_verify.theorem1.largest_p_34` per axis, with the
  rigorous constants.
* (33): :mod:`.refine33` for saturation with ``T_s_set = "decoupled"``; other readings call
  the certificate's ``condition_33`` per distinct point (within ``exact_budget``).

Every per-point formula is evaluated in :class:`~rnpid_verify.verify.interval.Interval`
arithmetic (outward rounding), so float rounding never turns an undecided point into a
decided one.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from flint import arb

from .. import theorem1 as t1
from ..certificate import (
    AssumptionResult,
    ConditionResult,
    ConstantBound,
    ModelCheck,
    Status,
)
from ..config import SHAPE_M_FACTOR, Config
from ..derivations.model import ArmModel, exact
from ..derivations.quantities import Quantities
from ..errors import ConfigError
from ..scaleout import Executor, SerialExecutor, config_key, process_cache, seed_process_cache
from ..verify.boxes import Region
from ..verify.branch_and_bound import inf_lambda_min, sup_lambda_max
from ..verify.conditions import (
    actuator_margin,
    at_equilibrium,
    ball,
    ball_matrix,
    condition_33,
    condition_34,
    integral_levels,
    kv_factor_33,
)
from ..verify.enclosure import SymmetricMatrixFunction
from ..verify.interval import Interval
from ..verify.rigorous_linalg import lambda_max_upper, lambda_min_lower
from ..verify.tolerances import MARGIN_FLOOR
from .axes import (
    ASSUMPTION,
    CHECK_22,
    UNITS,
    Basis,
    MapAxis,
    MapSpec,
    basis,
    config_at,
    depends,
    label,
    map_ids,
)
from .export import CSV_CHUNK_POINTS
from .map_result import MapResult, StatusCode
from .refine33 import Affine33, Shape33, ball_rows, exact_matrix, rayleigh, spread_picks

__all__ = ["MapContext", "BBAnswer", "feasibility_map", "default_map_specs", "default_maps",
           "map_ranges", "map_memory_bytes", "DEFAULT_EXACT_BUDGET", "DEFAULT_TILE_POINTS"]

Progress = Callable[[float, str], None]

# Default number of branch-and-bound runs a map may spend on points of (33) that the cheap
# tests leave undecided (each run is a few seconds for a two-link arm).
DEFAULT_EXACT_BUDGET = 2
# Cap on the points of a full-matrix map decided one by one by the certificate's
# condition_34 (about a millisecond each).
_FULL_34_BUDGET = 5000
# Grid points evaluated at once. The interval arithmetic of a tile takes 0.5-0.8 kB a point
# in temporaries (measured, see map_memory_bytes), so a tile stays near 50 MB; at this size
# NumPy's per-call overhead is still negligible (and 16 k to 256 k points run as fast).
DEFAULT_TILE_POINTS = 65_536
_DAMPING, _R34 = "34_damping", "34"


# --- the per-process state of the heavy per-value computations -----------------------------
@dataclass(frozen=True)
class BBAnswer:
    """A branch-and-bound answer shipped back from a task: rigorous bound, attained value,
    witness."""

    bound: float | None
    attained: float | None
    witness: tuple[float, ...] | None
    message: str = ""


class WorkerState:
    """What a task needs to compute per-value constants of one configuration: the model,
    its quantities, Ω and q_e (rebuilt once per process, see :func:`_worker_state`)."""

    def __init__(self, config: Config, model: ArmModel, quantities: Quantities,
                 region: Region, q_e: np.ndarray | None):
        self.config, self.model, self.quantities, self.region = config, model, quantities, region
        self.q_e = None if q_e is None else np.asarray(q_e, dtype=float)
        self._shapes: dict = {}
        self._q33: dict = {}
        v = config.verify
        self.bb = dict(rel_tol=v.relative_tolerance, box_budget=v.box_budget,
                       samples=max(256, 64 * v.multistart), seed=config.simulation.seed)

    @classmethod
    def build(cls, config: Config) -> WorkerState:
        from ..derivations.model import build_model
        from ..derivations.quantities import bound_quantities
        from ..verify.assumptions import find_equilibrium
        from ..verify.workspace import workspace_region

        model = build_model(config)
        quantities = bound_quantities(model)
        region = workspace_region(config, model, quantities)
        eq = find_equilibrium(model, region, config.task.x_d, config.verify.box_budget)
        ok = math.isfinite(eq.radius) and eq.balls
        return cls(config, model, quantities, region, eq.center if ok else None)

    def engine(self, cfg: Config):
        from ..verify.constants import ConstantsEngine

        return ConstantsEngine(cfg, self.model, self.quantities, self.region, self.q_e)

    def shape(self, K_v_hat: tuple, rho_hat: tuple) -> Shape33:
        key = (K_v_hat, rho_hat)
        if key not in self._shapes:
            self._shapes[key] = Shape33(self.quantities, self.model.q, np.array(K_v_hat),
                                        np.array(rho_hat))
        return self._shapes[key]

    def mu_bar(self, eps: tuple) -> ConstantBound:
        return self.engine(_with_s(self.config, eps=eps)).mu_bar()

    def lam_bar(self, K_v: tuple) -> ConstantBound:
        return self.engine(_with_gain(self.config, "K_v", K_v)
                           ).sup_lambda_max_Jhat_invT_Kv_Jhat_inv()

    def g_sup(self, K_v: tuple, rho: tuple) -> BBAnswer:
        res = sup_lambda_max(self.shape(K_v, rho).G_fn, self.region, **self.bb)
        return BBAnswer(res.upper, float(res.lower), _tuple(res.witness), res.message)

    def phi(self, K_v: tuple, rho: tuple, t: float) -> BBAnswer:
        res = inf_lambda_min(self.shape(K_v, rho).W_minus(t), self.region, **self.bb)
        return BBAnswer(res.lower, float(res.upper), _tuple(res.witness), res.message)

    def exact33(self, K_p: tuple, K_v: tuple, rho: tuple, a: float, b: float, mu: float,
                beta: float) -> BBAnswer:
        """inf_Ω λ_min of aP̂ + bŴ − μ̄T̂ − βĜ (β = α²r) at one point."""
        key = (K_p, K_v, rho)
        if key not in self._q33:   # a, b, μ̄ and β stay symbols of one compiled Q
            sh = self.shape(K_v, rho)
            T = sp.diag(*[exact(x) for x in rho])
            P, _, _, _ = t1.q33_parts(exact_matrix(np.array(K_p)), sp.zeros(T.rows), T,
                                      sp.zeros(T.rows))
            self._q33[key] = t1.q33_combine(_A * P, _B * sh.W, T, sh.G, _MU, _BETA)
        values = {_A: a, _B: b, _MU: mu, _BETA: beta}
        res = inf_lambda_min(SymmetricMatrixFunction(self._q33[key], self.model.q, values),
                             self.region, **self.bb)
        return BBAnswer(res.lower, float(res.upper), _tuple(res.witness), res.message)

    def cond33(self, cfg: Config, mu: ConstantBound) -> ConditionResult:
        return condition_33(cfg, self.model, self.quantities, self.region, self.q_e, mu)


_TASKS = ("mu_bar", "lam_bar", "g_sup", "phi", "exact33", "cond33")
# The scalars of (33) at one map point (aP̂ + bŴ − μ̄T̂ − βĜ), parameters of its compiled Q.
_A, _B, _MU, _BETA = sp.symbols("a_33 b_33 mu_33 beta_33", real=True)


def _tuple(w) -> tuple[float, ...] | None:
    return None if w is None else tuple(float(x) for x in np.asarray(w).ravel())


def _worker_state(config: Config) -> WorkerState:
    return process_cache(("rnpid-map-state", config_key(config)),
                         lambda: WorkerState.build(config))


def _map_task(config: Config, kind: str, payload: tuple):
    """A task of a map sweep (top level, picklable): one per-value constant of ``config``."""
    if kind not in _TASKS:
        raise ValueError(f"unknown map task {kind!r}")
    return getattr(_worker_state(config), kind)(*payload)


def _with_s(config: Config, **update) -> Config:
    ctrl = config.controller
    return config.model_copy(update={"controller": ctrl.model_copy(
        update={"s": ctrl.s.model_copy(update=update)})})


def _with_gain(config: Config, name: str, K) -> Config:
    K = tuple(tuple(float(x) for x in row) for row in np.asarray(K, dtype=float))
    ctrl = config.controller
    return config.model_copy(update={"controller": ctrl.model_copy(update={name: K})})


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
        seed_process_cache(("rnpid-map-state", config_key(self.config)),
                           WorkerState(self.config, self.model, self.quantities, self.region,
                                       self.q_e))

    # -- construction -----------------------------------------------------------------
    @classmethod
    def build(cls, config: Config, model: ArmModel | None = None,
              checks: Sequence[ModelCheck] | None = None,
              progress: Progress | None = None) -> MapContext:
        from ..derivations.checks import model_checks
        from ..derivations.model import build_model
        from ..derivations.quantities import bound_quantities
        from ..verify.certify import assumption_1, model_properties
        from ..verify.constants import ConstantsEngine
        from ..verify.workspace import workspace_region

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
        """Reuse a :class:`~rnpid_verify.verify.certify.Verification` of ``config`` (its
        constants, q_e, Assumption 1 and, for the conditions a map does not vary, its
        conditions)."""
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
    def basis(self) -> Basis:
        if "basis" not in self.cache:
            self.cache["basis"] = basis(self.config)
        return self.cache["basis"]

    def engine(self):
        if "engine" not in self.cache:
            from ..verify.constants import ConstantsEngine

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

    def g_hat_sup(self) -> list[float | None] | None:
        """sup_Ω |ĝ_i| per joint for (53) (None unless the law compensates gravity)."""
        if self.config.controller.law != "rnpid_gravity":
            return None
        eng = self.engine()
        if getattr(eng, "g_hat_per_joint", None) is None:
            eng.sup_abs_g_hat()
        return list(eng.g_hat_per_joint)

    def condition(self, condition_id: str) -> ConditionResult | None:
        return next((c for c in self.conditions if c.id == condition_id), None)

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
def _status_codes(holds: np.ndarray, fails: np.ndarray) -> np.ndarray:
    out = np.full(np.shape(holds), StatusCode.INCONCLUSIVE, dtype=np.int8)
    both = holds & fails  # cannot happen when the bounds are sound; stay silent if it does
    out[fails & ~both] = StatusCode.FAILS
    out[holds & ~both] = StatusCode.HOLDS
    return out


def _code(status: Status) -> StatusCode:
    return StatusCode[status.name]


def _at(x, shape, idx) -> float:
    """Element ``idx`` of an array that broadcasts to ``shape``."""
    return float(np.broadcast_to(np.asarray(x, dtype=float), shape)[idx])


def _const(c: ConstantBound, side: str) -> Interval:
    """The rigorous upper bound (``side="upper"``) or the attained value of a constant as a
    point interval; NaN when it is missing."""
    v = getattr(c, side)
    return Interval(np.nan if v is None or not math.isfinite(v) else float(v))


@dataclass(frozen=True)
class _Tile:
    """A block of the grid evaluated at once: ``index`` (slices) locates it in the map's
    arrays; ``values`` holds each parameter over it (swept ones as axis values shaped to
    broadcast, the others as the configuration's value, p as None when it is not swept)."""

    index: tuple[slice, ...]
    shape: tuple[int, ...]
    values: dict

    def full(self, name: str) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.values[name], dtype=float), self.shape)


@dataclass(frozen=True)
class _Grid:
    """The grid of a map: ``axes`` holds each swept parameter's array axis and values (x is
    the last axis), ``fixed`` every other parameter's value."""

    shape: tuple[int, ...]
    axes: dict
    fixed: dict
    swept: tuple[str, ...]

    def tile(self, index: tuple[slice, ...]) -> _Tile:
        shape = tuple(len(range(*s.indices(n))) for s, n in zip(index, self.shape))
        values = dict(self.fixed)
        for name, (dim, v) in self.axes.items():
            part = v[index[dim]]
            values[name] = part[:, None] if (dim == 0 and len(shape) == 2) else part
        return _Tile(index, shape, values)

    def point(self, idx: tuple[int, ...]) -> _Tile:
        """The one-point tile at ``idx`` (its values are those of the point in every tile)."""
        return self.tile(tuple(slice(int(i), int(i) + 1) for i in idx))

    def tiles(self, points: int) -> list[_Tile]:
        """Blocks of whole grid rows (of points for a slice) of at most ``points`` points
        (at least one row)."""
        per_row = self.shape[1] if len(self.shape) == 2 else 1
        step = max(1, int(points) // per_row)
        rest = (slice(None),) * (len(self.shape) - 1)
        return [self.tile((slice(s, s + step),) + rest) for s in range(0, self.shape[0], step)]


class _Evaluation:
    """One map: the per-point conditions evaluated tile by tile into compact arrays.

    What needs the whole grid is done around the tiles, never inside one: the per-value
    branch and bound (μ̄ per ε, φ of (33)) before them, the refinement of (33) within
    ``exact_budget`` between passes over them (undecided points gathered from every tile,
    so the values of t chosen do not depend on the tiling), and the exact points of (33)
    and (34) in grid order with one budget per map. Every per-point formula is elementwise,
    so a point's result does not depend on the tile it is evaluated in."""

    def __init__(self, ctx: MapContext, spec: MapSpec, executor: Executor, exact_budget: int,
                 tile_points: int, progress: Progress | None):
        self.ctx, self.spec, self.executor = ctx, spec, executor
        self.budget = int(exact_budget)
        self.tile_points = int(tile_points)
        self.say = progress or (lambda f, m: None)
        self.cfg = ctx.config
        self.basis = ctx.basis
        self.notes: list[str] = []
        self.grid = self._grid()
        self.tiles = self.grid.tiles(self.tile_points)
        self.ids = map_ids(self.cfg, self.grid.swept)
        # the map's arrays, allocated when a row is first set
        self.codes: dict[str, np.ndarray] = {}
        self.margins: dict[str, np.ndarray] = {}
        self.scales: dict[str, np.ndarray] = {}
        self.p_star: np.ndarray | None = None
        self.memo: dict = {}
        self.mu_by_eps = None
        self.full34 = dict(left=_FULL_34_BUDGET, done=0, undecided=0)

    # -- the grid ------------------------------------------------------------------------
    def _grid(self) -> _Grid:
        spec, b = self.spec, self.basis
        if spec.y is None:
            shape = (len(spec.x.values),)
            axes = {spec.x.param: (0, spec.x.values)}
        else:
            shape = (len(spec.y.values), len(spec.x.values))
            axes = {spec.x.param: (1, spec.x.values), spec.y.param: (0, spec.y.values)}
        fixed: dict = {}
        for name in UNITS:
            if name in axes:
                continue
            fixed[name] = None if name == "p" else b.design(name)
        swept = tuple(axes)
        if "eps_I" in swept and not math.isfinite(b.v0["eps_I"]):
            self.notes.append("ε_I is infinite in the configuration: the map sweeps a common "
                              "finite ε_I on every axis.")
        return _Grid(shape, axes, fixed, swept)

    def varies(self, row: str) -> bool:
        return bool(depends(row) & set(self.grid.swept))

    def _arrays(self, row: str) -> tuple[np.ndarray, np.ndarray]:
        if row not in self.codes:
            self.codes[row] = np.full(self.grid.shape, StatusCode.INCONCLUSIVE, np.int8)
            self.margins[row] = np.full(self.grid.shape, np.nan)
        return self.codes[row], self.margins[row]

    def store(self, tile: _Tile, row: str, codes, margin, scale=None) -> None:
        """A row's status codes, margins and (for the binding row) scale on a tile."""
        st, m = self._arrays(row)
        st[tile.index] = np.broadcast_to(codes, tile.shape)
        m[tile.index] = np.broadcast_to(np.asarray(margin, float), tile.shape)
        if scale is not None:
            if row not in self.scales:
                self.scales[row] = np.full(self.grid.shape, np.nan)
            self.scales[row][tile.index] = np.broadcast_to(np.asarray(scale, float),
                                                           tile.shape)

    def set(self, tile: _Tile, row, holds, fails, margin, scale=None) -> None:
        holds = np.broadcast_to(np.asarray(holds, bool), tile.shape)
        fails = np.broadcast_to(np.asarray(fails, bool), tile.shape)
        self.store(tile, row, _status_codes(holds, fails), margin, scale)

    def fill(self, tile: _Tile, row: str, res: ConditionResult) -> None:
        """A result that does not vary over the map, on a tile."""
        self.store(tile, row, _code(res.status), np.nan if res.margin is None
                   else float(res.margin))

    def reuse(self, tile: _Tile, row: str) -> bool:
        """A condition that the map does not vary: the certificate's own result."""
        if self.varies(row):
            return False
        res = self.ctx.condition(row)
        if res is None:
            return False
        self.fill(tile, row, res)
        return True

    def once(self, key: str, compute: Callable):
        """A value that does not vary over the map, computed once (on the first tile)."""
        if key not in self.memo:
            self.memo[key] = compute()
        return self.memo[key]

    # -- run ---------------------------------------------------------------------------------
    def run(self) -> MapResult:
        # Interval end points may overflow to ±inf or meet 0·inf: they then read as
        # "unknown" (the tests compare with > and <, which are False for NaN).
        with np.errstate(all="ignore"):
            return self._run()

    def _run(self) -> MapResult:
        ready = self.ctx.ready
        p_free = "p" not in self.grid.swept
        if not ready:
            self.notes.append("the workspace constants were not computed (Ĵ or J is not "
                              "proved nonsingular on Ω, or q_e is not isolated): every "
                              "condition is INCONCLUSIVE.")
        else:
            self.say(0.02, "constants per value")
            self._per_value_constants()
            self._prepare_33()
        if p_free:  # p* of (34) per point, then p_max where (33) holds
            self.p_star = np.full(self.grid.shape, np.nan)
        for k, tile in enumerate(self.tiles):
            self.say(0.3 + 0.2 * k / len(self.tiles),
                     "(28)/(48), (52)/(53), (32), (34), (33)" if len(self.tiles) == 1 else
                     f"grid rows {tile.index[0].start + 1}-"
                     f"{tile.index[0].start + tile.shape[0]} of {self.grid.shape[0]}")
            self._evaluate(tile)
        if ready:
            self._note_34_full()
            self.say(0.5, "(33)")
            self._finish_33()
        self.say(0.95, "binding conditions")
        return self._result()

    def _evaluate(self, tile: _Tile) -> None:
        """Every row on one tile (and p* of (34), for p_max)."""
        self.store(tile, ASSUMPTION, _code(self.ctx.assumption_status()), np.nan)
        if not self.ctx.ready:
            for row in self.ids:
                if row != ASSUMPTION:
                    self.set(tile, row, False, False, np.nan)
            return
        self._integral_conditions(tile)
        self._condition_22(tile)
        self._condition_32(tile)
        cst = self._constants(tile)
        p_star = self._condition_34(tile, cst)
        if self.p_star is not None:
            self.p_star[tile.index] = p_star
        self._condition_33(tile, cst)

    # -- (28)/(48), (52)/(53) -----------------------------------------------------------------
    def _integral_vectors(self):
        """|s′_I,i| for K̂_I per integral condition, and the integral torque per joint for
        K̂_I and ε̂_I (both scale: s′_I ∝ 1/k_I, the torque ∝ k_I·ε_I)."""
        ctx = self.ctx
        if "integral" in ctx.cache:
            return ctx.cache["integral"]
        cfg, model = self.cfg, ctx.model
        balls = ctx.equilibrium.balls
        K_hat = self.basis.K_hat["K_I"]
        levels = {sid: [Interval.ball(v).widen() for v in
                        integral_levels(cfg, model, balls, sid, K_I=K_hat)]
                  for sid in ("28", "48_49", "48_50") if sid in self.ids}
        J, _ = at_equilibrium(model, balls)
        A = t1.torque_matrix_52(J, ball_matrix(K_hat),
                                cfg.verify.actuator_margin_form == "worst_case")
        s_I = cfg.shaping("s_I")
        pi_hat = [t1.pi_54(ball(s_I["rho"][j]), ball(self.basis.v_hat["eps_I"][j]))
                  for j in range(cfg.n)]
        used = [Interval.ball(u).widen() for u in t1.integral_torque(A, pi_hat)]
        out = (levels, used, ctx.g_hat_sup())
        ctx.cache["integral"] = out
        return out

    def _integral_conditions(self, tile: _Tile) -> None:
        cfg, n = self.cfg, self.cfg.n
        rows = [r for r in self.ids if r in ("28", "48_49", "48_50", "52", "53")]
        todo = [r for r in rows if not self.reuse(tile, r)]
        if not todo:
            return
        levels, used, g_hat = self._integral_vectors()
        kI, eI = Interval.config(tile.full("K_I")), Interval.config(tile.full("eps_I"))
        s_I = cfg.shaping("s_I")
        eps_hat = self.basis.v_hat["eps_I"]
        inf_eps = not math.isfinite(self.basis.v0["eps_I"]) and "eps_I" not in self.grid.swept
        for row in todo:
            if row in ("28", "48_49", "48_50"):
                if inf_eps:
                    self.set(tile, row, True, False, np.nan)
                    continue
                margins, bounds = [], []
                for i in range(n):
                    bound = t1.integral_bound(Interval.config(s_I["m"][i]),
                                              Interval.config(eps_hat[i]) * eI)
                    margins.append(bound - levels[row][i] / kI)
                    bounds.append(bound.hi)
                m_lo = np.min(np.stack([m.lo for m in margins]), axis=0)
                m_hi = np.min(np.stack([m.hi for m in margins]), axis=0)
                bmax = np.max(np.stack(bounds), axis=0)
                holds = m_lo > MARGIN_FLOOR * np.maximum(1.0, bmax)
                self.set(tile, row, holds, m_hi < 0, m_lo, scale=bmax)
            else:
                tau = cfg.vector(cfg.controller.tau_max)
                delta = cfg.vector(cfg.verify.delta)
                if inf_eps:
                    self.fill(tile, row, self.once(f"actuator {row}", lambda: actuator_margin(
                        cfg, self.ctx.model, self.ctx.equilibrium.balls, g_hat_sup=g_hat)))
                    continue
                lo_parts, hi_parts = [], []
                for i in range(n):
                    torque = used[i] * kI * eI
                    gh = None if g_hat is None else Interval(
                        np.inf if g_hat[i] is None else g_hat[i])
                    lo_parts.append(t1.actuator_margin(Interval.config(tau[i]), torque,
                                                       Interval.config(delta[i]), gh).lo)
                    hi_parts.append(t1.actuator_margin(Interval.config(tau[i]), torque,
                                                       Interval.config(delta[i])).hi)
                m_lo = np.min(np.stack(lo_parts), axis=0)
                m_hi = np.min(np.stack(hi_parts), axis=0)
                holds = m_lo > MARGIN_FLOOR * float(np.max(tau))
                self.set(tile, row, holds, m_hi < 0, m_lo, scale=float(np.max(tau)))

    # -- (22), (32) --------------------------------------------------------------------------
    def _condition_22(self, tile: _Tile) -> None:
        if CHECK_22 not in self.ids:
            return
        cfg = self.cfg
        s = cfg.shaping("s")
        factor = SHAPE_M_FACTOR[s["shape"]]
        r, mm = tile.full("rho"), tile.full("m")
        rho_hat, m_hat = self.basis.v_hat["rho"], self.basis.v_hat["m"]
        if "m" not in self.grid.swept and cfg.controller.s.m is not None:
            m_hat, mm = s["m"] / max(s["m"]), np.full(tile.shape, max(s["m"]))
        margins = [(factor * r * rho_hat[i] - mm * m_hat[i]) for i in range(cfg.n)]
        margin = np.min(np.stack(margins), axis=0)
        top = factor * r * rho_hat.max()
        ok = margin >= -1e-12 * top
        self.set(tile, CHECK_22, ok, ~ok, margin, scale=top)

    def _condition_32(self, tile: _Tile) -> None:
        if "32" not in self.ids or self.reuse(tile, "32"):
            return
        derived = self.ctx.p_derived()
        p = tile.full("p") if "p" in self.grid.swept else np.full(tile.shape,
                                                                 float(self.cfg.estimate.p))
        up = np.nan if derived.upper is None else derived.upper
        lo = np.nan if derived.lower is None else derived.lower
        self.set(tile, "32", t1.margin_32(p, up) >= 0, t1.margin_32(p, lo) < 0,
                 t1.margin_32(p, up), scale=p)

    # -- per-point constants ------------------------------------------------------------------
    def _per_value_constants(self) -> None:
        """The branch-and-bound constants of the map's distinct values, before the tiles: μ̄
        per value of ε (the grid's values of ε are its axis values) and λ̄ of a
        non-scalar K̂_v."""
        ctx, cfg, b = self.ctx, self.cfg, self.basis
        c = ctx.constants
        if "eps" in self.grid.swept:
            uniq = np.unique(self.grid.axes["eps"][1])
            payloads = [(tuple(float(u * x) for x in b.v_hat["eps"]),) for u in uniq]
            base_eps = tuple(float(x) for x in cfg.shaping("s")["eps"])
            need = [p for p in payloads if p[0] != base_eps]
            got = dict(zip(need, ctx.run(self.executor, "mu_bar", need,
                                         lambda f, m: self.say(0.02 + 0.2 * f, m))))
            res = [c["mu_bar"] if p[0] == base_eps else got[p] for p in payloads]
            self.mu_by_eps = (uniq,
                              np.array([np.nan if m.upper is None else m.upper for m in res]),
                              np.array([np.nan if m.lower is None else m.lower for m in res]))
            self.notes.append(f"μ̄ by branch and bound for {len(uniq)} value(s) of ε "
                              f"({len(need)} new).")
        if b.structure["K_v"] != "scalar":
            (self.memo["lam_bar"],) = ctx.run(
                self.executor, "lam_bar",
                [(tuple(tuple(float(x) for x in row) for row in b.K_hat["K_v"]),)])

    def _mu(self, tile: _Tile) -> tuple[Interval, Interval]:
        """μ̄ (rigorous, attained) on a tile: the value of its ε, times r0/r (s is linear in
        ρ)."""
        c = self.ctx.constants
        shape = tile.shape
        r, e = tile.full("rho"), tile.full("eps")
        if self.mu_by_eps is not None:
            uniq, up, lo = self.mu_by_eps
            idx = np.searchsorted(uniq, e)
            mu_u, mu_l = up[idx], lo[idx]
        else:
            mu_u = np.full(shape, np.nan if c["mu_bar"].upper is None else c["mu_bar"].upper)
            mu_l = np.full(shape, np.nan if c["mu_bar"].lower is None else c["mu_bar"].lower)
        rr = Interval(self.basis.v0["rho"]) / Interval(r) if "rho" in self.grid.swept \
            else Interval(1.0)
        return Interval(mu_u) * rr, Interval(mu_l) * rr

    def _constants(self, tile: _Tile) -> dict:
        c, cfg, b = self.ctx.constants, self.cfg, self.basis
        r, e = tile.full("rho"), tile.full("eps")
        mu_U, mu_L = self._mu(tile)
        # λ̄ = k_v·λ̄(K̂_v)
        kv = tile.full("K_v")
        if b.structure["K_v"] == "scalar":
            lb = c["sup_lambda_max_Jhat_invT_Kv_Jhat_inv"]
            k0 = Interval.config(b.k0["K_v"])
            lam1_U = Interval((_const(lb, "upper") / k0).hi)
            lam1_L = Interval((_const(lb, "lower") / k0).lo)
        else:
            lb = self.memo["lam_bar"]
            lam1_U, lam1_L = _const(lb, "upper"), _const(lb, "lower")
        lam_U, lam_L = lam1_U * Interval.config(kv), lam1_L * Interval.config(kv)
        # p and η = η₀ + η₁p (theorem1), with ρ̄ = r, ε̄ = e
        if "p" in self.grid.swept:
            p_U = p_L = Interval(tile.full("p"))
        else:
            p_U, p_L = _const(c["p"], "upper"), _const(c["p"], "lower")
        sqrt_n = Interval.ball(arb(cfg.n).sqrt())
        rbar, ebar = Interval.config(r), Interval.config(e)

        def eta01(side):
            kc, ji, jt, jm = (_const(c[k], side) for k in (
                "k_c", "sup_norm_Jhat_inv", "sup_norm_Jhat_T", "sup_norm_Jhat_invT_M"))
            return t1.eta_affine_in_p(kc, ji, jt, jm, rbar, ebar, sqrt_n)

        e0_U, e1_U = eta01("upper")
        e0_L, e1_L = eta01("lower")
        return dict(mu_U=mu_U, mu_L=mu_L, lam_U=lam_U, lam_L=lam_L, p_U=p_U, p_L=p_L,
                    eta_U=e0_U + e1_U * p_U, eta_L=e0_L + e1_L * p_L, e0_U=e0_U, e1_U=e1_U)

    # -- (34) -----------------------------------------------------------------------------------
    def _gains(self, tile: _Tile, name: str, axes: int) -> list[Interval]:
        """Per-axis gain intervals k·K̂_ii (diagonal structure; with scalar K_p and K_v
        every axis is alike and one is computed)."""
        K_hat = self.basis.K_hat[name]
        k = Interval.config(tile.full(name))
        return [k * Interval.config(K_hat[i, i]) for i in range(axes)]

    def _condition_34(self, tile: _Tile, cst) -> np.ndarray:
        shape = tile.shape
        need = [row for row in (_DAMPING, _R34) if not self.reuse(tile, row)]
        al = Interval.config(tile.full("alpha"))
        a = tile.full("K_p")
        full = "full" in (self.basis.structure["K_p"], self.basis.structure["K_v"])
        if not full:
            alike = self.basis.structure["K_p"] == self.basis.structure["K_v"] == "scalar"
            axes = 1 if alike else self.cfg.n
            kp, kv = self._gains(tile, "K_p", axes), self._gains(tile, "K_v", axes)
            lamKp = Interval.maximum(kp)
        else:
            Kp_hat, Kv_hat = self.basis.K_hat["K_p"], self.basis.K_hat["K_v"]
            kpl = Interval.config(float(lambda_min_lower(ball_rows(Kp_hat)))).lo
            kvl = Interval.config(float(lambda_min_lower(ball_rows(Kv_hat)))).lo
            kpu = Interval.config(float(lambda_max_upper(ball_rows(Kp_hat)))).hi
            kp = [Interval.config(a) * Interval(kpl)]
            kv = [Interval.config(tile.full("K_v")) * Interval(kvl)]
            lamKp = Interval.config(a) * Interval(kpu)
        n_ax = len(kp)

        def blocks(side):
            mu, lam, p, eta = (cst[f"mu_{side}"], cst[f"lam_{side}"], cst[f"p_{side}"],
                               cst[f"eta_{side}"])
            c = t1.coupling_42(p, lamKp, al, lam, mu)
            Kd = [t1.damping_34(kv[i], al, eta, 1) for i in range(n_ax)]
            margin = [t1.r42_axis_margin(kv[i], kp[i], al, eta, mu, c) for i in range(n_ax)]
            S = [t1.schur_34(kp[i], mu, al, c, Kd[i].recip(), 1) for i in range(n_ax)]
            return Kd, c, margin, S

        Kd_U, c_U, lm_U, _ = blocks("U")
        Kd_L, _, _, S_L = blocks("L")
        kd_lo = np.min(np.stack(np.broadcast_arrays(*[k.lo for k in Kd_U])), axis=0)
        lm_lo = np.min(np.stack(np.broadcast_arrays(*[x.lo for x in lm_U])), axis=0)
        kd_fail = np.any(np.stack(np.broadcast_arrays(*[k.hi <= 0 for k in Kd_L])), axis=0)
        s_fail = np.any(np.stack(np.broadcast_arrays(*[(Kd_L[i].lo > 0) & (S_L[i].hi <= 0)
                                                      for i in range(n_ax)])), axis=0)
        kvmax = np.max(np.stack(np.broadcast_arrays(*[k.hi for k in kv])), axis=0)
        kpmax = lamKp.hi
        if full:
            kd_fail, s_fail = self._necessary_34_full(tile, cst, al, kd_fail, s_fail)
        scale34 = 0.5 * (np.abs(kvmax) + np.abs((al * kpmax).hi)) + 0.5 * np.abs(c_U.hi)
        if _DAMPING in need:
            self.set(tile, _DAMPING, kd_lo > 0, kd_fail & ~(kd_lo > 0), kd_lo, scale=kvmax)
        if _R34 in need:
            holds = (lm_lo > 0) & (kd_lo > 0)
            self.set(tile, _R34, holds, (kd_fail | s_fail) & ~holds, lm_lo, scale=scale34)
            if full:
                self._exact_34_full(tile, cst)
        # largest certifiable p per axis (rigorous constants), where it exists
        mu, lam = cst["mu_U"], cst["lam_U"]
        roots = []
        for i in range(n_ax):
            root = t1.largest_p_34(kv[i], kp[i], al, cst["e0_U"], cst["e1_U"], lamKp, lam, mu)
            ok = ((kp[i] - mu).lo > 0) & (t1.damping_34(kv[i], al, cst["e0_U"], 1).lo > 0) \
                & (cst["e1_U"].lo >= 0)
            roots.append(np.where(ok, root.lo, np.nan))
        p_star = np.min(np.stack(np.broadcast_arrays(*roots)), axis=0)
        return np.broadcast_to(p_star, shape)

    def _necessary_34_full(self, tile: _Tile, cst, al, kd_fail, s_fail):
        """Full gains: (34) fails if a unit u (eigenvectors of K̂_p, K̂_v) gives a 2×2 form
        [[2(uᵀK_vu − αη), c], [c, 2α(uᵀK_pu − μ̄)]] that is not positive definite (then
        yᵀRy ≤ 0 for y = [xu; zu]); K_v − αηI > 0 fails if uᵀK_vu ≤ αη."""
        Kp_hat, Kv_hat = self.basis.K_hat["K_p"], self.basis.K_hat["K_v"]
        a, b = Interval.config(tile.full("K_p")), Interval.config(tile.full("K_v"))
        top = np.linalg.eigh(Kp_hat)[1][:, -1]
        lam_kp_lo = Interval.ball(rayleigh(Kp_hat.tolist(), top)).widen().lo  # ≤ λ_max(K̂_p)
        us = list(np.linalg.eigh(Kp_hat)[1].T) + list(np.linalg.eigh(Kv_hat)[1].T)
        mu, lam, p, eta = cst["mu_L"], cst["lam_L"], cst["p_L"], cst["eta_L"]
        c = t1.coupling_42(p, a * Interval(lam_kp_lo), al, lam, mu)
        for u in us:
            up = Interval.ball(rayleigh(Kp_hat.tolist(), u)).widen()
            uv = Interval.ball(rayleigh(Kv_hat.tolist(), u)).widen()
            Kd = t1.damping_34(b * uv, al, eta, 1)
            S = t1.schur_34(a * up, mu, al, c, Kd.recip(), 1)
            kd_fail = kd_fail | (Kd.hi <= 0)
            s_fail = s_fail | ((a * up - mu).hi <= 0) | ((Kd.lo > 0) & (S.hi <= 0))
        return kd_fail, s_fail

    def _exact_34_full(self, tile: _Tile, cst) -> None:
        """Undecided points of a full-gain map: the certificate's condition_34 per point, the
        first :data:`_FULL_34_BUDGET` of the map in grid order."""
        budget = self.full34
        codes = {row: self.codes[row][tile.index] for row in (_DAMPING, _R34)
                 if row in self.codes}
        margins = {row: self.margins[row][tile.index] for row in codes}
        und = np.argwhere(codes[_R34] == StatusCode.INCONCLUSIVE)
        budget["undecided"] += len(und)
        c = self.ctx.constants
        for idx in und[:budget["left"]]:
            budget["left"] -= 1
            idx = tuple(idx)
            vals = {k: float(tile.full(k)[idx]) for k in self.grid.swept}
            try:
                cfg = config_at(self.cfg, **vals)
            except ConfigError:  # e.g. m beyond Definition 1's bound: (22) fails there
                continue
            consts = dict(c)
            for name, side_u, side_l in (("mu_bar", "mu_U", "mu_L"),
                                         ("sup_lambda_max_Jhat_invT_Kv_Jhat_inv", "lam_U",
                                          "lam_L"), ("eta", "eta_U", "eta_L"),
                                         ("p", "p_U", "p_L")):
                consts[name] = ConstantBound(_at(cst[side_u].hi, tile.shape, idx),
                                             _at(cst[side_l].lo, tile.shape, idx), None,
                                             "map", True)
            for r in condition_34(cfg, consts):
                if r.id in codes:
                    codes[r.id][idx] = _code(r.status)
                    if r.margin is not None:
                        margins[r.id][idx] = r.margin
            budget["done"] += 1

    def _note_34_full(self) -> None:
        b = self.full34
        if b["undecided"]:
            self.notes.append(f"(34) with full gain matrices: {b['done']} points decided by "
                              f"the certificate's condition_34 (Lemma A1 on R in ball "
                              f"arithmetic); {max(0, b['undecided'] - b['done'])} left "
                              f"INCONCLUSIVE.")

    # -- (33) -----------------------------------------------------------------------------------
    def _prepare_33(self) -> None:
        """How (33) is decided over this map, and what that needs from the whole grid."""
        cfg = self.cfg
        s = cfg.shaping("s")
        self.mode33 = "reuse" if (not self.varies("33") and self.ctx.condition("33")
                                  is not None) else \
            "affine" if (cfg.verify.T_s_set == "decoupled" and s["shape"] == "saturation") \
            else "generic"
        if self.mode33 == "affine":
            self._prepare_affine_33()
        elif self.mode33 == "generic":
            self._prepare_generic_33()

    def _condition_33(self, tile: _Tile, cst) -> None:
        if self.mode33 == "reuse":
            self.reuse(tile, "33")
        elif self.mode33 == "affine":
            self._affine_33(tile, cst["mu_U"], cst["mu_L"])
        else:
            self._generic_33(tile)

    def affine33(self) -> Affine33:
        ctx, b = self.ctx, self.basis
        key = ("affine33", b.K_hat["K_p"].tobytes(), b.K_hat["K_v"].tobytes(),
               b.v_hat["rho"].tobytes())
        if key not in ctx.cache:
            state = _worker_state(ctx.config)
            shape = state.shape(tuple(tuple(float(x) for x in row) for row in b.K_hat["K_v"]),
                                tuple(float(x) for x in b.v_hat["rho"]))
            ctx.cache[key] = Affine33(
                lambda kind, payloads: ctx.run(self.executor, kind, payloads), shape,
                ctx.region, b.K_hat["K_p"], b.K_hat["K_v"], b.v_hat["rho"],
                ctx.constants["sup_norm_Jhat_T"].upper,
                (ctx.constants["lambda_min_M"].lower or 0.0) > 0)
        aff = ctx.cache[key]
        aff.run = lambda kind, payloads: ctx.run(self.executor, kind, payloads)
        return aff

    def _t_33(self, tile: _Tile) -> tuple[Interval, Interval]:
        """(κb, t = α²r/(κb)) on a tile (b the K_v scale)."""
        al, r = tile.full("alpha"), tile.full("rho")
        beta = Interval.config(al).sq() * Interval.config(r)             # α²r
        b_iv = Interval.config(tile.full("K_v")) * Interval.config(self.kappa)  # κb
        return b_iv, beta / b_iv

    def _scale_33(self, tile: _Tile, b_iv: Interval, mu_U: Interval) -> np.ndarray:
        """The size of the terms of (33) on a tile: the reference of its margin floor."""
        rr, a_iv = Interval.config(tile.full("rho")), Interval.config(tile.full("K_p"))
        return (rr * (a_iv * float(np.max(np.abs(self.aff.P))) + b_iv * self.w_max
                      + mu_U)).hi

    def _prepare_affine_33(self) -> None:
        """The witness pairs of (33) from the spread of t over the whole map (and, for
        non-scalar K̂_p or ρ̂, from quantiles of the gains), before the tiles."""
        aff = self.aff = self.affine33()
        self.kappa = float(kv_factor_33(self.cfg))
        positive, mu_hi = [], []
        t_min, t_max = np.inf, -np.inf
        for tile in self.tiles:
            t = np.broadcast_to(self._t_33(tile)[1].hi, tile.shape)
            tpos = t[np.isfinite(t) & (t > 0)]
            if tpos.size:
                t_min, t_max = min(t_min, float(tpos.min())), max(t_max, float(tpos.max()))
            if not aff.scalar:
                positive.append(tpos)
                mu_hi.append(np.broadcast_to(self._mu(tile)[0].hi, tile.shape).ravel())
        if math.isfinite(t_min):
            ts = np.geomspace(t_min, t_max, 12) if t_max > t_min else np.array([t_min])
            combos = []
            if not aff.scalar:
                tpos = np.concatenate(positive)
                mu_med = float(np.nanmedian(np.concatenate(mu_hi)))
                whole = self.grid.tile((slice(None),) * len(self.grid.shape))
                kp, kv = whole.full("K_p"), whole.full("K_v")
                for ai, bi in itertools.product(np.quantile(kp, [0.1, 0.5, 0.9]),
                                                np.quantile(kv * self.kappa, [0.1, 0.5, 0.9])):
                    combos.append((ai, bi, mu_med, float(np.median(tpos))))
            aff.add_sample_witnesses(np.r_[0.0, ts], combos)
        _, W, _ = aff.samples()
        self.w_max = float(np.max(np.abs(W))) if W.size else 0.0
        self.runs_before = aff.runs
        self.cheap33 = [0, 0]
        self.undecided_t: list[np.ndarray] = []

    def _affine_33(self, tile: _Tile, mu_U: Interval, mu_L: Interval) -> None:
        """(33) on a tile with the values of φ known so far (:meth:`Affine33.bounds`); the t
        of its undecided points are kept for the refinement."""
        aff, shape = self.aff, tile.shape
        b_iv, t_iv = self._t_33(tile)
        rr, a_iv = Interval.config(tile.full("rho")), Interval.config(tile.full("K_p"))
        scale = self._scale_33(tile, b_iv, mu_U)
        lo, up = aff.bounds(a_iv, b_iv, mu_U, mu_L, t_iv)
        m_lo = np.broadcast_to((rr * Interval(lo)).lo, shape)
        m_up = np.broadcast_to((rr * Interval(up)).hi, shape)
        holds = np.broadcast_to(m_lo > MARGIN_FLOOR * np.maximum(1.0, scale), shape)
        fails = m_up < 0
        self.set(tile, "33", holds, fails, m_lo, scale=scale)
        und = ~holds & ~fails
        t = np.broadcast_to(t_iv.hi, shape)
        self.undecided_t.append(np.unique(t[und]))
        self.cheap33[0] += int(holds.sum())
        self.cheap33[1] += int(fails.sum())

    def _finish_33(self) -> None:
        if self.mode33 == "reuse":
            self.notes.append("(33) does not vary over this map: the certificate's result.")
        elif self.mode33 == "generic":
            self.notes.append(self.memo["note33"])
        else:
            self._refine_33()

    def _refine_33(self) -> None:
        """Branch and bound of φ at the t of undecided points (within the map's budget),
        each round followed by a pass over the tiles; then, for non-scalar K̂_p or ρ̂, the
        exact points."""
        aff, codes = self.aff, self.codes["33"]
        cheap = tuple(self.cheap33)
        budget = self.budget
        while budget > 0:
            cand = np.unique(np.concatenate(self.undecided_t))
            cand = cand[np.isfinite(cand)]
            cand = np.array([x for x in cand if float(x) not in aff.points])
            if not self._any_undecided() or cand.size == 0:
                break
            k = min(budget, max(1, self.executor.workers))
            pick = spread_picks(cand, np.array(sorted(aff.points)), k)
            self.say(0.5, f"(33): branch and bound of φ at {len(pick)} value(s) of t")
            aff.add_phi(pick)
            budget -= len(pick)
            self.undecided_t = []
            for tile in self.tiles:
                self._affine_33(tile, *self._mu(tile))
        refined = aff.runs - self.runs_before
        exact_pts = 0
        if budget > 0 and not aff.scalar:
            points = self._first_undecided("33", budget)
            if points:
                exact_pts = self._exact_33_points(points)
        n_und = int(np.count_nonzero(codes == StatusCode.INCONCLUSIVE))
        form = ("exact when K̂_p = I and ρ̂ = 1 (here: yes)" if aff.scalar else
                "a sufficient split (Weyl) since aP̂ − μ̄T̂ is not a multiple of I")
        self.notes.append(
            f"(33) (saturation, decoupled T_s): inf_Ω λ_min(Q) ≥ r[λ_min(aP̂ − μ̄T̂) + "
            f"κb·φ(α²r/κb)], {form}; φ bounded below by φ(0) ≥ "
            f"{aff.points.get(0.0, float('nan')):.6g}, sup λ_max(Ĝ) ≤ {aff.g_up.hi:.6g} "
            f"(Weyl) and branch-and-bound values of φ at {len(aff.points) - 1} t (chords, "
            f"φ concave); above by {len(aff.witnesses)} witness pairs (q, v) in Ω. Cheap tests "
            f"decided {cheap[0]} HOLDS and {cheap[1]} FAILS of {codes.size} points; "
            f"{refined} branch-and-bound run(s) of φ"
            + (f" and {exact_pts} exact point run(s)" if exact_pts else "")
            + f" this map; {n_und} point(s) left INCONCLUSIVE.")

    def _any_undecided(self) -> bool:
        return bool(np.any(self.codes["33"] == StatusCode.INCONCLUSIVE))

    def _first_undecided(self, row: str, count: int) -> list[tuple[int, ...]]:
        """The first ``count`` undecided points of a row, in grid order."""
        out: list[tuple[int, ...]] = []
        for tile in self.tiles:
            local = np.argwhere(self.codes[row][tile.index] == StatusCode.INCONCLUSIVE)
            start = tuple(s.start for s in tile.index[:1]) + (0,) * (len(tile.shape) - 1)
            out += [tuple(int(i) + s for i, s in zip(idx, start))
                    for idx in local[:count - len(out)]]
            if len(out) >= count:
                break
        return out

    def _exact_33_points(self, points: list[tuple[int, ...]]) -> int:
        """Branch and bound of Q itself at single points (non-scalar K̂_p or ρ̂): HOLDS with
        the rigorous μ̄ and the largest α²r of the point; FAILS when, at the branch and
        bound's witness, a Rayleigh quotient with the attained μ̄ and the smallest α²r is
        proved negative."""
        aff = self.aff
        codes, margins = self.codes["33"], self.margins["33"]
        payloads, keys = [], []
        for idx in points:
            pt = self.grid.point(idx)
            mu_U, mu_L = self._mu(pt)
            a, b = float(pt.full("K_p").flat[0]), float(pt.full("K_v").flat[0] * self.kappa)
            al, r = float(pt.full("alpha").flat[0]), float(pt.full("rho").flat[0])
            beta = Interval.config(al).sq() * Interval.config(r)
            rr = Interval.config(r)
            scale = self._scale_33(pt, self._t_33(pt)[0], mu_U)
            payloads.append((aff.key_p, aff.key_v, aff.key_r, a, b,
                             float(np.asarray(mu_U.hi).flat[0]), float(beta.hi)))
            keys.append((idx, beta, rr, float(np.asarray(mu_L.lo).flat[0]),
                         float(np.asarray(scale).flat[0])))
        res = self.ctx.run(self.executor, "exact33", payloads)
        for (idx, beta, rr, mu_lo, scale), rr_, pay in zip(keys, res, payloads):
            if rr_.bound is not None:
                lo = float((rr * Interval(rr_.bound)).lo)
                if lo > MARGIN_FLOOR * max(1.0, scale):
                    codes[idx] = StatusCode.HOLDS
                    margins[idx] = max(margins[idx], lo)
                    continue
            if rr_.witness is None:
                continue
            z = np.asarray(rr_.witness)
            W, G = aff.shape.values(z[None, :])
            M = t1.q33_combine(pay[3] * aff.P, pay[4] * W[0], np.diag(aff.rho), G[0], mu_lo,
                               beta.lo)
            if not np.all(np.isfinite(M)):
                continue
            v = np.linalg.eigh(M)[1][:, 0]
            cP, cT, cW, cG = aff.coefficients(z, v)
            up = t1.q33_combine(Interval.config(pay[3]) * cP, Interval.config(pay[4]) * cW,
                                cT, cG, mu_lo, beta).hi
            if float(up) < 0:
                codes[idx] = StatusCode.FAILS
        return len(keys)

    def _prepare_generic_33(self) -> None:
        """Other readings of (33): the certificate's condition_33 once (decoupled T_s, s not
        a saturation) or per distinct point within the budget (in order of the swept
        values), INCONCLUSIVE beyond it."""
        cfg, ctx = self.cfg, self.ctx
        s = cfg.shaping("s")
        if cfg.verify.T_s_set == "decoupled" and s["shape"] != "saturation":
            res = condition_33(cfg, ctx.model, ctx.quantities, ctx.region, ctx.q_e,
                               ctx.constants["mu_bar"])
            self.memo["cond33"] = [((), res)]
            self.memo["note33"] = f"(33): {res.detail}"
            return
        swept33 = [k for k in self.grid.swept if k in depends("33")]
        axis_values = [self.grid.axes[k][1] for k in swept33]
        n_combos = int(np.prod([len(v) for v in axis_values])) if swept33 else 1
        chosen = list(itertools.islice(itertools.product(*axis_values), self.budget)) \
            if swept33 else [()]
        payloads = []
        for combo in chosen:
            vals = dict(zip(swept33, combo))
            # the first grid point with these values
            idx = [0] * len(self.grid.shape)
            for k, v in vals.items():
                dim, values = self.grid.axes[k]
                idx[dim] = int(np.searchsorted(values, v))
            mu_U, mu_L = self._mu(self.grid.point(tuple(idx)))
            mu = ConstantBound(float(np.asarray(mu_U.hi).flat[0]),
                               float(np.asarray(mu_L.lo).flat[0]), None, "map", True)
            try:
                payloads.append((config_at(cfg, **vals) if vals else cfg, mu))
            except ConfigError:  # an invalid point (see (22)) stays INCONCLUSIVE
                payloads.append(None)
        todo = [pl for pl in payloads if pl is not None]
        done = iter(ctx.run(self.executor, "cond33", todo) if todo else [])
        results = [next(done) if pl is not None else None for pl in payloads]
        self.memo["cond33"] = [(tuple(zip(swept33, combo)), res)
                               for combo, res in zip(chosen, results)]
        self.memo["note33"] = (f"(33) ({cfg.verify.T_s_set} T_s, {s['shape']}): the "
                               f"certificate's condition_33 at {len(chosen)} of {n_combos} "
                               f"distinct points (exact_budget); the rest INCONCLUSIVE.")

    def _generic_33(self, tile: _Tile) -> None:
        codes = np.full(tile.shape, StatusCode.INCONCLUSIVE, np.int8)
        margin = np.full(tile.shape, np.nan)
        for combo, res in self.memo["cond33"]:
            if res is None:
                continue
            mask = np.ones(tile.shape, bool)
            for k, v in combo:
                mask &= tile.full(k) == v
            codes[mask] = _code(res.status)
            margin[mask] = np.nan if res.margin is None else res.margin
        self.store(tile, "33", codes, margin)

    # -- the result ------------------------------------------------------------------------------
    def _finish(self, tile: _Tile, rows: list[str], binding: np.ndarray,
                certified: np.ndarray) -> None:
        """The binding row, the certified points and p_max on a tile."""
        idx = tile.index
        scores = []
        for row in rows:
            st = self.codes[row][idx]
            rank = np.where(st == StatusCode.FAILS, 0.0,
                            np.where(st == StatusCode.INCONCLUSIVE, 1.0, 2.0))
            m = self.margins[row][idx]
            sc = self.scales.get(row)
            with np.errstate(invalid="ignore", divide="ignore"):
                nm = m / np.abs(sc[idx]) if sc is not None else m
            nm = np.where(np.isfinite(nm), np.tanh(nm), 0.0)
            if row == ASSUMPTION:  # binding only when it does not hold
                nm = np.ones(tile.shape)
            scores.append(4 * rank + nm)
        binding[idx] = np.argmin(np.stack(scores), axis=0)
        certified[idx] = np.all(np.stack([self.codes[row][idx] == StatusCode.HOLDS
                                          for row in rows]), axis=0)
        if self.p_star is not None and self.ctx.ready:
            ok33 = self.codes["33"][idx] == StatusCode.HOLDS
            p = self.p_star[idx]
            self.p_star[idx] = np.where(ok33 & np.isfinite(p) & (p > 0), p, np.nan)

    def _result(self) -> MapResult:
        shape = self.grid.shape
        rows = [r for r in self.ids if r in self.codes]
        binding = np.zeros(shape, np.int8)
        certified = np.zeros(shape, bool)
        for tile in self.tiles:
            self._finish(tile, rows, binding, certified)
        self.scales.clear()
        p_max = self.p_star
        spec, b = self.spec, self.basis
        cfg_p = None
        if self.ctx.ready:
            cfg_p = self.ctx.p_config.upper
        elif self.cfg.estimate.p != "derive":
            cfg_p = float(self.cfg.estimate.p)

        def design(param):
            if param is None:
                return None
            if param == "p":
                return float("nan") if cfg_p is None else cfg_p
            return b.design(param)

        units = {spec.x.param: UNITS[spec.x.param]}
        if spec.y is not None:
            units[spec.y.param] = UNITS[spec.y.param]
        units.update({row: (t1.spec(row).unit if row != CHECK_22 else "1") for row in rows
                      if row != ASSUMPTION})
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
            statuses={row: self.codes[row] for row in rows},
            margins={row: self.margins[row] for row in rows},
            binding=binding, certified=certified, p_max=p_max,
            design_point=(float(design(spec.x.param)),
                          None if spec.y is None else float(design(spec.y.param))),
            config_p=cfg_p, units=units, notes=" ".join(notes),
            labels={row: label(row) for row in rows})



# --- public entry points --------------------------------------------------------------------
def feasibility_map(context: MapContext, spec: MapSpec, *, executor: Executor | None = None,
                    exact_budget: int = DEFAULT_EXACT_BUDGET,
                    tile_points: int = DEFAULT_TILE_POINTS,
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
    tile_points : int
        Grid points evaluated at once (whole grid rows, at least one): bounds the memory of
        the evaluation; the result does not depend on it.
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
    if int(tile_points) < 1:
        raise ValueError("feasibility_map: tile_points must be >= 1")
    return _Evaluation(context, spec, executor or SerialExecutor(), exact_budget, tile_points,
                       progress).run()


# Decades the derived axes extend beyond the design value and the value to beat.
_RANGE_DECADES = 1.0


def map_ranges(context: MapContext) -> dict[str, tuple[float, float]]:
    """The (K_p, K_v, K_I, ε_I) axis ranges of the default maps: ``config.maps`` where set,
    else from the certificate's constants, each range holding the design value and what it
    must beat with a decade to spare on both sides — K_p up to 10·2μ̄ (μ̄ must be beaten by
    K_p in (34)), K_v around αη (K_v − αηI > 0), K_I a factor 30 either way, ε_I around the
    ε_I that (28) needs (|s_I(w₀)| / m_I)."""
    cfg, b = context.config, context.basis
    m = cfg.maps
    c = context.constants
    spread = 10.0 ** _RANGE_DECADES

    def around(design: float, target: float | None, top: float = 1.0):
        ref = [design] + ([target] if target is not None and math.isfinite(target)
                          and target > 0 else [])
        return min(ref) / spread, max(max(ref) * top, design) * spread

    mu = c.get("mu_bar").upper if c.get("mu_bar") else None
    eta = c.get("eta").upper if c.get("eta") else None
    alpha = float(cfg.controller.alpha)
    eps_need = None
    if context.ready:
        sid = next((i for i in map_ids(cfg) if i in ("28", "48_49", "48_50")), None)
        if sid is not None:
            lv = integral_levels(cfg, context.model, context.equilibrium.balls, sid)
            m_I = cfg.shaping("s_I")["m"]
            eps_need = max(float(v.mid()) / float(mi) for v, mi in zip(lv, m_I))
    eps0 = b.v0["eps_I"] if math.isfinite(b.v0["eps_I"]) else (eps_need or 1.0)
    derived = {
        "K_p": around(b.k0["K_p"], None if mu is None else 2 * mu),
        "K_v": around(b.k0["K_v"], None if eta is None else alpha * eta),
        "K_I": (b.k0["K_I"] / 30.0, b.k0["K_I"] * 30.0),
        "eps_I": around(eps0, eps_need),
    }
    given = {"K_p": m.K_p_range, "K_v": m.K_v_range, "K_I": m.K_I_range,
             "eps_I": m.eps_I_range}
    return {k: tuple(map(float, given[k])) if given[k] is not None else derived[k]
            for k in derived}


def default_map_specs(context: MapContext, resolution: int | None = None) -> list[MapSpec]:
    """The two maps of every configuration (log-spaced axes over :func:`map_ranges`):
    (1) the largest certifiable p over (K_p, K_v); (2) (28)/(48) and the actuator margin
    (52)/(53) over (K_I, ε_I), Section 2.3's tuning band."""
    r = map_ranges(context)
    n = int(resolution or context.config.maps.resolution)
    return [
        MapSpec("largest certifiable p over (K_p, K_v)",
                MapAxis.log("K_p", *r["K_p"], n), MapAxis.log("K_v", *r["K_v"], n)),
        MapSpec("integral bound and actuator margin over (K_I, ε_I)",
                MapAxis.log("K_I", *r["K_I"], n), MapAxis.log("eps_I", *r["eps_I"], n)),
    ]


# Bytes the default maps take, per grid point unless said otherwise (measured with
# ru_maxrss around default_maps on examples/certified_two_link.toml and on variants of it
# with diagonal and full gains; see map_memory_bytes).
_BYTES_STORED_PER_ROW = 9       # an int8 status and a float64 margin
_BYTES_STORED_PER_MAP = 10      # int8 binding, bool certified, float64 p_max
_BYTES_SCALE_PER_ROW = 8        # the float64 scale of a row's binding score, while it runs
_BYTES_TILE = 128               # interval temporaries per tile point, plus per axis of
_BYTES_TILE_PER_AXIS = 384      # (34): measured 465 (scalar gains), 824 (diagonal, 2 axes)
_BYTES_GATHER_33 = 64           # t and μ̄ gathered for the witnesses of a non-scalar (33)
_BYTES_CSV_CELL = 100           # a CSV cell of a chunk as a Python string (measured ~60)
_BYTES_DRAWN = 32               # a padded copy and block minima, drawing (measured ~20)
_BYTES_FIXED = 160 * 2**20      # compiled Ŵ, Ĝ, witness samples, φ's branch and bound, drawing


def map_memory_bytes(config: Config, resolution: int | None = None, *,
                     tile_points: int = DEFAULT_TILE_POINTS) -> int:
    """An upper estimate of the peak memory the default maps of ``config`` take, in bytes
    above what the process holds before them.

    It counts both maps stored (int8 statuses and binding, float64 margins and p_max),
    the evaluation of one map (the float64 scales of its binding scores and one tile of
    interval arithmetic, or the values of t and μ̄ a non-scalar (33) gathers), then, the
    larger of writing them (:func:`~rnpid_verify.design.export.write_map_csv` holds a
    chunk of :data:`~rnpid_verify.design.export.CSV_CHUNK_POINTS` points; the NPZ is
    streamed) and drawing them (:func:`~rnpid_verify.reports.map_figures.downsample_map`),
    and a fixed allowance for the per-value state (compiled Ŵ and Ĝ of (33), its witness
    samples, branch and bound of φ) and for what drawing loads (matplotlib's state; a fresh
    process at 400 points per axis measured 169 MB in all). It reads the configuration only
    (no constants are computed), so a budget can check a request before anything runs.

    The per-point figures were measured with ``resource.getrusage(...).ru_maxrss`` around
    :func:`default_maps` (``SerialExecutor``) on ``examples/certified_two_link.toml`` and
    on variants with diagonal and full gains, at resolutions 50 to 2000 and tiles of 16 k
    to 360 k points: 2 × 1000² points measured 230 MB, 2 × 2000² about 800 MB including
    writing and drawing.

    Parameters
    ----------
    config : Config
    resolution : int, optional
        Points per axis of each map (``config.maps.resolution`` by default).
    tile_points : int
        The tile size the maps will be evaluated with.

    Returns
    -------
    int
    """
    n = int(resolution or config.maps.resolution)
    points = n * n
    b = basis(config)
    axes = 1 if b.structure["K_p"] == b.structure["K_v"] == "scalar" else config.n
    scalar_33 = bool(np.array_equal(b.K_hat["K_p"], np.eye(config.n))
                     and np.all(b.v_hat["rho"] == 1.0))
    rows = [len(map_ids(config, swept)) for swept in (("K_p", "K_v"), ("K_I", "eps_I"))]
    stored = sum(points * (_BYTES_STORED_PER_ROW * r + _BYTES_STORED_PER_MAP) for r in rows)
    evaluating = max(max(rows) * _BYTES_SCALE_PER_ROW * points
                     + min(points, int(tile_points)) * (_BYTES_TILE + _BYTES_TILE_PER_AXIS
                                                        * axes),
                     0 if scalar_33 else _BYTES_GATHER_33 * points)
    writing = CSV_CHUNK_POINTS * (5 + 2 * max(rows)) * _BYTES_CSV_CELL
    drawing = _BYTES_DRAWN * points
    return int(stored + _BYTES_FIXED + max(evaluating, writing, drawing))


def default_maps(context: MapContext, *, executor: Executor | None = None,
                 resolution: int | None = None, exact_budget: int = DEFAULT_EXACT_BUDGET,
                 tile_points: int = DEFAULT_TILE_POINTS,
                 progress: Progress | None = None) -> list[MapResult]:
    """:func:`feasibility_map` of each of :func:`default_map_specs` (the peak memory this
    takes is bounded by :func:`map_memory_bytes`)."""
    specs = default_map_specs(context, resolution)
    out = []
    for k, spec in enumerate(specs):
        sub = (lambda f, msg, k=k, spec=spec: progress((k + f) / len(specs),
                                                       f"{spec.name}: {msg}")) \
            if progress else None
        out.append(feasibility_map(context, spec, executor=executor, exact_budget=exact_budget,
                                   tile_points=tile_points, progress=sub))
    return out

