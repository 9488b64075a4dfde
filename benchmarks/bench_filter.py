"""Wall time of the navigation filter (landsim.nav.filter.NavFilter) alone.

Reports the time per ``predict`` at 120 Hz, per vision attitude update (on
time, and 0.1 s late, which includes re-propagating 12 IMU epochs), per GNSS
position + velocity pair, and the simulated seconds per wall second of the
filter over a full schedule: IMU 120 Hz, vision attitude + position 20 Hz,
GNSS 5 Hz, baro 20 Hz. Sensor samples are generated beforehand (not timed).
Single-threaded BLAS.

    python benchmarks/bench_filter.py [--seconds 60] [--repeats 5]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import copy  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from landsim.nav.filter import FilterConfig, NavFilter, initial_covariance  # noqa: E402
from landsim.frames import euler_to_R  # noqa: E402
from landsim.sensing.imu import ICM_20602, Imu  # noqa: E402
from landsim.sensing.baro import MS5611, Baro
from landsim.sensing.gnss import UBLOX_NEO_M9N, Gnss

HZ = 120
G_W = np.array([0.0, 0.0, 9.80665])
VEL_W = np.array([14.0 * math.cos(math.radians(5.0)), 0.0, 14.0 * math.sin(math.radians(5.0))])
VISION_SIGMA_RAD = math.radians(0.1)


def truth(t: float):
    """Straight descent at 14 m/s with a 5 deg, 9 s roll oscillation (exact rates and specific force)."""
    w = 2.0 * math.pi / 9.0
    roll, droll = math.radians(5.0) * math.sin(w * t), math.radians(5.0) * w * math.cos(w * t)
    R = euler_to_R(0.0, 0.03, roll)
    omega = np.array([droll, 0.0, 0.0])  # pitch and yaw constant: omega_A = (droll, 0, 0)
    pos = np.array([-420.0, 0.0, -36.7]) + VEL_W * t
    return R, omega, R.T @ (-G_W), pos


def make_schedule(seconds: float, seed: int = 0):
    """Per IMU step: (imu sample, [vision fixes delivered], [gnss fixes delivered], [baro delivered])."""
    rng = np.random.default_rng(seed)
    imu = Imu(ICM_20602, np.random.default_rng([seed, 1]))
    gps = Gnss(UBLOX_NEO_M9N, np.random.default_rng([seed, 2]))
    baro = Baro(MS5611, np.random.default_rng([seed, 3]))
    n = int(round(seconds * HZ))
    steps = []
    pending_vis: dict[int, list] = {}
    pending_gps: dict[int, list] = {}
    for k in range(n + 1):
        t = k / HZ
        R, omega, f_A, p = truth(t)
        s = imu.sample(t_s=t, rate_A_radps=omega, specific_force_A_mps2=f_A)
        if k % 6 == 0:
            e = VISION_SIGMA_RAD * rng.standard_normal(3)
            c, sn = math.cos(np.linalg.norm(e)), math.sin(np.linalg.norm(e))
            K = np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]]) / max(np.linalg.norm(e), 1e-15)
            R_meas = R @ (np.eye(3) - sn * K + (1 - c) * K @ K)  # R Exp(-e)
            pending_vis.setdefault(k + 12, []).append((t, R_meas, p + 0.5 * rng.standard_normal(3)))  # 0.1 s late
        if gps.due(t):
            pending_gps.setdefault(k + 12, []).append(gps.sample(t_s=t, pos_W_m=p, vel_W_mps=VEL_W))
        b = baro.sample(t_s=t, height_m=-p[2]) if baro.due(t) else None
        steps.append((s, pending_vis.pop(k, []), pending_gps.pop(k, []), [b] if b is not None else []))
    return steps


def new_filter() -> NavFilter:
    f = NavFilter(FilterConfig.from_imu(ICM_20602, imu_rate_hz=HZ))
    R, _, _, p = truth(0.0)
    P0 = initial_covariance(
        attitude_sigma_rad=0.01, velocity_sigma_mps=0.5, position_sigma_m=3.0,
        gyro_bias_sigma_radps=np.asarray(ICM_20602.gyro_turn_on_bias_sigma_radps),
        accel_bias_sigma_mps2=np.asarray(ICM_20602.accel_turn_on_bias_sigma_mps2),
    )
    f.initialize(t_s=0.0, R_WA=R, vel_W_mps=VEL_W, pos_W_m=p, cov=P0)
    return f


def run_schedule(f: NavFilter, steps, *, vision=True, gnss=True, baro=True):
    eye3 = np.eye(3)
    cov_att = VISION_SIGMA_RAD**2 * eye3
    cov_pos = 0.25 * eye3
    for s, vis, gps, bar in steps:
        f.predict(s)
        if vision:
            for t, R_meas, p_meas in vis:
                f.update_attitude(t, R_meas, cov_att)
                f.update_position(t, p_meas, cov_pos)
        if gnss:
            for g in gps:
                f.update_position(g.t_s, g.pos_W_m, g.pos_cov_W_m2)
                f.update_velocity(g.t_s, g.vel_W_mps, g.vel_cov_W_m2ps2)
        if baro:
            for b in bar:
                f.update_height(b.t_s, b.height_m, b.noise_var_m2 + MS5611.bias_turn_on_sigma_m**2)


def per_call_us(fn, n_calls: int, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) / n_calls * 1e6)
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per repeat")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    steps = make_schedule(args.seconds)
    n_steps = len(steps) - 1

    # predict alone
    def predict_only():
        f = new_filter()
        for s, *_ in steps:
            f.predict(s)

    t_predict = per_call_us(predict_only, n_steps, args.repeats)

    # single updates, each on its own copy of a filter warmed up on 10 s of the full schedule
    warm = new_filter()
    run_schedule(warm, steps[: 10 * HZ + 1])
    t_now = warm.t_s
    R_now, _, _, p_now = truth(t_now)
    R_late = truth(t_now - 0.1)[0]
    cov = VISION_SIGMA_RAD**2 * np.eye(3)
    n_upd = 100

    def timed(call) -> float:
        times = []
        for _ in range(args.repeats):
            filters = [copy.deepcopy(warm) for _ in range(n_upd)]
            t0 = time.perf_counter()
            for f_ in filters:
                call(f_)
            times.append((time.perf_counter() - t0) / n_upd * 1e6)
        return statistics.median(times)

    t_vis_now = timed(lambda f_: f_.update_attitude(t_now, R_now, cov))
    t_vis_late = timed(lambda f_: f_.update_attitude(t_now - 0.1, R_late, cov))  # re-propagation deferred
    # ... and with the re-propagation to the newest epoch, which estimate() (or the next predict) triggers
    t_vis_late_full = timed(lambda f_: (f_.update_attitude(t_now - 0.1, R_late, cov), f_.estimate()))
    t_gnss = timed(lambda f_: (f_.update_position(t_now, p_now, 4.0 * np.eye(3)), f_.update_velocity(t_now, VEL_W, 0.01 * np.eye(3))))
    t_est = timed(lambda f_: f_.estimate())

    # full schedules
    def full(**kw):
        def go():
            run_schedule(new_filter(), steps, **kw)

        return go

    wall_full = per_call_us(full(), 1, args.repeats) * 1e-6
    wall_imu = t_predict * n_steps * 1e-6

    f = new_filter()
    run_schedule(f, steps)
    c = f.counts()
    print(f"filter alone, {args.seconds:g} s simulated, median of {args.repeats}, single thread")
    print(f"  predict (120 Hz)                          {t_predict:8.1f} us")
    print(f"  vision attitude update, on time           {t_vis_now:8.1f} us")
    print(f"  vision attitude update, 0.1 s late        {t_vis_late:8.1f} us   (roll back to the fix's epoch and update)")
    print(f"    ... plus re-propagating 12 epochs       {t_vis_late_full - t_est:8.1f} us   (done once for all the late fixes of a step)")
    print(f"  GNSS position + velocity update, on time  {t_gnss:8.1f} us")
    print(f"  estimate()                                {t_est:8.1f} us")
    print(f"  predict only:        {args.seconds / wall_imu:8.1f} simulated s per wall s")
    print(
        f"  full schedule:       {args.seconds / wall_full:8.1f} simulated s per wall s "
        "(IMU 120 Hz; vision att + pos 20 Hz, GNSS pos + vel 5 Hz, both 0.1 s late; baro 20 Hz)"
    )
    print("  gate counts (full schedule): " + ", ".join(f"{k} {v.accepted}/{v.rejected}" for k, v in c.items() if v.accepted or v.rejected))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
