"""Judging the navigation against the truth: attitude and error-state errors,
NEES and its chi-square interval, the per-fix record (truth, vision fix,
fused and dead-reckoning estimates) that the reports are built from, and the
evaluator that builds those records (:class:`NavigationEvaluator`, with its
IMU-only dead-reckoning twin of the filter).

Kept out of the navigator and the filter: nothing the aircraft runs reads
this module. The Simulation owns a :class:`NavigationEvaluator` beside its
:class:`~landsim.nav.navigator.Navigator` and hands it what the navigator
did and the truth; the reports and the tests read its records.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from landsim.frames import R_to_euler, R_to_quat, euler_to_R, quat_log
from landsim.nav.filter import NavEstimate, NavFilter
from landsim.stats import chi2_quantile
from landsim.validate import finite_array
from landsim.vision.fix import VisionFix

__all__ = [
    "attitude_error_A",
    "error_state",
    "nees",
    "chi2_interval",
    "FixRecord",
    "ConsistencyMonitor",
    "NavigationEvaluator",
]


def attitude_error_A(R_WA_est, R_WA_true) -> np.ndarray:
    """(3,) body-frame rotation error ``dtheta_A = Log(R_est^T R_true)`` (rad), the filter's convention."""
    return quat_log(R_to_quat(np.asarray(R_WA_est, dtype=float).T @ np.asarray(R_WA_true, dtype=float)))


def error_state(est: NavEstimate, *, R_WA_true, vel_W_mps, pos_W_m, gyro_bias_A_radps, accel_bias_A_mps2) -> np.ndarray:
    """(15,) true minus estimated state in the filter's error convention (for NEES against ``est.cov``)."""
    return np.concatenate(
        [
            attitude_error_A(est.R_WA, R_WA_true),
            finite_array(vel_W_mps, (3,), "vel_W_mps") - est.vel_W_mps,
            finite_array(pos_W_m, (3,), "pos_W_m") - est.pos_W_m,
            finite_array(gyro_bias_A_radps, (3,), "gyro_bias_A_radps") - est.gyro_bias_A_radps,
            finite_array(accel_bias_A_mps2, (3,), "accel_bias_A_mps2") - est.accel_bias_A_mps2,
        ]
    )


def nees(error, cov) -> float:
    """Normalised estimation error squared ``e^T P^-1 e`` of an (n,) error and its (n, n) covariance.

    Also the NIS of an innovation and its covariance S.
    """
    e = np.asarray(error, dtype=float)
    P = np.asarray(cov, dtype=float)
    if e.ndim != 1 or P.shape != (e.size, e.size):
        raise ValueError(f"error must be (n,) and cov (n, n), got {e.shape} and {P.shape}")
    return float(e @ np.linalg.solve(P, e))


