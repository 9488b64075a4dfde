"""The bias-jump test behind the filter's gate recovery (landsim.nav.recovery),
on synthetic innovations: ramps are recovered with their slope and onset,
steps and bursts are not, a disagreeing newest member is refused."""

import math

import numpy as np
import pytest

from landsim.nav.recovery import fit_bias_jump, signature

DEG = math.pi / 180.0
SIGMA = 0.005 * DEG  # a vision fix's attitude noise, ideal camera
BOUNDS = (20 * DEG,) * 3 + (5.0,) * 3  # gyro 20 deg/s, accelerometer 5 m/s^2 (the filter's defaults)


def _run(values, sigma=SIGMA, t0=20.0, dt=0.05, seed=0):
    """Times, innovations (+ white noise of sigma) and covariances of a run."""
    rng = np.random.default_rng(seed)
    t = t0 + dt * np.arange(len(values))
    z = np.asarray(values, dtype=float) + sigma * rng.standard_normal((len(values), 3))
    S = np.tile((sigma**2) * np.eye(3), (len(values), 1, 1))
    return t, z, S


def test_a_gyro_jump_ramp_is_recovered_with_its_rate_and_onset():
    s = np.array([0.5, -0.3, 0.2]) * DEG  # attitude error rate, rad/s
    onset = 19.93  # before the first rejected fix (20.0), after the last accepted one (19.9)
    t = 20.0 + 0.05 * np.arange(8)
    t, z, S = _run([(tk - onset) * s for tk in t])
    fit = fit_bias_jump("attitude", t, z, S, t_from=19.9, probability=0.9999, max_params=BOUNDS)
    assert fit is not None and fit.used == tuple(range(8))
    np.testing.assert_allclose(fit.params[:3], s, atol=0.02 * DEG)  # within 4 % of 0.5 deg/s
    np.testing.assert_allclose(fit.params[3:], 0.0, atol=1e-9)  # attitude fixes say nothing of the accelerometer
    assert abs(fit.onset_s - onset) < 0.01
    assert fit.dof == 3 * 8 - 3 - 1  # the three rates the fixes determine, and the onset


def test_a_step_is_not_a_jump_of_the_bias():
    """A burst of identical wrong fixes (10 deg) or a 0.1 deg offset: constant, not growing from zero."""
    for offset_deg in (10.0, 0.1):
        t, z, S = _run([np.array([offset_deg * DEG, 0.0, 0.0])] * 10)
        assert fit_bias_jump("attitude", t, z, S, t_from=19.95, probability=0.9999, max_params=BOUNDS) is None


def test_a_step_long_after_the_last_agreement_is_not_taken_for_a_slow_ramp():
    """After 3 s without fixes a constant 10 deg offset would need a ramp that starts 3 s back:
    over a 0.5 s run it misses the constant by ~1 deg, hundreds of sigmas."""
    t, z, S = _run([np.array([10 * DEG, 0.0, 0.0])] * 10, t0=23.0)
    assert fit_bias_jump("attitude", t, z, S, t_from=20.0, probability=0.9999, max_params=BOUNDS) is None


def test_an_outlier_inside_the_run_is_dropped_and_a_disagreeing_newest_refused():
    s = np.array([1.0, 0.0, 0.0]) * DEG
    t = 20.0 + 0.05 * np.arange(9)
    vals = [(tk - 19.95) * s for tk in t]
    vals[4] = vals[4] + np.array([0.0, 10 * DEG, 0.0])  # a wrong fix among them
    tt, z, S = _run(vals)
    fit = fit_bias_jump("attitude", tt, z, S, t_from=19.95, probability=0.9999, max_params=BOUNDS)
    assert fit is not None and 4 not in fit.used and len(fit.used) == 8
    vals[4] = (t[4] - 19.95) * s
    vals[-1] = vals[-1] + np.array([0.0, 10 * DEG, 0.0])  # the newest is the wrong one
    tt, z, S = _run(vals)
    assert fit_bias_jump("attitude", tt, z, S, t_from=19.95, probability=0.9999, max_params=BOUNDS) is None


def test_an_implausible_rate_is_the_sensors_fault():
    """A consistent ramp of 60 deg/s (beyond the 20 deg/s bound) is not taken for a bias jump."""
    s = np.array([60.0, 0.0, 0.0]) * DEG
    t = 20.0 + 0.05 * np.arange(8)
    tt, z, S = _run([(tk - 19.99) * s for tk in t])
    assert fit_bias_jump("attitude", tt, z, S, t_from=19.95, probability=0.9999, max_params=BOUNDS) is None
    fit = fit_bias_jump("attitude", tt, z, S, t_from=19.95, probability=0.9999, max_params=(90 * DEG,) * 3 + (5.0,) * 3)
    assert fit is not None  # the same run under a looser bound


def test_a_pose_run_recovers_an_accelerometer_jump_from_the_position_parabola():
    """Vision poses after an accelerometer jump: attitude flat, position growing as c tau^2 / 2."""
    rng = np.random.default_rng(3)
    c = np.array([0.4, -0.5, 0.3])  # m/s^2, velocity error rate in W
    onset, n = 19.97, 10
    t = 20.0 + 0.05 * np.arange(n)
    sig = np.array([SIGMA] * 3 + [0.01, 0.003, 0.005])  # position: 1 cm along, 3-5 mm across / down
    z = np.array([np.concatenate([np.zeros(3), 0.5 * (tk - onset) ** 2 * c]) for tk in t]) + sig * rng.standard_normal((n, 6))
    S = np.tile(np.diag(sig**2), (n, 1, 1))
    f_A = np.array([0.0, 0.0, -9.78])
    fit = fit_bias_jump("pose", t, z, S, t_from=19.0, probability=0.9999, max_params=BOUNDS,
                        R_WA=np.eye(3), f_A=f_A)
    assert fit is not None
    sd = np.sqrt(np.diag(fit.cov))
    assert np.all(sd[3:] < 0.15) and np.all(np.abs(fit.params[3:] - c) <= 3.0 * sd[3:])  # c within its 3 sigma
    assert np.all(np.abs(fit.params[:3]) <= 3.0 * sd[:3])  # no gyro jump


def test_signatures_hold_the_tilts_effect_on_velocity_and_position():
    """-R [f]x s tau^2 / 2 and tau^3 / 6: a roll-rate error under gravity moves the velocity and the position sideways."""
    f = np.array([0.0, 0.0, -9.78])
    s_roll = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])  # 0.01 rad/s about x, no accelerometer jump
    # [f]x s = (0,0,-g) x (0.01,0,0) = (0, -0.0978, 0) -> -[f]x s = +0.0978 in y
    dp = signature("pose", 0.5, np.eye(3), f)[3:6] @ s_roll
    assert dp == pytest.approx([0.0, 9.78 * 0.01 * 0.125 / 6.0, 0.0])
    dv = signature("velocity", 0.5, np.eye(3), f) @ s_roll
    assert dv == pytest.approx([0.0, 9.78 * 0.01 * 0.25 / 2.0, 0.0])
    with pytest.raises(ValueError, match="no bias-jump signature"):
        signature("height", 1.0)
