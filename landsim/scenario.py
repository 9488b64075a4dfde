"""Approach scenarios: a TOML file, validated into frozen dataclasses.

A scenario names the runway, the approach geometry at the start, the wind and
turbulence, the sensor rates and the time limit. Built-ins live in
``landsim/scenarios/*.toml``; a user's own file is given by its path. The
schema below is the single source of truth: the loader, the error messages and
``python -m landsim scenarios --schema`` are all made from it.

Every value is checked: an unknown key, a wrong type, a value out of range or a
missing file raises :class:`ScenarioError` with one message that names the
field and says how to fix it. So is a combination that cannot be flown: a
runway that ends before its aim point, a start outside the approach box
(``[limits]``) or on the ground. The marker IDs of ``[faults]
occluded_markers`` are checked against the target by
:func:`check_occluded_markers` once the target is loaded (the target lives
above this module).
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from landsim.clock import PHYSICS_HZ
from landsim.paths import scenarios_dir
from landsim.profiles import PROFILES, CameraErrors, resolve_profile

__all__ = [
    "ScenarioError",
    "Scenario",
    "Runway",
    "Approach",
    "Wind",
    "Sensors",
    "Limits",
    "Faults",
    "Airframe",
    "Atmosphere",
    "NOMINAL_MASS_KG",
    "load_scenario",
    "builtin_scenarios",
    "schema_text",
    "scenario_data",
    "scenario_toml",
    "with_camera_profile",
    "SECTIONS",
    "start_height_m",
    "occluded_marker_ids",
    "check_occluded_markers",
    "START_CLEARANCE_M",
    "PHYSICS_HZ",
]



class ScenarioError(ValueError):
    """A scenario file or name that cannot be used; the message says why and how to fix it."""


def _spec(default, unit: str, doc: str, lo=None, hi=None, choices=None):
    """A schema field: default value, unit, one-line doc and allowed range."""
    return field(default=default, metadata={"unit": unit, "doc": doc, "lo": lo, "hi": hi, "choices": choices})


@dataclass(frozen=True)
class Runway:
    """The runway and the aim point. W frame origin = aim point = target centre."""

    heading_deg: float = _spec(0.0, "deg", "true heading of the landing direction", 0.0, 360.0)
    length_m: float = _spec(150.0, "m", "runway length", 30.0, 5000.0)
    width_m: float = _spec(12.0, "m", "runway width", 3.0, 100.0)
    threshold_to_aim_m: float = _spec(40.0, "m", "distance from the threshold to the aim point", 0.0, 1000.0)
    elevation_m: float = _spec(0.0, "m", "field elevation above mean sea level", -400.0, 4000.0)
    target: str = _spec("landing", "", "coded target painted at the aim point: built-in name (targets/) or .toml path")


@dataclass(frozen=True)
class Approach:
    """The approach: glide path and the aircraft's state at the start."""

    glide_path_deg: float = _spec(5.0, "deg", "glide-path angle to the aim point", 2.0, 12.0)
    distance_m: float = _spec(400.0, "m", "initial distance before the aim point, along the runway axis", 50.0, 5000.0)
    height_offset_m: float = _spec(0.0, "m", "initial height above (+) or below (-) the glide path", -50.0, 50.0)
    lateral_offset_m: float = _spec(0.0, "m", "initial offset right (+) or left (-) of the centre line", -200.0, 200.0)
    heading_error_deg: float = _spec(0.0, "deg", "initial heading minus runway heading", -45.0, 45.0)
    airspeed_mps: float = _spec(14.0, "m/s", "initial and commanded approach airspeed (true)", 11.0, 30.0)


@dataclass(frozen=True)
class Wind:
    """Steady wind, discrete gusts and turbulence."""

    speed_mps: float = _spec(0.0, "m/s", "steady wind speed", 0.0, 25.0)
    from_deg: float = _spec(0.0, "deg", "true direction the wind blows from", 0.0, 360.0)
    gust_mps: float = _spec(0.0, "m/s", "peak of random 1-cosine gusts along the wind direction", 0.0, 15.0)
    gust_interval_s: float = _spec(8.0, "s", "mean time between gusts (Poisson)", 1.0, 600.0)
    gust_length_s: float = _spec(3.0, "s", "duration of one gust", 0.5, 30.0)
    turbulence: str = _spec("none", "", "milspec: MIL-F-8785C low-altitude model on the height above ground (landsim's); tustin: JSBSim's, on the altitude above sea level (fields near sea level only)", choices=("none", "milspec", "tustin"))
    turbulence_w20_mps: float = _spec(0.0, "m/s", "wind speed at 6 m (20 ft) that sets the low-altitude turbulence intensity", 0.0, 25.0)
    turbulence_severity: int = _spec(3, "", "MIL-F-8785C probability-of-exceedance index (1 light .. 7 extreme) of JSBSim's tustin model above 600 m ASL", 1, 7)
    turbulence_seed: int = _spec(-1, "", "seed of the turbulence generator; -1 derives it from the run seed", -1, 2**31 - 1)


