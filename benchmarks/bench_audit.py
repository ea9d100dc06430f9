"""Benchmark of the proof audit (issue 7): wall time of ``audit`` on the shipped examples.

For each example: verify once (the certificate's constants), then audit with the default
settings and, with ``--thorough``, the thorough ones; print the time per check group and a
one-line summary of every finding. Run:

    python benchmarks/bench_audit.py [--thorough] [--example NAME ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rnpid_verify.audit import audit  # noqa: E402
from rnpid_verify.config import load_config  # noqa: E402
from rnpid_verify.derivations.checks import model_checks  # noqa: E402
from rnpid_verify.derivations.model import build_model  # noqa: E402
from rnpid_verify.verify.certify import verify  # noqa: E402

EXAMPLES = ("certified_two_link", "paper_case1")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--thorough", action="store_true", help="also time the thorough audit")
    ap.add_argument("--example", nargs="*", default=list(EXAMPLES))
    args = ap.parse_args(argv)
    for name in args.example:
        config = load_config(ROOT / "examples" / f"{name}.toml")
        model = build_model(config)
        checks = model_checks(model, list(zip(config.workspace.q_lower,
                                               config.workspace.q_upper)))
        t = time.perf_counter()
        ver = verify(config, model, checks)
        print(f"{name}: verdict {ver.verdict.value}, verify {time.perf_counter() - t:.1f} s")
        for thorough in ((False, True) if args.thorough else (False,)):
            t = time.perf_counter()
            res = audit(config, model, ver, thorough=thorough)
            wall = time.perf_counter() - t
            groups = ", ".join(f"{k} {v:.2f}" for k, v in res.seconds.items() if k != "total")
            print(f"  audit ({'thorough' if thorough else 'default'}): {wall:.2f} s [{groups}]")
            for f in res.findings:
                print(f"    {f.status.value:15s} {f.step:6s} {f.name}")
            print(f"    proof_holds = {res.proof_holds}; {len(res.counterexamples)} "
                  f"counterexample(s), {len(res.bound_violations)} bound violation(s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
