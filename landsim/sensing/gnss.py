"""GNSS receiver model: position and velocity fixes with the receiver's noise,
a slowly wandering position error, its rate and latency (u-blox M8N / M9N
datasheet figures).

Conventions as in :mod:`landsim.sensing.imu`: SI units, the W frame, every
fix stamped with the time it was taken and the time it is delivered.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from landsim.clock import PHYSICS_HZ, step_index
from landsim.validate import (
    divisor_rate_hz,
    finite_array,
    generator,
    non_negative,
    positive,
    readonly,
)

__all__ = [
    "CEP_TO_SIGMA",
    "GnssSpec",
    "UBLOX_NEO_M8N",
    "UBLOX_NEO_M9N",
    "GnssFix",
    "Gnss",
]


#: Circular error probable (50 % radius) of a circular 2-D Gaussian over its
#: per-axis standard deviation: ``CEP = sqrt(2 ln 2) sigma = 1.1774 sigma``.
CEP_TO_SIGMA = 1.0 / math.sqrt(2.0 * math.log(2.0))


# --------------------------------------------------------------------------
# GNSS
# --------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class GnssSpec:
    """A GNSS receiver's position/velocity errors, rate and latency (per axis, W frame).

    Position error = white noise + an optional first-order Gauss-Markov
    (slowly varying) part with correlation time ``pos_markov_tau_s``, started
    in its stationary distribution. Velocity error is white.
    """

    name: str
    source: str
    rate_hz: int  #: fix rate; divides the physics rate
    latency_s: float  #: delivery delay after the fix time
    pos_white_sigma_h_m: float  #: white position noise per horizontal axis (x, y)
    pos_white_sigma_v_m: float  #: white position noise, vertical (z)
    pos_markov_sigma_h_m: float = 0.0  #: stationary sigma of the Gauss-Markov part, horizontal
    pos_markov_sigma_v_m: float = 0.0
    pos_markov_tau_s: float = 60.0  #: correlation time of the Gauss-Markov part
    vel_sigma_h_mps: float  #: white velocity noise per horizontal axis
    vel_sigma_v_mps: float

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ValueError("name must be a non-empty string")
        object.__setattr__(self, "rate_hz", divisor_rate_hz(self.rate_hz, "rate_hz"))
        for f in (
            "latency_s",
            "pos_white_sigma_h_m",
            "pos_white_sigma_v_m",
            "pos_markov_sigma_h_m",
            "pos_markov_sigma_v_m",
            "vel_sigma_h_mps",
            "vel_sigma_v_mps",
        ):
            object.__setattr__(self, f, non_negative(getattr(self, f), f))
        object.__setattr__(self, "pos_markov_tau_s", positive(self.pos_markov_tau_s, "pos_markov_tau_s"))

    @property
    def pos_sigma_W_m(self) -> np.ndarray:
        """(3,) total (white + Gauss-Markov) 1-sigma position error per W axis."""
        h = math.hypot(self.pos_white_sigma_h_m, self.pos_markov_sigma_h_m)
        v = math.hypot(self.pos_white_sigma_v_m, self.pos_markov_sigma_v_m)
        return np.array([h, h, v])

    @property
    def vel_sigma_W_mps(self) -> np.ndarray:
        """(3,) 1-sigma velocity error per W axis."""
        return np.array([self.vel_sigma_h_mps, self.vel_sigma_h_mps, self.vel_sigma_v_mps])


#: u-blox NEO-M8N (data sheet UBX-15031086): horizontal position accuracy
#: 2.5 m CEP (GPS + GLONASS), velocity accuracy 0.05 m/s (50 %). Per-axis
#: sigma = CEP / 1.1774 = 2.1 m. The datasheet gives no vertical figure:
#: assumed 1.7 x the horizontal per-axis sigma (typical VDOP/HDOP). Velocity
#: sigma taken as 0.1 m/s per horizontal axis (twice the 50 % figure, for
#: dynamics), 0.15 m/s vertical (assumed). 5 Hz (the part does up to 10 Hz).
#: Latency 0.1 s: assumed (the datasheet gives none; one 10 Hz navigation
#: epoch plus message transfer). The whole error is white here; to model the
#: slowly varying part (ionosphere, multipath) move some of it into
#: ``pos_markov_*`` -- e.g. 0.5 m white and 2.0 m Gauss-Markov with tau 60 s.
UBLOX_NEO_M8N = GnssSpec(
    name="u-blox NEO-M8N",
    source="UBX-15031086: 2.5 m CEP, 0.05 m/s; vertical, velocity sigma and latency assumed",
    rate_hz=5,
    latency_s=0.1,
    pos_white_sigma_h_m=2.5 * CEP_TO_SIGMA,
    pos_white_sigma_v_m=1.7 * 2.5 * CEP_TO_SIGMA,
    vel_sigma_h_mps=0.1,
    vel_sigma_v_mps=0.15,
)


#: u-blox NEO-M9N (data sheet UBX-19014285): horizontal position accuracy
#: 1.5 m CEP, velocity accuracy 0.05 m/s, up to 25 Hz. Per-axis sigma
#: 1.27 m; vertical, velocity sigma and latency assumed as for
#: :data:`UBLOX_NEO_M8N`.
UBLOX_NEO_M9N = GnssSpec(
    name="u-blox NEO-M9N",
    source="UBX-19014285: 1.5 m CEP, 0.05 m/s; vertical, velocity sigma and latency assumed",
    rate_hz=5,
    latency_s=0.1,
    pos_white_sigma_h_m=1.5 * CEP_TO_SIGMA,
    pos_white_sigma_v_m=1.7 * 1.5 * CEP_TO_SIGMA,
    vel_sigma_h_mps=0.1,
    vel_sigma_v_mps=0.15,
)


@dataclass(frozen=True)
class GnssFix:
    """One GNSS fix: taken at ``t_s``, delivered at ``t_delivered_s``. Arrays are read-only."""

    t_s: float  #: time of the fix (the measured state's time), s
    t_delivered_s: float  #: time it reaches the estimator, s
    pos_W_m: np.ndarray  #: (3,) measured position in W
    vel_W_mps: np.ndarray  #: (3,) measured velocity in W
    pos_cov_W_m2: np.ndarray  #: (3, 3) reported position covariance (the model's total)
    vel_cov_W_m2ps2: np.ndarray  #: (3, 3) reported velocity covariance


class Gnss:
    """A GNSS receiver sampled from the truth (position of the CG, no lever arm).

    Args:
        spec: the receiver's figures.
        rng: this receiver's generator (``make_rng(seed, "gnss")``).
    """

    def __init__(self, spec: GnssSpec, rng: np.random.Generator):
        if not isinstance(spec, GnssSpec):
            raise ValueError(f"spec must be a GnssSpec, got {type(spec).__name__}")
        self.spec = spec
        self._rng = generator(rng)
        self.rate_hz = spec.rate_hz
        self.dt_s = 1.0 / spec.rate_hz
        self._decimation = PHYSICS_HZ // spec.rate_hz
        s = spec
        self._white_pos = np.array([s.pos_white_sigma_h_m, s.pos_white_sigma_h_m, s.pos_white_sigma_v_m])
        self._white_vel = s.vel_sigma_W_mps
        self._gm_sigma = np.array([s.pos_markov_sigma_h_m, s.pos_markov_sigma_h_m, s.pos_markov_sigma_v_m])
        # x_k+1 = a x_k + sqrt(1 - a^2) sigma u_k, a = exp(-dt / tau): stationary variance sigma^2.
        self._gm_a = math.exp(-self.dt_s / s.pos_markov_tau_s)
        self._gm_b = math.sqrt(1.0 - self._gm_a**2)
        self._gm = self._gm_sigma * self._rng.standard_normal(3)
        self._pos_cov = readonly(np.diag(s.pos_sigma_W_m**2))
        self._vel_cov = readonly(np.diag(s.vel_sigma_W_mps**2))

    @property
    def markov_error_W_m(self) -> np.ndarray:
        """(3,) the current slowly varying position error (for tests and plots)."""
        return self._gm.copy()

    def due(self, t_s: float) -> bool:
        """True at the physics steps where a fix is taken."""
        return step_index(t_s) % self._decimation == 0

    def sample(self, *, t_s: float, pos_W_m, vel_W_mps) -> GnssFix:
        """One fix of the true position (m) and velocity (m/s), both (3,) in W, taken at ``t_s``."""
        p = finite_array(pos_W_m, (3,), "pos_W_m")
        v = finite_array(vel_W_mps, (3,), "vel_W_mps")
        z = self._rng.standard_normal(9)
        pos = p + self._gm + self._white_pos * z[0:3]
        vel = v + self._white_vel * z[3:6]
        self._gm = self._gm_a * self._gm + self._gm_b * self._gm_sigma * z[6:9]
        t = float(t_s)
        return GnssFix(t, t + self.spec.latency_s, readonly(pos), readonly(vel), self._pos_cov, self._vel_cov)

    def measure(self, truth) -> GnssFix | None:
        """A fix of a :class:`landsim.world.dynamics.TruthState` if one is due at ``truth.t_s``, else None."""
        if not self.due(truth.t_s):
            return None
        return self.sample(t_s=truth.t_s, pos_W_m=truth.pos_W_m, vel_W_mps=truth.vel_W_mps)
