"""Judging the navigation against the truth: attitude and error-state errors,
NEES and its chi-square interval, and the per-fix record (truth, vision fix,
fused and dead-reckoning estimates) that the reports are built from.

Kept out of the navigator and the filter: nothing the aircraft runs reads
this module; only the reports, the recorder and the tests do.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from landsim.stats import chi2_quantile

from landsim.frames import R_to_quat
from landsim.frames import quat_log
from landsim.nav.filter import NavEstimate
from landsim.vision.fix import VisionFix
from landsim.validate import finite_array

__all__ = [
    "attitude_error_A",
    "error_state",
    "nees",
    "chi2_interval",
    "FixRecord",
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
