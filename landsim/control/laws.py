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

* :class:`EnergyControl` -- total energy control (TECS) of path and speed,
  and :class:`WindEstimator` -- the wind as the aircraft measures it; with
  :func:`isa_density_ratio`, the baseline's alone (the env does not use them).

Conventions (landsim.world.dynamics.Controls): elevator + = nose down, aileron
+ = roll right, throttle < 0 = brakes. A change of :class:`AutopilotGains`'
defaults changes what the env observes: bump
``landsim.envs.interface.OBSERVATION_VERSION``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["clip", "AutopilotGains", "GlidePathReference", "wheel_height_m", "InnerLoops", "EnergyControl",
           "WindEstimator", "isa_density_ratio"]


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
    # ---- The baseline's approach speed and energy control (the env's
    # observation and attitude action mode do not use these).
    #: 1 g stall speed (equivalent airspeed) at ``reference_mass_kg``:
    #: sqrt(2 m g / (rho_0 S C_L,max)) with S = 0.75 m^2 and C_L,max = 0.95 of aircraft/x8
    stall_eas_mps: float = 9.6
    reference_mass_kg: float = 4.114
    #: the lowest approach speed, a multiple of the stall speed (1.3 V_S: the
    #: classic approach margin, FAA AC 61-23C / the 14 CFR 23 reference speed)
    v_ref_stall_factor: float = 1.3
    #: speed additives: this share of the measured headwind plus this multiple of
    #: the measured wind's 1-sigma gustiness (the FAA's "half the steady headwind
    #: plus the full gust increment", with the gust increment as ~2 sigma), capped
    headwind_additive: float = 0.5
    gust_additive: float = 2.0
    additive_max_mps: float = 6.0
    #: wind estimate: low-pass time constant of the mean, and of its variance
    wind_tau_s: float = 4.0
    gust_tau_s: float = 15.0
    # TECS: throttle on the total energy rate, pitch on the energy balance
    k_vdot: float = 0.4  #: 1/s, commanded acceleration per m/s of speed error
    vdot_max_mps2: float = 1.0
    k_energy: float = 1.5  #: throttle per rad of total energy-rate error, x throttle per rad of path
    k_i_energy: float = 0.4  #: 1/s
    k_balance: float = 1.0  #: rad of pitch per rad of balance error
    k_i_balance: float = 0.3  #: 1/s
    vdot_tau_s: float = 0.5  #: s, low-pass of the inertial acceleration along the path
    airspeed_tau_s: float = 1.0  #: s, complementary filter of the airspeed with that acceleration
    # The baseline's flare: planned on the ground speed it meets
    touchdown_sink_mps: float = 0.30  #: target sink at touchdown: final slope = this / ground speed
    flare_time_s: float = 1.6  #: flare length = ground speed x this, within the two limits below
    flare_length_min_m: float = 14.0
    flare_length_max_m: float = 36.0
    flare_sink_tau_s: float = 0.6  #: in the flare the sink is capped at touchdown sink + height / this
    flare_pitch_min_rad: float = -0.0524  #: the lowest pitch command in the flare (-3 deg)
    flare_retard_s: float = 1.5  #: s, the throttle comes back to idle over this in the flare
    # Stabilised approach: below the decision height (wheels) every criterion
    # must hold until the flare, or the baseline goes around
    decision_height_m: float = 10.0
    stable_height_m: float = 3.0  #: |height - reference|
    stable_lateral_m: float = 5.0  #: |centre-line offset|
    stable_slow_mps: float = 2.0  #: airspeed at least the minimum (1.3 V_S) minus this
    stable_fast_mps: float = 6.0  #: airspeed at most the command plus this
    stable_sink_excess_mps: float = 2.5  #: sink at most the glide path's plus this
    stable_bank_rad: float = math.radians(25.0)
    float_limit_m: float = 10.0  #: in the flare, still airborne this far past the aim point ...
    float_height_m: float = 0.5  #: ... and this high (wheels): a balked landing, go around
    go_around_pitch_rad: float = math.radians(8.0)



