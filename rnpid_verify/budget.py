"""What a run will cost, estimated from the configuration before any work starts.

Each stage's memory and time grow with a few settings (output samples × runs, grid points,
random starts, boxes). :func:`estimate` turns them into bytes and seconds with per-unit
costs measured on a 2-core reference machine (rounded up), and :func:`check` refuses a
request over the caps with a :class:`ConfigError` that names the key, the estimate and the
largest value that fits. The caps are the CLI's ``--max-memory`` and ``--max-time``
(defaults :data:`DEFAULT_MAX_BYTES` and :data:`DEFAULT_MAX_SECONDS`).

The estimates are of the peak, not the typical case: a branch and bound may stop long
before its box budget, but only the budget bounds it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .errors import ConfigError

if TYPE_CHECKING:
    from .config import Config

__all__ = ["Cost", "estimate", "check", "parse_size", "parse_duration",
           "DEFAULT_MAX_BYTES", "DEFAULT_MAX_SECONDS"]

DEFAULT_MAX_BYTES = 2 * 1024**3     # 2 GiB: a shared machine's fair share
DEFAULT_MAX_SECONDS = 2 * 3600.0    # 2 h

BASE_BYTES = 400e6                  # the interpreter with NumPy, SymPy, CasADi, matplotlib
# Simulation: a kept run stores about 10n + 1 float64 series per output sample (twice while
# it is written); one run's integration holds about 1 kB per joint and sample transiently.
SIM_KEPT_BYTES_PER_SERIES = 16.0
SIM_TRANSIENT_BYTES_PER_JOINT = 1100.0
SIM_SECONDS_PER_RUN = 1.5
SIM_SECONDS_PER_SAMPLE = 3e-5
SIGNAL_BYTES_PER_VALUE = 40.0       # a generated signal and its interpolation tables
SIGNAL_SECONDS_PER_SWITCH = 2e-5    # the integrator restarts at every sample of τ_d
CAMPAIGN_BYTES_PER_RUN = 4e3        # one run's summary; variants are built in batches
CAMPAIGN_SECONDS_PER_RUN = 4.0      # model, compiled step and 20 s of simulation
# Verification: (64 · multistart) random points per supremum, each with an n×n matrix and
# its eigenvalues in a few float64 copies; every box of a branch and bound ~2 kB.
SAMPLES_PER_START = 64
SAMPLE_COPIES = 4
BOX_BYTES = 2e3
BOX_SECONDS = 5e-4
SUPREMA = 16                        # the constants and the conditions' searches
SAMPLE_SECONDS = 2e-6
MAP_SECONDS = 60.0                  # the per-value branch and bounds of a map
# Stability: 3ⁿ modes of the resting-point search, each up to stability.box_budget boxes of
# about 1 ms (n = 2; the ball evaluations grow as n³); the region of attraction's few
# thousand boxes; basin runs of stability.basin_t_final each.
REST_BOX_SECONDS = 1e-3
REST_BOX_BYTES = 1e3
ROA_SECONDS = 10.0
BASIN_SECONDS_PER_SIMULATED_SECOND = 5e-3
BASIN_BYTES_PER_RUN = 2e3
MAP_SECONDS_PER_POINT = 3e-5


@dataclass(frozen=True)
class Cost:
    """The estimated peak memory [bytes] and time [s] of one part of a run, the config key
    that drives it, and what it is in words."""

    stage: str
    key: str
    bytes: float
    seconds: float
    what: str


def _sim_costs(config: Config, stages) -> list[Cost]:
    from .sim.paper import section4_plan

    sim, n = config.simulation, config.n
    out: list[Cost] = []
    if not (stages is None or stages.simulate):
        return out
    runs = len(section4_plan(config)) if sim.schemes else 0
    samples = math.floor(sim.t_final / sim.dt_output) + 1
    if runs:
        per_sample = runs * (10 * n + 1) * SIM_KEPT_BYTES_PER_SERIES + \
            SIM_TRANSIENT_BYTES_PER_JOINT * n
        key = "simulation.dt_output" if sim.dt_output < 1e-3 else "simulation.t_final"

        out.append(Cost("simulate", key, samples * per_sample,
                        runs * (SIM_SECONDS_PER_RUN + samples * SIM_SECONDS_PER_SAMPLE),
                        f"{runs} runs × {_count(samples)} output samples "
                        f"(t_final = {sim.t_final:g} s, dt_output = {sim.dt_output:g} s)"))
        perturbed = "perturbed" in sim.scenarios
        for key, rate, values in (("simulation.disturbance.sample_rate",
                                   sim.disturbance.sample_rate, n),
                                  ("simulation.noise.sample_rate", sim.noise.sample_rate, 3 * n)):
            if not perturbed:
                continue
            switches = sim.t_final * rate

            out.append(Cost("simulate", key, switches * values * SIGNAL_BYTES_PER_VALUE,
                            runs * switches * SIGNAL_SECONDS_PER_SWITCH,
                            f"{_count(switches)} samples of the signal over "
                            f"t_final = {sim.t_final:g} s at {rate:g} Hz"))
    c = sim.campaign.runs
    if c:
        out.append(Cost("campaign", "simulation.campaign.runs", c * CAMPAIGN_BYTES_PER_RUN,
                        c * CAMPAIGN_SECONDS_PER_RUN, f"{_count(c)} Monte-Carlo runs"))
    return out


def _verify_costs(config: Config) -> list[Cost]:
    v, n = config.verify, config.n
    samples = SAMPLES_PER_START * v.multistart
    per_sample = (n + 3 * n * n) * 8.0 * SAMPLE_COPIES
    return [
        Cost("verify", "verify.multistart", samples * per_sample,
             SUPREMA * samples * SAMPLE_SECONDS * n * n,
             f"{_count(samples)} random points per supremum (64 × multistart)"),
        Cost("verify", "verify.box_budget", v.box_budget * BOX_BYTES,
             SUPREMA * v.box_budget * BOX_SECONDS,
             f"up to {_count(v.box_budget)} boxes per branch and bound "
             f"({SUPREMA} of them)"),
    ]


def _map_costs(config: Config, stages) -> list[Cost]:
    if not config.maps.enabled or not (stages is None or stages.maps):
        return []
    try:
        from .design.maps import map_memory_bytes
    except ImportError:  # pragma: no cover - the estimate lives with the maps
        return []
    r = config.maps.resolution
    return [Cost("maps", "maps.resolution", map_memory_bytes(config, r),
                 MAP_SECONDS + 2 * r * r * MAP_SECONDS_PER_POINT,
                 f"two maps of {r} × {r} points")]


def _stability_costs(config: Config, stages) -> list[Cost]:
    st, n = config.stability, config.n
    if not st.enabled or not (stages is None or stages.stability):
        return []
    from .stability import BASIN_T_FINAL_RANGE

    modes = 3 ** n
    runs = st.basin_resolution ** 2
    t_basin = st.basin_t_final if st.basin_t_final is not None else BASIN_T_FINAL_RANGE[1]
    return [
        Cost("stability", "stability.box_budget", st.box_budget * REST_BOX_BYTES,
             modes * st.box_budget * REST_BOX_SECONDS * (n / 2) ** 3 + ROA_SECONDS,
             f"up to {_count(st.box_budget)} boxes in each of the {modes} modes of the "
             f"resting-point search"),
        Cost("stability", "stability.basin_resolution", runs * BASIN_BYTES_PER_RUN,
             runs * t_basin * BASIN_SECONDS_PER_SIMULATED_SECOND,
             f"a basin map of {st.basin_resolution} × {st.basin_resolution} simulated "
             f"starts of up to {t_basin:g} s"),
    ]


def estimate(config: Config, stages=None) -> list[Cost]:
    """The costs of every stage that ``stages`` (a :class:`~rnpid_verify.pipeline.Stages`;
    None: all) will run."""
    return (_verify_costs(config) + _stability_costs(config, stages)
            + _sim_costs(config, stages) + _map_costs(config, stages))


def check(config: Config, stages=None, *, max_bytes: float = DEFAULT_MAX_BYTES,
          max_seconds: float = DEFAULT_MAX_SECONDS) -> list[Cost]:
    """The costs, or :class:`ConfigError` when the run would exceed a cap.

    Stages run one after the other and keep their results (the report needs them), so
    both memory and time add up over the stages. The refusal names the key of the part
    that costs most, and what it allows is the value of that key at which the whole run
    fits (the other settings as they are)."""
    costs = estimate(config, stages)
    over = _over(costs, max_bytes, max_seconds)
    if over is None:
        return costs
    worst, memory = over
    total = sum(c.bytes if memory else c.seconds for c in costs)
    if memory:
        what = f"would bring the run to about {_size(BASE_BYTES + total)} of memory"
        limit = f"the memory cap is {_size(max_bytes)} (--max-memory)"
    else:
        what = f"would take about {_duration(total)} in all"
        limit = f"the time cap is {_duration(max_seconds)} (--max-time)"
    raise ConfigError(f"{worst.what} {what}; {limit}; allowed: "
                      f"{_allowed(config, stages, worst.key, max_bytes, max_seconds)}",
                      worst.key)


def _over(costs: list[Cost], max_bytes: float, max_seconds: float):
    """(the costliest part, True for memory / False for time) of the first cap exceeded."""
    for memory, room in ((True, max_bytes - BASE_BYTES), (False, max_seconds)):
        part = (lambda c: c.bytes) if memory else (lambda c: c.seconds)
        if costs and sum(map(part, costs)) > room:
            return max(costs, key=part), memory
    return None


# How each key can be lowered (raised, for dt_output) towards a run that fits: the far end
# of its range, whether it is a count, its unit.
_RANGES = {
    "simulation.dt_output": (lambda c: c.simulation.t_final, False, "s"),
    "simulation.t_final": (lambda c: c.simulation.dt_output, False, "s"),
    "simulation.disturbance.sample_rate": (lambda c: 1e-3, False, "Hz"),
    "simulation.noise.sample_rate": (lambda c: 1e-3, False, "Hz"),
    "simulation.campaign.runs": (lambda c: 0, True, "runs"),
    "verify.multistart": (lambda c: 1, True, ""),
    "verify.box_budget": (lambda c: 1, True, ""),
    "maps.resolution": (lambda c: 2, True, "points per axis"),
    "stability.box_budget": (lambda c: 1, True, ""),
    "stability.basin_resolution": (lambda c: 2, True, "starts per axis"),
}


def _with(config: Config, key: str, value) -> Config:
    """``config`` with the dotted ``key`` set to ``value`` (not validated: for estimates)."""
    head, _, rest = key.partition(".")
    if not rest:
        return config.model_copy(update={head: value})
    return config.model_copy(update={head: _with(getattr(config, head), rest, value)})


def _allowed(config: Config, stages, key: str, max_bytes: float, max_seconds: float) -> str:
    """The value of ``key`` closest to its present one at which the whole run fits the caps,
    found by bisection on the estimate, as "at most V" (or "at least V" for dt_output)."""
    far_end, count, unit = _RANGES[key]
    here = _value(config, key)
    far = far_end(config)

    def fits(v) -> bool:
        return _over(estimate(_with(config, key, v), stages), max_bytes, max_seconds) is None
    rest = _over(estimate(_with(config, key, far), stages), max_bytes, max_seconds)
    if rest is not None:
        other, memory = rest
        return (f"no value of {key} alone; the rest of the run exceeds the "
                f"{'memory' if memory else 'time'} cap already, most of all {other.what} "
                f"({other.key})")
    good, bad = far, here
    for _ in range(60):
        if count and abs(bad - good) <= 1:
            break
        mid = (good + bad) // 2 if count else math.sqrt(good * bad) if good > 0 else bad / 2
        good, bad = (mid, bad) if fits(mid) else (good, mid)
    if not count:
        good = _round_towards(good, up=key == "simulation.dt_output")
    side = "at least" if key == "simulation.dt_output" else "at most"
    return f"{side} {_count(good)}{' ' + unit if unit else ''}"


def _value(config: Config, key: str):
    node = config
    for part in key.split("."):
        node = getattr(node, part)
    return node


def _round_towards(x: float, *, up: bool) -> float:
    """``x`` to 3 significant digits, rounded away from the limit (up or down)."""
    if x <= 0:
        return 0.0
    step = 10.0 ** (math.floor(math.log10(x)) - 2)
    return (math.ceil if up else math.floor)(x / step) * step


def _count(x: float) -> str:
    if x != int(x):
        return f"{x:.3g}"
    return f"{x:,.0f}" if x < 1e15 else f"{x:.3g}"


def _size(b: float) -> str:
    for unit, k in (("TiB", 1024**4), ("GiB", 1024**3), ("MiB", 1024**2)):
        if b >= 1000 * k / 1024:   # 1000 MiB reads as 0.977 GiB, not 1e+03 MiB
            return f"{b / k:.3g} {unit}"
    return f"{b / 1024:.3g} KiB"


def _duration(s: float) -> str:
    if s >= 86400 * 365:
        return f"{s / (86400 * 365):.3g} years"
    if s >= 3600:
        return f"{s / 3600:.3g} h"
    return f"{s / 60:.3g} min" if s >= 60 else f"{s:.3g} s"


_SIZE = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*([kKmMgGtT]?)[iI]?[bB]?\s*$")
_DURATION = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*(s|m|min|h)?\s*$")


def parse_size(text: str) -> float:
    """'2G', '512M', '1.5GB', '3000000' → bytes (binary units)."""
    m = _SIZE.match(text)
    if not m:
        raise ValueError(f"not a size: {text!r} (e.g. 2G, 512M)")
    return float(m.group(1)) * 1024 ** " KMGT".index(m.group(2).upper() or " ")


def parse_duration(text: str) -> float:
    """'90s', '30m', '2h', '600' → seconds."""
    m = _DURATION.match(text)
    if not m:
        raise ValueError(f"not a duration: {text!r} (e.g. 600, 30m, 2h)")
    return float(m.group(1)) * {None: 1, "s": 1, "m": 60, "min": 60, "h": 3600}[m.group(2)]
