"""Command line: ``rnpid-verify CONFIG [--out DIR]``.

The one place that reads or writes files, prints, and picks exit codes (DESIGN.md):
0 certified, 1 not certified (violated or inconclusive), 2 bad input or usage,
3 internal failure, 130 interrupted (Ctrl-C; 143 for SIGTERM).

A run estimates its memory and time from the configuration first (:mod:`.budget`) and
refuses what exceeds the caps; it then writes into a staged copy of the output folder that
replaces the old one only when every file is written (:mod:`.run_folder`), so an error, a
Ctrl-C or a kill leaves the earlier outputs as they were.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
from pathlib import Path

from . import __version__, layout
from .errors import RnpidError

EXIT_CERTIFIED, EXIT_NOT_CERTIFIED, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3
SCHEDULER_TIMEOUT = 10.0  # seconds a --scheduler may take to answer


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # usage errors exit 2 with a short message, as argparse does
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"rnpid-verify: error: {message}\n")


def _size_arg(text: str) -> float:
    from .budget import parse_size

    try:
        return parse_size(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _duration_arg(text: str) -> float:
    from .budget import parse_duration

    try:
        return parse_duration(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="rnpid-verify",
        description="Check Theorem 1 of the RN-PID paper for a manipulator, its approximate "
                    "Jacobian and a set of gains; simulate the closed loop; write a "
                    "certificate and reports.",
        epilog="Exit codes: 0 certified, 1 not certified (violated or inconclusive), "
               "2 bad input, 3 internal failure. Outputs go to rnpid-out/<config stem>/ "
               "unless --out is given.")
    p.add_argument("config", help="path to the TOML configuration (see examples/)")
    p.add_argument("--out", metavar="DIR", help="output folder (default rnpid-out/<stem>/)")
    p.add_argument("--quiet", action="store_true", help="print only the final summary")
    p.add_argument("--no-stability", action="store_true",
                   help="skip the closed loop's resting points, local stability, region of "
                        "attraction and basin map")
    p.add_argument("--no-sim", action="store_true", help="skip the closed-loop simulations")
    p.add_argument("--no-design", action="store_true",
                   help="skip the fixes, sensitivity, gain synthesis and remedies")
    p.add_argument("--no-maps", action="store_true", help="skip the feasibility maps")
    p.add_argument("--no-audit", action="store_true", help="skip the audit of the proof")
    p.add_argument("--no-report", action="store_true", help="write no HTML/PDF report")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the map sweeps and Monte-Carlo campaigns on this Dask "
                        "distributed scheduler (default: the cores of this machine)")
    p.add_argument("--max-memory", metavar="SIZE", default="2G", type=_size_arg,
                   help="refuse a run whose estimated memory exceeds SIZE (default 2G)")
    p.add_argument("--max-time", metavar="DURATION", default="2h", type=_duration_arg,
                   help="refuse a run whose estimated time exceeds DURATION (default 2h)")
    p.add_argument("--version", action="version", version=f"rnpid-verify {__version__}")
    return p


CSV_EVERY = 10  # CSV files hold every 10th output sample; simulations.npz holds them all


def _write_simulations(out_dir: Path, result) -> None:
    """Simulation data: one CSV per run, all runs in one NPZ, the metrics and claims as JSON,
    and the Monte-Carlo campaign's runs and summary."""
    import dataclasses
    import json

    from .run_folder import atomic_write

    if result.campaign is not None:
        atomic_write(out_dir / layout.CAMPAIGN,
                     json.dumps(result.campaign.to_json(), indent=2, ensure_ascii=False,
                                allow_nan=False))
    if not result.simulations:
        return
    import io

    import numpy as np

    from .certificate import jsonable

    arrays, summary = {}, []
    for r in result.simulations:
        key = layout.run_key(r)
        atomic_write(out_dir / layout.run_csv(r), r.csv_text(every=CSV_EVERY))
        arrays.update({f"{key}/{k}": v for k, v in r.to_arrays().items()})
        summary.append({"run": key, "status": r.status.name, "message": r.message,
                        "seed": r.seed, "metrics": dataclasses.asdict(r.metrics)
                        if r.metrics is not None else None,
                        "facts": dataclasses.asdict(r.facts) if r.facts is not None else None})
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write(out_dir / layout.SIMULATIONS_NPZ, buf.getvalue())
    payload = {"runs": summary, "paper_claims": [dataclasses.asdict(c) for c in result.claims]}
    atomic_write(out_dir / layout.SIMULATIONS_SUMMARY,
                 json.dumps(jsonable(payload), indent=2, ensure_ascii=False, allow_nan=False))


