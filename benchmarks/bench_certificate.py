"""Time the full certificate of each example given (default: the paper cases): per constant,
the time, the final relative gap and the boxes bounded; then Assumption 1 and the
conditions. Run: python benchmarks/bench_certificate.py [example.toml ...]

The baseline of the same run is the model derivation (SymPy), which every certificate pays
once; the goal is a two-link certificate in about a second once the model is
derived, and the three-link example's in 30 s, with every gap at most 1e-3.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rnpid_verify.config import load_config  # noqa: E402
from rnpid_verify.derivations.checks import model_checks  # noqa: E402
from rnpid_verify.derivations.model import build_model  # noqa: E402
from rnpid_verify.verify.certify import verify  # noqa: E402


def bench(path: Path) -> None:
    config = load_config(path)
    t0 = time.perf_counter()
    model = build_model(config)
    checks = model_checks(model, list(zip(config.workspace.q_lower, config.workspace.q_upper)))
    t_derive = time.perf_counter() - t0
    t0 = time.perf_counter()
    ver = verify(config, model, checks)
    t_cert = time.perf_counter() - t0
    print(f"\n{path.name}: verdict {ver.verdict.value}")
    print(f"  model derivation and checks  {t_derive:7.2f} s")
    for stage, s in ver.seconds.items():
        print(f"  {stage:<28} {s:7.2f} s")
    print(f"  {'constant':<40} {'time [s]':>9} {'gap':>10} {'boxes':>7}")
    for name, c in ver.constants.items():
        gap = "n/a" if c.gap is None else f"{c.gap:.2e}"
        print(f"  {name:<40} {c.seconds:9.3f} {gap:>10} {c.boxes:>7}")
    worst = max((c.gap for c in ver.constants.values() if c.gap is not None), default=0.0)
    print(f"  certificate after derivation {t_cert:7.2f} s "
          f"(ratio to derivation {t_cert / t_derive:.2f}); largest gap {worst:.2e}")


if __name__ == "__main__":
    for name in (sys.argv[1:] or ["paper_case1.toml", "paper_case2.toml"]):
        name = name if "/" in name else str(ROOT / "examples" / name)
        bench(Path(name))
