"""Baseline landing autopilot for the X8: glide path, centre line, flare, roll-out.

It acts through the same interface an agent uses (normalised elevator,
aileron, rudder, throttle in [-1, 1], see ``landsim.world.dynamics.Controls``) and
reads a ``landsim.sim.NavState`` (for now the truth; later the filter's
estimate). Structure, outer to inner loops::

    vertical:  height reference h_ref(x) --> climb-rate command --> flight-path command
               --> pitch command --> elevator;  airspeed error --> throttle (PI)
    flare:     h_ref(x) is one curve in space: the glide path, joined with the same
               slope to an exponential flare of the wheels that touches down at the
               aim point with the chosen sink rate. Being a function of distance, not
               of time, it puts the touchdown at the same place whatever the speed.
    lateral:   centre-line error --> course command (arctan vector field, + integral)
               --> bank command --> aileron; the crab into the wind comes out of
               tracking the course over the ground (the X8 has no rudder to decrab)
    ground:    after touchdown: wings level, nose down, nose-wheel steering on the
               centre line, brakes (throttle < 0) once the nose wheel is down.

Conventions (landsim.world.dynamics.Controls): elevator + = nose down, aileron + =
roll right, rudder + = yaw right (nose wheel), throttle < 0 = brakes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from landsim.world.dynamics import Controls
from landsim.scenario import Scenario
from landsim.state import NavState

__all__ = ["AutopilotGains", "BaselineAutopilot"]


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


@dataclass(frozen=True)
class AutopilotGains:
    """Gains and settings of :class:`BaselineAutopilot` (SI, radians)."""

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


class BaselineAutopilot:
    """Cascaded-loop landing autopilot (see the module docstring).

    Args:
        gains: loop gains; defaults tuned for the X8 at 15 m/s.
        main_gear_A_m: main-wheel contact point relative to the CG in the body
            frame (x fwd, y right, z down), uncompressed; the flare works on the
            height of the main wheels. Default: the X8 of aircraft/x8.
    """

    DT_S = 1.0 / 120.0

    def __init__(self, *, gains: AutopilotGains | None = None, main_gear_A_m=(-0.12, 0.0, 0.26)):
        self.gains = gains if gains is not None else AutopilotGains()
        self.main_gear_A_m = tuple(float(v) for v in main_gear_A_m)
        self._scenario: Scenario | None = None

    # ------------------------------------------------------------------
    def reset(self, scenario: Scenario) -> None:
        g = self.gains
        self._scenario = scenario
        self._gp = math.radians(scenario.approach.glide_path_deg)
        self._tan_gp = math.tan(self._gp)
        self._v_ref = scenario.approach.airspeed_mps
        self._i_theta = float(np.interp(self._v_ref, g.trim_airspeed_mps, g.trim_elevator))
        self._i_gamma = math.radians(float(np.interp(self._v_ref, g.trim_airspeed_mps, g.trim_alpha_deg)))
        self._i_v = max(g.trim_throttle_5deg + (5.0 - scenario.approach.glide_path_deg) * g.trim_throttle_per_deg, 0.0)
        self._i_y = 0.0
        # Flare curve h(x) = (h_f + c) exp(-(x - x_f) / L) - c with c = L * final_slope:
        # slope -tan(gp) at x_f (joins the glide path), h = 0 and slope
        # -final_slope at x = 0 (the aim point).
        L = g.flare_length_m
        c = L * g.final_slope
        self._flare_c = c
        self._h_flare = L * self._tan_gp - c
        self._x_flare = g.touchdown_x_m - L * math.log((self._h_flare + c) / c)
        self._touched = False
        self._t_touch = 0.0
        self._last_t = None

    def _dt(self, t: float) -> float:
        dt = self.DT_S if self._last_t is None else max(t - self._last_t, 0.0)
        self._last_t = t
        return dt

    def height_reference(self, x_m: float) -> tuple[float, float]:
        """Reference wheel height (m) and its slope dh/dx at distance ``x_m`` along the runway."""
        L = self.gains.flare_length_m
        if x_m < self._x_flare:
            return self._h_flare + (self._x_flare - x_m) * self._tan_gp, -self._tan_gp
        e = (self._h_flare + self._flare_c) * math.exp(-(x_m - self._x_flare) / L)
        return e - self._flare_c, -e / L

    # ------------------------------------------------------------------
    def act(self, nav: NavState) -> Controls:
        if self._scenario is None:
            raise RuntimeError("call reset(scenario) first")
        g = self.gains
        dt = self._dt(nav.t_s)
        x, y, z = nav.pos_W_m
        vx, vy, vz = nav.vel_W_mps
        gx, _, gz = self.main_gear_A_m
        th, ph = nav.pitch_rad, nav.roll_rad
        h_wheels = -z - (-math.sin(th) * gx + math.cos(th) * math.cos(ph) * gz)
        p, q, r = nav.rate_A_radps
        gs = math.hypot(vx, vy)
        if nav.on_ground and not self._touched:
            self._touched, self._t_touch = True, nav.t_s
            self._i_roll = 0.0
        if self._touched:
            return self._rollout(nav, dt)

        # ---- vertical path: follow h_ref(x) (wheel height)
        h_ref, slope = self.height_reference(x)
        flaring = x >= self._x_flare
        k_h = g.k_h_flare if flaring else g.k_h
        climb_c = gs * slope + _clip(k_h * (h_ref - h_wheels), -2.0, 2.0)
        gamma_c = math.atan2(climb_c, max(gs, 1.0))
        gamma = math.atan2(-vz, max(gs, 1.0))
        e_gamma = gamma_c - gamma
        self._i_gamma = _clip(self._i_gamma + g.k_i_gamma * e_gamma * dt, -0.2, 0.35)
        theta_c = _clip(self._i_gamma + gamma_c + g.k_gamma * e_gamma, math.radians(-15), math.radians(15))

        # ---- pitch loop -> elevator (+ = nose down)
        e_theta = theta_c - nav.pitch_rad
        self._i_theta = _clip(self._i_theta - g.k_i_theta * e_theta * dt, -0.6, 0.6)
        elevator = self._i_theta - g.k_theta * e_theta + g.k_q * q

        # ---- airspeed -> throttle
        v_c = self._v_ref - (g.flare_speed_drop_mps if flaring else 0.0)
        e_v = v_c - nav.airspeed_mps
        self._i_v = _clip(self._i_v + g.k_i_v * e_v * dt, 0.0, 1.0)
        throttle = _clip(self._i_v + g.k_v * e_v, 0.0, 1.0)

        # ---- lateral: course field on the centre line
        self._i_y = _clip(self._i_y + y * dt, -200.0, 200.0)
        chi_c = -g.course_max_rad * (2.0 / math.pi) * math.atan(y / g.course_scale_m) - g.k_i_y * self._i_y
        chi = math.atan2(vy, vx) if gs > 1.0 else nav.yaw_rad
        e_chi = (chi_c - chi + math.pi) % (2 * math.pi) - math.pi
        bank_max = g.bank_max_low_rad if h_wheels < g.low_height_m else g.bank_max_rad
        phi_c = _clip(g.k_chi * e_chi, -bank_max, bank_max)
        aileron = g.k_phi * (phi_c - nav.roll_rad) - g.k_p * p
        return Controls(
            elevator=_clip(elevator, -1.0, 1.0),
            aileron=_clip(aileron, -1.0, 1.0),
            rudder=0.0,
            throttle=throttle,
        )

    def _rollout(self, nav: NavState, dt: float) -> Controls:
        g = self.gains
        p, q, r = nav.rate_A_radps
        y = nav.pos_W_m[1]
        since = nav.t_s - self._t_touch
        # Lower the nose gently, then hold it down; brake once it is down.
        e_theta = math.radians(-1.0) - nav.pitch_rad
        elevator = _clip(-1.0 * e_theta + 0.1 * q, -0.3, 0.6)
        # Wings level against the crosswind's roll moment (dihedral effect of the
        # sideslip once the wheels align the aircraft with the runway).
        self._i_roll = _clip(self._i_roll - g.k_i_roll_ground * nav.roll_rad * dt, -1.0, 1.0)
        aileron = _clip(self._i_roll - g.k_roll_ground * nav.roll_rad - g.k_p_ground * p, -1.0, 1.0)
        steer = _clip(-g.k_steer_y * y - g.k_steer_psi * nav.yaw_rad - g.k_steer_r * r, -1.0, 1.0)
        brake = _clip((since - 0.5) / 1.0, 0.0, 1.0)
        return Controls(elevator=elevator, aileron=aileron, rudder=steer, throttle=-brake)

