"""Per-episode random changes to a scenario (:class:`Randomization`), drawn
from a seeded generator: shared by the Gymnasium env (drawn at each reset
from its ``np_random``) and by campaigns (``[randomization]`` of a campaign
spec, drawn from the episode's own stream).

It sits just above the scenario schema, below everything that flies, so
that the env and the campaign machinery use one definition.
"""

from __future__ import annotations

import dataclasses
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
    :meth:`mild` is a documented mild set. Results are clipped to the
    scenario schema's ranges (e.g. distance >= 50 m, airspeed 11..30 m/s).

    =========================  ======  =================  ====================  ==========================
    field                      unit    allowed range      mild()                changes
    =========================  ======  =================  ====================  ==========================
    distance_m                 m       -1000 .. 1000      -50 .. 50             [approach] distance_m
    height_offset_m            m       -30 .. 30          -5 .. 5               [approach] height_offset_m
    lateral_offset_m           m       -100 .. 100        -10 .. 10             [approach] lateral_offset_m
    heading_error_deg          deg     -30 .. 30          -5 .. 5               [approach] heading_error_deg
    airspeed_mps               m/s     -3 .. 6            -1 .. 1               [approach] airspeed_mps
    wind_speed_mps             m/s     0 .. 12            0 .. 3                [wind] speed_mps
    wind_from_deg              deg     -180 .. 180        -180 .. 180           [wind] from_deg (mod 360)
    turbulence_probability     1       0 .. 1             0.25                  see below
    turbulence_w20_mps         m/s     0 .. 10 (>0 used)  1 .. 3                see below
    =========================  ======  =================  ====================  ==========================

    Turbulence: with probability ``turbulence_probability`` an episode gets
    MIL-F-8785C turbulence (``[wind] turbulence = "milspec"``) with
    ``turbulence_w20_mps`` drawn from its range (an absolute value, not an
    offset); otherwise the scenario's own turbulence setting is kept.

    Every reset draws the same number of values in the same order whatever
    the ranges, so a seed gives the same episode for the same settings.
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

    def apply(self, scenario: Scenario, rng: np.random.Generator) -> Scenario:
        """A copy of ``scenario`` with this episode's draws (always 9 draws from ``rng``)."""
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
        return dataclasses.replace(scenario, approach=approach, wind=wind)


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
