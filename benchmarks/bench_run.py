"""Time a whole run (README command 1) stage by stage on each bundled 2-link example:
derive, verify, simulate, design, maps, audit, and the report with its writes.

The baseline measured in the same run is the model derivation (SymPy), which every run pays
once; each stage is printed with its time and its ratio to that baseline. Run:

    python benchmarks/bench_run.py [example.toml ...]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rnpid_verify.cli import main  # noqa: E402

EXAMPLES = ("paper_case1.toml", "certified_two_link.toml")


def bench(path: Path) -> float:
    from rnpid_verify import pipeline

    timings: dict[str, float] = {}
    run = pipeline.run

    def timed_run(*args, **kwargs):
        result = run(*args, **kwargs)
        timings.update(result.timings)
        return result

    pipeline.run = timed_run
    try:
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            code = main([str(path), "--out", out, "--quiet"])
            total = time.perf_counter() - t0
    finally:
        pipeline.run = run
    base = timings.get("derive", float("nan"))
    print(f"\n{path.name}: exit {code}, total {total:.2f} s "
          f"(ratio to derivation {total / base:.1f})")
    # the audit runs alongside the stages before it: only what the run waited for counts
    rest = total - sum(s for k, s in timings.items() if k != "audit" or "audit_wait" not in timings)
    for stage, s in [*timings.items(), ("report, writes, start-up", rest)]:
        print(f"  {stage:<26} {s:7.2f} s   {s / base:6.1f} × derivation")
    return total


if __name__ == "__main__":
    paths = [Path(p) for p in sys.argv[1:]] or [ROOT / "examples" / n for n in EXAMPLES]
    for p in paths:
        bench(p)