class GlidePathReference:
    """The reference wheel height ``h_ref(x)`` of one approach (see the module docstring)."""

    def __init__(self, gains: AutopilotGains, *, glide_path_deg: float, flare_length_m: float | None = None,
                 final_slope: float | None = None):
        # flare_length_m and final_slope override the gains' (the baseline re-plans them every step)
        self.flare_length_m = L = gains.flare_length_m if flare_length_m is None else flare_length_m
        self.tan_gp = math.tan(math.radians(glide_path_deg))
        c = L * (gains.final_slope if final_slope is None else final_slope)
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


def isa_density_ratio(altitude_m: float, temperature_deviation_k: float = 0.0) -> float:
    """sigma = rho / rho_0 at ``altitude_m`` (geopotential, m) in the ISA
    troposphere (ICAO Doc 7488), ``(1 - 2.25577e-5 h)^4.25588``; with the
    temperature ``temperature_deviation_k`` off ISA at every altitude (the
    sea-level pressure ISA's, as landsim.scenario.Atmosphere defines it), times
    ``((1 - L h / (T0 + dT)) / (1 - L h / T0))^5.25588 (T0 - L h) / (T0 + dT - L h)``
    (exactly 1 at dT = 0)."""
    h = min(max(altitude_m, -500.0), 11000.0)
    sigma = (1.0 - 2.25577e-5 * h) ** 4.25588
    dT = float(temperature_deviation_k)
    if dT != 0.0:
        T0, L = 288.15, 0.0065
        sigma *= ((1.0 - L * h / (T0 + dT)) / (1.0 - L * h / T0)) ** 5.25588 * (T0 - L * h) / (T0 + dT - L * h)
    return sigma


class WindEstimator:
    """The horizontal wind as the aircraft can measure it: ground velocity
    minus the air velocity along the heading, ``w = v_g - V (cos psi, sin psi)``
    (sideslip and the flight-path angle neglected), low-passed to a mean; its
    gustiness is the low-passed variance about that mean of the estimate
    smoothed over :attr:`SMOOTH_TAU_S`.
    Headwind is ``-w_x`` (W x points along the runway)."""

    def __init__(self, *, tau_s: float, gust_tau_s: float):
        self.tau_s, self.gust_tau_s = tau_s, gust_tau_s
        self.mean = None
        self.var = 0.0

    #: s, smoothing of the raw estimate before its variance is taken: sensor
    #: noise (airspeed, heading) is white at the control rate and averages out;
    #: gusts, with correlation times of seconds, pass
    SMOOTH_TAU_S = 0.5

    def update(self, vel_W_mps, yaw_rad: float, airspeed_mps: float, dt: float) -> None:
        # plain floats: this runs every control step
        rx = float(vel_W_mps[0]) - airspeed_mps * math.cos(yaw_rad)
        ry = float(vel_W_mps[1]) - airspeed_mps * math.sin(yaw_rad)
        if self.mean is None:
            self.mean = (rx, ry)
            self._smooth = (rx, ry)
            return
        a = min(dt / self.tau_s, 1.0)
        mx, my = self.mean
        mx, my = mx + a * (rx - mx), my + a * (ry - my)
        self.mean = (mx, my)
        k = min(dt / self.SMOOTH_TAU_S, 1.0)
        sx, sy = self._smooth
        sx, sy = sx + k * (rx - sx), sy + k * (ry - sy)
        self._smooth = (sx, sy)
        dx, dy = sx - mx, sy - my
        b = min(dt / self.gust_tau_s, 1.0)
        self.var += b * ((dx * dx + dy * dy) - self.var)

    @property
    def headwind_mps(self) -> float:
        return 0.0 if self.mean is None else -float(self.mean[0])

    @property
    def gust_sigma_mps(self) -> float:
        return math.sqrt(max(self.var, 0.0))


