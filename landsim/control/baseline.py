"""Baseline landing autopilot for the X8: approach speed, energy control,
glide path, centre line, flare, stabilised-approach gate and go-around, roll-out.

It acts through the same interface an agent uses (normalised elevator,
aileron, rudder, throttle in [-1, 1], see ``landsim.world.dynamics.Controls``) and
reads a ``landsim.state.NavState``: the truth, or with ``run --estimate`` (and
in the env by default) the filter's estimate, with the same fields. It uses
only what the aircraft knows: its navigation state, airspeed, the runway's
position, elevation and size, and its own airframe data (stall speed, trim
tables). Outer to inner loops (gains in :class:`AutopilotGains`)::

    speed:     V_min = 1.3 V_S,EAS sqrt(m / 4.114 kg) / sqrt(sigma)   (sigma: density ratio at the
               field's elevation and the day's temperature; the mass is weighed)
               V_c   = max(V_ref, V_min) + min(0.5 max(headwind, 0) + 2 sigma_gust, 6 m/s)
               headwind and sigma_gust from the measured wind w = v_ground - V (cos psi, sin psi)
               (low-passed over 4 s; its variance over 15 s); frozen at the flare
    vertical:  h_ref(x) --> climb command hdot_c = gs dh_ref/dx + k_h (h_ref - h)
               --> TECS (landsim.control.laws.EnergyControl): throttle on the total
               energy rate gamma + Vdot/g, pitch command on the balance gamma - Vdot/g
               (the elevator holds the speed alone when below V_min), with Vdot the
               inertial acceleration and V complementary-filtered with it
               --> pitch loop --> elevator
    flare:     h_ref(x) is one curve in space: the glide path, joined with the same slope
               to an exponential flare of the wheels that touches down at the aim point.
               It is re-planned for the measured ground speed gs until it starts:
               length gs x 1.6 s (14-36 m), final slope 0.30 m/s / gs, so the touchdown
               sink is 0.3 m/s whatever the wind. In the flare the elevator follows the
               path alone, the throttle comes back to idle over 1.5 s, the commanded sink
               is capped at 0.3 m/s + h / 0.6 s (never dive at the runway) and the pitch
               command at -3 deg.
    gate:      below the 10 m decision height (wheels; or past the point where h_ref
               crosses it, for an aircraft still high) and until the flare the approach
               must stay stabilised -- within 3 m of h_ref, 5 m of the centre line,
               airspeed in [V_min - 2, V_c + 6] m/s, sink at most the path's + 2.5 m/s,
               bank within 25 deg -- and in the flare the wheels must be below 0.5 m by
               10 m past the aim point. Otherwise: go-around (full power, 8 deg pitch,
               wings level on the runway heading), and ``go_around_reason`` says why
               (``Simulation.run`` ends the episode as ``go-around`` after the climb-out).
    lateral:   centre-line error y --> course command (arctan vector field, + an integral
               of y taken only within the field's 12 m scale, so an intercept from 80 m
               does not wind it up) --> bank command --> aileron; the crab into the wind
               comes out of tracking the course over the ground.
    ground:    after touchdown: wings level, nose down, nose-wheel steering on the
               centre line, brakes (throttle < 0) once the nose wheel is down.

De-crab: the X8 is a flying wing with elevons and no rudder (aircraft/x8), so it
cannot yaw out of its crab (or hold a wing-low sideslip) before touchdown; it
touches down crabbed and the main gear and nose-wheel steering align it on the
runway. The touchdown's yaw is reported (``td_yaw_deg``), not bounded.

Conventions (landsim.world.dynamics.Controls): elevator + = nose down, aileron + =
roll right, rudder + = yaw right (nose wheel), throttle < 0 = brakes.
"""
from __future__ import annotations

import math

import numpy as np

