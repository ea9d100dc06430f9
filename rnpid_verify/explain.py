"""The words of the certificate, built in one place from its numbers.

Results carry numbers and stable ids (:mod:`.certificate`, :mod:`.theorem1`); this module
turns them into the sentences a designer reads: the one-line summary of each condition, the
reason of each fix, the CLI table. Nothing here computes a bound or decides a status.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from . import theorem1 as t1
from .certificate import ConditionResult, ConstantBound, Fix, Status

__all__ = ["SYMBOLS", "symbol", "fmt", "summary", "condition_line", "best_fix", "fix_text",
           "fix_none", "fix_unbounded", "fix_found", "integral_fix", "torque_fix", "p32_fix",
           "fix_no_constants", "fix_not_searched", "workspace_fix", "no_workspace",
           "CONDITIONS_HEADER", "conditions_cells", "conditions_table", "runs_line",
           "decay_line", "simulation_headline", "closed_loop_summary"]

# How the parameters of a fix are written in prose.
SYMBOLS = {"controller.K_p": "K_p", "controller.K_v": "K_v", "controller.K_I": "K_I",
           "controller.alpha": "α", "controller.s.rho": "ρ", "controller.s.eps": "ε",
           "controller.s_I.eps": "ε_I", "controller.tau_max": "τ̄", "estimate.p": "p",
           "workspace": "the size of Ω"}


def symbol(key: str) -> str:
    return SYMBOLS.get(key, key)


def fmt(x, digits: int = 3) -> str:
    """A number (or a list of them) to ``digits`` significant digits."""
    if x is None:
        return "n/a"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(fmt(v, digits) for v in x) + "]"
    if isinstance(x, bool):
        return str(x)
    x = float(x)
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if math.isnan(x):
        return "n/a"
    if 10 ** digits <= abs(x) < 1e6:     # 3072 rather than 3.07e+03
        return f"{x:.0f}"
    return f"{x:.{digits}g}"


def _factor(x: float) -> str:
    """A factor without exponent notation below 10⁶ ("102", "7.1", "1.05")."""
    return f"{x:.3g}" if x < 100 or x >= 1e6 else f"{x:.0f}"


def _times(r: float | None) -> str:
    """How far from holding: " (102× short)" for a ratio of 1/102."""
    if r is None or not math.isfinite(r) or r <= 0:
        return ""
    return f" ({_factor(1 / r)}× short)" if r < 1 else f" ({_factor(r)}× the requirement)"


def _lam_min(v) -> float | None:
    if isinstance(v, (list, tuple)):
        return min(v)
    return v


# --- conditions ---------------------------------------------------------------------------------
def condition_line(c: ConditionResult, constants: dict[str, ConstantBound] | None = None,
                   lambda_min_K_p: float | None = None) -> str:
    """One plain sentence on a condition: what it needs, what the design has, why."""
    eq, r = c.equation, c.ratio
    st = c.status
    req, act = c.required, c.actual
    if c.id in ("28", "48_49", "48_50"):
        if st is Status.HOLDS:
            return (f"{eq} holds: the integral bound m_Iε_I = {fmt(act)} covers the level "
                    f"|s′_I| = {fmt(req)} the equilibrium needs{_times(r)}.")
        return (f"{eq}: the bounded integral must reach |s′_I| = {fmt(req)} at q_e to hold "
                f"gravity, but m_Iε_I = {fmt(act)}{_times(r)}.")
    if c.id == "32":
        verb = "covers" if st is Status.HOLDS else "does not cover"
        return f"{eq}: the configured p = {fmt(act)} {verb} sup‖J − Ĵ‖ ≈ {fmt(req)} on Ω."
    if c.id == "33":
        if st is Status.HOLDS:
            return (f"(33) holds: the gains tolerate μ̄ up to {fmt(act)} and μ̄ ≈ {fmt(req)} on "
                    f"Ω{_times(r)}.")
        if act is not None and act < 0:
            return (f"(33): the gains tolerate no μ̄ ≥ 0 (even μ̄ = 0 fails: α²T_sĴ⁻ᵀMĴ⁻¹T_s "
                    f"outweighs (K_p + Ĵ⁻ᵀK_vĴ⁻¹)T_s somewhere in Ω), and μ̄ ≈ {fmt(req)}.")
        return (f"(33): the gains tolerate μ̄ up to {fmt(act)} but μ̄ ≈ {fmt(req)} on "
                f"Ω{_times(r)}.")
    if c.id == "34_damping":
        if st is Status.HOLDS:
            return (f"K_v − αηI > 0 holds: λ_min(K_v) = {fmt(act)} exceeds αη ≈ "
                    f"{fmt(req)}{_times(r)}.")
        return (f"(34): K_v = {fmt(act)} must exceed αη ≈ {fmt(req)}{_times(r)} — η grows "
                f"with ρ̄, ‖Ĵ⁻¹‖ and ‖Ĵ⁻ᵀM‖ over Ω.")
    if c.id == "34":
        mu = None if constants is None else constants["mu_bar"].upper
        if st is Status.HOLDS:
            return (f"(34) holds: R of (42) stays positive definite for p up to {fmt(act)}, "
                    f"and p ≈ {fmt(req)}{_times(r)}.")
        if mu is not None and lambda_min_K_p is not None and lambda_min_K_p <= mu:
            return (f"(34): K_p = {fmt(lambda_min_K_p)} must exceed μ̄ ≈ {fmt(mu)} "
                    f"({_factor(mu / lambda_min_K_p)}×) — the gravity term Υ is large against "
                    f"‖s(x̃)‖ on Ω.")
        if act == 0:
            return "(34): no p ≥ 0 works with these gains: K_v − αηI must be positive first."
        return (f"(34): the Jacobian error p ≈ {fmt(req)} exceeds the {fmt(act)} these gains "
                f"tolerate{_times(r)}.")
    if c.id in ("52", "53"):
        if st is Status.HOLDS:
            return (f"{eq} holds: the integral action needs at most {fmt(req)} N·m per joint "
                    f"(with δ) of τ̄ = {fmt(act)}{_times(r)}.")
        return (f"{eq}: the bounded integral action may take {fmt(req)} N·m per joint (with "
                f"δ) but τ̄ = {fmt(act)}{_times(r)}.")
    return f"{eq}: {st.value}"


def summary(conditions: Sequence[ConditionResult], constants: dict[str, ConstantBound],
            lambda_min_K_p: float, verdict_reason: str = "") -> tuple[str, ...]:
    """One sentence per failing (or undecided) condition, with its numbers; for a design
    where everything holds, one sentence on the tightest condition and the robustness in p."""
    lines = []
    if verdict_reason:
        lines.append(verdict_reason[0].upper() + verdict_reason[1:] + ".")
    bad = [c for c in conditions if c.status is not Status.HOLDS]
    for c in bad:
        line = condition_line(c, constants, lambda_min_K_p)
        lines.append(line if c.status is Status.FAILS else f"INCONCLUSIVE — {line}")
    if not bad and conditions:
        ratios = [(c.ratio, c) for c in conditions if c.ratio is not None]
        if ratios:
            r, c = min(ratios, key=lambda rc: rc[0])
            lines.append(f"Every condition holds; the tightest is {c.equation} at "
                         f"{fmt(r)}× its requirement.")
        c34 = next((c for c in conditions if c.id == "34"), None)
        if c34 is not None and c34.actual is not None:
            lines.append(f"The design tolerates a Jacobian error up to p = {fmt(c34.actual)} "
                         f"(p ≈ {fmt(c34.required)}).")
    return tuple(lines)


# --- fixes --------------------------------------------------------------------------------------
def fix_text(f: Fix) -> str:
    """A fix in a few words, for tables: "ε_I ≥ [21.6, 35.4]"."""
    if f.needed is None:
        return f"{symbol(f.parameter)}: none"
    op = "≥" if f.direction == "at least" else "≤" if f.direction == "at most" else "="
    return f"{symbol(f.parameter)} {op} {fmt(f.needed)}"


def _relative_change(f: Fix) -> float:
    cur, new = f.current, f.needed
    if isinstance(cur, (list, tuple)) and isinstance(new, (list, tuple)):
        pairs = list(zip(cur, new))
    elif isinstance(new, (list, tuple)) and isinstance(cur, (int, float)):
        pairs = [(cur, x) for x in new]
    elif isinstance(cur, (int, float)) and isinstance(new, (int, float)):
        pairs = [(cur, new)]
    else:
        return math.inf
    out = 0.0
    for a, b in pairs:
        if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)) or a <= 0 or b <= 0:
            return math.inf
        out = max(out, abs(math.log(b / a)))
    return out


def best_fix(c: ConditionResult, among: Callable[[Fix], bool] | None = None) -> Fix | None:
    """The proved fix that changes its parameter least (relative), for a failing condition;
    ``among``: only the fixes it accepts."""
    cands = [f for f in c.fixes if f.needed is not None and f.rigorous
             and (among is None or among(f))]
    if not cands or c.status is Status.HOLDS:
        return None
    return min(cands, key=_relative_change)


_SCALED = " (the whole gain or vector scaled)"


def fix_none(cid: str, key: str, lo: float, hi: float, fails: bool) -> str:
    how = "fails" if fails else "is not proved"
    return (f"{t1.spec(cid).equation} {how} for every {symbol(key)} from {fmt(lo)} to "
            f"{fmt(hi)}{_SCALED}, the other parameters fixed.")


def fix_unbounded(cid: str, key: str, low: bool, lo: float, hi: float) -> str:
    side = "below" if low else "above"
    return (f"{t1.spec(cid).equation} holds for every {symbol(key)} {side} the design value "
            f"down to {fmt(lo)}" if low else
            f"{t1.spec(cid).equation} holds for every {symbol(key)} {side} the design value "
            f"up to {fmt(hi)}") + f"{_SCALED}: no limit in the searched range."


def fix_found(cid: str, key: str, value, at_least: bool, others: Sequence[str]) -> str:
    op = "at least" if at_least else "at most"
    text = (f"{t1.spec(cid).equation} holds with {symbol(key)} {op} {fmt(value, 4)}, the "
            f"others fixed")
    if others:
        labels = ", ".join(t1.spec(o).equation if o != "22" else "(22)" for o in others)
        text += (f"; but then {labels}, which the design satisfies, "
                 f"{'does' if len(others) == 1 else 'do'} not hold")
    return text + "."


def integral_fix(cid: str, needed: Sequence[float], conflicts, margin_id: str) -> str:
    text = (f"{t1.spec(cid).equation} holds with ε_I ≥ {fmt(needed)} (per axis, m_I fixed)")
    if conflicts:
        parts = [f"{fmt(u, 4)} N·m on joint {i + 1} of the {fmt(a, 4)} N·m available"
                 for i, u, a in conflicts]
        text += (f", and with it {t1.spec(margin_id).equation} needs " + "; ".join(parts)
                 + ": no ε_I satisfies both (with a scalar K_I the torque at the limit does "
                   "not depend on K_I)")
    return text + "."


def torque_fix(cid: str, needed) -> str:
    if needed is None or any(v is None for v in needed):
        return f"{t1.spec(cid).equation}: the integral torque is unbounded (ε_I = ∞)."
    return (f"{t1.spec(cid).equation} holds with τ̄ ≥ {fmt(needed, 4)} N·m per joint "
            f"(the integral torque plus δ).")


def p32_fix(needed) -> str:
    return ("(32) holds with a configured p of at least sup‖J − Ĵ‖ on Ω = "
            f"{fmt(needed, 4)}." if needed is not None else
            "sup‖J − Ĵ‖ has no rigorous bound on Ω.")


def fix_no_constants() -> str:
    return ("not searched: the workspace constants do not exist (Assumption 1 is not "
            "established).")


def fix_not_searched(key: str) -> str:
    return f"{symbol(key)} was not searched (it is not a map parameter here)."


def no_workspace(limit: dict, lambda_min_K_p: float) -> str:
    """The limit Ω → {q_e} as one sentence, when it rules out every workspace."""
    failed = [t1.spec(c).equation for c, st in limit.get("conditions", {}).items()
              if st == Status.FAILS.value]
    if not failed:
        return ""
    mu = limit.get("constants_lower", {}).get("mu_bar")
    why = (f": μ̄ ≥ {fmt(mu)} as Ω → {{q_e}}, against K_p = {fmt(lambda_min_K_p)}"
           if mu is not None and mu >= lambda_min_K_p else "")
    return (f"no Ω containing q_e certifies this design: {', '.join(failed)} fail even as "
            f"Ω shrinks to q_e{why}")


def workspace_fix(cid: str, scale: float | None, limit_fails: bool, tested: Sequence[float],
                  limit_text: str = "") -> str:
    eq = t1.spec(cid).equation
    if scale is not None:
        return (f"{eq} holds on Ω scaled by {fmt(scale)} about q_e (the largest of the tested "
                f"scales {fmt(list(tested))}).")
    if limit_fails:
        return (f"no Ω containing q_e makes {eq} hold: it fails even as Ω → {{q_e}}"
                + (f" ({limit_text})" if limit_text else "") + ".")
    return f"{eq} holds at none of the tested scales {fmt(list(tested))} of Ω about q_e."


# --- the conditions table (CLI and notebooks) ---------------------------------------------------
CONDITIONS_HEADER = ("condition", "status", "required", "actual", "ratio", "best fix")


def conditions_cells(conditions: Sequence[ConditionResult]) -> list[tuple[str, ...]]:
    """One row of texts per condition, in the columns of :data:`CONDITIONS_HEADER`."""
    rows = []
    for c in conditions:
        f = best_fix(c)
        rows.append((c.equation, c.status.value, fmt(c.required), fmt(c.actual),
                     fmt(c.ratio), fix_text(f) if f else "—"))
    return rows


def conditions_table(conditions: Sequence[ConditionResult]) -> list[str]:
    """Aligned rows: condition | status | required | actual | ratio | best fix."""
    rows = [CONDITIONS_HEADER, *conditions_cells(conditions)]
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    return ["  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip() for r in rows]


# --- simulations --------------------------------------------------------------------------------
def _span(values: Sequence[float], unit: str = "", digits: int = 2, scale: float = 1.0) -> str:
    vals = sorted(v * scale for v in values)
    lo, hi = fmt(vals[0], digits), fmt(vals[-1], digits)
    text = lo if lo == hi else f"{lo}–{hi}"
    return f"{text} {unit}".rstrip()


def runs_line(runs, label) -> str:
    """Where a group of runs went: how long they stayed in Ω, when they first left it, and
    which reference configuration they ended nearest (from their ``facts``)."""
    facts = [(r, r.facts) for r in runs if getattr(r, "facts", None) is not None]
    if not facts:
        return ""
    parts = []
    left = [f.first_exit_time for _, f in facts if f.first_exit_time is not None]
    inside = [f.fraction_in_workspace for _, f in facts]
    if len(left) == len(facts):
        parts.append(f"every run leaves Ω (first after {_span(left, 's')}) and spends "
                     f"{_span(inside, '%', 2, 100)} of its time inside it")
    elif left:
        parts.append(f"{len(left)} of {len(facts)} runs leave Ω (first after "
                     f"{_span(left, 's')})")
    else:
        parts.append("every run stays in Ω")
    by_end: dict[str, list[str]] = {}
    for r, f in facts:
        by_end.setdefault(f.nearest, []).append(label(r.scheme))
    for name, schemes in by_end.items():
        ref = next(f for _, f in facts if f.nearest == name)
        where = {"q_e": "q_e", "mirror": "the mirror configuration"}.get(name, name)
        conv = all(f.converged for r, f in facts if f.nearest == name)
        q = fmt(list(ref.final_q), 4)
        verb = "settle" if conv else "end"
        parts.append(f"{', '.join(dict.fromkeys(schemes))} {verb} nearest {where} "
                     f"(q(t_end) ≈ {q})")
    text = "; ".join(parts)
    return text[0].upper() + text[1:] + "."


def decay_line(r, label) -> str:
    """A run's convergence in words: converged, or how far it still is and how fast it goes."""
    m, f = r.metrics, getattr(r, "facts", None)
    if m is None:
        return f"{label(r.scheme)}: no output."
    if f is not None and f.converged:
        return f"{label(r.scheme)} converged (settled at {fmt(m.settling_time)} s)."
    text = f"{label(r.scheme)} is {fmt(m.final_error)} m from x_d at {fmt(r.t[-1])} s"
    if f is not None and f.decay_time_constant is not None:
        text += (f", still decaying with a time constant ≈ {fmt(f.decay_time_constant, 2)} s "
                 f"(fitted over the second half of the run)")
    return text + "."


