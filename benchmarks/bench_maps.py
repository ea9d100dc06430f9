"""Benchmark of the feasibility maps (issue 5): a 500 × 500 map over (K_p, K_v) with cached
constants, against the naive baseline of one full certificate (``verify``) per point,
measured on a few points of the same grid in the same run.

Timed separately:

1. the map context: Assumption 1 and the gain-independent workspace constants (once per
   configuration, shared by every map);
2. the first map: includes the one-off (33) set-up (sup λ_max(Ĝ) by branch and bound,
   witness pairs from a sample of Ω);
3. the map again with everything cached (the steady state of a sweep of maps);
4. the map with branch-and-bound refinement of the points of (33) the cheap tests leave
   undecided (``exact_budget`` runs);
5. the baseline: ``verify`` on the modified configuration at a few grid points, whose
   statuses are also compared with the map's.

Run:

    python benchmarks/bench_maps.py [--config examples/certified_two_link.toml]
        [--resolution 500] [--baseline-points 3] [--exact-budget 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rnpid_verify.certificate import Verdict  # noqa: E402
from rnpid_verify.config import load_config  # noqa: E402
from rnpid_verify.design import (  # noqa: E402
    MapAxis,
    MapContext,
    MapSpec,
    feasibility_map,
)
from rnpid_verify.design.maps import map_ranges  # noqa: E402
from rnpid_verify.verify.certify import verify  # noqa: E402

GOAL_SECONDS = 5.0


def _counts(res, label):
    st = res.statuses[label]
    return {s: int((st == s).sum()) for s in ("HOLDS", "FAILS", "INCONCLUSIVE")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default=str(ROOT / "examples" / "certified_two_link.toml"))
    ap.add_argument("--resolution", type=int, default=500)
    ap.add_argument("--baseline-points", type=int, default=3)
    ap.add_argument("--exact-budget", type=int, default=2)
    args = ap.parse_args(argv)

    config = load_config(args.config)
    n = args.resolution
    t = time.perf_counter()
    ctx = MapContext.build(config)
    t_ctx = time.perf_counter() - t
    ranges = map_ranges(ctx)
    spec = MapSpec(f"{n}x{n} over (K_p, K_v)", MapAxis.log("K_p", *ranges["K_p"], n),
                   MapAxis.log("K_v", *ranges["K_v"], n))
    points = n * n

    t = time.perf_counter()
    first = feasibility_map(ctx, spec, exact_budget=0)
    t_first = time.perf_counter() - t
    warm = []
    for _ in range(3):
        t = time.perf_counter()
        res = feasibility_map(ctx, spec, exact_budget=0)
        warm.append(time.perf_counter() - t)
    t_warm = min(warm)
    t = time.perf_counter()
    refined = feasibility_map(ctx, spec, exact_budget=args.exact_budget)
    t_refined = time.perf_counter() - t

    rng = np.random.default_rng(0)
    picks = list(zip(rng.integers(0, n, args.baseline_points),
                     rng.integers(0, n, args.baseline_points)))
    t_base, agree, decided = [], 0, 0
    for iy, ix in picks:
        cfg = ctx.config_at(K_p=float(res.x[ix]), K_v=float(res.y[iy]))
        t = time.perf_counter()
        v = verify(cfg, ctx.model, list(ctx.checks))
        t_base.append(time.perf_counter() - t)
        cert = {c.id: c.status.value for c in v.conditions}
        for lab, st in refined.statuses.items():
            if lab in cert and st[iy, ix] != "INCONCLUSIVE":
                decided += 1
                agree += st[iy, ix] == cert[lab]
        assert refined.certified[iy, ix] <= (v.verdict is Verdict.CERTIFIED)
    per_cert = float(np.mean(t_base))

    print(f"configuration: {config.name} ({args.config})")
    print(f"map: {spec.name}, {points} points, log-spaced K_p in {ranges['K_p']}, "
          f"K_v in {ranges['K_v']}")
    print(f"map context (Assumption 1 + workspace constants, once): {t_ctx:8.2f} s")
    print(f"first map (incl. one-off (33) set-up):                  {t_first:8.3f} s  "
          f"{points / t_first:12.0f} points/s")
    print(f"map with cached constants (best of {len(warm)}):               {t_warm:8.3f} s  "
          f"{points / t_warm:12.0f} points/s")
    print(f"map with (33) refinement, exact_budget={args.exact_budget}:             "
          f"{t_refined:8.3f} s  {points / t_refined:12.0f} points/s")
    print(f"naive baseline, verify per point (mean of {len(t_base)}):         {per_cert:8.2f} s  "
          f"{1 / per_cert:12.4f} points/s")
    print(f"ratio, cached map vs baseline:  {(points / t_warm) * per_cert:14.4g}x")
    print(f"ratio, first map vs baseline:   {(points / t_first) * per_cert:14.4g}x")
    print(f"naive estimate for the whole map: {points * per_cert / 3600:.1f} h")
    goal = "met" if t_warm < GOAL_SECONDS else "NOT met"
    print(f"goal, {points}-point map in under {GOAL_SECONDS:g} s with cached constants: "
          f"{goal} ({t_warm:.2f} s; first map {t_first:.2f} s)")
    print(f"baseline agreement: {agree}/{decided} decided statuses equal at {len(picks)} "
          f"points")
    for lab in first.statuses:
        c0, c1 = _counts(first, lab), _counts(refined, lab)
        extra = "" if c0 == c1 else f"  -> refined {c1}"
        print(f"  {lab:22s} {c0}{extra}")
    print(f"certified points: {int(first.certified.sum())} (refined "
          f"{int(refined.certified.sum())})")
    return 0 if agree == decided else 1


if __name__ == "__main__":
    sys.exit(main())
