"""The on-board camera: gimbal, zoom and (optionally) the renderer, per frame.

At every camera frame the gimbal is stepped towards the target centre, the
auto-zoom towards framing the target, the encoders are read, and -- when a
renderer is attached -- the image is drawn for the true camera pose and the
current intrinsics. Everything in between frames is left alone: only the
frames that are needed are rendered.

Pointing: a real aircraft aims its gimbal and zoom from what it believes,
so both are driven from a :class:`Pointing` -- the navigation's estimate of
the attitude and position -- when one is given (the truth otherwise: the
truth loop has no estimate). The gimbal turns to put the target centre,
as seen from the estimated pose, on the optical axis; the zoom frames the
target as seen from the camera pose the estimate predicts. The image is
always rendered for the TRUE camera pose: the gimbal's actual angles on the
true airframe. Re-acquisition: when the target's predicted image position
is off the sensor (the gimbal still slewing or at a limit), or the caller
says the target is lost (``search``: the vision has stopped finding it, e.g.
after a bad estimate), the zoom widens at the lens' speed instead, while the
gimbal keeps slewing to the estimate-predicted direction -- by at most
:attr:`CameraRigConfig.search_zoom_out` from the focal length that frames
the target (wider still, its markers would be too small to read), so a
pointing error of up to about the half-width of that wider view is found
again; the target seen, the zoom closes in again. The pointing may carry an
aim offset (:attr:`Pointing.aim_offset_W_m`): the navigator's correction of
a drifted estimate from where the image last showed the target, added to
the target's centre as the aim point (image tracking).

Camera errors: with an episode's :class:`~landsim.sensing.errors.CameraTruth`
(:meth:`CameraRig.restart`; None is the ideal camera) the true camera sits
misaligned on the gimbal and jitters, has its true intrinsics and lens, reads
its encoders with their errors and stamps its frames with its clock; the
renderer draws the target as it lies on the ground, and the image goes
through the profile's image formation (:class:`~landsim.sensing.imaging.ImageChain`,
moved by the camera's true motion during the exposure).

The rig is a sensor of the core loop (:class:`landsim.sim.Simulation`); its
output, :class:`CameraFrame`, carries both the truth (camera pose, gimbal
angles, intrinsics, lens distortion, camera motion) and what the aircraft
knows (encoder angles, focal length command, gimbal rates, timestamp).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from landsim.frames import euler_to_R
from landsim.sensing import camera as cam
from landsim.sensing.errors import CameraTruth
from landsim.target import Target
from landsim.world.dynamics import TruthState

__all__ = ["CameraRigConfig", "CameraFrame", "Pointing", "CameraRig"]


@dataclass(frozen=True)
class CameraRigConfig:
    """Camera, lens, gimbal and encoders of the aircraft (defaults: the paper's
    1292 x 964 sensor with 3.75 um pixels, an 8-200 mm zoom framing the target
    at 70 % of the frame, the X8's under-nose gimbal, 14-bit encoders).

    ``search_zoom_out``: while the target is lost, the zoom widens to this
    factor below the focal length that frames it, no further (2: at the
    default framing and 3 px ring dots the fast mode still reads 5-8 of the
    landing target's 15 markers at 150-60 m; at 3 none).
    """

    sensor: str = "1292x964"
    lens: cam.ZoomLensConfig = field(default_factory=cam.ZoomLensConfig)
    auto_zoom: cam.AutoZoomConfig = field(default_factory=cam.AutoZoomConfig)
    gimbal: cam.GimbalConfig = field(default_factory=cam.GimbalConfig)
    encoder: cam.EncoderConfig = field(default_factory=cam.EncoderConfig)
    search_zoom_out: float = 2.0

    def __post_init__(self) -> None:
        if self.sensor not in cam.SENSOR_PRESETS:
            raise ValueError(f"CameraRigConfig.sensor = {self.sensor!r}: use one of {', '.join(sorted(cam.SENSOR_PRESETS))}")
        if not (isinstance(self.search_zoom_out, (int, float)) and 1.0 <= self.search_zoom_out < float("inf")):
            raise ValueError(f"CameraRigConfig.search_zoom_out must be a number >= 1, got {self.search_zoom_out!r}")


@dataclass(frozen=True)
class CameraFrame:
    """One camera frame: when, from where, with which lens, and the image."""

    t_s: float
    pose: cam.CameraPose  #: true camera pose (R_WC, optical centre in W)
    intrinsics: cam.Intrinsics  #: true intrinsics (focal length of the zoom now)
    focal_mm: float  #: zoom lens focal length
    pan_rad: float  #: true gimbal angles
    tilt_rad: float
    pan_encoder_rad: float  #: what the encoders report (used by the solver for R_CA)
    tilt_encoder_rad: float
    slant_range_m: float  #: distance from the camera to the target centre
    image: np.ndarray | None = None  #: (H, W, 3) uint8, when rendered
    #: the time the aircraft stamps the frame with (``t_s`` is when it was
    #: taken; they differ by the camera's timing errors, landsim.sensing.errors)
    t_stamp_s: float | None = None
    #: the true lens distortion (k1, k2, p1, p2, k3) of the image, None: none (truth, like ``intrinsics``)
    distortion: tuple | None = None
    pan_rate_radps: float = 0.0  #: the gimbal's rates over the last step (its controller commanded them)
    tilt_rate_radps: float = 0.0
    #: (line time [s], true angular velocity of the camera in C [rad/s] (3,), true
    #: velocity of its optical centre in C [m/s] (3,)) of a rolling-shutter
    #: camera (truth, for the fast mode's model of the skew), None: a global shutter
    rolling_shutter: tuple | None = None

    @property
    def stamp_s(self) -> float:
        """The frame's timestamp as the aircraft records it."""
        return self.t_s if self.t_stamp_s is None else self.t_stamp_s


@dataclass(frozen=True)
class Pointing:
    """The aircraft pose the gimbal and the zoom are pointed from (the
    navigation's estimate, or the truth where there is none)."""

    R_WA: np.ndarray  #: (3, 3) attitude, p_W = R_WA p_A
    pos_W_m: np.ndarray  #: (3,) CG position in W, m
    #: (3,) m in W, added to the target's centre to make the aim point: the image's
    #: correction of a drifted estimate (landsim.nav.navigator.Navigator.aim_offset_W_m); None = 0
    aim_offset_W_m: np.ndarray | None = None

    @staticmethod
    def of(state) -> "Pointing":
        """From a state with ``yaw_rad``, ``pitch_rad``, ``roll_rad`` and ``pos_W_m`` (TruthState, NavState)."""
        return Pointing(R_WA=euler_to_R(state.yaw_rad, state.pitch_rad, state.roll_rad), pos_W_m=state.pos_W_m)


class CameraRig:
    """Gimbal + zoom + encoders (+ renderer) stepped at the camera rate.

    Args:
        target: the target the gimbal points at and the zoom frames.
        config: hardware configuration.
        rng: generator for encoder noise (the ``camera`` stream).
        render: draw images (needs EGL); False gives frames without images.
        runway: runway geometry for the renderer (length, width, threshold x).
    """

    def __init__(
        self,
        *,
        target: Target,
        config: CameraRigConfig | None = None,
        rng: np.random.Generator,
        render: bool = True,
        runway=None,
    ):
        self.target = target
        self.config = config if config is not None else CameraRigConfig()
        self.sensor = cam.sensor_preset(self.config.sensor)
        self._rng = rng
        self._renderer = None
        if render:
            from landsim.sensing.render import (
                Renderer,  # imports pyrender / EGL only when rendering
            )

            self._renderer = Renderer(
                target=target, width_px=self.sensor.width_px, height_px=self.sensor.height_px, runway=runway
            )
        self.gimbal = cam.Gimbal(config=self.config.gimbal)
        self.zoom = cam.AutoZoom(lens=self.config.lens, sensor=self.sensor, config=self.config.auto_zoom)
        self._last_t: float | None = None
        #: the episode's camera errors (landsim.sensing.errors.CameraTruth; None: the ideal camera)
        self.errors: CameraTruth | None = None
        self._chain = None  # the image formation (landsim.sensing.imaging.ImageChain) of a real camera
        self._chain_depth = False
        #: the last frame's image formation (exposure, gain; landsim.sensing.imaging.ImagedFrame), None: ideal
        self.last_imaged = None

    def restart(self, *, rng: np.random.Generator, errors: CameraTruth | None = None) -> None:
        """Start a new episode: fresh gimbal and encoder-noise stream (the renderer is
        kept), and the episode's camera errors (None: the ideal camera)."""
        self._rng = rng
        self.gimbal = cam.Gimbal(config=self.config.gimbal)
        self._last_t = None
        self.errors = errors
        if self._chain is not None:
            self._chain.close()
            self._chain = None
        if self._renderer is not None:
            self._renderer.set_target(self.target if errors is None else errors.target,
                                      heights=None if errors is None else errors.heights)
            if errors is not None:
                from landsim.sensing.imaging import ImageChain, imaging_config

                cfg = imaging_config(errors.errors)
                if cfg.changes_image:
                    # fixed patterns per camera (drawn from the episode's errors), noise per frame
                    self._chain = ImageChain(cfg, width_px=self.sensor.width_px, height_px=self.sensor.height_px,
                                             rng=errors.imaging_rng)
                    self._chain_depth = cfg.haze or cfg.motion_blur or cfg.rolling_shutter

    def restart_exposure(self) -> None:
        """Forget the auto-exposure's last metering (the next frame meters itself)."""
        if self._chain is not None:
            self._chain.restart()

    @property
    def renders(self) -> bool:
        return self._renderer is not None

    def reset(self, truth: TruthState, *, pointing: Pointing | None = None) -> None:
        """Point the gimbal and set the zoom for the initial state at once, from
        ``pointing`` (default: the truth)."""
        aim = pointing if pointing is not None else Pointing.of(truth)
        pan, tilt = self.gimbal.angles_to_point(R_WA=aim.R_WA, p_W_aircraft_m=aim.pos_W_m,
                                                p_W_point_m=self.target.centre_W_m)
        self.gimbal = cam.Gimbal(config=self.config.gimbal, pan_rad=pan, tilt_rad=tilt)
        pose = self.gimbal.camera_pose(R_WA=aim.R_WA, p_W_aircraft_m=aim.pos_W_m)
        self.zoom.focal_mm = self.zoom.desired_focal_mm(outline_W_m=self.target.outline_W_m, pose=pose)
        self._last_t = truth.t_s

    def frame(
        self,
        truth: TruthState,
        *,
        render: bool = True,
        max_range_m: float | None = None,
        pointing: Pointing | None = None,
        search: bool = False,
    ) -> CameraFrame:
        """Step gimbal and zoom to ``truth.t_s`` and take a frame (rendered if
        the rig renders, ``render`` is true and the camera's slant range to the
        target, :attr:`CameraFrame.slant_range_m`, is at most ``max_range_m``).

        Gimbal and zoom are pointed from ``pointing`` (default: the truth);
        with ``search`` (the target is lost) the zoom widens (module docstring).
        """
        if self._last_t is None:
            self.reset(truth, pointing=pointing)
        dt = max(truth.t_s - self._last_t, 0.0)
        self._last_t = truth.t_s
        R_WA = euler_to_R(truth.yaw_rad, truth.pitch_rad, truth.roll_rad)
        aim = pointing if pointing is not None else Pointing(R_WA=R_WA, pos_W_m=truth.pos_W_m)
        offset = None if pointing is None else aim.aim_offset_W_m
        centre = self.target.centre_W_m if offset is None else self.target.centre_W_m + offset
        outline = self.target.outline_W_m if offset is None else self.target.outline_W_m + offset
        self.gimbal.step(R_WA=aim.R_WA, p_W_aircraft_m=aim.pos_W_m, p_W_point_m=centre, dt_s=dt)
        pose = self.gimbal.camera_pose(R_WA=R_WA, p_W_aircraft_m=truth.pos_W_m)  # the true pose: rendered
        pose_aim = pose if pointing is None else self.gimbal.camera_pose(R_WA=aim.R_WA, p_W_aircraft_m=aim.pos_W_m)
        if search or not self._target_predicted_in_view(pose_aim, centre):
            framing = self.zoom.desired_focal_mm(outline_W_m=outline, pose=pose_aim)
            goal = max(framing / self.config.search_zoom_out, self.config.lens.focal_min_mm)
            focal_mm = self.zoom.step_to(goal, dt_s=dt)
        else:
            focal_mm = self.zoom.step(outline_W_m=outline, pose=pose_aim, dt_s=dt)
        err = self.errors
        distortion = None
        if err is None:
            intrinsics = cam.Intrinsics.from_focal_length(sensor=self.sensor, focal_mm=focal_mm)
            pan_enc, tilt_enc = self.gimbal.read_encoders(encoder=self.config.encoder, rng=self._rng)
            t_stamp_s = truth.t_s
        else:
            R_extra = err.camera_rotation_C()  # mount misalignment and this frame's jitter
            if R_extra is not None:
                pose = cam.CameraPose(R_WC=pose.R_WC @ R_extra, p_W_m=pose.p_W_m)
            intrinsics = err.intrinsics(focal_mm)
            distortion = err.distortion(focal_mm)
            pan_enc, tilt_enc = err.read_encoders(self.gimbal.state.pan_rad, self.gimbal.state.tilt_rad)
        slant_range_m = float(np.linalg.norm(self.target.centre_W_m - pose.p_W_m))
        image = None
        exposure_s = 0.0 if err is None else err.errors.exposure_s
        rendering = render and self._renderer is not None and (max_range_m is None or slant_range_m <= max_range_m)
        motion_C = None  # the true camera's (angular, linear) velocity in C, where something needs it
        if err is not None and (err.errors.rolling_shutter_line_s > 0.0 or (rendering and self._chain is not None)):
            motion_C = self._camera_motion_C(truth, pose)
        rolling_shutter = None
        if err is not None and err.errors.rolling_shutter_line_s > 0.0:
            rolling_shutter = (err.errors.rolling_shutter_line_s, *motion_C)
        if rendering:
            if self._chain is None:
                image = self._renderer.render_pose(pose=pose, intrinsics=intrinsics)
            else:
                image, exposure_s = self._form_image(pose, intrinsics, distortion, motion_C)
        if err is not None:
            t_stamp_s = err.stamp(truth.t_s, exposure_s=exposure_s)
        return CameraFrame(
            t_s=truth.t_s,
            pose=pose,
            intrinsics=intrinsics,
            focal_mm=float(focal_mm),
            pan_rad=self.gimbal.state.pan_rad,
            tilt_rad=self.gimbal.state.tilt_rad,
            pan_encoder_rad=pan_enc,
            tilt_encoder_rad=tilt_enc,
            slant_range_m=slant_range_m,
            image=image,
            t_stamp_s=t_stamp_s,
            distortion=distortion,
            pan_rate_radps=self.gimbal.state.pan_rate_radps,
            tilt_rate_radps=self.gimbal.state.tilt_rate_radps,
            rolling_shutter=rolling_shutter,
        )

    def _form_image(self, pose: cam.CameraPose, intrinsics: cam.Intrinsics, distortion, motion_C):
        """(image, exposure [s]) of the real camera: the render through the image
        formation chain, moved by the camera's true motion ``motion_C`` (angular
        and linear velocity in C) during the exposure."""
        if self._chain_depth:
            rgb, depth_m = self._renderer.render_pose(pose=pose, intrinsics=intrinsics, return_depth=True)
        else:
            rgb, depth_m = self._renderer.render_pose(pose=pose, intrinsics=intrinsics), None
        rate_C, vel_C = motion_C
        imaged = self._chain.apply(rgb, depth_m=depth_m, K=intrinsics.K, dist=distortion, rate_C_radps=rate_C,
                                   vel_C_mps=vel_C, rng=self.errors.frame_rng)
        self.last_imaged = imaged
        return imaged.image, imaged.exposure_s

    def _camera_motion_C(self, truth: TruthState, pose: cam.CameraPose) -> tuple[np.ndarray, np.ndarray]:
        """The true camera's angular velocity and its optical centre's velocity, both in C."""
        rate_C = cam.camera_angular_rate_C_radps(gimbal=self.config.gimbal, state=self.gimbal.state,
                                                 rate_A_radps=truth.rate_A_radps)
        # the optical centre's velocity: the CG's plus the body rate about the lever arm
        R_WA = euler_to_R(truth.yaw_rad, truth.pitch_rad, truth.roll_rad)
        vel_W = truth.vel_W_mps + R_WA @ np.cross(truth.rate_A_radps, self.config.gimbal.mount_A_m)
        return rate_C, pose.R_CW @ vel_W

    def _target_predicted_in_view(self, pose: cam.CameraPose, centre_W_m: np.ndarray | None = None) -> bool:
        """The target centre (``centre_W_m``, default the target's), seen from ``pose`` with
        the current focal length, is on the sensor (the pinhole projection of
        :func:`landsim.sensing.camera.project_points` with
        :meth:`Intrinsics.from_focal_length`'s principal point, in scalars: every frame)."""
        c = self.target.centre_W_m if centre_W_m is None else centre_W_m
        x, y, z = ((c - pose.p_W_m) @ pose.R_WC).tolist()  # p_C = R_CW (p_W - p_cam)
        if not z > 0.0:
            return False  # behind the camera
        f_px = self.sensor.focal_px(self.zoom.focal_mm)
        w, h = self.sensor.width_px, self.sensor.height_px
        u, v = f_px * x / z + (w - 1) / 2.0, f_px * y / z + (h - 1) / 2.0
        return 0.0 <= u <= w - 1 and 0.0 <= v <= h - 1

    def close(self) -> None:
        if self._chain is not None:
            self._chain.close()
            self._chain = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
