"""What an agent sees and does: the observation table, the action tables, and
the conversions between them and the core loop's values.

One place for both directions, shared by the Gymnasium environment
(:class:`landsim.envs.approach.ApproachEnv`) and by a saved policy flown as a
controller (:mod:`landsim.envs.sb3`), so that a policy sees the same numbers
in the env and in ``python -m landsim run --controller saved.zip``:

* :data:`OBSERVATION_FIELDS` -- every observation index with its meaning, unit,
  frame, scale and physical bounds; the Box bounds are built from it.
* :data:`ACTION_FIELDS` -- the action indices of each action mode.
* :class:`ApproachInterface` -- for one scenario: ``observe(nav)`` (a
  :class:`landsim.state.NavState` to the scaled float32 vector) and
  ``controls(action, nav)`` (an action in [-1, 1]^4 to
  :class:`landsim.world.dynamics.Controls`, through the attitude mode's inner loops
  when that mode is used).

No Gymnasium here: numpy and the core loop's types only.

The glide-path reference is the baseline autopilot's ``h_ref(x)`` (glide path
joined to its exponential flare, for the main wheels), and the attitude mode's
inner loops use the baseline's gains and trim tables; both come from
:mod:`landsim.control.laws` with the default :class:`AutopilotGains`,
imported (never loaded from ``policies/``), so that a user's edit of a
controller file cannot change what an agent observes. A change of those
defaults changes the observation: bump :data:`OBSERVATION_VERSION` (a test
pins the reference).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from landsim.control.baseline import MAIN_GEAR_A_M
from landsim.control.laws import (
    AutopilotGains,
    GlidePathReference,
    InnerLoops,
    wheel_height_m,
)
from landsim.scenario import Scenario
from landsim.state import NavState
from landsim.world.dynamics import Controls

__all__ = [
    "ObservationField",
    "ActionField",
    "OBSERVATION_FIELDS",
    "ACTION_FIELDS",
    "ACTION_MODES",
    "OBSERVATION_VERSION",
    "observation_bounds",
    "nav_from_observation",
    "ApproachInterface",
]

#: Bumped whenever the observation table changes meaning (stored with saved policies).
OBSERVATION_VERSION = 0


@dataclass(frozen=True)
class ObservationField:
    """One observation index: ``obs[i] = clip(raw, low, high) / scale`` (raw in SI)."""

    name: str
    meaning: str
    unit: str
    frame: str
    scale: float
    low: float  #: physical lower bound, in ``unit``
    high: float  #: physical upper bound, in ``unit``


_PI = math.pi

#: The observation vector, in index order (see the ApproachEnv docstring's table).
OBSERVATION_FIELDS: tuple[ObservationField, ...] = (
    ObservationField("roll_rad", "roll angle phi", "rad", "A rel. W", 1.0, -_PI, _PI),
    ObservationField("pitch_rad", "pitch angle theta", "rad", "A rel. W", 1.0, -_PI / 2, _PI / 2),
    ObservationField("yaw_rad", "heading relative to the runway axis psi", "rad", "A rel. W", 1.0, -_PI, _PI),
    ObservationField("roll_rate_radps", "body roll rate p", "rad/s", "A", 1.0, -10.0, 10.0),
    ObservationField("pitch_rate_radps", "body pitch rate q", "rad/s", "A", 1.0, -10.0, 10.0),
    ObservationField("yaw_rate_radps", "body yaw rate r", "rad/s", "A", 1.0, -10.0, 10.0),
    ObservationField("airspeed_mps", "true airspeed", "m/s", "air", 10.0, 0.0, 60.0),
    ObservationField("airspeed_error_mps", "airspeed minus the episode's approach airspeed", "m/s", "air", 5.0, -30.0, 30.0),
    ObservationField("height_m", "CG height above the runway (-z)", "m", "W", 10.0, -10.0, 1000.0),
    ObservationField("glide_path_error_m", "main-wheel height above the reference h_ref(x)", "m", "W", 5.0, -500.0, 500.0),
    ObservationField("centre_line_error_m", "CG right (+) of the centre line (y)", "m", "W", 10.0, -1000.0, 1000.0),
    ObservationField("distance_to_aim_m", "distance to the aim point along the runway (-x)", "m", "W", 100.0, -6000.0, 6000.0),
    ObservationField("climb_rate_mps", "vertical speed, + up (-v_z)", "m/s", "W", 1.0, -50.0, 50.0),
    ObservationField("groundspeed_mps", "ground speed (horizontal)", "m/s", "W", 10.0, 0.0, 100.0),
    ObservationField("cross_track_speed_mps", "ground velocity to the right (v_y)", "m/s", "W", 1.0, -50.0, 50.0),
    ObservationField("on_ground", "1 when a landing-gear wheel has weight on it, else 0", "1", "", 1.0, 0.0, 1.0),
    ObservationField("roll_sigma_rad", "1-sigma of the roll estimate (0 for the truth)", "rad", "", 0.01, 0.0, _PI),
    ObservationField("pitch_sigma_rad", "1-sigma of the pitch estimate", "rad", "", 0.01, 0.0, _PI),
    ObservationField("yaw_sigma_rad", "1-sigma of the yaw estimate", "rad", "", 0.01, 0.0, _PI),
    ObservationField("pos_sigma_x_m", "1-sigma of the position estimate, x", "m", "W", 1.0, 0.0, 1000.0),
    ObservationField("pos_sigma_y_m", "1-sigma of the position estimate, y", "m", "W", 1.0, 0.0, 1000.0),
    ObservationField("pos_sigma_z_m", "1-sigma of the position estimate, z", "m", "W", 1.0, 0.0, 1000.0),
)

_SCALE = np.array([f.scale for f in OBSERVATION_FIELDS])
_LOW = np.array([f.low for f in OBSERVATION_FIELDS])
_HIGH = np.array([f.high for f in OBSERVATION_FIELDS])
_INDEX = {f.name: i for i, f in enumerate(OBSERVATION_FIELDS)}


def observation_bounds() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds (float32, scaled) of the observation Box."""
    return (_LOW / _SCALE).astype(np.float32), (_HIGH / _SCALE).astype(np.float32)


