"""Vision: pose, focal length and attitude from one image of the coded target.

Pure-math solver (this package's ``solver`` and ``attitude`` modules):

* :func:`solve_rac` -- Tsai's radial alignment constraint, closed form (paper sec. 2.2).
* :func:`solve_refined` -- LM refinement of pose + focal length, 7x7 covariance.
* :func:`solve_pnp_known_f` -- OpenCV IPPE + LM reference with a known focal length.
* :func:`project` -- pinhole projection of target-plane points.
* :func:`attitude_from_camera` -- yaw, pitch, roll from R_CW and R_CA (paper eq. 10-14).

Conventions: ``p_C = R_CW @ p_W + t_CW``, C is OpenCV's camera frame,
W the runway frame (target plane z_W = 0), pixels square, no distortion.
"""

from landsim.vision.attitude import attitude_from_camera
from landsim.vision.solver import (
    project,
    solve_pnp_known_f,
    solve_rac,
    solve_refined,
)

__all__ = [
    "solve_rac",
    "solve_refined",
    "solve_pnp_known_f",
    "project",
    "attitude_from_camera",
]

# The coded markers in an image, along the data path: value types (detection),
# image to candidate discs (segment), ring codes to IDs (decode), plane
# geometry (geometry), pose from the decoded markers (pose); and the fast mode
# that replaces rendering + detection (fast).
from landsim.vision.decode import detect_markers  # noqa: E402
from landsim.vision.detection import (  # noqa: E402
    Detection,
    DetectorConfig,
    PoseFailure,
    PoseMeasurement,
)
from landsim.vision.fast import (  # noqa: E402
    CALIBRATED_NOISE,
    FastVision,
    MarkerView,
    PixelNoiseModel,
    calibrate_pixel_noise,
    marker_view,
)
from landsim.vision.geometry import disc_ellipse_centres_px  # noqa: E402
from landsim.vision.pose import measure_pose, solve_detections  # noqa: E402

__all__ += [
    "Detection",
    "DetectorConfig",
    "PoseFailure",
    "PoseMeasurement",
    "detect_markers",
    "disc_ellipse_centres_px",
    "measure_pose",
    "solve_detections",
    "CALIBRATED_NOISE",
    "FastVision",
    "MarkerView",
    "PixelNoiseModel",
    "calibrate_pixel_noise",
    "marker_view",
]
