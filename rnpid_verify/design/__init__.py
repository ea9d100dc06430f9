"""Design questions answered with the certificate's own definitions: feasibility maps over
p and the gains, SDP gain synthesis, the ε_I tuning assistant of Section 2.3, and the
fixes, remedies and sensitivity of a certificate. Everything here evaluates the formulas
of :mod:`rnpid_verify.theorem1` and decides with :mod:`rnpid_verify.verify`."""

from .axes import UNITS, MapAxis, MapSpec, config_at
from .export import map_summary, map_to_csv, map_to_npz
from .map_result import MAP_PARAMETERS, MapResult
from .maps import DEFAULT_EXACT_BUDGET, MapContext, default_map_specs, default_maps, feasibility_map
from .synthesis import (
           GainSynthesis,
           LargestP,
           SynthesisStatus,
           largest_feasible_p,
           synthesize_gains,
)
from .tuning import EpsIInterval, TuningStatus, eps_I_interval, tune_eps_I

__all__ = ["UNITS", "MapAxis", "MapSpec", "config_at", "map_summary", "map_to_csv",
           "map_to_npz", "MAP_PARAMETERS", "MapResult", "DEFAULT_EXACT_BUDGET", "MapContext",
           "default_map_specs", "default_maps", "feasibility_map", "GainSynthesis", "LargestP",
           "SynthesisStatus", "largest_feasible_p", "synthesize_gains", "EpsIInterval",
           "TuningStatus", "eps_I_interval", "tune_eps_I"]