@dataclass(frozen=True)
class Sensors:
    """Sensor and control rates in Hz; each must divide the physics rate (120 Hz).

    GNSS and camera are polled at control steps, so neither may exceed
    ``control_hz``; the camera's period must also be a whole number of
    control periods. A GNSS rate that does not nest with ``control_hz`` (24 Hz
    GNSS, 40 Hz control) is kept on average: a fix is taken at the first
    control step at or after each due time. The IMU is fed every physics step.
    """

    control_hz: int = _spec(40, "Hz", "rate at which the controller is asked for new commands (held in between)", 1, PHYSICS_HZ)
    imu_hz: int = _spec(120, "Hz", "IMU sample rate", 1, PHYSICS_HZ)
    camera_hz: int = _spec(20, "Hz", "camera frame rate", 1, PHYSICS_HZ)
    gnss_hz: int = _spec(5, "Hz", "GNSS fix rate", 1, PHYSICS_HZ)
    vision_range_m: float = _spec(150.0, "m", "slant range to the target below which the camera is used", 10.0, 2000.0)
    camera_latency_s: float = _spec(0.05, "s", "delay from taking an image to its vision fix reaching the filter", 0.0, 0.4)


@dataclass(frozen=True)
class Limits:
    """When an episode ends."""

    time_s: float = _spec(120.0, "s", "time limit (timeout)", 1.0, 3600.0)
    max_lateral_m: float = _spec(150.0, "m", "approach box: largest distance from the centre line in the air", 10.0, 5000.0)
    max_height_m: float = _spec(300.0, "m", "approach box: largest height above the runway", 10.0, 5000.0)
    hard_touchdown_mps: float = _spec(2.0, "m/s", "sink rate at first gear contact above which the touchdown is a crash", 0.5, 10.0)


@dataclass(frozen=True)
class Faults:
    """Faults injected into the estimation loop (``--estimate``); times < 0 switch a fault off."""

    camera_outage_start_s: float = _spec(-1.0, "s", "start of a camera outage (no vision fixes)", -1.0, 3600.0)
    camera_outage_length_s: float = _spec(0.0, "s", "length of the camera outage", 0.0, 600.0)
    occluded_markers: str = _spec("", "", "comma-separated IDs of markers that are never seen, e.g. \"21,22\"")
    wrong_fix_time_s: float = _spec(-1.0, "s", "time of the first wrong vision fix, rotated by wrong_fix_deg (an outlier)", -1.0, 3600.0)
    wrong_fix_deg: float = _spec(10.0, "deg", "rotation of the wrong fixes about the body x axis", 0.0, 90.0)
    wrong_fix_count: int = _spec(1, "", "wrong fixes in a row from wrong_fix_time_s (a burst: the same wrong rotation, "
                                 "as a misdecoded marker or a reflection held over several frames)", 1, 1000)
    imu_bias_step_time_s: float = _spec(-1.0, "s", "time of a step in the gyro biases", -1.0, 3600.0)
    imu_gyro_bias_step_dps: float = _spec(0.3, "deg/s", "size of the gyro bias step, on each axis", -20.0, 20.0)
    accel_bias_step_time_s: float = _spec(-1.0, "s", "time of a step in the accelerometer biases", -1.0, 3600.0)
    accel_bias_step_mps2: float = _spec(0.3, "m/s^2", "size of the accelerometer bias step, on each axis", -5.0, 5.0)
    gnss_outage_start_s: float = _spec(-1.0, "s", "start of a GNSS outage (no fixes)", -1.0, 3600.0)
    gnss_outage_length_s: float = _spec(10.0, "s", "length of the GNSS outage", 0.0, 3600.0)
    gnss_jump_time_s: float = _spec(-1.0, "s", "time the GNSS position jumps by gnss_jump_m across the runway "
                                    "(W y: a multipath or a lost correction)", -1.0, 3600.0)
    gnss_jump_m: float = _spec(15.0, "m", "size of the GNSS position jump", -1000.0, 1000.0)
    gnss_jump_length_s: float = _spec(20.0, "s", "how long the jumped position lasts", 0.0, 3600.0)
    baro_drift_start_s: float = _spec(-1.0, "s", "start of a barometer drift (a ramp in its bias)", -1.0, 3600.0)
    baro_drift_mps: float = _spec(0.1, "m/s", "rate of the barometer drift", -10.0, 10.0)
    imu_dropout_start_s: float = _spec(-1.0, "s", "start of an IMU dropout (no samples reach the filter, which "
                                       "coasts on the last one)", -1.0, 3600.0)
    imu_dropout_length_s: float = _spec(0.5, "s", "length of the IMU dropout", 0.0, 10.0)
    camera_freeze_start_s: float = _spec(-1.0, "s", "start of a frozen camera (the last image delivered again, "
                                         "with new time stamps and encoder angles)", -1.0, 3600.0)
    camera_freeze_length_s: float = _spec(1.0, "s", "length of the frozen camera", 0.0, 600.0)


