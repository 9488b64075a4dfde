"""Navigation filter: an error-state Kalman filter (ESKF) on filterpy.

The IMU drives the prediction (strapdown integration of a nominal state);
vision attitude / pose fixes, GNSS position and velocity and barometric height
correct it through a 15-dimensional error state (18 with the optional camera
misalignment, see "Camera misalignment") whose covariance, transition,
process noise, measurement matrices, innovation and innovation covariance
live in a :class:`filterpy.kalman.KalmanFilter` (its ``predict`` and
``update`` do the covariance algebra; its ``y``, ``S``, ``log_likelihood``
keep the last update's innovation). filterpy has no manifold support, so the
attitude lives in the nominal quaternion and only its small error is in the
Kalman state (Sola 2017, "Quaternion kinematics for the error-state Kalman
filter", sec. 5-7).

Conventions (DESIGN.md):

* Quaternions are scalar first, ``q = (w, x, y, z)``, ``q_WA`` rotates A
  (body: x fwd, y right, z down) into W (runway: x landing direction, y right,
  z down): ``p_W = R(q_WA) p_A``, ``R_WA = Rz(yaw) Ry(pitch) Rx(roll)``.
* Nominal state: ``q_WA`` (4,), ``v_W`` (3,) m/s, ``p_W`` (3,) m,
  gyro bias ``b_g`` (3,) rad/s in A, accelerometer bias ``b_a`` (3,) m/s^2 in A.
* Error state ``dx`` (15,), in this order (:data:`ERROR_STATE`)::

      [dtheta_A (rad), dv_W (m/s), dp_W (m), db_g (rad/s), db_a (m/s^2)]

  with the attitude error a rotation vector in the BODY frame A (a "right",
  local error): ``R_WA_true = R_WA_nom @ expm([dtheta_A]x)``; the rest is
  additive (``v_true = v_nom + dv`` ...). Every covariance the filter returns
  (``cov``, the 1-sigmas) is of this error state. With the camera
  misalignment on, the error state has 3 more components, ``dm_C (rad)``
  (:data:`CAMERA_MISALIGNMENT_STATE`, indices 15-17), and the nominal state
  ``m_C`` (3,) rad; ``NavEstimate.cov`` stays the (15, 15) block above,
  ``NavEstimate.cov_full`` is all of it.
* Gravity ``g_W = (0, 0, g)`` m/s^2 (``config.gravity_mps2``, default
  9.80665). W is fixed to the earth, which turns at 7.3e-5 rad/s: with
  ``config.earth_rate_W_radps`` set, the velocity equation has the Coriolis
  term ``-2 omega_ie x v`` (0.002 m/s^2 at 15 m/s; left out, it ends up in the
  accelerometer-bias estimate). The gyro is taken to sense the rate relative
  to the earth, as landsim's IMU does (JSBSim's p, q, r), so attitude needs
  no earth-rate term; the transport rate (v / R_earth, 2e-6 rad/s) is
  neglected.
* Measurements carry the time they were taken; a measurement older than the
  filter's time is fused at the IMU epoch nearest to it (see "Delayed
  measurements").

Measurement models (``y = z - h(x_nom)``, Jacobian ``H`` w.r.t. ``dx``):

==========  ===============================  =====================  ==========
kind        residual ``y``                   ``H`` (nonzero block)  dof
==========  ===============================  =====================  ==========
attitude    ``Log(R_nom^T R_meas)`` (in A)   ``I`` on dtheta         3
position    ``p_meas - p_nom``               ``I`` on dp             3
velocity    ``v_meas - v_nom``               ``I`` on dv             3
height      ``h_meas - (-p_nom,z)``          ``-1`` on dp_z          1
pose        attitude and position stacked    both                    6
==========  ===============================  =====================  ==========

(with the camera misalignment on, the attitude rows of attitude and pose
fixes are those of "Camera misalignment" below.)

Vision covariance: :func:`landsim.vision.solve_refined` reports the covariance
``P_d = cov[:3, :3]`` of the camera-frame rotation error ``d`` of ``R_CW``
(``R_CW_true = expm([d]x) R_CW_est``). For ``R_WA = R_CW^T R_CA`` the body
error is ``e_A = -R_CA^T d`` with covariance ``R_CA^T P_d R_CA`` -- pass that
with ``frame="A"`` (the filter's own frame); or the world error
``e_W = -R_CW^T d`` with covariance ``R_CW^T P_d R_CW`` with ``frame="W"``
(converted inside with the nominal attitude: ``cov_A = R_WA^T cov_W R_WA``).

Camera misalignment (optional: ``config.camera_misalignment_sigma_rad > 0``).
A real camera sits on its gimbal with a small unknown rotation (boresight
error, encoder zero offsets; to first order also a rotation of the surveyed
target) that is constant over an episode. Write it as a rotation vector
``m_C`` (3,) rad in the camera frame C between the camera-to-body rotation
the gimbal's encoders report, ``R_CA`` (``p_C = R_CA p_A``, passed with every
fix), and the true one::

    R_CA = Exp(m_C) R_CA_true

The solver measures the true camera, ``R_CW = R_CA_true R_WA_true^T`` (plus
white noise), and the fix is ``R_WA_meas = R_CW^T R_CA``, so (noise-free)::

    R_WA_meas = R_WA_true R_CA_true^T Exp(m_C) R_CA_true = R_WA_true Exp(R_CA_true^T m_C)
              = R_WA_true Exp(R_CA^T m_C)            (exact: R_CA_true^T m_C = R_CA^T Exp(m_C) m_C = R_CA^T m_C)

i.e. a bias ``a = R_CA^T m_C`` of the fix about the body axes, constant in C
but not in A once the gimbal turns. Fixes treated as white average their
noise away but not this bias, and the filter becomes overconfident (in
tests/test_filter_misalignment.py, 0.1 deg per axis under 0.01 deg of white
noise: attitude NEES 150-10,000 instead of 3). The option adds
``m_C`` to the nominal state (initially ``initialize(camera_misalignment_C_rad=...)``,
default 0) and its error ``dm_C`` (additive, ``m_true = m_nom + dm``) to the
error state, which becomes ``[dtheta_A, dv_W, dp_W, db_g, db_a, dm_C]`` (18,):

* dynamics: ``dm_C' = w_m`` (a random walk of density
  ``K_m = config.camera_misalignment_walk_rad_per_sqrt_s``, default 0 = constant):
  ``F[m, m] = I3``, ``Q[m, m] = K_m^2 dt I3``; the prior ``P0[m, m] = sigma_m^2 I3``
  (``config.camera_misalignment_sigma_rad``).
* attitude measurement (and the attitude rows of a pose): with
  ``a = R_CA^T m_nom`` the predicted fix is ``R_nom Exp(a)`` and::

      y = Log((R_nom Exp(a))^T R_meas)
        = Log(Exp(-a) Exp(dtheta) Exp(a + R_CA^T dm))           (R_true = R_nom Exp(dtheta))
        = Exp(-a) dtheta + Jr(a) R_CA^T dm + O(2)               (Exp(-a) Exp(v) Exp(a) = Exp(Exp(-a) v);
                                                                 Exp(a + d) = Exp(a) Exp(Jr(a) d) + O(d^2))
      H[:, dtheta] = R(a)^T                                     (3, 3)
      H[:, dm]     = Jr(a) R_CA^T                               (3, 3)
      Jr(a) = I - (1 - cos|a|) / |a|^2 [a]x + (|a| - sin|a|) / |a|^3 [a]x^2

  (to first order in the small ``a``: ``I`` and ``R_CA^T``; they differ by
  ``|a|`` ~ 0.2 %, kept as they cost nothing). The fix's noise covariance is
  the one given (the misalignment is not in it).
* position rows: unchanged. The optical centre ``c_W = -R_CW^T t_CW`` does not
  depend on ``R_CA``; the CG's ``p_W = c_W - R_WA_meas m_A`` would pick up
  ``R_WA [m_A]x a`` (< 1 mm for a 0.35 m lever arm and 0.1 deg), neglected as
  :mod:`landsim.vision.fix` neglects the lever-arm terms.
* injection: ``m_nom <- m_nom + dm``; the reset Jacobian is ``I`` on this block
  (additive), so only the attitude block of ``G`` (Sola 2017 eq. 287) changes
  ``P``, as without the option.
* gate recovery (see :class:`FilterConfig`): the correction and the reopened
  biases are those of the 15 navigation states; the misalignment keeps its
  value and covariance (a lost track is put down to the IMU).

Observability: ``m_C`` is told apart from the attitude error when the camera
turns -- with the aircraft or on its gimbal. Between two images the fixes
give the rotation of the true camera, ``R_WA R_CA^T Exp(m_C)``; the gyro and
the encoders give that of ``R_WA R_CA^T``; the two differ by ``m_C`` across
the rotation axis (hand-eye calibration), so rotations about two axes
determine it. Attitude known independently of the camera (GNSS velocity
with horizontal accelerations, e.g. turns) adds to it, little in the tests.
A camera that keeps its line of sight on the target turns mostly about that
line (with the aircraft's bank): the component about it converges slowest.
Without rotation (steady flight, gimbal still) the filter keeps the sum
``dtheta + a`` sharp and the attitude sigma at the misalignment's prior:
consistent rather than overconfident. With ``camera_misalignment_sigma_rad = 0``
(the default) none of this exists: the filter is the 15-state one, operation
for operation.

Gating: every update is tested before it is applied: the normalised
innovation squared ``NIS = y^T S^-1 y`` is compared with the chi-square
quantile of ``config.gate_probability`` for the measurement's dof; a larger
NIS rejects the measurement (counted, logged with its NIS, estimate unchanged).
When every measurement of one kind is rejected, the rejected innovations
form a run; a run that fits the signature of an IMU bias jump (innovations
growing from zero, :mod:`landsim.nav.recovery`) tells the filter it has lost
track, and it corrects itself by the fitted jump before fusing the newest
measurement; a run that does not (a wrong fix, a burst of them, a jumped
GNSS) stays rejected (see :class:`FilterConfig`, "Gate recovery").

Barometer bias (optional: ``config.baro_bias_sigma_m > 0``): a barometric
height is the true height plus a bias ``b_h`` that is constant but for a slow
drift (the residual of zeroing the altimeter at the field, then weather and
temperature). Fused as white noise, a constant bias averages away as if it
were noise and the filter grows overconfident in height. The option adds
``b_h`` to the nominal state and its error to the error state (the last
one): ``h = -p_z + b_h``, ``H = [-1 on dp_z, +1 on db_h]``; dynamics a random
walk of density ``config.baro_bias_walk_m_per_sqrt_s``, prior
``config.baro_bias_sigma_m``. The bias is observed once another sensor knows
the height better (vision near the runway; GNSS height, weakly).

Delayed measurements: the filter keeps a ring of the IMU epochs of the last
``max_delay_s`` (plus one), each with its time, the prior
nominal state and covariance (after ``predict``, before any update), the IMU
sample, and the measurements accepted at that epoch. A measurement taken at
``t_meas`` earlier than the filter's time is fused at the nearest epoch: the
filter rolls back to that epoch's prior, re-applies the measurements already
accepted there, gates and applies the new one, then re-propagates with the
stored IMU samples, re-applying every later accepted measurement (without
re-gating: the original decision stands). The result is the same, to
rounding, as if the measurement had arrived on time (and in that order), at
the cost of one ``predict`` per epoch of delay. The re-propagation is done
once, at the next ``predict`` / ``estimate`` (or when a measurement for a
later epoch comes in), so several late measurements delivered together share
it. A measurement older than the ring is rejected (``reason="too_old"``).
An epoch is matched within half an IMU period; measurement times are not
interpolated between epochs.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from landsim.nav.recovery import KINDS as RECOVERY_KINDS
from landsim.nav.recovery import STEP_KINDS as _STEP_KINDS
from landsim.nav.recovery import fit_bias_jump, fit_step, signature
from landsim.frames import (
    R_to_euler,
    R_to_quat,
    cross3,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_to_R,
    skew,
)
from landsim.sensing.imu import ICM_20602, ImuSample, ImuSpec
from landsim.stats import chi2_quantile
from landsim.validate import finite_array

__all__ = [
    "GRAVITY_W_MPS2",
    "ERROR_STATE",
    "CAMERA_MISALIGNMENT_STATE",
    "FilterConfig",
    "NavEstimate",
    "UpdateResult",
    "GateCounts",
    "NavFilter",
    "initial_covariance",
    "euler_jacobian",
]

#: Gravity in W (z down), m/s^2.
GRAVITY_W_MPS2 = np.array([0.0, 0.0, 9.80665])

#: Error-state blocks: name -> slice into the 15-vector (and the 15x15 covariance).
ERROR_STATE = {
    "dtheta_A_rad": slice(0, 3),
    "dv_W_mps": slice(3, 6),
    "dp_W_m": slice(6, 9),
    "db_g_A_radps": slice(9, 12),
    "db_a_A_mps2": slice(12, 15),
}
_TH, _V, _P, _BG, _BA = ERROR_STATE.values()
#: The optional camera-misalignment block (``FilterConfig.camera_misalignment_sigma_rad > 0``):
#: name -> slice into the 18-vector (and the 18x18 covariance) after the 15 of ERROR_STATE.
CAMERA_MISALIGNMENT_STATE = {"dm_C_rad": slice(15, 18)}
(_M,) = CAMERA_MISALIGNMENT_STATE.values()
_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False  # shared by every NavEstimate of a filter without the misalignment
_KINDS = ("attitude", "position", "velocity", "height", "pose")
_FRAMES = ("A", "W")


# --------------------------------------------------------------------------
# small rotation helpers (quaternions (w, x, y, z))
# --------------------------------------------------------------------------
def _rotation(R, arg: str, what: str) -> np.ndarray:
    """``R`` as a (3, 3) float array if it is a proper rotation matrix (within 1e-6), or ValueError."""
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"{arg} must be a (3, 3) array, got shape {R.shape}")
    a, b, c, d, e, f, g, h, i = R.ravel().tolist()
    # R^T R = I (columns orthonormal) and det R = +1, in plain floats (cheap for 3x3; NaN fails)
    dev = max(
        abs(a * a + d * d + g * g - 1.0), abs(b * b + e * e + h * h - 1.0), abs(c * c + f * f + i * i - 1.0),
        abs(a * b + d * e + g * h), abs(a * c + d * f + g * i), abs(b * c + e * f + h * i),
    )
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if not (dev <= 1e-6 and det > 0.0):
        raise ValueError(f"{what} is not a finite proper rotation matrix (orthonormal, det +1) within 1e-6")
    return R


def _as_quat(R_WA=None, quat_WA=None, name: str = "attitude") -> np.ndarray:
    if (R_WA is None) == (quat_WA is None):
        raise ValueError(f"give exactly one of R_WA or quat_WA for the {name}")
    if R_WA is not None:
        return R_to_quat(_rotation(R_WA, "R_WA", f"the {name} R_WA"))
    q = np.asarray(quat_WA, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ValueError(f"quat_WA must be a finite (4,) array (w, x, y, z), got {quat_WA!r}")
    n = np.linalg.norm(q)
    if abs(n - 1.0) > 1e-6:
        raise ValueError(f"quat_WA must have unit norm, got norm {n}")
    return q / n


def _right_jacobian(a: np.ndarray) -> np.ndarray:
    """(3, 3) right Jacobian of SO(3) at the rotation vector ``a`` (3,) rad:
    ``Exp(a + d) = Exp(a) Exp(Jr(a) d) + O(d^2)``."""
    A = skew(a)
    n2 = float(a @ a)
    if n2 < 1e-6:  # |a| < 1e-3 rad: series, truncation error below |a|^4 / 720 ~ 1e-15
        c1, c2 = 0.5 - n2 / 24.0, 1.0 / 6.0 - n2 / 120.0
    else:
        n = math.sqrt(n2)
        c1, c2 = (1.0 - math.cos(n)) / n2, (n - math.sin(n)) / (n2 * n)
    # Jr(a) = I - (1 - cos|a|) / |a|^2 [a]x + (|a| - sin|a|) / |a|^3 [a]x^2
    return np.eye(3) - c1 * A + c2 * (A @ A)


def _cov(value, n: int, name: str) -> np.ndarray:
    """A symmetric positive definite (n, n) covariance (symmetrised), or ValueError."""
    a = np.asarray(value, dtype=float)
    if a.shape != (n, n):
        raise ValueError(f"{name} must be a ({n}, {n}) array, got shape {a.shape}")
    if n == 3:  # plain floats: symmetry and Sylvester's criterion (NaN fails every test)
        p, q, r, u, v, w, x, y, z = a.ravel().tolist()
        scale = max(abs(p), abs(v), abs(z), 1e-300)
        if not (abs(q - u) <= 1e-9 * scale and abs(r - x) <= 1e-9 * scale and abs(w - y) <= 1e-9 * scale):
            raise ValueError(f"{name} must be finite and symmetric")
        det = p * (v * z - w * w) - q * (q * z - w * r) + r * (q * w - v * r)
        if not (p > 0.0 and p * v - q * q > 0.0 and det > 0.0 and math.isfinite(p + v + z)):
            raise ValueError(f"{name} must be positive definite (and finite)")
        return 0.5 * (a + a.T)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    scale = max(float(np.max(np.abs(a))), 1e-300)
    if np.max(np.abs(a - a.T)) > 1e-9 * scale:
        raise ValueError(f"{name} must be symmetric")
    a = 0.5 * (a + a.T)
    try:
        np.linalg.cholesky(a)
    except np.linalg.LinAlgError:
        raise ValueError(f"{name} must be positive definite") from None
    return a


def _time(t_s, name: str = "t_s") -> float:
    if isinstance(t_s, bool) or not isinstance(t_s, (int, float, np.integer, np.floating)) or not math.isfinite(t_s):
        raise ValueError(f"{name} must be a finite number of seconds, got {t_s!r}")
    return float(t_s)


def _sigmas(value, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape == ():
        a = np.full(3, float(a))
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a <= 0.0):
        raise ValueError(f"{name} must be a positive number or (3,) array of positive numbers, got {value!r}")
    return a


# --------------------------------------------------------------------------
# configuration and typed values
# --------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class FilterConfig:
    """Noise model and bookkeeping of :class:`NavFilter`.

    The IMU densities are those of the :class:`~landsim.sensing.imu.ImuSpec`
    (white noise ``N``, bias random walk ``K``); the discrete process noise
    per step ``dt`` is ``Q = diag(N_g^2 dt I3, N_a^2 dt I3, 0, K_g^2 dt I3,
    K_a^2 dt I3)`` (first order). The defaults are :data:`ICM_20602`'s.

    Gate recovery (``gate_recovery``): while the gate rejects every
    measurement of one kind (attitude, pose, velocity), the rejected
    innovations are kept as a *run* (those of the last ``recovery_window_s``
    before the newest). When a run of at least ``recovery_run_min``
    measurements spanning ``recovery_min_span_s`` fits the signature of an
    IMU bias jump -- innovations that grow from zero as a ramp since an onset
    after the last accepted measurement, within the chi-square quantile of
    ``recovery_probability`` and with a jump below ``max_gyro_bias_jump_radps``
    / ``max_accel_bias_jump_mps2`` (:func:`landsim.nav.recovery.fit_bias_jump`)
    -- the filter has lost track: it corrects its state by the fitted jump
    (bias, and the attitude, velocity and position errors it caused), gives
    the fitted jump's uncertainty to the corrected states, and fuses the newest
    measurement through the gate. A single measurement never reopens the gate;
    a step (a wrong fix, a burst of identical ones, a jumped GNSS) does not
    fit a ramp and stays rejected, as does a measurement that disagrees with
    the run. Position and height have no recovery: a GNSS or barometer that
    disagrees with a confident filter is the sensor's fault (the filter's
    position confidence comes from kinds that do recover).

    Camera misalignment: ``camera_misalignment_sigma_rad > 0`` adds the
    camera's rotation ``m_C`` (3,) rad in C to the state (error state 18; see
    the module docstring, "Camera misalignment"); attitude and pose fixes
    must then carry the gimbal's ``R_CA``. 0 (the default) is the 15-state
    filter, bit for bit.
    """

    imu_rate_hz: float = 120.0  #: nominal IMU rate (sizes the history; epochs are matched within half a period)
    gyro_noise_density_radps_per_sqrt_hz: float = ICM_20602.gyro_noise_density_radps_per_sqrt_hz
    accel_noise_density_mps2_per_sqrt_hz: float = ICM_20602.accel_noise_density_mps2_per_sqrt_hz
    gyro_bias_walk_radps_per_sqrt_s: float = ICM_20602.gyro_bias_walk_radps_per_sqrt_s
    accel_bias_walk_mps2_per_sqrt_s: float = ICM_20602.accel_bias_walk_mps2_per_sqrt_s
    gate_probability: float = 0.9999  #: chi-square probability of the Mahalanobis gate
    max_delay_s: float = 0.5  #: oldest measurement (relative to the filter time) that can still be fused
    max_imu_gap_s: float = 0.1  #: a predict step longer than this raises ValueError
    gate_recovery: bool = True  #: see "Gate recovery"; False: a closed gate stays closed
    recovery_run_min: int = 5  #: rejected measurements a run needs before it can reopen the gate
    recovery_min_span_s: float = 0.25  #: ... and the time from its first to its newest
    recovery_window_s: float = 1.5  #: rejected measurements older than this before the newest leave the run ...
    #: ... unless fewer than recovery_run_min are left: then those of this long before the newest stay
    recovery_sparse_window_s: float = 5.0
    #: a vision run (attitude, pose) that is no bias jump but agrees with itself about one
    #: offset for this long overrules the filter (landsim.nav.recovery.fit_step)
    recovery_step_s: float = 1.0
    recovery_probability: float = 0.9999  #: chi-square probability of the run's consistency test
    #: plausibility bounds of a bias jump (larger ones are taken for the sensor's fault):
    #: gyro 20 deg/s (the largest step landsim's fault table allows), accelerometer 5 m/s^2
    max_gyro_bias_jump_radps: float = math.radians(20.0)
    max_accel_bias_jump_mps2: float = 5.0
    update_log_length: int = 100_000  #: UpdateResults kept (oldest dropped)
    #: False: samples are instantaneous values, integrated by the trapezoid of
    #: consecutive samples. True: each sample is the mean over the interval
    #: that ends at its time stamp (delta-angle / delta-velocity outputs, or
    #: the IMU of landsim.nav.navigator, matched to JSBSim's kinematics) and is
    #: integrated alone over that interval.
    imu_interval_means: bool = False
    #: magnitude of gravity (m/s^2, down in W); landsim.nav.navigator sets it to the
    #: normal gravity of JSBSim's earth at the runway (9.780 at the equator)
    gravity_mps2: float = 9.80665
    #: the earth's rotation vector in W (rad/s). W turns with the earth, so the
    #: velocity equation has the Coriolis term -2 omega x v (0.002 m/s^2 at
    #: 15 m/s, otherwise absorbed into the accelerometer bias estimate). The
    #: gyro needs no correction: landsim's IMU senses the body rate relative
    #: to the earth (JSBSim's p, q, r). landsim.nav.navigator sets it from the
    #: runway's latitude and heading; zero = W treated as inertial.
    earth_rate_W_radps: tuple = (0.0, 0.0, 0.0)
    #: prior 1-sigma (rad, each axis of C) of the camera's constant misalignment m_C
    #: (boresight, gimbal encoder zero offsets, target survey): > 0 adds m_C to the
    #: state (18 error states); 0 = no misalignment states (the 15-state filter)
    camera_misalignment_sigma_rad: float = 0.0
    #: random-walk density of m_C (rad/sqrt(s): its sigma grows as K sqrt(t)); 0 =
    #: constant over the episode. Needs camera_misalignment_sigma_rad > 0.
    camera_misalignment_walk_rad_per_sqrt_s: float = 0.0
    #: prior 1-sigma (m) of the barometer's bias b_h (its turn-on bias, the residual of
    #: zeroing the altimeter at the field): > 0 adds b_h to the state (one more error
    #: state, after the misalignment's; heights are then measured as -p_z + b_h);
    #: 0 = no barometer-bias state (a height is -p_z)
    baro_bias_sigma_m: float = 0.0
    #: random-walk density of b_h (m/sqrt(s)): the barometer's drift (weather,
    #: temperature). Needs baro_bias_sigma_m > 0.
    baro_bias_walk_m_per_sqrt_s: float = 0.0

    def __post_init__(self):
        for f in (
            "gyro_noise_density_radps_per_sqrt_hz",
            "accel_noise_density_mps2_per_sqrt_hz",
            "gyro_bias_walk_radps_per_sqrt_s",
            "accel_bias_walk_mps2_per_sqrt_s",
            "max_delay_s",
            "camera_misalignment_sigma_rad",
            "camera_misalignment_walk_rad_per_sqrt_s",
            "baro_bias_sigma_m",
            "baro_bias_walk_m_per_sqrt_s",
        ):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0.0:
                raise ValueError(f"{f} must be a finite number >= 0, got {v!r}")
        for f in ("imu_rate_hz", "max_imu_gap_s"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0.0:
                raise ValueError(f"{f} must be a positive finite number, got {v!r}")
        p = self.gate_probability
        if isinstance(p, bool) or not isinstance(p, float) or not (0.0 < p < 1.0):
            raise ValueError(f"gate_probability must be a float in (0, 1), got {p!r}")
        n = self.update_log_length
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"update_log_length must be an integer >= 0, got {n!r}")
        if not isinstance(self.gate_recovery, bool):
            raise ValueError(f"gate_recovery must be True or False, got {self.gate_recovery!r}")
        m = self.recovery_run_min
        if isinstance(m, bool) or not isinstance(m, int) or m < 3:
            raise ValueError(f"recovery_run_min must be an integer >= 3, got {m!r}")
        if not (isinstance(self.recovery_step_s, (int, float)) and not isinstance(self.recovery_step_s, bool)
                and 0.0 < self.recovery_step_s < self.recovery_window_s):
            raise ValueError(f"recovery_step_s must be a number in (0, recovery_window_s), got {self.recovery_step_s!r}")
        if not (isinstance(self.recovery_sparse_window_s, (int, float)) and not isinstance(self.recovery_sparse_window_s, bool)
                and self.recovery_sparse_window_s >= self.recovery_window_s):
            raise ValueError(f"recovery_sparse_window_s must be a number >= recovery_window_s, got {self.recovery_sparse_window_s!r}")
        for f in ("recovery_window_s", "max_gyro_bias_jump_radps", "max_accel_bias_jump_mps2"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0.0:
                raise ValueError(f"{f} must be a positive finite number, got {v!r}")
        v = self.recovery_min_span_s
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 <= v < self.recovery_window_s):
            raise ValueError(f"recovery_min_span_s must be a number in [0, recovery_window_s), got {v!r}")
        p = self.recovery_probability
        if isinstance(p, bool) or not isinstance(p, float) or not (0.0 < p < 1.0):
            raise ValueError(f"recovery_probability must be a float in (0, 1), got {p!r}")
        if self.camera_misalignment_walk_rad_per_sqrt_s > 0.0 and self.camera_misalignment_sigma_rad == 0.0:
            raise ValueError(
                "camera_misalignment_walk_rad_per_sqrt_s > 0 needs camera_misalignment_sigma_rad > 0 "
                "(the misalignment states exist only with a prior)"
            )
        if self.baro_bias_walk_m_per_sqrt_s > 0.0 and self.baro_bias_sigma_m == 0.0:
            raise ValueError("baro_bias_walk_m_per_sqrt_s > 0 needs baro_bias_sigma_m > 0 "
                             "(the barometer-bias state exists only with a prior)")

    @classmethod
    def from_imu(
        cls,
        spec: ImuSpec,
        *,
        imu_rate_hz: float = 120.0,
        noise_scale: float = 1.0,
        gate_probability: float = 0.9999,
        max_delay_s: float = 0.5,
    ) -> "FilterConfig":
        """The noise model of an IMU part, each density multiplied by ``noise_scale`` (>= 1 to be conservative)."""
        if not isinstance(spec, ImuSpec):
            raise ValueError(f"spec must be an ImuSpec, got {type(spec).__name__}")
        if (
            isinstance(noise_scale, bool)
            or not isinstance(noise_scale, (int, float))
            or not (noise_scale > 0.0 and math.isfinite(noise_scale))
        ):
            raise ValueError(f"noise_scale must be a positive number, got {noise_scale!r}")
        k = float(noise_scale)
        return cls(
            imu_rate_hz=imu_rate_hz,
            gyro_noise_density_radps_per_sqrt_hz=k * spec.gyro_noise_density_radps_per_sqrt_hz,
            accel_noise_density_mps2_per_sqrt_hz=k * spec.accel_noise_density_mps2_per_sqrt_hz,
            gyro_bias_walk_radps_per_sqrt_s=k * spec.gyro_bias_walk_radps_per_sqrt_s,
            accel_bias_walk_mps2_per_sqrt_s=k * spec.accel_bias_walk_mps2_per_sqrt_s,
            gate_probability=gate_probability,
            max_delay_s=max_delay_s,
        )


@dataclass(frozen=True)
class NavEstimate:
    """The filter's estimate at ``t_s`` (SI; W and A frames), with 1-sigmas from its covariance."""

    t_s: float
    quat_WA: np.ndarray  #: (4,) (w, x, y, z), w >= 0
    R_WA: np.ndarray  #: (3, 3) body A -> runway W
    yaw_rad: float
    pitch_rad: float
    roll_rad: float
    vel_W_mps: np.ndarray  #: (3,)
    pos_W_m: np.ndarray  #: (3,); z = -height
    gyro_bias_A_radps: np.ndarray  #: (3,)
    accel_bias_A_mps2: np.ndarray  #: (3,)
    rate_A_radps: np.ndarray  #: (3,) last gyro sample minus the estimated bias (zeros before the first)
    attitude_sigma_A_rad: np.ndarray  #: (3,) 1-sigma of dtheta_A about the body axes
    yaw_sigma_rad: float
    pitch_sigma_rad: float
    roll_sigma_rad: float
    vel_sigma_W_mps: np.ndarray  #: (3,)
    pos_sigma_W_m: np.ndarray  #: (3,)
    gyro_bias_sigma_A_radps: np.ndarray  #: (3,)
    accel_bias_sigma_A_mps2: np.ndarray  #: (3,)
    cov: np.ndarray  #: (15, 15) error-state covariance (order of ERROR_STATE)
    #: (3,) rad, the camera misalignment m_C in C (see the module docstring; zeros
    #: without config.camera_misalignment_sigma_rad)
    camera_misalignment_C_rad: np.ndarray
    camera_misalignment_sigma_C_rad: np.ndarray  #: (3,) rad, its 1-sigma per axis of C (zeros without the option)
    #: (n, n) covariance of the whole error state, n = 15 (the same array as ``cov``),
    #: + 3 with the misalignment, + 1 with the barometer bias (ERROR_STATE, then
    #: CAMERA_MISALIGNMENT_STATE, then the barometer bias)
    cov_full: np.ndarray
    baro_bias_m: float = 0.0  #: the barometer's bias b_h, m (0 without config.baro_bias_sigma_m)
    baro_bias_sigma_m: float = 0.0  #: its 1-sigma, m (0 without the option)

    @property
    def height_m(self) -> float:
        return -float(self.pos_W_m[2])


