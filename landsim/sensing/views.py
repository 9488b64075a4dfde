"""Reference camera views: the camera of a canonical approach, for calibration,
benchmarks, tests and examples (the closed loop never uses this module).

:func:`approach_view` puts the aircraft on a straight glide path towards the
target centre, wings level at a fixed pitch, with the gimbal pointed at the
target centre and the auto-zoom's focal length for that pose -- the view the
on-board camera settles to on a nominal approach.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from landsim.frames import euler_to_R
from landsim.sensing import camera as cam
from landsim.target import Target

__all__ = ["ApproachView", "approach_view"]


@dataclass(frozen=True)
class ApproachView:
    """One reference view (W frame, SI)."""

    pose: cam.CameraPose  #: true camera pose
    intrinsics: cam.Intrinsics  #: at the auto-zoom's focal length
    focal_mm: float  #: the auto-zoom's focal length
    R_WA: np.ndarray  #: (3, 3) aircraft attitude
    p_W_aircraft_m: np.ndarray  #: (3,) aircraft position
    pan_rad: float  #: gimbal angles pointing the optical axis at the target centre
    tilt_rad: float
    R_CA: np.ndarray  #: (3, 3) camera from body, from the gimbal angles


def approach_view(
    target: Target,
    slant_m: float,
    *,
    glide_path_deg: float = 5.0,
    pitch_deg: float = -1.0,
    sensor: cam.SensorConfig | None = None,
) -> ApproachView:
    """The camera of an aircraft ``slant_m`` from the target centre on a
    ``glide_path_deg`` glide path, wings level at ``pitch_deg``, gimbal on the
    target centre, auto-zoom focal length (default lens, gimbal and sensor)."""
    if not (np.isfinite(slant_m) and slant_m > 0.0):
        raise ValueError(f"slant_m = {slant_m!r} must be a positive distance")
    sensor = cam.SensorConfig() if sensor is None else sensor
    glide = np.radians(glide_path_deg)
    R_WA = euler_to_R(0.0, np.radians(pitch_deg), 0.0)
    p_W = slant_m * np.array([-np.cos(glide), 0.0, -np.sin(glide)])
    gimbal = cam.Gimbal()
    pan, tilt = gimbal.angles_to_point(R_WA=R_WA, p_W_aircraft_m=p_W, p_W_point_m=target.centre_W_m)
    pose = gimbal.config.camera_pose(R_WA=R_WA, p_W_aircraft_m=p_W, pan_rad=pan, tilt_rad=tilt)
    focal_mm = cam.AutoZoom(lens=cam.ZoomLensConfig(), sensor=sensor).desired_focal_mm(outline_W_m=target.outline_W_m, pose=pose)
    return ApproachView(
        pose=pose,
        intrinsics=cam.Intrinsics.from_focal_length(sensor=sensor, focal_mm=focal_mm),
        focal_mm=float(focal_mm),
        R_WA=R_WA,
        p_W_aircraft_m=p_W,
        pan_rad=float(pan),
        tilt_rad=float(tilt),
        R_CA=gimbal.config.R_CA_from_angles(pan, tilt),
    )
