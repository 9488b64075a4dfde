"""Sensor models: IMU (gyroscope + accelerometer), GNSS and barometric height.

Each model turns the true state into what a real part would report, with that
part's noise, biases, rate and latency. The parameter sets are frozen
dataclasses named after real parts, with the datasheet figures they come from
(and, where a datasheet is silent, the assumption made and why).

Conventions (DESIGN.md): SI units and radians; W runway frame (x along the
landing direction, y right, z down), A body frame (x fwd, y right, z down).
Specific force ``f_A = R_WA^T (a_W - g_W)`` with ``g_W = (0, 0, +9.80665)``:
what an accelerometer senses (level and at rest, ``f_A = (0, 0, -9.81)``).

Time: every measurement carries the time it was *taken* (``t_s``, on the
simulation clock); GNSS and baro also carry the time they are *delivered*
(``t_delivered_s = t_s + latency_s``). :class:`DeliveryQueue` holds measurements
until then. Rates are integer divisors of the physics rate
(:data:`landsim.scenario.PHYSICS_HZ`); a model is "due" at the physics steps
whose index is a multiple of ``PHYSICS_HZ // rate_hz``.

Randomness: every model takes its own ``numpy.random.Generator`` (from
:func:`landsim.rng.make_rng`) and draws a fixed number of variates per sample,
whatever effects are switched on, so that the stream stays aligned; the same
generator state gives the same samples bit for bit. No global RNG.

Noise-density convention (IEEE Std 952 / Allan variance): a white rate noise of
density ``N`` (rad/s/sqrt(Hz)) sampled at ``f_s`` has per-sample standard
deviation ``N * sqrt(f_s)``; its Allan deviation is ``N / sqrt(tau)`` and the
angle random walk of the integrated signal is ``N`` rad/sqrt(s). Datasheet
figures in deg/s/sqrt(Hz) convert as ``N_rad = radians(N_deg)``. A bias random
walk of density ``K`` (rad/s/sqrt(s)) grows as ``K * sqrt(t)``.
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
    triple,
)

__all__ = [
    "G0_MPS2",
    "ImuSpec",
    "ImuSample",
    "Imu",
    "ICM_20602",
    "MPU_6000",
]

#: Standard gravity, m/s^2 (datasheets give accelerometer figures in g).
G0_MPS2 = 9.80665
_DEG = math.pi / 180.0


# --------------------------------------------------------------------------
# IMU
# --------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class ImuSpec:
    """Error figures of a MEMS IMU (gyroscope + accelerometer), per axis, SI.

    Turn-on biases and scale-factor errors are drawn once per episode from
    zero-mean Gaussians with the given standard deviations (datasheet
    tolerances, given as +-limits, are read as 3-sigma bounds). A zero
    standard deviation switches an effect off; an infinite range switches
    saturation off (``dataclasses.replace(spec, gyro_scale_factor_sigma=0.0)``).
    """

    name: str
    source: str  #: datasheet (document number, revision) and what was assumed
    gyro_noise_density_radps_per_sqrt_hz: float  #: white rate noise N
    gyro_bias_walk_radps_per_sqrt_s: float  #: in-run bias random walk K
    gyro_turn_on_bias_sigma_radps: tuple[float, float, float]  #: (x, y, z) 1-sigma of the turn-on bias
    gyro_scale_factor_sigma: float  #: 1-sigma relative scale-factor error (0.01 = 1 %)
    gyro_range_radps: float  #: full-scale range (output saturates at +-range); inf = none
    accel_noise_density_mps2_per_sqrt_hz: float
    accel_bias_walk_mps2_per_sqrt_s: float
    accel_turn_on_bias_sigma_mps2: tuple[float, float, float]
    accel_scale_factor_sigma: float
    accel_range_mps2: float

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ValueError("name must be a non-empty string")
        for f in (
            "gyro_noise_density_radps_per_sqrt_hz",
            "gyro_bias_walk_radps_per_sqrt_s",
            "gyro_scale_factor_sigma",
            "accel_noise_density_mps2_per_sqrt_hz",
            "accel_bias_walk_mps2_per_sqrt_s",
            "accel_scale_factor_sigma",
        ):
            object.__setattr__(self, f, non_negative(getattr(self, f), f))
        for f in ("gyro_range_radps", "accel_range_mps2"):
            object.__setattr__(self, f, positive(getattr(self, f), f, allow_inf=True))
        for f in ("gyro_turn_on_bias_sigma_radps", "accel_turn_on_bias_sigma_mps2"):
            object.__setattr__(self, f, triple(getattr(self, f), f))


#: TDK InvenSense ICM-20602 (datasheet DS-000176 rev 1.0, 2016-10-03), as
#: configured on PX4/ArduPilot boards (+-2000 dps, +-16 g).
#: Datasheet: gyro rate noise spectral density 0.004 deg/s/sqrt(Hz),
#: sensitivity error +-1 %, initial ZRO tolerance +-1 deg/s (board level);
#: accel noise spectral density 100 ug/sqrt(Hz), zero-g initial tolerance
#: +-25 mg, sensitivity tolerance +-1 %. The tolerances are taken as 3-sigma.
#: The noise densities and the gyro sensitivity error are from the datasheet's
#: feature summary; the ZRO, zero-g and accel sensitivity figures are the
#: electrical-characteristics table as we read it -- check them against your
#: copy of the datasheet before quoting them.
#: The datasheet gives no bias instability or rate random walk. Assumed: gyro
#: bias walk 3e-5 rad/s/sqrt(s) (0.0017 deg/s/sqrt(s): ~0.013 deg/s after a
#: 60 s approach, i.e. ~50 deg/h, the order of published Allan-deviation bias
#: instabilities of consumer MEMS gyros and well below the turn-on tolerance),
#: accel bias walk 3e-4 m/s^2/sqrt(s) (~2.4 mg after 60 s, against the
#: +-0.8 mg/degC zero-g temperature drift typical of the family).
ICM_20602 = ImuSpec(
    name="TDK InvenSense ICM-20602",
    source=(
        "DS-000176 rev 1.0: gyro 0.004 dps/rtHz, +-1 % sensitivity, ZRO +-1 dps; accel 100 ug/rtHz, "
        "zero-g +-25 mg, +-1 % sensitivity (tolerances as 3-sigma); FS +-2000 dps / +-16 g; "
        "bias walks assumed (no datasheet figure)"
    ),
    gyro_noise_density_radps_per_sqrt_hz=0.004 * _DEG,
    gyro_bias_walk_radps_per_sqrt_s=3e-5,
    gyro_turn_on_bias_sigma_radps=(1.0 / 3.0 * _DEG,) * 3,
    gyro_scale_factor_sigma=0.01 / 3.0,
    gyro_range_radps=2000.0 * _DEG,
    accel_noise_density_mps2_per_sqrt_hz=100e-6 * G0_MPS2,
    accel_bias_walk_mps2_per_sqrt_s=3e-4,
    accel_turn_on_bias_sigma_mps2=(0.025 / 3.0 * G0_MPS2,) * 3,
    accel_scale_factor_sigma=0.01 / 3.0,
    accel_range_mps2=16.0 * G0_MPS2,
)

#: TDK InvenSense MPU-6000 (product specification PS-MPU-6000A-00 rev 3.4,
#: 2013-08-19, sec. 6.1-6.2), +-2000 dps, +-16 g.
#: Datasheet: gyro rate noise spectral density 0.005 deg/s/sqrt(Hz) (at 10 Hz),
#: sensitivity scale factor tolerance +-3 %, initial ZRO tolerance +-20 deg/s;
#: accel power spectral density 400 ug/sqrt(Hz), initial calibration tolerance
#: +-3 %, zero-g initial calibration tolerance +-50 mg (x, y), +-80 mg (z).
#: Tolerances are taken as 3-sigma. No bias instability is given; the bias
#: walks are assumed twice those of :data:`ICM_20602` (an older, noisier part).
#: A +-20 deg/s turn-on ZRO is what the part does uncalibrated: flight
#: controllers remove it with a stationary gyro calibration at power-on, so for
#: an approach that starts airborne replace the turn-on sigmas by the residual
#: of that calibration (``dataclasses.replace``).
MPU_6000 = ImuSpec(
    name="TDK InvenSense MPU-6000",
    source=(
        "PS-MPU-6000A-00 rev 3.4: gyro 0.005 dps/rtHz, +-3 % sensitivity, ZRO +-20 dps; accel 400 ug/rtHz, "
        "+-3 % sensitivity, zero-g +-50 mg (x, y) / +-80 mg (z) (tolerances as 3-sigma); FS +-2000 dps / +-16 g; "
        "bias walks assumed (no datasheet figure)"
    ),
    gyro_noise_density_radps_per_sqrt_hz=0.005 * _DEG,
    gyro_bias_walk_radps_per_sqrt_s=6e-5,
    gyro_turn_on_bias_sigma_radps=(20.0 / 3.0 * _DEG,) * 3,
    gyro_scale_factor_sigma=0.03 / 3.0,
    gyro_range_radps=2000.0 * _DEG,
    accel_noise_density_mps2_per_sqrt_hz=400e-6 * G0_MPS2,
    accel_bias_walk_mps2_per_sqrt_s=6e-4,
    accel_turn_on_bias_sigma_mps2=(0.050 / 3.0 * G0_MPS2, 0.050 / 3.0 * G0_MPS2, 0.080 / 3.0 * G0_MPS2),
    accel_scale_factor_sigma=0.03 / 3.0,
    accel_range_mps2=16.0 * G0_MPS2,
)


@dataclass(frozen=True)
class ImuSample:
    """One IMU sample, taken at ``t_s`` (no latency: delivered when taken).

    Arrays are read-only.
    """

    t_s: float  #: time the sample was taken, s (simulation clock)
    gyro_A_radps: np.ndarray  #: (3,) measured body rates p, q, r in A, rad/s
    accel_A_mps2: np.ndarray  #: (3,) measured specific force in A, m/s^2


class Imu:
    """A gyroscope + accelerometer sampled from the truth.

    Measurement model, per axis, at sample k (``dt = 1 / rate_hz``)::

        gyro_k  = sat( (1 + s_g) * omega_A + b_g0 + w_g,k + N_g / sqrt(dt) * n_k )
        accel_k = sat( (1 + s_a) * f_A     + b_a0 + w_a,k + N_a / sqrt(dt) * m_k )
        w_k+1   = w_k + K * sqrt(dt) * u_k          (bias random walk, w_0 = 0)

    with the scale-factor errors ``s`` and turn-on biases ``b_0`` drawn once
    (at construction), ``n, m, u`` standard normal, ``sat`` clipping at the
    full-scale range. No quantisation, cross-axis coupling, g-sensitivity or
    anti-alias filtering is modelled.

    Args:
        spec: the part's error figures.
        rng: this IMU's generator (``make_rng(seed, "imu")``).
        rate_hz: keyword-only, sample rate; an integer divisor of the physics
            rate (120 Hz).
    """

    def __init__(self, spec: ImuSpec, rng: np.random.Generator, *, rate_hz: int = PHYSICS_HZ):
        if not isinstance(spec, ImuSpec):
            raise ValueError(f"spec must be an ImuSpec, got {type(spec).__name__}")
        self.spec = spec
        self._rng = generator(rng)
        self.rate_hz = divisor_rate_hz(rate_hz, "rate_hz")
        self.dt_s = 1.0 / self.rate_hz
        self._decimation = PHYSICS_HZ // self.rate_hz
        # Turn-on errors, in a fixed draw order: gyro bias, accel bias, gyro SF, accel SF.
        z = self._rng.standard_normal(12)
        self._b0_g = z[0:3] * np.asarray(spec.gyro_turn_on_bias_sigma_radps)
        self._b0_a = z[3:6] * np.asarray(spec.accel_turn_on_bias_sigma_mps2)
        self._sf_g = 1.0 + z[6:9] * spec.gyro_scale_factor_sigma
        self._sf_a = 1.0 + z[9:12] * spec.accel_scale_factor_sigma
        self._walk_g = np.zeros(3)
        self._walk_a = np.zeros(3)
        self._step_g = np.zeros(3)  # injected bias steps (fault injection)
        self._step_a = np.zeros(3)
        self._white_g = spec.gyro_noise_density_radps_per_sqrt_hz / math.sqrt(self.dt_s)
        self._white_a = spec.accel_noise_density_mps2_per_sqrt_hz / math.sqrt(self.dt_s)
        self._rw_g = spec.gyro_bias_walk_radps_per_sqrt_s * math.sqrt(self.dt_s)
        self._rw_a = spec.accel_bias_walk_mps2_per_sqrt_s * math.sqrt(self.dt_s)

    # ------------------------------------------------------------ truth of the errors
    @property
    def turn_on_bias_gyro_A_radps(self) -> np.ndarray:
        """(3,) the turn-on gyro bias drawn for this episode."""
        return self._b0_g.copy()

    @property
    def turn_on_bias_accel_A_mps2(self) -> np.ndarray:
        """(3,) the turn-on accelerometer bias drawn for this episode."""
        return self._b0_a.copy()

    @property
    def scale_factor_gyro(self) -> np.ndarray:
        """(3,) gyro scale factors ``1 + s_g``."""
        return self._sf_g.copy()

    @property
    def scale_factor_accel(self) -> np.ndarray:
        """(3,) accelerometer scale factors ``1 + s_a``."""
        return self._sf_a.copy()

    @property
    def gyro_bias_A_radps(self) -> np.ndarray:
        """(3,) the gyro bias that the next sample will carry (turn-on + walk + steps)."""
        return self._b0_g + self._walk_g + self._step_g

    @property
    def accel_bias_A_mps2(self) -> np.ndarray:
        """(3,) the accelerometer bias that the next sample will carry."""
        return self._b0_a + self._walk_a + self._step_a

    def add_bias_step(self, *, gyro_A_radps=(0.0, 0.0, 0.0), accel_A_mps2=(0.0, 0.0, 0.0)) -> None:
        """Fault injection: add a step to the biases from the next sample on."""
        self._step_g = self._step_g + finite_array(gyro_A_radps, (3,), "gyro_A_radps")
        self._step_a = self._step_a + finite_array(accel_A_mps2, (3,), "accel_A_mps2")

    # ------------------------------------------------------------------ sampling
    def due(self, t_s: float) -> bool:
        """True at the physics steps where this IMU takes a sample."""
        return step_index(t_s) % self._decimation == 0

    def sample(self, *, t_s: float, rate_A_radps, specific_force_A_mps2) -> ImuSample:
        """One sample at ``t_s`` from the true body rates (rad/s) and specific force (m/s^2), both (3,) in A.

        Advances the bias random walk by one sample period; call it once per
        period (see :meth:`due` / :meth:`measure`).
        """
        omega = np.asarray(rate_A_radps, dtype=float)
        force = np.asarray(specific_force_A_mps2, dtype=float)
        if omega.shape != (3,) or force.shape != (3,):
            raise ValueError("rate_A_radps and specific_force_A_mps2 must have shape (3,)")
        z = self._rng.standard_normal(12)
        gyro = self._sf_g * omega + (self._b0_g + self._walk_g + self._step_g) + self._white_g * z[0:3]
        accel = self._sf_a * force + (self._b0_a + self._walk_a + self._step_a) + self._white_a * z[3:6]
        self._walk_g += self._rw_g * z[6:9]
        self._walk_a += self._rw_a * z[9:12]
        r_g, r_a = self.spec.gyro_range_radps, self.spec.accel_range_mps2
        if r_g < math.inf:
            np.clip(gyro, -r_g, r_g, out=gyro)
        if r_a < math.inf:
            np.clip(accel, -r_a, r_a, out=accel)
        return ImuSample(float(t_s), readonly(gyro), readonly(accel))

    def measure(self, truth) -> ImuSample | None:
        """A sample of a :class:`landsim.world.dynamics.TruthState` if one is due at ``truth.t_s``, else None."""
        if not self.due(truth.t_s):
            return None
        return self.sample(t_s=truth.t_s, rate_A_radps=truth.rate_A_radps, specific_force_A_mps2=truth.specific_force_A_mps2)