@dataclass(frozen=True)
class UpdateResult:
    """What one measurement update did."""

    kind: str  #: "attitude", "position", "velocity", "height" or "pose"
    t_s: float  #: time the measurement was taken
    t_fused_s: float  #: time of the IMU epoch it was fused at (nan if too old)
    accepted: bool
    reason: str  #: "" accepted, "recovery" accepted after a gate recovery, "gate" rejected (NIS above the gate), "too_old" rejected
    nis: float  #: y^T S^-1 y (nan if too old)
    dof: int  #: measurement dimension
    gate: float  #: chi-square threshold the NIS was compared with
    lag_steps: int  #: IMU epochs between the fusion epoch and the filter time (re-propagated if accepted)
    innovation: np.ndarray  #: (dof,) y = z - h(x_nom) (filterpy's ``y`` if accepted)
    innovation_cov: np.ndarray  #: (dof, dof) S = H P H^T + R (filterpy's ``S`` if accepted)


@dataclass(frozen=True)
class _Recovery:
    """A gate recovery's state correction: the bias jump fitted to a run of
    rejected measurements (:func:`landsim.nav.recovery.fit_bias_jump`), kept
    with the measurement it let through so that a replay applies it again."""

    kind: str  #: the run's kind: "attitude", "velocity" or "pose"
    tau_s: float  #: time from the fitted onset to the measurement
    params: np.ndarray  #: (6,) the jump's error rates (s in A, c in W; see landsim.nav.recovery), or a step's offset
    cov: np.ndarray  #: (p, p) their covariance
    R_WA: np.ndarray  #: (3, 3) the nominal attitude the velocity rates are rotated with
    T: np.ndarray  #: (3, 3) -R [f]x there: the tilt's effect on the velocity error rate
    step: bool = False  #: a persistent offset (landsim.nav.recovery.fit_step), not a bias jump: params is the offset


