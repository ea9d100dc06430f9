"""Closed-loop simulation of the RN-PID laws (20)/(21), (46), (51) and the schemes the paper
compares them with, on the manipulator (3) or (56) with LuGre friction, actuator saturation
(17), the disturbance of (47) and measurement noise (Section 4).

Public API::

    simulate(model, config, scheme, scenario="nominal", *, seed=None, switches=None,
             options=None) -> SimResult
    run_paper_section4(model, config, *, options=None) -> list[SimResult]
    paper_claims(results) -> list[Claim]

Nothing here reads or writes files: ``SimResult.to_arrays()`` and ``SimResult.csv_text()``
give the data for the CLI to write.
"""

from .closed_loop import ClosedLoop, PlantSwitches, build_closed_loop
from .controllers import SCHEME_LABELS, SCHEMES, ControllerSpec
from .paper import Claim, paper_case, paper_claims, run_paper_section4
from .result import Metrics, SimResult, SimStatus, SimulationFailed
from .simulate import SCENARIOS, SimOptions, simulate

__all__ = ["simulate", "SimOptions", "SimResult", "SimStatus", "SimulationFailed", "Metrics",
           "PlantSwitches", "ClosedLoop", "build_closed_loop", "ControllerSpec", "SCHEMES",
           "SCHEME_LABELS", "SCENARIOS", "run_paper_section4", "paper_claims", "paper_case",
           "Claim"]
