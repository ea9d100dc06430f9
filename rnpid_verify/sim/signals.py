"""Exogenous signals of Section 4: the disturbance τ_d(t) of (47) and the measurement noise.

Section 4: "Disturbance τ_d(t) is a random signal (mean is zero, variance is 1 (N·m)²) in the
first joint and square wave (amplitude is 1 N, frequency is 0.5 Hz) plus Chirp signal in the
second joint." The amplitudes, frequencies and rates are :class:`~rnpid_verify.config.Disturbance`
and :class:`~rnpid_verify.config.Noise` fields (per joint, so any joint can carry any part).

Choices where the paper is silent (each a docstring-level reading, see ``interpretations``):

* every part of τ_d is produced on the disturbance sample grid k / f_s and held between
  samples (zero-order hold), as a digital signal generator would; the random part is Gaussian
  N(0, random_std²), independent from sample to sample;
* the square wave is +A on [0, 1/(2f)), −A on the next half period, and so on;
* the chirp is linear: A sin φ(t), φ(t) = 2π (f0 t + (f1 − f0) t² / (2 T)) for t ≤ T
  (chirp_duration), continued at the constant frequency f1 after T (phase continuous). The
  paper gives no chirp parameters; the config defaults (1 N m, 0.1 → 2 Hz over 20 s) are
  the project's choice;
* the noise on q, q̇ and on the measured task position x is Gaussian with the configured
  standard deviations, held at the noise sample rate.

Randomness: one numpy ``Generator`` per channel (random τ_d per joint, noise on q, q̇, x per
axis), spawned from ``np.random.SeedSequence(seed)``: a channel's numbers depend only on the
seed and the channel, not on which other channels are switched on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import Config, Disturbance
from .tolerances import TIME_GRID_TOL

__all__ = ["InputSignals", "generate_inputs", "square_wave", "chirp", "channel_generators",
           "sample_index"]

# Order of the spawned streams: random τ_d (n), noise on q (n), on q̇ (n), on x (n).
_CHANNEL_GROUPS = ("tau_d_random", "noise_q", "noise_qd", "noise_x")


@dataclass(frozen=True, eq=False)
class InputSignals:
    """Held inputs on the integration grid: row k acts on [t[k], t[k + 1]).

    ``tau_d`` [N m], ``noise_q`` [rad], ``noise_qd`` [rad/s], ``noise_x`` [m], each of shape
    (len(t), n); ``seed`` is the seed they were drawn with.
    """

    t: np.ndarray
    tau_d: np.ndarray
    noise_q: np.ndarray
    noise_qd: np.ndarray
    noise_x: np.ndarray
    seed: int

    def stacked(self) -> np.ndarray:
        """The closed-loop input vector u = [τ_d, n_q, n_q̇, n_x] per interval, shape (4n, N)."""
        return np.vstack([self.tau_d.T, self.noise_q.T, self.noise_qd.T, self.noise_x.T])


def square_wave(t: np.ndarray, amplitude: float, frequency: float) -> np.ndarray:
    """+A on the first half of each period 1/f, −A on the second."""
    phase = np.mod(np.asarray(t, dtype=float) * frequency + TIME_GRID_TOL * frequency, 1.0)
    return np.where(phase < 0.5, amplitude, -amplitude)


def chirp(t: np.ndarray, amplitude: float, f0: float, f1: float, duration: float) -> np.ndarray:
    """Linear chirp f0 → f1 over ``duration``, then constant frequency f1 (phase continuous)."""
    t = np.asarray(t, dtype=float)
    k = (f1 - f0) / duration
    tc = np.minimum(t, duration)
    phase = f0 * tc + 0.5 * k * tc**2 + f1 * np.maximum(t - duration, 0.0)
    return amplitude * np.sin(2.0 * math.pi * phase)


def channel_generators(seed: int, n: int) -> dict[str, list[np.random.Generator]]:
    """One independent generator per channel, spawned from ``SeedSequence(seed)``."""
    children = np.random.SeedSequence(seed).spawn(len(_CHANNEL_GROUPS) * n)
    return {group: [np.random.Generator(np.random.PCG64(children[g * n + i]))
                    for i in range(n)]
            for g, group in enumerate(_CHANNEL_GROUPS)}


def sample_index(t: np.ndarray, rate: float) -> np.ndarray:
    """Index of the sample (at ``rate`` [Hz]) that is held at each time of ``t``."""
    return np.floor(np.asarray(t) * rate + TIME_GRID_TOL * rate).astype(np.int64)


def _sampled(gens: list[np.random.Generator], std: np.ndarray, t: np.ndarray,
             rate: float) -> np.ndarray:
    """Held Gaussian samples per channel evaluated on the grid ``t``; shape (len(t), n)."""
    idx = sample_index(t, rate)
    count = int(idx.max()) + 1 if idx.size else 0
    out = np.zeros((t.size, len(gens)))
    for i, (gen, sd) in enumerate(zip(gens, std)):
        draws = gen.standard_normal(count)   # drawn even when sd = 0: streams stay aligned
        out[:, i] = sd * draws[idx]
    return out


def disturbance_values(dist: Disturbance, config: Config, t: np.ndarray,
                       gens: list[np.random.Generator]) -> np.ndarray:
    """τ_d on the grid ``t`` (ZOH at the disturbance sample rate); shape (len(t), n)."""
    rate = dist.sample_rate
    held_t = sample_index(t, rate) / rate
    amplitudes = dist.amplitudes(config.n)
    out = _sampled(gens, amplitudes["random_std"], t, rate)
    sq_amp, ch_amp = amplitudes["square_amplitude"], amplitudes["chirp_amplitude"]
    for i in range(config.n):
        if sq_amp[i]:
            out[:, i] += square_wave(held_t, sq_amp[i], dist.square_frequency)
        if ch_amp[i]:
            out[:, i] += chirp(held_t, ch_amp[i], dist.chirp_f0, dist.chirp_f1,
                               dist.chirp_duration)
    return out


def generate_inputs(config: Config, t: np.ndarray, seed: int, *, disturbance: bool,
                    noise: bool) -> InputSignals:
    """The held inputs on the integration grid ``t`` (the start of each hold interval)."""
    t = np.asarray(t, dtype=float)
    n = config.n
    gens = channel_generators(seed, n)
    zeros = np.zeros((t.size, n))
    sim = config.simulation
    tau_d = disturbance_values(sim.disturbance, config, t, gens["tau_d_random"]) \
        if disturbance else zeros
    if noise:
        nz = sim.noise
        noise_q = _sampled(gens["noise_q"], np.full(n, nz.q_std), t, nz.sample_rate)
        noise_qd = _sampled(gens["noise_qd"], np.full(n, nz.qd_std), t, nz.sample_rate)
        noise_x = _sampled(gens["noise_x"], np.full(n, nz.x_std), t, nz.sample_rate)
    else:
        noise_q = noise_qd = noise_x = zeros
    arrays = [np.ascontiguousarray(a) for a in (tau_d, noise_q, noise_qd, noise_x)]
    for a in arrays:
        a.setflags(write=False)
    return InputSignals(t, *arrays, seed=seed)


def switching_times(config: Config, t_final: float, *, disturbance: bool,
                    noise: bool) -> np.ndarray:
    """The instants in [0, t_final) where a held input may change value."""
    sim = config.simulation
    rates = ([sim.disturbance.sample_rate] if disturbance else []) + \
        ([sim.noise.sample_rate] if noise else [])
    times = [np.arange(int(math.floor(t_final * r + TIME_GRID_TOL * r)) + 1) / r for r in rates]
    if not times:
        return np.array([0.0])
    allt = np.concatenate(times)
    return allt[allt < t_final - TIME_GRID_TOL]