#: The X8's take-off mass as aircraft/x8/x8.xml defines it, kg: Gryte 2018's
#: 3.364 kg flying airframe (battery and avionics) + 0.40 kg camera + 0.35 kg gear.
NOMINAL_MASS_KG = 4.114


@dataclass(frozen=True)
class Airframe:
    """The aircraft as loaded and as it really flies: mass and balance, and
    errors of the aerodynamic and motor model (for robustness testing). The
    defaults are aircraft/x8 exactly; the dynamics applies them before the trim.

    What the operator knows and the autopilot may use: ``mass_kg`` (the
    aircraft is weighed; and ``[atmosphere]``, the outside air temperature).
    What a controller must not read: ``cg_offset_m`` (the aircraft is
    balanced to its design CG; this is the error of that) and the model
    errors ``lift_scale``, ``drag_scale``, ``pitch_moment_offset`` and
    ``motor_power_scale``, which nobody knows.

    Ranges. Mass: from about Gryte 2018's 3.364 kg flying X8 (no camera, no
    gear) to the ~5 kg maximum take-off weight of X8 build logs
    (au.tono.my/log/20130328-airframe-assembly.html). CG: the X8's static
    margin is -C_m_alpha / C_L_alpha = 0.4629 / 4.0203 = 11.5 % of the 0.357 m
    chord (the neutral point 4.1 cm behind the CG, Gryte's coefficients); +-2
    cm (5.6 % MAC) keeps at least 5.9 % MAC of static margin aft and, forward,
    the trim at 12 m/s within about -20 of the +-30 deg elevon travel. Lift
    and drag: the two published data sets of this aircraft differ by this
    much (aircraft/x8/x8.xml, AERODYNAMICS): NTNU's CFD lift at 10 deg is 7 %
    below Gryte's, its C_L_max 4 % above the model's, its L/D max 17 against
    the model's 11.9 (drag ~30 % apart); the bounds are wider, for stress
    tests. The X8 glides at 5 deg at 14 m/s with the motor at idle, so less
    drag (below ~0.9 x) or more lift makes the built-in 5 deg approaches
    untrimmable (negative thrust needed: a TrimError). C_m offset: 0.01 is
    2.5 deg of elevon trim (C_m_delta_e = -0.2292), the bounds +-0.05 (12.5
    deg) a badly rigged wing (chosen, no source). Motor: chosen, not measured: 0.5 .. 1.5 of the model's 600 W
    (a 4S pack sags from 16.8 V to ~14.8 V under load; the X8 build logs use
    600-900 W motors, Engines/x8_motor.xml).
    """

    mass_kg: float = _spec(NOMINAL_MASS_KG, "kg", "take-off mass (the aircraft as weighed); the change from 4.114 kg is carried in the centre pod, centred on the CG: 3.4 ~ Gryte 2018's flying X8 without camera and gear, 5.0 ~ the X8's maximum take-off weight (build logs)", 3.4, 5.0)
    cg_offset_m: float = _spec(0.0, "m", "CG shift along body x from aircraft/x8's CG (+ forward); +-2 cm = +-5.6 % MAC of the 11.5 % MAC static margin (Gryte 2018's C_m_alpha / C_L_alpha)", -0.02, 0.02)
    lift_scale: float = _spec(1.0, "", "model error: multiplies C_L (every lift term, C_L_max too); NTNU's CFD and Gryte's C_L differ by ~7 %", 0.7, 1.3)
    drag_scale: float = _spec(1.0, "", "model error: multiplies C_D (every drag term); NTNU's CFD L/D max 17 against the model's 11.9", 0.5, 2.0)
    pitch_moment_offset: float = _spec(0.0, "", "model error: added to C_m (C_m_0 = 0.02275); 0.01 = 2.5 deg of elevon trim", -0.05, 0.05)
    motor_power_scale: float = _spec(1.0, "", "model error: multiplies the motor's power and torque limit (600 W, 1.0 N m), e.g. battery sag", 0.5, 1.5)


