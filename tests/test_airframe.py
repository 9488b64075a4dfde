"""Airframe and atmosphere changes ([airframe], [atmosphere]): validated scenario
keys that reach JSBSim before the trim, on real JSBSim; the defaults fly
today's aircraft bit for bit; Randomization draws them without moving the
draws it made before they existed."""

import dataclasses
import math

import numpy as np
import pytest

from landsim.randomization import Randomization
from landsim.scenario import NOMINAL_MASS_KG, Airframe, Atmosphere, load_scenario
from landsim.world.dynamics import FT, IN, SLUG, Dynamics, InitialCondition
from landsim.world.wind import TurbulenceConfig

RHO_SI = SLUG / FT**3  # kg/m^3 per slug/ft^3


def _ic(v=14.0, gamma_deg=0.0, h=30.0):
    return InitialCondition(pos_W_m=np.array([-400.0, 0.0, -h]), yaw_rad=0.0, airspeed_mps=v,
                            flight_path_rad=math.radians(gamma_deg))


def _reset(dyn=None, *, v=14.0, gamma_deg=0.0, h=30.0, elevation_m=0.0, trim=True, **airframe):
    """A reset with ``[airframe]`` keys ``airframe`` (and isa_temperature_deviation_k for [atmosphere])."""
    dyn = dyn or Dynamics(runway_heading_rad=math.radians(90.0), field_elevation_m=elevation_m)
    dt = airframe.pop("isa_temperature_deviation_k", 0.0)
    state = dyn.reset(_ic(v, gamma_deg, h), wind_W_mps=np.zeros(3), turbulence=TurbulenceConfig(), trim=trim,
                      airframe=Airframe(**airframe), atmosphere=Atmosphere(isa_temperature_deviation_k=dt))
    return dyn, state, dyn.trim_controls()


# Recorded with the code before the airframe keys existed (commit ea87d79, JSBSim
# 1.3.3): the trim at 14 m/s, 30 m, heading 90 deg, level and on a 5 deg descent
# (controls, alpha, pitch), and the position after 2 s held at the trim.
BEFORE = {
    (14.0, 0.0): ([-0.17862223073495975, 0.0, 0.0, 0.10335482655465089], 0.09545477800658263, 0.09545477800658245,
                  [-371.9930279484746, -0.22046194926299503, -29.97410599835417]),
    (14.0, -5.0): ([-0.18111117972056417, 0.0, 0.0, 0.008074012060594963], 0.09610001754071178, 0.008833554940995308,
                   [-372.1065581140439, -0.02417422924840635, -32.5586027418613]),
}


@pytest.mark.parametrize("v, gamma_deg", list(BEFORE))
def test_the_defaults_fly_todays_aircraft_bit_for_bit(v, gamma_deg):
    controls, alpha, pitch, pos_2s = BEFORE[(v, gamma_deg)]
    fresh, s, c = _reset(v=v, gamma_deg=gamma_deg, h=30.0 if gamma_deg == 0.0 else 35.0)  # (as recorded)
    assert list(c.as_array()) == controls
    assert (s.alpha_rad, s.pitch_rad) == (alpha, pitch)
    for _ in range(240):
        s = fresh.step(c)
    assert list(s.pos_W_m) == pos_2s
    # A Dynamics reset with every key changed and then with the defaults is today's
    # aircraft again (every property is written at each reset): the same as one
    # reset twice with the defaults (a second reset of one JSBSim instance differs
    # from a first in the last digits, with or without these keys).
    h = 30.0 if gamma_deg == 0.0 else 35.0
    twice, _, _ = _reset(v=v, gamma_deg=gamma_deg, h=h)
    _, s1, c1 = _reset(twice, v=v, gamma_deg=gamma_deg, h=h)
    reused, _, _ = _reset(v=v, gamma_deg=gamma_deg, mass_kg=4.8, cg_offset_m=0.01, lift_scale=0.9, drag_scale=1.2,
                          pitch_moment_offset=0.01, motor_power_scale=0.8, isa_temperature_deviation_k=20.0)
    _, s2, c2 = _reset(reused, v=v, gamma_deg=gamma_deg, h=h)
    assert list(c2.as_array()) == list(c1.as_array()) and (s2.alpha_rad, s2.pitch_rad) == (s1.alpha_rad, s1.pitch_rad)
    assert reused.mass_kg == fresh.mass_kg
    assert reused.fdm["inertia/cg-x-in"] == fresh.fdm["inertia/cg-x-in"]


