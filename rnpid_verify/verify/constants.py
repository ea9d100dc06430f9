"""The workspace constants of Theorem 1, each as a rigorous bound plus an attained value.

Every supremum over Ω is computed by branch and bound (:mod:`.branch_and_bound`): the
``upper`` bound comes from ball-arithmetic enclosures (second-order Taylor forms, or the
mean-value form of :class:`~.enclosure.RatioFunction` near the removable 0/0 at q_e), the
``lower`` value is attained at ``witness_q`` (dense sampling plus IPOPT), re-evaluated in ball
arithmetic. Infima (λ_m{M}) are mirrored: their rigorous side is the lower bound.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp
from flint import arb

from .. import theorem1
from ..certificate import ConstantBound
from ..config import Config
from ..derivations.codegen import to_arb
from ..derivations.model import ArmModel, exact
from ..derivations.quantities import Quantities, symmetric_part
from ..derivations.shaping import ShapingFunction
from ..scaleout import forked_map
from .boxes import Box, Region
from .branch_and_bound import InfResult, SupResult, inf_lambda_min, sup_lambda_max, sup_ratio
from .enclosure import RatioFunction, SymmetricMatrixFunction, norm_embedding
from .rigorous_linalg import float_lower, float_upper

__all__ = ["ConstantsEngine", "compose_eta"]

Progress = Callable[[str], None]


@dataclass(frozen=True)
class _AxisShaping:
    """One entry s_i of a shaping vector, in the form :class:`RatioFunction` takes."""

    shaping: ShapingFunction
    i: int

    def ball(self, x: arb) -> arb:
        return self.shaping.ball(self.i, x)

    def secant_ball(self, x: arb) -> arb:
        return self.shaping.secant_ball(self.i, x)

    def jet_ball(self, x: arb) -> tuple[arb, arb, arb] | None:
        return self.shaping.jet_ball(self.i, x)

    def values(self, x: np.ndarray) -> np.ndarray:
        full = np.zeros((self.shaping.n,) + np.shape(x))
        full[self.i] = x
        return self.shaping.values(full)[self.i]



def _from_sup(res: SupResult, method: str, detail: str, seconds: float) -> ConstantBound:
    upper = None if res.upper is None or not math.isfinite(res.upper) else float(res.upper)
    lower = float(res.lower) if res.lower is not None and math.isfinite(res.lower) else None
    return ConstantBound(
        upper=upper, lower=lower,
        witness_q=None if res.witness is None else [float(v) for v in res.witness],
        method=method, rigorous=upper is not None,
        detail=f"{detail}. {res.message}".strip(), gap=res.gap if upper is not None else None,
        boxes=res.boxes, seconds=seconds)


def _from_inf(res: InfResult, method: str, detail: str, seconds: float) -> ConstantBound:
    lower = None if res.lower is None or not math.isfinite(res.lower) else float(res.lower)
    return ConstantBound(
        upper=float(res.upper), lower=lower,
        witness_q=None if res.witness is None else [float(v) for v in res.witness],
        method=method, rigorous=lower is not None,
        detail=(f"an infimum: 'lower' is the rigorous bound, 'upper' the value attained at "
                f"witness_q. {detail}. {res.message}").strip(),
        gap=res.gap if lower is not None else None, boxes=res.boxes, seconds=seconds)


# Said of every constant that involves q_e (see the interpretation "Equilibrium q_e").
AT_QE = ("; q_e enters as the exact rational centre of its Krawczyk enclosure (radius about "
         "1e-11 rad), whose effect is below the certificate's margin floor")


def _exact_matrix(A: np.ndarray) -> sp.Matrix:
    return sp.Matrix([[exact(v) for v in row] for row in np.asarray(A, float)])


class ConstantsEngine:
    """Computes and caches the constants of one configuration on its workspace Ω.

    ``q_e`` is the centre of the Krawczyk enclosure of the equilibrium (see
    :func:`.assumptions.find_equilibrium`); quantities that involve q_e are evaluated at its
    exact rational value.
    """

    def __init__(self, config: Config, model: ArmModel, quantities: Quantities,
                 region: Region, q_e: np.ndarray):
        self.config, self.model, self.quantities, self.region = config, model, quantities, region
        self.q_e = np.asarray(q_e, dtype=float)
        self._qe_subs = {s: sp.Rational(float(v)) for s, v in zip(quantities.qe, self.q_e)}
        v = config.verify
        self._bb = dict(rel_tol=v.relative_tolerance, box_budget=v.box_budget,
                        samples=max(256, 64 * v.multistart), seed=config.simulation.seed)
        self.cache: dict[str, ConstantBound] = {}

    # -- helpers ------------------------------------------------------------------------
    def _at_qe(self, expr: sp.Matrix) -> sp.Matrix:
        return expr.subs(self._qe_subs)

    def _options(self, name: str) -> dict:
        if name in ETA_PARTS or name == "p_derived":
            return self._bb | {"rel_tol": self._bb["rel_tol"] / 2}
        return self._bb

    def _sup_norm(self, name: str, A: sp.Matrix, what: str) -> ConstantBound:
        t = time.perf_counter()
        fn = SymmetricMatrixFunction(norm_embedding(A), self.model.q)
        res = sup_lambda_max(fn, self.region, **self._options(name))
        return self._store(name, _from_sup(
            res, f"branch and bound, {fn.arithmetic} (spectral norm as λ_max of "
                 f"[[0, A], [Aᵀ, 0]]); lower value by sampling + IPOPT", what,
            time.perf_counter() - t))

    def _store(self, name: str, c: ConstantBound) -> ConstantBound:
        self.cache[name] = c
        return c

    def get(self, name: str) -> ConstantBound:
        if name not in self.cache:
            getattr(self, name)()
        return self.cache[name]

    # -- the constants ------------------------------------------------------------------
    def lambda_min_M(self) -> ConstantBound:
        t = time.perf_counter()
        fn = SymmetricMatrixFunction(self.model.M, self.model.q)
        res = inf_lambda_min(fn, self.region, **self._bb)
        return self._store("lambda_min_M", _from_inf(
            res, f"branch and bound, {fn.arithmetic}",
            "λ_m{M} of (6): inf over Ω of the smallest eigenvalue of M(q)",
            time.perf_counter() - t))

    def lambda_max_M(self) -> ConstantBound:
        t = time.perf_counter()
        fn = SymmetricMatrixFunction(self.model.M, self.model.q)
        res = sup_lambda_max(fn, self.region, **self._bb)
        return self._store("lambda_max_M", _from_sup(
            res, f"branch and bound, {fn.arithmetic}",
            "λ_M{M} of (6): sup over Ω of the largest eigenvalue of M(q)",
            time.perf_counter() - t))

    def p_derived(self) -> ConstantBound:
        return self._sup_norm("p_derived", self.quantities.jacobian_error,
                              "sup over Ω of ‖J(q) − Ĵ(q)‖, the bound (32)")

    def p(self) -> ConstantBound:
        derived = self.get("p_derived")
        given = self.config.estimate.p
        if given == "derive":
            return self._store("p", derived)
        covered = derived.upper is not None and derived.upper <= given
        detail = (f"p = {given} given in the config (estimate.p); the tool's bound of "
                  f"sup ‖J − Ĵ‖ over Ω is {derived.upper} (attained {derived.lower})"
                  + ("" if covered else "; condition (32) checks whether the given p "
                                         "covers it"))
        return self._store("p", ConstantBound(upper=float(given), lower=float(given),
                                              witness_q=derived.witness_q,
                                              method="given (estimate.p)", rigorous=True,
                                              detail=detail, gap=0.0))

    def k_c(self) -> ConstantBound:
        """k_c of (8): sup over q ∈ Ω and unit v of ‖C(q, v)v‖, with v = u/‖u‖ and u on the
        faces u_k = 1, |u_j| ≤ 1 of the cube (C(q, v)v is quadratic in v, so opposite faces
        give the same values)."""
        t = time.perf_counter()
        model, n = self.model, self.model.n
        Cv = model.C * sp.Matrix(model.qd)
        if all(sp.simplify(e) == 0 for e in Cv):
            return self._store("k_c", ConstantBound(0.0, 0.0, list(map(float, self.q_e)),
                                                    "exact: C(q, q̇)q̇ ≡ 0", True, gap=0.0))
        best: ConstantBound | None = None
        uppers, boxes, messages = [], 0, []
        for k in range(n):
            others = [model.qd[j] for j in range(n) if j != k]
            u = [sp.S.One if j == k else model.qd[j] for j in range(n)]
            sub = dict(zip(model.qd, u))
            expr = Cv.subs(sub) / sum(x**2 for x in u)
            syms = tuple(model.q) + tuple(others)
            box = Box(np.r_[self.region.box.lower, -np.ones(n - 1)],
                      np.r_[self.region.box.upper, np.ones(n - 1)])
            region = Region(box, syms, self.region.constraints)
            fn = SymmetricMatrixFunction(norm_embedding(expr), syms)
            res = sup_lambda_max(fn, region, **self._options("k_c"))
            boxes += res.boxes
            uppers.append(res.upper)
            messages.append(f"face u_{k + 1} = 1: {res.message}")
            if best is None or (res.lower is not None and res.lower > (best.lower or -1)):
                wq = None if res.witness is None else [float(v) for v in res.witness[:n]]
                best = ConstantBound(None, float(res.lower), wq, "", True)
        upper = None if any(u is None or not math.isfinite(u) for u in uppers) else max(uppers)
        gap = None if upper is None else (upper - best.lower) / max(abs(upper), 1e-300)
        return self._store("k_c", ConstantBound(
            upper=upper, lower=best.lower, witness_q=best.witness_q,
            method=f"branch and bound over (q, u) on the faces of the unit cube, "
                   f"{fn.arithmetic}", rigorous=upper is not None,
            detail="k_c of (8): sup over Ω and unit v of ‖C(q, v)v‖. " + "; ".join(messages),
            gap=gap, boxes=boxes,
            seconds=time.perf_counter() - t))

    def _ratio(self, name: str, N: sp.Matrix, sigma, what: str) -> ConstantBound:
        t = time.perf_counter()
        D = self._at_qe(self.quantities.x_error)
        N = self._at_qe(N)
        fn = RatioFunction(N, D, self.model.q, [sp.Rational(float(v)) for v in self.q_e],
                           sigma=sigma)
        res = sup_ratio(fn, self.region, **self._bb)
        return self._store(name, _from_sup(
            res, "branch and bound; away from q_e the better of direct ball evaluation and "
                 "a second-order Taylor form of ‖N‖² − t‖s(x̃)‖², near q_e the mean-value "
                 "form ‖[∇N][∇x]⁻¹[Σ]⁻¹‖ (finite at the removable 0/0)",
            what + AT_QE, time.perf_counter() - t))

    def k_g(self) -> ConstantBound:
        return self._ratio("k_g", self.quantities.gravity_term, None,
                           "k_g of (9): sup over Ω of ‖Ĵ⁻ᵀ(q)[g(q) − g(q_e)]‖ / ‖x̃‖")

    def k_g_bar(self) -> ConstantBound:
        return self._sup_norm("k_g_bar", self._at_qe(self.quantities.gravity_term),
                              "k̄_g of (10): sup over Ω of ‖Ĵ⁻ᵀ(q)[g(q) − g(q_e)]‖" + AT_QE)

    def _jacobian_term(self) -> sp.Matrix:
        q = self.quantities
        return q.jacobian_term if self.config.verify.k_j_form == "transpose" \
            else q.jacobian_term_printed

    def k_j(self) -> ConstantBound:
        N = self._at_qe(self._jacobian_term())
        # The term at q = q_e, in ball arithmetic (float() of the SymPy value is far slower).
        at_qe = to_arb(self.model.q, N)(*(arb(float(v)) for v in self.q_e))
        if not all(e.contains(0) for e in at_qe):
            return self._store("k_j", ConstantBound(
                None, math.inf, list(map(float, self.q_e)), "analysis at q_e", False,
                detail=f"k_j of (11) read as printed (verify.k_j_form = 'printed'): the term "
                       f"is {[float(e.mid()) for e in at_qe]} ≠ 0 at q = q_e, where x̃ = 0, "
                       f"so no finite k_j exists"))
        return self._ratio("k_j", self._jacobian_term(), None,
                           "k_j of (11): sup over Ω of ‖Ĵ⁻ᵀ(q)[I − Ĵᵀ(q)Ĵ⁻ᵀ(q_e)]g(q_e)‖ / ‖x̃‖")

    def k_j_bar(self) -> ConstantBound:
        return self._sup_norm("k_j_bar", self._at_qe(self._jacobian_term()),
                              "k̄_j of (12): sup over Ω of ‖Ĵ⁻ᵀ(q)[I − Ĵᵀ(q)Ĵ⁻ᵀ(q_e)]g(q_e)‖"
                              + AT_QE)

    def mu_bar(self) -> ConstantBound:
        s = ShapingFunction.from_config(self.config.shaping("s"))
        if self.config.verify.mu_bar_form == "componentwise":
            return self._store("mu_bar", self._mu_componentwise(s))
        if len(set(zip(s.rho, s.eps))) == 1:
            sigma = _AxisShaping(s, 0)  # every axis alike
        else:
            sigma = [_AxisShaping(s, i) for i in range(s.n)]
        return self._ratio("mu_bar", self.quantities.upsilon, sigma,
                           "μ̄ of (16), norm form: sup over Ω of ‖Υ(x̃)‖ / ‖s(x̃)‖ with "
                           "Υ = Ĵ⁻ᵀ(q)g(q) − Ĵ⁻ᵀ(q_e)g(q_e) of (13)")

    def _mu_componentwise(self, s: ShapingFunction) -> ConstantBound:
        """(15) as printed: μ_i ≥ |Υ_i| / |s_i(x̃_i)|, infinite where x̃_i = 0 and Υ_i ≠ 0."""
        fU = _numpy_of(self.model.q, self._at_qe(self.quantities.upsilon))
        fx = _numpy_of(self.model.q, self._at_qe(self.quantities.x_error))
        rng = np.random.default_rng(0)
        Z = self.region.box.sample(20000, rng)
        Z = Z[self.region.feasible_mask(Z)]
        U, X = fU(*Z.T), fx(*Z.T)
        S = s.values(X)
        ratios = np.abs(U) / np.maximum(np.abs(S), 1e-300)
        k = int(np.argmax(ratios.max(axis=0)))
        return ConstantBound(
            None, float(ratios.max()), Z[k].tolist(), "sampling (a lower bound only)", False,
            detail="μ̄ of (15) read componentwise (verify.mu_bar_form = 'componentwise'): "
                   "|Υ_i| / |s_i(x̃_i)| is unbounded near the set x̃_i = 0 where Υ_i ≠ 0, "
                   "so no finite μ_i exists; the value shown is the largest sampled ratio")

    def sup_norm_Jhat_inv(self) -> ConstantBound:
        return self._sup_norm("sup_norm_Jhat_inv", self.quantities.Jhat_inv,
                              "sup over Ω of ‖Ĵ⁻¹(q)‖, in η")

    def sup_norm_Jhat_T(self) -> ConstantBound:
        return self._sup_norm("sup_norm_Jhat_T", self.model.Jhat.T,
                              "sup over Ω of ‖Ĵᵀ(q)‖, in (40) and η")

    def sup_norm_Jhat_invT_M(self) -> ConstantBound:
        return self._sup_norm("sup_norm_Jhat_invT_M", self.quantities.Jhat_invT_M,
                              "‖Ĵ⁻ᵀ(q)M(q)‖_M of Theorem 1, the sup taken over Ω")

    def sup_lambda_max_Jhat_invT_Kv_Jhat_inv(self) -> ConstantBound:
        t = time.perf_counter()
        Kv = _exact_matrix(self.config.gains()["K_v"])
        S = symmetric_part(self.quantities.Jhat_invT * Kv * self.quantities.Jhat_inv)
        fn = SymmetricMatrixFunction(S, self.model.q)
        res = sup_lambda_max(fn, self.region, **self._bb)
        return self._store("sup_lambda_max_Jhat_invT_Kv_Jhat_inv", _from_sup(
            res, f"branch and bound, {fn.arithmetic}",
            "sup over Ω of λ_M{Ĵ⁻ᵀ(q)K_vĴ⁻¹(q)}, in (34)", time.perf_counter() - t))

    def sup_abs_g_hat(self) -> ConstantBound:
        """|ĝ(q)|_max of (53): the largest sup over Ω of |ĝ_i(q)| (ĝ = scale·g); the
        per-joint values are in ``detail``."""
        t = time.perf_counter()
        scale = exact(self.config.controller.gravity_estimate.scale)
        per_axis, best = [], None
        for i in range(self.model.n):
            gi = scale * self.model.g[i]
            fn = SymmetricMatrixFunction(norm_embedding(sp.Matrix([[gi]])), self.model.q)
            res = sup_lambda_max(fn, self.region, **self._bb)
            per_axis.append(res)
            if best is None or res.lower > best.lower:
                best = res
        uppers = [r.upper for r in per_axis]
        upper = None if any(u is None for u in uppers) else max(uppers)
        self.g_hat_per_joint = uppers
        return self._store("sup_abs_g_hat", ConstantBound(
            upper, float(best.lower), None if best.witness is None else best.witness.tolist(),
            f"branch and bound per joint, {fn.arithmetic}", upper is not None,
            detail="sup over Ω of |ĝ_i(q)| per joint: " + ", ".join(
                f"{u:.6g}" if u is not None else "none" for u in uppers),
            seconds=time.perf_counter() - t))

    def eta(self) -> ConstantBound:
        return self._store("eta", compose_eta(self.config, {n: self.get(n) for n in ETA_PARTS}))

    def names(self) -> list[str]:
        names = list(CONSTANT_NAMES)
        if self.config.controller.law == "rnpid_gravity":
            names.append("sup_abs_g_hat")
        return names

    def all(self, progress: Progress | None = None, workers: int | None = None
            ) -> dict[str, ConstantBound]:
        """Every constant. With ``workers`` > 1 the independent suprema run in forked
        processes (:func:`~rnpid_verify.scaleout.forked_map`: each inherits the compiled
        functions, exits when this process dies, and Ctrl-C here terminates them); η is
        composed afterwards."""
        names = self.names()
        independent = [n for n in names if n not in ("eta", "p")] + (
            ["p_derived"] if self.config.estimate.p != "derive" else ["p"])
        independent = [n for n in independent if n not in self.cache]
        workers = _default_workers() if workers is None else workers

        def compute(k: int):
            return self.get(independent[k]), getattr(self, "g_hat_per_joint", None)

        def say(done: int, total: int) -> None:
            if progress:
                progress(f"workspace constants ({done}/{total})")

        for name, (bound, extra) in zip(independent, forked_map(
                compute, len(independent), workers, progress=say)):
            self.cache[name] = bound
            if extra is not None:
                self.g_hat_per_joint = extra
        for k, name in enumerate(names):
            if name not in self.cache and progress:
                progress(f"{name} ({k + 1}/{len(names)})")
            self.get(name)
        out = {n: self.cache[n] for n in names}
        if "p_derived" in self.cache and self.config.estimate.p != "derive":
            out["p_derived"] = self.cache["p_derived"]
        return out


CONSTANT_NAMES = ("p", "k_c", "k_g", "k_g_bar", "k_j", "k_j_bar", "mu_bar", "lambda_min_M",
                  "lambda_max_M", "sup_norm_Jhat_inv", "sup_norm_Jhat_T", "sup_norm_Jhat_invT_M",
                  "sup_lambda_max_Jhat_invT_Kv_Jhat_inv", "eta")
# The suprema η is composed of (products of two of them): computed to half the tolerance so
# that η's own gap stays within it.
ETA_PARTS = ("k_c", "p", "sup_norm_Jhat_inv", "sup_norm_Jhat_T", "sup_norm_Jhat_invT_M")

# The controller entries a constant reads (every constant reads the arm, its estimate, the
# task and Ω, the verification settings and the seed). K_p, K_I, α, τ̄ and s_I move none.
CONSTANT_INPUTS = {
    "mu_bar": ("s",),
    "eta": ("s",),
    "sup_lambda_max_Jhat_invT_Kv_Jhat_inv": ("K_v",),
}
_GAINS_NO_CONSTANT_READS = ("K_p", "K_I", "alpha", "tau_max", "s_I")


def reusable_constants(old: Config, new: Config, constants: dict[str, ConstantBound]
                       ) -> dict[str, ConstantBound]:
    """The constants of ``old`` that are the constants of ``new``: none when the two
    configurations differ anywhere but in the controller's gains and shaping functions;
    otherwise all but those that read a changed entry (:data:`CONSTANT_INPUTS`).

    A certificate of ``new`` computed afresh would recompute exactly these values (the same
    suprema over the same Ω with the same settings and seed), so reusing them is that
    certificate, not an approximation of it."""
    a, b = old.model_dump(), new.model_dump()
    ca, cb = a.pop("controller"), b.pop("controller")
    changed = {k for k in set(ca) | set(cb) if ca.get(k) != cb.get(k)}
    if a != b or not changed <= set(_GAINS_NO_CONSTANT_READS) | {"K_v", "s"}:
        return {}
    return {name: c for name, c in constants.items()
            if not changed & set(CONSTANT_INPUTS.get(name, ()))}


def _default_workers() -> int:
    return max(1, min(4, os.cpu_count() or 1))


def _numpy_of(symbols, expr):
    from ..derivations.codegen import to_numpy

    f = to_numpy(list(symbols), expr)
    return lambda *args: f(*args).reshape(len(expr), -1)


def compose_eta(config: Config, c: dict[str, ConstantBound]) -> ConstantBound:
    """η of Theorem 1 (:func:`rnpid_verify.theorem1.eta`) from its parts. The upper bound is
    computed in ball arithmetic from the upper bounds (η increases in each), the lower value
    from the attained values."""
    s = config.shaping("s")
    rho, eps = arb(repr(float(max(s["rho"])))), arb(repr(float(max(s["eps"]))))
    sqrt_n = arb(config.n).sqrt()

    def combine(vals):
        kc, p, jinv, jt, jm = (arb(v) for v in vals)
        return theorem1.eta(kc, p, jinv, jt, jm, rho, eps, sqrt_n)

    ups = [c[k].upper for k in ETA_PARTS]
    lows = [c[k].lower for k in ETA_PARTS]
    upper = float_upper(combine(ups)) if all(u is not None for u in ups) else None
    lower = float_lower(combine(lows)) if all(v is not None and math.isfinite(v)
                                             for v in lows) else None
    gap = None if upper is None or lower is None else (upper - lower) / max(abs(upper), 1e-300)
    return ConstantBound(upper=upper, lower=lower, witness_q=None,
                         method="composed from k_c, p, sup‖Ĵ⁻¹‖, sup‖Ĵᵀ‖, ‖Ĵ⁻ᵀM‖_M in ball "
                                "arithmetic", rigorous=upper is not None,
                         detail="η = k_c ρ̄ ε̄ √n sup‖Ĵ⁻¹‖ + ρ̄ (p + sup‖Ĵᵀ‖) ‖Ĵ⁻ᵀM‖_M; its lower "
                                "value combines the attained values (each attained at its own "
                                "witness, so η itself has none)", gap=gap)