@dataclass(frozen=True)
class Atmosphere:
    """The day's air: JSBSim's standard atmosphere (ISA, ICAO Doc 7488) with
    the temperature deviation dT added at every altitude. The sea-level
    pressure stays ISA's and the pressure falls with height through the
    warmer (or colder) air, so the density ratio at a field of elevation h
    is sigma = (1 - L h / (T0 + dT))^5.25588 * T0 / (T0 + dT - L h), with
    T0 = 288.15 K and L = 0.0065 K/m (at dT = 0 ISA's (1 - L h / T0)^4.25588).
    At a sea-level field the density falls by the ideal-gas ratio
    T0 / (T0 + dT) (0.935 for +20 K); at a 1500 m field by less (to 0.944
    of ISA's density there for +20 K), the warmer column below keeping the
    pressure up.
    Bounds +-40 K: -25 .. +55 deg C at a sea-level field, past the coldest
    and hottest days flown (chosen, no source)."""

    isa_temperature_deviation_k: float = _spec(0.0, "K", "outside air temperature minus ISA's at the same altitude (ISA: 15 deg C at sea level, -6.5 K/km; the sea-level pressure stays ISA's); +20 K lowers the density at a sea-level field by 6.5 %", -40.0, 40.0)


_SECTIONS: dict[str, type] = {
    "runway": Runway,
    "approach": Approach,
    "wind": Wind,
    "sensors": Sensors,
    "limits": Limits,
    "faults": Faults,
    "airframe": Airframe,
    "atmosphere": Atmosphere,
    # the camera's error sources: `profile` names a set (landsim.profiles), the other keys override it
    "camera_errors": CameraErrors,
}


