"""Best-first branch and bound for rigorous suprema over a region.

``maximize`` returns a :class:`SupResult` that carries two different kinds of number:

* ``upper`` -- a *rigorous* upper bound of the supremum: the largest rigorous box bound
  among the boxes still open when the search stops (boxes proven outside the region are
  dropped; boxes on the boundary are kept whole, which bounds a superset and stays sound);
  ``None`` when no finite bound could be established;
* ``lower`` -- a value *attained* at ``witness``, a point proven (in ball arithmetic) to be
  in the region; it comes from a dense sample, the centres of the visited boxes and an
  optional local optimiser. With ``point_lower`` it is a rigorous lower bound of the value
  at the witness, hence of the supremum.

A sampled maximum is only ever used as ``lower``; it never becomes ``upper``.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .boxes import Box, Classification, LinearPiece, Region
from .enclosure import BoxBound, RatioFunction, SymmetricMatrixFunction

__all__ = [
    "SupResult", "InfResult", "maximize", "minimize", "LambdaMaxRefiner",
    "local_maximize_lambda_max", "sup_lambda_max", "inf_lambda_min", "sup_ratio",
]

# Denominator floor of the relative gap, so that a zero supremum gives a finite gap.
_TINY = 1e-300
# Box centres are evaluated in batches of this many (one vectorised call each).
_CENTRE_BATCH = 64
# Boxes narrower than this, relative to the region's box, are not split: float bisection
# stalls near 1e-16, and a box that still needs splitting at this size sits on a singular
# point whose bound will not improve.
_MIN_REL_WIDTH = 1e-12
# At most this many candidate points are re-checked rigorously per batch of candidates.
_MAX_WITNESS_CHECKS = 32
# Constraint margin handed to IPOPT, so that its (slightly infeasible) optima still pass
# the rigorous membership test.
_NLP_CONSTRAINT_MARGIN = 1e-10


@dataclass(frozen=True)
class SupResult:
    """Result of :func:`maximize`.

    Attributes
    ----------
    upper : float or None
        Rigorous upper bound of the supremum over the region; ``None`` when no finite
        rigorous bound was established; ``-inf`` when the region is proven empty.
    lower : float
        Value attained at ``witness`` (``-inf`` if no point of the region was found).
    witness : ndarray or None
        A point proven to be in the region where ``lower`` is attained.
    boxes : int
        Number of boxes bounded.
    gap : float
        ``(upper - lower) / max(|upper|, tiny)``; ``inf`` when either is not finite.
    converged : bool
        Whether the gap met ``rel_tol`` / ``abs_tol``.
    message : str
        Why the search stopped.
    lower_rigorous : bool
        Whether ``lower`` is a rigorous lower bound of the value at ``witness``
        (``point_lower`` was given and succeeded) rather than a float evaluation.
    """

    upper: float | None
    lower: float
    witness: np.ndarray | None
    boxes: int
    gap: float
    converged: bool
    message: str
    lower_rigorous: bool = False


@dataclass(frozen=True)
class InfResult:
    """Result of :func:`minimize`: the mirror image of :class:`SupResult`.

    Attributes
    ----------
    lower : float or None
        Rigorous lower bound of the infimum (``None`` when no finite bound was found).
    upper : float
        Value attained at ``witness``.
    witness, boxes, gap, converged, message
        As in :class:`SupResult`.
    upper_rigorous : bool
        Whether ``upper`` is a rigorous upper bound of the value at ``witness``.
    """

    lower: float | None
    upper: float
    witness: np.ndarray | None
    boxes: int
    gap: float
    converged: bool
    message: str
    upper_rigorous: bool = False


def _safe_box_bound(upper_bound: Callable[[Box], float | BoxBound], box: Box) -> BoxBound:
    """``upper_bound(box)``, or ``inf`` (no bound) when it fails or is not a number.

    A bound of ``-inf`` would drop the box from the search; for a real function that is only
    true of a box outside the region, which :meth:`Region.classify` decides rigorously, so
    ``-inf`` (e.g. a float overflow of a huge negative ball) bounds nothing here.
    """
    try:
        b = upper_bound(box)
        b = b if isinstance(b, BoxBound) else BoxBound(float(b))
    except ArithmeticError:  # e.g. a ball division by zero in user code
        return BoxBound(math.inf)
    return b if math.isfinite(b.value) else BoxBound(math.inf)


# A bound of many boxes per call: (boxes, their exact polytopes or None) -> their bounds.
BatchBound = Callable[[list[Box], list[LinearPiece | None]], list[BoxBound]]
# Boxes split per iteration with a batched bound: enough children per call that NumPy's
# per-call overhead is spread thin, few enough that best-first order is kept
# (benchmarks/bench_enclosure.py).
BATCH = 64


def _safe_batch(bound: BatchBound, boxes: list[Box],
                pieces: list[LinearPiece | None]) -> list[BoxBound]:
    """``bound(boxes, pieces)`` with every non-finite value (or a failure) read as ``inf``:
    the batched counterpart of :func:`_safe_box_bound` (``-inf`` bounds nothing either)."""
    try:
        out = list(bound(boxes, pieces))
    except ArithmeticError:
        return [BoxBound(math.inf)] * len(boxes)
    if len(out) != len(boxes):
        raise ValueError(f"batch bound returned {len(out)} bounds for {len(boxes)} boxes")
    return [b if math.isfinite(b.value) else BoxBound(math.inf) for b in out]


def _negated_batch(bound: BatchBound) -> BatchBound:
    """``-bound`` of a batched bound, keeping the preferred axes."""
    def negative(boxes, pieces):
        return [BoxBound(-b.value, b.split) for b in bound(boxes, pieces)]
    return negative


def _negated(bound: Callable[[Box], float | BoxBound]) -> Callable[[Box], BoxBound]:
    """``-bound``, keeping its preferred axis."""
    def negative(box: Box) -> BoxBound:
        b = bound(box)
        return BoxBound(-b.value, b.split) if isinstance(b, BoxBound) else BoxBound(-b)
    return negative


# A bound's preferred axis is bisected unless the box is this much thinner along it than
# along its widest axis (relative to the region): then the widest is, so that no box can
# turn into a needle while the others stay wide.
_MAX_ASPECT = 2.0**16


def _bisect(box: Box, split: int | None, scale: np.ndarray) -> tuple[Box, Box]:
    rel = box.widths / scale
    if split is not None and rel[split] * _MAX_ASPECT >= rel.max():
        return box.split(axis=split)
    return box.split(scale)


def _safe_values(values: Callable[[np.ndarray], np.ndarray], Z: np.ndarray) -> np.ndarray:
    with np.errstate(all="ignore"):
        v = np.asarray(values(Z), dtype=float).reshape(-1)
    if v.shape[0] != Z.shape[0]:
        raise ValueError(f"values returned {v.shape[0]} numbers for {Z.shape[0]} points")
    return v


class _Incumbent:
    """Best attained value at a point rigorously inside the region."""

    def __init__(self, region: Region):
        self.region = region
        self.value = -math.inf
        self.z: np.ndarray | None = None

    def offer(self, Z: np.ndarray, v: np.ndarray) -> None:
        good = np.isfinite(v) & (v > self.value)
        if not np.any(good):
            return
        Zg, vg = Z[good], v[good]
        order = np.argsort(-vg, kind="stable")[:_MAX_WITNESS_CHECKS]
        for i in order:
            if self.region.contains_point(Zg[i]):
                self.value = float(vg[i])
                self.z = np.array(Zg[i], dtype=float)
                return


# Boxes a search bounds before it asks for its cap: most suprema converge sooner, and the
# reduced search costs a compilation (~0.1–0.5 s) that only a slow search repays.
CAP_AFTER_BOXES = 400


def _safe_cap(upper_cap: Callable[[], float | None]) -> float:
    """The cap, or ``inf`` (no cap) when it fails or is not a finite number."""
    try:
        c = upper_cap()
    except (ArithmeticError, ValueError):
        return math.inf
    return float(c) if c is not None and math.isfinite(c) else math.inf


def _close(upper: float, lower: float, rel_tol: float, abs_tol: float) -> bool:
    if not (math.isfinite(upper) and math.isfinite(lower)):
        return False
    return upper - lower <= rel_tol * abs(upper) + abs_tol


def _gap(upper: float, lower: float) -> float:
    if not (math.isfinite(upper) and math.isfinite(lower)):
        return math.inf
    return (upper - lower) / max(abs(upper), _TINY)


def _start(values: Callable[[np.ndarray], np.ndarray], region: Region, samples: int,
           seed: int, local_refine: Callable[[np.ndarray], np.ndarray] | None
           ) -> tuple[_Incumbent, Callable[[], None]]:
    """The incumbent of a search from ``samples`` uniform points of the region's box, its
    centre and (d ≤ 10) its vertices, refined once; and the refinement, which runs the local
    optimiser from the best point when that point is new."""
    box0, d = region.box, region.box.dim
    best = _Incumbent(region)
    parts = [box0.sample(int(samples), np.random.default_rng(seed)), box0.mid[None, :]]
    if d <= 10:
        parts.append(box0.vertices())
    Z = np.vstack(parts)
    Z = Z[region.feasible_mask(Z)]
    if Z.shape[0]:
        best.offer(Z, _safe_values(values, Z))
    refined_from: list[np.ndarray | None] = [None]

    def refine() -> None:
        if local_refine is None or best.z is None or refined_from[0] is best.z:
            return
        refined_from[0] = best.z
        try:
            z = np.asarray(local_refine(best.z.copy()), dtype=float).reshape(-1)
        except (ArithmeticError, ValueError, RuntimeError):
            return
        if z.shape == (d,) and np.all(np.isfinite(z)) and region.feasible_mask(z[None])[0]:
            best.offer(z[None, :], _safe_values(values, z[None, :]))
        refined_from[0] = best.z

    refine()
    return best, refine


def _finish(upper: float, open_boxes: bool, best: _Incumbent,
            point_lower: Callable[[np.ndarray], float] | None, boxes: int, message: str,
            rel_tol: float, abs_tol: float) -> SupResult:
    """The result of a search whose largest open bound is ``upper``: the stopping test judged
    again with the proven value at the witness (``point_lower``), and the messages."""
    converged = (not open_boxes) or _close(upper, best.value, rel_tol, abs_tol)
    if converged and message != "converged" and open_boxes:
        message = "converged"
    lower, rigorous = best.value, False
    if point_lower is not None and best.z is not None:
        pl = float(point_lower(best.z))
        if math.isfinite(pl):
            lower, rigorous = min(pl, best.value), True
            # the stopping test used float values; re-judge it with the proven one
            converged = (not open_boxes) or _close(upper, lower, rel_tol, abs_tol)
            if not converged and message == "converged":
                message = ("the float lower bound met the tolerance but its proven value "
                           "does not")
    if best.z is None:
        message += "; no point of the region was found (lower = -inf)"
    if upper == math.inf:
        message += "; no finite rigorous upper bound"
    return SupResult(upper=upper if upper < math.inf else None, lower=lower,
                     witness=best.z, boxes=boxes, gap=_gap(upper, lower),
                     converged=bool(converged and upper < math.inf), message=message,
                     lower_rigorous=rigorous)


def maximize(upper_bound: Callable[[Box], float | BoxBound],
             values: Callable[[np.ndarray], np.ndarray],
             region: Region, *,
             rel_tol: float = 1e-3, abs_tol: float = 1e-12, box_budget: int = 20000,
             samples: int = 4096,
             local_refine: Callable[[np.ndarray], np.ndarray] | None = None,
             point_lower: Callable[[np.ndarray], float] | None = None,
             boundary_upper_bound: Callable[[Box], float | BoxBound] | None = None,
             seed: int = 0, min_rel_width: float = _MIN_REL_WIDTH,
             upper_cap: Callable[[], float | None] | None = None,
             batch_bound: BatchBound | None = None, batch: int = BATCH) -> SupResult:
    """Rigorous best-first branch and bound for ``sup_{z in region} f(z)``.

    Parameters
    ----------
    upper_bound : callable Box -> float or BoxBound
        Rigorous upper bound of ``f`` over a box (``inf``/NaN allowed: no bound); a
        :class:`~.enclosure.BoxBound` also names the axis along which the box is bisected
        when it is split (by default its widest, relative to the region's box).
    values : callable (N, d) ndarray -> (N,) ndarray
        Float values of ``f`` (vectorised); non-finite values are ignored.
    region : Region
        The set to maximise over.
    rel_tol, abs_tol : float
        Stop when ``upper - lower <= rel_tol * |upper| + abs_tol``.
    box_budget : int
        Maximum number of boxes bounded.
    samples : int
        Number of uniform random points of the region's box sampled for the lower bound
        (plus its centre and vertices); points outside the region are discarded.
    local_refine : callable z0 -> z, optional
        Local optimiser started from the best point (at the start and at the end); its
        result is used only if it is in the region and better.
    point_lower : callable z -> float, optional
        Rigorous lower bound of ``f`` at a point; applied to the final witness.
    boundary_upper_bound : callable Box -> float, optional
        Used instead of ``upper_bound`` on boxes classified ``BOUNDARY``; it must bound
        ``f`` over ``box ∩ region`` (e.g. ``lambda b: fn.lambda_max_upper(b, region)``).
    seed : int
        Seed of the sampling.
    min_rel_width : float
        Boxes whose widths relative to the region's box are all below this are not split.
    upper_cap : callable () -> float or None, optional
        A rigorous upper bound of the supremum obtained another way (e.g. by the reduced
        search of :mod:`.invariance`), asked for once the search has bounded
        :data:`CAP_AFTER_BOXES` boxes without converging; the search then stops as soon as
        its lower bound meets the smaller of the cap and its own bound.
    batch_bound : callable (boxes, pieces) -> list of BoxBound, optional
        Rigorous bounds of ``f`` over many boxes in one call (e.g.
        :meth:`.batched.BatchedBound.box_bounds`), used instead of ``upper_bound`` and
        ``boundary_upper_bound``; ``pieces[i]`` is the exact polytope of a boundary box
        of a region with affine constraints (the bound may then be over the polytope
        only), else None. Each iteration then splits up to ``batch`` open boxes (the
        best ones, as long as their bounds keep the gap open) and bounds all their
        children in one call.

    Returns
    -------
    SupResult
        ``upper`` is the largest bound of the open boxes when the search stops (``None``
        if infinite); ``lower``/``witness`` the best point found.

    Notes
    -----
    When the region has affine constraints, each ``BOUNDARY`` box is first replaced by the
    bounding box of its exact polytope ``box ∩ {affine constraints}`` (dropped if that is
    empty), and the polytope's vertices join the candidate points of the lower bound.
    A child's bound is capped by its parent's. Splitting several boxes per iteration
    changes only the order of the work, never what is proved; the box budget is kept (an
    iteration splits at most as many boxes as the remaining budget allows, and at least
    one).
    """
    if not (rel_tol >= 0 and abs_tol >= 0):
        raise ValueError("maximize: rel_tol and abs_tol must be >= 0")
    if int(box_budget) < 1 or int(samples) < 0 or int(batch) < 1:
        raise ValueError("maximize: box_budget and batch must be >= 1 and samples >= 0")
    box0 = region.box
    best, refine = _start(values, region, samples, seed, local_refine)

    scale = np.where(box0.widths > 0, box0.widths, 1.0)
    cls0 = region.classify(box0)
    if cls0 is Classification.OUTSIDE:
        return SupResult(upper=-math.inf, lower=-math.inf, witness=None, boxes=0, gap=0.0,
                         converged=True, message="the region is empty (proven)")
    linear = region.has_linear_constraints

    def bound_all(kids: list[tuple[Box, Classification, LinearPiece | None]]
                  ) -> list[BoxBound]:
        if batch_bound is not None:
            return _safe_batch(batch_bound, [b for b, _, _ in kids], [p for _, _, p in kids])
        return [_safe_box_bound(boundary_upper_bound if (cls is Classification.BOUNDARY
                                                         and boundary_upper_bound)
                                else upper_bound, b) for b, cls, _ in kids]

    heap: list[tuple[float, int, Box, Classification, int | None]] = []
    root_piece = (region.linear_piece(box0)
                  if linear and cls0 is Classification.BOUNDARY else None)
    root = bound_all([(box0, cls0, root_piece)])[0]
    heapq.heappush(heap, (-root.value, 0, box0, cls0, root.split))
    boxes, counter = 1, 1
    pending: list[np.ndarray] = []
    per_step = 1 if batch_bound is None else int(batch)

    def flush() -> None:
        if pending:
            P = np.array(pending)
            pending.clear()
            P = P[region.feasible_mask(P)]
            if P.shape[0]:
                best.offer(P, _safe_values(values, P))

    message = ""
    cap = math.inf
    while True:
        if not heap:
            message = "every box was proven outside the region"
            break
        if upper_cap is not None and boxes >= CAP_AFTER_BOXES:
            flush()
            cap = _safe_cap(upper_cap)
            upper_cap = None
        top = min(-heap[0][0], cap)
        if _close(top, best.value, rel_tol, abs_tol):
            message = "converged"
            break
        if boxes >= box_budget:
            flush()
            if _close(top, best.value, rel_tol, abs_tol):
                message = "converged"
            else:
                message = f"box budget ({box_budget}) spent"
            break
        take = max(1, min(per_step, (box_budget - boxes + 1) // 2))
        kids: list[tuple[Box, Classification, LinearPiece | None]] = []
        parents: list[float] = []
        popped, too_small = 0, False
        while heap and popped < take:
            bound = min(-heap[0][0], cap)
            if popped and _close(bound, best.value, rel_tol, abs_tol):
                break  # the rest no longer keeps the gap open
            _, _, box, cls, split = heapq.heappop(heap)
            children = _bisect(box, split, scale)
            if (np.max(box.widths / scale) <= min_rel_width
                    or any(np.array_equal(c.widths, box.widths) for c in children)):
                heapq.heappush(heap, (-bound, counter, box, cls, split))
                counter += 1
                too_small = not popped
                break
            popped += 1
            for child in children:
                ccls = cls if cls is Classification.INSIDE else region.classify(child)
                if ccls is Classification.OUTSIDE:
                    continue
                piece = None
                if ccls is Classification.BOUNDARY and linear:
                    piece = region.linear_piece(child)
                    if piece is None:
                        continue
                    child = piece.box
                    # the vertices lie on Ω's boundary, where a rounded one may fall
                    # outside; their centroid lies inside the polytope
                    corners = piece.vertex_points()
                    pending.extend(corners)
                    pending.append(corners.mean(axis=0))
                kids.append((child, ccls, piece))
                parents.append(bound)
        if too_small:
            message = "a box too small to split still holds the largest bound"
            break
        for (child, ccls, _), parent, cb in zip(kids, parents, bound_all(kids)):
            boxes += 1
            # the parent's bound covers the child
            heapq.heappush(heap, (-min(cb.value, parent), counter, child, ccls, cb.split))
            counter += 1
            pending.append(child.mid)
        if len(pending) >= _CENTRE_BATCH:
            flush()

    flush()
    refine()
    if not heap:
        upper = -math.inf
    else:
        upper = min(-heap[0][0], cap)
    return _finish(upper, bool(heap), best, point_lower, boxes, message, rel_tol, abs_tol)


def minimize(lower_bound: Callable[[Box], float | BoxBound],
             values: Callable[[np.ndarray], np.ndarray],
             region: Region, *,
             point_upper: Callable[[np.ndarray], float] | None = None,
             boundary_lower_bound: Callable[[Box], float | BoxBound] | None = None,
             batch_lower_bound: BatchBound | None = None, **kwargs) -> InfResult:
    """Rigorous ``inf_{z in region} f(z)`` by :func:`maximize` of ``-f``.

    ``lower_bound(box)`` is a rigorous lower bound of ``f`` over a box; ``point_upper(z)`` an
    optional rigorous upper bound at a point; ``boundary_lower_bound`` and
    ``batch_lower_bound`` the mirrors of ``boundary_upper_bound`` and ``batch_bound``;
    other keywords as in :func:`maximize` (``local_refine`` must then *minimise* ``f``).
    """
    r = maximize(_negated(lower_bound), lambda Z: -np.asarray(values(Z), dtype=float),
                 region,
                 point_lower=(lambda z: -point_upper(z)) if point_upper is not None else None,
                 boundary_upper_bound=(_negated(boundary_lower_bound)
                                       if boundary_lower_bound is not None else None),
                 batch_bound=(_negated_batch(batch_lower_bound)
                              if batch_lower_bound is not None else None),
                 **kwargs)
    return InfResult(lower=None if r.upper is None else -r.upper, upper=-r.lower,
                     witness=r.witness, boxes=r.boxes, gap=r.gap, converged=r.converged,
                     message=r.message, upper_rigorous=r.lower_rigorous)


class LambdaMaxRefiner:
    """Local optimiser of ``lambda_max(S(z))`` (or ``lambda_min``) over a region, by IPOPT.

    Solves ``max_{z, v} v^T S(z) v`` s.t. ``v^T v = 1``, ``z`` in the region's box and
    ``h_k(z) >= margin`` (``min`` for ``sense="min"``); the NLP is built once, calls are
    cheap. Calling it with ``z0`` returns the best point, among the solver's answer and
    ``z0``, that is rigorously in the region (``z0`` on any failure; never raises on
    solver failure).

    Parameters
    ----------
    S_casadi_builder : casadi.Function or callable
        ``z (SX vector) -> S(z)`` (SX matrix), e.g. ``SymmetricMatrixFunction.casadi``.
    region : Region
    sense : {"max", "min"}
    max_iter : int
        IPOPT iteration limit.
    """

    def __init__(self, S_casadi_builder, region: Region, *, sense: str = "max",
                 max_iter: int = 200):
        if sense not in ("max", "min"):
            raise ValueError(f"sense must be 'max' or 'min', got {sense!r}")
        d = region.dim
        z = ca.SX.sym("z", d)
        S = ca.SX(S_casadi_builder(z))
        if S.size1() != S.size2():
            raise ValueError("S_casadi_builder must return a square matrix")
        n = S.size1()
        v = ca.SX.sym("v", n)
        quad = ca.mtimes([v.T, S, v])
        cons = [ca.dot(v, v) - 1] + list(region.casadi_constraints(z))
        nlp = {"x": ca.vertcat(z, v), "f": -quad if sense == "max" else quad,
               "g": ca.vertcat(*cons)}
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": int(max_iter), "error_on_fail": False}
        self._solver = ca.nlpsol("lambda_refine", "ipopt", nlp, opts)
        self._S = ca.Function("S", [z], [S])
        self._region, self._sense, self._d, self._n = region, sense, d, n
        k = len(cons) - 1
        inf = np.inf
        self._lbx = np.concatenate([region.box.lower, -inf * np.ones(n)])
        self._ubx = np.concatenate([region.box.upper, inf * np.ones(n)])
        self._lbg = np.array([0.0] + [_NLP_CONSTRAINT_MARGIN] * k)
        self._ubg = np.array([0.0] + [inf] * k)

    def _objective(self, z: np.ndarray) -> float:
        w = np.linalg.eigvalsh(np.array(self._S(z), dtype=float))
        return float(w[-1]) if self._sense == "max" else -float(w[0])

    def __call__(self, z0: np.ndarray) -> np.ndarray:
        z0 = np.asarray(z0, dtype=float).reshape(-1)
        try:
            S0 = np.array(self._S(z0), dtype=float)
            if not np.all(np.isfinite(S0)):
                return z0
            w, V = np.linalg.eigh(S0)
            v0 = V[:, -1] if self._sense == "max" else V[:, 0]
            sol = self._solver(x0=np.concatenate([z0, v0]), lbx=self._lbx, ubx=self._ubx,
                               lbg=self._lbg, ubg=self._ubg)
            z = np.clip(np.array(sol["x"], dtype=float).reshape(-1)[: self._d],
                        self._region.box.lower, self._region.box.upper)
            if not (np.all(np.isfinite(z)) and self._region.contains_point(z)):
                return z0
            f0, f1 = self._objective(z0), self._objective(z)
            return z if (math.isfinite(f1) and not f1 < f0) else z0
        except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError):
            return z0


def local_maximize_lambda_max(S_casadi_builder, region: Region,
                              z0: np.ndarray) -> np.ndarray:
    """One-shot :class:`LambdaMaxRefiner` (builds the NLP each call; reuse a refiner when
    calling repeatedly)."""
    return LambdaMaxRefiner(S_casadi_builder, region)(z0)


def _check_symbols(fn_symbols, region: Region) -> None:
    if tuple(fn_symbols) != tuple(region.symbols):
        raise ValueError(f"function variables {fn_symbols} differ from the region's "
                         f"{region.symbols}")


def sup_lambda_max(fn: SymmetricMatrixFunction, region: Region, *, local: bool = True,
                   batched: bool = True, **kwargs) -> SupResult:
    """``sup_{z in region} lambda_max(S(z))`` with the Taylor/naive bound, IPOPT refinement
    (``local=True``) and a rigorous lower bound at the witness. With ``batched`` (and when
    ``fn.batched`` exists: every entry has proved interval enclosures) the boxes are
    bounded many per call in float intervals, else one at a time in ball arithmetic; the
    two bounds are the same forms (:mod:`.batched`)."""
    _check_symbols(fn.symbols, region)
    refine = LambdaMaxRefiner(fn.casadi, region, sense="max") if local else None
    bb = fn.batched if batched else None
    return maximize(fn.lambda_max_bound, fn.lambda_max_values, region, local_refine=refine,
                    point_lower=lambda z: fn.lambda_max_at(z).lower,
                    boundary_upper_bound=lambda b: fn.lambda_max_bound(b, region),
                    batch_bound=None if bb is None else lambda bs, ps: bb.box_bounds(bs, ps),
                    upper_cap=lambda: _reduced_bound(fn, region, 1, kwargs, batched),
                    **kwargs)


def inf_lambda_min(fn: SymmetricMatrixFunction, region: Region, *, local: bool = True,
                   batched: bool = True, **kwargs) -> InfResult:
    """``inf_{z in region} lambda_min(S(z))``, the mirror of :func:`sup_lambda_max`."""
    _check_symbols(fn.symbols, region)
    refine = LambdaMaxRefiner(fn.casadi, region, sense="min") if local else None
    bb = fn.batched if batched else None
    return minimize(_lower_bound_of(fn), fn.lambda_min_values, region, local_refine=refine,
                    point_upper=lambda z: fn.lambda_min_at(z).upper,
                    boundary_lower_bound=lambda b: _lower_bound_of(fn)(b, region),
                    batch_lower_bound=None if bb is None else _negated_batch(
                        lambda bs, ps: bb.box_bounds(bs, ps, -1)),
                    upper_cap=lambda: _reduced_bound(fn, region, -1, kwargs, batched),
                    **kwargs)


def _lower_bound_of(fn: SymmetricMatrixFunction):
    """``fn.lambda_min_lower`` as a :class:`~.enclosure.BoxBound` with its preferred axis."""
    def lower(box: Box, region: Region | None = None) -> BoxBound:
        b = fn.lambda_min_bound(box, region)
        return BoxBound(-b.value, b.split)
    return lower


def _reduced_bound(fn: SymmetricMatrixFunction, region: Region, sign: int,
                   options: dict, batched: bool) -> float | None:
    """sup λ_max(S) (``sign`` 1) or −inf λ_min(S) (``sign`` −1) over Ω, bounded from above
    by the search in fewer variables of :mod:`.invariance` when S is proved constant along
    a direction; None when it is not (or Ω's image is empty)."""
    from .invariance import reduction_of

    params = fn.parameters
    red = reduction_of(fn.matrix, fn.symbols, tuple(params))
    if red is None:
        return None
    image = red.image_box(region)
    if image is None:
        return None
    reduced = SymmetricMatrixFunction(red.reduce(fn.matrix), red.kept, params)
    sub = Region(image, red.kept)
    opts = {k: v for k, v in options.items() if k != "upper_cap"}
    if sign > 0:
        res = sup_lambda_max(reduced, sub, batched=batched, **opts)
        return res.upper
    res = inf_lambda_min(reduced, sub, batched=batched, **opts)
    return None if res.lower is None else -res.lower


def sup_ratio(fn: RatioFunction, region: Region, **kwargs) -> SupResult:
    """``sup_{z in region, z != z_e} ||N(z)|| / ||sigma(D(z))||`` (no local refinement)."""
    _check_symbols(fn.symbols, region)
    return maximize(fn.ratio_bound, fn.ratio_values, region,
                    point_lower=lambda z: fn.ratio_at(z).lower,
                    boundary_upper_bound=lambda b: fn.ratio_bound(b, region), **kwargs)
