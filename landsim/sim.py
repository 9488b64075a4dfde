"""The simulation core: one approach episode, stepped at the physics rate.

The CLI, the benchmarks and the Gymnasium environment are thin shells
around :class:`Simulation`; it imports neither Gymnasium nor Rerun. One step:

    controls --> Dynamics (JSBSim, 120 Hz) --> TruthState --> NavState --> controller

The controller runs at ``[sensors] control_hz`` (default 40 Hz): JSBSim takes
120/control_hz physics steps with the controls held, checking ground contact
after each, and the full state is read once per control step. That keeps the
loop's overhead per physics step small next to JSBSim's own step.

``NavState`` is what a controller knows: with ``navigation="truth"`` it is
built from the truth; with ``navigation="estimate"`` it is the filter's
estimate (:class:`landsim.nav.navigator.Navigator`: IMU, GNSS, barometer and
vision fixes), judged against the truth by a
:class:`landsim.nav.evaluation.NavigationEvaluator` that the Simulation owns
beside the navigator (:attr:`Simulation.evaluator`; the navigator never sees
the truth except through its sensor models). The camera's gimbal and zoom
are pointed from that estimate (from the truth only in the truth loop), while
its images are always of the true camera pose. Everything a step delivered --
the camera frame, the vision fixes and detections, navigation events, the
controls applied -- is on its :class:`~landsim.state.StepResult`, which is
what shells (CLI, recorder, env) read.

Randomness: every noise source draws from its own ``numpy.random.Generator``,
made from the run seed and a fixed per-component key (:data:`landsim.rng.RNG_STREAMS`), so
the same seed gives the same episode bit for bit and adding a component does
not change another's noise.
"""

from __future__ import annotations

import math

import numpy as np

from landsim.clock import PHYSICS_DT_S, PHYSICS_HZ
from landsim.rng import make_rng
from landsim.scenario import Scenario, check_occluded_markers
from landsim.state import Controller, FixDelivery, NavState, Outcome, StepResult
from landsim.world.dynamics import (
    Controls,
    Dynamics,
    InitialCondition,
    Touchdown,
    TruthState,
)
from landsim.world.wind import DrydenTurbulence, GustModel, TurbulenceConfig

__all__ = [
    "Simulation",
    "LOG_COLUMNS",
    "GO_AROUND_CLIMB_S",
    "STOPPED_SPEED_MPS",
]


#: Ground speed below which the aircraft counts as stopped after touchdown.
STOPPED_SPEED_MPS = 0.3


#: after a controller declares a go-around, the episode flies on for this
#: long (the climb-out is judged too) before it ends as ``go-around``, s
GO_AROUND_CLIMB_S = 5.0

#: Columns of :attr:`Simulation.log` (one row per control step); the controls
#: are those the dynamics applied during the step (clipped to [-1, 1], see
#: :meth:`landsim.world.dynamics.Dynamics.step`), not those requested.
LOG_COLUMNS = (
    "t_s",
    "x_m",
    "y_m",
    "height_m",
    "vx_mps",
    "vy_mps",
    "vz_mps",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "p_radps",
    "q_radps",
    "r_radps",
    "airspeed_mps",
    "alpha_rad",
    "beta_rad",
    "wind_x_mps",
    "wind_y_mps",
    "wind_z_mps",
    "elevator",
    "aileron",
    "rudder",
    "throttle",
    "on_ground",
)