@dataclass(frozen=True)
class Scenario:
    """A complete, validated scenario."""

    name: str
    description: str
    seed: int
    runway: Runway
    approach: Approach
    wind: Wind
    sensors: Sensors
    limits: Limits
    faults: Faults = Faults()
    airframe: Airframe = Airframe()
    atmosphere: Atmosphere = Atmosphere()
    camera_errors: CameraErrors = CameraErrors()  #: the camera's error sources (profile + overrides, resolved)
    source: str = ""  #: file the scenario was read from

    @property
    def crosswind_mps(self) -> float:
        """Steady crosswind component, positive from the right of the landing direction."""
        rel = math.radians(self.wind.from_deg - self.runway.heading_deg)
        return self.wind.speed_mps * math.sin(rel)

    @property
    def headwind_mps(self) -> float:
        """Steady headwind component (negative: tailwind)."""
        rel = math.radians(self.wind.from_deg - self.runway.heading_deg)
        return self.wind.speed_mps * math.cos(rel)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (for summary.json)."""
        return dataclasses.asdict(self)


def _type_name(t) -> str:
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false"}[t]


def _check_value(where: str, f: dataclasses.Field, value: Any) -> Any:
    """Type- and range-check one value against its schema field; return it converted."""
    meta = f.metadata
    want = f.type if isinstance(f.type, type) else {"float": float, "int": int, "str": str, "bool": bool}[f.type]
    unit = f" {meta['unit']}" if meta["unit"] else ""
    ok = (
        (want is float and isinstance(value, (int, float)) and not isinstance(value, bool))
        or (want is int and isinstance(value, int) and not isinstance(value, bool))
        or (want is str and isinstance(value, str))
        or (want is bool and isinstance(value, bool))
    )
    if not ok:
        raise ScenarioError(
            f"{where} = {value!r} has the wrong type: it must be {_type_name(want)}{unit} ({meta['doc']}); "
            f"for example `{f.name} = {f.default!r}`"
        )
    if want is bool:
        return value
    if want is float:
        value = float(value)
        if not math.isfinite(value):
            raise ScenarioError(f"{where} = {value!r} must be a finite number{unit}")
    if meta["choices"] is not None and value not in meta["choices"]:
        raise ScenarioError(f"{where} = {value!r} is not allowed: use one of {', '.join(map(repr, meta['choices']))}")
    lo, hi = meta["lo"], meta["hi"]
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ScenarioError(f"{where} = {value!r} is out of range: it must be between {lo} and {hi}{unit} ({meta['doc']})")
    return value


def _unknown_key(where: str, key: str, known: list[str]) -> ScenarioError:
    close = difflib.get_close_matches(key, known, n=1)
    hint = f"did you mean '{close[0]}'? " if close else ""
    return ScenarioError(f"unknown key '{key}' in {where}: {hint}allowed keys are {', '.join(known)}")


def _build_section(section: str, cls: type, table: Any):
    where = f"[{section}]"
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table (a `[{section}]` header followed by `key = value` lines)")
    known = {f.name: f for f in fields(cls)}
    values = {}
    for key, value in table.items():
        if key not in known:
            raise _unknown_key(where, key, list(known))
        values[key] = _check_value(f"{where} {key}", known[key], value)
    if cls is CameraErrors:  # a named profile, then the keys given override it
        return resolve_profile(values.pop("profile", "ideal"), values)
    return cls(**values)


#: Lowest start height of the CG above the runway, m: the X8's wheels hang
#: 0.26 m below its CG, so a start below this is on (or in) the ground.
START_CLEARANCE_M = 1.0


def start_height_m(approach: Approach) -> float:
    """Height of the CG above the runway at the start, m (as ``Simulation.initial_condition`` places it)."""
    return approach.distance_m * math.tan(math.radians(approach.glide_path_deg)) + approach.height_offset_m


def _check_start(runway: Runway, approach: Approach, limits: Limits) -> None:
    """Reject a runway and a start that cannot be flown: the aim point beyond the
    runway end, a start outside the approach box or on the ground."""
    if runway.length_m <= runway.threshold_to_aim_m:
        raise ScenarioError(
            f"[runway] length_m = {runway.length_m:g} m must be longer than [runway] threshold_to_aim_m = "
            f"{runway.threshold_to_aim_m:g} m (the aim point would lie beyond the runway end): "
            "lengthen the runway or move the aim point towards the threshold"
        )
    if abs(approach.lateral_offset_m) >= limits.max_lateral_m:
        raise ScenarioError(
            f"[approach] lateral_offset_m = {approach.lateral_offset_m:g} m starts outside the approach box "
            f"([limits] max_lateral_m = {limits.max_lateral_m:g} m): make |lateral_offset_m| smaller than max_lateral_m"
        )
    h = start_height_m(approach)
    where = (f"the start height ([approach] distance_m * tan(glide_path_deg) + height_offset_m = "
             f"{approach.distance_m:g} * tan({approach.glide_path_deg:g} deg) {'-' if approach.height_offset_m < 0 else '+'} "
             f"{abs(approach.height_offset_m):g} = {h:.2f} m)")
    if h >= limits.max_height_m:
        raise ScenarioError(
            f"{where} is not below [limits] max_height_m = {limits.max_height_m:g} m: the approach box must be "
            "higher than the start; raise max_height_m or start lower"
        )
    if h <= START_CLEARANCE_M:
        raise ScenarioError(
            f"{where} is at or below the ground: it must be above {START_CLEARANCE_M:g} m; "
            "raise height_offset_m, distance_m or glide_path_deg"
        )


def occluded_marker_ids(faults: Faults) -> tuple[int, ...]:
    """The IDs of ``[faults] occluded_markers``, in the order given.

    Raises:
        ScenarioError: a part that is not a non-negative ASCII integer.
    """
    ids = []
    for part in filter(None, (p.strip() for p in faults.occluded_markers.split(","))):
        if not (part.isascii() and part.isdigit()):
            raise ScenarioError(
                f"[faults] occluded_markers = {faults.occluded_markers!r}: {part!r} is not a marker ID; "
                "give comma-separated integers (digits 0-9), e.g. \"21,22\""
            )
        ids.append(int(part))
    return tuple(ids)


def check_occluded_markers(scenario: Scenario, marker_ids) -> None:
    """Check ``[faults] occluded_markers`` against the IDs of the scenario's
    target (``[runway] target``; its ``marker_ids``: the caller loads it).

    Raises:
        ScenarioError: an ID that is not on the target (the message lists the valid ones).
    """
    valid = sorted(int(i) for i in marker_ids)
    wrong = [i for i in occluded_marker_ids(scenario.faults) if i not in valid]
    if wrong:
        runs: list[list[int]] = []
        for i in valid:
            if runs and i == runs[-1][-1] + 1:
                runs[-1].append(i)
            else:
                runs.append([i])
        listed = ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 2 else ", ".join(map(str, r)) for r in runs)
        raise ScenarioError(
            f"[faults] occluded_markers = {scenario.faults.occluded_markers!r}: "
            f"{', '.join(map(str, wrong))} {'is' if len(wrong) == 1 else 'are'} not on the target "
            f"{scenario.runway.target!r} ([runway] target); its marker IDs are {listed}"
        )


def scenario_from_dict(data: dict[str, Any], *, name: str, source: str = "") -> Scenario:
    """Validate a parsed TOML document into a :class:`Scenario`."""
    top = {"name", "description", "seed", *_SECTIONS}
    for key in data:
        if key not in top:
            raise _unknown_key("the top level", key, sorted(top))
    sections = {s: _build_section(s, cls, data.get(s, {})) for s, cls in _SECTIONS.items()}
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise ScenarioError(f"description = {desc!r} must be a string")
    nm = data.get("name", name)
    if not isinstance(nm, str) or not nm:
        raise ScenarioError(f"name = {nm!r} must be a non-empty string")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**63:
        raise ScenarioError(f"seed = {seed!r} must be a non-negative integer")
    sensors: Sensors = sections["sensors"]
    for f in fields(Sensors):
        if f.name.endswith("_hz") and PHYSICS_HZ % getattr(sensors, f.name):
            divisors = [d for d in range(1, PHYSICS_HZ + 1) if PHYSICS_HZ % d == 0]
            raise ScenarioError(
                f"[sensors] {f.name} = {getattr(sensors, f.name)} does not divide the physics rate "
                f"({PHYSICS_HZ} Hz): use one of {', '.join(map(str, divisors))}"
            )
    # GNSS and camera are polled once per control step (the IMU every physics step): neither can be faster
    for key, what in (("gnss_hz", "GNSS fixes"), ("camera_hz", "camera frames")):
        if getattr(sensors, key) > sensors.control_hz:
            raise ScenarioError(
                f"[sensors] {key} = {getattr(sensors, key)} is above control_hz = {sensors.control_hz}: {what} are "
                f"taken at control steps, so at most control_hz a second; use {key} <= {sensors.control_hz} "
                f"or raise control_hz to at least {getattr(sensors, key)}"
            )
    if (PHYSICS_HZ // sensors.camera_hz) % (PHYSICS_HZ // sensors.control_hz):
        raise ScenarioError(
            f"[sensors] camera_hz = {sensors.camera_hz} must divide control_hz = {sensors.control_hz} "
            "(frames are taken between control steps): e.g. camera_hz = 20 with control_hz = 40"
        )
    occluded_marker_ids(sections["faults"])  # raises on anything but comma-separated ASCII integers
    if 0.0 <= sections["faults"].imu_dropout_start_s < 1.0 / sensors.imu_hz:
        raise ScenarioError(
            f"[faults] imu_dropout_start_s = {sections['faults'].imu_dropout_start_s}: the filter coasts through a "
            f"dropout on the last IMU sample, and there is none before {1.0 / sensors.imu_hz:.4f} s (the second "
            "sample): start it later, or -1 for none"
        )
    _check_start(sections["runway"], sections["approach"], sections["limits"])
    wind: Wind = sections["wind"]
    if wind.turbulence != "none" and wind.turbulence_w20_mps == 0.0:
        raise ScenarioError(
            f"[wind] turbulence = {wind.turbulence!r} needs turbulence_w20_mps > 0 (it sets the intensity near the "
            "ground); set it, e.g. `turbulence_w20_mps = 5.0`, or use turbulence = \"none\""
        )
    return Scenario(name=nm, description=desc, seed=seed, source=source, **sections)


#: The sections of a scenario file and their dataclasses, in file order.
SECTIONS = _SECTIONS


def scenario_data(scenario: Scenario) -> dict[str, Any]:
    """The scenario as the document a TOML file holds (no ``source``):
    ``scenario_from_dict(scenario_data(s), name=s.name)`` gives ``s`` back."""
    data: dict[str, Any] = {"name": scenario.name, "description": scenario.description, "seed": scenario.seed}
    for section in _SECTIONS:
        data[section] = dataclasses.asdict(getattr(scenario, section))
    # the camera errors as their profile and what differs from it (what a file would say)
    errors = data["camera_errors"]
    named = dataclasses.asdict(PROFILES[errors["profile"]])
    data["camera_errors"] = {k: v for k, v in errors.items() if k == "profile" or v != named[k]}
    return data


def with_camera_profile(scenario: Scenario, name: str) -> Scenario:
    """The scenario with camera error profile ``name`` (landsim.profiles); the
    scenario's own ``[camera_errors]`` overrides still apply on top of it."""
    if name not in PROFILES:
        raise ScenarioError(f"camera error profile {name!r} is unknown: use one of {', '.join(PROFILES)}")
    data = scenario_data(scenario)
    data["camera_errors"]["profile"] = name
    return scenario_from_dict(data, name=scenario.name, source=scenario.source)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)  # the shortest text that reads back as the same double
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # JSON's string escapes are TOML basic-string escapes
    raise TypeError(f"cannot write {v!r} to a scenario file")


