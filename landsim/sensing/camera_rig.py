"""The on-board camera: gimbal, zoom and (optionally) the renderer, per frame.

At every camera frame the gimbal is stepped towards the target centre, the
auto-zoom towards framing the target, the encoders are read, and -- when a
renderer is attached -- the image is drawn for the true camera pose and the
current intrinsics. Everything in between frames is left alone: only the
frames that are needed are rendered.

The rig is a sensor of the core loop (:class:`landsim.sim.Simulation`); its
output, :class:`CameraFrame`, carries both the truth (camera pose, gimbal
angles) and what the aircraft knows (encoder angles, focal length command).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from landsim.sensing import camera as cam
from landsim.world.dynamics import TruthState
from landsim.frames import euler_to_R
from landsim.target import Target

__all__ = ["CameraRigConfig", "CameraFrame", "CameraRig"]


@dataclass(frozen=True)
class CameraRigConfig:
    """Camera, lens, gimbal and encoders of the aircraft (defaults: the paper's
    1292 x 964 sensor with 3.75 um pixels, an 8-200 mm zoom framing the target
    at 70 % of the frame, the X8's under-nose gimbal, 14-bit encoders)."""

    sensor: str = "1292x964"
    lens: cam.ZoomLensConfig = field(default_factory=cam.ZoomLensConfig)
    auto_zoom: cam.AutoZoomConfig = field(default_factory=cam.AutoZoomConfig)
    gimbal: cam.GimbalConfig = field(default_factory=cam.GimbalConfig)
    encoder: cam.EncoderConfig = field(default_factory=cam.EncoderConfig)

    def __post_init__(self) -> None:
        if self.sensor not in cam.SENSOR_PRESETS:
            raise ValueError(f"CameraRigConfig.sensor = {self.sensor!r}: use one of {', '.join(sorted(cam.SENSOR_PRESETS))}")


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
            from landsim.sensing.render import Renderer  # imports pyrender / EGL only when rendering

            self._renderer = Renderer(
                target=target, width_px=self.sensor.width_px, height_px=self.sensor.height_px, runway=runway
            )
        self.gimbal = cam.Gimbal(config=self.config.gimbal)
        self.zoom = cam.AutoZoom(lens=self.config.lens, sensor=self.sensor, config=self.config.auto_zoom)
        self._last_t: float | None = None

    def restart(self, *, rng: np.random.Generator) -> None:
        """Start a new episode: fresh gimbal and encoder-noise stream (the renderer is kept)."""
        self._rng = rng
        self.gimbal = cam.Gimbal(config=self.config.gimbal)
        self._last_t = None

    @property
    def renders(self) -> bool:
        return self._renderer is not None

    def reset(self, truth: TruthState) -> None:
        """Point the gimbal and set the zoom for the initial state at once."""
        R_WA = euler_to_R(truth.yaw_rad, truth.pitch_rad, truth.roll_rad)
        pan, tilt = self.gimbal.angles_to_point(R_WA=R_WA, p_W_aircraft_m=truth.pos_W_m, p_W_point_m=self.target.centre_W_m)
        self.gimbal = cam.Gimbal(config=self.config.gimbal, pan_rad=pan, tilt_rad=tilt)
        pose = self.gimbal.camera_pose(R_WA=R_WA, p_W_aircraft_m=truth.pos_W_m)
        self.zoom.focal_mm = self.zoom.desired_focal_mm(outline_W_m=self.target.outline_W_m, pose=pose)
        self._last_t = truth.t_s

    def frame(self, truth: TruthState, *, render: bool = True) -> CameraFrame:
        """Step gimbal and zoom to ``truth.t_s`` and take a frame (rendered if
        the rig renders and ``render`` is true)."""
        if self._last_t is None:
            self.reset(truth)
        dt = max(truth.t_s - self._last_t, 0.0)
        self._last_t = truth.t_s
        R_WA = euler_to_R(truth.yaw_rad, truth.pitch_rad, truth.roll_rad)
        self.gimbal.step(R_WA=R_WA, p_W_aircraft_m=truth.pos_W_m, p_W_point_m=self.target.centre_W_m, dt_s=dt)
        pose = self.gimbal.camera_pose(R_WA=R_WA, p_W_aircraft_m=truth.pos_W_m)
        focal_mm = self.zoom.step(outline_W_m=self.target.outline_W_m, pose=pose, dt_s=dt)
        intrinsics = cam.Intrinsics.from_focal_length(sensor=self.sensor, focal_mm=focal_mm)
        pan_enc, tilt_enc = self.gimbal.read_encoders(encoder=self.config.encoder, rng=self._rng)
        image = None
        if render and self._renderer is not None:
            image = self._renderer.render_pose(pose=pose, intrinsics=intrinsics)
        return CameraFrame(
            t_s=truth.t_s,
            pose=pose,
            intrinsics=intrinsics,
            focal_mm=float(focal_mm),
            pan_rad=self.gimbal.state.pan_rad,
            tilt_rad=self.gimbal.state.tilt_rad,
            pan_encoder_rad=pan_enc,
            tilt_encoder_rad=tilt_enc,
            slant_range_m=float(np.linalg.norm(self.target.centre_W_m - pose.p_W_m)),
            image=image,
        )

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
