"""Geodesy of the runway frame W on JSBSim's WGS84 earth: radii of curvature,
the earth's rotation in W and normal gravity.

W is "earth following" (see :mod:`landsim.world.dynamics`): x and y are arc
lengths from the aim point, which sits on the equator at longitude 0
(:data:`ORIGIN_LAT_RAD`, :data:`ORIGIN_LON_RAD`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "ORIGIN_LAT_RAD",
    "ORIGIN_LON_RAD",
    "radii_m",
    "EARTH_RATE_RADPS",
    "earth_rate_W_radps",
    "normal_gravity_mps2",
    "R_NORMAL_EAST_M",
]


# WGS84 ellipsoid (JSBSim's default earth), for latitude/longitude <-> metres.
_A_WGS84_M = 6378137.0


_E2_WGS84 = 6.69437999014e-3


#: Geodetic position of the aim point (W origin): on the equator, where the
#: local north/east scale factors are simplest. The site has no other meaning.
ORIGIN_LAT_RAD = 0.0


ORIGIN_LON_RAD = 0.0


def radii_m(lat_rad: float) -> tuple[float, float]:
    """Meridian and prime-vertical radii of curvature of WGS84 at ``lat_rad``."""
    s2 = math.sin(lat_rad) ** 2
    w = math.sqrt(1.0 - _E2_WGS84 * s2)
    return _A_WGS84_M * (1.0 - _E2_WGS84) / w**3, _A_WGS84_M / w


#: the earth's rotation rate (WGS84; JSBSim's FGInertial uses the same value), rad/s
EARTH_RATE_RADPS = 7.292115e-5


def earth_rate_W_radps(lat_rad: float, runway_heading_rad: float) -> np.ndarray:
    """The earth's rotation vector (3,) in W (x along the runway's true heading,
    y right, z down) at latitude ``lat_rad``: Omega (cos lat, 0, -sin lat) in
    north-east-down, turned by the runway heading."""
    n, d = EARTH_RATE_RADPS * math.cos(lat_rad), -EARTH_RATE_RADPS * math.sin(lat_rad)
    c, s = math.cos(runway_heading_rad), math.sin(runway_heading_rad)
    return np.array([n * c, -n * s, d])


def normal_gravity_mps2(lat_rad: float, height_m: float) -> float:
    """WGS84 normal gravity (Somigliana, with the earth's rotation) at a latitude
    and height above the ellipsoid, with the free-air gradient 3.086e-6 /s^2.
    What an earth-fixed accelerometer at rest reads, to ~1e-4 m/s^2 of JSBSim's
    own gravity model (measured: 9.7801 m/s^2 at the W origin, 50 m up)."""
    s2 = math.sin(lat_rad) ** 2
    g0 = 9.7803253359 * (1.0 + 0.00193185265241 * s2) / math.sqrt(1.0 - _E2_WGS84 * s2)
    return g0 - 3.086e-6 * height_m


#: Radii of curvature at the W origin: metres per radian of latitude (meridian)
#: and of longitude (prime vertical times cos latitude).
R_MERIDIAN_M, R_NORMAL_M = radii_m(ORIGIN_LAT_RAD)
R_NORMAL_EAST_M = R_NORMAL_M * math.cos(ORIGIN_LAT_RAD)
