"""The shared control laws (landsim.control.laws): the glide-path reference
the env observes, the inner loops the baseline and the env's attitude mode
share, and that the env's interface and the baseline use the same ones."""

from __future__ import annotations

import math

import numpy as np
import pytest

from landsim.control.baseline import MAIN_GEAR_A_M, BaselineAutopilot
from landsim.control.laws import AutopilotGains, GlidePathReference, InnerLoops, wheel_height_m
from landsim.envs.interface import OBSERVATION_VERSION, ApproachInterface
from landsim.scenario import load_scenario
from landsim.state import NavState


def test_glide_path_reference_is_pinned_to_the_observation_version():
    # The env observes h - h_ref(x). These values are what observation version 0
    # means; if the reference or its default gains change, bump
    # OBSERVATION_VERSION and update them.
    assert OBSERVATION_VERSION == 0
    ref = GlidePathReference(AutopilotGains(), glide_path_deg=5.0)
    # (values of the baseline's h_ref before it moved to landsim.control.laws)
    assert ref.x_flare == pytest.approx(-14.990901, abs=1e-6)
    expected = {-400.0: (34.628727, -0.087489), -100.0: (8.382128, -0.087489), -20.0: (1.383035, -0.087489),
                0.0: (0.054750, -0.038042), 1.5: (0.0, -0.035)}
    for x, (h, slope) in expected.items():
        got = ref(x)
        assert got[0] == pytest.approx(h, abs=1e-6), x
        assert got[1] == pytest.approx(slope, abs=1e-6), x


def test_glide_path_reference_joins_the_glide_path_smoothly_and_meets_the_ground():
    for gp in (3.0, 5.0, 8.0):
        ref = GlidePathReference(AutopilotGains(), glide_path_deg=gp)
        xf = ref.x_flare
        before, after = ref(xf - 1e-9), ref(xf)
        assert before[0] == pytest.approx(after[0], abs=1e-7) and before[1] == pytest.approx(after[1], rel=1e-6)
        assert before[1] == pytest.approx(-math.tan(math.radians(gp)))
        h_td, slope_td = ref(AutopilotGains().touchdown_x_m)
        assert h_td == pytest.approx(0.0, abs=1e-12) and slope_td == pytest.approx(-AutopilotGains().final_slope)


def test_wheel_height_from_attitude():
    gx, _, gz = MAIN_GEAR_A_M
    assert wheel_height_m(10.0, 0.0, 0.0, MAIN_GEAR_A_M) == pytest.approx(10.0 - gz)
    # nose up 10 deg: the wheels behind the CG move down
    th = math.radians(10.0)
    assert wheel_height_m(10.0, th, 0.0, MAIN_GEAR_A_M) == pytest.approx(10.0 - (-math.sin(th) * gx + math.cos(th) * gz))


def test_inner_loops_signs_and_limits():
    loops = InnerLoops(AutopilotGains())
    loops.reset(airspeed_mps=15.0, glide_path_deg=5.0)
    trim = loops.i_theta
    assert trim == pytest.approx(-0.118)  # the trim table at 15 m/s
    # pitch command above the pitch: nose-up elevator (negative) and the integrator moves nose-up
    assert loops.elevator(math.radians(5.0), 0.0, 0.0, 0.025) < trim
    assert loops.i_theta < trim
    assert loops.elevator(10.0, 0.0, 0.0, 0.025) == -1.0  # clipped
    assert loops.aileron(math.radians(10.0), 0.0, 0.0) > 0.0  # roll right
    assert loops.throttle(30.0, 15.0, 0.025) == 1.0
    assert loops.throttle(5.0, 25.0, 0.025) == 0.0  # no brakes in the air by default
    assert loops.throttle(5.0, 25.0, 0.025, lowest=-1.0) < 0.0  # the env's attitude mode may brake


def _nav(t_s, pitch, roll, q=0.0, p=0.0, airspeed=15.0):
    return NavState(t_s=t_s, pos_W_m=np.array([-200.0, 0.0, -17.5]), vel_W_mps=np.array([15.0, 0.0, 1.3]), yaw_rad=0.0,
                    pitch_rad=pitch, roll_rad=roll, rate_A_radps=np.array([p, q, 0.0]), airspeed_mps=airspeed, on_ground=False)


def test_env_attitude_mode_uses_the_baseline_loops():
    # The env's attitude action and the baseline's inner loops give the same
    # surfaces for the same commands: one implementation.
    sc = load_scenario("nominal")
    iface = ApproachInterface(action_mode="attitude")
    iface.reset(sc)
    loops = InnerLoops(AutopilotGains())
    loops.reset(airspeed_mps=sc.approach.airspeed_mps, glide_path_deg=sc.approach.glide_path_deg)
    dt = 1.0 / sc.sensors.control_hz
    for k, (a_pitch, a_roll, a_speed) in enumerate([(0.2, -0.1, 0.0), (-0.3, 0.5, 0.1), (0.0, 0.0, -0.2)]):
        nav = _nav(k * dt, math.radians(-2.0), math.radians(3.0), q=0.05, p=-0.02, airspeed=14.0)
        c = iface.controls(np.array([a_pitch, a_roll, a_speed, 0.0]), nav)
        assert c.elevator == loops.elevator(math.radians(15.0) * a_pitch, nav.pitch_rad, 0.05, dt)
        assert c.aileron == loops.aileron(math.radians(30.0) * a_roll, nav.roll_rad, -0.02)
        assert c.throttle == loops.throttle(sc.approach.airspeed_mps * (1.0 + a_speed), 14.0, dt, lowest=-1.0)


def test_env_reference_is_the_baselines():
    sc = load_scenario("nominal")
    iface = ApproachInterface()
    iface.reset(sc)
    ap = BaselineAutopilot()
    ap.reset(sc)
    for x in (-400.0, -50.0, -10.0, 0.0):
        assert iface.height_reference(x) == ap.height_reference(x)


def test_baseline_minimum_speed_follows_the_weighed_mass_and_the_days_air():
    # 1.3 V_S, V_S = 9.6 m/s EAS at 4.114 kg: at a sea-level field on an ISA day 12.48 m/s;
    # x sqrt(5.0 / 4.114) for a 5 kg aircraft; / sqrt(288.15 / 308.15) at ISA + 20 K;
    # / sqrt(sigma(2000 m)) = / sqrt(0.821625) at a 2,000 m field. The model errors change nothing.
    import dataclasses
    import math

    from landsim.control.baseline import BaselineAutopilot
    from landsim.scenario import load_scenario

    base = load_scenario("nominal")

    def v_min(**changes):
        sc = dataclasses.replace(
            base,
            airframe=dataclasses.replace(base.airframe, **changes.get("airframe", {})),
            atmosphere=dataclasses.replace(base.atmosphere, **changes.get("atmosphere", {})),
            runway=dataclasses.replace(base.runway, **changes.get("runway", {})),
        )
        ap = BaselineAutopilot()
        ap.reset(sc)
        return ap.v_min_mps

    v0 = v_min()
    assert v0 == pytest.approx(1.3 * 9.6)
    assert v_min(airframe={"mass_kg": 5.0}) == pytest.approx(v0 * math.sqrt(5.0 / 4.114))
    assert v_min(atmosphere={"isa_temperature_deviation_k": 20.0}) == pytest.approx(v0 * math.sqrt(308.15 / 288.15))
    assert v_min(runway={"elevation_m": 2000.0}) == pytest.approx(v0 / math.sqrt(0.821625), rel=1e-5)
    assert v_min(airframe={"lift_scale": 0.8, "drag_scale": 1.3, "cg_offset_m": 0.01}) == v0