def scenario_toml(scenario: Scenario, *, comment: str = "") -> str:
    """The scenario as a complete TOML file (every key written, floats exact),
    with ``comment`` as leading ``#`` lines: :func:`load_scenario` on it gives
    the same scenario (but its ``source``)."""
    lines = [f"# {line}".rstrip() for line in comment.splitlines()]
    data = scenario_data(scenario)
    for key in ("name", "description", "seed"):
        lines.append(f"{key} = {_toml_value(data[key])}")
    for section in _SECTIONS:
        lines += ["", f"[{section}]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in data[section].items()]
    return "\n".join(lines) + "\n"


def builtin_scenarios() -> dict[str, Path]:
    """Names and files of the built-in scenarios."""
    return {p.stem: p for p in sorted(scenarios_dir().glob("*.toml"))}


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name (``"nominal"``) or a TOML file by path.

    Raises:
        ScenarioError: unknown name, missing or unreadable file, invalid TOML,
            or any invalid field (the message names it and the fix).
    """
    text = str(name_or_path)
    builtins = builtin_scenarios()
    if text in builtins:
        path = builtins[text]
    else:
        path = Path(text)
        if not path.suffix == ".toml" and not path.exists():
            raise ScenarioError(
                f"no built-in scenario named '{text}' and no such file: use one of {', '.join(builtins)} "
                "(`python -m landsim scenarios` lists them) or the path of a .toml file"
            )
        if not path.is_file():
            raise ScenarioError(f"scenario file '{path}' does not exist: check the path")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario file '{path}' is not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"cannot read scenario file '{path}': {exc}") from None
    try:
        return scenario_from_dict(data, name=path.stem, source=str(path))
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def schema_text() -> str:
    """The scenario schema as a Markdown table (README and ``scenarios --schema``)."""
    lines = ["| key | type | default | unit | range | meaning |", "| --- | --- | --- | --- | --- | --- |"]
    lines.append("| `name` | string | file name | | | scenario name |")
    lines.append("| `description` | string | \"\" | | | one line shown by `landsim scenarios` |")
    lines.append("| `seed` | integer | 0 | | >= 0 | default run seed (`--seed` overrides) |")
    for section, cls in _SECTIONS.items():
        for f in fields(cls):
            m = f.metadata
            if m["choices"]:
                rng = " / ".join(m["choices"])
            elif m["lo"] is not None:
                rng = f"{m['lo']} .. {m['hi']}"
            else:
                rng = ""
            tname = f.type if isinstance(f.type, str) else f.type.__name__
            lines.append(f"| `[{section}] {f.name}` | {tname} | {f.default!r} | {m['unit']} | {rng} | {m['doc']} |")
    return "\n".join(lines)
