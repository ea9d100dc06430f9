"""What would have to change: for each condition and each parameter that enters it, the
value of that parameter alone (the others fixed) at which the condition holds.

Each search is a feasibility map (:mod:`.maps`) along the one parameter, so a fix is decided
with the certificate's own formulas and soundness rules: a coarse log-spaced sweep over
three decades each side of the design value brackets the boundary between HOLDS and the rest,
and refinement sweeps inside the bracket narrow it to :data:`BRACKET_TOLERANCE`. The value
reported sits :data:`NUDGE` beyond the last point proved to hold (so that a fresh
certificate, whose constants have their own branch-and-bound gaps, proves it too); it is
``tight`` when the map proves the condition FAILS 1 % short of it.

Two conditions are per axis and have closed forms, which are used instead: ε_I,i ≥
|s′_I,i| / m_I,i for (28)/(48), and τ̄_i ≥ the torque (52)/(53) needs on joint i. The
workspace itself is not a map parameter; its fix comes from :mod:`.sensitivity`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .. import explain
from .. import theorem1 as t1
from ..certificate import ConditionResult, Fix, Status
from ..errors import ConfigError
from ..scaleout import Executor, SerialExecutor
from ..verify.conditions import at_equilibrium, ball, ball_matrix, integral_levels
from ..verify.rigorous_linalg import float_lower, float_upper
from .axes import PARAMETER_KEYS, MapAxis, MapSpec, config_at
from .maps import MapContext, feasibility_map

__all__ = ["FixSearch", "condition_fixes", "NUDGE", "BRACKET_TOLERANCE", "SEARCH_DECADES"]

Progress = Callable[[float, str], None]

# The searched range: the design value times 10^±SEARCH_DECADES.
SEARCH_DECADES = 4.0
# Points of the coarse sweep (odd: the design value is the middle one).
COARSE_POINTS = 57
# Refinement stops when the bracket [not proved, proved] is this narrow (relative).
BRACKET_TOLERANCE = 2e-3
# Points per refinement sweep, and the most sweeps per bracket.
REFINE_POINTS = 9
REFINE_ROUNDS = 4
# The reported value sits this far (relative) beyond the last point proved to hold: a fresh
# certificate recomputes the constants with gaps up to verify.relative_tolerance (1e-3), which
# moves the threshold by less than that.
NUDGE = 3e-3
# "tight" checks that a value this much short of the fix no longer holds.
SHORT = 0.01
# Parameters whose every sweep point needs new branch and bound (μ̄ depends on ε): a
# cheaper search (fewer points, wider bracket).
_COSTLY = {"eps": (13, 2.0, 5, 2)}

_MAP_PARAM = {key: name for name, key in PARAMETER_KEYS.items()}


@dataclass
class FixSearch:
    """Limits of the fix search: branch-and-bound runs per sweep on (33) points the cheap
    tests leave open, and in all (``budget``; μ̄ per value of ε counts too). Once the budget
    is spent the sweeps use the cheap tests only, so a bracket may stay wider (``tight`` then
    says so)."""

    exact_budget: int = 2
    budget: int = 12
    costly: bool = True          # search parameters that need μ̄ per value (s.eps)
    executor: Executor = field(default_factory=SerialExecutor)


@dataclass
class _Sweep:
    values: np.ndarray
    statuses: dict[str, np.ndarray]


def _runs(ctx: MapContext) -> int:
    return len(ctx.cache.get("values", {}))


def _sweep(ctx: MapContext, param: str, values: np.ndarray, search: FixSearch) -> _Sweep:
    before = _runs(ctx)
    res = feasibility_map(ctx, MapSpec(f"fix {param}", MapAxis(param, values)),
                          executor=search.executor,
                          exact_budget=max(0, min(search.exact_budget, search.budget)))
    search.budget -= _runs(ctx) - before
    return _Sweep(np.asarray(res.x), res.statuses)


def _holds(st: np.ndarray) -> np.ndarray:
    return st == Status.HOLDS.value


def _fails(st: np.ndarray) -> np.ndarray:
    return st == Status.FAILS.value


def _config_value(cfg, param: str):
    """The configuration entry a map parameter scales (as the user wrote it)."""
    c = cfg.controller
    return {"K_p": c.K_p, "K_v": c.K_v, "K_I": c.K_I, "alpha": c.alpha, "rho": c.s.rho,
            "eps": c.s.eps, "eps_I": c.s_I.eps, "p": cfg.estimate.p}[param]


def _plain(v):
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return float(v) if isinstance(v, (int, float)) else v


def _scaled(ctx: MapContext, param: str, k: float):
    """The config value of ``param`` at scale ``k`` of the map axis (k·K̂ or k·v̂)."""
    if param == "p":
        return float(k)
    return _plain(_config_value(config_at(ctx.config, **{param: float(k)}), param))


def _design(ctx: MapContext, param: str) -> float:
    return float(ctx.p_config.upper) if param == "p" else ctx.basis.design(param)


def _refine(ctx: MapContext, param: str, cid: str, good: float, bad: float,
            search: FixSearch, points: int, rounds: int) -> tuple[float, float]:
    """Narrow the bracket between ``good`` (proved to hold) and ``bad`` (not proved)."""
    for _ in range(rounds):
        if abs(math.log(good / bad)) <= BRACKET_TOLERANCE:
            break
        lo, hi = sorted((good, bad))
        inner = np.geomspace(lo, hi, points + 2)[1:-1]
        sw = _sweep(ctx, param, inner, search)
        ok = _holds(sw.statuses[cid])
        # the inner points nearest to `bad` that still hold, and the first that does not
        order = np.argsort(np.abs(np.log(inner / bad)))
        for j in order:
            if ok[j]:
                good = float(inner[j])
                break
        between = [x for x, o in zip(inner, ok) if not o and
                   min(good, bad) < x < max(good, bad)]
        if between:
            bad = float(min(between, key=lambda x: abs(math.log(x / good))))
    return good, bad


def _scan(ctx: MapContext, param: str, search: FixSearch):
    """The coarse sweep of ``param`` around the design value (None when it is not a
    positive finite number, e.g. p = 0 or ε_I = ∞)."""
    v0 = _design(ctx, param)
    if not (math.isfinite(v0) and v0 > 0):
        return None
    points, decades, _, _ = _COSTLY.get(param, (COARSE_POINTS, SEARCH_DECADES, 0, 0))
    values = v0 * np.logspace(-decades, decades, points)
    return v0, _sweep(ctx, param, values, search)


def _map_fix(ctx: MapContext, param: str, cid: str, scan, search: FixSearch) -> Fix:
    v0, sw = scan
    key = PARAMETER_KEYS[param]
    st = sw.statuses.get(cid)
    current = _plain(_config_value(ctx.config, param)) if param != "p" else v0
    effect = t1.spec(cid).effect(key)
    if st is None:
        return Fix(key, current, None, "the condition does not vary over this sweep", False)
    ok = _holds(st)
    x = sw.values
    mid = int(np.argmin(np.abs(np.log(x / v0))))
    lo_range, hi_range = float(x[0]), float(x[-1])
    if not ok.any():
        reason = explain.fix_none(cid, key, lo_range, hi_range,
                                  fails=bool(_fails(st).all()))
        return Fix(key, current, None, reason, False)
    # the holding run nearest to the design value
    idx = np.flatnonzero(ok)
    j = int(idx[np.argmin(np.abs(idx - mid))])
    a = j
    while a - 1 >= 0 and ok[a - 1]:
        a -= 1
    b = j
    while b + 1 < len(x) and ok[b + 1]:
        b += 1
    points, rounds = REFINE_POINTS, REFINE_ROUNDS
    if param in _COSTLY:
        _, _, points, rounds = _COSTLY[param]
        if search.budget < points:
            rounds = 0
    lo_end = None if a == 0 else _refine(ctx, param, cid, float(x[a]), float(x[a - 1]),
                                         search, points, rounds)
    hi_end = None if b == len(x) - 1 else _refine(ctx, param, cid, float(x[b]),
                                                  float(x[b + 1]), search, points, rounds)
    holds_on = (None if lo_end is None else lo_end[0], None if hi_end is None else hi_end[0])
    inside = a <= mid <= b
    # which end is the answer: below the run when the design value is below it, above when
    # above; for a holding design, the end a harmful change would cross first
    if not inside:
        use_low = mid < a
    elif effect is t1.Effect.RAISE:
        use_low = True
    elif effect is t1.Effect.LOWER:
        use_low = False
    else:
        use_low = lo_end is not None and (hi_end is None or
                                          abs(math.log(lo_end[0] / v0)) <=
                                          abs(math.log(hi_end[0] / v0)))
    end = lo_end if use_low else hi_end
    if end is None:
        reason = explain.fix_unbounded(cid, key, use_low, lo_range, hi_range)
        return Fix(key, current, None, reason, True, holds_on=holds_on)
    good, _ = end
    nudged = good * (1 + NUDGE) if use_low else good / (1 + NUDGE)
    short = nudged * (1 - SHORT) if use_low else nudged * (1 + SHORT)
    at = _sweep(ctx, param, np.sort([nudged, short, good]), search)
    status = {float(v): {o: s[i] for o, s in at.statuses.items()}
              for i, v in enumerate(at.values)}
    # keep the nudge unless it left the holding set (narrower than NUDGE there)
    needed = nudged if status[nudged][cid] == Status.HOLDS.value else good
    tight = status[short][cid] == Status.FAILS.value
    held = {o for o, s in sw.statuses.items() if s[mid] == Status.HOLDS.value}
    others = [o for o, s in status[needed].items()
              if o in held and o != cid and s != Status.HOLDS.value]
    reason = explain.fix_found(cid, key, _scaled(ctx, param, needed), use_low, others)
    return Fix(key, current, _scaled(ctx, param, needed), reason, True,
               direction="at least" if use_low else "at most", tight=tight,
               holds_on=holds_on)


def _integral_eps_fix(ctx: MapContext, res: ConditionResult) -> Fix:
    """(28)/(48): ε_I,i ≥ |s′_I,i| / m_I,i per axis (rounded up, then :data:`NUDGE`), and
    what (52)/(53) then needs."""
    cfg = ctx.config
    s_I = cfg.shaping("s_I")
    n = cfg.n
    key = "controller.s_I.eps"
    current = _plain(cfg.controller.s_I.eps)
    levels = integral_levels(cfg, ctx.model, ctx.equilibrium.balls, res.id)
    limits = [levels[i] / ball(s_I["m"][i]) for i in range(n)]
    needed = [float_upper(x) * (1 + NUDGE) for x in limits]
    # the torque (52)/(53) then needs at the limit, against what it allows
    J, _ = at_equilibrium(ctx.model, ctx.equilibrium.balls)
    A = t1.torque_matrix_52(J, ball_matrix(cfg.gains()["K_I"]),
                            cfg.verify.actuator_margin_form == "worst_case")
    pi = [t1.pi_54(ball(s_I["rho"][j]), limits[j]) for j in range(n)]
    used = t1.integral_torque(A, pi)
    sup = ctx.g_hat_sup()
    tau, delta = cfg.vector(cfg.controller.tau_max), cfg.vector(cfg.verify.delta)
    avail = [t1.torque_available(ball(tau[i]), ball(delta[i]),
                                 None if sup is None else ball(sup[i] or math.inf))
             for i in range(n)]
    conflicts = [(i, float_lower(used[i]), float_upper(avail[i])) for i in range(n)
                 if float_lower(used[i]) > float_upper(avail[i])]
    reason = explain.integral_fix(res.id, needed, conflicts, "53" if sup is not None else "52")
    return Fix(key, current, needed, reason, True, direction="at least", tight=True)


def _torque_fix(ctx: MapContext, res: ConditionResult) -> Fix:
    """(52)/(53): τ̄_i ≥ the torque the condition needs on joint i."""
    cfg = ctx.config
    needed = [float(r) * (1 + NUDGE) if r is not None and math.isfinite(r) else None
              for r in res.required]
    ok = all(v is not None for v in needed)
    return Fix("controller.tau_max", _plain(cfg.controller.tau_max), needed if ok else None,
               explain.torque_fix(res.id, needed), ok, direction="at least", tight=ok)


def _p_fix_32(ctx: MapContext, res: ConditionResult) -> Fix:
    derived = ctx.p_derived()
    needed = None if derived.upper is None else derived.upper * (1 + NUDGE)
    return Fix("estimate.p", _plain(ctx.config.estimate.p), needed,
               explain.p32_fix(needed), needed is not None, direction="at least",
               tight=needed is not None)


def condition_fixes(ctx: MapContext, conditions: Sequence[ConditionResult],
                    search: FixSearch | None = None, progress: Progress | None = None
                    ) -> list[ConditionResult]:
    """``conditions`` with their ``fixes`` filled in (the workspace fix excepted)."""
    search = replace(search) if search else FixSearch()
    say = progress or (lambda f, m: None)
    if not ctx.ready:
        return [replace(c, fixes=tuple(
            Fix(k, None, None, explain.fix_no_constants(), False)
            for k in t1.spec(c.id).parameter_keys if k != "workspace")) for c in conditions]
    params: list[str] = []
    for c in conditions:
        for key in t1.spec(c.id).parameter_keys:
            p = _MAP_PARAM.get(key)
            if p and p not in params and (search.costly or p not in _COSTLY):
                params.append(p)
    scans = {}
    for k, p in enumerate(params):
        say(k / max(1, len(params)), f"fixes: sweep of {p}")
        try:
            scan = _scan(ctx, p, search)
        except ConfigError:
            continue
        if scan is not None:
            scans[p] = scan
    out = []
    for c in conditions:
        fixes = []
        for key in t1.spec(c.id).parameter_keys:
            if key == "workspace":
                continue
            if c.id in ("28", "48_49", "48_50") and key == "controller.s_I.eps":
                fixes.append(_integral_eps_fix(ctx, c))
            elif c.id in ("52", "53") and key == "controller.tau_max":
                fixes.append(_torque_fix(ctx, c))
            elif c.id == "32" and key == "estimate.p":
                fixes.append(_p_fix_32(ctx, c))
            elif _MAP_PARAM.get(key) in scans:
                fixes.append(_map_fix(ctx, _MAP_PARAM[key], c.id, scans[_MAP_PARAM[key]],
                                      search))
            else:
                fixes.append(Fix(key, None, None, explain.fix_not_searched(key), False))
        out.append(replace(c, fixes=tuple(fixes)))
    say(1.0, "fixes done")
    return out
