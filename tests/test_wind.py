"""Turbulence: landsim's MIL-F-8785C low-altitude model, its numbers against the
standard, and in the loop (real JSBSim) on the height above the field."""

import dataclasses
import math

import numpy as np
import pytest

from landsim.controllers import load_controller
from landsim.scenario import load_scenario
from landsim.sim import Simulation
from landsim.world.wind import DrydenTurbulence


def test_scales_are_those_of_mil_f_8785c_by_hand():
    # 20 m = 65.617 ft; 0.177 + 0.000823 * 65.617 = 0.231003
    k = 0.177 + 0.000823 * (20.0 / 0.3048)
    L_u, L_w, s_u, s_w = DrydenTurbulence.scales(20.0, 7.7)
    assert s_w == pytest.approx(0.77)
    assert s_u == pytest.approx(0.77 / k**0.4) and s_u == pytest.approx(1.38371, rel=1e-4)
    assert L_w == pytest.approx(20.0)
    assert L_u == pytest.approx(20.0 / k**1.2) and L_u == pytest.approx(116.06, rel=1e-3)
    # clipped to the low-altitude model's range: 10 ft below, 1000 ft above
    assert DrydenTurbulence.scales(0.5, 7.7)[1] == pytest.approx(3.048)
    assert DrydenTurbulence.scales(900.0, 7.7)[1] == pytest.approx(304.8)


def test_simulated_turbulence_has_the_standard_variance_and_correlation():
    d = DrydenTurbulence(np.random.default_rng(5), w20_mps=7.7)
    h, V, dt = 10.0, 15.0, 0.025
    xs = np.empty((100_000, 3))
    for k in range(xs.shape[0]):
        d.advance(height_m=h, airspeed_mps=V, dt_s=dt)
        xs[k] = d.wind_W(h)
    L_u, L_w, s_u, s_w = DrydenTurbulence.scales(h, 7.7)
    std = xs.std(axis=0)
    assert std[2] == pytest.approx(s_w, rel=0.03)  # w: ~3,700 correlation times
    assert std[0] == pytest.approx(s_u, rel=0.10) and std[1] == pytest.approx(s_u, rel=0.08)
    # lag-one correlation of w: exp(-2 V dt / L_w) (integral scale L_w / 2)
    w = xs[:, 2]
    rho = float(np.corrcoef(w[:-1], w[1:])[0, 1])
    assert rho == pytest.approx(math.exp(-2.0 * V * dt / L_w), abs=0.01)
    # calm air: u along W x; a mean wind turns u onto its direction
    d2 = DrydenTurbulence(np.random.default_rng(5), w20_mps=7.7, direction_W=np.array([0.0, 1.0, 0.0]))
    a, b = DrydenTurbulence(np.random.default_rng(5), w20_mps=7.7).wind_W(h), d2.wind_W(h)
    assert b[1] == pytest.approx(a[0]) and b[0] == pytest.approx(-a[1]) and b[2] == pytest.approx(a[2])


@pytest.mark.parametrize("elevation_m", [0.0, 2500.0])
def test_turbulence_in_the_loop_follows_the_height_above_the_field(elevation_m):
    # JSBSim's own MIL-F-8785C model takes the altitude above sea level: at a
    # 2,500 m field it gives the high-altitude model (2-6 m/s up-draughts
    # lasting tens of seconds at W20 = 3.3 m/s). The standard's low-altitude
    # model gives sigma_w = 0.1 W20 = 0.33 m/s at every height up to 300 m.
    base = load_scenario("nominal")
    sc = dataclasses.replace(
        base,
        runway=dataclasses.replace(base.runway, elevation_m=elevation_m),
        wind=dataclasses.replace(base.wind, turbulence="milspec", turbulence_w20_mps=3.3),
    )
    sim = Simulation(sc, seed=3)
    sim.run(load_controller("baseline"))
    log = sim.logged()
    airborne = log["height_m"] > 3.0
    w = log["wind_z_mps"][airborne]
    assert w.size > 400
    assert 0.2 < float(w.std()) < 0.5
    assert float(np.abs(w).max()) < 1.6  # < 5 sigma
