"""Value types of the marker pipeline: the detector's settings
(:class:`DetectorConfig`), one decoded marker (:class:`Detection`), the pose
measured from one image (:class:`PoseMeasurement`) and the failure to
measure one (:class:`PoseFailure`).

Frames and units: pixels in OpenCV's convention (u right, v down, pixel
centres at integers); W the target/runway frame (metres, z_W = 0 is the
target plane); C the OpenCV camera frame; ``p_C = R_CW p_W + t_CW``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "DetectorConfig",
    "DEFAULT_CONFIG",
    "Detection",
    "PoseMeasurement",
    "PoseFailure",
]


# ---------------------------------------------------------------- configuration


@dataclass(frozen=True)
class DetectorConfig:
    """Detector settings (pixels, 8-bit grey levels "DN", marker units of R).

    ``min_contrast_dn``: least difference between the marks' white and the
    board's black.
    ``min_disc_area_px``: smallest centre disc (pixels of its component).
    ``max_errors``: bit errors :func:`landsim.target.markers.identify` may correct
    (0 or 1; see :mod:`landsim.vision.decode`). ``min_bit_margin``: each bit sample
    must be at least this fraction of the disc/board contrast away from the
    threshold. ``max_fit_residual``: largest distance (units of R) between a
    dot and its slot under the fitted homography. ``border_px``: the whole
    marker (outer circle) must keep this far from the image edge.
    ``max_candidates``: discs examined per image, largest first.
    """

    min_contrast_dn: float = 25.0
    min_disc_area_px: int = 40
    max_errors: int = 0
    min_bit_margin: float = 0.2
    max_fit_residual: float = 0.05
    border_px: float = 2.0
    max_candidates: int = 200

    def __post_init__(self) -> None:
        if not (np.isfinite(self.min_contrast_dn) and 0.0 < self.min_contrast_dn < 255.0):
            raise ValueError(f"DetectorConfig.min_contrast_dn must be in (0, 255), got {self.min_contrast_dn!r}")
        if not isinstance(self.min_disc_area_px, (int, np.integer)) or self.min_disc_area_px < 4:
            raise ValueError(f"DetectorConfig.min_disc_area_px must be an integer >= 4, got {self.min_disc_area_px!r}")
        if self.max_errors not in (0, 1):
            raise ValueError(f"DetectorConfig.max_errors must be 0 or 1, got {self.max_errors!r}")
        if not (np.isfinite(self.min_bit_margin) and 0.0 <= self.min_bit_margin < 1.0):
            raise ValueError(f"DetectorConfig.min_bit_margin must be in [0, 1), got {self.min_bit_margin!r}")
        if not (np.isfinite(self.max_fit_residual) and 0.0 < self.max_fit_residual < 0.13):
            raise ValueError(
                f"DetectorConfig.max_fit_residual must be in (0, 0.13) (half the slot spacing), got {self.max_fit_residual!r}"
            )
        if not (np.isfinite(self.border_px) and self.border_px >= 0.0):
            raise ValueError(f"DetectorConfig.border_px must be >= 0, got {self.border_px!r}")
        if not isinstance(self.max_candidates, (int, np.integer)) or self.max_candidates < 1:
            raise ValueError(f"DetectorConfig.max_candidates must be a positive integer, got {self.max_candidates!r}")


DEFAULT_CONFIG = DetectorConfig()


# ---------------------------------------------------------------- results


def _frozen_array(x, shape: tuple[int, ...], what: str) -> np.ndarray:
    """``x`` as a read-only finite float array of ``shape`` (vectors of 2 or
    3: the finiteness test is on the Python floats, cheaper than numpy's
    for so few)."""
    if (isinstance(x, np.ndarray) and x.base is None and not x.flags.writeable and x.dtype == np.float64
            and x.shape == shape and all(map(math.isfinite, x.tolist()))):
        return x  # a read-only array that owns its data (e.g. another Detection's): share it
    a = np.array(x, dtype=float)
    if a.shape != shape or not all(map(math.isfinite, a.ravel().tolist())):
        raise ValueError(f"{what} must be a finite array of shape {shape}, got {a.shape}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Detection:
    """One decoded marker.

    ``uv_px`` (2,): best estimate of the image of the marker centre [px].
    Straight from :func:`~landsim.vision.decode.detect_markers` it equals
    ``uv_ellipse_px``; after :func:`~landsim.vision.pose.solve_detections`
    (and :func:`~landsim.vision.pose.measure_pose`) it is corrected for
    the ellipse-centre offset. ``uv_ellipse_px`` (2,): measured centre of the
    centre disc's image ellipse [px]. ``world_W_m`` (3,): the marker centre on
    the target plane [m, W]. ``quality`` in [0, 1]: the smallest bit margin
    (distance of a bit sample from the threshold as a fraction of the
    contrast, doubled and clipped; 1 = clean read). ``n_bit_errors``: bits
    corrected by the code. ``disc_minor_px``: minor axis (full length) of the
    disc's image. ``dot_minor_px``: smallest minor axis of the ring-dot images
    predicted by the fitted homography [px]. Arrays are read-only.
    """

    marker_id: int
    uv_px: np.ndarray
    world_W_m: np.ndarray
    quality: float
    uv_ellipse_px: np.ndarray
    n_bit_errors: int = 0
    disc_minor_px: float = float("nan")
    dot_minor_px: float = float("nan")

    def __post_init__(self) -> None:
        object.__setattr__(self, "uv_px", _frozen_array(self.uv_px, (2,), "Detection.uv_px"))
        object.__setattr__(self, "uv_ellipse_px", _frozen_array(self.uv_ellipse_px, (2,), "Detection.uv_ellipse_px"))
        object.__setattr__(self, "world_W_m", _frozen_array(self.world_W_m, (3,), "Detection.world_W_m"))
        if not isinstance(self.marker_id, (int, np.integer)) or self.marker_id < 0:
            raise ValueError(f"Detection.marker_id must be a non-negative integer, got {self.marker_id!r}")
        object.__setattr__(self, "marker_id", int(self.marker_id))

    def with_uv(self, uv_px) -> Detection:
        """This detection with the centre ``uv_px`` (2,) [px] (e.g. corrected
        for the ellipse-centre offset): ``dataclasses.replace(self,
        uv_px=uv_px)`` without checking the other fields again."""
        new = object.__new__(Detection)
        new.__dict__.update(self.__dict__)
        object.__setattr__(new, "uv_px", _frozen_array(uv_px, (2,), "Detection.uv_px"))
        return new


@dataclass(frozen=True, eq=False)
class PoseMeasurement:
    """Pose of the camera from one image.

    ``detections``: the markers used (centres corrected, outliers removed),
    sorted by ID. ``R_CW`` (3, 3), ``t_CW`` (3,) [m], ``f_px``: refined pose
    and focal length (``p_C = R_CW p_W + t_CW``); ``cov`` (7, 7): their
    covariance, state ``[d (rad, C frame, R_true = expm([d]x) R_est), t (m),
    f (px)]`` (:func:`landsim.vision.solve_refined`). ``R_CW_rac``,
    ``t_CW_rac``, ``f_px_rac``: the closed-form radial-alignment solution
    (the paper's method) from the same corrected centres; None when
    :func:`~landsim.vision.pose.solve_detections` was called with
    ``closed_form=False``.
    ``reprojection_rms_px``: RMS reprojection error per coordinate of the
    refined pose. ``n_rejected``: decoded markers dropped as outliers.
    """

    detections: tuple[Detection, ...]
    R_CW: np.ndarray
    t_CW: np.ndarray
    f_px: float
    cov: np.ndarray
    R_CW_rac: np.ndarray | None
    t_CW_rac: np.ndarray | None
    f_px_rac: float | None
    reprojection_rms_px: float
    n_rejected: int = 0

    @property
    def n_markers(self) -> int:
        return len(self.detections)


class PoseFailure(ValueError):
    """No pose from this image: ``reason`` says why; ``detections`` holds the
    markers that were decoded (possibly none)."""

    def __init__(self, reason: str, detections: tuple[Detection, ...] = ()) -> None:
        super().__init__(reason)
        self.reason = reason
        self.detections = tuple(detections)
