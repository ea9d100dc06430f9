"""The names of the files a run writes in its output folder, in one place: the CLI writes
them and the report links to them (no file is opened here)."""

from __future__ import annotations

__all__ = ["CERTIFICATE", "REPORT_HTML", "REPORT_PDF", "SIMULATIONS", "SIMULATIONS_NPZ",
           "SIMULATIONS_SUMMARY", "CAMPAIGN", "MAPS_SUMMARY", "run_key", "run_csv",
           "map_files", "FIGURES"]

CERTIFICATE = "certificate.json"
REPORT_HTML = "report.html"
REPORT_PDF = "report.pdf"
SIMULATIONS = "simulations"
SIMULATIONS_NPZ = f"{SIMULATIONS}/simulations.npz"
SIMULATIONS_SUMMARY = f"{SIMULATIONS}/summary.json"
CAMPAIGN = f"{SIMULATIONS}/campaign.json"
MAPS_SUMMARY = "maps/summary.json"
FIGURES = "figures"


def run_key(result) -> str:
    """The stem of one run's files: variant, scheme and scenario."""
    return f"{result.variant}__{result.scheme}__{result.scenario}"


def run_csv(result) -> str:
    return f"{SIMULATIONS}/{run_key(result)}.csv"


def map_files(index: int) -> tuple[str, str]:
    """(NPZ, CSV) of the map with 0-based ``index``."""
    stem = f"maps/map{index + 1}"
    return f"{stem}.npz", f"{stem}.csv"