class EnergyControl:
    """Total energy control (TECS, Lambregts 1983; the scheme of ArduPilot's and
    PX4's fixed-wing controllers) of the path and the airspeed together.

    In rates of specific energy divided by ``g V`` (radians)::

        total    E = gamma + Vdot/g             (what the motor changes)
        balance  B = w_h gamma - w_v Vdot/g     (what the elevator trades)
        gamma = hdot / V,  gamma_c = hdot_c / V,  Vdot_c = clip(k_vdot (V_c - V))

        throttle = T_trim(E_c) + k_T (E_c - E) + I_T,   I_T' = k_i_T (E_c - E)
        theta_c  = alpha_trim(V) + gamma_c + k_B (B_c - B) + I_B,   I_B' = k_i_B (B_c - B)

    with ``T_trim(E) = T_5 + t_gamma (E + 5 deg)`` from the trim table (throttle
    ``T_5`` on a 5 deg descent, ``t_gamma`` per rad of path) and ``k_T =
    k_energy t_gamma``. The weights are ``w_h = 2 - w_s, w_v = w_s``: ``w_s = 1``
    shares the balance; ``w_s = 2`` gives the elevator to the speed alone (when
    too slow: the motor alone then holds the path, the elevator never trades
    speed for height near the stall).
    """

    def __init__(self, gains: AutopilotGains):
        self.gains = gains
        self.t_gamma = gains.trim_throttle_per_deg * 180.0 / math.pi
        self.i_t = 0.0
        self.i_b = 0.0
        self.vdot = 0.0
        self.v_f = 0.0
        self._v_prev = None

    def reset(self) -> None:
        self.i_t = self.i_b = self.vdot = self.v_f = 0.0
        self._v_prev = None

    def update_speed(self, v_air: float, vel_W_mps, dt: float) -> float:
        """Update the speed estimates from the airspeed and the ground velocity;
        returns the filtered airspeed.

        ``Vdot`` is the inertial acceleration along the path, the derivative of
        the ground speed (low-passed over ``vdot_tau_s``): what the airframe's
        energy actually does, where a differentiated airspeed would be mostly
        gusts. The airspeed is complementary-filtered with it: ``V_f' = Vdot +
        (V - V_f) / airspeed_tau_s``, so gusts faster than ``airspeed_tau_s``
        do not drive the throttle and the elevator.
        """
        g = self.gains
        speed = math.sqrt(float(vel_W_mps[0]) ** 2 + float(vel_W_mps[1]) ** 2 + float(vel_W_mps[2]) ** 2)
        if self._v_prev is None or dt <= 0.0:
            self.v_f = v_air
        else:
            a = min(dt / g.vdot_tau_s, 1.0)
            self.vdot += a * ((speed - self._v_prev) / dt - self.vdot)
            self.v_f += (self.vdot + (v_air - self.v_f) / g.airspeed_tau_s) * dt
        self._v_prev = speed
        return self.v_f

    def step(self, *, hdot_c: float, hdot: float, v_c: float, v: float, alpha_trim: float, dt: float,
             speed_weight: float = 1.0) -> tuple[float, float]:
        """Pitch command (rad) and throttle in [0, 1]."""
        g = self.gains
        G = 9.80665
        vv = max(v, 5.0)
        gamma_c, gamma = hdot_c / vv, hdot / vv
        vdot_c = clip(g.k_vdot * (v_c - v), -g.vdot_max_mps2, g.vdot_max_mps2)
        e_c, e = gamma_c + vdot_c / G, gamma + self.vdot / G
        w_v = clip(speed_weight, 0.0, 2.0)
        w_h = 2.0 - w_v
        b_c, b = w_h * gamma_c - w_v * vdot_c / G, w_h * gamma - w_v * self.vdot / G
        t_trim = g.trim_throttle_5deg + self.t_gamma * (e_c + math.radians(5.0))
        t_p = t_trim + g.k_energy * self.t_gamma * (e_c - e)
        # integrate only while the output is not pressed against a stop the error pushes it to
        de = e_c - e
        out = t_p + self.i_t
        if not ((out >= 1.0 and de > 0) or (out <= 0.0 and de < 0)):
            self.i_t = clip(self.i_t + g.k_i_energy * self.t_gamma * de * dt, -0.5, 0.5)
        throttle = clip(t_p + self.i_t, 0.0, 1.0)
        self.i_b = clip(self.i_b + g.k_i_balance * (b_c - b) * dt, -0.25, 0.25)
        theta_c = alpha_trim + gamma_c + g.k_balance * (b_c - b) + self.i_b
        return theta_c, throttle
