"""The navigation filter's camera-misalignment states against synthetic truth (no JSBSim), fixed seeds.

Truth: approaches at 14 m/s towards a target at the W origin, with exact body
rates and specific force (analytic derivatives, as in test_estimation): a
straight one down a 5 deg glide path with a weave and attitude oscillations
of a few degrees, and one in S-turns (20 m weave of 16 s period, up to 3.1
m/s^2 across the track, heading +-29 deg, bank +-17 deg). A pan-tilt camera
tracks the target: its encoders report ``R_CA`` (``p_C = R_CA p_A``), but the
camera truly sits at ``R_CA_true = Exp(-m_C) R_CA`` -- a constant misalignment
``m_C`` in the camera frame. The vision solver sees the true camera with
white noise ``d`` (``R_CW_meas = Exp(-d) R_CW_true``, 0.01 deg per axis) and
the fix is ``R_WA_meas = R_CW_meas^T R_CA`` (landsim.vision.fix), which carries
the bias ``R_CA^T m_C`` about the body axes. Sensors: the ICM-20602 IMU at
120 Hz (no scale-factor errors), vision attitude fixes at 20 Hz, GNSS at
5 Hz (NEO-M9N figures).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np
import pytest

from landsim.frames import euler_to_R, rot_y, rot_z, rotvec_to_R
from landsim.nav.evaluation import attitude_error_A, chi2_interval, error_state, nees
from landsim.nav.filter import (
    CAMERA_MISALIGNMENT_STATE,
    FilterConfig,
    NavFilter,
    initial_covariance,
)
from landsim.sensing.delivery import DeliveryQueue
from landsim.sensing.gnss import UBLOX_NEO_M9N, Gnss
from landsim.sensing.imu import ICM_20602, Imu, ImuSample

HZ = 120
DT = 1.0 / HZ
G_W = np.array([0.0, 0.0, 9.80665])
DEG = math.pi / 180.0
IMU_SPEC = dataclasses.replace(ICM_20602, gyro_scale_factor_sigma=0.0, accel_scale_factor_sigma=0.0)
VISION_SIGMA_RAD = 0.01 * DEG  #: white noise of the fixes, per axis of C
MISALIGNMENT_SIGMA_RAD = 0.1 * DEG  #: the truth's m_C ~ N(0, sigma^2 I3), and the filter's prior
#: camera frame C (x right, y down, z along the optical axis) in the gimbal's zero position, in A
R_AC0 = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


# --------------------------------------------------------------------------
# synthetic truth
# --------------------------------------------------------------------------
# Each angle / coordinate: c0 + c1 t + sum_i A_i sin(w_i t + phi_i)
_GP = 5.0 * DEG
_W_TURN = 2 * math.pi / 16.0
FLIGHTS = {
    "straight": (
        [
            (-420.0, 14.0 * math.cos(_GP), [(0.0, 1.0, 0.0)]),  # x
            (0.0, 0.0, [(3.0, 2 * math.pi / 12.0, 0.4)]),  # y: weave
            (-36.7, 14.0 * math.sin(_GP), [(0.5, 2 * math.pi / 7.0, 1.0)]),  # z (down): descending
        ],
        [
            (0.0, 0.0, [(3.0 * DEG, 2 * math.pi / 12.0, 0.3), (0.5 * DEG, 2 * math.pi / 3.1, 0.0)]),  # yaw
            (2.0 * DEG, 0.0, [(2.5 * DEG, 2 * math.pi / 6.5, 0.0), (0.4 * DEG, 2 * math.pi / 1.7, 0.5)]),  # pitch
            (0.0, 0.0, [(5.0 * DEG, 2 * math.pi / 9.0, 0.0), (1.0 * DEG, 2 * math.pi / 2.3, 1.2)]),  # roll
        ],
    ),
    # constant attitude and velocity: nothing tells a constant attitude error from the misalignment
    "steady": (
        [(-420.0, 14.0 * math.cos(_GP), []), (0.0, 0.0, []), (-36.7, 14.0 * math.sin(_GP), [])],
        [(0.0, 0.0, []), (2.0 * DEG, 0.0, []), (0.0, 0.0, [])],
    ),
    # S-turns, roughly coordinated: heading along the track, bank into the turn
    "turns": (
        [
            (-420.0, 14.0 * math.cos(_GP), [(0.0, 1.0, 0.0)]),
            (0.0, 0.0, [(20.0, _W_TURN, 0.0)]),  # a_y up to 20 w^2 = 3.1 m/s^2
            (-36.7, 14.0 * math.sin(_GP), [(1.0, 2 * math.pi / 7.0, 1.0)]),
        ],
        [
            (0.0, 0.0, [(math.atan(20.0 * _W_TURN / 14.0), _W_TURN, 0.5 * math.pi)]),  # yaw ~ atan(v_y / v_x)
            (2.0 * DEG, 0.0, [(2.5 * DEG, 2 * math.pi / 6.5, 0.0)]),
            (0.0, 0.0, [(-math.atan(20.0 * _W_TURN**2 / 9.81), _W_TURN, 0.0)]),  # bank ~ atan(a_y / g)
        ],
    ),
}


def _series(c, t, order):
    c0, c1, terms = c
    out = (c0 + c1 * t) if order == 0 else (c1 if order == 1 else 0.0)
    for a, w, ph in terms:
        out += (a * math.sin(w * t + ph), a * w * math.cos(w * t + ph), -a * w * w * math.sin(w * t + ph))[order]
    return out


def truth(flight: str, t: float):
    """Exact truth at t: R_WA (3, 3), body rate (3,), specific force in A (3,), p_W (3,), v_W (3,)."""
    pos, eul = FLIGHTS[flight]
    p, v, a = (np.array([_series(c, t, k) for c in pos]) for k in (0, 1, 2))
    yaw, pitch, roll = (_series(c, t, 0) for c in eul)
    dyaw, dpitch, droll = (_series(c, t, 1) for c in eul)
    R = euler_to_R(yaw, pitch, roll)
    sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
    # omega_A = E (droll, dpitch, dyaw) for Z-Y-X Euler angles
    omega = np.array([droll - dyaw * sp, dpitch * cr + dyaw * cp * sr, -dpitch * sr + dyaw * cp * cr])
    return R, omega, R.T @ (a - G_W), p, v


def gimbal_R_CA(R_WA, p_W, *, track: bool = True) -> np.ndarray:
    """The encoders' R_CA (3, 3) of a pan-tilt camera pointed at the target (the W origin);
    ``track=False``: held at 5 deg down, straight ahead."""
    if track:
        d_A = R_WA.T @ -p_W
        pan, tilt = math.atan2(d_A[1], d_A[0]), -math.atan2(d_A[2], math.hypot(d_A[0], d_A[1]))
    else:
        pan, tilt = 0.0, -5.0 * DEG
    return (rot_z(pan) @ rot_y(tilt) @ R_AC0).T


def test_truth_is_consistent():
    """The analytic rates and specific force integrate to the analytic attitude and velocity, in both flights."""
    for flight in FLIGHTS:
        R, omega, f, _, _ = truth(flight, 3.0)
        h = 1e-5
        np.testing.assert_allclose(attitude_error_A(R, truth(flight, 3.0 + h)[0]) / h, omega, atol=1e-6)
        a_num = (truth(flight, 3.0 + h)[4] - truth(flight, 3.0 - h)[4]) / (2 * h)
        np.testing.assert_allclose(R @ f + G_W, a_num, atol=1e-5)
    # the tracking camera sees the target on its optical axis (C z)
    R, _, _, p, _ = truth("turns", 5.0)
    d_C = gimbal_R_CA(R, p) @ R.T @ -p
    np.testing.assert_allclose(d_C / np.linalg.norm(d_C), [0.0, 0.0, 1.0], atol=1e-12)


# --------------------------------------------------------------------------
# one run
# --------------------------------------------------------------------------
def run(
    seed: int,
    *,
    flight: str = "straight",
    misalignment: bool = True,
    m_true_C_rad=None,
    duration_s: float = 30.0,
    track: bool = True,
    vision_latency_steps: int = 0,
    pose: bool = False,
    gnss: bool = True,
    vision_until_s: float = math.inf,
    record_every: int = 6,
):
    """Fly with the filter; the misalignment m_C is drawn from N(0, MISALIGNMENT_SIGMA_RAD^2 I3)
    unless given. ``misalignment``: the filter estimates it (else: the 15-state filter).
    ``pose``: vision pose fixes (attitude + position, 0.5 m) instead of attitude alone."""
    rng = np.random.default_rng(seed)
    imu = Imu(IMU_SPEC, np.random.default_rng([seed, 1]), rate_hz=HZ)
    gps = Gnss(UBLOX_NEO_M9N, np.random.default_rng([seed, 2]))
    vis_rng = np.random.default_rng([seed, 3])
    m_true = MISALIGNMENT_SIGMA_RAD * rng.standard_normal(3) if m_true_C_rad is None else np.asarray(m_true_C_rad)
    cfg = FilterConfig.from_imu(IMU_SPEC, imu_rate_hz=HZ)
    if misalignment:
        cfg = dataclasses.replace(cfg, camera_misalignment_sigma_rad=MISALIGNMENT_SIGMA_RAD)
    f = NavFilter(cfg)
    R0, _, _, p0, v0 = truth(flight, 0.0)
    P0 = initial_covariance(
        attitude_sigma_rad=1.0 * DEG,
        velocity_sigma_mps=0.5,
        position_sigma_m=3.0,
        gyro_bias_sigma_radps=np.asarray(IMU_SPEC.gyro_turn_on_bias_sigma_radps),
        accel_bias_sigma_mps2=np.asarray(IMU_SPEC.accel_turn_on_bias_sigma_mps2),
    )
    e0 = np.linalg.cholesky(P0) @ rng.standard_normal(15)  # initial error ~ N(0, P0)
    f.initialize(t_s=0.0, R_WA=R0 @ rotvec_to_R(-e0[0:3]), vel_W_mps=v0 - e0[3:6], pos_W_m=p0 - e0[6:9], cov=P0)
    Exp_m = rotvec_to_R(m_true)
    vis_q: DeliveryQueue = DeliveryQueue()
    gps_q: DeliveryQueue = DeliveryQueue()
    cov_att = VISION_SIGMA_RAD**2 * np.eye(3)
    cov_pose = np.diag([VISION_SIGMA_RAD**2] * 3 + [0.25] * 3)
    rec = {k: [] for k in ("t", "nees_att", "nees_full", "nees_m", "att_err_deg", "m_err_deg", "m_sigma_deg")}
    for k in range(round(duration_s * HZ) + 1):
        t = k * DT
        R, omega, force, p, v = truth(flight, t)
        true_bg, true_ba = imu.gyro_bias_A_radps, imu.accel_bias_A_mps2
        f.predict(imu.sample(t_s=t, rate_A_radps=omega, specific_force_A_mps2=force))
        if k % (HZ // 20) == 0 and t <= vision_until_s:
            R_CA = gimbal_R_CA(R, p, track=track)  # what the encoders say
            R_CA_true = Exp_m.T @ R_CA  # R_CA = Exp(m_C) R_CA_true
            R_CW = rotvec_to_R(-VISION_SIGMA_RAD * vis_rng.standard_normal(3)) @ R_CA_true @ R.T
            p_meas = p + 0.5 * vis_rng.standard_normal(3)
            vis_q.push(_Fix(t, t + vision_latency_steps * DT, R_CW.T @ R_CA, p_meas, R_CA))
        if gnss and gps.due(t):
            gps_q.push(gps.sample(t_s=t, pos_W_m=p, vel_W_mps=v))
        for fix in vis_q.pop_due(t):
            R_CA = fix.R_CA if misalignment else None
            if pose:
                f.update_pose(fix.t_s, fix.R_WA, fix.pos_W_m, cov_pose, R_CA=R_CA)
            else:
                f.update_attitude(fix.t_s, fix.R_WA, cov_att, R_CA=R_CA)
        for fix in gps_q.pop_due(t):
            f.update_position(fix.t_s, fix.pos_W_m, fix.pos_cov_W_m2)
            f.update_velocity(fix.t_s, fix.vel_W_mps, fix.vel_cov_W_m2ps2)
        if k % record_every == 0:
            est = f.estimate()
            dx = error_state(est, R_WA_true=R, vel_W_mps=v, pos_W_m=p, gyro_bias_A_radps=true_bg, accel_bias_A_mps2=true_ba)
            dm = m_true - est.camera_misalignment_C_rad
            rec["t"].append(t)
            rec["nees_att"].append(nees(dx[0:3], est.cov[0:3, 0:3]))
            rec["nees_full"].append(nees(np.concatenate([dx, dm]), est.cov_full) if misalignment else nees(dx, est.cov))
            rec["nees_m"].append(nees(dm, est.cov_full[15:18, 15:18]) if misalignment else math.nan)
            rec["att_err_deg"].append(np.linalg.norm(dx[0:3]) / DEG)
            rec["m_err_deg"].append(dm / DEG)
            rec["m_sigma_deg"].append(est.camera_misalignment_sigma_C_rad / DEG)
    out = {k: np.array(v_) for k, v_ in rec.items()}
    out["filter"], out["m_true_C_rad"] = f, m_true
    return out


@dataclasses.dataclass(frozen=True)
class _Fix:
    t_s: float
    t_delivered_s: float
    R_WA: np.ndarray
    pos_W_m: np.ndarray
    R_CA: np.ndarray


def rms(a) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


# --------------------------------------------------------------------------
# option off: today's 15-state filter, bit for bit
# --------------------------------------------------------------------------
def scripted_run(config: FilterConfig, *, R_CA=None):
    """A fixed random sequence of predicts and updates of every kind -- attitude (A and W frames),
    late pose and position, velocity, height; gate rejections, a gate recovery, a too-old one.
    Returns (sha256 of every 30th estimate and all the NIS, the final estimate, the update results)."""
    rng = np.random.default_rng(20240611)
    f = NavFilter(config)
    f.initialize(
        t_s=0.0, R_WA=euler_to_R(0.1, 0.05, -0.08), vel_W_mps=np.array([14.0, 0.5, 1.2]),
        pos_W_m=np.array([-400.0, 3.0, -35.0]), gyro_bias_A_radps=np.array([1e-3, -2e-3, 5e-4]),
        cov=initial_covariance(attitude_sigma_rad=0.02, velocity_sigma_mps=0.5, position_sigma_m=3.0,
                               gyro_bias_sigma_radps=0.005, accel_bias_sigma_mps2=0.08),
    )
    h = hashlib.sha256()
    results = []
    past = {}
    for k in range(1, 361):  # 3 s at 120 Hz
        t = k / 120.0
        gyro = np.array([0.02, -0.01, 0.03]) + 0.01 * rng.standard_normal(3)
        accel = np.array([0.3, 0.1, -9.8]) + 0.05 * rng.standard_normal(3)
        f.predict(ImuSample(t, gyro, accel))
        R, p = f.pose()
        past[k] = (R, p)
        res = []
        if k % 6 == 0:  # vision attitude, alternately in A and W
            e = 0.002 * rng.standard_normal(3)
            frame = "A" if k % 12 == 0 else "W"
            res.append(f.update_attitude(t, R @ rotvec_to_R(e), np.diag([4e-6, 5e-6, 6e-6]), frame=frame, R_CA=R_CA))
        if k % 10 == 0 and k > 12:  # a late pose (0.1 s) and a late position
            Rl, pl = past[k - 12]
            c6 = np.diag([4e-6] * 3 + [0.2] * 3)
            c6[0, 3] = c6[3, 0] = 1e-5
            res.append(f.update_pose((k - 12) / 120.0, Rl @ rotvec_to_R(0.002 * rng.standard_normal(3)),
                                     pl + 0.4 * rng.standard_normal(3), c6, R_CA=R_CA))
            res.append(f.update_position((k - 7) / 120.0, past[k - 7][1] + 0.5 * rng.standard_normal(3), 0.25 * np.eye(3)))
        if k % 24 == 0:  # GNSS-like velocity (drifting off at 3 m/s^2 after 1.5 s: rejected, then a recovery)
            v = f.estimate().vel_W_mps + 0.05 * rng.standard_normal(3) + np.array([0.0, 3.0 * max(t - 1.5, 0.0), 0.0])
            res.append(f.update_velocity(t, v, 0.01 * np.eye(3)))
        if k == 300:  # older than the history
            res.append(f.update_position(t - 0.6, p, np.eye(3)))
        if k % 5 == 0:
            res.append(f.update_height(t, -p[2] + 0.2 * rng.standard_normal(), 0.04))
        results += res
        if k % 30 == 0:
            e = f.estimate()
            for a in (e.quat_WA, e.vel_W_mps, e.pos_W_m, e.gyro_bias_A_radps, e.accel_bias_A_mps2, e.cov):
                h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    h.update(np.array([r.nis for r in results]).tobytes())
    return h.hexdigest(), f.estimate(), results


_SCRIPTED_CONFIGS = {
    "default": FilterConfig(),
    "interval_means_earth_rate": FilterConfig(imu_interval_means=True, earth_rate_W_radps=(3e-5, -5e-5, 2e-5),
                                              recovery_run_min=3, recovery_min_span_s=0.1, max_delay_s=0.2),
}
#: recorded with the filter before the misalignment option (commit f88610f), on x86-64 with
#: numpy 2.4 / OpenBLAS, and again when the gate recovery became the bias-jump test of
#: landsim.nav.recovery (the sequence's velocity fault became a drift; without it the
#: sequence gives the f88610f values bit for bit): (sha256, final quat_WA, final pos_W_m)
_RECORDED = {
    "default": (
        "cdf9883c30a4baf2f8b0da3a14b21670d9243bf989e5ea3711e66d3d4a853eb1",
        [0.9952443994489977, -0.012612414266524426, 0.008506777711268749, 0.09621406916218009],
        [-358.6392075345742, 6.322380081848161, -31.72531364170898],
    ),
    "interval_means_earth_rate": (
        "8eb493a88e839002fab6a37459769789d6e2e94d53e9ac5e01ad42594a71c1e7",
        [0.9952756023104764, -0.011926499940396476, 0.008817519732370955, 0.09595043194514302],
        [-358.58294915125754, 9.718773662415769, -31.7174103050859],
    ),
}


@pytest.mark.parametrize("name", list(_SCRIPTED_CONFIGS))
def test_option_off_is_todays_filter_bit_for_bit(name):
    """camera_misalignment_sigma_rad = 0 (the default) runs the 15-state filter: the scripted sequence gives
    exactly the values recorded before the option existed (every 30th estimate with its covariance, every NIS);
    passing R_CA changes nothing."""
    cfg = _SCRIPTED_CONFIGS[name]
    assert cfg.camera_misalignment_sigma_rad == 0.0
    digest, est, results = scripted_run(cfg)
    ref_digest, ref_q, ref_p = _RECORDED[name]
    kinds = {r.reason for r in results}
    assert {"", "gate", "recovery", "too_old"} <= kinds  # the sequence exercises every path
    assert est.quat_WA.tolist() == ref_q, np.asarray(est.quat_WA) - ref_q
    assert est.pos_W_m.tolist() == ref_p, np.asarray(est.pos_W_m) - ref_p
    assert digest == ref_digest
    # the filter did not grow, and reports no misalignment
    f = NavFilter(cfg)
    assert not f.estimates_camera_misalignment and f.kf.dim_x == 15
    assert est.cov.shape == (15, 15) and est.cov_full is est.cov
    np.testing.assert_array_equal(est.camera_misalignment_C_rad, np.zeros(3))
    np.testing.assert_array_equal(est.camera_misalignment_sigma_C_rad, np.zeros(3))
    # a caller may always pass the gimbal's R_CA: checked, not used
    assert scripted_run(cfg, R_CA=gimbal_R_CA(np.eye(3), np.array([-100.0, 5.0, -20.0])))[0] == ref_digest


def test_negligible_misalignment_prior_approaches_the_15_state_filter():
    """The 18-state filter with a 1e-9 rad prior (and R_CA given) is the 15-state one to ~1e-9."""
    R_CA = gimbal_R_CA(np.eye(3), np.array([-100.0, 5.0, -20.0]))
    _, e15, r15 = scripted_run(FilterConfig())
    _, e18, r18 = scripted_run(FilterConfig(camera_misalignment_sigma_rad=1e-9), R_CA=R_CA)
    assert e18.cov_full.shape == (18, 18) and e18.cov.shape == (15, 15)
    assert [r.accepted for r in r15] == [r.accepted for r in r18]
    assert np.linalg.norm(attitude_error_A(e15.R_WA, e18.R_WA)) < 1e-8
    np.testing.assert_allclose(e18.pos_W_m, e15.pos_W_m, atol=1e-7)
    np.testing.assert_allclose(e18.cov, e15.cov, rtol=1e-5, atol=1e-14)
    assert np.all(e18.camera_misalignment_sigma_C_rad <= 1e-9)


# --------------------------------------------------------------------------
# consistency and convergence
# --------------------------------------------------------------------------
SEEDS = range(8)


@pytest.fixture(scope="module")
def straight_runs():
    """8 seeds of the straight approach (each with its own misalignment ~ N(0, (0.1 deg)^2 I3)), filter
    with and without the misalignment states."""
    return {on: [run(seed, misalignment=on, duration_s=25.0) for seed in SEEDS] for on in (True, False)}


def test_misalignment_states_make_the_attitude_nees_consistent(straight_runs):
    """The attitude NEES (3 dof) averaged over the seeds, after a 3 s transient.

    Without the states the filter averages the fixes' bias away as if it were noise:
    NEES in the thousands (measured: mean 3557, seeds 152-10514). With them, inside the
    95 % interval of a mean of 8 (measured 2.30 in 1.55-4.92, seeds 0.84-7.58; the 18-dof
    NEES of the whole state 16.4 in 14.1-22.4), and the attitude error is smaller (rms
    0.109 deg against 0.192: the tracking camera on a straight approach turns little, the
    misalignment about its line of sight stays near its prior, 1-sigma 0.083 deg).
    """
    n = len(SEEDS)
    m = straight_runs[True][0]["t"] >= 3.0
    lo, hi = chi2_interval(3, n_samples=n)
    anees = {on: np.mean([r["nees_att"][m] for r in runs], axis=0) for on, runs in straight_runs.items()}
    assert lo <= anees[True].mean() <= hi, (anees[True].mean(), lo, hi)
    assert np.mean((anees[True] >= lo) & (anees[True] <= hi)) >= 0.8
    assert anees[False].mean() > 100.0 * hi, anees[False].mean()
    assert min(np.mean(r["nees_att"][m]) for r in straight_runs[False]) > 10.0 * chi2_interval(3)[1]
    lo18, hi18 = chi2_interval(18, n_samples=n)
    full = np.mean([r["nees_full"][m] for r in straight_runs[True]])
    assert lo18 <= full <= hi18, (full, lo18, hi18)
    err = {on: rms(np.concatenate([r["att_err_deg"][m] for r in runs])) for on, runs in straight_runs.items()}
    assert err[True] < 0.7 * err[False], err


def test_vision_nis_is_consistent_with_the_misalignment_states(straight_runs):
    """Attitude-fix innovations (8 seeds pooled, after the first 20 of each): their NIS averages to 3
    (99 % interval) with the states. (Without them it is 3.14 here: the filter follows the biased
    fixes, and the innovations hardly show the bias -- only the NEES against the truth does.)"""
    nis = np.concatenate([r["filter"].nis_values("attitude", accepted_only=True)[20:] for r in straight_runs[True]])
    lo, hi = chi2_interval(3, n_samples=nis.size, probability=0.99)
    assert lo <= nis.mean() <= hi, (nis.mean(), lo, hi)


M_TRUE_C_RAD = np.array([0.12, -0.15, 0.10]) * DEG  #: 0.22 deg


@pytest.mark.parametrize(
    "track, sigma_ratio",
    [(False, (0.2, 0.2, 0.2)), (True, (0.25, 0.25, 0.5))],
    ids=["fixed_camera", "tracking_camera"],
)
def test_misalignment_converges_in_turns(track, sigma_ratio):
    """S-turns (heading +-29 deg, bank +-17 deg, 3 m/s^2 across the track), a 0.22 deg misalignment.

    What separates it from the attitude error is the camera turning: the fixes give the true
    camera's rotation ``R_WA R_CA^T Exp(m_C)`` between two images, the gyro and the encoders give
    ``R_WA R_CA^T``, and the two differ by ``m_C`` across the rotation axis (hand-eye calibration).
    Measured (seed 11): a fixed camera, 0.007 / 0.022 / 0.024 deg error after 25 s, 1-sigma
    0.008-0.013 deg (from 0.10). A camera tracking the target turns mostly about its line of sight
    (the bank), so the component about that line (C z) converges more slowly: 1-sigma 0.013 / 0.019 /
    0.038 deg. GNSS (velocity, with the turns' accelerations) adds little: without it the fixed
    camera's estimate is the same to 3e-4 deg, the tracking camera's C z sigma 0.052 deg.
    """
    r = run(11, flight="turns", m_true_C_rad=M_TRUE_C_RAD, duration_s=25.0, track=track)
    err, sig = r["m_err_deg"][-1], r["m_sigma_deg"][-1]
    np.testing.assert_allclose(r["m_err_deg"][0], M_TRUE_C_RAD / DEG, atol=0.02)  # (after the first fix, at t = 0)
    assert np.linalg.norm(err) < 0.25 * np.linalg.norm(M_TRUE_C_RAD / DEG), err
    assert np.all(sig < np.array(sigma_ratio) * MISALIGNMENT_SIGMA_RAD / DEG), sig
    # ... and the filter knows how well: the misalignment NEES (3 dof) of the last 10 s below its 99.9 % quantile
    late = r["t"] >= 15.0
    assert r["nees_m"][late].max() < chi2_interval(3, probability=0.998)[1], r["nees_m"][late].max()


def test_misalignment_is_unobservable_in_steady_flight():
    """Constant attitude, speed and gimbal: nothing tells the misalignment from an attitude error.
    The filter knows it: the misalignment sigma stays near its prior, and the attitude sigma with it
    (no overconfidence)."""
    r = run(11, flight="steady", m_true_C_rad=M_TRUE_C_RAD, duration_s=25.0, track=False)
    assert np.all(r["m_sigma_deg"][-1] > 0.9 * MISALIGNMENT_SIGMA_RAD / DEG), r["m_sigma_deg"][-1]
    np.testing.assert_allclose(r["m_err_deg"][-1], M_TRUE_C_RAD / DEG, atol=0.05)
    assert r["nees_att"][r["t"] >= 3.0].max() < chi2_interval(3, probability=0.999)[1]


# --------------------------------------------------------------------------
# delayed fixes
# --------------------------------------------------------------------------
def test_late_pose_fixes_match_on_time_fixes():
    """Vision poses 0.1 s late, fused at their time, with the 18-state filter == the same fixes on time."""
    kw = {"flight": "turns", "duration_s": 8.0, "vision_until_s": 7.5, "pose": True}
    late = run(4, vision_latency_steps=12, **kw)
    on_time = run(4, vision_latency_steps=0, **kw)
    a, b = late["filter"].estimate(), on_time["filter"].estimate()
    assert a.cov_full.shape == (18, 18)
    np.testing.assert_allclose(a.quat_WA, b.quat_WA, atol=1e-12)
    np.testing.assert_allclose(a.pos_W_m, b.pos_W_m, atol=1e-9)
    np.testing.assert_allclose(a.camera_misalignment_C_rad, b.camera_misalignment_C_rad, atol=1e-13)
    np.testing.assert_allclose(a.cov_full, b.cov_full, atol=1e-12)
    lags = [u.lag_steps for u in late["filter"].updates if u.kind == "pose"]
    assert set(lags) == {12}
    assert late["filter"].counts()["pose"].accepted == on_time["filter"].counts()["pose"].accepted == 151


def test_late_fix_rolls_back_the_misalignment_too():
    """A late attitude fix rejected by the gate leaves the 18-state estimate (misalignment included) untouched;
    an accepted one equals fusing it on time."""
    R_CA = gimbal_R_CA(np.eye(3), np.array([-100.0, 5.0, -20.0]))
    on_time, late = _fresh(), _fresh()
    _feed(on_time, 0.40)
    R_fix = truth("turns", 0.40)[0] @ rotvec_to_R(R_CA.T @ M_TRUE_C_RAD)
    assert on_time.update_attitude(0.40, R_fix, 1e-8 * np.eye(3), R_CA=R_CA).accepted
    _feed(on_time, 0.5), _feed(late, 0.5)
    before = late.estimate()
    R_bad = truth("turns", 0.45)[0] @ rotvec_to_R(np.array([0.0, 0.2, 0.0]))
    assert not late.update_attitude(0.45, R_bad, 1e-8 * np.eye(3), R_CA=R_CA).accepted
    after = late.estimate()
    np.testing.assert_array_equal(before.camera_misalignment_C_rad, after.camera_misalignment_C_rad)
    np.testing.assert_array_equal(before.cov_full, after.cov_full)
    res = late.update_attitude(0.40, R_fix, 1e-8 * np.eye(3), R_CA=R_CA)
    assert res.accepted and res.lag_steps == 12
    a, b = late.estimate(), on_time.estimate()
    np.testing.assert_allclose(a.quat_WA, b.quat_WA, atol=1e-12)
    np.testing.assert_allclose(a.camera_misalignment_C_rad, b.camera_misalignment_C_rad, atol=1e-14)
    np.testing.assert_allclose(a.cov_full, b.cov_full, atol=1e-14)


# --------------------------------------------------------------------------
# the measurement model and the API
# --------------------------------------------------------------------------
def _fresh(sigma_rad=MISALIGNMENT_SIGMA_RAD, m0=(0.0, 0.0, 0.0), **cfg):
    f = NavFilter(FilterConfig(camera_misalignment_sigma_rad=sigma_rad, **cfg))
    R0, _, _, p0, v0 = truth("turns", 0.0)
    f.initialize(
        t_s=0.0, R_WA=R0, vel_W_mps=v0, pos_W_m=p0, camera_misalignment_C_rad=np.asarray(m0),
        cov=initial_covariance(attitude_sigma_rad=0.01, velocity_sigma_mps=0.5, position_sigma_m=2.0,
                               gyro_bias_sigma_radps=0.005, accel_bias_sigma_mps2=0.05),
    )
    return f


def _feed(f, t_end):
    for k in range(round(f.t_s * HZ) + 1, round(t_end * HZ) + 1):
        _, w, fa, _, _ = truth("turns", k * DT)
        f.predict(ImuSample(k * DT, w, fa))


def _Jr(a):
    n = np.linalg.norm(a)
    A = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) - (1 - math.cos(n)) / n**2 * A + (n - math.sin(n)) / n**3 * A @ A


def test_attitude_residual_and_jacobian():
    """y = Log((R_nom Exp(a))^T R_meas) with a = R_CA^T m_nom, against the model R_meas = R_true Exp(R_CA^T m):
    y = R(a)^T dtheta + Jr(a) R_CA^T dm to second order (a 3 deg misalignment, so that these differ from
    the first-order I and R_CA^T), and S = H P H^T + R with that H."""
    m_nom = np.array([2.0, -1.5, 1.0]) * DEG
    R_CA = gimbal_R_CA(euler_to_R(0.2, 0.05, 0.3), np.array([-150.0, 20.0, -30.0]))
    a = R_CA.T @ m_nom
    H_th, H_m = rotvec_to_R(a).T, _Jr(a) @ R_CA.T
    P0 = np.diag(np.r_[np.full(3, 1e-4), np.full(12, 1e-2), np.full(3, 4e-4)])
    P0[0, 16] = P0[16, 0] = 5e-5  # correlated: checks the cross terms of H P H^T
    R_cov = 1e-8 * np.eye(3)
    rng = np.random.default_rng(3)
    for _ in range(5):
        dth, dm = 1e-5 * rng.standard_normal(3), 1e-5 * rng.standard_normal(3)
        f = NavFilter(FilterConfig(camera_misalignment_sigma_rad=0.02))
        R_nom = euler_to_R(0.2, 0.05, 0.3)
        f.initialize(t_s=0.0, R_WA=R_nom, vel_W_mps=np.zeros(3), pos_W_m=np.zeros(3), camera_misalignment_C_rad=m_nom, cov=P0)
        R_meas = R_nom @ rotvec_to_R(dth) @ rotvec_to_R(R_CA.T @ (m_nom + dm))
        res = f.update_attitude(0.0, R_meas, R_cov, R_CA=R_CA)
        y_lin = H_th @ dth + H_m @ dm
        np.testing.assert_allclose(res.innovation, y_lin, atol=1e-9)  # second order: |d|^2 ~ 1e-10
        assert np.linalg.norm(res.innovation - (dth + R_CA.T @ dm)) > 1e-7  # the first-order H is not as good
        H = np.hstack([H_th, np.zeros((3, 12)), H_m])
        np.testing.assert_allclose(res.innovation_cov, H @ P0 @ H.T + R_cov, rtol=1e-12, atol=1e-20)
    # a pose: the same attitude rows, position rows unchanged
    f = NavFilter(FilterConfig(camera_misalignment_sigma_rad=0.02))
    f.initialize(t_s=0.0, R_WA=R_nom, vel_W_mps=np.zeros(3), pos_W_m=np.zeros(3), camera_misalignment_C_rad=m_nom, cov=P0)
    res = f.update_pose(0.0, R_meas, np.array([0.1, -0.2, 0.3]), np.diag([1e-8] * 3 + [0.01] * 3), R_CA=R_CA)
    np.testing.assert_allclose(res.innovation[:3], H_th @ dth + H_m @ dm, atol=1e-9)
    np.testing.assert_allclose(res.innovation[3:], [0.1, -0.2, 0.3], atol=1e-15)


def test_misalignment_is_injected_and_reported():
    """A precise fix with the gyro-known attitude moves the misalignment estimate, not only the attitude."""
    R_CA = gimbal_R_CA(np.eye(3), np.array([-100.0, 5.0, -20.0]))
    f = _fresh()
    f.initialize(
        t_s=0.0, R_WA=truth("turns", 0.0)[0], vel_W_mps=truth("turns", 0.0)[4], pos_W_m=truth("turns", 0.0)[3],
        cov=initial_covariance(attitude_sigma_rad=1e-6, velocity_sigma_mps=0.5, position_sigma_m=2.0,
                               gyro_bias_sigma_radps=1e-7, accel_bias_sigma_mps2=0.05),
    )
    m = np.array([0.05, -0.08, 0.06]) * DEG
    R_fix = truth("turns", 0.0)[0] @ rotvec_to_R(R_CA.T @ m)
    assert f.update_attitude(0.0, R_fix, (0.001 * DEG) ** 2 * np.eye(3), R_CA=R_CA).accepted
    e = f.estimate()
    np.testing.assert_allclose(e.camera_misalignment_C_rad, m, atol=2e-3 * DEG)  # the attitude is known: all of it is m
    assert np.all(e.camera_misalignment_sigma_C_rad < 0.005 * DEG)
    np.testing.assert_allclose(e.camera_misalignment_sigma_C_rad, np.sqrt(np.diag(e.cov_full)[CAMERA_MISALIGNMENT_STATE["dm_C_rad"]]))
    np.testing.assert_array_equal(e.cov, e.cov_full[:15, :15])
    assert f.kf.dim_x == 18 and np.all(f.kf.x == 0.0)  # injected and reset


def test_initial_covariance_and_misalignment():
    f = _fresh(m0=(1e-3, -2e-3, 3e-3))
    e = f.estimate()
    np.testing.assert_array_equal(e.camera_misalignment_C_rad, [1e-3, -2e-3, 3e-3])
    np.testing.assert_allclose(e.camera_misalignment_sigma_C_rad, MISALIGNMENT_SIGMA_RAD)
    P = e.cov_full
    assert P.shape == (18, 18) and np.all(P[:15, 15:] == 0.0)  # padded, uncorrelated
    # a full (18, 18) one is taken as it is
    P18 = P.copy()
    P18[0, 15] = P18[15, 0] = 0.5 * math.sqrt(P[0, 0] * P[15, 15])
    R0, _, _, p0, v0 = truth("turns", 0.0)
    f.initialize(t_s=0.0, R_WA=R0, vel_W_mps=v0, pos_W_m=p0, cov=P18)
    np.testing.assert_array_equal(f.estimate().cov_full, P18)
    with pytest.raises(ValueError, match=r"size 15 or 18 .*got shape \(16, 16\)"):
        f.initialize(t_s=0.0, R_WA=R0, vel_W_mps=v0, pos_W_m=p0, cov=np.eye(16))
    with pytest.raises(ValueError, match="positive definite"):
        f.initialize(t_s=0.0, R_WA=R0, vel_W_mps=v0, pos_W_m=p0, cov=-np.eye(18))
    f15 = NavFilter(FilterConfig())
    with pytest.raises(ValueError, match="camera_misalignment_C_rad"):
        f15.initialize(t_s=0.0, R_WA=R0, vel_W_mps=v0, pos_W_m=p0, cov=np.eye(15), camera_misalignment_C_rad=(1e-3, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"size 15 .*got shape \(18, 18\)"):
        f15.initialize(t_s=0.0, R_WA=R0, vel_W_mps=v0, pos_W_m=p0, cov=np.eye(18))


def test_random_walk_grows_the_misalignment_sigma():
    """Without fixes: var(m) = sigma0^2 + K^2 t; K = 0 keeps it constant."""
    K = 1e-3
    for walk in (0.0, K):
        f = _fresh(camera_misalignment_walk_rad_per_sqrt_s=walk)
        _feed(f, 2.0)
        var = f.estimate().camera_misalignment_sigma_C_rad ** 2
        np.testing.assert_allclose(var, MISALIGNMENT_SIGMA_RAD**2 + walk**2 * 2.0, rtol=1e-9)


def test_errors():
    with pytest.raises(ValueError, match="camera_misalignment_sigma_rad"):
        FilterConfig(camera_misalignment_sigma_rad=-1e-3)
    with pytest.raises(ValueError, match="camera_misalignment_sigma_rad"):
        FilterConfig(camera_misalignment_sigma_rad=float("nan"))
    with pytest.raises(ValueError, match="needs camera_misalignment_sigma_rad"):
        FilterConfig(camera_misalignment_walk_rad_per_sqrt_s=1e-4)
    f = _fresh()
    assert f.estimates_camera_misalignment
    R, p = f.pose()
    with pytest.raises(ValueError, match="R_CA"):
        f.update_attitude(0.0, R, 1e-6 * np.eye(3))
    with pytest.raises(ValueError, match="R_CA"):
        f.update_pose(0.0, R, p, np.eye(6) * 1e-4)
    with pytest.raises(ValueError, match="R_CA is not a finite proper rotation"):
        f.update_attitude(0.0, R, 1e-6 * np.eye(3), R_CA=2.0 * np.eye(3))
    with pytest.raises(ValueError, match=r"R_CA must be a \(3, 3\)"):
        f.update_attitude(0.0, R, 1e-6 * np.eye(3), R_CA=np.eye(2))
    # position, velocity and height need no R_CA
    assert f.update_position(0.0, p, np.eye(3)).accepted
    f15 = NavFilter(FilterConfig())  # without the states a wrong R_CA is still an error
    f15.initialize(t_s=0.0, R_WA=R, vel_W_mps=np.zeros(3), pos_W_m=p, cov=np.eye(15) * 1e-2)
    with pytest.raises(ValueError, match="R_CA"):
        f15.update_attitude(0.0, R, 1e-6 * np.eye(3), R_CA=-np.eye(3))


def test_gate_recovery_keeps_the_misalignment():
    """Attitude fixes 3 deg off the IMU's attitude (as after a gyro bias step) are gated, then fused by a
    gate recovery: the attitude follows them, the misalignment is not reopened."""
    R_CA = gimbal_R_CA(np.eye(3), np.array([-100.0, 5.0, -20.0]))
    f = _fresh()
    off = rotvec_to_R(np.array([3.0, 0.0, 0.0]) * DEG)
    sig0 = f.estimate().camera_misalignment_sigma_C_rad
    for k in range(1, 31):
        t = 0.05 * k
        _feed(f, t)
        f.update_attitude(t, truth("turns", t)[0] @ off, (0.01 * DEG) ** 2 * np.eye(3), R_CA=R_CA)
    c = f.counts()["attitude"]
    assert c.rejected >= 5 and c.recoveries >= 1, c
    e = f.estimate()
    assert np.all(e.camera_misalignment_sigma_C_rad <= sig0)
    assert np.linalg.norm(attitude_error_A(e.R_WA, truth("turns", 1.5)[0] @ off)) < 0.2 * DEG
