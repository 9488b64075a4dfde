"""Baseline landing autopilot for the X8: glide path, centre line, flare, roll-out.

It acts through the same interface an agent uses (normalised elevator,
aileron, rudder, throttle in [-1, 1], see ``landsim.world.dynamics.Controls``) and
reads a ``landsim.state.NavState``: the truth, or with ``run --estimate`` (and
in the env by default) the filter's estimate, with the same fields.
Structure, outer to inner loops::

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

import numpy as np

from landsim.control.laws import (
    AutopilotGains,
    GlidePathReference,
    InnerLoops,
    clip,
    wheel_height_m,
)
from landsim.scenario import Scenario
from landsim.state import NavState
from landsim.world.dynamics import Controls

__all__ = ["AutopilotGains", "BaselineAutopilot", "MAIN_GEAR_A_M"]


#: The X8's main-wheel contact point relative to the CG in the body frame
#: (x fwd, y right, z down), uncompressed (aircraft/x8), m.
MAIN_GEAR_A_M = (-0.12, 0.0, 0.26)


class BaselineAutopilot:
    """Cascaded-loop landing autopilot (see the module docstring).

    Args:
        gains: loop gains; defaults tuned for the X8 at 15 m/s.
        main_gear_A_m: main-wheel contact point relative to the CG in the body
            frame (x fwd, y right, z down), uncompressed; the flare works on the
            height of the main wheels. Default: the X8 of aircraft/x8.
    """

    DT_S = 1.0 / 120.0

    def __init__(self, *, gains: AutopilotGains | None = None, main_gear_A_m=MAIN_GEAR_A_M):
        self.gains = gains if gains is not None else AutopilotGains()
        self.main_gear_A_m = tuple(float(v) for v in main_gear_A_m)
        self.loops = InnerLoops(self.gains)
        self._scenario: Scenario | None = None

    # ------------------------------------------------------------------
    def reset(self, scenario: Scenario) -> None:
        g = self.gains
        self._scenario = scenario
        self._v_ref = scenario.approach.airspeed_mps
        self.loops.reset(airspeed_mps=self._v_ref, glide_path_deg=scenario.approach.glide_path_deg)
        self._i_gamma = math.radians(float(np.interp(self._v_ref, g.trim_airspeed_mps, g.trim_alpha_deg)))
        self._i_y = 0.0
        self.height_reference = GlidePathReference(g, glide_path_deg=scenario.approach.glide_path_deg)
        self._x_flare = self.height_reference.x_flare
        self._touched = False
        self._t_touch = 0.0
        self._last_t = None

    def _dt(self, t: float) -> float:
        dt = self.DT_S if self._last_t is None else max(t - self._last_t, 0.0)
        self._last_t = t
        return dt

    # ------------------------------------------------------------------
    def act(self, nav: NavState) -> Controls:
        if self._scenario is None:
            raise RuntimeError("call reset(scenario) first")
        g = self.gains
        dt = self._dt(nav.t_s)
        x, y, z = nav.pos_W_m
        vx, vy, vz = nav.vel_W_mps
        h_wheels = wheel_height_m(-z, nav.pitch_rad, nav.roll_rad, self.main_gear_A_m)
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
        climb_c = gs * slope + clip(k_h * (h_ref - h_wheels), -2.0, 2.0)
        gamma_c = math.atan2(climb_c, max(gs, 1.0))
        gamma = math.atan2(-vz, max(gs, 1.0))
        e_gamma = gamma_c - gamma
        self._i_gamma = clip(self._i_gamma + g.k_i_gamma * e_gamma * dt, -0.2, 0.35)
        theta_c = clip(self._i_gamma + gamma_c + g.k_gamma * e_gamma, math.radians(-15), math.radians(15))

        # ---- pitch loop -> elevator (+ = nose down)
        elevator = self.loops.elevator(theta_c, nav.pitch_rad, q, dt)

        # ---- airspeed -> throttle
        v_c = self._v_ref - (g.flare_speed_drop_mps if flaring else 0.0)
        throttle = self.loops.throttle(v_c, nav.airspeed_mps, dt)

        # ---- lateral: course field on the centre line
        self._i_y = clip(self._i_y + y * dt, -200.0, 200.0)
        chi_c = -g.course_max_rad * (2.0 / math.pi) * math.atan(y / g.course_scale_m) - g.k_i_y * self._i_y
        chi = math.atan2(vy, vx) if gs > 1.0 else nav.yaw_rad
        e_chi = (chi_c - chi + math.pi) % (2 * math.pi) - math.pi
        bank_max = g.bank_max_low_rad if h_wheels < g.low_height_m else g.bank_max_rad
        phi_c = clip(g.k_chi * e_chi, -bank_max, bank_max)
        aileron = self.loops.aileron(phi_c, nav.roll_rad, p)
        return Controls(elevator=elevator, aileron=aileron, rudder=0.0, throttle=throttle)

    def _rollout(self, nav: NavState, dt: float) -> Controls:
        g = self.gains
        p, q, r = nav.rate_A_radps
        y = nav.pos_W_m[1]
        since = nav.t_s - self._t_touch
        # Lower the nose gently, then hold it down; brake once it is down.
        e_theta = math.radians(-1.0) - nav.pitch_rad
        elevator = clip(-1.0 * e_theta + 0.1 * q, -0.3, 0.6)
        # Wings level against the crosswind's roll moment (dihedral effect of the
        # sideslip once the wheels align the aircraft with the runway).
        self._i_roll = clip(self._i_roll - g.k_i_roll_ground * nav.roll_rad * dt, -1.0, 1.0)
        aileron = clip(self._i_roll - g.k_roll_ground * nav.roll_rad - g.k_p_ground * p, -1.0, 1.0)
        steer = clip(-g.k_steer_y * y - g.k_steer_psi * nav.yaw_rad - g.k_steer_r * r, -1.0, 1.0)
        brake = clip((since - 0.5) / 1.0, 0.0, 1.0)
        return Controls(elevator=elevator, aileron=aileron, rudder=steer, throttle=-brake)