class Simulation:
    """One approach scenario with a given seed: reset, then step until done.

    Args:
        scenario: the validated scenario.
        seed: run seed; every random stream derives from it.
        aircraft: folder under ``aircraft/``.
    """

    CAMERA_MODES = ("off", "frames", "render")
    NAVIGATION_MODES = ("truth", "estimate")

    def __init__(
        self,
        scenario: Scenario,
        *,
        seed: int,
        aircraft: str = "x8",
        camera: str = "off",
        navigation: str = "truth",
    ):
        if not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if camera not in self.CAMERA_MODES:
            raise ValueError(f"camera = {camera!r}: use one of {', '.join(self.CAMERA_MODES)}")
        if navigation not in self.NAVIGATION_MODES:
            raise ValueError(f"navigation = {navigation!r}: use one of {', '.join(self.NAVIGATION_MODES)}")
        if navigation == "estimate" and camera == "off":
            camera = "frames"  # the estimate needs the camera; without images it runs the fast vision mode
        if navigation == "estimate":
            from landsim.nav.navigator import NavigationConfig, check_sensor_rates

            check_sensor_rates(scenario.sensors, NavigationConfig())  # a rate the polls cannot honour: ValueError
        self.scenario = scenario
        self.seed = int(seed)
        rw = scenario.runway
        self.dynamics = Dynamics(
            runway_heading_rad=math.radians(rw.heading_deg), field_elevation_m=rw.elevation_m, aircraft=aircraft
        )
        # Runway extent along W x: the aim point (x = 0) is threshold_to_aim_m past the threshold.
        self.threshold_x_m = -rw.threshold_to_aim_m
        self.runway_end_x_m = rw.length_m - rw.threshold_to_aim_m
        self._steps_limit = int(round(scenario.limits.time_s / PHYSICS_DT_S))
        #: physics steps per controller update (the controls are held in between)
        self.steps_per_control = PHYSICS_HZ // scenario.sensors.control_hz
        self.log = np.zeros((0, len(LOG_COLUMNS)))
        self.outcome = Outcome.RUNNING
        self.reason = ""
        self._n = 0
        self._rows = 0
        #: physics steps between camera frames
        self.steps_per_frame = PHYSICS_HZ // scenario.sensors.camera_hz
        self.camera_mode = camera
        self.camera = None
        if camera != "off":
            from landsim.sensing.camera_rig import CameraRig
            from landsim.sensing.render import RunwayConfig
            from landsim.target import load_target

            try:
                target = load_target(scenario.runway.target)
            except ValueError as exc:
                raise ValueError(f"[runway] target = {scenario.runway.target!r}: {exc}") from None
            check_occluded_markers(scenario, target.marker_ids)  # a ScenarioError (a ValueError) names the key
            self.camera = CameraRig(
                target=target,
                rng=make_rng(self.seed, "camera"),
                render=camera == "render",
                runway=RunwayConfig(length_m=rw.length_m, width_m=rw.width_m, threshold_x_m=self.threshold_x_m),
            )
        self.navigation = navigation
        #: the episode's Navigator (navigation="estimate"; made at reset)
        self.navigator = None
        #: its NavigationEvaluator: the per-fix records against the truth (navigation="estimate")
        self.evaluator = None
        self._truth_history: dict[float, tuple[int, TruthState]] = {}  # frame stamp -> (step, truth)

    # --------------------------------------------------------------- setup
    def wind_direction_W(self) -> np.ndarray:
        """Unit vector (2,) in W towards which the steady wind blows."""
        sc = self.scenario
        to_rel = math.radians(sc.wind.from_deg + 180.0 - sc.runway.heading_deg)
        return np.array([math.cos(to_rel), math.sin(to_rel)])

    def initial_condition(self) -> InitialCondition:
        """The scenario's start: on (or offset from) the glide path to the aim point."""
        ap = self.scenario.approach
        gp = math.radians(ap.glide_path_deg)
        height = ap.distance_m * math.tan(gp) + ap.height_offset_m
        # Start crabbed into the steady wind, so that the initial ground track
        # (not the heading) is the runway heading plus the heading error.
        cross = self.scenario.wind.speed_mps * self.wind_direction_W()[1]
        crab = math.asin(max(-0.9, min(0.9, -cross / ap.airspeed_mps)))
        return InitialCondition(
            pos_W_m=np.array([-ap.distance_m, ap.lateral_offset_m, -height]),
            yaw_rad=math.radians(ap.heading_error_deg) + crab,
            airspeed_mps=ap.airspeed_mps,
            flight_path_rad=-gp,
        )

    def reset(self) -> StepResult:
        """Start the episode; returns the first state."""
        sc = self.scenario
        w = sc.wind
        turb_seed = w.turbulence_seed
        if turb_seed < 0:
            turb_seed = int(make_rng(self.seed, "turbulence").integers(0, 2**31 - 1))
        # "milspec" is landsim's MIL-F-8785C model on the height above ground
        # (landsim.world.wind explains why not JSBSim's); "tustin" is JSBSim's.
        jsbsim_model = "none" if w.turbulence == "milspec" else w.turbulence
        self._turbulence = TurbulenceConfig(jsbsim_model, w.turbulence_w20_mps, w.turbulence_severity, turb_seed)
        self._gusts = GustModel(
            make_rng(self.seed, "gusts"),
            amplitude_mps=w.gust_mps,
            interval_s=w.gust_interval_s,
            length_s=w.gust_length_s,
            horizon_s=sc.limits.time_s,
        )
        self._wind_dir = self.wind_direction_W()
        self._dryden = None
        if w.turbulence == "milspec" and w.turbulence_w20_mps > 0.0:
            self._dryden = DrydenTurbulence(np.random.default_rng(turb_seed), w20_mps=w.turbulence_w20_mps,
                                            direction_W=self._wind_dir if w.speed_mps > 0.0 else None)
        ic = self.initial_condition()
        wind0 = self._wind_at(0.0)
        if self._dryden is not None:
            wind0 = wind0 + self._dryden.wind_W(-float(ic.pos_W_m[2]))
        truth = self.dynamics.reset(ic, wind_W_mps=wind0, turbulence=self._turbulence, trim=True,
                                    airframe=sc.airframe, atmosphere=sc.atmosphere)
        self.trim = self.dynamics.trim_controls()
        self.log = np.full((self._steps_limit // self.steps_per_control + 2, len(LOG_COLUMNS)), np.nan)
        self._n = 0
        self._rows = 0
        self.outcome = Outcome.RUNNING
        self.reason = ""
        self._go_around_t = None
        self._go_around_reason = ""
        self._last_controls = self.trim
        self._log_row(truth, self.trim)
        frame = None
        nav = NavState.from_truth(truth)
        delivered = {}
        camera_truth = calibration = None
        if self.camera is not None and not sc.camera_errors.is_ideal():
            from landsim.sensing.errors import CameraCalibration, CameraTruth

            # the episode's camera errors (the world's) and the calibration the aircraft flies with
            rig = self.camera
            camera_truth = CameraTruth(sc.camera_errors, rng=make_rng(self.seed, "camera_errors"), sensor=rig.sensor,
                                       lens=rig.config.lens, target=rig.target)
            calibration = CameraCalibration(sc.camera_errors, sensor=rig.sensor, lens=rig.config.lens)
        if self.navigation == "estimate":
            from landsim.nav.evaluation import NavigationEvaluator
            from landsim.nav.navigator import Navigator

            self.navigator = Navigator(
                scenario=sc, seed=self.seed, target=self.camera.target, gimbal=self.camera.config.gimbal,
                vision="render" if self.camera.renders else "fast", gravity_mps2=self.dynamics.gravity_mps2,
                earth_rate_W_radps=self.dynamics.earth_rate_W_radps, calibration=calibration, camera_truth=camera_truth,
            )
            self.navigator.reset(truth)
            self.evaluator = NavigationEvaluator(self.navigator)
            self._truth_history = {}
        if self.camera is not None:
            self.camera.restart(rng=make_rng(self.seed, "camera"), errors=camera_truth)
            self.camera.reset(truth, pointing=self._pointing())
            frame = self._take_frame(truth)
        self._next_frame_step = self.steps_per_frame
        if self.navigator is not None:
            nav, delivered = self._navigate(truth, frame, n_events=0)
        self._first = StepResult(truth, nav, self.outcome, frame, **delivered)
        return self._first

    def _predict(self, inertial: list) -> int:
        """The step's IMU samples into the filter (and the evaluator's twin); returns the
        number of navigation events before them (the step's events follow)."""
        nv = self.navigator
        n_events = len(nv.events)
        self.evaluator.on_imu(nv.on_inertial(inertial))
        return n_events

    def _navigate(self, truth: TruthState, frame, *, n_events: int) -> tuple[NavState, dict]:
        """GNSS, baro, vision and filter updates for this control step (after :meth:`_predict`);
        returns the estimate as a NavState and what the step delivered (StepResult fields)."""
        nv, ev = self.navigator, self.evaluator
        nv.on_truth(truth)
        measured, detections = False, ()
        if frame is not None and not truth.on_ground:
            # the truth when the frame was taken, by the time the aircraft stamps it with
            self._truth_history[frame.stamp_s] = (self._n, truth)
            look = nv.on_frame(frame)
            measured, detections = look.measured, look.detections
            if look.fix is not None:
                ev.on_fix_queued(look.fix)
        fixes = []
        for d in nv.deliver(truth.t_s):
            fix, res = d.fix, d.result
            ev.on_fix_delivered(fix, accepted=res.accepted, estimate=d.estimate, truth_fix=self._truth_at(fix.t_s),
                                truth_now=truth)
            fixes.append(FixDelivery(t_s=fix.t_s, t_delivered_s=truth.t_s, R_WA=fix.R_WA, pos_W_m=fix.pos_W_m,
                                     n_markers=fix.n_markers, rms_px=fix.rms_px, accepted=res.accepted,
                                     reason=res.reason, nis=res.nis))
        # keep the truth of the last second of frames (for the vision-fix statistics)
        old = self._n - PHYSICS_HZ
        for k in [k for k, (n, _) in self._truth_history.items() if n < old]:
            del self._truth_history[k]
        delivered = {"vision_fixes": tuple(fixes), "frame_measured": measured, "detections": detections,
                     "events": tuple(nv.events[n_events:])}
        nav = nv.nav_state(truth)
        ev.on_step(nv.last_estimate, truth)
        return nav, delivered

    def _truth_at(self, t_stamp_s: float) -> TruthState | None:
        """The truth at the time a frame stamped ``t_stamp_s`` was taken (frames of the last second)."""
        hit = self._truth_history.get(t_stamp_s)
        return None if hit is None else hit[1]

    def _pointing(self):
        """What the gimbal and the zoom are pointed from: the navigation's estimate
        where there is one, else (the truth loop) None, i.e. the truth.

        The estimate is the filter's at this step's time: after this step's IMU
        samples (:meth:`_predict`), before this step's GNSS, baro and vision
        measurements are fused -- the frame about to be taken is one of them,
        so the pointing cannot wait for them. A real gimbal is commanded from
        the inertially propagated solution in the same way. Deterministic: the
        same state at the same point of every step.
        """
        if self.navigator is None:
            return None
        from landsim.sensing.camera_rig import Pointing

        R_WA, pos_W_m = self.navigator.pointing_estimate()
        return Pointing(R_WA=R_WA, pos_W_m=pos_W_m, aim_offset_W_m=self.navigator.aim_offset_W_m)

    def _take_frame(self, truth: TruthState):
        """A camera frame: always steps gimbal and zoom (pointed from :meth:`_pointing`,
        the zoom widening while the navigator has lost the target); renders only in
        the air and within the vision range. The range is the camera's slant range
        to the target (CameraFrame.slant_range_m), the one the navigator measures
        frames by: a frame is rendered exactly when the vision may use it."""
        return self.camera.frame(truth, render=not truth.on_ground, max_range_m=self.scenario.sensors.vision_range_m,
                                 pointing=self._pointing(),
                                 search=self.navigator is not None and self.navigator.target_lost)

    def _wind_at(self, t_s: float) -> np.ndarray:
        speed = self.scenario.wind.speed_mps + self._gusts(t_s)
        return np.array([speed * self._wind_dir[0], speed * self._wind_dir[1], 0.0])

    # ---------------------------------------------------------------- step
    def step(self, controls: Controls) -> StepResult:
        """Hold ``controls`` for one control period (``steps_per_control`` physics steps).

        The period ends early at the touchdown or any other ground contact, so
        that contact is judged the moment it happens.
        """
        if self.outcome is not Outcome.RUNNING:
            raise RuntimeError(f"the episode has ended ({self.outcome.value}); call reset()")
        if self._dryden is not None:
            s0 = self.dynamics.state
            height = -float(s0.pos_W_m[2])
            self._dryden.advance(height_m=height, airspeed_mps=s0.airspeed_mps,
                                 dt_s=self.steps_per_control * PHYSICS_DT_S)
            self.dynamics.set_wind(self._wind_at(s0.t_s) + self._dryden.wind_W(height))
        elif self._gusts.starts_s.size:
            self.dynamics.set_wind(self._wind_at(self.dynamics.state.t_s))
        before = self.dynamics.state.t_s
        n = min(self.steps_per_control, self._steps_limit - self._n)
        inertial = [] if self.navigator is not None else None
        truth = self.dynamics.step(controls, steps=n, inertial=inertial)
        applied = self.dynamics.applied_controls
        self._n += int(round((truth.t_s - before) / PHYSICS_DT_S))
        self._last_controls = applied
        self._log_row(truth, applied)
        self.outcome, self.reason = self._judge(truth)
        n_events = self._predict(inertial) if self.navigator is not None else 0  # before the frame: see _pointing
        frame = None
        if self.camera is not None and self._n >= self._next_frame_step:
            frame = self._take_frame(truth)
            self._next_frame_step += self.steps_per_frame
        delivered = {}
        if self.navigator is not None:
            nav, delivered = self._navigate(truth, frame, n_events=n_events)
        else:
            nav = NavState.from_truth(truth)
        return StepResult(truth, nav, self.outcome, frame, controls=applied, **delivered)

    @property
    def go_around_t_s(self) -> float | None:
        """When the controller declared a go-around (None: it has not)."""
        return self._go_around_t

    def go_around(self, reason: str) -> None:
        """The controller abandons the approach (the first call counts): the
        episode goes on for :data:`GO_AROUND_CLIMB_S` -- the climb-out is flown
        and judged like the rest (a ground contact in it is a touchdown or a
        crash) -- then ends as :attr:`Outcome.GO_AROUND`."""
        if self._go_around_t is None and self.outcome is Outcome.RUNNING:
            self._go_around_t = float(self.dynamics.state.t_s)
            self._go_around_reason = str(reason)

    def interrupt(self, reason: str = "interrupted") -> None:
        """Mark a running episode as stopped from outside (Ctrl-C, an error)."""
        if self.outcome is Outcome.RUNNING:
            self.outcome, self.reason = Outcome.INTERRUPTED, reason

    def _judge(self, s: TruthState) -> tuple[Outcome, str]:
        lim = self.scenario.limits
        x, y = float(s.pos_W_m[0]), float(s.pos_W_m[1])
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(s.pos_W_m[2])):
            return Outcome.CRASHED, "the dynamics diverged (non-finite state)"
        if s.structure_contact:
            return Outcome.CRASHED, "a part other than the landing gear touched the ground"
        td = self.dynamics.touchdown
        if td is not None:
            if td.sink_rate_mps > lim.hard_touchdown_mps:
                return Outcome.CRASHED, f"hard touchdown: sink rate {td.sink_rate_mps:.2f} m/s > {lim.hard_touchdown_mps} m/s"
            half = self.scenario.runway.width_m / 2.0
            if not (self.threshold_x_m <= td.pos_W_m[0] <= self.runway_end_x_m) or abs(td.pos_W_m[1]) > half:
                return Outcome.OUT_OF_BOUNDS, "touched down outside the runway"
            if abs(y) > half or x > self.runway_end_x_m:
                return Outcome.OUT_OF_BOUNDS, "ran off the runway"
            if s.on_ground and s.groundspeed_mps < STOPPED_SPEED_MPS:
                return Outcome.LANDED, "stopped on the runway"
        else:
            if abs(y) > lim.max_lateral_m or s.height_m > lim.max_height_m:
                return Outcome.OUT_OF_BOUNDS, "left the approach box"
            if x > self.runway_end_x_m and self._go_around_t is None:  # a go-around climbs out over it
                return Outcome.OUT_OF_BOUNDS, "overflew the runway end without touching down"
        if td is None and self._go_around_t is not None and s.t_s >= self._go_around_t + GO_AROUND_CLIMB_S - 1e-9:
            return Outcome.GO_AROUND, f"went around at {self._go_around_t:.1f} s: {self._go_around_reason}"
        if self._n >= self._steps_limit:
            return Outcome.TIMEOUT, f"time limit of {lim.time_s:g} s reached"
        return Outcome.RUNNING, ""

    def _log_row(self, s: TruthState, c: Controls) -> None:
        if self._rows >= self.log.shape[0]:
            return
        self.log[self._rows] = (
            s.t_s,
            s.pos_W_m[0],
            s.pos_W_m[1],
            -s.pos_W_m[2],
            s.vel_W_mps[0],
            s.vel_W_mps[1],
            s.vel_W_mps[2],
            s.roll_rad,
            s.pitch_rad,
            s.yaw_rad,
            s.rate_A_radps[0],
            s.rate_A_radps[1],
            s.rate_A_radps[2],
            s.airspeed_mps,
            s.alpha_rad,
            s.beta_rad,
            s.wind_W_mps[0],
            s.wind_W_mps[1],
            s.wind_W_mps[2],
            c.elevator,
            c.aileron,
            c.rudder,
            c.throttle,
            float(s.on_ground),
        )
        self._rows += 1

    # ------------------------------------------------------------- results
    @property
    def steps(self) -> int:
        """Physics steps taken since reset."""
        return self._n

    def logged(self) -> dict[str, np.ndarray]:
        """The log so far, as named columns."""
        rows = self.log[: self._rows]
        return {name: rows[:, i] for i, name in enumerate(LOG_COLUMNS)}

    def touchdown(self) -> Touchdown | None:
        return self.dynamics.touchdown

    def close(self) -> None:
        """Release the renderer (if any)."""
        if self.camera is not None:
            self.camera.close()

    def run(self, controller: Controller, *, progress=None, on_frame=None, on_step=None, reset: bool = True) -> Outcome:
        """Fly the whole episode with ``controller``; ``progress(t_s)`` is called every 0.1 s of sim time,
        ``on_frame(frame)`` at every camera frame and ``on_step(result, controls)`` after every step
        (with ``controls=None`` for the first state), e.g. by a recorder.

        With ``reset=False`` the episode continues from the state of an
        earlier :meth:`reset` (the CLI resets first to report trim errors
        before it writes anything).
        """
        if reset or self._rows == 0:
            first = self.reset()
        else:
            first = self._first
        result = first
        if on_frame is not None and first.frame is not None:
            on_frame(first.frame)
        if on_step is not None:
            on_step(first, None)
        controller.reset(self.scenario)
        next_report = 0.0
        while not result.done:
            controls = controller.act(result.nav)
            reason = getattr(controller, "go_around_reason", "")
            if reason:
                self.go_around(reason)
            result = self.step(controls)
            if on_frame is not None and result.frame is not None:
                on_frame(result.frame)
            if on_step is not None:
                on_step(result, controls)
            if progress is not None and result.truth.t_s >= next_report:
                progress(result.truth.t_s)
                next_report = result.truth.t_s + 0.1
        return self.outcome
