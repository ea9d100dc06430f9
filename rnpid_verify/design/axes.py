"""The axes of a feasibility map: the swept parameters, their grids and the configuration at
a grid point.

A gain is swept as K = k·K̂ with K̂ = K_config / λ_max(K_config); a per-axis vector (ρ, ε, m of
s, ε_I of s_I) as v = k·v̂ with v̂ = v_config / max(v_config), so a configured scalar sweeps
the scalar itself. Which conditions a parameter moves is read from the conditions' records
(:data:`rnpid_verify.theorem1.CONDITIONS`), not kept here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import theorem1 as t1
from ..config import Config, parse_config
from ..errors import ConfigError
from ..verify.conditions import applicable
from .map_result import MAP_PARAMETERS

__all__ = ["MapAxis", "MapSpec", "Basis", "basis", "config_at", "map_ids", "depends",
           "label", "UNITS", "PARAMETER_KEYS", "GAINS", "VECTORS", "ASSUMPTION", "CHECK_22"]

# Units of the swept parameters (a gain K = k·K̂: the unit of k is that of K).
UNITS = {
    "p": "m/rad (bound on ‖J − Ĵ‖, (32))",
    "K_p": "N (task-space force per unit of s(x̃))",
    "K_v": "N·m·s/rad",
    "K_I": "N (task-space force per unit of s_I(w))",
    "alpha": "1/s",
    "eps_I": "m (units of w: (21) integrates the velocities Ĵq̇ + αs(x̃))",
    "rho": "1 (slope of s at 0)",
    "eps": "m (linear zone of s)",
    "m": "1 (lower slope of Definition 1)",
}
# The config key each map parameter stands for (the keys of ConditionSpec.parameters).
PARAMETER_KEYS = {"p": "estimate.p", "K_p": "controller.K_p", "K_v": "controller.K_v",
                  "K_I": "controller.K_I", "alpha": "controller.alpha",
                  "eps_I": "controller.s_I.eps", "rho": "controller.s.rho",
                  "eps": "controller.s.eps", "m": "controller.s.m"}
GAINS = ("K_p", "K_v", "K_I")
VECTORS = {"eps_I": ("s_I", "eps"), "rho": ("s", "rho"), "eps": ("s", "eps"),
           "m": ("s", "m")}
# Map rows that are not conditions of the theorem: Definition 1's m ≤ (factor)·ρ for s, and
# Assumption 1 (which does not vary over a map).
CHECK_22 = "22"
ASSUMPTION = "assumption_1"
_EXTRA_LABELS = {CHECK_22: "(22)", ASSUMPTION: "Assumption 1"}
_EXTRA_DEPENDS = {CHECK_22: {"m", "rho"}, ASSUMPTION: set()}


def label(row_id: str) -> str:
    """The equation label of a map row ("(33)", "(34): K_v − αηI > 0", "Assumption 1")."""
    return _EXTRA_LABELS.get(row_id) or t1.spec(row_id).equation


def depends(row_id: str) -> set[str]:
    """The map parameters a row depends on (from its condition's record)."""
    if row_id in _EXTRA_DEPENDS:
        return _EXTRA_DEPENDS[row_id]
    keys = set(t1.spec(row_id).parameter_keys)
    return {p for p, key in PARAMETER_KEYS.items() if key in keys}


def map_ids(config: Config, swept: Sequence[str] = ()) -> list[str]:
    """The rows a map of ``config`` sweeping ``swept`` reports: the certificate's conditions in
    its order, plus "22" when m must stay within Definition 1's bound, and Assumption 1."""
    ids = applicable(config, p_swept="p" in swept)
    if "m" in swept or ("rho" in swept and config.controller.s.m is not None):
        ids.append(CHECK_22)
    return ids + [ASSUMPTION]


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
class Basis:
    """The swept forms of a configuration: K = k·K̂ and v = k·v̂, with the config's k."""

    K_hat: dict[str, np.ndarray]
    k0: dict[str, float]
    structure: dict[str, str]          # "scalar" | "diagonal" | "full"
    v_hat: dict[str, np.ndarray]
    v0: dict[str, float]
    alpha0: float

    def design(self, param: str) -> float:
        """The configuration's own value of a map parameter (p excepted)."""
        if param in GAINS:
            return self.k0[param]
        if param == "alpha":
            return self.alpha0
        return self.v0[param]


def _gain_structure(spec) -> str:
    if isinstance(spec, tuple) and spec and isinstance(spec[0], tuple):
        return "full"
    return "diagonal" if isinstance(spec, tuple) and len(set(spec)) > 1 else "scalar"


def basis(config: Config) -> Basis:
    g = config.gains()
    K_hat, k0, structure = {}, {}, {}
    for k in GAINS:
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
    for name, (part, key) in VECTORS.items():
        shp = config.shaping(part)
        vec = np.asarray(shp[key], dtype=float)
        if not np.all(np.isfinite(vec)):
            v_hat[name], v0[name] = np.ones(config.n), math.inf
            continue
        top = float(vec.max())
        v_hat[name], v0[name] = vec / top, top
    return Basis(K_hat, k0, structure, v_hat, v0, float(config.controller.alpha))


def config_at(config: Config, **values: float) -> Config:
    """The configuration at a map point: ``config_at(cfg, K_p=50.0, K_v=20.0)`` sets
    K_p = 50·K̂_p and K_v = 20·K̂_v (a scalar config gain stays a scalar, a diagonal a
    diagonal); ``p`` sets ``estimate.p``; ``rho``, ``eps``, ``m``, ``eps_I`` scale the
    vectors of s and s_I; ``alpha`` sets α. The result is re-validated."""
    b = basis(config)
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
        if name in GAINS:
            st = b.structure[name]
            Kh = b.K_hat[name]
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
            part, key = VECTORS[name]
            current = getattr(getattr(ctrl, part), key)
            v_hat = b.v_hat[name]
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
    return parse_config(config.model_copy(update=upd).model_dump(mode="python"))
