"""Guidance laws and inner loops of the baseline autopilot, shared by the
baseline controller (:mod:`landsim.control.baseline`) and the Gymnasium env
(its observation's glide-path reference and its attitude action mode).

* :class:`GlidePathReference` -- the reference height of the main wheels
  ``h_ref(x)``: the glide path to the aim point joined, with the same slope at
  ``x_f``, to an exponential flare that meets the ground at ``touchdown_x_m``
  with the slope ``final_slope`` (sink = ground speed * final_slope)::

      h_ref(x) = h_f + (x_f - x) tan(gp)                     x <  x_f
      h_ref(x) = (h_f + c) exp(-(x - x_f) / L) - c           x >= x_f,  c = L final_slope

  with ``h_f = L tan(gp) - c`` and ``x_f = x_td - L ln((h_f + c) / c)``.
* :func:`wheel_height_m` -- the main wheels' height above the runway from the
  CG height and the attitude.
* :class:`InnerLoops` -- the pitch, roll and airspeed loops (PI on pitch and
  airspeed, P-D on roll) with their integrators started from the X8's trim
  tables::

      elevator = I_theta - k_theta (theta_c - theta) + k_q q,  I_theta' = -k_i_theta (theta_c - theta)
      aileron  = k_phi (phi_c - phi) - k_p p
      throttle = I_v + k_v (V_c - V),                         I_v' = k_i_v (V_c - V)

Conventions (landsim.world.dynamics.Controls): elevator + = nose down, aileron
+ = roll right, throttle < 0 = brakes. A change of :class:`AutopilotGains`'
defaults changes what the env observes: bump
``landsim.envs.interface.OBSERVATION_VERSION``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["clip", "AutopilotGains", "GlidePathReference", "wheel_height_m", "InnerLoops"]


def clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


@dataclass(frozen=True)
class AutopilotGains:
    """Gains and settings of the baseline autopilot and its shared laws (SI, radians)."""

    # pitch loop: elevator = trim - k_theta (theta_c - theta) + k_q q
    k_theta: float = 3.0
    k_q: float = 0.3
    k_i_theta: float = 1.0
    # vertical path: climb-rate command = gs * slope + k_h (h_ref - h)
    k_h: float = 0.5  #: 1/s, on the glide path
    k_h_flare: float = 2.5  #: 1/s, in the flare
    k_gamma: float = 1.0  #: pitch per flight-path error
    k_i_gamma: float = 0.5
    # airspeed: throttle PI
    k_v: float = 0.08
    k_i_v: float = 0.04
    # lateral: course field, bank, roll
    course_max_rad: float = math.radians(35.0)
    course_scale_m: float = 12.0
    k_i_y: float = 0.002  #: rad of course per m*s of integrated lateral error
    k_chi: float = 2.0  #: bank per course error
    k_phi: float = 1.4
    k_p: float = 0.12
    bank_max_rad: float = math.radians(30.0)
    bank_max_low_rad: float = math.radians(10.0)  #: below LOW_HEIGHT_M (wingtip clearance)
    low_height_m: float = 5.0
    # flare: exponential of length flare_length_m ending at the aim point with a
    # touchdown slope of final_slope (sink = ground speed * final_slope)
    flare_length_m: float = 18.0
    final_slope: float = 0.035
    flare_speed_drop_mps: float = 1.5  #: commanded airspeed reduction in the flare
    touchdown_x_m: float = 1.5  #: where the flare curve meets the ground (W x)
    # roll-out
    k_roll_ground: float = 4.0
    k_p_ground: float = 0.3
    k_i_roll_ground: float = 4.0
    k_steer_y: float = 0.15
    k_steer_psi: float = 1.5
    k_steer_r: float = 0.3
    # Trim table of the X8 (JSBSim longitudinal trim of aircraft/x8 at 4.11 kg,
    # sea level; see trim_table() below): the integrators start from it.
    trim_airspeed_mps: tuple = (12.5, 13.0, 14.0, 15.0, 16.0)
    trim_elevator: tuple = (-0.308, -0.261, -0.182, -0.118, -0.066)
    trim_alpha_deg: tuple = (7.39, 6.70, 5.52, 4.56, 3.80)
    #: throttle to hold a 5 deg descent, and its change per degree of shallower path
    trim_throttle_5deg: float = 0.008
    trim_throttle_per_deg: float = 0.017



class GlidePathReference:
    """The reference wheel height ``h_ref(x)`` of one approach (see the module docstring)."""

    def __init__(self, gains: AutopilotGains, *, glide_path_deg: float):
        self.flare_length_m = L = gains.flare_length_m
        self.tan_gp = math.tan(math.radians(glide_path_deg))
        c = L * gains.final_slope
        self.flare_c = c
        self.h_flare = L * self.tan_gp - c
        #: where the flare starts (W x), m
        self.x_flare = gains.touchdown_x_m - L * math.log((self.h_flare + c) / c)

    def __call__(self, x_m: float) -> tuple[float, float]:
        """Reference wheel height (m) and its slope dh/dx at distance ``x_m`` along the runway."""
        if x_m < self.x_flare:
            return self.h_flare + (self.x_flare - x_m) * self.tan_gp, -self.tan_gp
        e = (self.h_flare + self.flare_c) * math.exp(-(x_m - self.x_flare) / self.flare_length_m)
        return e - self.flare_c, -e / self.flare_length_m


def wheel_height_m(height_m: float, pitch_rad: float, roll_rad: float, main_gear_A_m) -> float:
    """Height of the main wheels above the runway: the CG height minus the
    downward (W z) offset of the wheels, ``-sin(theta) g_x + cos(theta) cos(phi) g_z``."""
    gx, _, gz = main_gear_A_m
    return height_m - (-math.sin(pitch_rad) * gx + math.cos(pitch_rad) * math.cos(roll_rad) * gz)


class InnerLoops:
    """Pitch, roll and airspeed loops with their integrators (see the module docstring).

    Call :meth:`reset` at the start of an episode; the integrators start from
    the trim tables of :class:`AutopilotGains`.
    """

    def __init__(self, gains: AutopilotGains):
        self.gains = gains
        self.i_theta = 0.0
        self.i_v = 0.0

    def reset(self, *, airspeed_mps: float, glide_path_deg: float) -> None:
        g = self.gains
        self.i_theta = float(np.interp(airspeed_mps, g.trim_airspeed_mps, g.trim_elevator))
        self.i_v = max(g.trim_throttle_5deg + (5.0 - glide_path_deg) * g.trim_throttle_per_deg, 0.0)

    def elevator(self, theta_c: float, theta: float, q: float, dt: float) -> float:
        """Elevator (+ = nose down) for the pitch command ``theta_c``, clipped to [-1, 1]."""
        g = self.gains
        e_theta = theta_c - theta
        self.i_theta = clip(self.i_theta - g.k_i_theta * e_theta * dt, -0.6, 0.6)
        return clip(self.i_theta - g.k_theta * e_theta + g.k_q * q, -1.0, 1.0)

    def aileron(self, phi_c: float, phi: float, p: float) -> float:
        """Aileron (+ = roll right) for the bank command ``phi_c``, clipped to [-1, 1]."""
        g = self.gains
        return clip(g.k_phi * (phi_c - phi) - g.k_p * p, -1.0, 1.0)

    def throttle(self, v_c: float, v: float, dt: float, *, lowest: float = 0.0) -> float:
        """Throttle for the airspeed command ``v_c``, clipped to [``lowest``, 1]
        (``lowest < 0`` lets the output brake when much too fast)."""
        g = self.gains
        e_v = v_c - v
        self.i_v = clip(self.i_v + g.k_i_v * e_v * dt, 0.0, 1.0)
        return clip(self.i_v + g.k_v * e_v, lowest, 1.0)