@dataclass(frozen=True)
class GateCounts:
    accepted: int = 0  #: including recoveries
    rejected: int = 0  #: by the gate
    too_old: int = 0  #: older than the history
    recoveries: int = 0  #: accepted after a gate recovery (see FilterConfig)


def initial_covariance(
    *, attitude_sigma_rad, velocity_sigma_mps, position_sigma_m, gyro_bias_sigma_radps, accel_bias_sigma_mps2
) -> np.ndarray:
    """Diagonal (15, 15) error-state covariance from 1-sigmas (each a number or a (3,) array).

    ``attitude_sigma_rad`` is about the body axes (dtheta_A); velocity and
    position per W axis; biases per A axis.
    """
    parts = [
        _sigmas(attitude_sigma_rad, "attitude_sigma_rad"),
        _sigmas(velocity_sigma_mps, "velocity_sigma_mps"),
        _sigmas(position_sigma_m, "position_sigma_m"),
        _sigmas(gyro_bias_sigma_radps, "gyro_bias_sigma_radps"),
        _sigmas(accel_bias_sigma_mps2, "accel_bias_sigma_mps2"),
    ]
    return np.diag(np.concatenate(parts) ** 2)


def euler_jacobian(yaw_rad: float, pitch_rad: float, roll_rad: float) -> np.ndarray:
    """(3, 3) J with ``d(roll, pitch, yaw) = J @ dtheta_A`` for a small body-frame rotation.

    The inverse of the body-rate relation ``omega_A = E(roll, pitch) d/dt(roll, pitch, yaw)``
    of the Z-Y-X Euler angles; singular at pitch = +-90 deg.
    """
    sr, cr = math.sin(roll_rad), math.cos(roll_rad)
    cp, tp = math.cos(pitch_rad), math.tan(pitch_rad)
    return np.array([[1.0, sr * tp, cr * tp], [0.0, cr, -sr], [0.0, sr / cp, cr / cp]])