def chi2_interval(dof: int, *, n_samples: int = 1, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided ``probability`` interval of the MEAN of ``n_samples`` independent chi-square(dof) values.

    For a consistent filter the NEES (dof = state dimension) averaged over
    ``n_samples`` independent runs, or the NIS averaged over ``n_samples``
    updates (innovations are white), falls inside it with that probability:
    ``[chi2.ppf(a/2, n dof), chi2.ppf(1 - a/2, n dof)] / n``.
    """
    if isinstance(dof, bool) or not isinstance(dof, (int, np.integer)) or dof < 1:
        raise ValueError(f"dof must be a positive integer, got {dof!r}")
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) or n_samples < 1:
        raise ValueError(f"n_samples must be a positive integer, got {n_samples!r}")
    if not (isinstance(probability, float) and 0.0 < probability < 1.0):
        raise ValueError(f"probability must be a float in (0, 1), got {probability!r}")
    k = int(dof) * int(n_samples)
    a = 0.5 * (1.0 - probability)
    return chi2_quantile(a, k) / n_samples, chi2_quantile(1.0 - a, k) / n_samples


@dataclass(frozen=True)
class FixRecord:
    """One vision fix with the truth and the fused estimate at its time (for reports)."""

    t_s: float  #: when the image was taken
    truth_euler_rad: tuple[float, float, float]  #: (yaw, pitch, roll) when the image was taken
    vision_euler_rad: tuple[float, float, float]
    truth_now_euler_rad: tuple[float, float, float]  #: at delivery, when the estimates are read
    fused_euler_rad: tuple[float, float, float]
    dead_reckoning_euler_rad: tuple[float, float, float]
    vision_att_err_A_rad: np.ndarray  #: (3,) body-frame error of the fix
    fused_att_err_A_rad: np.ndarray
    fused_att_cov_A: np.ndarray  #: (3, 3) filter covariance of the attitude error
    truth_pos_W_m: np.ndarray
    vision_pos_W_m: np.ndarray
    truth_now_pos_W_m: np.ndarray
    fused_pos_W_m: np.ndarray
    fused_cov: np.ndarray = field(repr=False)  #: (15, 15)
    fused_err: np.ndarray = field(repr=False)  #: (15,) error state (truth - estimate)
    accepted: bool = True
    n_markers: int = 0
    fix: VisionFix | None = field(default=None, repr=False)  #: the measurement itself


class ConsistencyMonitor:
    """The fused attitude against the filter's own covariance, every control step.

    Per step the body-frame attitude error ``e`` (truth against the estimate
    the controller was given) and the filter's 1-sigmas ``s`` per body axis:
    the step is *within 3 sigma* when ``|e_i| <= 3 s_i`` on every axis. Kept:
    the number of steps, those within 3 sigma, the largest ``|e|`` (deg) and
    the largest ``|e_i| / s_i``, each with its time. A consistent filter stays
    within 3 sigma on 99.2 % of independent steps (3 Gaussian axes); a fault
    that the filter does not notice shows as a run of steps outside.
    """

    def __init__(self):
        self.steps = 0
        self.within_3_sigma = 0
        self.max_error_deg, self.max_error_t_s = 0.0, float("nan")
        self.max_normalised, self.max_normalised_t_s = 0.0, float("nan")
        #: the largest |e| (deg) from the first accepted vision fix on (before it the
        #: attitude is the initial alignment's, 1 deg per axis; see NavigationConfig)
        self.max_error_vision_deg, self.max_error_vision_t_s = float("nan"), float("nan")
        self.vision = False  #: a vision fix has been accepted (set by the evaluator)

    def add(self, estimate: NavEstimate, truth) -> None:
        e = attitude_error_A(estimate.R_WA, euler_to_R(truth.yaw_rad, truth.pitch_rad, truth.roll_rad))
        z = np.abs(e) / np.maximum(estimate.attitude_sigma_A_rad, 1e-12)
        self.steps += 1
        self.within_3_sigma += bool(np.all(z <= 3.0))
        err = float(np.degrees(np.linalg.norm(e)))
        if err > self.max_error_deg:
            self.max_error_deg, self.max_error_t_s = err, truth.t_s
        if self.vision and not err <= self.max_error_vision_deg:  # (nan before the first)
            self.max_error_vision_deg, self.max_error_vision_t_s = err, truth.t_s
        zmax = float(z.max())
        if zmax > self.max_normalised:
            self.max_normalised, self.max_normalised_t_s = zmax, truth.t_s

    @property
    def fraction_within_3_sigma(self) -> float:
        return self.within_3_sigma / self.steps if self.steps else float("nan")


class NavigationEvaluator:
    """Judges one episode's navigation against the truth, from outside the navigator.

    Per vision fix it keeps a :class:`FixRecord`: the fix against the truth
    when its image was taken, the fused estimate (right after the fix's
    update) and a dead-reckoning twin against the truth at the delivery.
    The twin is a second filter fed only the navigator's IMU samples from
    the first vision fix on (initialised from the fused estimate then), so
    that vision alone, the IMU alone and the fusion can be compared.

    Args:
        navigator: the :class:`~landsim.nav.navigator.Navigator` observed: its
            filter (configuration and estimate) and its IMU model (whose true
            biases and scale factors are the truth of the bias states).

    The Simulation calls, per control step and in this order,
    :meth:`on_imu` with what ``Navigator.on_inertial`` returned,
    :meth:`on_fix_queued` when ``Navigator.on_frame`` queued a fix, and
    :meth:`on_fix_delivered` for each fix ``Navigator.deliver`` returned.
    """

    def __init__(self, navigator):
        self._filter: NavFilter = navigator.filter
        self._imu = navigator.imu
        #: the IMU-only twin of the filter (started at the first vision fix)
        self.dead_reckoning = NavFilter(navigator.filter.config)
        self._dr_started = False
        #: one record per delivered vision fix whose image time has a truth, in delivery order
        self.fixes: list[FixRecord] = []
        #: the consistency monitor (see :meth:`on_step`)
        self.monitor = ConsistencyMonitor()

    def on_step(self, estimate: NavEstimate, truth) -> None:
        """The estimate the controller was given at a control step, against the truth then."""
        self.monitor.add(estimate, truth)

    def on_imu(self, samples) -> None:
        """The IMU samples the navigator's filter was given (the twin predicts with them once started)."""
        if self._dr_started:
            for sample in samples:
                self.dead_reckoning.predict(sample)

    def on_fix_queued(self, fix: VisionFix) -> None:
        """A vision fix was queued for the filter: the first one starts the twin at the fused estimate."""
        if self._dr_started:
            return
        est = self._filter.estimate()
        self.dead_reckoning.initialize(
            t_s=est.t_s, R_WA=est.R_WA, vel_W_mps=est.vel_W_mps, pos_W_m=est.pos_W_m,
            gyro_bias_A_radps=est.gyro_bias_A_radps, accel_bias_A_mps2=est.accel_bias_A_mps2, cov=est.cov,
        )
        self._dr_started = True

    def on_fix_delivered(self, fix: VisionFix, *, accepted: bool, estimate: NavEstimate, truth_fix, truth_now) -> None:
        """A fix reached the filter: record it against ``truth_fix`` (the truth when
        its image was taken; None: not recorded) and the fused ``estimate`` (right
        after its update) and the twin against ``truth_now``."""
        if accepted:
            self.monitor.vision = True
        if truth_fix is None:
            return
        est = estimate
        imu = self._imu
        R_fix = euler_to_R(truth_fix.yaw_rad, truth_fix.pitch_rad, truth_fix.roll_rad)
        R_now = euler_to_R(truth_now.yaw_rad, truth_now.pitch_rad, truth_now.roll_rad)
        dr = self.dead_reckoning.estimate()
        self.fixes.append(
            FixRecord(
                t_s=fix.t_s,
                truth_euler_rad=(truth_fix.yaw_rad, truth_fix.pitch_rad, truth_fix.roll_rad),
                vision_euler_rad=R_to_euler(fix.R_WA),
                truth_now_euler_rad=(truth_now.yaw_rad, truth_now.pitch_rad, truth_now.roll_rad),
                fused_euler_rad=R_to_euler(est.R_WA),
                dead_reckoning_euler_rad=R_to_euler(dr.R_WA),
                vision_att_err_A_rad=attitude_error_A(fix.R_WA, R_fix),
                fused_att_err_A_rad=attitude_error_A(est.R_WA, R_now),
                fused_att_cov_A=est.cov[0:3, 0:3],
                truth_pos_W_m=truth_fix.pos_W_m,
                vision_pos_W_m=fix.pos_W_m,
                truth_now_pos_W_m=truth_now.pos_W_m,
                fused_pos_W_m=est.pos_W_m,
                fused_cov=est.cov,
                # The filter has no scale-factor states: its bias states absorb
                # (s - 1) * (what the sensor sees), so that is the bias truth here.
                fused_err=error_state(
                    est, R_WA_true=R_now, vel_W_mps=truth_now.vel_W_mps, pos_W_m=truth_now.pos_W_m,
                    gyro_bias_A_radps=imu.gyro_bias_A_radps + (imu.scale_factor_gyro - 1.0) * truth_now.rate_A_radps,
                    accel_bias_A_mps2=imu.accel_bias_A_mps2
                    + (imu.scale_factor_accel - 1.0) * truth_now.specific_force_A_mps2,
                ),
                accepted=accepted,
                n_markers=fix.n_markers,
                fix=fix,
            )
        )
