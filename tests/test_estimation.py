"""The navigation filter against synthetic truth (no JSBSim), fixed seeds.

Truth: a 30 s approach at 14 m/s down a 5 deg glide path with a lateral and
vertical weave and roll / pitch / yaw oscillations of a few degrees; body
rates and specific force are exact (analytic derivatives). Sensors: the
ICM-20602 IMU model at 120 Hz, vision attitude fixes at 20 Hz (0.1 deg per
axis, body frame) with vision position fixes (0.5 m per axis), GNSS at 5 Hz
(NEO-M9N figures, white).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from landsim.nav.filter import ERROR_STATE, FilterConfig, NavFilter, euler_jacobian, initial_covariance
from landsim.nav.evaluation import attitude_error_A, chi2_interval, error_state, nees
from landsim.frames import euler_to_R, quat_to_R
from landsim.sensing.imu import ICM_20602, Imu, ImuSample
from landsim.sensing.gnss import UBLOX_NEO_M9N, Gnss
from landsim.sensing.delivery import DeliveryQueue

HZ = 120
DT = 1.0 / HZ
G_W = np.array([0.0, 0.0, 9.80665])
DEG = math.pi / 180.0

# IMU for the consistency tests: the ICM-20602 without scale-factor error
# (the filter does not estimate scale factors).
IMU_SPEC = dataclasses.replace(ICM_20602, gyro_scale_factor_sigma=0.0, accel_scale_factor_sigma=0.0)
VISION_SIGMA_RAD = 0.1 * DEG
VISION_POS_SIGMA_M = 0.5


# --------------------------------------------------------------------------
# synthetic truth
# --------------------------------------------------------------------------
# Each angle / coordinate: c0 + c1 t + sum_i A_i sin(w_i t + phi_i)
_GP = 5.0 * DEG
_POS = [
    (-420.0, 14.0 * math.cos(_GP), [(0.0, 1.0, 0.0)]),  # x
    (0.0, 0.0, [(3.0, 2 * math.pi / 12.0, 0.4)]),  # y: weave
    (-36.7, 14.0 * math.sin(_GP), [(0.5, 2 * math.pi / 7.0, 1.0)]),  # z (down): descending
]
_EUL = [
    (0.0, 0.0, [(3.0 * DEG, 2 * math.pi / 12.0, 0.3), (0.5 * DEG, 2 * math.pi / 3.1, 0.0)]),  # yaw
    (2.0 * DEG, 0.0, [(2.5 * DEG, 2 * math.pi / 6.5, 0.0), (0.4 * DEG, 2 * math.pi / 1.7, 0.5)]),  # pitch
    (0.0, 0.0, [(5.0 * DEG, 2 * math.pi / 9.0, 0.0), (1.0 * DEG, 2 * math.pi / 2.3, 1.2)]),  # roll
]


def _series(c, t, order):
    c0, c1, terms = c
    if order == 0:
        out = c0 + c1 * t
    elif order == 1:
        out = c1 + 0.0 * t
    else:
        out = 0.0 * t
    for a, w, ph in terms:
        if order == 0:
            out = out + a * np.sin(w * t + ph)
        elif order == 1:
            out = out + a * w * np.cos(w * t + ph)
        else:
            out = out - a * w * w * np.sin(w * t + ph)
    return out


class Truth:
    """Exact truth at time t (scalar): R_WA, rates, specific force, position, velocity."""

    def __call__(self, t: float):
        p = np.array([_series(c, t, 0) for c in _POS])
        v = np.array([_series(c, t, 1) for c in _POS])
        a = np.array([_series(c, t, 2) for c in _POS])
        yaw, pitch, roll = (_series(c, t, 0) for c in _EUL)
        dyaw, dpitch, droll = (_series(c, t, 1) for c in _EUL)
        R = euler_to_R(yaw, pitch, roll)
        sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
        # omega_A = E (droll, dpitch, dyaw) for Z-Y-X Euler angles
        omega = np.array([droll - dyaw * sp, dpitch * cr + dyaw * cp * sr, -dpitch * sr + dyaw * cp * cr])
        f_A = R.T @ (a - G_W)
        return R, omega, f_A, p, v


TRUTH = Truth()


def _rotvec_to_R(r):
    n = np.linalg.norm(r)
    if n < 1e-15:
        return np.eye(3)
    k = r / n
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(n) * K + (1 - math.cos(n)) * K @ K


def test_truth_is_consistent():
    """The analytic rates and specific force integrate to the analytic attitude and velocity."""
    R, omega, f, p, v = TRUTH(3.0)
    h = 1e-5
    R2 = TRUTH(3.0 + h)[0]
    w_num = attitude_error_A(R, R2) / h  # body rates: R(t+h) = R(t) Exp(omega h)
    np.testing.assert_allclose(w_num, omega, atol=1e-6)
    a_num = (TRUTH(3.0 + h)[4] - TRUTH(3.0 - h)[4]) / (2 * h)
    np.testing.assert_allclose(R @ f + G_W, a_num, atol=1e-5)
    np.testing.assert_allclose((TRUTH(3.0 + h)[3] - TRUTH(3.0 - h)[3]) / (2 * h), v, atol=1e-6)


# --------------------------------------------------------------------------
# one run
# --------------------------------------------------------------------------
def run(
    seed: int,
    *,
    duration_s: float = 30.0,
    vision: bool = True,
    vision_position: bool = True,
    gnss: bool = True,
    vision_latency_steps: int = 0,
    late_as_current: bool = False,
    outage_s: tuple[float, float] | None = None,
    vision_until_s: float = math.inf,
    bad_fix_at_s: float | None = None,
    bias_step_at_s: float | None = None,
    gyro_step_radps=(0.0, 0.0, 0.0),
    accel_step_mps2=(0.0, 0.0, 0.0),
    imu_spec=IMU_SPEC,
    config: FilterConfig | None = None,
    record_every: int = 6,
):
    """Fly the synthetic approach with the filter; returns a dict of per-record arrays and the filter."""
    rng = np.random.default_rng(seed)
    imu = Imu(imu_spec, np.random.default_rng([seed, 1]), rate_hz=HZ)
    gps = Gnss(UBLOX_NEO_M9N, np.random.default_rng([seed, 2]))
    vis_rng = np.random.default_rng([seed, 3])
    cfg = config or FilterConfig.from_imu(imu_spec, imu_rate_hz=HZ)
    f = NavFilter(cfg)

    R0, w0, f0, p0, v0 = TRUTH(0.0)
    P0 = initial_covariance(
        attitude_sigma_rad=1.0 * DEG,
        velocity_sigma_mps=0.5,
        position_sigma_m=3.0,
        gyro_bias_sigma_radps=np.asarray(imu_spec.gyro_turn_on_bias_sigma_radps),
        accel_bias_sigma_mps2=np.asarray(imu_spec.accel_turn_on_bias_sigma_mps2),
    )
    e0 = np.linalg.cholesky(P0) @ rng.standard_normal(15)  # initial error ~ N(0, P0)
    f.initialize(
        t_s=0.0,
        R_WA=R0 @ _rotvec_to_R(-e0[0:3]),  # R_true = R_est Exp(e): R_est = R_true Exp(-e)
        vel_W_mps=v0 - e0[3:6],
        pos_W_m=p0 - e0[6:9],
        cov=P0,
    )
    vis_q: DeliveryQueue = DeliveryQueue()
    gps_q: DeliveryQueue = DeliveryQueue()
    n = int(round(duration_s * HZ))
    rec = {k: [] for k in ("t", "att_err_deg", "vision_err_deg", "nees_att", "nees_full", "sigma_att_deg", "bg_err", "ba_err")}
    vis_err = []
    results = {"bad_fix": None}
    for k in range(n + 1):
        t = k * DT
        R, omega, force, p, v = TRUTH(t)
        if bias_step_at_s is not None and k == int(round(bias_step_at_s * HZ)):
            imu.add_bias_step(gyro_A_radps=gyro_step_radps, accel_A_mps2=accel_step_mps2)
        true_bg, true_ba = imu.gyro_bias_A_radps, imu.accel_bias_A_mps2
        s = imu.sample(t_s=t, rate_A_radps=omega, specific_force_A_mps2=force)
        f.predict(s)
        in_outage = outage_s is not None and outage_s[0] <= t < outage_s[1]
        if vision and k % (HZ // 20) == 0 and not in_outage and t <= vision_until_s:
            e = VISION_SIGMA_RAD * vis_rng.standard_normal(3)
            R_meas = R @ _rotvec_to_R(-e)  # R_true = R_meas Exp(e)
            p_meas = p + VISION_POS_SIGMA_M * vis_rng.standard_normal(3)
            vis_err.append(np.linalg.norm(e) / DEG)
            vis_q.push(_Fix(t, t + vision_latency_steps * DT, R_meas, p_meas))
        if gnss and gps.due(t):
            gps_q.push(gps.sample(t_s=t, pos_W_m=p, vel_W_mps=v))
        # vision first, then GNSS (see test_late_fix_matches_on_time_fix)
        for fix in vis_q.pop_due(t):
            t_fix = t if late_as_current else fix.t_s
            f.update_attitude(t_fix, fix.R_WA, VISION_SIGMA_RAD**2 * np.eye(3), frame="A")
            if vision_position:
                f.update_position(t_fix, fix.pos_W_m, VISION_POS_SIGMA_M**2 * np.eye(3))
        for fix in gps_q.pop_due(t):
            f.update_position(fix.t_s, fix.pos_W_m, fix.pos_cov_W_m2)
            f.update_velocity(fix.t_s, fix.vel_W_mps, fix.vel_cov_W_m2ps2)
        if bad_fix_at_s is not None and k == int(round(bad_fix_at_s * HZ)):
            before = f.estimate()
            R_bad = R @ _rotvec_to_R(10.0 * DEG * np.array([0.6, 0.0, 0.8]))
            res = f.update_attitude(t, R_bad, VISION_SIGMA_RAD**2 * np.eye(3))
            results["bad_fix"] = (res, before, f.estimate())
        if k % record_every == 0:
            est = f.estimate()
            dx = error_state(est, R_WA_true=R, vel_W_mps=v, pos_W_m=p, gyro_bias_A_radps=true_bg, accel_bias_A_mps2=true_ba)
            rec["t"].append(t)
            rec["att_err_deg"].append(np.linalg.norm(dx[0:3]) / DEG)
            rec["nees_att"].append(nees(dx[0:3], est.cov[0:3, 0:3]))
            rec["nees_full"].append(nees(dx, est.cov))
            rec["sigma_att_deg"].append(float(np.sqrt(np.trace(est.cov[0:3, 0:3]))) / DEG)
            rec["bg_err"].append(dx[9:12])
            rec["ba_err"].append(dx[12:15])
    out = {k: np.array(v_) for k, v_ in rec.items()}
    out["vision_err_deg"] = np.array(vis_err)
    out["filter"] = f
    out.update(results)
    return out


@dataclasses.dataclass(frozen=True)
class _Fix:
    t_s: float
    t_delivered_s: float
    R_WA: np.ndarray
    pos_W_m: np.ndarray


def rms(a) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


# --------------------------------------------------------------------------
# fusion quality
# --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def nominal_runs():
    """Five Monte Carlo runs of the nominal case (seeds 0-4)."""
    return [run(seed) for seed in range(5)]


def test_fusion_beats_vision_alone_and_dead_reckoning(nominal_runs):
    r = nominal_runs[0]
    dr = run(0, vision=False, gnss=False)
    m = r["t"] >= 2.0
    fused = rms(r["att_err_deg"][m])
    vision = rms(r["vision_err_deg"])  # the raw fixes' rotation error
    imu_only = rms(dr["att_err_deg"][m])
    assert fused < 0.5 * vision, (fused, vision)
    assert fused < 0.05 * imu_only, (fused, imu_only)
    assert fused < 0.05  # deg; about 0.03 here
    counts = r["filter"].counts()
    assert counts["attitude"].accepted == 601 and counts["attitude"].rejected == 0


def test_fusion_with_scale_factor_errors_still_beats_vision():
    """The real ICM-20602 model (scale-factor errors, which the filter does not estimate)."""
    r = run(7, imu_spec=ICM_20602)
    m = r["t"] >= 2.0
    assert rms(r["att_err_deg"][m]) < 0.5 * rms(r["vision_err_deg"])


def test_nees_within_95_percent_bounds(nominal_runs):
    """Monte Carlo NEES (5 runs), attitude (3 dof) and full state (15 dof).

    At each time the average over the runs is a mean of 5 independent
    chi-square values; its time average has at most that variance, so the
    5-run interval bounds it conservatively. Most single times must fall in
    the interval too.
    """
    n = len(nominal_runs)
    m = nominal_runs[0]["t"] >= 3.0  # after the initial transient
    for key, dof in (("nees_att", 3), ("nees_full", 15)):
        anees = np.mean([r[key][m] for r in nominal_runs], axis=0)  # (times,)
        lo, hi = chi2_interval(dof, n_samples=n)
        assert lo <= anees.mean() <= hi, (key, anees.mean(), lo, hi)
        inside = np.mean((anees >= lo) & (anees <= hi))
        assert inside >= 0.8, (key, inside)


def test_nis_within_bounds(nominal_runs):
    """Innovations are white: the NIS averaged over every accepted update (5 runs pooled) is chi-square/n.

    With ~3000 values per kind the interval is +-3 %; 99 % intervals, as
    three kinds are tested at once.
    """
    for kind in ("attitude", "position", "velocity"):
        # after the initial transient
        nis = np.concatenate([r["filter"].nis_values(kind, accepted_only=True)[20:] for r in nominal_runs])
        lo, hi = chi2_interval(3, n_samples=nis.size, probability=0.99)
        assert lo <= nis.mean() <= hi, (kind, nis.mean(), lo, hi)


def test_camera_outage_2s():
    r = run(2, outage_s=(15.0, 17.0))
    t = r["t"]
    m = (t >= 15.0) & (t <= 17.2)
    assert r["att_err_deg"][m].max() <= 0.5
    # the filter knows it is coasting: its attitude sigma grows during the outage
    i0, i1 = np.searchsorted(t, 15.0), np.searchsorted(t, 16.95)
    assert r["sigma_att_deg"][i1] > 1.2 * r["sigma_att_deg"][i0]
    assert r["filter"].counts()["attitude"].accepted == 601 - 40


def test_bad_fix_is_rejected_and_does_not_move_the_estimate():
    r = run(3, bad_fix_at_s=20.0, duration_s=21.0)
    res, before, after = r["bad_fix"]
    assert not res.accepted and res.reason == "gate"
    assert res.nis > 100 * res.gate
    assert res.dof == 3 and res.innovation.shape == (3,) and res.innovation_cov.shape == (3, 3)
    np.testing.assert_array_equal(before.quat_WA, after.quat_WA)
    np.testing.assert_array_equal(before.cov, after.cov)
    np.testing.assert_array_equal(before.pos_W_m, after.pos_W_m)
    c = r["filter"].counts()["attitude"]
    assert c.rejected == 1 and c.recoveries == 0
    # the good fixes around it are still accepted
    assert r["filter"].updates[-1].accepted


def test_late_fix_matches_on_time_fix():
    """Vision 0.1 s late, fused at its time == the same fixes on time; fusing it as current is worse."""
    kw = dict(duration_s=20.0, vision_until_s=19.5)
    late = run(4, vision_latency_steps=12, **kw)
    on_time = run(4, vision_latency_steps=0, **kw)
    as_current = run(4, vision_latency_steps=12, late_as_current=True, **kw)
    # Once every fix has arrived, the two filters have done the same operations.
    a, b = late["filter"].estimate(), on_time["filter"].estimate()
    np.testing.assert_allclose(a.quat_WA, b.quat_WA, atol=1e-12)
    np.testing.assert_allclose(a.pos_W_m, b.pos_W_m, atol=1e-9)
    np.testing.assert_allclose(a.cov, b.cov, atol=1e-12)
    lags = [u.lag_steps for u in late["filter"].updates if u.kind == "attitude"]
    assert set(lags) == {12}
    m = late["t"] >= 2.0
    e_late, e_on, e_cur = (rms(r["att_err_deg"][m]) for r in (late, on_time, as_current))
    assert e_late <= 1.2 * e_on, (e_late, e_on)  # the current estimate just waits 0.1 s longer
    assert e_cur > 3.0 * e_late, (e_cur, e_late)


def test_imu_bias_step_is_tracked():
    """A 0.3 deg/s gyro and 0.15 m/s^2 accelerometer bias step at 10 s: the filter recovers."""
    gyro_step = np.array([0.3, -0.3, 0.3]) * DEG
    accel_step = np.array([0.15, 0.0, -0.15])
    r = run(5, bias_step_at_s=10.0, gyro_step_radps=gyro_step, accel_step_mps2=accel_step)
    t = r["t"]
    after = t >= 10.0
    assert r["att_err_deg"][after].max() < 2.0  # the transient
    late = t >= 20.0
    assert np.max(np.abs(r["bg_err"][late])) < 0.1 * 0.3 * DEG  # about 0.04 of the step here
    assert rms(r["att_err_deg"][late]) < 0.05
    # the accelerometer bias is seen only through velocity and position: slower
    assert np.max(np.abs(r["ba_err"][t >= 25.0])) < 0.3 * 0.15
    c = r["filter"].counts()["attitude"]
    assert c.recoveries >= 1  # the gate had locked out; recovery reopened it


def test_small_bias_step_is_tracked_without_recovery():
    """0.05 deg/s: the bias random walk follows it (time constant ~6 s), the gate never closes."""
    r = run(6, bias_step_at_s=10.0, gyro_step_radps=np.array([0.0, 0.05, 0.0]) * DEG)
    t = r["t"]
    assert r["att_err_deg"][t >= 10.0].max() < 0.15
    assert np.max(np.abs(r["bg_err"][t >= 22.0])) < 0.3 * 0.05 * DEG
    c = r["filter"].counts()["attitude"]
    assert c.recoveries == 0 and c.rejected == 0


# --------------------------------------------------------------------------
# API details
# --------------------------------------------------------------------------
def _fresh(**cfg):
    f = NavFilter(FilterConfig(**cfg))
    R0, _, _, p0, v0 = TRUTH(0.0)
    f.initialize(
        t_s=0.0, R_WA=R0, vel_W_mps=v0, pos_W_m=p0,
        cov=initial_covariance(attitude_sigma_rad=0.01, velocity_sigma_mps=0.5, position_sigma_m=2.0, gyro_bias_sigma_radps=0.005, accel_bias_sigma_mps2=0.05),
    )
    return f


def _feed(f, t_end):
    k0 = int(round(f.t_s * HZ))
    for k in range(k0 + 1, int(round(t_end * HZ)) + 1):
        _, w, fa, _, _ = TRUTH(k * DT)
        f.predict(ImuSample(k * DT, w, fa))


def test_world_frame_covariance_is_converted():
    """A fix with its covariance in W gives the same update as with R^T cov R in A."""
    cov_W = np.diag([1e-6, 4e-6, 9e-6])
    f1, f2 = _fresh(), _fresh()
    _feed(f1, 0.5), _feed(f2, 0.5)
    R = TRUTH(0.5)[0] @ _rotvec_to_R(np.array([0.002, -0.001, 0.003]))
    r1 = f1.update_attitude(0.5, R, cov_W, frame="W")
    R_nom = f2.estimate().R_WA
    r2 = f2.update_attitude(0.5, R, R_nom.T @ cov_W @ R_nom, frame="A")
    assert r1.accepted and r2.accepted
    np.testing.assert_allclose(f1.estimate().quat_WA, f2.estimate().quat_WA, atol=1e-14)
    np.testing.assert_allclose(f1.estimate().cov, f2.estimate().cov, atol=1e-15)


def test_pose_update_equals_attitude_then_position_when_uncorrelated():
    f1, f2 = _fresh(), _fresh()
    _feed(f1, 0.3), _feed(f2, 0.3)
    R_true, _, _, p, _ = TRUTH(0.3)
    R = R_true @ _rotvec_to_R(np.array([0.001, 0.002, -0.001]))
    pm = p + np.array([0.3, -0.2, 0.1])
    cov6 = np.diag([1e-6] * 3 + [0.25] * 3)
    assert f1.update_pose(0.3, R, pm, cov6).accepted
    assert f2.update_attitude(0.3, R, cov6[:3, :3]).accepted
    assert f2.update_position(0.3, pm, cov6[3:, 3:]).accepted
    np.testing.assert_allclose(f1.estimate().pos_W_m, f2.estimate().pos_W_m, atol=1e-4)
    assert np.linalg.norm(attitude_error_A(f1.estimate().R_WA, f2.estimate().R_WA)) < 1e-6


def test_height_update_and_filterpy_innovation():
    f = _fresh()
    _feed(f, 0.2)
    h_true = -TRUTH(0.2)[3][2]
    res = f.update_height(0.2, h_true + 1.0, 0.01)
    assert res.accepted and res.dof == 1
    np.testing.assert_allclose(res.innovation, [1.0], atol=1e-5)  # filter started on the truth
    np.testing.assert_allclose(f.kf.y, res.innovation)  # filterpy's innovation is kept
    np.testing.assert_allclose(f.kf.S, res.innovation_cov)
    assert np.isfinite(f.kf.log_likelihood)
    assert f.estimate().height_m > h_true + 0.5  # 2 m prior sigma vs 0.1 m: moves most of the way


def test_too_old_and_future_measurements():
    f = _fresh(max_delay_s=0.2)
    _feed(f, 1.0)
    res = f.update_position(0.5, TRUTH(0.5)[3], np.eye(3))
    assert not res.accepted and res.reason == "too_old"
    assert f.counts()["position"].too_old == 1
    assert f.update_position(0.85, TRUTH(0.85)[3], np.eye(3)).accepted  # within 0.2 s
    with pytest.raises(ValueError, match="ahead"):
        f.update_position(1.1, TRUTH(1.1)[3], np.eye(3))


def test_rejected_late_fix_leaves_current_state_untouched():
    f = _fresh()
    _feed(f, 0.5)
    before = f.estimate()
    R_bad = TRUTH(0.45)[0] @ _rotvec_to_R(np.array([0.0, 0.2, 0.0]))
    res = f.update_attitude(0.45, R_bad, 1e-6 * np.eye(3))
    assert not res.accepted and res.lag_steps == 6
    after = f.estimate()
    np.testing.assert_array_equal(before.quat_WA, after.quat_WA)
    np.testing.assert_array_equal(before.cov, after.cov)


def test_estimate_accessors_and_euler_sigma():
    f = _fresh()
    _feed(f, 0.25)
    e = f.estimate()
    R_true = TRUTH(0.25)[0]
    assert e.quat_WA.shape == (4,) and e.quat_WA[0] >= 0.0
    np.testing.assert_allclose(quat_to_R(e.quat_WA), e.R_WA, atol=1e-12)
    np.testing.assert_allclose(e.R_WA, R_true, atol=1e-4)
    for name in ("vel_W_mps", "pos_W_m", "gyro_bias_A_radps", "accel_bias_A_mps2", "rate_A_radps", "attitude_sigma_A_rad"):
        assert getattr(e, name).shape == (3,)
    np.testing.assert_allclose(e.rate_A_radps, TRUTH(0.25)[1], atol=1e-12)  # exact IMU, zero bias
    np.testing.assert_allclose(e.attitude_sigma_A_rad, np.sqrt(np.diag(e.cov)[0:3]))
    # Euler-angle sigma: J maps small body rotations to Euler-angle changes
    yaw, pitch, roll = 0.3, 0.2, -0.4
    R = euler_to_R(yaw, pitch, roll)
    d = np.array([1e-7, -2e-7, 3e-7])
    from landsim.frames import R_to_euler

    y2, p2, r2 = R_to_euler(R @ _rotvec_to_R(d))
    np.testing.assert_allclose(np.array([r2 - roll, p2 - pitch, y2 - yaw]), euler_jacobian(yaw, pitch, roll) @ d, atol=1e-12)


def test_reset_and_errors():
    f = _fresh()
    f.reset()
    assert not f.initialized
    with pytest.raises(RuntimeError):
        f.predict(ImuSample(0.1, np.zeros(3), np.zeros(3)))
    f = _fresh()
    with pytest.raises(ValueError):
        f.update_attitude(0.0, np.eye(3), np.eye(3), frame="C")
    with pytest.raises(ValueError):
        f.update_attitude(0.0, 2.0 * np.eye(3), np.eye(3))
    with pytest.raises(ValueError, match="positive definite"):
        f.update_position(0.0, np.zeros(3), -np.eye(3))
    with pytest.raises(ValueError):
        f.update_height(0.0, 10.0, 0.0)
    f.predict(ImuSample(0.0, np.zeros(3), np.zeros(3)))  # a sample at the initial time: stored only
    with pytest.raises(ValueError, match="second"):
        f.predict(ImuSample(0.0, np.zeros(3), np.zeros(3)))
    with pytest.raises(ValueError, match="gap"):
        f.predict(ImuSample(0.5, np.zeros(3), np.zeros(3)))
    with pytest.raises(ValueError):
        FilterConfig(gate_probability=1.0)
    with pytest.raises(ValueError, match="recovery_min_span_s"):
        FilterConfig(recovery_min_span_s=1.5)  # not shorter than the run's window (1.5 s)
    with pytest.raises(ValueError, match="recovery_step_s"):
        FilterConfig(recovery_step_s=2.0)
    with pytest.raises(ValueError, match="recovery_run_min"):
        FilterConfig(recovery_run_min=2)
    with pytest.raises(ValueError):
        initial_covariance(attitude_sigma_rad=0.0, velocity_sigma_mps=1, position_sigma_m=1, gyro_bias_sigma_radps=1, accel_bias_sigma_mps2=1)
    with pytest.raises(ValueError):
        f.initialize(t_s=0.0, R_WA=np.eye(3), quat_WA=np.array([1.0, 0, 0, 0]), vel_W_mps=np.zeros(3), pos_W_m=np.zeros(3), cov=np.eye(15))


def test_chi2_interval():
    lo, hi = chi2_interval(3)
    assert lo == pytest.approx(0.2158, abs=1e-3) and hi == pytest.approx(9.348, abs=1e-3)
    lo, hi = chi2_interval(3, n_samples=100)
    assert lo < 3.0 < hi and hi - lo < 1.0
    assert nees(np.array([1.0, 2.0]), np.diag([1.0, 4.0])) == pytest.approx(2.0)
    assert list(ERROR_STATE) == ["dtheta_A_rad", "dv_W_mps", "dp_W_m", "db_g_A_radps", "db_a_A_mps2"]


def test_late_accepted_then_late_rejected_keeps_the_accepted_one():
    """Roll back (accept), forward (reject), back again (reject): the accepted late update must survive."""
    ref, f = _fresh(), _fresh()
    _feed(ref, 0.5), _feed(f, 0.5)
    p = TRUTH(0.45)[3] + np.array([0.5, -0.3, 0.2])
    assert ref.update_position(0.45, p, 0.04 * np.eye(3)).accepted
    assert f.update_position(0.45, p, 0.04 * np.eye(3)).accepted
    R_bad = TRUTH(0.5)[0] @ _rotvec_to_R(np.array([0.0, 0.2, 0.0]))
    assert not f.update_attitude(0.5, R_bad, 1e-6 * np.eye(3)).accepted  # on time: rolls forward first
    assert not f.update_attitude(0.47, R_bad, 1e-6 * np.eye(3)).accepted  # late again
    a, b = f.estimate(), ref.estimate()
    np.testing.assert_array_equal(a.pos_W_m, b.pos_W_m)
    np.testing.assert_array_equal(a.cov, b.cov)
    # and more IMU after it stays identical
    _feed(f, 0.7), _feed(ref, 0.7)
    np.testing.assert_array_equal(f.estimate().quat_WA, ref.estimate().quat_WA)


def test_several_late_measurements_one_step():
    """Late fixes at different epochs, delivered together in any order, equal fusing them on time."""
    on_time, late = _fresh(), _fresh()
    truth = {t: TRUTH(t) for t in (0.40, 0.45)}
    fixes = [
        ("position", 0.40, truth[0.40][3] + np.array([0.3, 0.1, -0.2]), 0.25 * np.eye(3)),
        ("attitude", 0.40, truth[0.40][0] @ _rotvec_to_R(np.array([1e-3, -2e-3, 5e-4])), 1e-5 * np.eye(3)),
        ("velocity", 0.45, truth[0.45][4] + np.array([0.05, -0.05, 0.02]), 0.01 * np.eye(3)),
    ]

    def fuse(f, kind, t, z, cov):
        fn = {"position": f.update_position, "attitude": f.update_attitude, "velocity": f.update_velocity}[kind]
        assert fn(t, z, cov).accepted

    _feed(on_time, 0.40)
    fuse(on_time, *fixes[0]), fuse(on_time, *fixes[1])
    _feed(on_time, 0.45)
    fuse(on_time, *fixes[2])
    _feed(on_time, 0.55)
    _feed(late, 0.55)
    for fx in (fixes[2], fixes[0], fixes[1]):  # the later epoch first: roll back, forward, back
        fuse(late, *fx)
    a, b = late.estimate(), on_time.estimate()
    np.testing.assert_allclose(a.quat_WA, b.quat_WA, atol=1e-12)
    np.testing.assert_allclose(a.vel_W_mps, b.vel_W_mps, atol=1e-10)
    np.testing.assert_allclose(a.cov, b.cov, atol=1e-12)


def test_coriolis_term_of_the_earth_fixed_frame():
    """With the earth's rotation in W, level unaccelerated flight at 15 m/s
    east (specific force = -g, no rotation) bends the velocity by the
    Coriolis acceleration -2 omega x v, which the filter integrates; without
    it the velocity stays put."""
    from landsim.world.geodesy import EARTH_RATE_RADPS, earth_rate_W_radps
    from landsim.sensing.imu import ImuSample

    w_ie = earth_rate_W_radps(0.0, math.radians(90.0))  # equator, runway (W x) pointing east
    np.testing.assert_allclose(w_ie, [0.0, -EARTH_RATE_RADPS, 0.0], atol=1e-20)  # north is W -y
    v0 = np.array([15.0, 0.0, 0.0])
    out = {}
    for name, rate in (("earth", tuple(w_ie)), ("inertial", (0.0, 0.0, 0.0))):
        cfg = dataclasses.replace(FilterConfig(), gravity_mps2=9.78, earth_rate_W_radps=rate, imu_interval_means=True)
        f = NavFilter(cfg)
        f.initialize(t_s=0.0, R_WA=np.eye(3), vel_W_mps=v0, pos_W_m=np.zeros(3), cov=np.eye(15) * 1e-6)
        for k in range(121):
            f.predict(ImuSample(t_s=k / 120.0, gyro_A_radps=np.zeros(3), accel_A_mps2=np.array([0.0, 0.0, -9.78])))
        out[name] = f.estimate().vel_W_mps - v0
    expected = -2.0 * np.cross(w_ie, v0) * 1.0  # after 1 s: (0, 0, -0.00219) m/s, i.e. upwards
    np.testing.assert_allclose(out["earth"], expected, atol=1e-6)  # (+ 2nd order: v turns, 1.6e-7 m/s)
    assert abs(expected[2]) > 2e-3
    np.testing.assert_allclose(out["inertial"], 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="earth_rate_W_radps"):
        NavFilter(dataclasses.replace(FilterConfig(), earth_rate_W_radps=(0.0, float("nan"), 0.0)))
