"""Start-up of the CLI: `rnpid-verify --help` against a bare interpreter (`python -c pass`),
the baseline measured in the same run (median of 9 each). Run:

    python benchmarks/bench_startup.py
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time


def median_seconds(argv: list[str], repeat: int = 9) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


if __name__ == "__main__":
    base = median_seconds([sys.executable, "-c", "pass"])
    help_ = median_seconds([sys.executable, "-m", "rnpid_verify.cli", "--help"])
    print(f"python -c pass           {base:.3f} s")
    print(f"rnpid-verify --help      {help_:.3f} s   ({help_ / base:.1f} × the bare interpreter;"
          f" {help_ - base:.3f} s of its own)")