@dataclass(frozen=True)
class ActionField:
    """One action index: its meaning and how [-1, 1] maps onto the command."""

    name: str
    meaning: str
    mapping: str


ACTION_MODES = ("surfaces", "attitude")

#: Pitch and roll command ranges of the attitude mode (the baseline's own limits).
PITCH_CMD_MAX_RAD = math.radians(15.0)
ROLL_CMD_MAX_RAD = math.radians(30.0)

ACTION_FIELDS: dict[str, tuple[ActionField, ...]] = {
    "surfaces": (
        ActionField("elevator", "elevator, + = trailing edge down (nose down)", "normalised deflection"),
        ActionField("aileron", "aileron, + = roll right", "normalised deflection"),
        ActionField("rudder", "rudder, + = yaw right (X8: nose-wheel steering only)", "normalised"),
        ActionField("throttle", "0..1 motor power; below 0 the motor is off and -a is the wheel brake", "normalised"),
    ),
    "attitude": (
        ActionField("pitch_cmd", "pitch command to the pitch loop (-> elevator)", "theta_c = 15 deg * a"),
        ActionField("roll_cmd", "roll command to the roll loop (-> aileron)", "phi_c = 30 deg * a"),
        ActionField("airspeed_cmd", "airspeed command to the speed loop (-> throttle, brakes when much too fast)", "V_c = V_app * (1 + a)"),
        ActionField("rudder", "rudder / nose-wheel steering, passed through", "normalised"),
    ),
}


def nav_from_observation(obs, *, t_s: float) -> NavState:
    """Undo the scaling of an observation vector into a :class:`NavState`.

    The inverse of :meth:`ApproachInterface.observe` up to float32 rounding and
    clipping; the along-track ground velocity is taken as positive (flying
    towards the aim point). Used by observation -> action wrappers of
    controllers that read a NavState (``policies/baseline_env.py``).
    """
    v = np.asarray(obs, dtype=np.float64).reshape(len(OBSERVATION_FIELDS)) * _SCALE
    g = lambda name: float(v[_INDEX[name]])  # noqa: E731
    gs, vy = g("groundspeed_mps"), g("cross_track_speed_mps")
    vx = math.sqrt(max(gs * gs - vy * vy, 0.0))
    return NavState(
        t_s=float(t_s),
        pos_W_m=np.array([-g("distance_to_aim_m"), g("centre_line_error_m"), -g("height_m")]),
        vel_W_mps=np.array([vx, vy, -g("climb_rate_mps")]),
        yaw_rad=g("yaw_rad"),
        pitch_rad=g("pitch_rad"),
        roll_rad=g("roll_rad"),
        rate_A_radps=np.array([g("roll_rate_radps"), g("pitch_rate_radps"), g("yaw_rate_radps")]),
        airspeed_mps=g("airspeed_mps"),
        on_ground=g("on_ground") > 0.5,
        attitude_sigma_rad=np.array([g("roll_sigma_rad"), g("pitch_sigma_rad"), g("yaw_sigma_rad")]),
        pos_sigma_m=np.array([g("pos_sigma_x_m"), g("pos_sigma_y_m"), g("pos_sigma_z_m")]),
    )


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