from landsim.control.laws import (
    AutopilotGains,
    EnergyControl,
    GlidePathReference,
    InnerLoops,
    WindEstimator,
    clip,
    isa_density_ratio,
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
        self.energy = EnergyControl(self.gains)
        self._scenario: Scenario | None = None

    # ------------------------------------------------------------------
    def reset(self, scenario: Scenario) -> None:
        g = self.gains
        self._scenario = scenario
        self._v_ref = scenario.approach.airspeed_mps
        self.loops.reset(airspeed_mps=self._v_ref, glide_path_deg=scenario.approach.glide_path_deg)
        # The lowest approach speed, as true airspeed at the field: the stall
        # speed scales with the square root of the mass (the aircraft is
        # weighed), the density is the field's at the day's temperature (what
        # an air-data computer with an outside-air-temperature probe knows).
        # The airframe's model errors (lift, drag, C_m, motor, CG) are unknown to it.
        self._sqrt_sigma = math.sqrt(isa_density_ratio(scenario.runway.elevation_m,
                                                       scenario.atmosphere.isa_temperature_deviation_k))
        self._mass_ratio = scenario.airframe.mass_kg / g.reference_mass_kg
        #: the lowest approach speed (true airspeed), m/s
        self.v_min_mps = g.v_ref_stall_factor * g.stall_eas_mps * math.sqrt(self._mass_ratio) / self._sqrt_sigma
        self._v_base = max(self._v_ref, self.v_min_mps)
        self._v_c = self._v_base
        self.energy.reset()
        self.wind = WindEstimator(tau_s=g.wind_tau_s, gust_tau_s=g.gust_tau_s)
        self._i_y = 0.0
        self.height_reference = GlidePathReference(g, glide_path_deg=scenario.approach.glide_path_deg)
        self._x_flare = self.height_reference.x_flare
        self._flare_throttle = None
        self._touched = False
        self._t_touch = 0.0
        self._last_t = None
        #: why the approach was abandoned ("" while it is not); read by Simulation.run
        self.go_around_reason = ""

    def _plan_flare(self, *, glide_path_deg: float, gs: float) -> None:
        """The flare curve for the ground speed ``gs`` (re-planned every step
        until the flare starts, then frozen): its length is ``gs`` times the
        flare time, its final slope the touchdown sink over ``gs``."""
        g = self.gains
        gs = max(gs, 3.0)
        self.height_reference = GlidePathReference(
            g, glide_path_deg=glide_path_deg,
            flare_length_m=clip(gs * g.flare_time_s, g.flare_length_min_m, g.flare_length_max_m),
            final_slope=g.touchdown_sink_mps / gs)
        self._x_flare = self.height_reference.x_flare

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
        if self.go_around_reason:
            return self._climb_out(nav, dt)

        # ---- approach speed: V_ref (at least 1.3 V_S) plus the wind additives
        v = self.energy.update_speed(nav.airspeed_mps, nav.vel_W_mps, dt)
        self.wind.update(nav.vel_W_mps, nav.yaw_rad, nav.airspeed_mps, dt)
        flaring = x >= self._x_flare
        if not flaring:
            self._plan_flare(glide_path_deg=self._scenario.approach.glide_path_deg, gs=gs)
            flaring = x >= self._x_flare
        if not flaring:
            add = g.headwind_additive * max(self.wind.headwind_mps, 0.0) + g.gust_additive * self.wind.gust_sigma_mps
            self._v_c = self._v_base + clip(add, 0.0, g.additive_max_mps)

        # ---- vertical path: follow h_ref(x) (wheel height) by energy control
        h_ref, slope = self.height_reference(x)
        k_h = g.k_h_flare if flaring else g.k_h
        climb_c = gs * slope + clip(k_h * (h_ref - h_wheels), -2.0, 2.0)
        if flaring:  # never dive at the runway: the sink is capped, shrinking with height
            climb_c = max(climb_c, -(g.touchdown_sink_mps + max(h_wheels, 0.0) / g.flare_sink_tau_s))
        eas = v * self._sqrt_sigma / math.sqrt(self._mass_ratio)  # the trim table's (4.11 kg) equivalent
        alpha_trim = math.radians(float(np.interp(eas, g.trim_airspeed_mps, g.trim_alpha_deg)))
        if flaring:
            # path only on the elevator; the throttle comes back to idle
            theta_c, t_tecs = self.energy.step(hdot_c=climb_c, hdot=-vz, v_c=self._v_c, v=v,
                                              alpha_trim=alpha_trim, dt=dt, speed_weight=0.0)
            if self._flare_throttle is None:
                self._flare_throttle = t_tecs
            self._flare_throttle = max(self._flare_throttle - dt / g.flare_retard_s, 0.0)
            throttle = self._flare_throttle
        else:
            slow = v < self.v_min_mps - 0.5
            theta_c, throttle = self.energy.step(hdot_c=climb_c, hdot=-vz, v_c=self._v_c, v=v,
                                                 alpha_trim=alpha_trim, dt=dt, speed_weight=2.0 if slow else 1.0)
        theta_c = clip(theta_c, g.flare_pitch_min_rad if flaring else math.radians(-15), math.radians(15))

        # ---- stabilised approach: below the decision height, or floating past the aim point
        reason = self._unstable(x=x, y=y, h_wheels=h_wheels, h_ref=h_ref, v=v, sink=vz, gs=gs, roll=nav.roll_rad,
                                flaring=flaring)
        if reason:
            self.go_around_reason = reason
            return self._climb_out(nav, dt)

        # ---- pitch loop -> elevator (+ = nose down)
        elevator = self.loops.elevator(theta_c, nav.pitch_rad, q, dt)

        # ---- lateral: course field on the centre line
        if abs(y) < g.course_scale_m:  # integrate on the centre line only, not through the intercept
            self._i_y = clip(self._i_y + y * dt, -200.0, 200.0)
        chi_c = -g.course_max_rad * (2.0 / math.pi) * math.atan(y / g.course_scale_m) - g.k_i_y * self._i_y
        chi = math.atan2(vy, vx) if gs > 1.0 else nav.yaw_rad
        e_chi = (chi_c - chi + math.pi) % (2 * math.pi) - math.pi
        bank_max = g.bank_max_low_rad if h_wheels < g.low_height_m else g.bank_max_rad
        phi_c = clip(g.k_chi * e_chi, -bank_max, bank_max)
        aileron = self.loops.aileron(phi_c, nav.roll_rad, p)
        return Controls(elevator=elevator, aileron=aileron, rudder=0.0, throttle=throttle)

    def _unstable(self, *, x, y, h_wheels, h_ref, v, sink, gs, roll, flaring) -> str:
        """Why the approach must be abandoned now, or "" (see the module docstring)."""
        g = self.gains
        if flaring:
            if x > g.float_limit_m and h_wheels > g.float_height_m:
                return f"floated {x:.0f} m past the aim point {h_wheels:.1f} m up"
            return ""
        if h_wheels > g.decision_height_m and h_ref > g.decision_height_m:
            return ""  # above the decision height, and not yet past where the path crosses it
        if abs(h_wheels - h_ref) > g.stable_height_m:
            return f"{h_wheels - h_ref:+.1f} m off the glide path at {h_wheels:.1f} m"
        if abs(y) > g.stable_lateral_m:
            return f"{y:+.1f} m off the centre line at {h_wheels:.1f} m"
        if v < self.v_min_mps - g.stable_slow_mps:
            return f"airspeed {v:.1f} m/s below the {self.v_min_mps:.1f} m/s minimum at {h_wheels:.1f} m"
        if v > self._v_c + g.stable_fast_mps:
            return f"airspeed {v:.1f} m/s against {self._v_c:.1f} m/s commanded at {h_wheels:.1f} m"
        if sink > gs * self.height_reference.tan_gp + g.stable_sink_excess_mps:
            return f"sinking at {sink:.1f} m/s at {h_wheels:.1f} m"
        if abs(roll) > g.stable_bank_rad:
            return f"banked {math.degrees(roll):+.0f} deg at {h_wheels:.1f} m"
        return ""

    def _climb_out(self, nav: NavState, dt: float) -> Controls:
        """Go-around: full power, climb attitude, wings level on the runway heading."""
        g = self.gains
        p, q, r = nav.rate_A_radps
        elevator = self.loops.elevator(g.go_around_pitch_rad, nav.pitch_rad, q, dt)
        vx, vy, _ = nav.vel_W_mps
        chi = math.atan2(vy, vx) if math.hypot(vx, vy) > 1.0 else nav.yaw_rad
        phi_c = clip(-g.k_chi * chi, -g.bank_max_low_rad, g.bank_max_low_rad)
        aileron = self.loops.aileron(phi_c, nav.roll_rad, p)
        return Controls(elevator=elevator, aileron=aileron, rudder=0.0, throttle=1.0)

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

