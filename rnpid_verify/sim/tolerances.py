"""Named numerical constants of the simulation part, each with the reason for its value.

One home (STYLE.md, pattern 5): the integrators, the metrics and the paper-claims table read
their thresholds from here.
"""

from __future__ import annotations

__all__ = [
    "TIME_GRID_TOL", "SATURATION_REL_TOL", "DIVERGENCE_BOUND", "CVODES_MAX_STEPS",
    "CVODES_SEGMENT_OUTPUTS", "ROSENBROCK_SUBSTEPS", "CONDITIONAL_INTEGRATION_LAYER",
    "SETTLING_BAND", "RISE_LOW", "RISE_HIGH",
    "STEADY_STATE_WINDOW", "CLAIM_CONVERGED_ERROR", "CLAIM_OVERSHOOT_MARGIN",
    "CLAIM_GROWTH_RATIO",
]

# Two grid instants closer than this are the same instant [s]. Grid times are built as k*dt
# in double precision; 1e-9 s is far above their rounding (~1e-15 s) and far below any sample
# interval the configuration allows to be useful (>= 1e-6 s).
TIME_GRID_TOL = 1e-9

# |τ_cmd,i| > τ̄_i (1 + tol) counts as saturated. Without the margin a torque that sits exactly
# at the limit (e.g. after back-calculation has pulled it there) would be flagged by rounding.
SATURATION_REL_TOL = 1e-9

# Any |state entry| above this ends a run with status DIVERGED. No manipulator state (rad,
# rad/s, the integrator w, the scaled bristle state) means anything there, and stopping early
# keeps an unstable run from burning the step budget on overflow.
DIVERGENCE_BOUND = 1e6

# CVODES step budget per output segment (CVODES_SEGMENT_OUTPUTS output points, 5 s of the
# paper's runs at dt_output = 1 ms). Those need ~1,100 steps per segment with LuGre friction;
# ~50x that is a loop that is not going anywhere.
CVODES_MAX_STEPS = 50_000

# Output points per CVODES call on the continuous path: the run is split into segments so
# that a failure keeps the trajectory up to the failed segment instead of losing all of it.
# Larger segments restart CVODES less often; 5000 was the fastest of 1000/5000/20000.
CVODES_SEGMENT_OUTPUTS = 5000

# Rodas4 steps per hold interval on the sampled path. Measured on the paper's Case 1 with
# LuGre friction, τ_d and noise at 1 kHz (benchmarks/bench_sim.py): one step per 1 ms sample
# agrees with an error-controlled CVODES run (rtol 1e-8) to ~5e-6 rad in q; more sub-steps
# cost linearly and gain little because the error is dominated by the kinks of the model
# (|q̇| in LuGre, actuator saturation), where every fixed-step method drops to low order.
ROSENBROCK_SUBSTEPS = 1

# Width of the boundary layer of conditional integration, relative to τ̄ (see
# controllers.py): freezing ẇ is complete at |τ_cmd| = τ̄ (1 + 1e-3), 0.085 N m for the paper's
# τ̄ = 85 N m, well below anything the metrics resolve.
CONDITIONAL_INTEGRATION_LAYER = 1e-3

# Metrics: 2 % settling band and 10-90 % rise time, the textbook definitions (Section 3.2 of
# the paper lists these indices without defining them). Both are relative to ‖x̃(0)‖.
SETTLING_BAND = 0.02
RISE_LOW = 0.1
RISE_HIGH = 0.9
# Steady-state error: mean ‖x̃‖ over the last 10 % of the run.
STEADY_STATE_WINDOW = 0.1

# Paper-claims table. "Converged / asymptotically stable" in a finite run: steady-state error
# below 1 % of ‖x̃(0)‖ (half the settling band).
CLAIM_CONVERGED_ERROR = 0.01
# "Larger overshoot": at least 1 percentage point more than the other scheme.
CLAIM_OVERSHOOT_MARGIN = 1.0
# "Tends to instability": the error envelope of the last quarter of the run is at least this
# fraction of the envelope of the quarter before (it does not decay), with the run unsettled.
CLAIM_GROWTH_RATIO = 0.9

# When a fixed-step Rodas4 run fails, it is repeated with this many times more steps per
# hold interval before falling back to CVODES (a factor 4 resolved the stiff LuGre transient
# of a light arm that one step per millisecond did not).
SAMPLED_RETRY_SUBSTEPS = 4
