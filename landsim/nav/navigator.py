"""Navigation: the aircraft's sensors, its vision fixes and the filter, per step.

This is what turns the truth into what a controller may know. Per control
step of :class:`landsim.sim.Simulation` (``navigation="estimate"``):

1. every physics step's true body rates and specific force go through the IMU
   model (``imu_hz``) and each sample into ``NavFilter.predict``;
2. GNSS (position, velocity) and barometric height are sampled when due and
   queued with their latency. They are polled once per control step: each is
   sampled at the first poll at or after each of its due times, which are
   exactly one sensor period apart (counted from the previous due time, not
   from the sample), so its mean rate is right whatever the control rate --
   also when rates do not nest (24 Hz GNSS with 40 Hz control) and after the
   touchdown shortens a control step. A sensor faster than the polls cannot
   be honoured: :func:`check_sensor_rates`;
3. at a camera frame inside the vision range a pose is measured -- from the
   rendered image (detector + solver) or, in fast mode, from the exact
   projection of the decodable markers plus calibrated pixel noise (same
   solver) -- and turned into an attitude + position fix with the gimbal's
   encoder angles (:mod:`landsim.vision.fix`), queued with the camera latency;
4. whatever is due is delivered to the filter, at the time it was taken
   (the filter rolls back for late measurements);
5. the estimate becomes the :class:`~landsim.state.NavState` the controller
   sees (body rates: gyro minus the estimated bias; airspeed: a pitot model;
   weight on wheels: the gear switch).

What the navigator uses is what the aircraft could know: its sensors'
measurements, the frame's encoder angles and image (in fast mode the exact
projection of the markers, which stands in for the image), and the filter.
The truth enters only as the input of the sensor models -- IMU, GNSS and
barometer, the pitot (airspeed + noise) and the gear switch (weight on
wheels) -- and of the initial alignment (truth + a random error drawn from
the filter's initial covariance).

Faults from the scenario's ``[faults]`` table are injected here: camera
outage, occluded markers, a wrong vision fix or a burst of them, gyro and
accelerometer bias steps, GNSS outage and position jump, barometer drift,
IMU dropout, a frozen camera; each is an event
(:class:`~landsim.state.NavEvent`) in :attr:`Navigator.events`. What the
aircraft does about them is its own: the filter's gate and its recovery by
bias-jump runs (:mod:`landsim.nav.recovery`); coasting on the last IMU sample
through a dropout, with the motion it cannot see as process noise; refusing a
frame whose detections repeat the previous frame's bit for bit (a stale
image); the barometer's bias as a filter state. Injected wrong fixes are
counted, and those the filter accepted (:attr:`Navigator.wrong_fixes_accepted`).

Judging the navigation against the truth (per vision fix the truth, the fix
and the fused estimate; the IMU-only dead-reckoning twin) is not done here
but by :class:`landsim.nav.evaluation.NavigationEvaluator`, which observes
the navigator from outside: the Simulation hands it the IMU samples, the fixes
and the estimates that the methods below return, and the truth.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from landsim.clock import PHYSICS_HZ, step_index
from landsim.frames import euler_to_R, rot_x, rotvec_to_R
from landsim.nav.filter import (
    FilterConfig,
    NavEstimate,
    NavFilter,
    UpdateResult,
    initial_covariance,
)
from landsim.sensing.baro import MS5611, Baro
from landsim.sensing.camera import GimbalState, camera_angular_rate_C_radps
from landsim.sensing.delivery import DeliveryQueue
from landsim.sensing.gnss import UBLOX_NEO_M8N, Gnss
from landsim.sensing.imu import ICM_20602, Imu
from landsim.state import MarkerDetection, NavEvent, NavState
from landsim.vision.fix import VisionFix, vision_fix_from_pose

__all__ = [
    "NavigationConfig",
    "check_sensor_rates",
    "FrameLook",
    "DeliveredFix",
    "Navigator",
    "fix_from_detections",
]


@dataclass(frozen=True)
class NavigationConfig:
    """Sensors and filter settings (defaults: ICM-20602 IMU, u-blox M8N GNSS, MS5611 baro).

    ``initial_*_sigma``: 1-sigma of the filter's initial error (drawn from the
    ``nav_init`` stream), as after an in-flight alignment from GNSS and the
    IMU: attitude 1 deg, velocity 0.3 m/s, position 2 m, gyro bias 0.05 deg/s
    (residual of a ground calibration), accelerometer bias 0.05 m/s^2.
    ``pixel_sigma_px``: image noise the solver assumes for the marker centres
    (the rendered chain measures 0.014-0.024 px, landsim.vision.fast; 0.05 px
    leaves room for unmodelled errors). ``airspeed_sigma_mps``: pitot noise.
    ``lost_after_frames``: frames in a row measured without a pose after which
    the target counts as lost (:attr:`Navigator.target_lost`: the camera's
    zoom widens to re-acquire it).
    """

    imu: object = ICM_20602
    gnss: object = UBLOX_NEO_M8N
    baro: object = MS5611
    initial_attitude_sigma_rad: float = math.radians(1.0)
    initial_velocity_sigma_mps: float = 0.3
    initial_position_sigma_m: float = 2.0
    initial_gyro_bias_sigma_radps: float = math.radians(0.05)
    initial_accel_bias_sigma_mps2: float = 0.05
    pixel_sigma_px: float = 0.05
    airspeed_sigma_mps: float = 0.3
    encoder_sigma_rad: float = float(2 * np.pi / 2**14 / math.sqrt(12))  #: quantisation of 14-bit encoders
    min_markers: int = 6
    lost_after_frames: int = 3


def check_sensor_rates(sensors, config: NavigationConfig) -> None:
    """ValueError unless the barometer's rate can be honoured: like GNSS and the
    camera it is polled once per control step, so it may not be faster than
    ``[sensors] control_hz``. (The scenario's own rates, GNSS and camera, are
    checked when the scenario is loaded; the barometer's rate is the
    navigation's, ``config.baro``.)"""
    control = sensors.control_hz
    baro = config.baro
    if baro.rate_hz > control:
        raise ValueError(f"[sensors] control_hz = {control} is below the barometer's rate ({baro.rate_hz} Hz, "
                         f"{baro.name}), which is polled at control steps: use control_hz >= {baro.rate_hz}")


class _DueTimes:
    """When a sensor of ``rate_hz`` is due, for polls at arbitrary physics steps.

    Due steps are ``first, first + period, first + 2 period, ...`` (period =
    PHYSICS_HZ / rate_hz steps); :meth:`poll` is true at the first poll at or
    after each, and the next due step is the previous one plus one period --
    not the poll's step plus one -- so the mean rate is exact. A poll that is
    more than a period late (polls slower than the rate) takes one sample and
    skips the due times it missed.
    """

    def __init__(self, rate_hz: int, first_step: int):
        self.period = PHYSICS_HZ // int(rate_hz)
        self.next_step = -(-int(first_step) // self.period) * self.period  # first multiple of the period >= first_step

    def poll(self, step: int) -> bool:
        if step < self.next_step:
            return False
        self.next_step += self.period
        if self.next_step <= step:
            self.next_step += ((step - self.next_step) // self.period + 1) * self.period
        return True


@dataclass(frozen=True)
class FrameLook:
    """What :meth:`Navigator.on_frame` made of a camera frame."""

    measured: bool  #: the vision ran on the frame (in range, camera working, an image to look at)
    detections: tuple[MarkerDetection, ...] = ()  #: the markers the pose was solved from; () without a pose
    fix: VisionFix | None = None  #: the fix queued for the filter (after any injected fault), if any


@dataclass(frozen=True)
class DeliveredFix:
    """A vision fix :meth:`Navigator.deliver` gave the filter: the fix, the
    filter's verdict and its estimate right after the update."""

    fix: VisionFix
    result: UpdateResult
    estimate: NavEstimate


class Navigator:
    """Sensors + vision + filter for one episode (see the module docstring).

    Args:
        scenario: the scenario (sensor rates, vision range, faults).
        seed: the run seed (each sensor has its own stream).
        target: the target seen by the camera.
        gimbal: the gimbal configuration (R_CA from encoder angles, mount).
        vision: "render" (detector on the rendered image) or "fast".
        gravity_mps2: gravity at the runway.
        earth_rate_W_radps: keyword-only, the earth's rotation in W (3,)
            [rad/s], for the filter's Coriolis term; None = W taken as inertial.
        config: sensor and filter settings.
    """

    def __init__(
        self, *, scenario, seed: int, target, gimbal, vision: str, gravity_mps2: float, config: NavigationConfig | None = None,
        earth_rate_W_radps=None, calibration=None, camera_truth=None,
    ):
        from landsim.rng import make_rng  # (sim imports this module lazily)

        if vision not in ("render", "fast"):
            raise ValueError(f"vision = {vision!r}: use 'render' or 'fast'")
        self.config = config if config is not None else NavigationConfig()
        check_sensor_rates(scenario.sensors, self.config)
        self.scenario = scenario
        self.target = target
        self.gimbal = gimbal
        self.vision = vision
        sens = scenario.sensors
        cfg = self.config
        # The aircraft's IMU was calibrated on the ground before take-off: its
        # turn-on biases are the residuals of that calibration, the filter's
        # initial bias uncertainty (the datasheet's turn-on tolerances are for
        # an uncalibrated part).
        imu_spec = dataclasses.replace(
            cfg.imu,
            gyro_turn_on_bias_sigma_radps=(cfg.initial_gyro_bias_sigma_radps,) * 3,
            accel_turn_on_bias_sigma_mps2=(cfg.initial_accel_bias_sigma_mps2,) * 3,
        )
        self.imu = Imu(imu_spec, make_rng(seed, "imu"), rate_hz=sens.imu_hz)
        self.gnss = Gnss(dataclasses.replace(cfg.gnss, rate_hz=sens.gnss_hz), make_rng(seed, "gnss"))
        self.baro = Baro(cfg.baro, make_rng(seed, "baro"))
        self._rng_vision = make_rng(seed, "vision")
        self._rng_air = make_rng(seed, "airspeed")
        self._rng_init = make_rng(seed, "nav_init")
        fc = FilterConfig.from_imu(cfg.imu, imu_rate_hz=sens.imu_hz, max_delay_s=max(0.5, 2 * sens.camera_latency_s + 0.2))
        fc = dataclasses.replace(fc, imu_interval_means=True, gravity_mps2=gravity_mps2)  # see on_inertial
        if earth_rate_W_radps is not None:
            fc = dataclasses.replace(fc, earth_rate_W_radps=tuple(float(w) for w in earth_rate_W_radps))
        # A real camera's constant misalignment (mount, encoder offsets): the filter
        # estimates it (three more states) rather than take it for noise on every fix.
        sigma_m = 0.0 if calibration is None else calibration.misalignment_sigma_rad(target)
        self._misalignment_state = sigma_m > 0.0
        if self._misalignment_state:
            fc = dataclasses.replace(fc, camera_misalignment_sigma_rad=sigma_m)
        # The barometer's turn-on bias and drift are a filter state (see deliver)
        fc = dataclasses.replace(fc, baro_bias_sigma_m=cfg.baro.bias_turn_on_sigma_m,
                                 baro_bias_walk_m_per_sqrt_s=cfg.baro.bias_walk_m_per_sqrt_s)
        self.filter = NavFilter(fc)
        self.queue: DeliveryQueue = DeliveryQueue()
        self.vision_failures = 0  #: frames measured without a pose
        self._failures_in_a_row = 0
        self.events: list[NavEvent] = []  #: every event so far, in time order
        #: what the aircraft knows of its camera (landsim.sensing.errors.CameraCalibration; None: the ideal camera)
        self.calibration = calibration
        self._ideal_camera = calibration is None or calibration.errors.is_ideal()
        self._last_rate_A_radps = np.zeros(3)  # gyro less bias, last IMU sample (rolling shutter, timing errors)
        self._fast = None
        if vision == "fast":
            from landsim.vision.fast import FastVision, PixelNoiseModel

            # the fast mode is a model of the camera, so it images the target as it truly lies
            # (camera_truth: landsim.sensing.errors.CameraTruth) and labels it as surveyed
            if camera_truth is None:
                self._fast = FastVision(target)
            else:
                e = camera_truth.errors
                self._fast = FastVision(camera_truth.target, surveyed=target,
                                        heights_m=camera_truth.marker_heights_m(camera_truth.target.marker_ids),
                                        noise=PixelNoiseModel(e.pixel_noise_floor_px, e.pixel_noise_k_px2))
        f = scenario.faults
        self._occluded = {int(i) for i in f.occluded_markers.split(",") if i.strip()} if f.occluded_markers else set()
        self._bias_step_done = False
        self._accel_step_done = False
        self._wrong_fixes_left = f.wrong_fix_count if f.wrong_fix_time_s >= 0.0 else 0
        self._last_dets = None  # the raw detections of the last frame measured (a repeated image is refused)
        self._last_fed = None  # the last IMU sample the filter was given (coasting through a dropout)
        self._coast_steps = 0
        self._fault_started: set[str] = set()
        #: image times of the wrong fixes injected, and how many of them the filter accepted
        self.wrong_fix_times: list[float] = []
        self.wrong_fixes_accepted = 0
        self.repeated_frames = 0  #: frames refused because their image repeated the previous one
        #: (3,) m in W: what the gimbal adds to its aim point, from where the image last showed the
        #: target against the estimate (see _track); zero until the first pose
        self.aim_offset_W_m = np.zeros(3)
        self._repeated = self._repeating = False

    # ------------------------------------------------------------- episode
    def reset(self, truth) -> None:
        """Initialise the filter at the truth plus a random initial error."""
        cfg = self.config
        cov = initial_covariance(
            attitude_sigma_rad=cfg.initial_attitude_sigma_rad,
            velocity_sigma_mps=cfg.initial_velocity_sigma_mps,
            position_sigma_m=cfg.initial_position_sigma_m,
            gyro_bias_sigma_radps=cfg.initial_gyro_bias_sigma_radps,
            accel_bias_sigma_mps2=cfg.initial_accel_bias_sigma_mps2,
        )
        e = self._rng_init.standard_normal(15) * np.sqrt(np.diag(cov))
        R_true = euler_to_R(truth.yaw_rad, truth.pitch_rad, truth.roll_rad)
        # truth = estimate * Exp(dtheta)  =>  estimate = truth * Exp(-dtheta)
        R_est = R_true @ rotvec_to_R(-e[0:3])
        self.filter.initialize(
            t_s=truth.t_s,
            R_WA=R_est,
            vel_W_mps=truth.vel_W_mps - e[3:6],
            pos_W_m=truth.pos_W_m - e[6:9],
            gyro_bias_A_radps=-e[9:12],
            accel_bias_A_mps2=-e[12:15],
            cov=cov,
        )
        self._w_prev = truth.rate_A_radps.copy()
        self._f_prev = truth.specific_force_A_mps2.copy()
        self._f_prev2 = self._f_prev
        self._acc_w, self._acc_f, self._acc_n = np.zeros(3), np.zeros(3), 0
        first = step_index(truth.t_s)
        self._gnss_due = _DueTimes(self.gnss.rate_hz, first)
        self._baro_due = _DueTimes(self.baro.rate_hz, first)

    # ---------------------------------------------------------------- step
    def on_inertial(self, samples: list[tuple]) -> list:
        """Feed the physics steps' true rates and specific forces through the IMU into the filter;
        returns the IMU samples (:class:`~landsim.sensing.imu.ImuSample`) the filter was given.

        Each IMU sample is the mean over its interval (as a real IMU's
        delta-angle / delta-velocity outputs are), taken as JSBSim's own
        kinematics move the aircraft: JSBSim advances the attitude with the
        body rate at the start of each physics step (rectangular rule,
        ``simulation/integrator/position/rotational`` = 1) and the velocity
        with the Adams-Bashforth-2 mean of the accelerations (``.../rate/
        translational`` = 3). Feeding end-of-step rates to a trapezoidal
        filter instead leaves an attitude error of half the rate change times
        a step -- 0.01-0.04 deg in turbulence, several times the vision
        noise -- that the filter would take for vision outliers.
        """
        f = self.scenario.faults
        fed = []
        for t, p, q, r, fx, fy, fz in samples:
            w_start, f_start, f_before = self._w_prev, self._f_prev, self._f_prev2
            self._w_prev, self._f_prev2, self._f_prev = np.array((p, q, r)), self._f_prev, np.array((fx, fy, fz))
            self._acc_w += w_start
            self._acc_f += 1.5 * f_start - 0.5 * f_before
            self._acc_n += 1
            if not self._bias_step_done and f.imu_bias_step_time_s >= 0.0 and t >= f.imu_bias_step_time_s:
                self.imu.add_bias_step(gyro_A_radps=np.radians(f.imu_gyro_bias_step_dps) * np.ones(3))
                self._bias_step_done = True
                self.events.append(NavEvent(t, "imu_bias_step", f"IMU gyro bias step of {f.imu_gyro_bias_step_dps} deg/s on each axis"))
            if not self._accel_step_done and f.accel_bias_step_time_s >= 0.0 and t >= f.accel_bias_step_time_s:
                self.imu.add_bias_step(accel_A_mps2=f.accel_bias_step_mps2 * np.ones(3))
                self._accel_step_done = True
                self.events.append(NavEvent(t, "accel_bias_step",
                                            f"IMU accelerometer bias step of {f.accel_bias_step_mps2} m/s^2 on each axis"))
            if not self.imu.due(t):
                continue
            n = self._acc_n
            sample = self.imu.sample(t_s=t, rate_A_radps=self._acc_w / n, specific_force_A_mps2=self._acc_f / n)
            self._acc_w, self._acc_f, self._acc_n = np.zeros(3), np.zeros(3), 0
            if self._fault_active("imu_dropout", t, f.imu_dropout_start_s, f.imu_dropout_length_s,
                                  "IMU dropout: the filter coasts on the last sample"):
                sample = self._coast(t)
            else:
                self._coast_steps = 0
            self.filter.predict(sample)
            if self._coast_steps:
                self._coasting_noise()
            self._last_fed = sample
            fed.append(sample)
        if fed and not self._ideal_camera:  # the body rate as the aircraft knows it: the last gyro sample less the bias estimate
            self._last_rate_A_radps = fed[-1].gyro_A_radps - self.filter.gyro_bias()
        return fed

    #: coasting through an IMU dropout: the body rate and specific force are taken
    #: to stay at the last sample's, off by at most these (1-sigma) over the
    #: dropout (an approach's rates change by a few deg/s over half a second)
    COAST_RATE_SIGMA_RADPS = math.radians(3.0)
    COAST_ACCEL_SIGMA_MPS2 = 0.5

    def _coast(self, t: float):
        """The sample the filter is given in a dropout: the last one it had, at ``t``."""
        self._coast_steps += 1
        last = self._last_fed
        if last is None:
            raise RuntimeError("an IMU dropout before the first IMU sample: nothing to coast on")
        return dataclasses.replace(last, t_s=t)

    def _coasting_noise(self) -> None:
        """Variance for the motion a coasting predict did not see: an unknown constant
        rate (specific force) error of the COAST sigmas, k steps into the dropout, has
        grown the error variance to (sigma k dt)^2, i.e. by sigma^2 dt^2 (2k - 1) this step."""
        k, dt = self._coast_steps, 1.0 / self.imu.rate_hz
        grow = dt * dt * (2 * k - 1)
        self.filter.add_process_noise(attitude_rad2=self.COAST_RATE_SIGMA_RADPS**2 * grow,
                                      velocity_m2ps2=self.COAST_ACCEL_SIGMA_MPS2**2 * grow)

    def _fault_active(self, name: str, t: float, start_s: float, length_s: float, text: str) -> bool:
        """True while the fault ``name`` of the scenario is on at ``t`` (its first step is an event)."""
        on = 0.0 <= start_s <= t < start_s + length_s
        if on and name not in self._fault_started:
            self._fault_started.add(name)
            self.events.append(NavEvent(t, name, f"{text} (from {start_s:g} s for {length_s:g} s)"))
        return on

    def on_truth(self, truth) -> None:
        """Poll GNSS and barometer (sensor models of ``truth``): a sample due at or
        before ``truth.t_s`` is taken now and goes into the delivery queue."""
        step = step_index(truth.t_s)
        f, t = self.scenario.faults, truth.t_s
        if self._gnss_due.poll(step):
            fix = self.gnss.sample(t_s=t, pos_W_m=truth.pos_W_m, vel_W_mps=truth.vel_W_mps)
            if self._fault_active("gnss_jump", t, f.gnss_jump_time_s, f.gnss_jump_length_s,
                                  f"GNSS position jump of {f.gnss_jump_m:g} m across the runway"):
                fix = dataclasses.replace(fix, pos_W_m=fix.pos_W_m + np.array([0.0, f.gnss_jump_m, 0.0]))
            if not self._fault_active("gnss_outage", t, f.gnss_outage_start_s, f.gnss_outage_length_s, "GNSS outage"):
                self.queue.push(fix)
        if self._baro_due.poll(step):
            sample = self.baro.sample(t_s=t, height_m=-float(truth.pos_W_m[2]))
            if self._fault_active("baro_drift", t, f.baro_drift_start_s, math.inf,
                                  f"barometer drift of {f.baro_drift_mps:g} m/s"):
                sample = dataclasses.replace(sample, height_m=sample.height_m + f.baro_drift_mps * (t - f.baro_drift_start_s))
            self.queue.push(sample)

    def on_frame(self, frame) -> FrameLook:
        """A camera frame: measure the pose (if in the vision range), queue the fix."""
        sc = self.scenario
        f = sc.faults
        if frame.slant_range_m > sc.sensors.vision_range_m:
            return FrameLook(measured=False)
        if f.camera_outage_start_s >= 0.0 and f.camera_outage_start_s <= frame.t_s < f.camera_outage_start_s + f.camera_outage_length_s:
            return FrameLook(measured=False)
        frozen = self._fault_active("camera_freeze", frame.t_s, f.camera_freeze_start_s, f.camera_freeze_length_s,
                                    "frozen camera: the last image again")
        measured, detections, fix = self._measure(frame, repeat_last=frozen)
        if measured and fix is None and self._repeated:
            return FrameLook(measured=False)  # a repeated image: no new measurement (not a vision failure)
        if fix is None:
            self.vision_failures += 1
            self._failures_in_a_row += 1
            return FrameLook(measured=measured, detections=detections)
        self._failures_in_a_row = 0
        self._track(frame, detections)
        wrong = False
        if self._wrong_fixes_left and f.wrong_fix_time_s <= frame.t_s:
            # rotate the measured attitude by wrong_fix_deg about the body x axis
            fix = _replace_attitude(fix, fix.R_WA @ rot_x(math.radians(f.wrong_fix_deg)))
            self._wrong_fixes_left -= 1
            self.wrong_fix_times.append(fix.t_s)
            wrong = True
            self.events.append(NavEvent(frame.t_s, "wrong_fix", f"wrong vision fix injected ({f.wrong_fix_deg} deg in roll)"))
        self.queue.push(_Delivered(fix, frame.t_s + sc.sensors.camera_latency_s, wrong))  # arrives a latency after it was taken
        return FrameLook(measured=True, detections=detections, fix=fix)

    def deliver(self, t_s: float) -> list[DeliveredFix]:
        """Fuse everything due at ``t_s``; returns the vision fixes fused or rejected, each with the
        filter's estimate right after its update (for an evaluator)."""
        fixes = []
        for item in self.queue.pop_due(t_s):
            if isinstance(item, _Delivered):
                fix = item.fix
                res = self.filter.update_pose(fix.t_s, fix.R_WA, fix.pos_W_m, fix.cov_pose, frame="A",
                                              R_CA=fix.R_CA if self._misalignment_state else None)
                if not res.accepted:
                    self.events.append(NavEvent(t_s, "fix_rejected",
                                                f"vision fix of t = {fix.t_s:.2f} s rejected ({res.reason}, NIS {res.nis:.1f})"))
                elif item.wrong:
                    self.wrong_fixes_accepted += 1
                    self.events.append(NavEvent(t_s, "wrong_fix_accepted",
                                                f"the wrong vision fix of t = {fix.t_s:.2f} s was accepted (NIS {res.nis:.1f})"))
                fixes.append(DeliveredFix(fix, res, self.filter.estimate()))
            elif hasattr(item, "vel_W_mps"):  # GNSS
                self.filter.update_position(item.t_s, item.pos_W_m, item.pos_cov_W_m2)
                self.filter.update_velocity(item.t_s, item.vel_W_mps, item.vel_cov_W_m2ps2)
            else:
                # Barometer: its bias (turn-on residual and drift) is a filter state, so
                # every sample is fused with its white noise only.
                self.filter.update_height(item.t_s, item.height_m, item.noise_var_m2)
        return fixes

    def _track(self, frame, detections) -> None:
        """Where the image shows the target, for the gimbal (:attr:`aim_offset_W_m`).

        The gimbal is pointed from the filter's estimate; when the estimate has
        drifted (a fault before the target was in view, a long outage) it points
        off the target, and the target can leave the frame for good. Gimbals
        that carry a camera track in the image instead: here the markers of a
        measured pose, where they appear in the image (their mean direction in
        the camera, through the gimbal's encoder angles, in the estimate's body
        axes), give the point the estimate would have to aim at to see them on
        that line of sight; the offset of that point from the markers' surveyed
        centre is what the gimbal adds to its aim point until the next pose.
        Only what the aircraft measures: image points, encoders, the estimate
        and the survey. With a consistent estimate it is noise-sized (mm).
        """
        if not detections:
            return
        K = frame.intrinsics
        uv = np.mean([d.uv_px for d in detections], axis=0)
        d_C = np.array([(uv[0] - K.cx_px) / K.fx_px, (uv[1] - K.cy_px) / K.fy_px, 1.0])
        d_C /= np.linalg.norm(d_C)
        R_CA = self.gimbal.R_CA_from_angles(frame.pan_encoder_rad, frame.tilt_encoder_rad)
        R_WA, p_W = self.filter.pose()
        p_cam = p_W + R_WA @ self.gimbal.mount_A_m
        c_W = np.mean([self.target.marker(d.marker_id).centre_W_m for d in detections], axis=0)
        seen_W = p_cam + (R_WA @ (R_CA.T @ d_C)) * float(np.linalg.norm(c_W - p_cam))
        self.aim_offset_W_m = seen_W - c_W

    @property
    def target_lost(self) -> bool:
        """The last ``config.lost_after_frames`` frames measured gave no pose: the target is
        out of view (or too close to be seen whole); the camera should widen its zoom."""
        return self._failures_in_a_row >= self.config.lost_after_frames

    def pointing_estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """The filter's attitude ``R_WA`` and position ``p_W`` now (after the IMU
        samples fed so far, before any measurement still to be delivered): what
        the gimbal and zoom are pointed from."""
        return self.filter.pose()

    def nav_state(self, truth) -> NavState:
        """The controller's view at ``truth.t_s``: the filter's estimate, with
        the airspeed of the pitot model and the weight on wheels of the gear
        switch (sensor models of ``truth``; one pitot sample per call)."""
        est = self.filter.estimate()
        self.last_estimate = est  #: the estimate of the last nav_state (for an evaluator)
        return NavState(
            t_s=truth.t_s,
            pos_W_m=est.pos_W_m,
            vel_W_mps=est.vel_W_mps,
            yaw_rad=est.yaw_rad,
            pitch_rad=est.pitch_rad,
            roll_rad=est.roll_rad,
            rate_A_radps=est.rate_A_radps,
            airspeed_mps=self._pitot(truth),
            on_ground=self._gear_switch(truth),
            attitude_sigma_rad=np.array([est.roll_sigma_rad, est.pitch_sigma_rad, est.yaw_sigma_rad]),
            pos_sigma_m=est.pos_sigma_W_m,
        )

    # ------------------------------------------------------------ internals
    def _pitot(self, truth) -> float:
        """Sensor model: the true airspeed plus white noise of ``config.airspeed_sigma_mps``."""
        return truth.airspeed_mps + self.config.airspeed_sigma_mps * float(self._rng_air.standard_normal())

    @staticmethod
    def _gear_switch(truth) -> bool:
        """Sensor model: the landing gear's weight-on-wheels switch (ideal)."""
        return truth.on_ground

    def _measure(self, frame, *, repeat_last: bool = False) -> tuple[bool, tuple[MarkerDetection, ...], VisionFix | None]:
        """(the vision ran, the markers of the pose, the fix) of one frame.

        ``repeat_last``: the camera delivered its last image again (a frozen
        camera), i.e. the same detections. A frame whose detections repeat the
        previous frame's bit for bit is refused (``self._repeated``): a real
        image never repeats with its noise, so it is a stale frame.
        """
        from landsim.vision import detect_markers

        cfg = self.config
        self._repeated = False
        if repeat_last and self._last_dets is not None:
            dets = self._last_dets
        elif self.vision == "fast":
            dets = self._fast.detect(pose=frame.pose, intrinsics=frame.intrinsics, rng=self._rng_vision,
                                     distortion=frame.distortion, rolling_shutter=frame.rolling_shutter)
        else:
            if frame.image is None:
                return False, (), None
            dets = detect_markers(frame.image, self.target)
        last, self._last_dets = self._last_dets, dets
        if dets and last is not None and _same_detections(dets, last):
            self._repeated = True
            if not self.repeated_frames or not self._repeating:  # one event per run of repeats
                self.events.append(NavEvent(frame.t_s, "frame_repeated", "the image repeats the previous one: refused"))
            self.repeated_frames += 1
            self._repeating = True
            return True, (), None
        self._repeating = False
        if self._occluded:
            dets = [d for d in dets if d.marker_id not in self._occluded]
        return (True, *fix_from_detections(
            dets, frame=frame, target=self.target, gimbal=self.gimbal, config=cfg,
            calibration=None if self._ideal_camera else self.calibration,
            pose_estimate=None if self._ideal_camera else self.filter.pose(), rate_A_radps=self._last_rate_A_radps,
            vel_W_mps=None if self._ideal_camera else self.filter.velocity(),
            misalignment_state=self._misalignment_state,
        ))


def fix_from_detections(dets, *, frame, target, gimbal, config: NavigationConfig, calibration=None, pose_estimate=None,
                        rate_A_radps=None, vel_W_mps=None, misalignment_state: bool = False,
                        ) -> tuple[tuple[MarkerDetection, ...], VisionFix | None]:
    """(the markers of the pose, the vision fix) of a frame's detections, or ((), None).

    With a ``calibration`` (:class:`landsim.sensing.errors.CameraCalibration`;
    None: the ideal camera, exactly known) the image points are moved to the
    calibrated pinhole camera, the solver is given the calibrated principal
    point, its pixel noise grows by the target's survey error seen from the
    range of ``pose_estimate`` ((R_WA, p_W), the aircraft's belief), a
    rolling shutter's skew is taken out with the aircraft's body rate
    ``rate_A_radps`` (gyro less the bias estimate), the gimbal's rates and
    the velocity estimate ``vel_W_mps``
    (:meth:`~landsim.sensing.errors.CameraCalibration.compensate_rolling_shutter`),
    and the fix's attitude covariance grows by the camera geometry's errors
    (:meth:`~landsim.sensing.errors.CameraCalibration.attitude_variance_rad2`
    at that rate; without the camera's constant misalignment when the filter
    estimates it, ``misalignment_state``).
    """
    from landsim.vision import solve_detections

    pixel_sigma_px = config.pixel_sigma_px
    if calibration is None:
        principal_point, encoder_sigma_rad = (frame.intrinsics.cx_px, frame.intrinsics.cy_px), config.encoder_sigma_rad
    else:
        principal_point = calibration.principal_point_px
        pixel_sigma_px = calibration.errors.solver_pixel_sigma_px
        rate_A = np.zeros(3) if rate_A_radps is None else np.asarray(rate_A_radps, dtype=float)
        encoder_sigma_rad = math.sqrt(calibration.attitude_variance_rad2(rate_radps=float(np.linalg.norm(rate_A)),
                                                                         misalignment_state=misalignment_state))
        R_WA, p_W = pose_estimate
        p_cam = p_W + R_WA @ gimbal.mount_A_m
        range_m = float(np.linalg.norm(target.centre_W_m - p_cam))
        rows = np.array([d.uv_ellipse_px[1] for d in dets] + [d.uv_px[1] for d in dets])  # sensor rows
        dets = _undistorted(dets, calibration, frame.focal_mm)
        if calibration.errors.rolling_shutter_line_s > 0.0 and dets:
            R_CA = gimbal.R_CA_from_angles(frame.pan_encoder_rad, frame.tilt_encoder_rad)
            state = GimbalState(frame.pan_encoder_rad, frame.tilt_encoder_rad, frame.pan_rate_radps, frame.tilt_rate_radps)
            rate_C = camera_angular_rate_C_radps(gimbal=gimbal, state=state, rate_A_radps=rate_A)
            vel = np.zeros(3) if vel_W_mps is None else np.asarray(vel_W_mps, dtype=float)
            vel_C = R_CA @ (R_WA.T @ vel + np.cross(rate_A, gimbal.mount_A_m))
            depth = float(((target.centre_W_m - p_cam) @ R_WA @ R_CA.T)[2])  # along the optical axis
            dets = _moved(dets, lambda uv: calibration.compensate_rolling_shutter(
                uv, frame.focal_mm, rows_px=rows, rate_C_radps=rate_C, vel_C_mps=vel_C, depth_m=max(depth, 1.0)))
        # the target's survey errors act as image noise of sigma_m f / range on each marker
        target_px = calibration.target_sigma_m(target) * calibration.sensor.focal_px(frame.focal_mm) / max(range_m, 1.0)
        pixel_sigma_px = math.hypot(pixel_sigma_px, target_px)
    pm = solve_detections(dets, target, principal_point, pixel_sigma=pixel_sigma_px,
                          min_markers=config.min_markers, closed_form=False)  # the fix uses the refined pose
    if pm is None:
        return (), None
    used = tuple(MarkerDetection(int(d.marker_id), d.uv_px) for d in pm.detections)
    R_CA = gimbal.R_CA_from_angles(frame.pan_encoder_rad, frame.tilt_encoder_rad)
    fix = vision_fix_from_pose(
        t_s=frame.stamp_s, R_CW=pm.R_CW, t_CW=pm.t_CW, f_px=pm.f_px, cov7=pm.cov, R_CA=R_CA,
        mount_A_m=gimbal.mount_A_m, n_markers=pm.n_markers, rms_px=pm.reprojection_rms_px,
        encoder_sigma_rad=encoder_sigma_rad,
    )
    if calibration is not None and vel_W_mps is not None:
        # a timestamp off by dt puts the position off by v dt, along the velocity
        e = calibration.errors
        v = np.asarray(vel_W_mps, dtype=float)
        cov_t = (e.time_offset_sigma_s**2 + e.timestamp_jitter_s**2) * np.outer(v, v)
        if np.any(cov_t):
            import dataclasses

            cov_pose = fix.cov_pose.copy()
            cov_pose[3:, 3:] += cov_t
            fix = dataclasses.replace(fix, cov_pos_W=fix.cov_pos_W + cov_t, cov_pose=cov_pose)
    return used, fix


def _undistorted(dets, calibration, focal_mm: float) -> list:
    """Detections with their image points moved to the calibrated pinhole camera."""
    if not dets or calibration.distortion(focal_mm) is None:
        return list(dets)
    return _moved(dets, lambda uv: calibration.undistort_px(uv, focal_mm))


def _moved(dets, move) -> list:
    """Detections with both image points mapped by ``move`` ((N, 2) -> (N, 2) px)."""
    import dataclasses

    pts = move(np.array([d.uv_ellipse_px for d in dets] + [d.uv_px for d in dets]))
    n = len(dets)
    return [dataclasses.replace(d, uv_ellipse_px=pts[k], uv_px=pts[n + k]) for k, d in enumerate(dets)]


@dataclass(frozen=True)
class _Delivered:
    fix: VisionFix
    t_delivered_s: float
    wrong: bool = False  #: an injected wrong fix (for the count of those the filter accepted)


def _same_detections(a, b) -> bool:
    """True when two frames' detections are the same markers at the same points, bit for bit."""
    return len(a) == len(b) and all(
        x.marker_id == y.marker_id and np.array_equal(x.uv_px, y.uv_px) and np.array_equal(x.uv_ellipse_px, y.uv_ellipse_px)
        for x, y in zip(a, b)
    )


def _replace_attitude(fix: VisionFix, R_WA: np.ndarray) -> VisionFix:
    import dataclasses

    return dataclasses.replace(fix, R_WA=R_WA)
