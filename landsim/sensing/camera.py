"""The aircraft's camera: sensor, zoom lens, auto-zoom, pan-tilt gimbal with
encoders, pinhole projection, and the image effects applied after rendering.

Frames (DESIGN.md): W runway (x along landing direction, y right, z down),
A body (x fwd, y right, z down), M gimbal mount (fixed to A by ``R_AM``), C
camera (OpenCV: x right, y down, z optical axis). ``p_C = R_CA @ p_A``.

Gimbal kinematics
-----------------
``R_AC = R_AM @ Rz(pan) @ Ry(tilt) @ R_MC0`` where ``R_MC0`` puts the optical
axis along the mount's x axis at zero angles (image right = mount y, image
down = mount z). Pan turns about the mount's z axis (down): positive pan looks
right. Tilt turns about the panned y axis: positive tilt looks *up* (same sign
as pitch), so looking down at the runway on the approach is a negative tilt.
The same function, :func:`R_CA_from_angles`, serves the true camera pose and
the solver (which feeds it the encoder readings).

Pixel convention: OpenCV's; pixel (col u, row v) has its centre at integer
(u, v); the image centre is ((W - 1) / 2, (H - 1) / 2). No lens distortion.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from landsim.frames import is_rotation, rot_y, rot_z
from landsim.validate import finite_array, non_negative, positive

__all__ = [
    "SensorConfig",
    "SENSOR_PRESETS",
    "sensor_preset",
    "Intrinsics",
    "CameraPose",
    "project_points",
    "ZoomLensConfig",
    "AutoZoomConfig",
    "AutoZoom",
    "GimbalConfig",
    "GimbalState",
    "Gimbal",
    "EncoderConfig",
    "R_MC0",
    "R_CA_from_angles",
    "camera_angular_rate_C_radps",
    "ImageEffectsConfig",
    "apply_image_effects",
]


# ------------------------------------------------------------------------ sensor


@dataclass(frozen=True)
class SensorConfig:
    """Image sensor: size in pixels and pixel pitch (square pixels).

    Default: the paper's industrial CCD, 1292 x 964 pixels of 3.75 um
    (a 1/3 inch sensor, 4.85 x 3.62 mm).
    """

    width_px: int = 1292
    height_px: int = 964
    pixel_pitch_mm: float = 0.00375

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 16:
                raise ValueError(f"SensorConfig.{name} must be an integer >= 16, got {value!r}")
        positive(self.pixel_pitch_mm, "SensorConfig.pixel_pitch_mm")

    @property
    def width_mm(self) -> float:
        return self.width_px * self.pixel_pitch_mm

    def focal_px(self, focal_mm: float) -> float:
        """Focal length in pixels: ``f_mm / pixel_pitch_mm``."""
        return float(focal_mm) / self.pixel_pitch_mm

    def scaled(self, *, width_px: int, height_px: int) -> "SensorConfig":
        """Same sensor width in mm (hence the same horizontal field of view at
        a given focal length in mm), resampled to ``width_px`` x ``height_px``."""
        return SensorConfig(
            width_px=width_px, height_px=height_px, pixel_pitch_mm=self.width_mm / width_px
        )


#: Named sensors: the paper's, and lower resolutions with the same field of view.
SENSOR_PRESETS: dict[str, SensorConfig] = {
    "1292x964": SensorConfig(),
    "646x482": SensorConfig().scaled(width_px=646, height_px=482),
    "640x480": SensorConfig().scaled(width_px=640, height_px=480),
}


def sensor_preset(name: str) -> SensorConfig:
    """One of :data:`SENSOR_PRESETS` ("1292x964", "646x482", "640x480")."""
    try:
        return SENSOR_PRESETS[name]
    except KeyError:
        raise ValueError(f"sensor preset must be one of {sorted(SENSOR_PRESETS)}, got {name!r}") from None


# -------------------------------------------------------------------- intrinsics


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention), and the image size."""

    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    width_px: int
    height_px: int

    def __post_init__(self) -> None:
        positive(self.fx_px, "Intrinsics.fx_px")
        positive(self.fy_px, "Intrinsics.fy_px")
        for name in ("cx_px", "cy_px"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"Intrinsics.{name} must be finite")
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"Intrinsics.{name} must be a positive integer, got {value!r}")

    @classmethod
    def from_focal_length(
        cls,
        *,
        sensor: SensorConfig,
        focal_mm: float,
        principal_offset_px: tuple[float, float] = (0.0, 0.0),
    ) -> "Intrinsics":
        """Square pixels, ``f_px = focal_mm / pixel_pitch_mm``; the principal
        point is the image centre plus ``principal_offset_px`` (du, dv)."""
        positive(focal_mm, "Intrinsics.focal_mm")
        du, dv = (float(x) for x in principal_offset_px)
        f_px = sensor.focal_px(focal_mm)
        return cls(
            fx_px=f_px,
            fy_px=f_px,
            cx_px=(sensor.width_px - 1) / 2.0 + du,
            cy_px=(sensor.height_px - 1) / 2.0 + dv,
            width_px=sensor.width_px,
            height_px=sensor.height_px,
        )

    @classmethod
    def from_K(cls, K: np.ndarray, *, width_px: int, height_px: int) -> "Intrinsics":
        """From a 3x3 matrix with zero skew and last row (0, 0, 1)."""
        K = np.asarray(K, dtype=float)
        if K.shape != (3, 3):
            raise ValueError(f"K must have shape (3, 3), got {K.shape}")
        if abs(K[0, 1]) > 1e-9 or abs(K[1, 0]) > 1e-9 or not np.allclose(K[2], [0, 0, 1]):
            raise ValueError("K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew)")
        return cls(
            fx_px=float(K[0, 0]), fy_px=float(K[1, 1]), cx_px=float(K[0, 2]), cy_px=float(K[1, 2]),
            width_px=width_px, height_px=height_px,
        )

    @property
    def K(self) -> np.ndarray:
        """Camera matrix, (3, 3): ``uv1 ~ K @ p_C``."""
        return np.array([[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class CameraPose:
    """Camera orientation ``R_WC`` (p_W = R_WC @ p_C) and optical centre
    ``p_W_m`` (metres, W frame). Arrays are copied and made read-only."""

    R_WC: np.ndarray
    p_W_m: np.ndarray

    def __post_init__(self) -> None:
        R = finite_array(self.R_WC, (3, 3), "CameraPose.R_WC", read_only=True)
        if not is_rotation(R):
            raise ValueError("CameraPose.R_WC must be a rotation matrix")
        object.__setattr__(self, "R_WC", R)
        object.__setattr__(self, "p_W_m", finite_array(self.p_W_m, (3,), "CameraPose.p_W_m", read_only=True))

    @property
    def R_CW(self) -> np.ndarray:
        return self.R_WC.T

    def to_camera(self, p_W_m: np.ndarray) -> np.ndarray:
        """Points (N, 3) in W to C: ``p_C = R_CW @ (p_W - p_W_camera)``."""
        p = np.atleast_2d(np.asarray(p_W_m, dtype=float))
        return (p - self.p_W_m) @ self.R_WC


def project_points(p_W_m: np.ndarray, *, pose: CameraPose, intrinsics: Intrinsics) -> np.ndarray:
    """Exact pinhole projection of world points (N, 3) [m, W] to pixels (N, 2)
    (u right, v down, OpenCV pixel centres). Points at or behind the camera's
    centre plane (z_C <= 0) give NaN. No visibility or image-bounds check."""
    p_C = pose.to_camera(p_W_m)
    z = p_C[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intrinsics.fx_px * p_C[:, 0] / z + intrinsics.cx_px
        v = intrinsics.fy_px * p_C[:, 1] / z + intrinsics.cy_px
    uv = np.column_stack([u, v])
    uv[z <= 0.0] = np.nan
    return uv


# --------------------------------------------------------------------- zoom lens


@dataclass(frozen=True)
class ZoomLensConfig:
    """Zoom lens: focal-length range and zoom speed.

    Default 8-200 mm: covers the paper's 12, 16, 25 and 35 mm lenses, and at
    200 mm on the paper's sensor (53 333 px) resolves a 1 m object at 150 m
    as 356 px. Zoom speed as a log-rate: ``|d ln f / dt| <= max_log_rate_per_s``
    (0.8/s: the full 25x range in 4 s).
    """

    focal_min_mm: float = 8.0
    focal_max_mm: float = 200.0
    max_log_rate_per_s: float = 0.8

    def __post_init__(self) -> None:
        positive(self.focal_min_mm, "ZoomLensConfig.focal_min_mm")
        positive(self.focal_max_mm, "ZoomLensConfig.focal_max_mm")
        positive(self.max_log_rate_per_s, "ZoomLensConfig.max_log_rate_per_s")
        if self.focal_max_mm < self.focal_min_mm:
            raise ValueError("ZoomLensConfig.focal_max_mm must be >= focal_min_mm")

    def clamp(self, focal_mm: float) -> float:
        return float(np.clip(focal_mm, self.focal_min_mm, self.focal_max_mm))


@dataclass(frozen=True)
class AutoZoomConfig:
    """Auto-zoom goal: the target's image (bounding box of its projected
    outline) spans ``frame_share`` of the frame in its limiting direction,
    i.e. ``max(box_w / W, box_h / H) = frame_share``."""

    frame_share: float = 0.7

    def __post_init__(self) -> None:
        if not (np.isfinite(self.frame_share) and 0.0 < self.frame_share <= 1.0):
            raise ValueError(f"AutoZoomConfig.frame_share must be in (0, 1], got {self.frame_share!r}")


class AutoZoom:
    """Drives the zoom so that the target keeps a share of the frame.

    The target outline (e.g. :meth:`landsim.target.Target.outline_W_m`) is
    projected with the current pose; its box in normalised image coordinates
    gives the focal length that makes it span ``frame_share`` (image size is
    proportional to focal length at a fixed pose). The command is clamped to
    the lens range and rate-limited. If the outline reaches behind the camera
    the widest focal length is commanded.
    """

    def __init__(
        self,
        *,
        lens: ZoomLensConfig,
        sensor: SensorConfig,
        config: AutoZoomConfig = AutoZoomConfig(),
        focal_mm: float | None = None,
    ) -> None:
        self.lens = lens
        self.sensor = sensor
        self.config = config
        self.focal_mm = lens.focal_min_mm if focal_mm is None else lens.clamp(focal_mm)

    def desired_focal_mm(self, *, outline_W_m: np.ndarray, pose: CameraPose) -> float:
        """Focal length [mm] (within the lens range) that frames the outline."""
        p_C = pose.to_camera(outline_W_m)
        if np.any(p_C[:, 2] <= 1e-6):
            return self.lens.focal_min_mm
        xn = p_C[:, 0] / p_C[:, 2]
        yn = p_C[:, 1] / p_C[:, 2]
        share_per_px = max(np.ptp(xn) / self.sensor.width_px, np.ptp(yn) / self.sensor.height_px)
        if share_per_px <= 0.0:
            return self.lens.focal_max_mm
        f_px = self.config.frame_share / share_per_px
        return self.lens.clamp(f_px * self.sensor.pixel_pitch_mm)

    def step(self, *, outline_W_m: np.ndarray, pose: CameraPose, dt_s: float) -> float:
        """Move the zoom towards :meth:`desired_focal_mm` for ``dt_s`` seconds
        at most at the lens' zoom speed; returns the new focal length [mm]."""
        non_negative(dt_s, "AutoZoom.step.dt_s", allow_inf=False)
        return self.step_to(self.desired_focal_mm(outline_W_m=outline_W_m, pose=pose), dt_s=dt_s)

    def step_to(self, goal: float, *, dt_s: float) -> float:
        """Move the zoom towards ``goal`` [mm] for ``dt_s`` seconds at most at the
        lens' zoom speed (e.g. wider, to re-acquire a target that left the frame);
        returns the new focal length [mm]."""
        non_negative(dt_s, "AutoZoom.step_to.dt_s", allow_inf=False)
        positive(goal, "AutoZoom.step_to.goal")
        max_step = self.lens.max_log_rate_per_s * dt_s
        log_step = np.clip(np.log(goal / self.focal_mm), -max_step, max_step)
        self.focal_mm = self.lens.clamp(self.focal_mm * np.exp(log_step))
        return self.focal_mm


# ------------------------------------------------------------------------ gimbal

#: Camera axes in the mount frame at zero pan and tilt: optical axis (z_C) along
#: x_M, image right (x_C) along y_M, image down (y_C) along z_M; columns are
#: the C axes in M, so ``p_M = R_MC0 @ p_C``.
R_MC0 = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
R_MC0.setflags(write=False)


def R_CA_from_angles(pan_rad: float, tilt_rad: float, *, R_AM: np.ndarray | None = None) -> np.ndarray:
    """Rotation from body A to camera C (``p_C = R_CA @ p_A``), (3, 3), for
    gimbal angles pan and tilt [rad] and mount rotation ``R_AM`` (identity if
    None): ``R_CA = (R_AM Rz(pan) Ry(tilt) R_MC0)^T``. Used by both the true
    camera pose and the attitude solver (with encoder angles)."""
    R_AM = np.eye(3) if R_AM is None else np.asarray(R_AM, dtype=float)
    R_AC = R_AM @ rot_z(pan_rad) @ rot_y(tilt_rad) @ R_MC0
    return R_AC.T


@dataclass(frozen=True, eq=False)
class GimbalConfig:
    """Pan-tilt gimbal: mount on the airframe, angle limits and rate limits.

    Default mount for an X8-size flying wing: under the nose, 0.35 m forward
    of and 0.06 m below the centre of gravity (the body origin), axes
    aligned with the body (``R_AM = I``). Pan +-160 deg, tilt -90..+30 deg,
    both at most 90 deg/s. The optical centre is at the gimbal's rotation
    centre (the mount position).
    """

    mount_position_A_m: tuple[float, float, float] = (0.35, 0.0, 0.06)
    R_AM: np.ndarray = field(default_factory=lambda: np.eye(3))
    pan_min_rad: float = float(np.radians(-160.0))
    pan_max_rad: float = float(np.radians(160.0))
    tilt_min_rad: float = float(np.radians(-90.0))
    tilt_max_rad: float = float(np.radians(30.0))
    max_pan_rate_radps: float = float(np.radians(90.0))
    max_tilt_rate_radps: float = float(np.radians(90.0))

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "mount_position_A_m",
            tuple(float(x) for x in finite_array(self.mount_position_A_m, (3,), "GimbalConfig.mount_position_A_m", read_only=True)),
        )
        R = finite_array(self.R_AM, (3, 3), "GimbalConfig.R_AM", read_only=True)
        if not is_rotation(R):
            raise ValueError("GimbalConfig.R_AM must be a rotation matrix")
        object.__setattr__(self, "R_AM", R)
        if not -np.pi <= self.pan_min_rad < self.pan_max_rad <= np.pi:
            raise ValueError("GimbalConfig.pan_min_rad/pan_max_rad must satisfy -pi <= min < max <= pi")
        if not -np.pi / 2 <= self.tilt_min_rad < self.tilt_max_rad <= np.pi / 2:
            raise ValueError("GimbalConfig.tilt_min_rad/tilt_max_rad must satisfy -pi/2 <= min < max <= pi/2")
        positive(self.max_pan_rate_radps, "GimbalConfig.max_pan_rate_radps")
        positive(self.max_tilt_rate_radps, "GimbalConfig.max_tilt_rate_radps")

    @property
    def mount_A_m(self) -> np.ndarray:
        return np.array(self.mount_position_A_m)

    def R_CA_from_angles(self, pan_rad: float, tilt_rad: float) -> np.ndarray:
        """:func:`R_CA_from_angles` with this mount's ``R_AM``."""
        return R_CA_from_angles(pan_rad, tilt_rad, R_AM=self.R_AM)

    def camera_pose(self, *, R_WA: np.ndarray, p_W_aircraft_m: np.ndarray, pan_rad: float, tilt_rad: float) -> CameraPose:
        """Camera pose from the aircraft pose (``R_WA``, body origin in W) and
        gimbal angles: ``R_WC = R_WA R_CA^T``, ``p = p_aircraft + R_WA p_mount``."""
        R_WA = np.asarray(R_WA, dtype=float)
        R_WC = R_WA @ self.R_CA_from_angles(pan_rad, tilt_rad).T
        p_W = np.asarray(p_W_aircraft_m, dtype=float) + R_WA @ self.mount_A_m
        return CameraPose(R_WC=R_WC, p_W_m=p_W)


@dataclass(frozen=True)
class GimbalState:
    """Gimbal angles [rad] and the rates [rad/s] of the last step."""

    pan_rad: float
    tilt_rad: float
    pan_rate_radps: float = 0.0
    tilt_rate_radps: float = 0.0


class Gimbal:
    """A pan-tilt gimbal pointing the camera at a world point.

    Each :meth:`step` moves each axis towards the angles that put the point on
    the optical axis, clipped to the angle limits, by at most its rate limit
    times ``dt_s``. :attr:`state` holds the true angles; :meth:`read_encoders`
    gives what the encoders report.
    """

    def __init__(self, *, config: GimbalConfig = GimbalConfig(), pan_rad: float = 0.0, tilt_rad: float = 0.0) -> None:
        self.config = config
        self.state = GimbalState(
            pan_rad=float(np.clip(pan_rad, config.pan_min_rad, config.pan_max_rad)),
            tilt_rad=float(np.clip(tilt_rad, config.tilt_min_rad, config.tilt_max_rad)),
        )

    def angles_to_point(self, *, R_WA: np.ndarray, p_W_aircraft_m: np.ndarray, p_W_point_m: np.ndarray) -> tuple[float, float]:
        """(pan, tilt) [rad] that aim the optical axis at ``p_W_point_m``,
        clipped to the limits. Straight below or above the mount the pan is
        undefined and the current pan is kept."""
        cfg = self.config
        R_WA = np.asarray(R_WA, dtype=float)
        p_cam = np.asarray(p_W_aircraft_m, dtype=float) + R_WA @ cfg.mount_A_m
        d_M = cfg.R_AM.T @ (R_WA.T @ (np.asarray(p_W_point_m, dtype=float) - p_cam))
        horizontal = float(np.hypot(d_M[0], d_M[1]))
        pan = float(np.arctan2(d_M[1], d_M[0])) if horizontal > 1e-9 * np.linalg.norm(d_M) else self.state.pan_rad
        tilt = float(np.arctan2(-d_M[2], horizontal))
        return (
            float(np.clip(pan, cfg.pan_min_rad, cfg.pan_max_rad)),
            float(np.clip(tilt, cfg.tilt_min_rad, cfg.tilt_max_rad)),
        )

    def step(self, *, R_WA: np.ndarray, p_W_aircraft_m: np.ndarray, p_W_point_m: np.ndarray, dt_s: float) -> GimbalState:
        """Advance ``dt_s`` seconds towards pointing at ``p_W_point_m``."""
        non_negative(dt_s, "Gimbal.step.dt_s", allow_inf=False)
        cfg = self.config
        pan_goal, tilt_goal = self.angles_to_point(R_WA=R_WA, p_W_aircraft_m=p_W_aircraft_m, p_W_point_m=p_W_point_m)
        s = self.state
        d_pan = float(np.clip(pan_goal - s.pan_rad, -cfg.max_pan_rate_radps * dt_s, cfg.max_pan_rate_radps * dt_s))
        d_tilt = float(np.clip(tilt_goal - s.tilt_rad, -cfg.max_tilt_rate_radps * dt_s, cfg.max_tilt_rate_radps * dt_s))
        self.state = GimbalState(
            pan_rad=s.pan_rad + d_pan,
            tilt_rad=s.tilt_rad + d_tilt,
            pan_rate_radps=d_pan / dt_s if dt_s > 0 else 0.0,
            tilt_rate_radps=d_tilt / dt_s if dt_s > 0 else 0.0,
        )
        return self.state

    def camera_pose(self, *, R_WA: np.ndarray, p_W_aircraft_m: np.ndarray) -> CameraPose:
        """True camera pose at the current (true) gimbal angles."""
        return self.config.camera_pose(
            R_WA=R_WA, p_W_aircraft_m=p_W_aircraft_m, pan_rad=self.state.pan_rad, tilt_rad=self.state.tilt_rad
        )

    def read_encoders(self, *, encoder: "EncoderConfig", rng: np.random.Generator | None = None) -> tuple[float, float]:
        """(pan, tilt) [rad] as the encoders report them."""
        return (
            encoder.read(self.state.pan_rad, rng=rng),
            encoder.read(self.state.tilt_rad, rng=rng),
        )


@dataclass(frozen=True)
class EncoderConfig:
    """Angle encoder on each gimbal axis: reading = quantise(angle + noise).

    ``noise_std_rad``: Gaussian noise (needs a Generator when > 0).
    ``resolution_rad``: quantisation step (0 = none); default 14 bits per
    turn, 2 pi / 16384 = 0.022 deg.
    """

    noise_std_rad: float = 0.0
    resolution_rad: float = float(2.0 * np.pi / 2**14)

    def __post_init__(self) -> None:
        non_negative(self.noise_std_rad, "EncoderConfig.noise_std_rad", allow_inf=False)
        non_negative(self.resolution_rad, "EncoderConfig.resolution_rad", allow_inf=False)

    def read(self, angle_rad: float, *, rng: np.random.Generator | None = None) -> float:
        value = float(angle_rad)
        if self.noise_std_rad > 0.0:
            if rng is None:
                raise ValueError("EncoderConfig.read: rng is required when noise_std_rad > 0")
            value += float(rng.normal(0.0, self.noise_std_rad))
        if self.resolution_rad > 0.0:
            value = float(np.round(value / self.resolution_rad) * self.resolution_rad)
        return value


def camera_angular_rate_C_radps(
    *,
    gimbal: GimbalConfig,
    state: GimbalState,
    rate_A_radps: np.ndarray,
) -> np.ndarray:
    """Angular velocity of the camera relative to W, in C [rad/s], (3,):
    the body rate ``rate_A_radps`` (A frame) plus the gimbal's pan and tilt
    rates: ``w_C = R_CA (w_A + R_AM (pan_rate e_z + Rz(pan) tilt_rate e_y))``."""
    w_gimbal_M = np.array([0.0, 0.0, state.pan_rate_radps]) + rot_z(state.pan_rad) @ np.array(
        [0.0, state.tilt_rate_radps, 0.0]
    )
    R_CA = gimbal.R_CA_from_angles(state.pan_rad, state.tilt_rad)
    return R_CA @ (np.asarray(rate_A_radps, dtype=float) + gimbal.R_AM @ w_gimbal_M)


# ----------------------------------------------------------------- image effects


@dataclass(frozen=True)
class ImageEffectsConfig:
    """Effects applied to a rendered image, in this order: motion blur,
    gain, read noise, rounding to uint8.

    ``gain``: linear exposure x gain factor relative to the render (1 = as
    rendered). ``read_noise_std_dn``: Gaussian noise std in digital numbers
    (0..255 scale; 0 = none). ``exposure_s``: integration time for motion
    blur (0 = none); the blur is the straight streak that the camera's
    angular rate draws at the principal point during the exposure
    (rotation about the optical axis is ignored).
    """

    gain: float = 1.0
    read_noise_std_dn: float = 0.0
    exposure_s: float = 0.0

    def __post_init__(self) -> None:
        positive(self.gain, "ImageEffectsConfig.gain")
        non_negative(self.read_noise_std_dn, "ImageEffectsConfig.read_noise_std_dn", allow_inf=False)
        non_negative(self.exposure_s, "ImageEffectsConfig.exposure_s", allow_inf=False)


def _line_kernel(du_px: float, dv_px: float) -> np.ndarray:
    """Normalised kernel of a streak from -(du, dv)/2 to +(du, dv)/2."""
    length = float(np.hypot(du_px, dv_px))
    half = int(np.ceil(length / 2.0)) + 1
    size = 2 * half + 1
    kernel = np.zeros((size, size))
    n = max(int(np.ceil(length * 4)), 1)
    for t in np.linspace(-0.5, 0.5, n + 1):
        x, y = half + t * du_px, half + t * dv_px
        x0, y0 = int(np.floor(x)), int(np.floor(y))
        fx, fy = x - x0, y - y0
        kernel[y0, x0] += (1 - fx) * (1 - fy)
        kernel[y0, x0 + 1] += fx * (1 - fy)
        kernel[y0 + 1, x0] += (1 - fx) * fy
        kernel[y0 + 1, x0 + 1] += fx * fy
    return kernel / kernel.sum()


def apply_image_effects(
    image: np.ndarray,
    *,
    config: ImageEffectsConfig,
    rng: np.random.Generator | None = None,
    angular_rate_C_radps: np.ndarray | None = None,
    intrinsics: Intrinsics | None = None,
) -> np.ndarray:
    """Apply :class:`ImageEffectsConfig` to an (H, W) or (H, W, 3) uint8 image.

    Motion blur needs ``angular_rate_C_radps`` (camera rate in C) and
    ``intrinsics``: a point at the principal point moves at
    ``(du, dv)/dt = (-fx w_y, fy w_x)`` px/s. Noise needs ``rng``.
    Returns a new uint8 image.
    """
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3):
        raise ValueError("apply_image_effects: image must be a uint8 array of shape (H, W) or (H, W, 3)")
    out = img.astype(np.float32)
    if config.exposure_s > 0.0 and angular_rate_C_radps is not None:
        if intrinsics is None:
            raise ValueError("apply_image_effects: intrinsics are required for motion blur")
        w = np.asarray(angular_rate_C_radps, dtype=float)
        du = -intrinsics.fx_px * w[1] * config.exposure_s
        dv = intrinsics.fy_px * w[0] * config.exposure_s
        if np.hypot(du, dv) > 0.05:
            out = cv2.filter2D(out, -1, _line_kernel(du, dv).astype(np.float32), borderType=cv2.BORDER_REPLICATE)
    if config.gain != 1.0:
        out *= config.gain
    if config.read_noise_std_dn > 0.0:
        if rng is None:
            raise ValueError("apply_image_effects: rng is required when read_noise_std_dn > 0")
        out += rng.normal(0.0, config.read_noise_std_dn, size=out.shape).astype(np.float32)
    return np.clip(np.round(out), 0, 255).astype(np.uint8)