def _scheduler_reachable(address: str) -> bool:
    """Ask the scheduler once before the long stages, so that a wrong --scheduler fails at
    once (within the timeout, whatever the peer does)."""
    from .errors import SchedulerUnreachable
    from .scaleout import check_scheduler

    try:
        check_scheduler(address, timeout=SCHEDULER_TIMEOUT)
    except SchedulerUnreachable as exc:
        print(f"rnpid-verify: {exc}", file=sys.stderr)
        return False
    return True


def _write_maps(out_dir: Path, result) -> None:
    """Each map as NPZ and CSV, and a JSON summary of all of them."""
    import json

    from .run_folder import atomic_write

    if not result.maps:
        return
    from .certificate import jsonable
    from .design.export import map_summary, write_map_csv, write_map_npz

    summaries = []
    for k, mp in enumerate(result.maps):
        npz, csv = layout.map_files(k)
        atomic_write(out_dir / npz, lambda fh, mp=mp: write_map_npz(mp, fh))
        atomic_write(out_dir / csv, lambda fh, mp=mp: write_map_csv(mp, fh))
        summaries.append({"file": npz.rsplit("/", 1)[-1].removesuffix(".npz")}
                         | map_summary(mp))
    if result.synthesis is not None:
        summaries.append({"gain_synthesis": result.synthesis.summary()})
    atomic_write(out_dir / layout.MAPS_SUMMARY,
                 json.dumps(jsonable(summaries), indent=2, ensure_ascii=False, allow_nan=False))


def _write_report(out_dir: Path, result, progress, meanwhile):
    """report.html, report.pdf (when the backend is there) and the figure files;
    ``meanwhile()`` runs while the PDF is laid out."""
    from .api import report
    from .run_folder import atomic_write

    progress("report", 0.0, "figures, HTML and PDF")
    files = report(result, meanwhile=meanwhile)
    for name, data in files.figures.items():
        atomic_write(out_dir / layout.FIGURES / name, data)
    if result.config.report.html:
        atomic_write(out_dir / layout.REPORT_HTML, files.html)
    if files.pdf is not None:
        atomic_write(out_dir / layout.REPORT_PDF, files.pdf)
    progress("report", 1.0, "report written" + ("" if files.pdf is not None
                                                 else f"; no PDF: {files.pdf_message}"))
    return files


def _printer(quiet: bool):
    def progress(stage: str, fraction: float, message: str) -> None:
        if not quiet:
            print(f"[{stage:>8}] {100 * fraction:5.1f}%  {message}", file=sys.stderr, flush=True)
    return progress


@contextlib.contextmanager
def _interruptible():
    """SIGINT and SIGTERM raise KeyboardInterrupt in the main thread, whatever handler the
    process inherited (a shell starts background jobs with SIGINT ignored); the first one
    wins, later ones are ignored while the run cleans up. Yields a dict that records which
    signal arrived."""
    caught: dict[str, int] = {}
    if threading.current_thread() is not threading.main_thread():
        yield caught
        return

    def handler(signum, frame):
        if "signal" in caught:
            return
        caught["signal"] = signum
        raise KeyboardInterrupt

    old = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield caught
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _show_warnings()
    with _interruptible() as caught:
        state: dict = {}
        try:
            return _main(args, state)
        except KeyboardInterrupt:
            sig = caught.get("signal", signal.SIGINT)
            folder = state.get("folder")
            done = folder is not None and folder.committed
            print(f"rnpid-verify: interrupted ({signal.Signals(sig).name}); " +
                  ("the new outputs were already in place" if done else
                   "earlier outputs left as they were"), file=sys.stderr)
            return 128 + int(sig)  # 130 for SIGINT, as shells report it; 143 for SIGTERM


def _show_warnings() -> None:
    """Warnings of the library (e.g. a Dask cluster that lost its workers, so that the rest
    of a sweep runs here) reach the user on standard error."""
    import logging

    log = logging.getLogger("rnpid_verify")
    if not log.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("rnpid-verify: warning: %(message)s"))
        log.addHandler(handler)
        log.setLevel(logging.WARNING)


