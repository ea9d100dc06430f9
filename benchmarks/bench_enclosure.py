"""Time one box bound: the ball bound ``SymmetricMatrixFunction.lambda_max_upper`` (the
baseline, timed in the same run) against :class:`rnpid_verify.verify.batched.BatchedBound`
at batch sizes 1, 16, 256 and 4096, in µs per box, on the workspace functions of each
example; then how tight the batched bound is relative to the ball bound on the same boxes,
and (unless ``--no-search``) one branch and bound per function with each bound (the
batched one is the default of ``sup_lambda_max``).

Run: python benchmarks/bench_enclosure.py [example.toml ...] [--no-search]

Each timing is the best of a few repeats (the machine may be shared); the boxes are random
sub-boxes of Ω's bounding box of relative widths 2^-3 to 2^-9, the sizes a search visits.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import sympy as sp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rnpid_verify.config import load_config  # noqa: E402
from rnpid_verify.derivations.model import build_model  # noqa: E402
from rnpid_verify.derivations.quantities import bound_quantities  # noqa: E402
from rnpid_verify.verify.batched import BatchedBound  # noqa: E402
from rnpid_verify.verify.boxes import Box  # noqa: E402
from rnpid_verify.verify.branch_and_bound import sup_lambda_max  # noqa: E402
from rnpid_verify.verify.enclosure import SymmetricMatrixFunction, norm_embedding  # noqa: E402
from rnpid_verify.verify.workspace import workspace_region  # noqa: E402

BATCH_SIZES = (1, 16, 256, 4096)
BASELINE_BOXES = 400
REPEATS = 3


def _functions(model, quantities) -> dict[str, SymmetricMatrixFunction]:
    M, Jinv = model.M, quantities.Jhat_inv
    return {
        "sup_norm_Jhat_inv (4x4 embedding)": SymmetricMatrixFunction(norm_embedding(Jinv),
                                                                     model.q),
        "sup_norm_Jhat_invT_M (4x4 embedding)": SymmetricMatrixFunction(
            norm_embedding(quantities.Jhat_invT_M), model.q),
        "lambda_max_M (2x2)": SymmetricMatrixFunction(M, model.q),
        "[[M, Jinv], [Jinv^T, M]] (4x4, LDL^T)": SymmetricMatrixFunction(
            sp.Matrix(sp.BlockMatrix([[M, Jinv], [Jinv.T, M]])), model.q),
    }


def _boxes(box: Box, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    w = box.widths * 2.0 ** -rng.uniform(3, 9, (n, 1))
    c = rng.uniform(box.lower + w / 2, box.upper - w / 2)
    return c - w / 2, c + w / 2


def _best(work, *args) -> float:
    """The shortest of REPEATS runs of ``work(*args)``, in seconds."""
    best = np.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        work(*args)
        best = min(best, time.perf_counter() - t0)
    return best


def _ball_bounds(fn: SymmetricMatrixFunction, boxes: list[Box]) -> np.ndarray:
    return np.array([fn.lambda_max_upper(b) for b in boxes])


def _batched_bounds(bound: BatchedBound, chunks) -> list[np.ndarray]:
    return [bound.lambda_max_upper(a, b) for a, b in chunks]


def bench(path: Path, search: bool) -> None:
    config = load_config(path)
    model = build_model(config)
    quantities = bound_quantities(model)
    region = workspace_region(config, model, quantities)
    rng = np.random.default_rng(0)
    print(f"\n{path.name}: Ω's box {region.box.lower} to {region.box.upper}")
    for name, fn in _functions(model, quantities).items():
        t0 = time.perf_counter()
        bound = BatchedBound(fn)
        t_build = time.perf_counter() - t0
        L, U = _boxes(region.box, max(BATCH_SIZES), rng)
        boxes = [Box(a, b) for a, b in zip(L[:BASELINE_BOXES], U[:BASELINE_BOXES])]
        ball = _ball_bounds(fn, boxes)
        base = _best(_ball_bounds, fn, boxes) / len(boxes) * 1e6
        print(f"  {name}: BatchedBound built in {t_build:.2f} s")
        print(f"    {'bound':<22} {'µs/box':>9} {'speed-up':>9}")
        print(f"    {'ball (baseline)':<22} {base:9.1f} {1.0:9.1f}")
        for size in BATCH_SIZES:
            count = BASELINE_BOXES if size == 1 else max(size, 1024)
            chunks = [(L[i:i + size], U[i:i + size]) for i in range(0, count, size)]
            t = _best(_batched_bounds, bound, chunks)
            us = t / count * 1e6
            print(f"    {f'batched, batch {size}':<22} {us:9.1f} {base / us:9.1f}")
        ub = bound.lambda_max_upper(L[:BASELINE_BOXES], U[:BASELINE_BOXES])
        both = np.isfinite(ub) & np.isfinite(ball)
        ratio = ub[both] / ball[both]
        q = np.quantile(ratio, [0.0, 0.01, 0.5, 0.99, 1.0])
        print(f"    batched / ball bound on {both.sum()} boxes: min {q[0]:.6f}  1% {q[1]:.6f}  "
              f"median {q[2]:.9f}  99% {q[3]:.9f}  max {q[4]:.9f}; "
              f"infinite: ball {np.sum(~np.isfinite(ball))}, batched {np.sum(~np.isfinite(ub))}")
        if search and "LDL" not in name:
            t0 = time.perf_counter()
            ref = sup_lambda_max(fn, region, local=False, batched=False)
            t_ref = time.perf_counter() - t0
            t0 = time.perf_counter()
            res = sup_lambda_max(fn, region, local=False)
            t_res = time.perf_counter() - t0
            print(f"    search (rel_tol 1e-3): one box per call (ball) {t_ref:.2f} s, "
                  f"{ref.boxes} boxes, upper {ref.upper:.9g}; batched {t_res:.2f} s, "
                  f"{res.boxes} boxes, upper {res.upper:.9g} (ratio {t_ref / t_res:.1f})")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    for example in (args or ["paper_case1.toml", "certified_two_link.toml"]):
        bench(ROOT / "examples" / example, search="--no-search" not in sys.argv)
