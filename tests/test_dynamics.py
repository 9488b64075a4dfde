"""The dynamics boundary: SI units, W frame, touchdown and crash detection, on real JSBSim."""

import math

import numpy as np
import pytest

from landsim.world.dynamics import Controls, Dynamics, InitialCondition, PROPS, FT
from landsim.world.wind import TurbulenceConfig


def _dyn(heading_deg=90.0):
    return Dynamics(runway_heading_rad=math.radians(heading_deg))


def _ic(x=-200.0, y=5.0, h=20.0, yaw=0.0, v=15.0, gamma_deg=0.0):
    return InitialCondition(pos_W_m=np.array([x, y, -h]), yaw_rad=yaw, airspeed_mps=v, flight_path_rad=math.radians(gamma_deg))


def test_properties_are_declared_once_with_units():
    assert all(p.unit for p in PROPS.values())
    ft_props = [p for p in PROPS.values() if p.unit == "ft" or p.unit == "ft/s"]
    assert ft_props and all(p.to_si == pytest.approx(FT) for p in ft_props)


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 237.0])
def test_initial_state_is_where_we_put_it_in_W(heading_deg):
    dyn = _dyn(heading_deg)
    s = dyn.reset(_ic(yaw=math.radians(10)), wind_W_mps=np.zeros(3), turbulence=TurbulenceConfig())
    np.testing.assert_allclose(s.pos_W_m, [-200.0, 5.0, -20.0], atol=1e-3)
    assert s.yaw_rad == pytest.approx(math.radians(10), abs=1e-6)
    assert s.airspeed_mps == pytest.approx(15.0, rel=1e-3)
    # level flight: ground velocity along the heading, 15 m/s
    np.testing.assert_allclose(s.vel_W_mps[:2], 15.0 * np.array([math.cos(math.radians(10)), math.sin(math.radians(10))]), atol=0.05)


def test_motion_in_W_matches_velocity():
    dyn = _dyn(45.0)
    s0 = dyn.reset(_ic(), wind_W_mps=np.zeros(3), turbulence=TurbulenceConfig())
    trim = dyn.trim_controls()
    xs, vs = [s0.pos_W_m], [s0.vel_W_mps]
    for _ in range(240):
        s = dyn.step(trim)
        xs.append(s.pos_W_m)
        vs.append(s.vel_W_mps)
    xs, vs = np.array(xs), np.array(vs)
    integrated = xs[0] + np.cumsum((vs[1:] + vs[:-1]) / 2, axis=0) / 120.0
    np.testing.assert_allclose(xs[-1], integrated[-1], atol=0.02)  # 2 s of flight, within 2 cm


def test_wind_in_W_frame():
    dyn = _dyn(90.0)
    wind = np.array([-3.0, 4.0, 0.0])  # headwind 3 m/s, and 4 m/s blowing to the right
    s = dyn.reset(_ic(), wind_W_mps=wind, turbulence=TurbulenceConfig())
    np.testing.assert_allclose(s.wind_W_mps, wind, atol=1e-6)
    # ground speed = air velocity + wind
    assert s.vel_W_mps[0] == pytest.approx(15.0 * math.cos(s.beta_rad) - 3.0, abs=0.3)


def test_specific_force_in_level_flight_is_minus_g_on_body_z():
    dyn = _dyn()
    s = dyn.reset(_ic(), wind_W_mps=np.zeros(3), turbulence=TurbulenceConfig())
    trim = dyn.trim_controls()
    for _ in range(60):
        s = dyn.step(trim)
    g_body_z = -9.80665 * math.cos(s.pitch_rad) * math.cos(s.roll_rad)
    assert s.specific_force_A_mps2[2] == pytest.approx(g_body_z, abs=0.3)


def test_nose_dive_is_a_structure_contact():
    dyn = _dyn()
    dyn.reset(_ic(h=8.0, gamma_deg=0.0), wind_W_mps=np.zeros(3), turbulence=TurbulenceConfig())
    dive = Controls(elevator=1.0, throttle=1.0)
    hit = False
    for _ in range(600):
        s = dyn.step(dive)
        if s.structure_contact:
            hit = True
            break
    assert hit, "a full nose-down dive from 8 m must put a non-gear part on the ground"


def test_touchdown_records_sink_rate_and_speed_at_first_contact():
    dyn = _dyn()
    dyn.reset(_ic(h=3.0, gamma_deg=-4.0), wind_W_mps=np.zeros(3), turbulence=TurbulenceConfig())
    trim = dyn.trim_controls()
    prev = dyn.state
    for _ in range(600):
        s = dyn.step(trim)
        if dyn.touchdown is not None:
            break
        prev = s
    td = dyn.touchdown
    assert td is not None
    assert td.sink_rate_mps == pytest.approx(prev.vel_W_mps[2], abs=1e-9)
    assert 0.5 < td.sink_rate_mps < 2.0  # ~15 m/s on a 4 deg path: ~1 m/s
    assert td.groundspeed_mps == pytest.approx(15.0, abs=1.5)
    assert len(td.gear_units) >= 1


def test_controls_are_clipped_and_nan_rejected():
    dyn = _dyn()
    dyn.reset(_ic(), wind_W_mps=np.zeros(3), turbulence=TurbulenceConfig())
    dyn.step(Controls(elevator=5.0, aileron=-3.0, throttle=2.0))
    assert dyn.fdm["fcs/elevator-cmd-norm"] == 1.0
    assert dyn.fdm["fcs/aileron-cmd-norm"] == -1.0
    assert dyn.fdm["fcs/throttle-cmd-norm[0]"] == 1.0
    with pytest.raises(ValueError, match="finite"):
        dyn.step(Controls(elevator=float("nan")))


def test_inertial_samples_every_physics_step_match_the_state():
    dyn = _dyn()
    dyn.reset(_ic(), wind_W_mps=np.zeros(3), turbulence=TurbulenceConfig())
    samples = []
    s = dyn.step(Controls(elevator=-0.3, aileron=0.2, throttle=0.5), steps=3, inertial=samples)
    assert len(samples) == 3
    assert samples[-1][0] == pytest.approx(s.t_s)
    np.testing.assert_allclose(np.diff([a[0] for a in samples]), 1 / 120, atol=1e-8)
    np.testing.assert_allclose(samples[-1][1:4], s.rate_A_radps, rtol=1e-12)
    np.testing.assert_allclose(samples[-1][4:7], s.specific_force_A_mps2, rtol=1e-12)