def test_mass_and_cg_reach_jsbsim_and_a_heavier_aircraft_trims_at_a_higher_alpha():
    trims = {}
    for m in (3.6, NOMINAL_MASS_KG, 4.8):
        dyn, s, c = _reset(mass_kg=m)
        assert dyn.mass_kg == pytest.approx(m, abs=1e-6)
        assert dyn.fdm["inertia/cg-x-in"] * IN == pytest.approx(0.40, abs=1e-6)  # the CG stays where it was
        trims[m] = (math.degrees(s.alpha_rad), c.throttle)
    alphas = [trims[m][0] for m in (3.6, NOMINAL_MASS_KG, 4.8)]
    assert alphas[0] < alphas[1] < alphas[2]
    # lift = weight at the same speed: C_L, linear in alpha here (+ the elevator's share), grows with the mass
    assert alphas[2] - alphas[1] == pytest.approx(1.21, abs=0.05)  # measured 1.211 deg
    assert alphas[1] - alphas[0] == pytest.approx(0.91, abs=0.05)  # measured 0.912 deg
    # a CG shift moves JSBSim's CG by that much (+ forward = - structural x), the mass unchanged;
    # forward, the aircraft is more nose-heavy and needs more up elevon (elevator < 0 = trailing edge up)
    _, _, c0 = _reset()
    for dx in (-0.02, 0.02):
        dyn, _, c = _reset(cg_offset_m=dx)
        assert dyn.fdm["inertia/cg-x-in"] * IN == pytest.approx(0.40 - dx, abs=1e-6)
        assert dyn.mass_kg == pytest.approx(NOMINAL_MASS_KG, abs=1e-6)
        assert (c.elevator < c0.elevator) == (dx > 0)
    # both at once: the two loading point masses solve the mass balance
    dyn, _, _ = _reset(mass_kg=4.5, cg_offset_m=0.015)
    assert dyn.mass_kg == pytest.approx(4.5, abs=1e-6)
    assert dyn.fdm["inertia/cg-x-in"] * IN == pytest.approx(0.40 - 0.015, abs=1e-6)


def test_aero_scales_multiply_jsbsims_coefficients():
    """The XML's lift and drag terms are multiplied by the scales and C_m gets the
    offset, at the same flight state (no trim)."""
    base, _, _ = _reset(trim=False)
    dyn, _, _ = _reset(trim=False, lift_scale=0.9, drag_scale=1.3, pitch_moment_offset=0.02)
    f0, f = base.fdm, dyn.fdm
    for name in ("aero/force/CL_alpha", "aero/force/CL_de"):
        assert f[name] == pytest.approx(0.9 * f0[name], rel=1e-12)
    for name in ("aero/force/CD_alpha", "aero/force/CD_de"):
        assert f[name] == pytest.approx(1.3 * f0[name], rel=1e-12)
    qsc = f["aero/qbar-chord-psf"] * f["metrics/Sw-sqft"] * f["metrics/cbarw-ft"]
    assert f["aero/moment/Cm_offset"] == pytest.approx(0.02 * qsc, rel=1e-12) and f0["aero/moment/Cm_offset"] == 0.0


def test_less_lift_raises_the_trim_alpha_and_more_drag_needs_more_throttle():
    _, s0, c0 = _reset()
    _, s_lo, _ = _reset(lift_scale=0.9)
    _, s_hi, _ = _reset(lift_scale=1.1)
    assert math.degrees(s_lo.alpha_rad) - math.degrees(s0.alpha_rad) == pytest.approx(0.80, abs=0.05)  # measured 0.80
    assert s_hi.alpha_rad < s0.alpha_rad
    _, _, c_drag = _reset(drag_scale=1.3)
    _, _, c_clean = _reset(drag_scale=0.8)
    assert c_drag.throttle > c0.throttle > c_clean.throttle
    assert c_drag.throttle / c0.throttle == pytest.approx(1.29, abs=0.03)  # measured 0.1332 against 0.1034
    # a nose-up C_m error needs less up elevon: 0.01 = 2.5 deg of elevon (C_m_delta_e -0.2292) at the same alpha
    _, s_up, c_up = _reset(pitch_moment_offset=0.01)
    assert math.degrees((c_up.elevator - c0.elevator) * 0.5236) == pytest.approx(2.9, abs=0.2)  # measured 2.9 deg


def test_motor_power_scale_multiplies_the_delivered_power():
    """A 3 deg climb at 16 m/s needs the same power whatever the motor: the trim
    throttle scales with 1 / motor_power_scale (below the torque limit)."""
    _, _, c1 = _reset(v=16.0, gamma_deg=3.0)
    for k in (0.8, 1.1):
        _, _, c = _reset(v=16.0, gamma_deg=3.0, motor_power_scale=k)
        assert c.throttle * k == pytest.approx(c1.throttle, rel=2e-3)


