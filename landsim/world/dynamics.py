"""The aircraft's flight dynamics: the only module that talks to JSBSim.

Everything that crosses this boundary is SI and in the frames of DESIGN.md:
position and velocity in the runway frame W (x along the landing direction,
y right, z down, origin at the aim point on the ground), attitude as yaw /
pitch / roll of the body frame A relative to W, body rates in A. JSBSim's
feet, slugs and knots are converted here and nowhere else, and each JSBSim
property is named once, in :data:`PROPS`.

Geometry: the earth is JSBSim's (WGS84, round). W is "earth following": x and y
are arc lengths on the ground from the aim point (north/east from latitude and
longitude with the local radii of curvature, then turned by the runway
heading) and z is minus the height above the terrain, so the ground is z = 0
everywhere. Over an approach of a few hundred metres this differs from a
tangent plane by centimetres in height and far less in x, y.

Airframe and atmosphere (a scenario's ``[airframe]`` and ``[atmosphere]``,
applied by :meth:`Dynamics.reset` before the trim): the mass and CG through
the aircraft's two loading point masses (``load-fore``, ``load-aft`` in
aircraft/x8/x8.xml), the model errors through properties the XML declares
(``aero/lift-scale``, ``aero/drag-scale``, ``aero/pitch-moment-offset``,
``fcs/motor-power-scale``), the temperature through JSBSim's
``atmosphere/delta-T`` (in Rankine). The defaults write the XML's own values,
so the default aircraft flies as if none of this existed, to the last bit.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import NamedTuple

import jsbsim
import numpy as np

from landsim.clock import PHYSICS_DT_S
from landsim.paths import aircraft_dir
from landsim.scenario import NOMINAL_MASS_KG, Airframe, Atmosphere
from landsim.world.geodesy import (
    ORIGIN_LAT_RAD,
    ORIGIN_LON_RAD,
    R_MERIDIAN_M,
    R_NORMAL_EAST_M,
    R_NORMAL_M,
    earth_rate_W_radps,
    normal_gravity_mps2,
)
from landsim.world.wind import TurbulenceConfig

__all__ = [
    "TrimError",
    "Prop",
    "PROPS",
    "INTEGRATORS",
    "INTEGRATOR_CODES",
    "Controls",
    "TruthState",
    "Touchdown",
    "InitialCondition",
    "Dynamics",
    "FT",
    "SLUG",
    "LBF",
    "LB",
    "IN",
    "RANKINE_PER_K",
    "LOAD_POINT_MASSES",
]


FT = 0.3048  # m per ft
SLUG = 14.59390294  # kg per slug
LBF = 4.4482216152605  # N per lbf
LB = 0.45359237  # kg per lb (JSBSim's point-mass "weights" are pounds of mass)
IN = 0.0254  # m per inch
RANKINE_PER_K = 1.8  # a temperature difference of 1 K is 1.8 degrees Rankine

#: The loading point masses of the aircraft XML (aircraft/x8/x8.xml, MASS AND
#: BALANCE): the mass and CG changes of ``[airframe]`` are written into them.
LOAD_POINT_MASSES = ("load-fore", "load-aft")


class TrimError(ValueError):
    """JSBSim cannot trim the aircraft for the requested initial condition."""


@contextlib.contextmanager
def _c_stdout_silenced():
    """Silence C-level stdout (JSBSim's trim prints its failures there) for a block."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "wb") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


class Prop(NamedTuple):
    """One JSBSim property: its path, unit, and factor to SI (SI = raw * to_si)."""

    path: str
    unit: str
    description: str
    to_si: float = 1.0


#: Every JSBSim property landsim reads or writes, declared once.
PROPS: dict[str, Prop] = {
    p.path: p
    for p in [
        # --- state read every step
        Prop("position/lat-geod-rad", "rad", "geodetic latitude"),
        Prop("position/long-gc-rad", "rad", "longitude"),
        Prop("position/h-agl-ft", "ft", "height of the CG above the terrain", FT),
        Prop("velocities/v-north-fps", "ft/s", "inertial velocity, north", FT),
        Prop("velocities/v-east-fps", "ft/s", "inertial velocity, east", FT),
        Prop("velocities/v-down-fps", "ft/s", "inertial velocity, down", FT),
        Prop("attitude/phi-rad", "rad", "roll angle"),
        Prop("attitude/theta-rad", "rad", "pitch angle"),
        Prop("attitude/psi-rad", "rad", "true heading (yaw relative to north)"),
        Prop("velocities/p-rad_sec", "rad/s", "body roll rate"),
        Prop("velocities/q-rad_sec", "rad/s", "body pitch rate"),
        Prop("velocities/r-rad_sec", "rad/s", "body yaw rate"),
        Prop("velocities/vtrue-fps", "ft/s", "true airspeed", FT),
        Prop("aero/alpha-rad", "rad", "angle of attack"),
        Prop("aero/beta-rad", "rad", "sideslip angle"),
        Prop("forces/fbx-total-lbs", "lbf", "total non-gravity force, body x", LBF),
        Prop("forces/fby-total-lbs", "lbf", "total non-gravity force, body y", LBF),
        Prop("forces/fbz-total-lbs", "lbf", "total non-gravity force, body z", LBF),
        Prop("inertia/mass-slugs", "slug", "total mass", SLUG),
        Prop("inertia/cg-x-in", "in", "CG, structural x (aft from the nose tip)", IN),
        Prop("metrics/aero-rp-x-in", "in", "aerodynamic reference point, structural x (aircraft/x8: the nominal CG)", IN),
        Prop("atmosphere/rho-slugs_ft3", "slug/ft^3", "air density at the aircraft", SLUG / FT**3),
        Prop("atmosphere/total-wind-north-fps", "ft/s", "wind incl. turbulence, north", FT),
        Prop("atmosphere/total-wind-east-fps", "ft/s", "wind incl. turbulence, east", FT),
        Prop("atmosphere/total-wind-down-fps", "ft/s", "wind incl. turbulence, down", FT),
        Prop("simulation/sim-time-sec", "s", "JSBSim clock"),
        # --- controls written every step
        Prop("fcs/elevator-cmd-norm", "1", "elevator command, -1..1 (+ = trailing edge down, nose down)"),
        Prop("fcs/aileron-cmd-norm", "1", "aileron command, -1..1 (+ = roll right)"),
        Prop("fcs/rudder-cmd-norm", "1", "rudder command, -1..1 (X8: nose-wheel steering only)"),
        Prop("fcs/throttle-cmd-norm[0]", "1", "motor throttle, 0..1"),
        Prop("fcs/left-brake-cmd-norm", "1", "left main wheel brake, 0..1"),
        Prop("fcs/right-brake-cmd-norm", "1", "right main wheel brake, 0..1"),
        Prop("fcs/pitch-trim-cmd-norm", "1", "pitch trim, added to the elevator command (kept 0 after trim)"),
        Prop("fcs/roll-trim-cmd-norm", "1", "roll trim, added to the aileron command (kept 0)"),
        Prop("fcs/yaw-trim-cmd-norm", "1", "yaw trim, added to the rudder command (kept 0)"),
        Prop("fcs/elevator-pos-rad", "rad", "virtual elevator deflection"),
        Prop("fcs/aileron-pos-rad", "rad", "virtual aileron deflection"),
        # --- wind and turbulence
        Prop("atmosphere/wind-north-fps", "ft/s", "steady wind (towards), north", FT),
        Prop("atmosphere/wind-east-fps", "ft/s", "steady wind (towards), east", FT),
        Prop("atmosphere/wind-down-fps", "ft/s", "steady wind (towards), down", FT),
        Prop("atmosphere/turb-type", "1", "turbulence model: 0 none, 3 MIL-F-8785C (milspec), 4 Tustin"),
        Prop("atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps", "ft/s", "wind at 20 ft for turbulence intensity", FT),
        Prop("atmosphere/turbulence/milspec/severity", "1", "probability-of-exceedance index"),
        Prop("simulation/randomseed", "1", "seed of JSBSim's random generator (turbulence)"),
        # --- initial conditions
        Prop("ic/lat-geod-rad", "rad", "initial geodetic latitude"),
        Prop("ic/long-gc-rad", "rad", "initial longitude"),
        Prop("ic/h-agl-ft", "ft", "initial height above terrain", FT),
        Prop("ic/terrain-elevation-ft", "ft", "terrain elevation above sea level", FT),
        Prop("ic/psi-true-rad", "rad", "initial true heading"),
        Prop("ic/vt-fps", "ft/s", "initial true airspeed", FT),
        Prop("ic/gamma-rad", "rad", "initial flight-path angle"),
        Prop("ic/phi-rad", "rad", "initial roll"),
        Prop("ic/vw-mag-fps", "ft/s", "initial steady wind speed", FT),
        Prop("ic/vw-dir-deg", "deg", "initial steady wind: direction it blows towards"),
        Prop("ic/theta-rad", "rad", "initial pitch"),
        Prop("ic/u-fps", "ft/s", "initial body-x ground velocity", FT),
        Prop("ic/v-fps", "ft/s", "initial body-y ground velocity", FT),
        Prop("ic/w-fps", "ft/s", "initial body-z ground velocity", FT),
        Prop("velocities/u-fps", "ft/s", "body-x velocity relative to the air", FT),
        Prop("velocities/v-fps", "ft/s", "body-y velocity relative to the air", FT),
        Prop("velocities/w-fps", "ft/s", "body-z velocity relative to the air", FT),
        Prop("simulation/do_simple_trim", "1", "run JSBSim's trim (0 = longitudinal, 1 = full)"),
        # --- airframe and atmosphere, set at reset (Dynamics._apply_airframe)
        Prop("inertia/pointmass-weight-lbs[4]", "lb", "loading point mass load-fore (aircraft/x8: 0 kg nominal)", LB),
        Prop("inertia/pointmass-weight-lbs[5]", "lb", "loading point mass load-aft (aircraft/x8: 0 kg nominal)", LB),
        Prop("inertia/pointmass-location-X-inches[4]", "in", "load-fore, structural x", IN),
        Prop("inertia/pointmass-location-X-inches[5]", "in", "load-aft, structural x", IN),
        Prop("aero/lift-scale", "1", "model error: multiplies every lift term (aircraft/x8 declares it, 1)"),
        Prop("aero/drag-scale", "1", "model error: multiplies every drag term (aircraft/x8 declares it, 1)"),
        Prop("aero/pitch-moment-offset", "1", "model error: added to C_m (aircraft/x8 declares it, 0)"),
        Prop("fcs/motor-power-scale", "1", "model error: multiplies the motor's delivered power (aircraft/x8 declares it, 1)"),
        Prop("atmosphere/delta-T", "R", "temperature deviation from the standard atmosphere (Rankine)", 1.0 / RANKINE_PER_K),
        # --- integrators, set at load (INTEGRATORS)
        Prop("simulation/integrator/rate/rotational", "1", "integrator of the body rates from the angular accelerations"),
        Prop("simulation/integrator/rate/translational", "1", "integrator of the velocity from the accelerations"),
        Prop("simulation/integrator/position/rotational", "1", "integrator of the attitude from the body rates"),
        Prop("simulation/integrator/position/translational", "1", "integrator of the position from the velocity"),
    ]
}

#: JSBSim's integrator codes (FGPropagate's eIntegrateType).
INTEGRATOR_CODES = {"none": 0, "rectangular Euler": 1, "trapezoidal": 2, "Adams-Bashforth 2": 3,
                    "Adams-Bashforth 3": 4, "Adams-Bashforth 4": 5}

#: The integrators set at load and checked (read back): the IMU model of
#: :meth:`landsim.nav.navigator.Navigator.on_inertial` assumes that the
#: attitude advances with the body rate at the start of each physics step
#: (rectangular Euler) and the velocity with the Adams-Bashforth-2 mean of
#: the accelerations. The other two are JSBSim 1.3's defaults, pinned so
#: that the episode does not depend on them.
INTEGRATORS: dict[str, str] = {
    "simulation/integrator/rate/rotational": "rectangular Euler",
    "simulation/integrator/rate/translational": "Adams-Bashforth 2",
    "simulation/integrator/position/rotational": "rectangular Euler",
    "simulation/integrator/position/translational": "Adams-Bashforth 3",
}

# Short names used below; each refers to a declared property (KeyError otherwise).
_STATE_READ = [
    "position/lat-geod-rad",
    "position/long-gc-rad",
    "position/h-agl-ft",
    "velocities/v-north-fps",
    "velocities/v-east-fps",
    "velocities/v-down-fps",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "velocities/vtrue-fps",
    "aero/alpha-rad",
    "aero/beta-rad",
    "forces/fbx-total-lbs",
    "forces/fby-total-lbs",
    "forces/fbz-total-lbs",
    "atmosphere/total-wind-north-fps",
    "atmosphere/total-wind-east-fps",
    "atmosphere/total-wind-down-fps",
    "fcs/elevator-pos-rad",
    "fcs/aileron-pos-rad",
]
# Read before every physics step while airborne, for the touchdown record (all ft/s).
_TOUCHDOWN_READ = ["velocities/v-north-fps", "velocities/v-east-fps", "velocities/v-down-fps", "velocities/vtrue-fps"]
# Read after every physics step when an IMU is sampled: time, body rates (rad/s), forces (lbf).
_INERTIAL_READ = [
    "simulation/sim-time-sec",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "forces/fbx-total-lbs",
    "forces/fby-total-lbs",
    "forces/fbz-total-lbs",
]
_TURB_TYPE = {"none": 0, "milspec": 3, "tustin": 4}
_TRIM_CHANNELS = (
    ("fcs/elevator-cmd-norm", "fcs/pitch-trim-cmd-norm"),
    ("fcs/aileron-cmd-norm", "fcs/roll-trim-cmd-norm"),
    ("fcs/rudder-cmd-norm", "fcs/yaw-trim-cmd-norm"),
)


@dataclass(frozen=True)
class Controls:
    """Normalised commands, the interface every controller and agent uses.

    elevator: -1..1, + = trailing edge down (nose-down moment).
    aileron: -1..1, + = roll right.
    rudder: -1..1, + = yaw right; on the X8 it steers the nose wheel only.
    throttle: -1..1; 0..1 is motor power, below 0 the motor is off and
        -throttle is the wheel-brake command (so -1 = idle + full brakes).

    :meth:`Dynamics.step` clips values outside [-1, 1] and rejects NaN or
    infinity with a ValueError.
    """

    elevator: float = 0.0
    aileron: float = 0.0
    rudder: float = 0.0
    throttle: float = 0.0

    @staticmethod
    def from_array(a) -> "Controls":
        """From a length-4 array (elevator, aileron, rudder, throttle), clipped to [-1, 1]."""
        a = np.clip(np.asarray(a, dtype=float).reshape(4), -1.0, 1.0)
        return Controls(float(a[0]), float(a[1]), float(a[2]), float(a[3]))

    def as_array(self) -> np.ndarray:
        return np.array([self.elevator, self.aileron, self.rudder, self.throttle])


@dataclass(frozen=True)
class TruthState:
    """The aircraft's true state at time ``t_s`` (SI, W and A frames)."""

    t_s: float
    pos_W_m: np.ndarray  #: (3,) CG position in W; z = -height above ground
    vel_W_mps: np.ndarray  #: (3,) inertial (ground) velocity in W
    yaw_rad: float  #: heading relative to the runway axis (W x)
    pitch_rad: float
    roll_rad: float
    rate_A_radps: np.ndarray  #: (3,) body rates p, q, r
    airspeed_mps: float  #: true airspeed
    alpha_rad: float
    beta_rad: float
    specific_force_A_mps2: np.ndarray  #: (3,) non-gravitational acceleration (what an accelerometer senses)
    wind_W_mps: np.ndarray  #: (3,) wind incl. turbulence and gusts, in W (velocity of the air)
    surfaces_rad: np.ndarray  #: (2,) virtual elevator and aileron deflections
    gear_wow: np.ndarray  #: (n_gear,) bool, weight on each landing-gear wheel
    structure_contact: bool  #: any non-gear contact point touches the ground
    on_ground: bool  #: any landing-gear wheel has weight on it

    @property
    def height_m(self) -> float:
        """Height of the CG above the ground."""
        return -float(self.pos_W_m[2])

    @property
    def groundspeed_mps(self) -> float:
        return float(math.hypot(self.vel_W_mps[0], self.vel_W_mps[1]))


@dataclass(frozen=True)
class Touchdown:
    """The first contact of the landing gear with the ground."""

    t_s: float
    pos_W_m: np.ndarray  #: (3,) CG position at first contact
    sink_rate_mps: float  #: downward speed at first contact (positive = descending)
    groundspeed_mps: float
    airspeed_mps: float
    pitch_rad: float
    roll_rad: float
    yaw_rad: float
    gear_units: tuple[int, ...]  #: which gear units touched first


@dataclass(frozen=True)
class InitialCondition:
    """Where and how the aircraft starts, in W."""

    pos_W_m: np.ndarray  #: (3,) initial CG position (z < 0: airborne)
    yaw_rad: float  #: heading relative to the runway axis
    airspeed_mps: float
    flight_path_rad: float  #: flight-path angle (negative: descending)


class Dynamics:
    """A JSBSim flight-dynamics model stepped at 120 Hz, with SI/W-frame I/O.

    Args:
        runway_heading_rad: true heading of W's x axis.
        field_elevation_m: terrain elevation above sea level.
        aircraft: folder name under ``aircraft/``.

    Typical use::

        dyn = Dynamics(runway_heading_rad=math.radians(90))
        state = dyn.reset(ic, wind_W_mps=np.zeros(3), turbulence=TurbulenceConfig())
        state = dyn.step(Controls(throttle=0.4))
    """

    def __init__(self, *, runway_heading_rad: float, field_elevation_m: float = 0.0, aircraft: str = "x8"):
        root = aircraft_dir()
        model_dir = root / aircraft
        if not (model_dir / f"{aircraft}.xml").is_file():
            raise ValueError(f"no aircraft '{aircraft}' in {root}: expected {model_dir / (aircraft + '.xml')}")
        self.aircraft = aircraft
        self.runway_heading_rad = float(runway_heading_rad)
        self.field_elevation_m = float(field_elevation_m)
        self._c, self._s = math.cos(self.runway_heading_rad), math.sin(self.runway_heading_rad)
        #: gravity at the runway (m/s^2), for estimators that treat W as inertial
        self.gravity_mps2 = normal_gravity_mps2(ORIGIN_LAT_RAD, self.field_elevation_m)
        self.earth_rate_W_radps = earth_rate_W_radps(ORIGIN_LAT_RAD, self.runway_heading_rad)
        jsbsim.FGJSBBase().debug_lvl = 0  # no start-up banner on stdout
        self._fdm = jsbsim.FGFDMExec(str(root), None)
        self._fdm.set_debug_level(0)
        self._fdm.disable_output()
        self._fdm.set_aircraft_path(str(root))
        self._fdm.set_engine_path(str(model_dir / "Engines"))
        self._fdm.set_systems_path(str(model_dir / "Systems"))
        if not self._fdm.load_model(aircraft):
            raise RuntimeError(f"JSBSim could not load aircraft '{aircraft}' from {root}")
        self._fdm.set_dt(PHYSICS_DT_S)
        self.contact_types = self._contact_types(model_dir / f"{aircraft}.xml")
        self.gear_units = tuple(i for i, t in enumerate(self.contact_types) if t == "BOGEY")
        self.structure_units = tuple(i for i, t in enumerate(self.contact_types) if t != "BOGEY")
        pm = self._fdm.get_property_manager()
        for name in PROPS:
            if not pm.hasNode(name):
                raise RuntimeError(f"JSBSim property '{name}' is missing for aircraft '{aircraft}'")
        for name, integrator in INTEGRATORS.items():
            self._fdm[name] = INTEGRATOR_CODES[integrator]
        self.check_integrators()
        self._read_nodes = [pm.get_node(n, False) for n in _STATE_READ]
        self._to_si = [PROPS[n].to_si for n in _STATE_READ]
        self._time_node = pm.get_node("simulation/sim-time-sec", False)
        self._touchdown_nodes = [pm.get_node(n, False) for n in _TOUCHDOWN_READ]
        self._inertial_nodes = [pm.get_node(n, False) for n in _INERTIAL_READ]
        # JSBSim files BOGEY units under gear/unit[i] and the others under contact/unit[i].
        self._wow_nodes = [
            pm.get_node(f"{'gear' if t == 'BOGEY' else 'contact'}/unit[{i}]/WOW", False)
            for i, t in enumerate(self.contact_types)
        ]
        if any(node is None for node in self._wow_nodes):
            raise RuntimeError(f"aircraft '{aircraft}': a contact unit has no WOW property")
        self._ctrl_nodes = [
            pm.get_node(n, False)
            for n in (
                "fcs/elevator-cmd-norm",
                "fcs/aileron-cmd-norm",
                "fcs/rudder-cmd-norm",
                "fcs/throttle-cmd-norm[0]",
                "fcs/left-brake-cmd-norm",
                "fcs/right-brake-cmd-norm",
            )
        ]
        self._wind_nodes = [
            pm.get_node(n, False) for n in ("atmosphere/wind-north-fps", "atmosphere/wind-east-fps", "atmosphere/wind-down-fps")
        ]
        # The loading point masses (aircraft/x8: indexes 4 and 5, 0 kg) and the
        # CG they shift: the airframe's mass and CG changes act there. The
        # nominal CG is the aerodynamic reference point (aircraft/x8 puts them
        # together; JSBSim computes the CG only once it runs).
        names = self._point_mass_names(model_dir / f"{aircraft}.xml")
        self._has_load_masses = names[4:6] == list(LOAD_POINT_MASSES)
        self._cg0_x_in = self._fdm["metrics/aero-rp-x-in"]
        self._load_x_in = (self._fdm["inertia/pointmass-location-X-inches[4]"],
                           self._fdm["inertia/pointmass-location-X-inches[5]"]) if self._has_load_masses else None
        self._mass_kg = 0.0
        self._state: TruthState | None = None
        self.touchdown: Touchdown | None = None
        #: the controls JSBSim was given in the last :meth:`step` (after clipping); the trim's after :meth:`reset`
        self.applied_controls: Controls | None = None

    def integrators(self) -> dict[str, str]:
        """JSBSim's integrators now, read back: property -> name (of :data:`INTEGRATOR_CODES`)."""
        names = {code: name for name, code in INTEGRATOR_CODES.items()}
        return {p: names.get(int(self._fdm[p]), f"code {self._fdm[p]:g}") for p in INTEGRATORS}

    def check_integrators(self) -> None:
        """Raise RuntimeError unless JSBSim runs the integrators of :data:`INTEGRATORS`."""
        now = self.integrators()
        wrong = {p: v for p, v in now.items() if v != INTEGRATORS[p]}
        if wrong:
            raise RuntimeError(
                "JSBSim's integrators are not those the IMU model assumes: "
                + ", ".join(f"{p} is {v}, expected {INTEGRATORS[p]}" for p, v in wrong.items())
            )

    @staticmethod
    def _point_mass_names(xml_path) -> list[str]:
        """Names of the aircraft XML's point masses, in JSBSim's index order."""
        return [pm.get("name", "") for pm in ET.parse(xml_path).getroot().iter("pointmass")]

    @staticmethod
    def _contact_types(xml_path) -> tuple[str, ...]:
        """Contact types (BOGEY / STRUCTURE) in JSBSim's unit order, from the aircraft XML."""
        root = ET.parse(xml_path).getroot()
        types = tuple(c.get("type", "").upper() for c in root.iter("contact"))
        if "BOGEY" not in types:
            raise ValueError(f"{xml_path}: no BOGEY contact (landing gear) in <ground_reactions>")
        return types

    # ----------------------------------------------------------- conversions
    def _ne_to_W(self, north: float, east: float) -> tuple[float, float]:
        """Rotate a north/east pair into W's x/y."""
        return north * self._c + east * self._s, -north * self._s + east * self._c

    def _W_to_ne(self, x: float, y: float) -> tuple[float, float]:
        return x * self._c - y * self._s, x * self._s + y * self._c

    @property
    def mass_kg(self) -> float:
        return self._mass_kg

    @property
    def fdm(self) -> jsbsim.FGFDMExec:
        """The JSBSim executive, for tests and benchmarks that need it bare."""
        return self._fdm

    # ------------------------------------------------------------- episode
    def reset(
        self,
        ic: InitialCondition,
        *,
        wind_W_mps: np.ndarray,
        turbulence: TurbulenceConfig,
        trim: bool = True,
        airframe: Airframe = Airframe(),
        atmosphere: Atmosphere = Atmosphere(),
    ) -> TruthState:
        """Place the aircraft at ``ic``, trimmed for its flight path, and return its state.

        ``wind_W_mps`` is the steady wind (velocity of the air) in W.
        ``airframe`` and ``atmosphere`` (a scenario's sections; default:
        aircraft/x8 as defined, ISA) are applied before the trim, every reset.
        Raises TrimError (a ValueError) if JSBSim cannot trim the aircraft for ``ic``.
        """
        fdm = self._fdm
        self._apply_airframe(airframe, atmosphere)
        fdm["simulation/randomseed"] = int(turbulence.seed)
        north, east = self._W_to_ne(float(ic.pos_W_m[0]), float(ic.pos_W_m[1]))
        fdm["ic/lat-geod-rad"] = ORIGIN_LAT_RAD + north / R_MERIDIAN_M
        fdm["ic/long-gc-rad"] = ORIGIN_LON_RAD + east / (R_NORMAL_M * math.cos(ORIGIN_LAT_RAD))
        fdm["ic/terrain-elevation-ft"] = self.field_elevation_m / FT
        fdm["ic/h-agl-ft"] = -float(ic.pos_W_m[2]) / FT
        fdm["ic/psi-true-rad"] = self.runway_heading_rad + ic.yaw_rad
        fdm["ic/vt-fps"] = ic.airspeed_mps / FT
        fdm["ic/gamma-rad"] = ic.flight_path_rad
        fdm["ic/phi-rad"] = 0.0
        fdm["ic/vw-mag-fps"] = 0.0
        for node in self._ctrl_nodes:
            node.set_double_value(0.0)
        for _, trim_prop in _TRIM_CHANNELS:
            fdm[trim_prop] = 0.0
        fdm["atmosphere/turb-type"] = 0
        if not fdm.run_ic():
            raise RuntimeError("JSBSim rejected the initial condition")
        if trim:
            try:
                # Longitudinal trim (mode 0): the X8 has no rudder, so JSBSim's
                # full trim cannot zero the yaw acceleration; wings level, the
                # lateral axes are balanced by symmetry.
                with _c_stdout_silenced():
                    fdm["simulation/do_simple_trim"] = 0
            except jsbsim.TrimFailureError:  # type: ignore[attr-defined]
                changed = ", ".join(f"{f.name} = {getattr(airframe, f.name):g}" for f in dataclasses.fields(Airframe)
                                    if getattr(airframe, f.name) != f.default)
                raise TrimError(
                    f"the aircraft cannot be trimmed at {ic.airspeed_mps:.1f} m/s on a "
                    f"{math.degrees(ic.flight_path_rad):.1f} deg flight path (on a steep descent at low speed "
                    "it would need negative thrust; near the stall it runs out of lift or elevator): use a "
                    "shallower glide path or a higher airspeed"
                    + (f" (the airframe is changed: [airframe] {changed})" if changed else "")
                ) from None
            # JSBSim's trim moves the trim channels (fcs/*-trim-cmd-norm), which
            # the X8's flight control adds to the commands. Fold them into the
            # commands, so that Controls are the whole command and trims stay 0.
            for cmd, trim_prop in _TRIM_CHANNELS:
                fdm[cmd] = fdm[cmd] + fdm[trim_prop]
                fdm[trim_prop] = 0.0
        wind_W_mps = np.asarray(wind_W_mps, dtype=float)
        if np.any(wind_W_mps != 0.0):
            self._restart_in_wind(wind_W_mps)
        fdm["atmosphere/turb-type"] = _TURB_TYPE[turbulence.model]
        if turbulence.model != "none":
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = turbulence.w20_mps / FT
            fdm["atmosphere/turbulence/milspec/severity"] = int(turbulence.severity)
        self._mass_kg = fdm["inertia/mass-slugs"] * SLUG
        self.touchdown = None
        self.check_integrators()  # (run_ic and the trim keep them; checked, as the IMU model depends on them)
        self.applied_controls = self.trim_controls()
        self._state = self._read_state()
        return self._state

    def load_weights_kg(self, airframe: Airframe) -> tuple[float, float]:
        """The weights of the loading point masses (load-fore, load-aft) for ``airframe``, kg.

        With M the new total mass, dm = M - 4.114 kg and dx the CG shift (+
        forward, i.e. - structural x), the weights a, b at x_f, x_a solve
        a + b = dm and a (x_f - x_0) + b (x_a - x_0) = -M dx, with x_0 the
        nominal CG (aircraft/x8's aerodynamic reference point): the mass
        balance of the shifted CG. Both are 0 (exactly) at the defaults.
        """
        dm = airframe.mass_kg - NOMINAL_MASS_KG
        shift = airframe.mass_kg * airframe.cg_offset_m  # kg m of moment, forward
        if dm == 0.0 and shift == 0.0:
            return 0.0, 0.0
        if self._load_x_in is None:
            raise ValueError(f"aircraft '{self.aircraft}' has no loading point masses {LOAD_POINT_MASSES} "
                             "(pointmass 4 and 5 of its XML): [airframe] mass_kg and cg_offset_m cannot be applied")
        d_f = (self._load_x_in[0] - self._cg0_x_in) * IN
        d_a = (self._load_x_in[1] - self._cg0_x_in) * IN
        # a + b = dm; a d_f + b d_a = -shift
        a = (dm * d_a + shift) / (d_a - d_f)
        return a, dm - a

    def _apply_airframe(self, airframe: Airframe, atmosphere: Atmosphere) -> None:
        """Write the airframe's loading and model errors and the day's
        temperature into JSBSim (before run_ic and the trim)."""
        fdm = self._fdm
        fore_kg, aft_kg = self.load_weights_kg(airframe)
        if self._has_load_masses:
            fdm["inertia/pointmass-weight-lbs[4]"] = fore_kg / LB
            fdm["inertia/pointmass-weight-lbs[5]"] = aft_kg / LB
        fdm["aero/lift-scale"] = airframe.lift_scale
        fdm["aero/drag-scale"] = airframe.drag_scale
        fdm["aero/pitch-moment-offset"] = airframe.pitch_moment_offset
        fdm["fcs/motor-power-scale"] = airframe.motor_power_scale
        fdm["atmosphere/delta-T"] = atmosphere.isa_temperature_deviation_k * RANKINE_PER_K

    def _restart_in_wind(self, wind_W_mps: np.ndarray) -> None:
        """Re-initialise the trimmed still-air state inside a steady wind.

        JSBSim's run_ic() and trim reset the atmosphere's wind to the initial
        condition's, and its IC mixes wind and speeds in ways that are hard to
        control. So: trim in still air, then start again with the same attitude
        and air-relative velocity, the IC wind set, and the body-axis ground
        velocity = air velocity + wind (lastly set, so JSBSim keeps it).
        """
        fdm = self._fdm
        from landsim.frames import euler_to_R

        theta, phi, psi = fdm["attitude/theta-rad"], fdm["attitude/phi-rad"], fdm["attitude/psi-rad"]
        uvw_air = np.array([fdm["velocities/u-fps"], fdm["velocities/v-fps"], fdm["velocities/w-fps"]])
        n, e = self._W_to_ne(float(wind_W_mps[0]), float(wind_W_mps[1]))
        wind_ned_fps = np.array([n, e, float(wind_W_mps[2])]) / FT
        uvw_ground = uvw_air + euler_to_R(psi, theta, phi).T @ wind_ned_fps
        # ic/vw-dir-deg is the direction the wind blows towards (checked: 0 deg gives +north).
        fdm["ic/vw-mag-fps"] = float(math.hypot(wind_ned_fps[0], wind_ned_fps[1]))
        fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(wind_ned_fps[1], wind_ned_fps[0])) % 360.0
        fdm["ic/theta-rad"], fdm["ic/phi-rad"], fdm["ic/psi-true-rad"] = theta, phi, psi
        fdm["ic/u-fps"], fdm["ic/v-fps"], fdm["ic/w-fps"] = (float(v) for v in uvw_ground)
        if not fdm.run_ic():
            raise RuntimeError("JSBSim rejected the initial condition in wind")
        self.set_wind(wind_W_mps)

    def trim_controls(self) -> Controls:
        """The controls JSBSim's trim left in place (valid right after :meth:`reset`)."""
        fdm = self._fdm
        return Controls(
            elevator=fdm["fcs/elevator-cmd-norm"],
            aileron=fdm["fcs/aileron-cmd-norm"],
            rudder=fdm["fcs/rudder-cmd-norm"],
            throttle=fdm["fcs/throttle-cmd-norm[0]"],
        )

    def set_wind(self, wind_W_mps: np.ndarray) -> None:
        """Set the steady (non-turbulent) wind, velocity of the air in W, m/s."""
        n, e = self._W_to_ne(float(wind_W_mps[0]), float(wind_W_mps[1]))
        for node, v in zip(self._wind_nodes, (n, e, float(wind_W_mps[2]))):
            node.set_double_value(v / FT)

    def step(self, controls: Controls, *, steps: int = 1, inertial: list | None = None) -> TruthState:
        """Hold ``controls`` for up to ``steps`` physics steps (1/120 s each).

        Ground contact is checked after every physics step; the first contact
        of the landing gear (the touchdown) or of any other part ends the hold
        early, so the caller sees it at once. Between contact checks only the
        few properties they need are read; the full state is read at the end.

        ``inertial``: if a list is given, one tuple ``(t_s, p, q, r, f_x, f_y,
        f_z)`` is appended after every physics step -- the true body rates
        (rad/s) and specific force (m/s^2) in A, what an IMU senses.
        """
        e, a, r, thr = controls.elevator, controls.aileron, controls.rudder, controls.throttle
        if not (math.isfinite(e) and math.isfinite(a) and math.isfinite(r) and math.isfinite(thr)):
            raise ValueError(f"controls must be finite numbers, got {controls}")
        # Commands outside [-1, 1] are clipped to it.
        e, a, r, thr = (-1.0 if v < -1.0 else 1.0 if v > 1.0 else v for v in (e, a, r, thr))
        self.applied_controls = controls if (e, a, r, thr) == (controls.elevator, controls.aileron, controls.rudder,
                                                               controls.throttle) else Controls(e, a, r, thr)
        values = (e, a, r, max(thr, 0.0), max(-thr, 0.0), max(-thr, 0.0))
        for node, v in zip(self._ctrl_nodes, values):
            node.set_double_value(v)
        run = self._fdm.run
        wow_nodes = self._wow_nodes
        airborne = self.touchdown is None
        before = None
        for _ in range(steps):
            if airborne:
                before = [n.get_double_value() for n in self._touchdown_nodes]
            if not run():
                raise RuntimeError("JSBSim stopped unexpectedly")
            if inertial is not None:
                inertial.append(self._read_inertial())
            if any([node.get_double_value() > 0.5 for node in wow_nodes]) and (airborne or self._structure_touching()):
                break
        self._state = self._read_state()
        if airborne and self._state.on_ground:
            self._record_touchdown(before, self._state)
        return self._state

    def _read_inertial(self) -> tuple:
        t, p, q, r, fx, fy, fz = (n.get_double_value() for n in self._inertial_nodes)
        inv_m = 1.0 / self._mass_kg
        return (round(t, 9), p, q, r, fx * LBF * inv_m, fy * LBF * inv_m, fz * LBF * inv_m)

    def _structure_touching(self) -> bool:
        return any(self._wow_nodes[i].get_double_value() > 0.5 for i in self.structure_units)

    @property
    def state(self) -> TruthState:
        if self._state is None:
            raise RuntimeError("call reset() first")
        return self._state

    # ------------------------------------------------------------ internals
    def _read_state(self) -> TruthState:
        # Hot path (every physics step): plain floats, one pass over the nodes.
        (lat, lon, h, vn, ve, vd, phi, theta, psi, p, q, r, vt, alpha, beta, fx, fy, fz, wn, we, wd, de, da) = [
            n.get_double_value() * k for n, k in zip(self._read_nodes, self._to_si)
        ]
        c, s = self._c, self._s
        north = (lat - ORIGIN_LAT_RAD) * R_MERIDIAN_M
        east = (lon - ORIGIN_LON_RAD) * R_NORMAL_EAST_M
        yaw = (psi - self.runway_heading_rad + math.pi) % (2.0 * math.pi) - math.pi
        wow = [node.get_double_value() > 0.5 for node in self._wow_nodes]
        inv_m = 1.0 / self._mass_kg if self._mass_kg > 0 else 0.0
        return TruthState(
            t_s=round(self._time_node.get_double_value(), 9),
            pos_W_m=np.array((north * c + east * s, -north * s + east * c, -h)),
            vel_W_mps=np.array((vn * c + ve * s, -vn * s + ve * c, vd)),
            yaw_rad=yaw,
            pitch_rad=theta,
            roll_rad=phi,
            rate_A_radps=np.array((p, q, r)),
            airspeed_mps=vt,
            alpha_rad=alpha,
            beta_rad=beta,
            specific_force_A_mps2=np.array((fx * inv_m, fy * inv_m, fz * inv_m)),
            wind_W_mps=np.array((wn * c + we * s, -wn * s + we * c, wd)),
            surfaces_rad=np.array((de, da)),
            gear_wow=np.array([wow[i] for i in self.gear_units]),
            structure_contact=any([wow[i] for i in self.structure_units]),
            on_ground=any([wow[i] for i in self.gear_units]),
        )

    def _record_touchdown(self, before: list[float] | None, now: TruthState) -> None:
        # The sink rate, ground speed and airspeed at contact are the last
        # airborne step's (at the first WOW step the gear force has already
        # begun to slow the descent); ``before`` holds _TOUCHDOWN_READ then.
        if before is None:
            vn, ve, vd, vt = now.vel_W_mps[0], now.vel_W_mps[1], now.vel_W_mps[2], now.airspeed_mps
        else:
            vn, ve, vd, vt = (v * FT for v in before)
        self.touchdown = Touchdown(
            t_s=now.t_s,
            pos_W_m=now.pos_W_m.copy(),
            sink_rate_mps=float(vd),
            groundspeed_mps=float(math.hypot(vn, ve)),
            airspeed_mps=float(vt),
            pitch_rad=now.pitch_rad,
            roll_rad=now.roll_rad,
            yaw_rad=now.yaw_rad,
            gear_units=tuple(int(u) for u, w in zip(self.gear_units, now.gear_wow) if w),
        )
