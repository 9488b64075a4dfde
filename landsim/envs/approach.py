"""The approach-and-landing task as a Gymnasium environment.

A thin shell around the core loop (:class:`landsim.sim.Simulation`): one env
step is one control period of the simulation. The spec is the docstring of
:class:`ApproachEnv`; the observation and action tables are built from
:mod:`landsim.envs.interface`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from landsim.randomization import Randomization
from landsim.envs.interface import ACTION_MODES, ApproachInterface, observation_bounds
from landsim.judge import PROJECT_BOUNDS, touchdown_record
from landsim.scenario import Scenario, load_scenario
from landsim.sim import Simulation
from landsim.state import NavState, Outcome, StepResult

__all__ = ["ApproachEnv", "Randomization", "RewardConfig"]


#: Simulation keyword arguments of each env flavour. Fast: no rendering; with
#: observation="estimate" the camera runs without images and the vision fixes
#: come from the fast mode (exact projection of the decodable markers' centres
#: plus calibrated pixel noise, the same solver).
_SIM_MODES = MappingProxyType(
    {
        "render": MappingProxyType({"camera": "render"}),
        "fast": MappingProxyType({"camera": "off"}),
    }
)
#: Simulation arguments that the env sets itself (not accepted in sim_options).
_RESERVED_SIM_OPTIONS = ("scenario", "seed", "camera")

_TERMINAL = {Outcome.LANDED, Outcome.CRASHED, Outcome.OUT_OF_BOUNDS, Outcome.INTERRUPTED}

#: The process in which this module first built a rendering Simulation. EGL
#: (Mesa llvmpipe) does not survive fork(): a renderer built in a child forked
#: after its parent rendered hangs, so such a child raises instead.
_RENDERED_IN_PID: int | None = None


def _check_renderer_process() -> None:
    global _RENDERED_IN_PID
    pid = os.getpid()
    if _RENDERED_IN_PID is not None and _RENDERED_IN_PID != pid:
        raise RuntimeError(
            "landsim/Approach-v0 renders with EGL, which does not survive fork(): this process was forked from "
            f"one (pid {_RENDERED_IN_PID}) that had rendered already. Start the workers with forkserver or spawn, "
            'e.g. gym.make_vec(ID, num_envs=2, vectorization_mode="async", vector_kwargs={"context": "forkserver"})'
        )
    _RENDERED_IN_PID = pid


# ------------------------------------------------------------------------ reward
@dataclass(frozen=True)
class RewardConfig:
    """Weights of the reward terms (see the ApproachEnv docstring)."""

    glide_path_per_s: float = 1.0  #: reward per second on the reference (tracking terms are rewards)
    glide_path_scale_m: float = 5.0
    centre_line_per_s: float = 1.0
    centre_line_scale_m: float = 5.0
    airspeed_per_s: float = 0.5
    airspeed_scale_mps: float = 3.0
    effort: float = 0.01  #: per step, times the squared change of the action
    touchdown: float = 100.0  #: full touchdown bonus
    landed: float = 100.0
    crashed: float = -100.0
    out_of_bounds: float = -100.0
    timeout: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"RewardConfig.{f.name} = {v!r} must be a finite number")
            if f.name.endswith("_scale_m") or f.name.endswith("_scale_mps"):
                if v <= 0:
                    raise ValueError(f"RewardConfig.{f.name} = {v!r} must be > 0")


# --------------------------------------------------------------------------- env
class ApproachEnv(gym.Env):
    """Fly the Skywalker X8 down the approach to a landing on the runway.

    Registered as ``landsim/Approach-v0`` (the camera is rendered with
    pyrender at the camera rate within the vision range, and the detector,
    solver and filter run on the images) and ``landsim/ApproachFast-v0`` (no
    rendering, for training at physics speed: vision fixes from the fast mode,
    the exact marker projection plus calibrated pixel noise, into the same
    solver and filter). Both are made with ``gymnasium.make(ID, **arguments)``
    once ``landsim.envs`` is imported (``gymnasium.register_envs(landsim.envs)``).

    One step is one control period of the simulation, ``1 / [sensors]
    control_hz`` (40 Hz by default: JSBSim takes 3 physics steps at 120 Hz with
    the controls held; a step ends early at the first ground contact).

    Frames: W is the runway frame (origin at the aim point on the ground, x
    along the landing direction, y right, z down); A is the body frame (x
    forward, y right, z down); attitude is yaw, pitch, roll of A relative to W
    (``R_WA = Rz(yaw) Ry(pitch) Rx(roll)``).

    Observation
    -----------
    A float32 ``Box(22,)`` (with ``include_image=True`` a ``Dict`` of this
    vector under ``"state"`` and the camera image under ``"image"``). Each
    entry is ``clip(value, low, high) / scale``: angles in radians, rates in
    rad/s, most others O(1) around the approach; values outside the range are
    clipped to it, NaN becomes 0. By default (``observation="estimate"``) it
    is built from the simulation's ``NavState`` -- what the aircraft's
    navigation knows -- and with ``observation="truth"`` from the true state.

    ====  ======================  ===============================================  =====  ========  =====  ==============
    idx   name                    meaning                                          unit   frame     scale  range (unit)
    ====  ======================  ===============================================  =====  ========  =====  ==============
    0     roll_rad                roll angle phi                                   rad    A rel. W  1      -pi .. pi
    1     pitch_rad               pitch angle theta                                rad    A rel. W  1      -pi/2 .. pi/2
    2     yaw_rad                 heading relative to the runway axis psi          rad    A rel. W  1      -pi .. pi
    3     roll_rate_radps         body roll rate p                                 rad/s  A         1      -10 .. 10
    4     pitch_rate_radps        body pitch rate q                                rad/s  A         1      -10 .. 10
    5     yaw_rate_radps          body yaw rate r                                  rad/s  A         1      -10 .. 10
    6     airspeed_mps            true airspeed                                    m/s    air       10     0 .. 60
    7     airspeed_error_mps      airspeed minus the episode's approach airspeed   m/s    air       5      -30 .. 30
    8     height_m                CG height above the runway (-z)                  m      W         10     -10 .. 1000
    9     glide_path_error_m      main-wheel height above the reference h_ref(x)   m      W         5      -500 .. 500
    10    centre_line_error_m     CG right (+) of the centre line (y)              m      W         10     -1000 .. 1000
    11    distance_to_aim_m       distance to the aim point along the runway (-x)  m      W         100    -6000 .. 6000
    12    climb_rate_mps          vertical speed, + up (-v_z)                      m/s    W         1      -50 .. 50
    13    groundspeed_mps         ground speed (horizontal)                        m/s    W         10     0 .. 100
    14    cross_track_speed_mps   ground velocity to the right (v_y)               m/s    W         1      -50 .. 50
    15    on_ground               1 when a landing-gear wheel has weight, else 0   1                1      0 .. 1
    16    roll_sigma_rad          1-sigma of the roll estimate (0 for the truth)   rad              0.01   0 .. pi
    17    pitch_sigma_rad         1-sigma of the pitch estimate                    rad              0.01   0 .. pi
    18    yaw_sigma_rad           1-sigma of the yaw estimate                      rad              0.01   0 .. pi
    19    pos_sigma_x_m           1-sigma of the position estimate, x              m      W         1      0 .. 1000
    20    pos_sigma_y_m           1-sigma of the position estimate, y              m      W         1      0 .. 1000
    21    pos_sigma_z_m           1-sigma of the position estimate, z              m      W         1      0 .. 1000
    ====  ======================  ===============================================  =====  ========  =====  ==============

    ``h_ref(x)`` is the baseline autopilot's reference for the main wheels: the
    glide path to the aim point joined smoothly to an exponential flare that
    touches down just past it (:class:`landsim.control.laws.GlidePathReference`).
    The approach airspeed is the scenario's ``[approach] airspeed_mps`` as
    randomised for the episode.

    ``"image"`` (Approach-v0 with ``include_image=True`` only): ``Box(0, 255,
    (964, 1292, 3), uint8)``, RGB, the latest rendered camera frame (rendered
    at ``camera_hz`` within ``[sensors] vision_range_m`` of the target while
    airborne; held between frames; zeros until the first).

    Action
    ------
    A float32 ``Box(-1, 1, (4,))``. Values outside [-1, 1] are clipped to it
    (``info["action_clipped"]`` says so); an action with NaN or infinity, or
    of the wrong shape, raises ``ValueError`` (a silent replacement would hide
    a diverged policy).

    ``action_mode="surfaces"`` (default): the normalised controls.

    ====  ========  ============================================================
    idx   name      meaning
    ====  ========  ============================================================
    0     elevator  elevator, + = trailing edge down (nose down)
    1     aileron   aileron, + = roll right
    2     rudder    rudder, + = yaw right (X8: nose-wheel steering only)
    3     throttle  0..1 motor power; below 0 the motor is off and -a brakes the wheels
    ====  ========  ============================================================

    ``action_mode="attitude"``: commands to inner loops with the baseline
    autopilot's equations and gains, run at the control rate on the same
    state the observation is built from.

    ====  ============  ======================================================================
    idx   name          meaning
    ====  ============  ======================================================================
    0     pitch_cmd     pitch command theta_c = 15 deg * a; PI pitch loop -> elevator
    1     roll_cmd      roll command phi_c = 30 deg * a; P roll loop with rate damping -> aileron
    2     airspeed_cmd  airspeed command V_c = V_app * (1 + a) (0 .. 2 V_app); PI speed loop ->
                        throttle, negative (brakes) when much faster than commanded: a = -1
                        (V_c = 0) stops the aircraft on the runway
    3     rudder        rudder / nose-wheel steering, passed through
    ====  ============  ======================================================================

    Reward
    ------
    The sum of these terms, each returned in ``info["reward_terms"]`` (their
    sum in this order is the reward exactly); ``dt`` is the step's duration in
    seconds, weights from :class:`RewardConfig`. Every term is computed from
    the TRUE state (``StepResult.truth``), whatever the observation: with
    ``observation="estimate"`` the agent sees the filter's estimate but is paid
    for what the aircraft does, never for the filter's error.

    ``glide_path``
        ``+w dt (1 - min(|glide_path_error| / 5 m, 1))`` while airborne before
        the touchdown, else 0 (w = 1 per second): up to +w per second on the
        reference, nothing 5 m or more off it.
    ``centre_line``
        ``+w dt (1 - min(|y| / 5 m, 1))``, every step, in the air and on the
        ground (w = 1 per second).
    ``airspeed``
        ``-w dt min(|airspeed_error| / 3 m/s, 1)`` while airborne before the
        touchdown, else 0 (w = 0.5 per second).
    ``effort``
        ``-w sum_i (a_i - a_prev_i)^2`` of the clipped action (w = 0.01); the
        first step compares with the trim controls (surfaces) or 0 (attitude).
    ``touchdown``
        once, at the first gear contact: ``w (0.3 k_along + 0.3 k_across +
        0.4 k_sink)`` with ``k_along = max(0, 1 - |along| / 20 m)``,
        ``k_across = max(0, 1 - |across| / 4 m)``, ``k_sink = max(0, 1 - sink
        / 2 m/s)`` (w = 100: 0.5 of each part at the acceptance bounds of
        10 m, 2 m, 1 m/s), else 0.
    ``outcome``
        at the last step: landed +100, crashed -100, out of bounds -100,
        timeout 0; else 0.

    The tracking terms are rewards (not penalties), so that ending the
    episode early never pays: the baseline autopilot collects about +250 on
    ``nominal`` (about 60 of it for tracking), random actions about -120.

    Episode end
    -----------
    ``terminated`` when the simulation ends the episode: stopped on the runway
    after the touchdown (landed), a crash (hard touchdown above ``[limits]
    hard_touchdown_mps``, a part other than the gear touching the ground,
    divergence), or out of bounds (left the approach box ``[limits]
    max_lateral_m`` / ``max_height_m``, overflew the runway end, touched down
    outside the runway or ran off it). ``truncated`` at the scenario's time
    limit ``[limits] time_s`` (outcome timeout); ``gymnasium.make(...,
    max_episode_steps=N)`` adds Gymnasium's own step limit on top.

    Info: every step ``t_s``, ``outcome`` (``"running"``, ``"landed"``,
    ``"crashed"``, ``"timeout"``, ``"out-of-bounds"``), ``reward_terms``,
    ``action_clipped``; at the end also ``reason``, ``touchdown`` (``None`` or
    ``time_s``, ``along_m`` (+ beyond the aim point), ``across_m`` (+ right),
    ``sink_rate_mps``, ``groundspeed_mps``, ``airspeed_mps``, ``pitch_deg``,
    ``roll_deg``, ``yaw_deg``) and ``is_success`` (landed within 10 m along,
    2 m across, sink <= 1 m/s). ``reset`` returns ``t_s``, ``outcome``,
    ``episode_seed`` (the Simulation's seed) and ``initial`` (the episode's
    randomised approach and wind).

    Arguments
    ---------
    scenario: built-in scenario name, path of a ``.toml`` file, or a
        :class:`landsim.scenario.Scenario` (default ``"nominal"``).
    fast: ``False`` renders the camera (Approach-v0), ``True`` does not
        (ApproachFast-v0); set by the registration.
    randomization: :class:`Randomization` drawn at every reset (default: none).
    observation: ``"estimate"`` (default: the filter's estimate, ``StepResult.nav``
        of a Simulation with ``navigation="estimate"``) or ``"truth"``
        (``StepResult.truth``; sigmas 0; no sensors in the loop).
    include_image: add the camera image (Approach-v0 only).
    action_mode: ``"surfaces"`` or ``"attitude"``.
    render_mode: ``None`` or ``"rgb_array"``: ``render()`` returns the latest
        camera frame with the marker centres drawn (red crosses, projected
        from the true geometry: a view for people, not for the agent) on
        Approach-v0 once a frame has been
        rendered; otherwise a synthetic 640 x 480 view of the approach so far
        (height against the reference, plan view against the runway).
    reward: :class:`RewardConfig` (default weights above).
    record_path: write each episode as a Rerun recording (``.rrd``): the
        first to this file, episode n to ``<stem>-<n>.rrd``; an episode left
        unfinished is closed at the next reset or ``close()``. With
        ``observation="estimate"`` the recording carries the estimate and,
        from each step's StepResult, the vision fixes, the detections and
        the navigation events, as ``python -m landsim run --record`` does.
    sim_options: further keyword arguments for
        :class:`landsim.sim.Simulation`, passed through unchanged (they
        override the env's ``navigation``); ``scenario``, ``seed`` and
        ``camera`` are the env's.

    Seeding: ``reset(seed=...)`` seeds ``self.np_random``; every reset draws
    the Simulation's seed (from which all its noise streams derive) and then
    the randomisation from it, so the same seed gives the same episode bit for
    bit. Each reset builds a fresh Simulation (about 5 ms; 0.3 s with the
    renderer of Approach-v0).

    Vectorising: ``gymnasium.make_vec(ID, num_envs=N,
    vectorization_mode="async")`` works for both IDs. Approach-v0 renders
    through EGL, which does not survive ``fork()``: once a process has
    rendered, its async workers must start with ``vector_kwargs={"context":
    "forkserver"}`` (or ``"spawn"``); a forked worker raises RuntimeError
    saying so instead of hanging.

    Version history
    ---------------
    * v0: first version. ``observation="estimate"`` (the default) runs the
      Simulation with ``navigation="estimate"``: the filter's estimate from
      the IMU, GNSS, baro and vision fixes -- from the rendered images on
      Approach-v0, from the fast mode on ApproachFast-v0 -- with its 1-sigmas;
      ``observation="truth"`` flies without sensors (and, on
      ApproachFast-v0, without the camera), about 10 times faster.
      Changed within v0 before any release (landsim 0.1.0): the shaping
      reward terms read the true state, not the observed estimate (an
      agent was paid for filter error); the IDs are registered by
      ``import landsim.envs``, not by ``import landsim``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 40}

    OBSERVATIONS = ("estimate", "truth")

    def __init__(
        self,
        scenario: str | os.PathLike | Scenario = "nominal",
        *,
        fast: bool = False,
        randomization: Randomization | None = None,
        observation: str = "estimate",
        include_image: bool = False,
        action_mode: str = "surfaces",
        render_mode: str | None = None,
        reward: RewardConfig | None = None,
        sim_options: Mapping[str, Any] | None = None,
        record_path: str | os.PathLike | None = None,
    ):
        if record_path is not None:
            folder = Path(record_path).parent
            if Path(record_path).suffix != ".rrd" or not folder.is_dir():
                raise ValueError(f"record_path = {str(record_path)!r}: give a .rrd file in an existing folder")
        self.record_path = None if record_path is None else Path(record_path)
        self._recorder = None
        self._episodes = 0
        if isinstance(scenario, Scenario):
            self.scenario = scenario
        elif isinstance(scenario, (str, os.PathLike)):
            self.scenario = load_scenario(scenario)
        else:
            raise ValueError(f"scenario = {scenario!r}: give a built-in name, a .toml path or a landsim Scenario")
        if not isinstance(fast, bool):
            raise ValueError(f"fast = {fast!r} must be True or False")
        if randomization is not None and not isinstance(randomization, Randomization):
            raise ValueError(f"randomization = {randomization!r}: give a landsim.envs.Randomization or None")
        if observation not in self.OBSERVATIONS:
            raise ValueError(f"observation = {observation!r}: use one of {', '.join(map(repr, self.OBSERVATIONS))}")
        if not isinstance(include_image, bool):
            raise ValueError(f"include_image = {include_image!r} must be True or False")
        if include_image and fast:
            raise ValueError("include_image=True needs the rendered camera: use landsim/Approach-v0, not ApproachFast-v0")
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode = {action_mode!r}: use one of {', '.join(map(repr, ACTION_MODES))}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}: use None or 'rgb_array'")
        if reward is not None and not isinstance(reward, RewardConfig):
            raise ValueError(f"reward = {reward!r}: give a landsim.envs.RewardConfig or None")
        sim_options = dict(sim_options) if sim_options is not None else {}
        for key in sim_options:
            if not isinstance(key, str):
                raise ValueError(f"sim_options keys must be argument names (strings), got {key!r}")
            if key in _RESERVED_SIM_OPTIONS:
                raise ValueError(f"sim_options[{key!r}] is set by the env itself: remove it")
        self.fast = fast
        self.randomization = randomization if randomization is not None else Randomization()
        self.observation = observation
        self.include_image = include_image
        self.action_mode = action_mode
        self.render_mode = render_mode
        self.reward_config = reward if reward is not None else RewardConfig()
        mode = dict(_SIM_MODES["fast" if fast else "render"])
        if observation == "estimate":
            # the filter in the loop: IMU, GNSS, baro and vision fixes (rendered, or fast mode)
            mode["navigation"] = "estimate"
            if fast:
                mode["camera"] = "frames"
        self.sim_options = MappingProxyType({**mode, **sim_options})
        self.metadata = {**type(self).metadata, "render_fps": self.scenario.sensors.control_hz}

        low, high = observation_bounds()
        state_space = spaces.Box(low=low, high=high, dtype=np.float32)
        if include_image:
            from landsim.sensing.camera import sensor_preset
            from landsim.sensing.camera_rig import CameraRigConfig

            sensor = sensor_preset(CameraRigConfig().sensor)
            self._image_shape = (sensor.height_px, sensor.width_px, 3)
            self.observation_space = spaces.Dict(
                {"state": state_space, "image": spaces.Box(0, 255, self._image_shape, dtype=np.uint8)}
            )
        else:
            self.observation_space = state_space
        self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)

        self.interface = ApproachInterface(action_mode=action_mode)
        self._sim: Simulation | None = None
        self.episode_scenario: Scenario | None = None
        self._result: StepResult | None = None
        self._last_frame = None
        self._image = None
        self._prev_action = np.zeros(4)

    # ------------------------------------------------------------------ API
    @property
    def sim(self) -> Simulation | None:
        """The current episode's Simulation (None before the first reset)."""
        return self._sim

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset(options={options!r}): ApproachEnv takes no reset options")
        episode_seed = int(self.np_random.integers(0, 2**31 - 1))
        scenario = self.randomization.apply(self.scenario, self.np_random)
        self._close_sim()
        if self.sim_options.get("camera") == "render":
            _check_renderer_process()
        self._sim = Simulation(scenario, seed=episode_seed, **self.sim_options)
        result = self._sim.reset()
        if self.record_path is not None:
            self._start_recording(scenario, episode_seed, result)
        self.episode_scenario = scenario
        self.interface.reset(scenario)
        self._result = result
        self._last_frame = None
        self._image = np.zeros(self._image_shape, dtype=np.uint8) if self.include_image else None
        self._keep_frame(result)
        self._prev_action = self.interface.neutral_action(self._sim.trim)
        self._touched = False
        ap, w = scenario.approach, scenario.wind
        info = {
            "t_s": float(result.truth.t_s),
            "outcome": result.outcome.value,
            "episode_seed": episode_seed,
            "initial": {
                "distance_m": ap.distance_m,
                "height_offset_m": ap.height_offset_m,
                "lateral_offset_m": ap.lateral_offset_m,
                "heading_error_deg": ap.heading_error_deg,
                "airspeed_mps": ap.airspeed_mps,
                "wind_speed_mps": w.speed_mps,
                "wind_from_deg": w.from_deg,
                "turbulence": w.turbulence,
                "turbulence_w20_mps": w.turbulence_w20_mps,
            },
        }
        return self._observe(result), info

    def step(self, action):
        if self._sim is None or self._result is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4,):
            raise ValueError(f"action must have shape (4,), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action {a.tolist()} contains NaN or infinity: actions must be finite")
        clipped = np.clip(a, -1.0, 1.0)
        t_before = self._result.truth.t_s
        controls = self.interface.controls(clipped, self._state_for_agent(self._result))
        result = self._sim.step(controls)
        self._result = result
        if self._recorder is not None:
            self._recorder.log_step(result, controls, estimate=result.nav if self.observation == "estimate" else None)
        self._keep_frame(result)
        dt = result.truth.t_s - t_before
        # the reward pays for what the aircraft does: the truth, whatever the agent observes
        terms = self._reward_terms(NavState.from_truth(result.truth), clipped, dt)
        reward = sum(terms.values())
        self._prev_action = clipped
        terminated = result.outcome in _TERMINAL
        truncated = result.outcome is Outcome.TIMEOUT
        info: dict[str, Any] = {
            "t_s": float(result.truth.t_s),
            "outcome": result.outcome.value,
            "reward_terms": terms,
            "action_clipped": bool(np.any(clipped != a)),
        }
        if terminated or truncated:
            td_truth = self._sim.touchdown()
            td = None if td_truth is None else touchdown_record(td_truth)
            info["reason"] = self._sim.reason
            info["touchdown"] = td
            info["is_success"] = PROJECT_BOUNDS.contains(result.outcome.value, td)
            if self._recorder is not None:
                from landsim.io.report import summarise

                self._recorder.close(summarise(self._sim, controller="gymnasium agent"))
                self._recorder = None
        return self._observe(result), reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array" or self._sim is None:
            return None
        frame = self._last_frame
        if frame is not None and frame.image is not None:
            from landsim.envs.view import camera_overlay
            from landsim.sensing.camera import project_points

            target = self._sim.camera.target
            centres = project_points(target.marker_centres_W_m, pose=frame.pose, intrinsics=frame.intrinsics)
            outline = project_points(target.outline_W_m, pose=frame.pose, intrinsics=frame.intrinsics)
            return camera_overlay(frame.image, centres_px=centres, outline_px=outline)
        from landsim.envs.view import approach_profile

        log = self._sim.logged()
        sim = self._sim
        return approach_profile(
            x_m=log["x_m"],
            height_m=log["height_m"],
            y_m=log["y_m"],
            reference=lambda x: self.interface.height_reference(x)[0],
            runway_x_m=(sim.threshold_x_m, sim.runway_end_x_m),
            runway_half_width_m=sim.scenario.runway.width_m / 2.0,
            title=f"{sim.scenario.name}  t = {log['t_s'][-1]:.1f} s  {sim.outcome.value}",
        )

    def close(self):
        self._close_sim()

    # ------------------------------------------------------------- internals
    def _start_recording(self, scenario, episode_seed: int, result) -> None:
        """Episode n (from 0) goes to record_path, ``<stem>-<n>.rrd`` from the second on."""
        from landsim.io.recorder import Recorder

        n, self._episodes = self._episodes, self._episodes + 1
        p = self.record_path
        path = p if n == 0 else p.with_name(f"{p.stem}-{n}{p.suffix}")
        target = self._sim.camera.target if self._sim.camera is not None else None
        self._recorder = Recorder(path, scenario=scenario, target=target,
                                  recording_name=f"{scenario.name} episode {n} seed {episode_seed}")
        self._recorder.log_reset(result)
    def _close_sim(self) -> None:
        if getattr(self, "_recorder", None) is not None:  # an episode left unfinished
            self._recorder.close(None)
            self._recorder = None
        if self._sim is not None:
            self._sim.close()
            self._sim = None

    def _state_for_agent(self, result: StepResult) -> NavState:
        return result.nav if self.observation == "estimate" else NavState.from_truth(result.truth)

    def _keep_frame(self, result: StepResult) -> None:
        frame = result.frame
        if frame is not None and getattr(frame, "image", None) is not None:
            self._last_frame = frame
            if self._image is not None:
                self._image = np.asarray(frame.image, dtype=np.uint8)

    def _observe(self, result: StepResult):
        state = self.interface.observe(self._state_for_agent(result))
        if not self.include_image:
            return state
        return {"state": state, "image": self._image.copy()}

    def _reward_terms(self, truth: NavState, action: np.ndarray, dt: float) -> dict[str, float]:
        """The reward terms of a step, from the TRUE state (``NavState.from_truth``), never the estimate."""
        rc = self.reward_config
        td = self._sim.touchdown()
        flying = td is None and not truth.on_ground
        if flying:
            e_h = abs(self.interface.glide_path_error_m(truth))
            e_h = e_h if math.isfinite(e_h) else math.inf
            e_v = abs(truth.airspeed_mps - self.episode_scenario.approach.airspeed_mps)
            e_v = e_v if math.isfinite(e_v) else math.inf
            glide_path = rc.glide_path_per_s * dt * (1.0 - min(e_h / rc.glide_path_scale_m, 1.0))
            airspeed = -rc.airspeed_per_s * dt * min(e_v / rc.airspeed_scale_mps, 1.0)
        else:
            glide_path = airspeed = 0.0
        y = abs(float(truth.pos_W_m[1]))
        centre_line = rc.centre_line_per_s * dt * (1.0 - min(y / rc.centre_line_scale_m, 1.0)) if math.isfinite(y) else 0.0
        effort = -rc.effort * float(np.sum((action - self._prev_action) ** 2))
        touchdown = 0.0
        if td is not None and not self._touched:
            self._touched = True
            k_along = max(0.0, 1.0 - abs(float(td.pos_W_m[0])) / 20.0)
            k_across = max(0.0, 1.0 - abs(float(td.pos_W_m[1])) / 4.0)
            k_sink = max(0.0, 1.0 - float(td.sink_rate_mps) / 2.0)
            touchdown = rc.touchdown * (0.3 * k_along + 0.3 * k_across + 0.4 * k_sink)
        outcome = {
            Outcome.LANDED: rc.landed,
            Outcome.CRASHED: rc.crashed,
            Outcome.OUT_OF_BOUNDS: rc.out_of_bounds,
            Outcome.TIMEOUT: rc.timeout,
            Outcome.INTERRUPTED: rc.crashed,
        }.get(self._sim.outcome, 0.0)
        return {
            "glide_path": float(glide_path),
            "centre_line": float(centre_line),
            "airspeed": float(airspeed),
            "effort": effort,
            "touchdown": float(touchdown),
            "outcome": float(outcome),
        }
