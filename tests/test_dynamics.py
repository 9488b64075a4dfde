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


def _props_table_problems(source: str) -> list[str]:
    """Problems of the PROPS table in the source of landsim/world/dynamics.py,
    read with ast (the dict comprehension that builds PROPS would drop a
    second entry of a path silently): every ``Prop(...)`` path literal once,
    and every property-path literal elsewhere in the module declared in it."""
    import ast
    import re

    tree = ast.parse(source)
    tables = [n for n in ast.walk(tree) if isinstance(n, (ast.Assign, ast.AnnAssign))
              and any(isinstance(t, ast.Name) and t.id == "PROPS" for t in (n.targets if isinstance(n, ast.Assign) else [n.target]))]
    if len(tables) != 1:
        return [f"expected one assignment to PROPS, found {len(tables)}"]
    calls = [n for n in ast.walk(tables[0]) if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "Prop"]
    problems = []
    paths = []
    for c in calls:
        arg = c.args[0] if c.args else next((k.value for k in c.keywords if k.arg == "path"), None)
        if not (isinstance(arg, ast.Constant) and isinstance(arg.value, str)):
            problems.append(f"line {c.lineno}: Prop path is not a string literal")
            continue
        paths.append((arg.value, c.lineno))
    seen: dict[str, int] = {}
    for path, line in paths:
        if path in seen:
            problems.append(f"{path!r} declared twice (lines {seen[path]} and {line})")
        seen.setdefault(path, line)
    in_table = {id(n) for n in ast.walk(tables[0])}
    looks_like_property = re.compile(r"^[a-z][a-z0-9_-]*(/[A-Za-z0-9_\-\[\]\.]+)+$")
    for n in ast.walk(tree):
        if (isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in in_table
                and looks_like_property.match(n.value) and n.value not in seen):
            problems.append(f"line {n.lineno}: property {n.value!r} is used but not declared in PROPS")
    return problems


def test_properties_are_declared_once_with_units():
    import re
    from pathlib import Path

    import landsim.world.dynamics as dynamics_module

    source = Path(dynamics_module.__file__).read_text(encoding="utf-8")
    assert _props_table_problems(source) == []
    n_declared = len(re.findall(r"^\s*Prop\(", source[source.index("PROPS"):], re.MULTILINE))
    assert len(PROPS) == n_declared > 50  # nothing dropped by the comprehension (63 today)
    # the check sees a duplicate and an undeclared path (the old check, on the dict, could not)
    first = re.search(r'^(\s*)Prop\("([^"]+)".*$', source, re.MULTILINE)
    duplicated = source[: first.end()] + "\n" + first.group(0) + source[first.end():]
    assert any("declared twice" in p for p in _props_table_problems(duplicated))
    undeclared = source + '\n_X = "velocities/not-a-declared-fps"\n'
    assert any("not declared" in p for p in _props_table_problems(undeclared))
    assert all(p.unit and p.description for p in PROPS.values())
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
    from landsim.frames import euler_to_R
    from landsim.world.geodesy import ORIGIN_LAT_RAD, normal_gravity_mps2

    # JSBSim's gravity at the site (9.7803 on the equator), not standard gravity (9.80665: 0.026 more)
    g_site = normal_gravity_mps2(ORIGIN_LAT_RAD, dyn.field_elevation_m - float(s.pos_W_m[2]))
    g_body_z = -g_site * math.cos(s.pitch_rad) * math.cos(s.roll_rad)
    # 0.5 s after the trim the aircraft still accelerates a little: measured +0.004 .. +0.008 m/s^2
    # (runway headings 0, 45, 90, 237, 270 deg)
    assert s.specific_force_A_mps2[2] == pytest.approx(g_body_z, abs=0.015)
    # Over 1 s: dv/dt = R_WA f_A + g_W - 2 Omega x v in the earth-fixed W, so the
    # gravity the specific force implies is JSBSim's at the site. Measured:
    # 7.9e-5 m/s^2 below normal_gravity_mps2 at every heading (0 .. 270 deg) and
    # height (20, 80 m), horizontal residual 1.3e-6 m/s^2.
    states = [s]
    for _ in range(120):
        states.append(dyn.step(trim))
    T = states[-1].t_s - states[0].t_s
    f_W = np.array([euler_to_R(x.yaw_rad, x.pitch_rad, x.roll_rad) @ x.specific_force_A_mps2 for x in states])
    coriolis_W = np.array([2.0 * np.cross(dyn.earth_rate_W_radps, x.vel_W_mps) for x in states])

    def trapezoid(a):  # mean over T of samples one physics step apart
        return (a[1:] + a[:-1]).sum(axis=0) / 2.0 / (len(a) - 1)

    g_W = (states[-1].vel_W_mps - states[0].vel_W_mps) / T - trapezoid(f_W) + trapezoid(coriolis_W)
    h_mean = dyn.field_elevation_m - float(np.mean([x.pos_W_m[2] for x in states]))
    assert g_W[2] == pytest.approx(normal_gravity_mps2(ORIGIN_LAT_RAD, h_mean), abs=2e-4)
    assert np.all(np.abs(g_W[:2]) < 1e-4)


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


def test_integrators_are_declared_set_and_checked():
    """The IMU model (Navigator.on_inertial) assumes JSBSim's integrators: they
    are declared in the property table, set at load, read back as set (also
    after run_ic and the trim), and a changed one is refused at reset."""
    from landsim.world.dynamics import INTEGRATOR_CODES, INTEGRATORS

    assert set(INTEGRATORS) <= set(PROPS)
    # the two the IMU model's docstring names
    assert INTEGRATORS["simulation/integrator/position/rotational"] == "rectangular Euler"
    assert INTEGRATORS["simulation/integrator/rate/translational"] == "Adams-Bashforth 2"
    dyn = _dyn()
    for prop, name in INTEGRATORS.items():
        assert dyn.fdm[prop] == INTEGRATOR_CODES[name]
    assert dyn.integrators() == INTEGRATORS
    dyn.reset(_ic(), wind_W_mps=np.array([1.0, 2.0, 0.0]), turbulence=TurbulenceConfig())
    dyn.step(dyn.trim_controls(), steps=3)
    assert dyn.integrators() == INTEGRATORS
    dyn.fdm["simulation/integrator/position/rotational"] = INTEGRATOR_CODES["trapezoidal"]
    with pytest.raises(RuntimeError, match="position/rotational is trapezoidal, expected rectangular Euler"):
        dyn.reset(_ic(), wind_W_mps=np.zeros(3), turbulence=TurbulenceConfig())


def test_applied_controls_are_the_clipped_ones():
    """What JSBSim was given (clipped) is what the dynamics reports and the sim logs."""
    dyn = _dyn()
    dyn.reset(_ic(), wind_W_mps=np.zeros(3), turbulence=TurbulenceConfig())
    assert dyn.applied_controls == dyn.trim_controls()
    dyn.step(Controls(elevator=5.0, aileron=-3.0, rudder=0.25, throttle=-2.0))
    assert dyn.applied_controls == Controls(elevator=1.0, aileron=-1.0, rudder=0.25, throttle=-1.0)
    assert dyn.fdm["fcs/elevator-cmd-norm"] == dyn.applied_controls.elevator
    assert dyn.fdm["fcs/left-brake-cmd-norm"] == 1.0 and dyn.fdm["fcs/throttle-cmd-norm[0]"] == 0.0
