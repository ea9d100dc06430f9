"""Benchmark of the stability stage (issue 15): its wall time split between the resting
points, their local stability, the region of attraction and the basin map, on the two-link
examples, with the ratio to the certificate (derivation and verification) measured in the
same process as the baseline. Run:

    python benchmarks/bench_stability.py [--example NAME ...] [--no-basin]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rnpid_verify.config import load_config  # noqa: E402
from rnpid_verify.derivations.checks import model_checks  # noqa: E402
from rnpid_verify.derivations.model import build_model  # noqa: E402
from rnpid_verify.scaleout import ForkedExecutor  # noqa: E402
from rnpid_verify.stability import analyse  # noqa: E402
from rnpid_verify.verify.certify import verify  # noqa: E402

EXAMPLES = ("certified_two_link", "paper_case1", "pelican")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--example", nargs="*", default=list(EXAMPLES))
    ap.add_argument("--no-basin", action="store_true", help="leave out the basin map")
    args = ap.parse_args(argv)
    for name in args.example:
        config = load_config(ROOT / "examples" / f"{name}.toml")
        t = time.perf_counter()
        model = build_model(config)
        checks = model_checks(model, list(zip(config.workspace.q_lower,
                                               config.workspace.q_upper)))
        ver = verify(config, model, checks)
        baseline = time.perf_counter() - t
        t = time.perf_counter()
        with ForkedExecutor() as executor:   # as `rnpid-verify` runs the stage
            res = analyse(config, model, ver, executor=executor, basin=not args.no_basin)
        wall = time.perf_counter() - t
        parts = ", ".join(f"{k} {v:.2f} s" for k, v in res.seconds.items())
        print(f"{name}: stability stage {wall:.2f} s = {wall / baseline:.2f} × the "
              f"certificate's {baseline:.2f} s [{parts}]")
        for e in res.equilibria:
            roa = e.region_of_attraction
            print(f"    {e.kind.value:18s} q = {[round(v, 4) for v in e.q]}, "
                  f"|x̃| = {e.x_error_m:.3g} m, local {e.local_stability.status.value}"
                  + (f", c = {roa.level:.3g} ({roa.boxes} boxes)"
                     if roa is not None and roa.level else ""))
        if res.basin is not None:
            b = res.basin
            print(f"    basin {b.grid[0]}×{b.grid[1]} over {b.t_final:g} s: "
                  f"{100 * b.fraction_converged:.1f} % reach x_d, "
                  f"{100 * b.fraction_left_workspace:.1f} % leave Ω")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