def simulation_headline(claims, runs, label) -> list[str]:
    """Page 1: the paper's claims reproduced, the final error of each scheme (nominal runs as
    configured) and the time spent in Ω."""
    out = []
    if claims:
        k = sum(c.verdict == "reproduced" for c in claims)
        out.append(f"The paper's claims about Figs. 4–9 reproduced: {k} of {len(claims)}.")
    nominal = [r for r in runs if r.scenario == "nominal" and r.variant == "paper"
               and r.metrics is not None]
    if nominal:
        parts = [f"{label(r.scheme)} {fmt(r.metrics.final_error)} m" for r in nominal]
        out.append("Final task error ‖x̃(t_end)‖ without disturbance: " + "; ".join(parts) + ".")
    facts = [r.facts for r in runs if getattr(r, "facts", None) is not None]
    if facts:
        share = _span([f.fraction_in_workspace for f in facts], "%", 2, 100)
        out.append(f"Share of the time inside Ω: {share} over the {len(facts)} runs.")
    return out


# --- the closed loop beyond Theorem 1 -----------------------------------------------------------
def closed_loop_summary(closed_loop: dict) -> str:
    """The closed-loop stage in one sentence (page 1 of the report, the CLI's summary), from
    ``certificate.closed_loop``: local stability at x_d and whether a proved region of
    attraction contains q(0) (or that x_d has no equilibrium), how many other resting points
    there are, whether the search for them was exhaustive and how many of them are proved
    locally stable, and the share of the basin map's simulated starts that reach x_d. The
    stage is independent of Theorem 1, and the sentence says so."""
    points = list(closed_loop.get("equilibria") or [])
    complete = bool(closed_loop.get("equilibria_complete"))
    intended = next((e for e in points if e.get("intended")), None)
    parts = []
    if intended is None:
        parts.append("x_d cannot be held: there is no equilibrium at x_d in the searched joint "
                     "box (proved)" if complete else
                     "no equilibrium at x_d was found (the search is not exhaustive)")
    else:
        status = (intended.get("local_stability") or {}).get("status")
        parts.append({"PROVED": "locally exponentially stable at x_d (proved)",
                      "REFUTED": "not locally exponentially stable at x_d (proved)",
                      "NOT_ATTEMPTED": "local stability at x_d not examined"}.get(
            status, "local exponential stability at x_d not decided"))
        roa = intended.get("region_of_attraction") or {}
        if roa.get("status") != "PROVED":
            parts.append("a region of attraction containing q(0) is not proved")
        elif roa.get("contains_q0"):
            parts.append("a region of attraction containing q(0) is proved")
        else:
            parts.append("a region of attraction is proved, but it does not contain q(0)")
    others = [e for e in points if e is not intended]
    noun = "resting point" if len(others) == 1 else "resting points"
    if not others:
        parts.append("no other resting point in the searched joint box (proved)" if complete
                     else "no other resting point found (the search is not exhaustive)")
    else:
        text = (f"{len(others)} other {noun} in the searched joint box and no more (proved)"
                if complete else f"{len(others)} other {noun} found (the search is not "
                                 f"exhaustive)")
        stable = [e for e in others
                  if (e.get("local_stability") or {}).get("status") == "PROVED"]
        if stable:
            text += (", locally exponentially stable (proved)" if len(others) == 1 else
                     f", {len(stable)} of them locally exponentially stable (proved)")
            if intended is None:
                nearest = fmt(min(e["x_error_m"] for e in stable))
                text += (f" at ‖x̃‖ = {nearest} m" if len(stable) == 1 else
                         f", the closest to x_d at ‖x̃‖ = {nearest} m")
        parts.append(text)
    basin = closed_loop.get("basin")
    if basin and intended is not None and points and points[0] is intended:
        share = 100.0 * float(basin["fraction_converged"])     # outcome 0: the intended point
        parts.append(f"{share:.3g} % of the basin map's starts reach x_d in simulation")
    return "Closed loop (independent of Theorem 1): " + "; ".join(parts) + "."
