"""Per-episode random changes to a scenario (:class:`Randomization`), drawn
from a seeded generator: shared by the Gymnasium env (drawn at each reset
from its ``np_random``) and by campaigns (``[randomization]`` of a campaign
spec, drawn from the episode's own stream).

It sits just above the scenario schema, below everything that flies, so
that the env and the campaign machinery use one definition.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any

import numpy as np

from landsim.scenario import Scenario

__all__ = ["Randomization"]


def _range(name: str, value, lo: float, hi: float) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"Randomization.{name} = {value!r} must be a pair (low, high) of numbers") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a > b:
        raise ValueError(f"Randomization.{name} = {value!r}: need finite low <= high")
    if a < lo or b > hi:
        raise ValueError(f"Randomization.{name} = {value!r} is outside the allowed range [{lo:g}, {hi:g}]")
    return a, b


@dataclass(frozen=True)
class Randomization:
    """Per-reset random changes to the scenario, drawn from the env's ``np_random``.

    Every range ``(low, high)`` is drawn uniformly and ADDED to the scenario's
    value; ``(0, 0)`` leaves it unchanged. The default changes nothing;
    :meth:`mild` is a documented mild set of approach and wind changes,
    :meth:`airframe` a set of airframe and atmosphere changes for robustness
    testing. Results are clipped to the scenario schema's ranges (e.g.
    distance >= 50 m, airspeed 11..30 m/s, mass 3.4..5.0 kg).

    ===========================  ======  =================  ==============  ==============  ===========================================
    field                        unit    allowed range      mild()          airframe()      changes (all additive)
    ===========================  ======  =================  ==============  ==============  ===========================================
    distance_m                   m       -1000 .. 1000      -50 .. 50       0               [approach] distance_m
    height_offset_m              m       -30 .. 30          -5 .. 5         0               [approach] height_offset_m
    lateral_offset_m             m       -100 .. 100        -10 .. 10       0               [approach] lateral_offset_m
    heading_error_deg            deg     -30 .. 30          -5 .. 5         0               [approach] heading_error_deg
    airspeed_mps                 m/s     -3 .. 6            -1 .. 1         0               [approach] airspeed_mps
    wind_speed_mps               m/s     0 .. 12            0 .. 3          0               [wind] speed_mps
    wind_from_deg                deg     -180 .. 180        -180 .. 180     0               [wind] from_deg (mod 360)
    turbulence_probability       1       0 .. 1             0.25            0               see below
    turbulence_w20_mps           m/s     0 .. 10 (>0 used)  1 .. 3          0               see below
    mass_kg                      kg      -1.6 .. 1.6        0               -0.5 .. 0.7     [airframe] mass_kg (3.6 .. 4.8 kg from 4.114)
    cg_offset_m                  m       -0.04 .. 0.04      0               -0.01 .. 0.01   [airframe] cg_offset_m (+ forward)
    lift_scale                   1       -0.6 .. 0.6        0               -0.1 .. 0.05    [airframe] lift_scale
    drag_scale                   1       -1.5 .. 1.5        0               0.05 .. 0.3     [airframe] drag_scale
    pitch_moment_offset          1       -0.1 .. 0.1        0               -0.01 .. 0.01   [airframe] pitch_moment_offset
    motor_power_scale            1       -1 .. 1            0               -0.2 .. 0.1     [airframe] motor_power_scale
    isa_temperature_deviation_k  K       -80 .. 80          0               -15 .. 25       [atmosphere] isa_temperature_deviation_k
    ===========================  ======  =================  ==============  ==============  ===========================================

    Turbulence: with probability ``turbulence_probability`` an episode gets
    MIL-F-8785C turbulence (``[wind] turbulence = "milspec"``) with
    ``turbulence_w20_mps`` drawn from its range (an absolute value, not an
    offset); otherwise the scenario's own turbulence setting is kept.

    Why :meth:`airframe`'s ranges (the scenario schema's ``[airframe]`` and
    ``[atmosphere]`` docs give the sources of the outer bounds): the loaded
    mass from a battery or payload ~0.5 kg lighter to 0.7 kg heavier than
    aircraft/x8's 4.114 kg (4.8 kg stays below the ~5 kg maximum take-off
    weight of X8 build logs); the CG balanced to within 1 cm (2.8 % of the
    chord, a quarter of the 11.5 % static margin); lift -10 .. +5 % (NTNU's
    CFD lift of the X8 is 7 % below Gryte 2018's at 10 deg, its C_L_max 4 %
    above the model's); drag +5 .. +30 % (the model has no drag for the
    gear legs, wheels and camera gimbal landsim adds, so the real aircraft
    has more, not less: at least a few per cent of the approach drag,
    estimated; 30 % is about how far the CFD's L/D max of 17 and the
    model's 11.9 lie apart); a C_m error of +-0.01 (+-2.5 deg of elevon
    trim); motor power -20 .. +10 % (battery sag and the spread of motors
    and ESCs, chosen); and days from 0 to 40 deg C at a sea-level field (ISA -15 ..
    +25 K). Of these the operator knows the mass (the aircraft is weighed)
    and the temperature (the OAT): a controller may read ``[airframe]
    mass_kg`` and ``[atmosphere]`` from the scenario, never the CG error or
    the model errors. The X8's idle glide is just
    5 deg at 14 m/s, so an airframe that glides flatter (more lift, less
    drag: drag_scale below ~0.9, or below ~1.0 with lift_scale 1.1) cannot
    be trimmed on the built-in 5 deg approaches (it would need negative
    thrust, a TrimError); airframe()'s ranges stay clear of that (none of
    1,000 draws on each built-in scenario, with and without mild(), failed).

    Draws: every reset draws the same 9 values from ``rng`` in the same
    order whatever the ranges (distance, height, lateral, heading, airspeed,
    wind speed, wind direction, turbulence switch, w20), so a seed gives the
    same episode for the same settings. The 7 airframe and atmosphere values
    are drawn, in the order of the table, from a second generator made from
    ``rng``'s state (a SHA-256 of it) without drawing from ``rng`` itself:
    ``rng`` advances exactly as it did before these fields existed, so an
    env's later episodes (whose seeds it draws from the same ``np_random``)
    and every existing configuration are unchanged, and switching the
    airframe ranges on or off changes no other draw.
    """

    distance_m: tuple[float, float] = (0.0, 0.0)
    height_offset_m: tuple[float, float] = (0.0, 0.0)
    lateral_offset_m: tuple[float, float] = (0.0, 0.0)
    heading_error_deg: tuple[float, float] = (0.0, 0.0)
    airspeed_mps: tuple[float, float] = (0.0, 0.0)
    wind_speed_mps: tuple[float, float] = (0.0, 0.0)
    wind_from_deg: tuple[float, float] = (0.0, 0.0)
    turbulence_probability: float = 0.0
    turbulence_w20_mps: tuple[float, float] = (0.0, 0.0)
    mass_kg: tuple[float, float] = (0.0, 0.0)
    cg_offset_m: tuple[float, float] = (0.0, 0.0)
    lift_scale: tuple[float, float] = (0.0, 0.0)
    drag_scale: tuple[float, float] = (0.0, 0.0)
    pitch_moment_offset: tuple[float, float] = (0.0, 0.0)
    motor_power_scale: tuple[float, float] = (0.0, 0.0)
    isa_temperature_deviation_k: tuple[float, float] = (0.0, 0.0)

    _ALLOWED = MappingProxyType(
        {
            "distance_m": (-1000.0, 1000.0),
            "height_offset_m": (-30.0, 30.0),
            "lateral_offset_m": (-100.0, 100.0),
            "heading_error_deg": (-30.0, 30.0),
            "airspeed_mps": (-3.0, 6.0),
            "wind_speed_mps": (0.0, 12.0),
            "wind_from_deg": (-180.0, 180.0),
            "turbulence_w20_mps": (0.0, 10.0),
            "mass_kg": (-1.6, 1.6),
            "cg_offset_m": (-0.04, 0.04),
            "lift_scale": (-0.6, 0.6),
            "drag_scale": (-1.5, 1.5),
            "pitch_moment_offset": (-0.1, 0.1),
            "motor_power_scale": (-1.0, 1.0),
            "isa_temperature_deviation_k": (-80.0, 80.0),
        }
    )
    #: The airframe and atmosphere fields, in draw order: field -> (section, scenario key).
    _AIRFRAME = MappingProxyType(
        {
            "mass_kg": ("airframe", "mass_kg"),
            "cg_offset_m": ("airframe", "cg_offset_m"),
            "lift_scale": ("airframe", "lift_scale"),
            "drag_scale": ("airframe", "drag_scale"),
            "pitch_moment_offset": ("airframe", "pitch_moment_offset"),
            "motor_power_scale": ("airframe", "motor_power_scale"),
            "isa_temperature_deviation_k": ("atmosphere", "isa_temperature_deviation_k"),
        }
    )

    def __post_init__(self) -> None:
        for name, (lo, hi) in self._ALLOWED.items():
            object.__setattr__(self, name, _range(name, getattr(self, name), lo, hi))
        p = self.turbulence_probability
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 <= float(p) <= 1.0:
            raise ValueError(f"Randomization.turbulence_probability = {p!r} must be a number in [0, 1]")
        object.__setattr__(self, "turbulence_probability", float(p))
        if self.turbulence_probability > 0.0 and self.turbulence_w20_mps[0] <= 0.0:
            raise ValueError(
                "Randomization.turbulence_w20_mps must be > 0 when turbulence_probability > 0 "
                f"(got {self.turbulence_w20_mps}): e.g. (1.0, 3.0)"
            )

    @classmethod
    def mild(cls) -> "Randomization":
        """The mild set of the table above."""
        return cls(
            distance_m=(-50.0, 50.0),
            height_offset_m=(-5.0, 5.0),
            lateral_offset_m=(-10.0, 10.0),
            heading_error_deg=(-5.0, 5.0),
            airspeed_mps=(-1.0, 1.0),
            wind_speed_mps=(0.0, 3.0),
            wind_from_deg=(-180.0, 180.0),
            turbulence_probability=0.25,
            turbulence_w20_mps=(1.0, 3.0),
        )

    @classmethod
    def airframe(cls, base: "Randomization | None" = None) -> "Randomization":
        """The airframe and atmosphere set of the table above, on top of
        ``base``'s other ranges (default: none), e.g.
        ``Randomization.airframe(Randomization.mild())``."""
        return dataclasses.replace(
            base if base is not None else cls(),
            mass_kg=(-0.5, 0.7),
            cg_offset_m=(-0.01, 0.01),
            lift_scale=(-0.1, 0.05),
            drag_scale=(0.05, 0.3),
            pitch_moment_offset=(-0.01, 0.01),
            motor_power_scale=(-0.2, 0.1),
            isa_temperature_deviation_k=(-15.0, 25.0),
        )

    def apply(self, scenario: Scenario, rng: np.random.Generator) -> Scenario:
        """A copy of ``scenario`` with this episode's draws (always 9 draws
        from ``rng``, and 7 from a generator made from its state: see above)."""
        u = lambda r: float(rng.uniform(r[0], r[1]))  # noqa: E731
        d_dist, d_h, d_y, d_psi, d_v = (
            u(self.distance_m), u(self.height_offset_m), u(self.lateral_offset_m), u(self.heading_error_deg), u(self.airspeed_mps)
        )
        d_ws, d_wd = u(self.wind_speed_mps), u(self.wind_from_deg)
        turb_on = float(rng.uniform()) < self.turbulence_probability
        w20 = u(self.turbulence_w20_mps)
        ap, w = scenario.approach, scenario.wind
        approach = _clipped(
            ap,
            distance_m=ap.distance_m + d_dist,
            height_offset_m=ap.height_offset_m + d_h,
            lateral_offset_m=ap.lateral_offset_m + d_y,
            heading_error_deg=ap.heading_error_deg + d_psi,
            airspeed_mps=ap.airspeed_mps + d_v,
        )
        wind_changes: dict[str, Any] = {"speed_mps": w.speed_mps + d_ws, "from_deg": (w.from_deg + d_wd) % 360.0}
        if turb_on:
            wind_changes.update(turbulence="milspec", turbulence_w20_mps=w20)
        wind = _clipped(w, **wind_changes)
        side = _side_generator(rng)  # rng itself is not drawn from again
        changes: dict[str, dict[str, float]] = {"airframe": {}, "atmosphere": {}}
        for name, (section, key) in self._AIRFRAME.items():
            d = float(side.uniform(*getattr(self, name)))
            changes[section][key] = getattr(getattr(scenario, section), key) + d
        airframe = _clipped(scenario.airframe, **changes["airframe"])
        atmosphere = _clipped(scenario.atmosphere, **changes["atmosphere"])
        return dataclasses.replace(scenario, approach=approach, wind=wind, airframe=airframe, atmosphere=atmosphere)


def _side_generator(rng: np.random.Generator) -> np.random.Generator:
    """A generator seeded from ``rng``'s state (a SHA-256 of it), leaving ``rng`` as it is."""
    state = json.dumps(rng.bit_generator.state, sort_keys=True, default=lambda v: np.asarray(v).tolist())
    digest = hashlib.sha256(state.encode()).digest()
    return np.random.default_rng(np.random.SeedSequence(int.from_bytes(digest[:16], "little")))


def _clipped(section, **changes):
    """``dataclasses.replace`` with float values clipped to the schema's range."""
    meta = {f.name: f.metadata for f in fields(section)}
    out = {}
    for name, value in changes.items():
        lo, hi = meta[name]["lo"], meta[name]["hi"]
        if isinstance(value, float) and lo is not None:
            value = min(max(value, float(lo)), float(hi))
        out[name] = value
    return dataclasses.replace(section, **out)