class ApproachInterface:
    """Observation and controls of one episode (see the module docstring).

    Args:
        action_mode: ``"surfaces"`` (the action is the Controls) or
            ``"attitude"`` (pitch, roll and airspeed commands to inner loops
            with the baseline's gains, plus the rudder).

    Call :meth:`reset` with the episode's scenario before the first
    :meth:`observe` or :meth:`controls`.
    """

    def __init__(self, *, action_mode: str = "surfaces"):
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode = {action_mode!r}: use one of {', '.join(map(repr, ACTION_MODES))}")
        self.action_mode = action_mode
        #: the laws shared with the baseline autopilot, with its default gains
        self.gains = AutopilotGains()
        self.loops = InnerLoops(self.gains)
        #: h_ref(x) of the episode (set by reset)
        self.height_reference: GlidePathReference | None = None
        self._scenario: Scenario | None = None

    def reset(self, scenario: Scenario) -> None:
        """Start an episode of ``scenario`` (as randomised for it)."""
        self._scenario = scenario
        self.height_reference = GlidePathReference(self.gains, glide_path_deg=scenario.approach.glide_path_deg)
        self._v_app = float(scenario.approach.airspeed_mps)
        self._dt0 = 1.0 / scenario.sensors.control_hz
        # Inner-loop integrators start where the baseline's do: its trim tables.
        self.loops.reset(airspeed_mps=self._v_app, glide_path_deg=scenario.approach.glide_path_deg)
        self._last_t: float | None = None

    # ------------------------------------------------------------ observation
    def wheel_height_m(self, nav: NavState) -> float:
        """Height of the main wheels above the runway (the baseline's flare height)."""
        return wheel_height_m(-float(nav.pos_W_m[2]), nav.pitch_rad, nav.roll_rad, MAIN_GEAR_A_M)

    def glide_path_error_m(self, nav: NavState) -> float:
        """Main-wheel height above the reference h_ref(x)."""
        h_ref, _ = self.height_reference(float(nav.pos_W_m[0]))
        return self.wheel_height_m(nav) - h_ref

    def observe(self, nav: NavState) -> np.ndarray:
        """The scaled observation vector (float32, within the bounds) of ``nav``."""
        if self._scenario is None:
            raise RuntimeError("call reset(scenario) first")
        x, y, z = (float(c) for c in nav.pos_W_m)
        vx, vy, vz = (float(c) for c in nav.vel_W_mps)
        p, q, r = (float(c) for c in nav.rate_A_radps)
        sa = nav.attitude_sigma_rad
        sp = nav.pos_sigma_m
        raw = np.array(
            [
                nav.roll_rad,
                nav.pitch_rad,
                nav.yaw_rad,
                p,
                q,
                r,
                nav.airspeed_mps,
                nav.airspeed_mps - self._v_app,
                -z,
                self.glide_path_error_m(nav),
                y,
                -x,
                -vz,
                math.hypot(vx, vy),
                vy,
                1.0 if nav.on_ground else 0.0,
                sa[0],
                sa[1],
                sa[2],
                sp[0],
                sp[1],
                sp[2],
            ],
            dtype=np.float64,
        )
        # A non-finite value (a diverged estimate) would poison a policy: clipping
        # maps +-inf to the bounds, and NaN becomes 0.
        np.clip(raw, _LOW, _HIGH, out=raw)
        np.copyto(raw, 0.0, where=np.isnan(raw))
        return (raw / _SCALE).astype(np.float32)

    # ----------------------------------------------------------------- action
    def neutral_action(self, trim: Controls | None = None) -> np.ndarray:
        """The action that holds the start: the trim controls (surfaces) or zeros (attitude)."""
        if self.action_mode == "surfaces" and trim is not None:
            return np.clip(trim.as_array(), -1.0, 1.0)
        return np.zeros(4)

    def controls(self, action: np.ndarray, nav: NavState) -> Controls:
        """Controls for a finite action already clipped to [-1, 1] (float64, shape (4,))."""
        if self._scenario is None:
            raise RuntimeError("call reset(scenario) first")
        if self.action_mode == "surfaces":
            return Controls(float(action[0]), float(action[1]), float(action[2]), float(action[3]))
        dt = self._dt0 if self._last_t is None else max(nav.t_s - self._last_t, 0.0)
        self._last_t = nav.t_s
        p, q, _ = nav.rate_A_radps
        # The baseline's inner loops (landsim.control.laws.InnerLoops): pitch -> elevator,
        # roll -> aileron, airspeed -> throttle; the throttle may go below 0 -- brakes --
        # when much faster than commanded (on the ground).
        elevator = self.loops.elevator(PITCH_CMD_MAX_RAD * float(action[0]), nav.pitch_rad, float(q), dt)
        aileron = self.loops.aileron(ROLL_CMD_MAX_RAD * float(action[1]), nav.roll_rad, float(p))
        throttle = self.loops.throttle(self._v_app * (1.0 + float(action[2])), nav.airspeed_mps, dt, lowest=-1.0)
        return Controls(elevator=elevator, aileron=aileron, rudder=float(action[3]), throttle=throttle)
