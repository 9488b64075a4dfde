"""Barometric height model (MS5611 datasheet figures): height above the
runway with white noise, a turn-on bias and a slow drift, at its rate.

Conventions as in :mod:`landsim.sensing.imu`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from landsim.clock import PHYSICS_HZ, step_index
from landsim.validate import divisor_rate_hz, generator, non_negative

__all__ = [
    "BaroSpec",
    "MS5611",
    "BaroHeight",
    "Baro",
]


# --------------------------------------------------------------------------
# Barometric height
# --------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class BaroSpec:
    """A barometric altimeter's height errors, rate and latency.

    Height error = turn-on bias (drawn once: the residual of zeroing the
    altimeter at the field) + bias random walk (weather and temperature drift)
    + white noise. Dynamic-pressure and ground-effect errors are not modelled.
    """

    name: str
    source: str
    rate_hz: int
    latency_s: float
    noise_sigma_m: float  #: white height noise, 1-sigma
    bias_turn_on_sigma_m: float  #: 1-sigma of the turn-on bias
    bias_walk_m_per_sqrt_s: float  #: random-walk density of the bias drift

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ValueError("name must be a non-empty string")
        object.__setattr__(self, "rate_hz", divisor_rate_hz(self.rate_hz, "rate_hz"))
        for f in ("latency_s", "noise_sigma_m", "bias_turn_on_sigma_m", "bias_walk_m_per_sqrt_s"):
            object.__setattr__(self, f, non_negative(getattr(self, f), f))


#: TE Connectivity (MEAS) MS5611-01BA03 (datasheet DA5611-01BA03): resolution
#: 0.012 mbar RMS at OSR 4096 (1.2 Pa, i.e. 0.10 m at sea level, 12 Pa/m),
#: response time 8.22 ms per conversion at OSR 4096, accuracy +-1.5 mbar
#: absolute, long-term stability +-1 mbar/yr. A pressure + temperature pair
#: takes ~18 ms, so 20 Hz; latency 25 ms (3 physics steps, assumed: the
#: conversion pair plus transfer). Noise 0.1 m from the resolution (airflow
#: over the port adds more in flight: raise it for a realistic airframe).
#: The absolute accuracy is irrelevant after zeroing at the field; assumed
#: residual turn-on bias 0.5 m and drift 0.02 m/sqrt(s) (~0.15 m per minute).
MS5611 = BaroSpec(
    name="TE MS5611-01BA03",
    source="DA5611-01BA03: 0.012 mbar RMS at OSR 4096, 8.22 ms conversion; bias and drift assumed",
    rate_hz=20,
    latency_s=0.025,
    noise_sigma_m=0.10,
    bias_turn_on_sigma_m=0.5,
    bias_walk_m_per_sqrt_s=0.02,
)


@dataclass(frozen=True)
class BaroHeight:
    """One barometric height: taken at ``t_s``, delivered at ``t_delivered_s``."""

    t_s: float
    t_delivered_s: float
    height_m: float  #: measured height above the field (= -z_W plus errors)
    noise_var_m2: float  #: variance of the white noise only (the bias is correlated: see BaroSpec)


class Baro:
    """A barometric altimeter sampled from the truth.

    Args:
        spec: the sensor's figures.
        rng: this sensor's generator (e.g. ``make_rng(seed, "baro")`` once the
            stream exists in :data:`landsim.rng.RNG_STREAMS`).
    """

    def __init__(self, spec: BaroSpec, rng: np.random.Generator):
        if not isinstance(spec, BaroSpec):
            raise ValueError(f"spec must be a BaroSpec, got {type(spec).__name__}")
        self.spec = spec
        self._rng = generator(rng)
        self.rate_hz = spec.rate_hz
        self.dt_s = 1.0 / spec.rate_hz
        self._decimation = PHYSICS_HZ // spec.rate_hz
        self._bias = spec.bias_turn_on_sigma_m * float(self._rng.standard_normal())
        self._rw = spec.bias_walk_m_per_sqrt_s * math.sqrt(self.dt_s)

    @property
    def bias_m(self) -> float:
        """The bias the next sample will carry."""
        return self._bias

    def due(self, t_s: float) -> bool:
        return step_index(t_s) % self._decimation == 0

    def sample(self, *, t_s: float, height_m: float) -> BaroHeight:
        """One height measurement of the true height above the field (m), taken at ``t_s``."""
        h = float(height_m)
        if not math.isfinite(h):
            raise ValueError(f"height_m must be finite, got {height_m!r}")
        z = self._rng.standard_normal(2)
        meas = h + self._bias + self.spec.noise_sigma_m * float(z[0])
        self._bias += self._rw * float(z[1])
        t = float(t_s)
        return BaroHeight(t, t + self.spec.latency_s, meas, self.spec.noise_sigma_m**2)

    def measure(self, truth) -> BaroHeight | None:
        """A height of a :class:`landsim.world.dynamics.TruthState` if one is due at ``truth.t_s``, else None."""
        if not self.due(truth.t_s):
            return None
        return self.sample(t_s=truth.t_s, height_m=-float(truth.pos_W_m[2]))
