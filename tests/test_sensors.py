"""Sensor models: noise statistics against the specs, biases, rates, latency, determinism."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from landsim.sensing.gnss import CEP_TO_SIGMA, UBLOX_NEO_M8N, Gnss
from landsim.sensing.imu import G0_MPS2, ICM_20602, MPU_6000, Imu, ImuSpec
from landsim.sensing.baro import MS5611, Baro
from landsim.sensing.delivery import DeliveryQueue
from landsim.rng import make_rng

HZ = 120
DEG = math.pi / 180.0
LEVEL_FORCE = np.array([0.0, 0.0, -G0_MPS2])  # at rest, level


def quiet(spec: ImuSpec, **keep) -> ImuSpec:
    """The spec with every error off except those named in ``keep`` (name=value)."""
    off = dict(
        gyro_noise_density_radps_per_sqrt_hz=0.0,
        gyro_bias_walk_radps_per_sqrt_s=0.0,
        gyro_turn_on_bias_sigma_radps=(0.0, 0.0, 0.0),
        gyro_scale_factor_sigma=0.0,
        accel_noise_density_mps2_per_sqrt_hz=0.0,
        accel_bias_walk_mps2_per_sqrt_s=0.0,
        accel_turn_on_bias_sigma_mps2=(0.0, 0.0, 0.0),
        accel_scale_factor_sigma=0.0,
    )
    off.update(keep)
    return dataclasses.replace(spec, **off)


def static_samples(imu: Imu, n: int, rate=np.zeros(3), force=LEVEL_FORCE):
    g = np.empty((n, 3))
    a = np.empty((n, 3))
    for k in range(n):
        s = imu.sample(t_s=k * imu.dt_s, rate_A_radps=rate, specific_force_A_mps2=force)
        g[k], a[k] = s.gyro_A_radps, s.accel_A_mps2
    return g, a


def allan_deviation(y: np.ndarray, fs: float, m: int) -> np.ndarray:
    """Overlapping Allan deviation at tau = m / fs of a rate series y (n, axes)."""
    theta = np.concatenate([np.zeros((1, y.shape[1])), np.cumsum(y, axis=0) / fs])
    tau = m / fs
    d = theta[2 * m :] - 2.0 * theta[m:-m] + theta[: -2 * m]
    return np.sqrt(np.sum(d * d, axis=0) / (2.0 * tau * tau * d.shape[0]))


# --------------------------------------------------------------------------
# IMU
# --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def white_noise_record():
    """5 minutes at 120 Hz of the ICM-20602 with only white noise, at rest."""
    spec = quiet(
        ICM_20602,
        gyro_noise_density_radps_per_sqrt_hz=ICM_20602.gyro_noise_density_radps_per_sqrt_hz,
        accel_noise_density_mps2_per_sqrt_hz=ICM_20602.accel_noise_density_mps2_per_sqrt_hz,
    )
    imu = Imu(spec, np.random.default_rng(1), rate_hz=HZ)
    return static_samples(imu, 300 * HZ)


def test_white_noise_variance_matches_density(white_noise_record):
    g, a = white_noise_record
    s = ICM_20602
    # per-sample sigma = N sqrt(f_s)
    np.testing.assert_allclose(g.std(axis=0), s.gyro_noise_density_radps_per_sqrt_hz * math.sqrt(HZ), rtol=0.03)
    np.testing.assert_allclose((a - LEVEL_FORCE).std(axis=0), s.accel_noise_density_mps2_per_sqrt_hz * math.sqrt(HZ), rtol=0.03)
    np.testing.assert_allclose(a.mean(axis=0), LEVEL_FORCE, atol=1e-3)


@pytest.mark.parametrize("tau_s, rtol", [(0.1, 0.05), (1.0, 0.08), (10.0, 0.3)])
def test_allan_deviation_of_white_noise(white_noise_record, tau_s, rtol):
    """Angle / velocity random walk: ADEV(tau) = N / sqrt(tau)."""
    g, a = white_noise_record
    m = int(round(tau_s * HZ))
    s = ICM_20602
    np.testing.assert_allclose(allan_deviation(g, HZ, m), s.gyro_noise_density_radps_per_sqrt_hz / math.sqrt(tau_s), rtol=rtol)
    np.testing.assert_allclose(allan_deviation(a - LEVEL_FORCE, HZ, m), s.accel_noise_density_mps2_per_sqrt_hz / math.sqrt(tau_s), rtol=rtol)


def test_bias_random_walk_growth():
    """Bias increments over Delta have variance K^2 Delta (white noise off)."""
    K_g, K_a = 1e-4, 1e-3
    spec = quiet(ICM_20602, gyro_bias_walk_radps_per_sqrt_s=K_g, accel_bias_walk_mps2_per_sqrt_s=K_a)
    imu = Imu(spec, np.random.default_rng(2), rate_hz=60)
    g, a = static_samples(imu, 400 * 60)
    for y, K in ((g, K_g), (a - LEVEL_FORCE, K_a)):
        for delta_s in (1.0, 4.0):
            m = int(delta_s * 60)
            inc = y[m::m] - y[:-m:m]  # non-overlapping increments
            var = np.mean(inc**2)
            assert var == pytest.approx(K * K * delta_s, rel=0.15)
    # ... and the walk starts at zero
    assert np.max(np.abs(g[0])) < 3 * K_g * math.sqrt(1 / 60)


@pytest.mark.parametrize("spec", [ICM_20602, MPU_6000], ids=lambda s: s.name)
def test_turn_on_bias_distribution(spec):
    rng = np.random.default_rng(3)
    imus = [Imu(spec, rng) for _ in range(3000)]
    bg = np.array([i.turn_on_bias_gyro_A_radps for i in imus])
    ba = np.array([i.turn_on_bias_accel_A_mps2 for i in imus])
    np.testing.assert_allclose(bg.std(axis=0), spec.gyro_turn_on_bias_sigma_radps, rtol=0.05)
    np.testing.assert_allclose(ba.std(axis=0), spec.accel_turn_on_bias_sigma_mps2, rtol=0.05)
    assert np.all(np.abs(bg.mean(axis=0)) < 4 * np.asarray(spec.gyro_turn_on_bias_sigma_radps) / math.sqrt(3000))
    sf = np.array([i.scale_factor_gyro for i in imus])
    np.testing.assert_allclose(sf.std(axis=0), spec.gyro_scale_factor_sigma, rtol=0.05)


def test_datasheet_figures():
    """The presets carry the datasheet numbers (3-sigma tolerances)."""
    assert ICM_20602.gyro_noise_density_radps_per_sqrt_hz == pytest.approx(0.004 * DEG)
    assert ICM_20602.accel_noise_density_mps2_per_sqrt_hz == pytest.approx(100e-6 * G0_MPS2)
    assert 3 * ICM_20602.gyro_turn_on_bias_sigma_radps[0] == pytest.approx(1.0 * DEG)
    assert MPU_6000.gyro_noise_density_radps_per_sqrt_hz == pytest.approx(0.005 * DEG)
    assert MPU_6000.accel_noise_density_mps2_per_sqrt_hz == pytest.approx(400e-6 * G0_MPS2)
    assert 3 * MPU_6000.gyro_turn_on_bias_sigma_radps[0] == pytest.approx(20.0 * DEG)
    assert 3 * np.array(MPU_6000.accel_turn_on_bias_sigma_mps2) == pytest.approx(np.array([0.05, 0.05, 0.08]) * G0_MPS2)
    assert UBLOX_NEO_M8N.pos_white_sigma_h_m == pytest.approx(2.5 / 1.1774, rel=1e-3)
    assert CEP_TO_SIGMA == pytest.approx(1.0 / 1.1774, rel=1e-4)


def test_scale_factor_bias_and_saturation():
    spec = quiet(MPU_6000, gyro_turn_on_bias_sigma_radps=(0.01, 0.01, 0.01), gyro_scale_factor_sigma=0.02, accel_scale_factor_sigma=0.02)
    imu = Imu(spec, np.random.default_rng(4))
    w = np.array([0.5, -1.0, 0.2])
    s = imu.sample(t_s=0.0, rate_A_radps=w, specific_force_A_mps2=LEVEL_FORCE)
    np.testing.assert_allclose(s.gyro_A_radps, imu.scale_factor_gyro * w + imu.turn_on_bias_gyro_A_radps, rtol=1e-12)
    np.testing.assert_allclose(s.accel_A_mps2, imu.scale_factor_accel * LEVEL_FORCE, rtol=1e-12)
    big = imu.sample(t_s=imu.dt_s, rate_A_radps=np.array([100.0, -100.0, 0.0]), specific_force_A_mps2=np.array([0.0, 0.0, -300.0]))
    assert big.gyro_A_radps[0] == spec.gyro_range_radps and big.gyro_A_radps[1] == -spec.gyro_range_radps
    assert big.accel_A_mps2[2] == -spec.accel_range_mps2


def test_bias_step_injection():
    imu = Imu(quiet(ICM_20602), np.random.default_rng(5))
    imu.add_bias_step(gyro_A_radps=(0.01, 0.0, 0.0), accel_A_mps2=(0.0, 0.1, 0.0))
    s = imu.sample(t_s=0.0, rate_A_radps=np.zeros(3), specific_force_A_mps2=LEVEL_FORCE)
    np.testing.assert_allclose(s.gyro_A_radps, [0.01, 0.0, 0.0])
    np.testing.assert_allclose(s.accel_A_mps2, LEVEL_FORCE + [0.0, 0.1, 0.0])
    np.testing.assert_allclose(imu.gyro_bias_A_radps, [0.01, 0.0, 0.0])


def test_imu_determinism_and_stream_alignment():
    a = static_samples(Imu(ICM_20602, make_rng(42, "imu")), 50)
    b = static_samples(Imu(ICM_20602, make_rng(42, "imu")), 50)
    c = static_samples(Imu(ICM_20602, make_rng(43, "imu")), 50)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])
    # Switching an effect off draws the same variates: the noise stays aligned.
    spec_nosf = dataclasses.replace(ICM_20602, gyro_scale_factor_sigma=0.0)
    w = np.array([0.1, 0.2, 0.3])
    d = static_samples(Imu(ICM_20602, make_rng(42, "imu")), 20, rate=w)[0]
    e_imu = Imu(spec_nosf, make_rng(42, "imu"))
    sf = Imu(ICM_20602, make_rng(42, "imu")).scale_factor_gyro
    e = static_samples(e_imu, 20, rate=w)[0]
    np.testing.assert_allclose(d - e, np.broadcast_to((sf - 1.0) * w, d.shape), atol=1e-15)


def test_imu_rate_and_measure():
    imu = Imu(ICM_20602, np.random.default_rng(6), rate_hz=40)
    due = [imu.due(k / HZ) for k in range(12)]
    assert due == [k % 3 == 0 for k in range(12)]
    truth = SimpleNamespace(t_s=0.025, rate_A_radps=np.zeros(3), specific_force_A_mps2=LEVEL_FORCE)
    s = imu.measure(truth)
    assert s is not None and s.t_s == 0.025
    assert imu.measure(SimpleNamespace(t_s=1 / HZ, rate_A_radps=np.zeros(3), specific_force_A_mps2=LEVEL_FORCE)) is None
    with pytest.raises(ValueError):
        s.gyro_A_radps[0] = 1.0  # read-only


def test_imu_validation():
    with pytest.raises(ValueError, match="divide"):
        Imu(ICM_20602, np.random.default_rng(0), rate_hz=7)
    with pytest.raises(ValueError, match="Generator"):
        Imu(ICM_20602, np.random.RandomState(0))
    with pytest.raises(ValueError):
        dataclasses.replace(ICM_20602, gyro_noise_density_radps_per_sqrt_hz=-1.0)
    with pytest.raises(ValueError):
        dataclasses.replace(ICM_20602, accel_turn_on_bias_sigma_mps2=(0.1, 0.1))
    imu = Imu(ICM_20602, np.random.default_rng(0))
    with pytest.raises(ValueError):
        imu.sample(t_s=0.0, rate_A_radps=np.zeros(2), specific_force_A_mps2=LEVEL_FORCE)


# --------------------------------------------------------------------------
# GNSS
# --------------------------------------------------------------------------
def test_gnss_noise_rate_latency():
    gps = Gnss(UBLOX_NEO_M8N, make_rng(1, "gnss"))
    assert [gps.due(k / HZ) for k in range(49)].count(True) == 3  # 5 Hz: steps 0, 24, 48
    p, v = np.array([-300.0, 2.0, -26.0]), np.array([14.0, 0.1, 1.2])
    fixes = [gps.sample(t_s=k / 5, pos_W_m=p, vel_W_mps=v) for k in range(6000)]
    assert fixes[3].t_s == pytest.approx(0.6) and fixes[3].t_delivered_s == pytest.approx(0.7)
    dp = np.array([f.pos_W_m for f in fixes]) - p
    dv = np.array([f.vel_W_mps for f in fixes]) - v
    s = UBLOX_NEO_M8N
    np.testing.assert_allclose(dp.std(axis=0), [s.pos_white_sigma_h_m] * 2 + [s.pos_white_sigma_v_m], rtol=0.04)
    np.testing.assert_allclose(dv.std(axis=0), [s.vel_sigma_h_mps] * 2 + [s.vel_sigma_v_mps], rtol=0.04)
    # 50 % of horizontal errors inside the CEP radius
    assert np.mean(np.hypot(dp[:, 0], dp[:, 1]) < 2.5) == pytest.approx(0.5, abs=0.03)
    np.testing.assert_allclose(np.sqrt(np.diag(fixes[0].pos_cov_W_m2)), s.pos_sigma_W_m)


def test_gnss_gauss_markov_error():
    spec = dataclasses.replace(UBLOX_NEO_M8N, pos_white_sigma_h_m=0.0, pos_white_sigma_v_m=0.0, pos_markov_sigma_h_m=2.0, pos_markov_sigma_v_m=3.0, pos_markov_tau_s=20.0)
    e = []
    for seed in range(40):
        gps = Gnss(spec, np.random.default_rng(seed))
        e.append([gps.sample(t_s=k / 5, pos_W_m=np.zeros(3), vel_W_mps=np.zeros(3)).pos_W_m for k in range(500)])
    e = np.array(e)  # (runs, fixes, 3)
    np.testing.assert_allclose(e.reshape(-1, 3).std(axis=0), [2.0, 2.0, 3.0], rtol=0.1)  # stationary from the start
    np.testing.assert_allclose(e[:, 0].std(axis=0), [2.0, 2.0, 3.0], rtol=0.35)
    x0, x1 = e[:, :-1].reshape(-1, 3), e[:, 1:].reshape(-1, 3)
    rho = np.sum(x0 * x1, axis=0) / np.sum(x0 * x0, axis=0)
    np.testing.assert_allclose(rho, math.exp(-0.2 / 20.0), atol=0.01)


# --------------------------------------------------------------------------
# Baro
# --------------------------------------------------------------------------
def test_baro_noise_bias_and_walk():
    # noise: differences of consecutive samples remove the slow bias
    baro = Baro(dataclasses.replace(MS5611, bias_walk_m_per_sqrt_s=0.0), np.random.default_rng(7))
    h = np.array([baro.sample(t_s=k / 20, height_m=30.0).height_m for k in range(5000)])
    assert np.std(h) == pytest.approx(MS5611.noise_sigma_m, rel=0.05)
    assert np.mean(h) - 30.0 == pytest.approx(baro.bias_m, abs=0.01)
    b0 = np.array([Baro(MS5611, np.random.default_rng(s)).bias_m for s in range(2000)])
    assert b0.std() == pytest.approx(MS5611.bias_turn_on_sigma_m, rel=0.06)
    walk = Baro(dataclasses.replace(MS5611, noise_sigma_m=0.0, bias_turn_on_sigma_m=0.0), np.random.default_rng(8))
    y = np.array([walk.sample(t_s=k / 20, height_m=0.0).height_m for k in range(20 * 2000)])
    inc = y[20::20] - y[:-20:20]
    assert np.mean(inc**2) == pytest.approx(MS5611.bias_walk_m_per_sqrt_s**2 * 1.0, rel=0.1)
    m = baro.sample(t_s=1.0, height_m=10.0)
    assert m.t_delivered_s == pytest.approx(1.0 + MS5611.latency_s) and m.noise_var_m2 == pytest.approx(0.01)
    assert baro.measure(SimpleNamespace(t_s=1 / HZ, pos_W_m=np.array([0.0, 0.0, -10.0]))) is None
    assert baro.measure(SimpleNamespace(t_s=6 / HZ, pos_W_m=np.array([0.0, 0.0, -10.0]))).height_m == pytest.approx(10.0, abs=3.0)


# --------------------------------------------------------------------------
# Delivery
# --------------------------------------------------------------------------
def test_delivery_queue():
    q: DeliveryQueue = DeliveryQueue()
    items = [SimpleNamespace(name=n, t_delivered_s=t) for n, t in (("a", 0.3), ("b", 0.1), ("c", 0.1), ("d", 0.2))]
    for it in items:
        q.push(it)
    assert [i.name for i in q.pop_due(0.1)] == ["b", "c"]
    assert q.pop_due(0.15) == []
    assert [i.name for i in q.pop_due(0.1 + 0.1 + 0.1)] == ["d", "a"]  # 0.30000000000000004 >= 0.3
    assert len(q) == 0
    with pytest.raises(ValueError):
        q.push(SimpleNamespace(t_delivered_s=math.nan))