@pytest.mark.parametrize("elevation_m", [0.0, 1500.0])
def test_isa_deviation_lowers_the_density_at_the_field(elevation_m):
    """JSBSim's density at the field with ISA +20 K: at sea level the ideal-gas
    ratio T0 / (T0 + 20 K) (the pressure there is ISA's); at 1500 m the pressure
    is higher too (the warmer column), as Atmosphere's docstring gives it."""
    t0, lapse, dt = 288.15, 0.0065, 20.0
    dyn, _, _ = _reset(trim=False, h=0.5, elevation_m=elevation_m)  # the CG 0.5 m above the field
    rho = dyn.fdm["atmosphere/rho-slugs_ft3"] * RHO_SI
    dyn, _, _ = _reset(trim=False, h=0.5, elevation_m=elevation_m, isa_temperature_deviation_k=dt)
    rho_warm = dyn.fdm["atmosphere/rho-slugs_ft3"] * RHO_SI
    assert dyn.fdm["atmosphere/delta-T"] == pytest.approx(36.0)  # Rankine
    h = elevation_m + 0.5
    sigma = (1.0 - lapse * h / (t0 + dt)) ** 5.25588 * t0 / (t0 + dt - lapse * h)
    if elevation_m == 0.0:
        # the ideal-gas ratio (to 4e-6: the 0.5 m of warmer air below the CG)
        assert rho_warm / rho == pytest.approx(t0 / (t0 + dt), rel=1e-5)  # 0.9351
        assert rho_warm / rho == pytest.approx(sigma / (1.0 - lapse * h / t0) ** 4.25588, rel=1e-7)
    assert rho_warm / 1.225 == pytest.approx(sigma, rel=1e-4)  # 1500 m: 0.9444 of ISA's density there
    assert rho_warm / rho < 0.95


def test_the_scenario_airframe_reaches_the_simulation():
    from landsim.scenario import scenario_data, scenario_from_dict
    from landsim.sim import Simulation

    data = scenario_data(load_scenario("nominal"))
    data["airframe"].update(mass_kg=4.6, drag_scale=1.2)
    data["atmosphere"]["isa_temperature_deviation_k"] = 15.0
    sim = Simulation(scenario_from_dict(data, name="heavy"), seed=0)
    sim.reset()
    assert sim.dynamics.mass_kg == pytest.approx(4.6, abs=1e-6)
    assert sim.dynamics.fdm["aero/drag-scale"] == 1.2
    assert sim.dynamics.fdm["atmosphere/delta-T"] == pytest.approx(27.0)
    sim.close()


def test_randomization_draws_the_airframe_beside_the_nine_draws_of_before():
    scenario = load_scenario("nominal")
    plain, robust = Randomization.mild(), Randomization.airframe(Randomization.mild())
    assert dataclasses.replace(robust, **{f: (0.0, 0.0) for f in Randomization._AIRFRAME}) == plain
    for seed in range(5):
        rng_a, rng_b = np.random.default_rng(seed), np.random.default_rng(seed)
        a, b = plain.apply(scenario, rng_a), robust.apply(scenario, rng_b)
        # the approach and wind draws, and where the generator stands after them, are those without the airframe
        assert (a.approach, a.wind) == (b.approach, b.wind)
        assert rng_a.bit_generator.state == rng_b.bit_generator.state
        assert a.airframe == Airframe() and a.atmosphere == Atmosphere()
        af, at = b.airframe, b.atmosphere
        assert 3.6 <= af.mass_kg <= 4.814 and abs(af.cg_offset_m) <= 0.01 and abs(af.lift_scale - 1.0) <= 0.1
        assert 0.8 <= af.drag_scale <= 1.3 and abs(af.pitch_moment_offset) <= 0.01 and 0.8 <= af.motor_power_scale <= 1.1
        assert -15.0 <= at.isa_temperature_deviation_k <= 25.0
        assert robust.apply(scenario, np.random.default_rng(seed)) == b  # seeded: the same episode
    # different generator states give different airframes
    draws = {robust.apply(scenario, np.random.default_rng(seed)).airframe.mass_kg for seed in range(5)}
    assert len(draws) == 5
    # clipped to the schema's range, and a range outside the allowed one is refused naming the field
    heavy = Randomization(mass_kg=(1.5, 1.6)).apply(scenario, np.random.default_rng(0))
    assert heavy.airframe.mass_kg == 5.0
    with pytest.raises(ValueError, match="Randomization.isa_temperature_deviation_k"):
        Randomization(isa_temperature_deviation_k=(-90.0, 0.0))