def _main(args, state: dict) -> int:
    # NumPy, pydantic and the rest load here, not at import: `--help` stays instant.
    import dataclasses

    from .budget import check
    from .certificate import Verdict
    from .config import config_sha256, parse_config_text, read_config_text
    from .errors import ConfigError
    from .run_folder import OutputFolderError, RunFolder, atomic_write, write_stability

    config_path = Path(args.config)
    try:
        text = read_config_text(config_path)
        config = parse_config_text(text, config_path.name, folder=config_path.parent)
    except ConfigError as exc:
        print(f"rnpid-verify: bad configuration: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception:  # noqa: BLE001 - a parser bug is an internal failure, never a verdict
        return _internal_failure()
    out_dir = Path(args.out) if args.out else Path("rnpid-out") / config_path.stem
    from . import api  # heavy imports after the config is known to be good
    from .pipeline import Stages

    stages = Stages(simulate=not args.no_sim, maps=not args.no_maps, audit=not args.no_audit,
                    design=not args.no_design, scheduler=args.scheduler,
                    stability=not args.no_stability)
    try:
        check(config, stages, max_bytes=args.max_memory, max_seconds=args.max_time)
    except ConfigError as exc:
        print(f"rnpid-verify: bad configuration: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.scheduler and not _scheduler_reachable(args.scheduler):
        return EXIT_BAD_INPUT
    try:
        with RunFolder(out_dir) as folder:
            state["folder"] = folder
            result = api.run(config, config_text=text, progress=_printer(args.quiet),
                             **dataclasses.asdict(stages))
            cert = result.certificate
            payload = cert.to_json_text()
            staging = folder.staging

            def write_data() -> None:
                _write_simulations(staging, result)
                _write_maps(staging, result)
                write_stability(staging, result)

            if args.no_report:
                write_data()
                report = None
            else:   # the data files are written while the PDF is laid out
                report = _write_report(staging, result, _printer(args.quiet), write_data)
            atomic_write(staging / layout.CERTIFICATE, payload)
            folder.commit({"config_sha256": config_sha256(text),
                           "verdict": cert.verdict.value})
    except OutputFolderError as exc:
        print(f"rnpid-verify: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ConfigError as exc:
        print(f"rnpid-verify: bad configuration: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RnpidError as exc:
        print(f"rnpid-verify: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception:  # noqa: BLE001 - an internal failure is reported, not hidden
        return _internal_failure()
    try:
        _summary(result, folder.out, report)
    except BrokenPipeError:  # the reader (e.g. `| head`) went away: not an error of the run
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - keeps the exit from re-raising
    return EXIT_CERTIFIED if cert.verdict == Verdict.CERTIFIED else EXIT_NOT_CERTIFIED


def _internal_failure() -> int:
    import traceback

    traceback.print_exc()
    print("rnpid-verify: internal failure (exit 3); earlier outputs were left as they were",
          file=sys.stderr)
    return EXIT_INTERNAL


def _summary(result, out_dir: Path, report=None) -> None:
    from . import explain

    cert = result.certificate
    fails = [c for c in cert.model_checks if c.status.value != "PASS"]
    print(f"verdict: {cert.verdict.value}")
    for line in cert.summary:
        print(f"  {line}")
    if cert.verdict_reason and cert.verdict_reason not in " ".join(cert.summary):
        print(f"  {cert.verdict_reason}")
    print(f"model checks: {len(cert.model_checks) - len(fails)} pass, {len(fails)} not")
    for c in fails:
        print(f"  {c.status.value}: {c.name} {c.equation}")
    print("Assumption 1 and the model:")
    for a in cert.assumptions:
        print(f"  {a.status.value:<12} {a.name}")
    eq = cert.assumption("unique_equilibrium")
    for sol in (eq.data.get("solutions", []) if eq is not None else []):
        where = "in Ω" if sol["in_workspace"] else "outside Ω"
        print(f"               x(q) = x_d at q = {explain.fmt(sol['q'], 5)} ({sol['role']}, "
              f"{where})")
    print("conditions:")
    for row in explain.conditions_table(cert.conditions):
        print(f"  {row}")
    if cert.remedies:
        print("remedies (each certified afresh):")
        for r in cert.remedies:
            print("  " + ", ".join(f"{k} = {explain.fmt(v, 5)}" for k, v in r["changes"].items()))
    elif cert.remedies_note:
        print(f"remedies: {cert.remedies_note}")
    if cert.audit is not None:
        a = cert.audit
        gaps = sum(f["status"] == "GAP" for f in a["findings"])
        print(f"audit of the proof: {gaps} gap(s), {len(a['counterexamples'])} "
              f"counterexample(s) to V̇ ≤ 0 or V > 0")
    if cert.closed_loop is not None:
        print(cert.closed_loop["summary"])
    print(f"written: {out_dir / 'certificate.json'}")
    if result.simulations:
        print(f"written: {out_dir / 'simulations'}/ (CSV, NPZ, summary.json)")
    if result.maps:
        print(f"written: {out_dir / 'maps'}/ (NPZ, CSV, summary.json)")
    if result.stability is not None and result.stability.basin is not None:
        print(f"written: {out_dir / result.stability.basin.file}")
    if report is not None:
        if (out_dir / layout.REPORT_HTML).exists():
            print(f"written: {out_dir / 'report.html'}")
        if report.pdf is not None:
            print(f"written: {out_dir / 'report.pdf'}")
        else:
            print(f"no PDF: {report.pdf_message}")


if __name__ == "__main__":
    sys.exit(main())