# --------------------------------------------------------------------------
# the filter
# --------------------------------------------------------------------------
class NavFilter:
    """Error-state Kalman filter fusing an IMU with vision, GNSS and baro (see the module docstring).

    Matrices (held by ``self.kf``, a :class:`filterpy.kalman.KalmanFilter`), n = 15, or
    18 with the camera misalignment (``config.camera_misalignment_sigma_rad > 0``):

    * ``kf.x`` (n,): error state, zero between updates (injected into the nominal state and reset).
    * ``kf.P`` (n, n): error-state covariance.
    * ``F`` (n, n): discrete error transition of one IMU step, first order ``I + A dt``.
    * ``Q`` (n, n): discrete process noise of one IMU step.
    * ``H`` (m, n), ``R`` (m, m): per update, m = 1, 3 or 6; ``kf.y`` (m,), ``kf.S`` (m, m)
      and ``kf.log_likelihood`` are those of the last update filterpy ran -- which, once a
      late measurement has been re-propagated over, is a re-applied one: use the
      :class:`UpdateResult` returned by each update for its own innovation.

    After a late measurement, ``kf`` and the working state stay at that
    measurement's epoch until the next :meth:`predict` or :meth:`estimate`,
    which re-propagate once to the newest epoch (so several late measurements
    delivered together cost one re-propagation); read the estimate through
    :meth:`estimate`.

    Usage::

        f = NavFilter(FilterConfig.from_imu(ICM_20602))
        f.initialize(t_s=0.0, R_WA=R0, vel_W_mps=v0, pos_W_m=p0, cov=P0)
        f.predict(imu_sample)                      # every IMU sample, in time order
        f.update_attitude(t_taken, R_WA_meas, cov_A, frame="A")   # whenever a fix arrives
        est = f.estimate()

    With the camera misalignment, every attitude / pose fix also carries the
    gimbal's camera-to-body rotation of its image::

        f = NavFilter(dataclasses.replace(cfg, camera_misalignment_sigma_rad=math.radians(0.1)))
        f.update_pose(t_taken, R_WA_meas, p_W_meas, cov_6x6, frame="A", R_CA=R_CA)
        est.camera_misalignment_C_rad, est.camera_misalignment_sigma_C_rad

    Args:
        config: noise model and bookkeeping; ``None`` = ``FilterConfig()``.
    """

    def __init__(self, config: FilterConfig | None = None):
        if config is None:
            config = FilterConfig()
        if not isinstance(config, FilterConfig):
            raise ValueError(f"config must be a FilterConfig, got {type(config).__name__}")
        self.config = config
        self._g_W = np.array([0.0, 0.0, float(config.gravity_mps2)])
        w_ie = np.asarray(config.earth_rate_W_radps, dtype=float).reshape(3)
        if not np.all(np.isfinite(w_ie)):
            raise ValueError(f"earth_rate_W_radps must be 3 finite numbers, got {config.earth_rate_W_radps!r}")
        self._w_ie_W = w_ie
        self._coriolis = bool(np.any(w_ie != 0.0))
        #: camera misalignment states (error state 18) or not (15)
        self._misaligned = config.camera_misalignment_sigma_rad > 0.0
        #: barometer-bias state (one more error state, after the misalignment's) or not
        self._baro_state = config.baro_bias_sigma_m > 0.0
        n = 15 + 3 * self._misaligned
        #: index of the barometer bias in the error state (n - 1), None without it
        self._B = n if self._baro_state else None
        self._n = n = n + self._baro_state
        self.kf = KalmanFilter(dim_x=n, dim_z=3)
        # Nominal state, one array with views: q_WA (w,x,y,z), v_W, p_W, b_g, b_a [, m_C] [, b_h].
        self._x = np.zeros(n + 1)
        self._q, self._v, self._p = self._x[0:4], self._x[4:7], self._x[7:10]
        self._bg, self._ba = self._x[10:13], self._x[13:16]
        k = 16 + 3 * self._misaligned
        self._m = self._x[16:k]  # (3,) camera misalignment in C; empty without the option
        self._bh = self._x[k:k + self._baro_state]  # (1,) barometer bias, m; empty without the option
        self._R = np.eye(3)  # R(q_WA), kept in step with self._q
        self._F = np.eye(n)
        self._Q = np.zeros((n, n))
        self._Q_dt = math.nan
        self._I3 = np.eye(3)
        # Measurement matrices H (m, n). With the misalignment, the attitude rows of
        # "attitude" and "pose" depend on the fix's R_CA and are filled per fix.
        self._H = {k: np.zeros((m, n)) for k, m in (("attitude", 3), ("position", 3), ("velocity", 3), ("height", 1), ("pose", 6))}
        self._H["attitude"][:, _TH] = np.eye(3)
        self._H["position"][:, _P] = np.eye(3)
        self._H["velocity"][:, _V] = np.eye(3)
        self._H["height"][0, 8] = -1.0  # height = -p_z [+ b_h]
        if self._baro_state:
            self._H["height"][0, self._B] = 1.0
        self._H["pose"][0:3, _TH] = np.eye(3)
        self._H["pose"][3:6, _P] = np.eye(3)
        self._P0 = np.eye(n)
        p = config.gate_probability
        self._gate = {dof: chi2_quantile(p, dof) for dof in (1, 3, 6)}
        self._tol_s = 0.5 / config.imu_rate_hz + 1e-9
        # History ring of IMU epochs.
        n = int(math.ceil(config.max_delay_s * config.imu_rate_hz - 1e-9)) + 2
        self._cap = n
        self._h_t = np.full(n, np.inf)
        self._h_x = np.zeros((n, self._n + 1))
        self._h_P = np.zeros((n, self._n, self._n))
        self._h_gyro = np.zeros((n, 3))
        self._h_accel = np.zeros((n, 3))
        self._h_has_imu = np.zeros(n, dtype=bool)
        self._h_meas: list[list] = [[] for _ in range(n)]
        self.reset()

    # ------------------------------------------------------------------ setup
    def reset(self) -> None:
        """Forget everything: back to the uninitialised state, counters and log cleared."""
        self._initialized = False
        self._t = math.nan
        self._head = 0
        self._count = 0
        # Lazy re-propagation (see _move_to): the state in self._x / kf.P is the
        # posterior at epoch `_cursor`; stored priors are valid up to `_valid_to`;
        # `_snapshot` is the head's posterior saved when the cursor left it, valid
        # while nothing has been accepted since.
        self._cursor = 0
        self._valid_to = 0
        self._snapshot = None
        self._h_t[:] = np.inf
        self._h_has_imu[:] = False
        for lst in self._h_meas:
            lst.clear()
        self._counts = {k: [0, 0, 0, 0] for k in _KINDS}
        #: per kind: [consecutive gate rejections, time of the last accepted measurement]
        self._gate_state = {k: [0, -math.inf] for k in _KINDS}
        #: per kind with a recovery: the run of rejected measurements, (t_s, innovation, S) each
        self._runs = {k: [] for k in RECOVERY_KINDS}
        self._log: deque[UpdateResult] = deque(maxlen=self.config.update_log_length)
        self.kf.x = np.zeros(self._n)
        self.kf.P = np.eye(self._n)

    def initialize(
        self,
        *,
        t_s: float,
        R_WA=None,
        quat_WA=None,
        vel_W_mps,
        pos_W_m,
        gyro_bias_A_radps=(0.0, 0.0, 0.0),
        accel_bias_A_mps2=(0.0, 0.0, 0.0),
        camera_misalignment_C_rad=(0.0, 0.0, 0.0),
        baro_bias_m=0.0,
        cov,
    ) -> None:
        """Start (or restart) from a given state and its (15, 15) error-state covariance.

        Give the attitude as ``R_WA`` (3, 3) or ``quat_WA`` (4,) (w, x, y, z).
        ``cov`` is in the order of :data:`ERROR_STATE` (attitude error in A);
        :func:`initial_covariance` builds a diagonal one.

        With the camera misalignment (``config.camera_misalignment_sigma_rad > 0``):
        ``camera_misalignment_C_rad`` (3,) rad is its initial estimate (e.g.
        from a calibration; default 0), and ``cov`` is either (15, 15) --
        padded with the prior ``camera_misalignment_sigma_rad^2 I3``,
        uncorrelated -- or the full (18, 18) in the order ERROR_STATE,
        CAMERA_MISALIGNMENT_STATE. Without it ``camera_misalignment_C_rad``
        must stay zero.

        With the barometer-bias state (``config.baro_bias_sigma_m > 0``):
        ``baro_bias_m`` is its initial estimate (default 0), and ``cov`` may
        leave out its row (padded with the prior ``baro_bias_sigma_m^2``).
        """
        t = _time(t_s)
        q = _as_quat(R_WA, quat_WA)
        v = finite_array(vel_W_mps, (3,), "vel_W_mps")
        p = finite_array(pos_W_m, (3,), "pos_W_m")
        bg = finite_array(gyro_bias_A_radps, (3,), "gyro_bias_A_radps")
        ba = finite_array(accel_bias_A_mps2, (3,), "accel_bias_A_mps2")
        m = finite_array(camera_misalignment_C_rad, (3,), "camera_misalignment_C_rad")
        if not self._misaligned and np.any(m != 0.0):
            raise ValueError(
                "camera_misalignment_C_rad must be zero without camera misalignment states "
                "(set FilterConfig.camera_misalignment_sigma_rad > 0)"
            )
        bh = baro_bias_m
        if isinstance(bh, bool) or not isinstance(bh, (int, float, np.floating)) or not math.isfinite(bh):
            raise ValueError(f"baro_bias_m must be a finite number of metres, got {bh!r}")
        if not self._baro_state and bh != 0.0:
            raise ValueError("baro_bias_m must be zero without a barometer-bias state (set FilterConfig.baro_bias_sigma_m > 0)")
        # P0 = blockdiag(cov, [sigma_m^2 I3], [sigma_h^2]): cov may hold the first 15
        # states, the first 15 + 3 (misalignment on), or all n
        n, k = self._n, 15 + 3 * self._misaligned
        sizes = sorted({15, k, n})
        shape = np.shape(cov)
        if len(shape) != 2 or shape[0] != shape[1] or shape[0] not in sizes:
            raise ValueError(f"cov must be a square array of size {' or '.join(map(str, sizes))} "
                             f"(the error states in the order of ERROR_STATE, then the optional ones), got shape {shape}")
        P0 = np.zeros((n, n))
        c = shape[0]
        P0[:c, :c] = _cov(cov, c, "cov")
        if self._misaligned and c < 18:
            P0[_M, _M] = self.config.camera_misalignment_sigma_rad**2 * self._I3
        if self._baro_state and c < n:
            P0[self._B, self._B] = self.config.baro_bias_sigma_m**2
        self.reset()
        self._q[:] = q
        self._v[:] = v
        self._p[:] = p
        self._bg[:] = bg
        self._ba[:] = ba
        if self._misaligned:
            self._m[:] = m
        if self._baro_state:
            self._bh[:] = bh
        self._R = quat_to_R(q)
        self.kf.x = np.zeros(self._n)
        self.kf.P = P0.copy()
        self._P0 = P0.copy()
        for st in self._gate_state.values():
            st[1] = t
        self._t = t
        self._initialized = True
        self._push_epoch(t, None)

    @property
    def initialized(self) -> bool:
        return self._initialized

    @property
    def estimates_camera_misalignment(self) -> bool:
        """True with camera misalignment states (18 error states; see FilterConfig)."""
        return self._misaligned

    @property
    def t_s(self) -> float:
        """Time of the estimate (the last IMU sample's, or the initial time)."""
        return self._t

    def _require_init(self) -> None:
        if not self._initialized:
            raise RuntimeError("the filter is not initialised: call initialize() first")

    # ---------------------------------------------------------------- history
    def _push_epoch(self, t: float, imu: ImuSample | None) -> None:
        """Store the prior of a new epoch (state after predict, before updates)."""
        if self._count:
            self._head = (self._head + 1) % self._cap
        h = self._head
        self._count = min(self._count + 1, self._cap)
        self._cursor = self._valid_to = h
        self._snapshot = None
        self._h_t[h] = t
        self._h_x[h] = self._x
        self._h_P[h] = self.kf.P
        if imu is None:
            self._h_has_imu[h] = False
        else:
            self._h_gyro[h] = imu.gyro_A_radps
            self._h_accel[h] = imu.accel_A_mps2
            self._h_has_imu[h] = True
        self._h_meas[h].clear()

    def _lag(self, slot: int) -> int:
        """IMU epochs from ``slot`` to the newest one."""
        return (self._head - slot) % self._cap

    def _restore(self, slot: int) -> None:
        """Nominal state and covariance back to the prior stored at ``slot``."""
        self._x[:] = self._h_x[slot]
        self._R = quat_to_R(self._q.tolist(), normalise=False)
        self.kf.x = np.zeros(self._n)
        self.kf.P = self._h_P[slot].copy()

    def _move_to(self, slot: int) -> None:
        """Make the working state the posterior at epoch ``slot`` (after its accepted measurements).

        Backwards, or onto an epoch whose stored prior is still valid: restore
        that prior and re-apply the epoch's measurements. Forwards past
        ``_valid_to`` (something was accepted at an earlier epoch): re-run
        predict and the accepted measurements epoch by epoch. Several late
        measurements delivered together thus cost one re-propagation.
        """
        cur = self._cursor
        if slot == cur:
            return
        if cur == self._head and self._snapshot is None:
            self._snapshot = (self._x.copy(), self.kf.P.copy(), self._R)
        if self._lag(slot) >= self._lag(self._valid_to):  # the prior at `slot` is valid
            if slot == self._head and self._snapshot is not None and self._valid_to == self._head:
                x, P, R = self._snapshot
                self._x[:] = x
                self.kf.x = np.zeros(self._n)
                self.kf.P = P.copy()
                self._R = R
            else:
                self._restore(slot)
                for kind, payload, recover in self._h_meas[slot]:
                    self._apply(kind, payload, gate=False, recover=recover)
        else:
            j = cur
            while j != slot:
                k = (j + 1) % self._cap
                dt = float(self._h_t[k] - self._h_t[j])
                if self._h_has_imu[j]:
                    if self.config.imu_interval_means:
                        self._propagate(self._h_gyro[k], self._h_accel[k], self._h_gyro[k], self._h_accel[k], dt)
                    else:
                        self._propagate(self._h_gyro[j], self._h_accel[j], self._h_gyro[k], self._h_accel[k], dt)
                else:
                    self._propagate(self._h_gyro[k], self._h_accel[k], self._h_gyro[k], self._h_accel[k], dt)
                self._h_x[k] = self._x
                self._h_P[k] = self.kf.P
                for kind, payload, recover in self._h_meas[k]:
                    self._apply(kind, payload, gate=False, recover=recover)
                j = k
            self._valid_to = slot
            if slot == self._head:
                self._snapshot = None  # the head's posterior has been recomputed
        self._cursor = slot

    def _catch_up(self) -> None:
        """Bring the working state to the newest epoch (after late measurements)."""
        if self._cursor != self._head:
            self._move_to(self._head)
        self._snapshot = None

    def _locate(self, t_s: float) -> tuple[int | None, int]:
        """(slot, lag) of the epoch nearest ``t_s``; (None, 0) if older than the history."""
        if t_s > self._t + self._tol_s:
            raise ValueError(f"measurement time {t_s:.6f} s is ahead of the filter time {self._t:.6f} s: predict to it first")
        if t_s >= self._t - self._tol_s:
            return self._head, 0
        oldest = (self._head - self._count + 1) % self._cap
        if t_s < self._h_t[oldest] - self._tol_s:
            return None, 0
        slot = int(np.argmin(np.abs(self._h_t - t_s)))  # unused slots hold +inf
        return slot, (self._head - slot) % self._cap

    # ---------------------------------------------------------------- predict
    def _set_dt(self, dt: float) -> None:
        """Rebuild the dt-dependent constant parts of F and Q."""
        c = self.config
        # F: d(dtheta)/d(db_g) = -I dt ; d(dp)/d(dv) = I dt ; d(dv)/d(dv) = I - 2 [omega_ie]x dt (Coriolis)
        self._F[_TH, _BG] = -dt * self._I3
        self._F[_P, _V] = dt * self._I3
        self._F[_V, _V] = self._I3 - 2.0 * dt * skew(self._w_ie_W)
        Q = self._Q
        # Q = diag(N_g^2 dt I, N_a^2 dt I, 0, K_g^2 dt I, K_a^2 dt I)
        Q[_TH, _TH] = c.gyro_noise_density_radps_per_sqrt_hz**2 * dt * self._I3
        Q[_V, _V] = c.accel_noise_density_mps2_per_sqrt_hz**2 * dt * self._I3
        Q[_BG, _BG] = c.gyro_bias_walk_radps_per_sqrt_s**2 * dt * self._I3
        Q[_BA, _BA] = c.accel_bias_walk_mps2_per_sqrt_s**2 * dt * self._I3
        if self._misaligned:
            # F[m, m] = I (constant) ; Q[m, m] = K_m^2 dt I
            Q[_M, _M] = c.camera_misalignment_walk_rad_per_sqrt_s**2 * dt * self._I3
        if self._baro_state:
            # F[b_h, b_h] = 1 ; Q[b_h, b_h] = K_h^2 dt
            Q[self._B, self._B] = c.baro_bias_walk_m_per_sqrt_s**2 * dt
        self._Q_dt = dt

    def _propagate(self, gyro0, accel0, gyro1, accel1, dt: float) -> None:
        """Strapdown integration over [t, t + dt] with the IMU samples at both ends, and kf.predict.

        Trapezoidal (second order) in the samples: mean bias-corrected rate and
        the mean of the two ends' specific force in W.
        """
        if not abs(dt - self._Q_dt) <= 1e-12:  # also when _Q_dt is nan (first step)
            self._set_dt(dt)
        bg, ba = self._bg, self._ba
        # omega = (w0 + w1) / 2 - b_g          (3,) rad/s, A
        omega = 0.5 * (gyro0 + gyro1) - bg
        # f0, f1 = a - b_a                     (3,) m/s^2, A
        f0 = accel0 - ba
        f1 = accel1 - ba
        R0 = self._R
        # q <- q * Exp(omega dt)
        q = quat_multiply(self._q.tolist(), quat_exp(omega * dt))
        n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        q = (q[0] / n, q[1] / n, q[2] / n, q[3] / n)
        self._q[:] = q
        R1 = quat_to_R(q, normalise=False)
        self._R = R1
        # a_W = (R0 f0 + R1 f1) / 2 + g  [- 2 omega_ie x v: Coriolis, W turns with the earth]
        a_W = 0.5 * (R0 @ f0 + R1 @ f1) + self._g_W
        if self._coriolis:
            a_W = a_W - 2.0 * cross3(self._w_ie_W, self._v)
        # p <- p + v dt + a_W dt^2 / 2 ;  v <- v + a_W dt
        self._p += self._v * dt + (0.5 * dt * dt) * a_W
        self._v += a_W * dt
        # Error dynamics (body-frame attitude error, Sola 2017 eq. 237), F = I + A dt:
        #   dtheta' = -[omega]x dtheta - db_g
        #   dv'     = -R [f]x dtheta - R db_a
        #   dp'     = dv
        F = self._F
        wx, wy, wz = (omega * dt).tolist()
        # F[th, th] = I - [omega dt]x
        F[0, 1], F[0, 2] = wz, -wy
        F[1, 0], F[1, 2] = -wz, wx
        F[2, 0], F[2, 1] = wy, -wx
        # F[v, th] = -R [f]x dt, f = (f0 + f1) / 2
        F[_V, _TH] = (R1 @ skew(0.5 * (f0 + f1))) * -dt
        # F[v, ba] = -R dt
        F[_V, _BA] = R1 * -dt
        # filterpy: x = F x (x = 0 stays 0) ; P = F P F^T + Q
        self.kf.predict(F=F, Q=self._Q)

    def predict(self, imu: ImuSample) -> None:
        """Propagate the estimate to ``imu.t_s`` with one IMU sample (strapdown + covariance).

        Samples must come in time order, at most ``config.max_imu_gap_s``
        apart. A sample at exactly the filter's time (e.g. the first one, at
        the initial time) is only stored as the start of the next interval.
        """
        self._require_init()
        if self._cursor != self._head:
            self._catch_up()
        t = imu.t_s
        g = imu.gyro_A_radps
        a = imu.accel_A_mps2
        if getattr(g, "shape", None) != (3,) or getattr(a, "shape", None) != (3,):
            g = finite_array(g, (3,), "gyro_A_radps")
            a = finite_array(a, (3,), "accel_A_mps2")
        dt = t - self._t
        h = self._head
        if dt <= 1e-9:
            if dt < -1e-9:
                raise ValueError(f"IMU sample at {t:.6f} s is older than the filter time {self._t:.6f} s")
            if self._h_has_imu[h]:
                raise ValueError(f"a second IMU sample at {t:.6f} s")
            self._h_gyro[h] = g
            self._h_accel[h] = a
            self._h_has_imu[h] = True
            return
        if dt > self.config.max_imu_gap_s:
            raise ValueError(f"IMU gap of {dt:.4f} s exceeds max_imu_gap_s = {self.config.max_imu_gap_s} s")
        if self._h_has_imu[h] and not self.config.imu_interval_means:
            self._propagate(self._h_gyro[h], self._h_accel[h], g, a, dt)
        else:
            self._propagate(g, a, g, a, dt)
        self._t = t
        self._push_epoch(t, imu)

    def add_process_noise(self, *, attitude_rad2: float = 0.0, velocity_m2ps2: float = 0.0) -> None:
        """Add variance to the attitude (each body axis, rad^2) and velocity (each W
        axis, m^2/s^2) errors at the filter time, as process noise of the last
        predict: for a predict that did not see the motion, e.g. coasting on
        the last IMU sample through a dropout (the navigator's use)."""
        self._require_init()
        for name, v in (("attitude_rad2", attitude_rad2), ("velocity_m2ps2", velocity_m2ps2)):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not (v >= 0.0 and math.isfinite(v)):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        self._catch_up()
        P = self.kf.P
        for blk, v in ((_TH, attitude_rad2), (_V, velocity_m2ps2)):
            P[blk, blk] += float(v) * self._I3
        self._h_P[self._head] = P  # it is the prior of the newest epoch

    # ---------------------------------------------------------------- updates
    def _misaligned_attitude(self, q_meas, R_CA: np.ndarray, H: np.ndarray) -> np.ndarray:
        """Residual (3,) of a vision attitude with the camera misalignment; fills the attitude rows H[0:3] (3, 18).

        See the module docstring, "Camera misalignment".
        """
        # a = R_CA^T m_C: the misalignment about the body axes  (3,) rad
        a = R_CA.T @ self._m
        qa = quat_exp(a)
        # predicted fix q_nom * Exp(a);  z = Log((q_nom * Exp(a))^-1 * q_meas)
        qp = quat_multiply(self._q.tolist(), qa)
        z = quat_log(quat_multiply((qp[0], -qp[1], -qp[2], -qp[3]), q_meas))
        # H[:, dtheta] = R(a)^T = R(Exp(-a))
        H[0:3, _TH] = quat_to_R((qa[0], -qa[1], -qa[2], -qa[3]), normalise=False)
        # H[:, dm] = Jr(a) R_CA^T
        H[0:3, _M] = _right_jacobian(a) @ R_CA.T
        return z

    def _measurement(self, kind: str, payload: tuple):
        """Residual z (m,), H (m, n), R (m, m) of a measurement at the current nominal state.

        Returns also the payload to store for replay (world-frame attitude
        covariances converted to A once, at first fusion).
        """
        H = self._H[kind]
        if kind == "attitude":
            q_meas, cov, frame, R_CA = payload
            if frame == "W":
                # cov_A = R_WA^T cov_W R_WA
                cov = self._R.T @ cov @ self._R
                payload = (q_meas, cov, "A", R_CA)
            if R_CA is not None:  # camera misalignment states
                return self._misaligned_attitude(q_meas, R_CA, H), H, cov, payload
            # z = Log(q_nom^-1 * q_meas)   (body-frame rotation from nominal to measured)
            qn = self._q.tolist()
            z = quat_log(quat_multiply((qn[0], -qn[1], -qn[2], -qn[3]), q_meas))
            return z, H, cov, payload
        if kind == "position":
            p_meas, cov = payload
            # z = p_meas - p_nom
            return p_meas - self._p, H, cov, payload
        if kind == "velocity":
            v_meas, cov = payload
            # z = v_meas - v_nom
            return v_meas - self._v, H, cov, payload
        if kind == "height":
            h_meas, var = payload
            # z = h_meas - (-p_z [+ b_h])
            if self._baro_state:
                return np.array([h_meas + self._p[2] - self._bh[0]]), H, np.array([[var]]), payload
            return np.array([h_meas + self._p[2]]), H, np.array([[var]]), payload
        # pose
        q_meas, p_meas, cov, frame, R_CA = payload
        if frame == "W":
            # cov_A = T cov_W T^T, T = blockdiag(R_WA^T, I3)
            T = np.eye(6)
            T[0:3, 0:3] = self._R.T
            cov = T @ cov @ T.T
            payload = (q_meas, p_meas, cov, "A", R_CA)
        if R_CA is not None:  # camera misalignment states: attitude rows as above, position rows unchanged
            return np.concatenate([self._misaligned_attitude(q_meas, R_CA, H), p_meas - self._p]), H, cov, payload
        qn = self._q.tolist()
        z = np.concatenate([quat_log(quat_multiply((qn[0], -qn[1], -qn[2], -qn[3]), q_meas)), p_meas - self._p])
        return z, H, cov, payload

    def _apply(self, kind: str, payload: tuple, *, gate: bool, recover: "_Recovery | None" = None):
        """Gate (optionally) and apply one measurement at the current epoch.

        With ``recover``, first correct the state by a fitted bias jump (see FilterConfig, "Gate recovery").
        Returns (accepted, nis, y (m,), S (m, m), payload to store).
        """
        if recover is not None:
            self._correct(recover)
        z, H, Rm, payload = self._measurement(kind, payload)
        P = self.kf.P
        # S = H P H^T + R                          (m, m)
        S = H @ P @ H.T + Rm
        # NIS = y^T S^-1 y with y = z - H dx = z   (dx = 0 between updates)
        nis = float(z @ np.linalg.solve(S, z))
        if gate and not (nis <= self._gate[z.size]):  # NaN is rejected too
            return False, nis, z, S, payload
        # filterpy: y = z - H x ; S = H P H^T + R ; K = P H^T S^-1 ; x = x + K y ;
        #           P = (I - K H) P (I - K H)^T + K R K^T   (Joseph form)
        self.kf.update(z, R=Rm, H=H)
        self._inject()
        return True, nis, np.array(self.kf.y, dtype=float).reshape(-1), np.array(self.kf.S, dtype=float), payload

    def _inject(self) -> None:
        """Fold the posterior error into the nominal state and reset it (with the reset Jacobian)."""
        dx = self.kf.x
        dth = dx[_TH]
        # q <- q * Exp(dtheta)   (R_true = R_nom Exp(dtheta): body-frame error)
        q = quat_multiply(self._q.tolist(), quat_exp(dth))
        n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        self._q[:] = (q[0] / n, q[1] / n, q[2] / n, q[3] / n)
        self._R = quat_to_R(self._q.tolist(), normalise=False)
        # v, p, b_g, b_a [, m_C] <- + dv, dp, db_g, db_a [, dm_C]
        self._x[4:] += dx[3:]
        # P <- G P G^T, G = blockdiag(I - [dtheta / 2]x, I12 [+3])   (Sola 2017 eq. 287)
        G = self._I3 - 0.5 * skew(dth)
        P = self.kf.P
        P[_TH, :] = G @ P[_TH, :]
        P[:, _TH] = P[:, _TH] @ G.T
        self.kf.P = 0.5 * (P + P.T)
        self.kf.x = np.zeros(self._n)

    def _fuse(self, kind: str, t_s: float, payload: tuple) -> UpdateResult:
        slot, lag = self._locate(t_s)
        gate = self._gate[self._H[kind].shape[0]]
        counts = self._counts[kind]
        if slot is None:
            counts[2] += 1
            m = self._H[kind].shape[0]
            res = UpdateResult(kind, t_s, math.nan, False, "too_old", math.nan, m, gate, -1, np.full(m, np.nan), np.full((m, m), np.nan))
            self._log.append(res)
            return res
        self._move_to(slot)  # roll back to the measurement's epoch (or forward, or stay)
        st = self._gate_state[kind]
        accepted, nis, y, S, stored = self._apply(kind, payload, gate=True)
        recover = None
        if not accepted and self.config.gate_recovery and kind in self._runs:
            recover = self._recovery(kind, t_s, y, S)
            if recover is not None:
                accepted, nis, y, S, stored = self._apply(kind, payload, gate=True, recover=recover)
                if not accepted:  # (the corrected state still disagrees: undo the correction)
                    self._restore(slot)
                    for k, p, r in self._h_meas[slot]:
                        self._apply(k, p, gate=False, recover=r)
                    recover = None
        if accepted:
            self._h_meas[slot].append((kind, stored, recover))
            self._valid_to = slot  # later priors are now stale; re-propagated on demand
            self._snapshot = None  # ... and so is the saved head posterior
            counts[0] += 1
            counts[3] += recover is not None
            st[0] = 0
            st[1] = max(st[1], t_s)
            if recover is not None:  # the state moved: every run's innovations are stale
                for run in self._runs.values():
                    run.clear()
            elif kind in self._runs:
                self._runs[kind].clear()
        else:
            counts[1] += 1
            st[0] += 1
        reason = ("recovery" if recover is not None else "") if accepted else "gate"
        res = UpdateResult(kind, t_s, float(self._h_t[slot]), accepted, reason, nis, y.size, gate, lag, y, S)
        self._log.append(res)
        return res

    def _recovery(self, kind: str, t_s: float, y: np.ndarray, S: np.ndarray) -> "_Recovery | None":
        """Add a rejected measurement to its kind's run; the state correction of a bias jump
        that the run fits (see FilterConfig, "Gate recovery"), or None."""
        cfg = self.config
        run = self._runs[kind]
        run.append((t_s, y.copy(), S.copy()))
        # the rejections of the last recovery_window_s -- or, when they come sparser (a
        # target seen now and then, by a gimbal pointed from a drifted estimate), the last
        # recovery_run_min of them, back to recovery_sparse_window_s
        while run and run[0][0] < t_s - cfg.recovery_window_s and (
                len(run) > cfg.recovery_run_min or run[0][0] < t_s - cfg.recovery_sparse_window_s):
            run.pop(0)
        if len(run) < cfg.recovery_run_min or t_s - run[0][0] < cfg.recovery_min_span_s:
            return None
        t = np.array([r[0] for r in run])
        order = np.argsort(t, kind="stable")  # late measurements can arrive out of order
        t = t[order]
        z = np.stack([run[i][1] for i in order])
        Sk = np.stack([run[i][2] for i in order])
        g, a = cfg.max_gyro_bias_jump_radps, cfg.max_accel_bias_jump_mps2
        # GNSS velocity is not asked about the gyro: a gyro jump shows in it only through the
        # tilt of gravity (as tau^2), weakly and about the horizontal axes only, and a fit of
        # it there mistook turbulence for yaw-rate jumps of 10 deg/s (measured). Its s stays 0.
        bounds = ((1e-9,) * 3 if kind == "velocity" else (g,) * 3) + (a,) * 3
        h = self._cursor
        f_A = self._h_accel[h] - self._ba if self._h_has_imu[h] else np.array([0.0, 0.0, -float(self._g_W[2])])
        t_from = self._gate_state[kind][1]
        if not math.isfinite(t_from):
            t_from = float(t[0])
        # the onset may precede the last accepted measurement: a slow drift passes the
        # gate for a while (those fixes pulled the state part of the way) before it closes
        fit = fit_bias_jump(kind, t, z, Sk, t_from=min(t_from, float(t[0])) - cfg.recovery_window_s,
                            probability=cfg.recovery_probability,
                            max_params=bounds, R_WA=self._R, f_A=f_A)
        if fit is None and kind in _STEP_KINDS and t[-1] - t[0] >= cfg.recovery_step_s:
            fit = fit_step(t, z, Sk, probability=cfg.recovery_probability)
        if fit is None or order[fit.used[-1]] != len(run) - 1:
            return None
        self._runs[kind][:] = [run[order[i]] for i in fit.used]  # members that disagree leave the run
        step = fit.kind == "step"
        T = signature("velocity", 2.0, self._R, f_A)[:, 0:3]  # the tilt term -R [f]x (tau^2 / 2 = 1 at tau = 2)
        return _Recovery(kind, 0.0 if step else t_s - fit.onset_s, fit.params.copy(), fit.cov.copy(), self._R.copy(),
                         T, step)

    def _correct(self, rec: "_Recovery") -> None:
        """Correct the working state by a fitted bias jump and give the corrected
        states the fit's uncertainty (see :class:`_Recovery`)."""
        tau = rec.tau_s
        if rec.step:
            # a persistent offset a of the innovations: attitude (and, for a pose, position) off by a;
            # the biases keep their estimates:  J maps a onto dtheta [and dp]
            J = np.zeros((self._n, rec.params.size))
            J[_TH, 0:3] = self._I3
            if rec.kind == "pose":
                J[_P, 3:6] = self._I3
            self._apply_correction(J, rec, ())
            return
        # J (n, 6): the state errors caused by the jump's parameters (s, c), tau after its onset
        #   s (attitude error rate, A):  dtheta = tau s,  db_g = -s,  dv = T s tau^2 / 2,  dp = T s tau^3 / 6
        #   c (velocity error rate, W):  dv = tau c,  dp = tau^2 / 2 c,  db_a = -R^T c
        # (T = -R [f]x, as in landsim.nav.recovery.signature)
        J = np.zeros((self._n, 6))
        T = rec.T
        J[_TH, 0:3] = tau * self._I3
        J[_BG, 0:3] = -self._I3
        J[_V, 0:3] = T * (tau * tau / 2.0)
        J[_P, 0:3] = T * (tau**3 / 6.0)
        J[_V, 3:6] = tau * self._I3
        J[_P, 3:6] = 0.5 * tau * tau * self._I3
        J[_BA, 3:6] = -rec.R_WA.T
        self._apply_correction(J, rec, (_BG, _BA))

    def _apply_correction(self, J: np.ndarray, rec: "_Recovery", reopen: tuple) -> None:
        """x_nom <- x_nom + J params; the ``reopen`` bias blocks restart from their
        initial uncertainty; P += J (C + diag(params^2)) J^T."""
        dx = J @ rec.params
        # the nominal state takes the jump's effect: x_nom <- x_nom + dx
        q = quat_multiply(self._q.tolist(), quat_exp(dx[_TH]))
        nq = math.sqrt(sum(v * v for v in q))
        self._q[:] = [v / nq for v in q]
        self._R = quat_to_R(self._q.tolist(), normalise=False)
        self._x[4:16] += dx[3:15]
        # P: the biases the jump moved lose their old correlations and restart from
        # their initial uncertainty; every corrected state gains the fit's, with the
        # jump itself as one more sigma (a fit over a short run can be off by its
        # size: the next measurements take the rest):  P += J (C + diag(params^2)) J^T
        P = self.kf.P
        for blk in reopen:
            P[blk, :] = 0.0
            P[:, blk] = 0.0
            P[blk, blk] = self._P0[blk, blk]
        P += J @ (rec.cov + np.diag(rec.params**2)) @ J.T
        self.kf.P = 0.5 * (P + P.T)

    def _camera_rotation(self, R_CA):
        """The fix's R_CA (3, 3) for the misalignment model, None without it (R_CA checked, then unused)."""
        if R_CA is None:
            if self._misaligned:
                raise ValueError(
                    "R_CA (the gimbal's camera-to-body rotation of the fix) is required with camera "
                    "misalignment states (FilterConfig.camera_misalignment_sigma_rad > 0)"
                )
            return None
        R = _rotation(R_CA, "R_CA", "R_CA")
        return R.copy() if self._misaligned else None

    def update_attitude(self, t_s: float, R_WA_meas, cov_3x3, *, frame: str = "A", R_CA=None) -> UpdateResult:
        """Fuse an attitude fix ``R_WA_meas`` (3, 3) taken at ``t_s`` with its (3, 3) covariance (rad^2).

        ``frame="A"``: ``cov_3x3`` is of the body-frame error e_A
        (``R_true = R_meas expm([e_A]x)``), e.g. ``R_CA^T P_d R_CA`` from the
        vision solver; ``frame="W"``: of the world-frame error e_W
        (``R_true = expm([e_W]x) R_meas``), e.g. ``R_CW^T P_d R_CW``.

        ``R_CA`` (3, 3): the camera-to-body rotation (``p_C = R_CA p_A``) the
        gimbal's encoders gave for the fix's image. Required with the camera
        misalignment (``config.camera_misalignment_sigma_rad > 0``); without
        it, checked and unused (so a caller may always pass it).
        """
        self._require_init()
        t = _time(t_s)
        if frame not in _FRAMES:
            raise ValueError(f"frame must be one of {_FRAMES}, got {frame!r}")
        q = _as_quat(R_WA_meas, None, "fix")
        cov = _cov(cov_3x3, 3, "cov_3x3")
        return self._fuse("attitude", t, (tuple(q), cov, frame, self._camera_rotation(R_CA)))

    def update_pose(self, t_s: float, R_WA_meas, p_W_meas, cov_6x6, *, frame: str = "A", R_CA=None) -> UpdateResult:
        """Fuse attitude (3, 3) and position (3,) m together with their joint (6, 6) covariance.

        Order ``[attitude error (rad), position error (m, W)]``; the attitude
        part in ``frame`` as for :meth:`update_attitude`. Use it for a vision
        pose whose rotation and translation errors are correlated. ``R_CA``
        as for :meth:`update_attitude` (the position rows do not depend on it).
        """
        self._require_init()
        t = _time(t_s)
        if frame not in _FRAMES:
            raise ValueError(f"frame must be one of {_FRAMES}, got {frame!r}")
        q = _as_quat(R_WA_meas, None, "fix")
        p = finite_array(p_W_meas, (3,), "p_W_meas")
        cov = _cov(cov_6x6, 6, "cov_6x6")
        return self._fuse("pose", t, (tuple(q), p, cov, frame, self._camera_rotation(R_CA)))

    def update_position(self, t_s: float, p_W_meas, cov_3x3) -> UpdateResult:
        """Fuse a position fix (3,) m in W (vision or GNSS) taken at ``t_s``, with its (3, 3) covariance (m^2)."""
        self._require_init()
        return self._fuse("position", _time(t_s), (finite_array(p_W_meas, (3,), "p_W_meas"), _cov(cov_3x3, 3, "cov_3x3")))

    def update_velocity(self, t_s: float, v_W_meas, cov_3x3) -> UpdateResult:
        """Fuse a velocity fix (3,) m/s in W (GNSS) taken at ``t_s``, with its (3, 3) covariance (m^2/s^2)."""
        self._require_init()
        return self._fuse("velocity", _time(t_s), (finite_array(v_W_meas, (3,), "v_W_meas"), _cov(cov_3x3, 3, "cov_3x3")))

    def update_height(self, t_s: float, height_m: float, var_m2: float) -> UpdateResult:
        """Fuse a height above the runway plane (m, = -z_W) taken at ``t_s``, with its variance (m^2)."""
        self._require_init()
        if isinstance(height_m, bool) or not isinstance(height_m, (int, float, np.floating)) or not math.isfinite(height_m):
            raise ValueError(f"height_m must be a finite number of metres, got {height_m!r}")
        h = float(height_m)
        if isinstance(var_m2, bool) or not isinstance(var_m2, (int, float, np.floating)) or not (var_m2 > 0.0 and math.isfinite(var_m2)):
            raise ValueError(f"var_m2 must be a positive finite number, got {var_m2!r}")
        return self._fuse("height", _time(t_s), (h, float(var_m2)))

    # ---------------------------------------------------------------- results
    def height_variance_m2(self) -> float:
        """Variance of the height error (error state dp_W z) [m^2] of the
        working state: at the filter time, or right after a late measurement
        at that measurement's epoch. Cheap (no re-propagation)."""
        self._require_init()
        k = _P.start + 2
        return float(self.kf.P[k, k])

    def velocity(self) -> np.ndarray:
        """The current velocity estimate ``v_W`` (3,), m/s (without the covariances)."""
        self._require_init()
        self._catch_up()
        return self._v.copy()

    def gyro_bias(self) -> np.ndarray:
        """The current gyro bias estimate ``b_g`` (3,), rad/s in A."""
        self._require_init()
        self._catch_up()
        return self._bg.copy()

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The current attitude ``R_WA`` (3, 3) and position ``p_W`` (3,), m: the
        part of :meth:`estimate` that pointing needs, without the covariances."""
        self._require_init()
        self._catch_up()
        return quat_to_R(self._q.tolist(), normalise=False), self._p.copy()

    def estimate(self) -> NavEstimate:
        """The current estimate (at :attr:`t_s`) as typed values, with 1-sigmas."""
        self._require_init()
        self._catch_up()
        q = np.array(self._q)
        if q[0] < 0.0:
            q = -q
        R = quat_to_R(q.tolist(), normalise=False)
        yaw, pitch, roll = R_to_euler(R)
        P = np.array(self.kf.P)
        sig = np.sqrt(np.clip(np.diag(P), 0.0, None))
        # cov(roll, pitch, yaw) = J P_thth J^T
        J = euler_jacobian(yaw, pitch, roll)
        eul_sig = np.sqrt(np.clip(np.diag(J @ P[_TH, _TH] @ J.T), 0.0, None))
        h = self._head
        rate = self._h_gyro[h] - self._bg if self._h_has_imu[h] else np.zeros(3)
        cov = P[:15, :15].copy() if self._n > 15 else P
        m, m_sig = (self._m.copy(), sig[_M].copy()) if self._misaligned else (_ZERO3, _ZERO3)
        bh, bh_sig = (float(self._bh[0]), float(sig[self._B])) if self._baro_state else (0.0, 0.0)
        return NavEstimate(
            t_s=self._t,
            quat_WA=q,
            R_WA=R,
            yaw_rad=yaw,
            pitch_rad=pitch,
            roll_rad=roll,
            vel_W_mps=self._v.copy(),
            pos_W_m=self._p.copy(),
            gyro_bias_A_radps=self._bg.copy(),
            accel_bias_A_mps2=self._ba.copy(),
            rate_A_radps=np.array(rate),
            attitude_sigma_A_rad=sig[_TH].copy(),
            yaw_sigma_rad=float(eul_sig[2]),
            pitch_sigma_rad=float(eul_sig[1]),
            roll_sigma_rad=float(eul_sig[0]),
            vel_sigma_W_mps=sig[_V].copy(),
            pos_sigma_W_m=sig[_P].copy(),
            gyro_bias_sigma_A_radps=sig[_BG].copy(),
            accel_bias_sigma_A_mps2=sig[_BA].copy(),
            cov=cov,
            camera_misalignment_C_rad=m,
            camera_misalignment_sigma_C_rad=m_sig,
            cov_full=P,
            baro_bias_m=bh,
            baro_bias_sigma_m=bh_sig,
        )

    @property
    def updates(self) -> tuple[UpdateResult, ...]:
        """Every update attempt kept (``config.update_log_length`` newest), oldest first."""
        return tuple(self._log)

    def counts(self) -> dict[str, GateCounts]:
        """Accepted / gate-rejected / too-old counts per measurement kind."""
        return {k: GateCounts(*c) for k, c in self._counts.items()}

    def nis_values(self, kind: str, *, accepted_only: bool = False) -> np.ndarray:
        """NIS of the logged updates of one kind, in time of arrival order."""
        if kind not in _KINDS:
            raise ValueError(f"kind must be one of {_KINDS}, got {kind!r}")
        return np.array([u.nis for u in self._log if u.kind == kind and u.reason != "too_old" and (u.accepted or not accepted_only)])
