"""Find, decode and locate the coded markers of a target in a camera image,
and measure the camera pose from them.

Pipeline (one image, OpenCV and NumPy only):

1. **Segmentation.** Grey image; one threshold halfway between the board's
   black (2nd percentile of the image) and the marks' white (99.95th
   percentile: the marks are the brightest surface of the scene) -- the
   board is lit evenly, so one level serves the whole frame. If that level
   cuts through a large noisy surface (more than 5 % black/white
   transitions along the rows, e.g. grass that the gain has brought to
   mid-grey), 65 % and 35 % of the way are tried instead; an image that is
   clutter at every level (noise) gives no detections. Outer contours of all
   components (``cv2.findContours``, ``RETR_CCOMP``: marks inside the
   board's hole of a bright surround count too), their moments and boxes.
2. **Candidates and local model.** A component is a centre-disc candidate
   if it is big enough (``min_disc_area_px``), not box-like, clear of the
   image border, and has at least four smaller components (ring dots, the
   initial point) within reach -- a cheap test that drops ring dots, runway
   markings and noise -- and if the threshold lies between 25 % and 75 % of
   its own contrast. Its filled pixel mask must be an ellipse (area vs.
   second moments within 15 %). The disc's second moments give the
   local affine map of the marker, ``J0 = L Q``: ``L = (2 / r_d) Sigma^(1/2)``
   (a uniformly filled ellipse with semi-axis matrix ``A`` has second moment
   ``Sigma = A A^T / 4``; here ``A = J r_d`` for the disc radius ``r_d`` in
   marker units) and ``Q`` an unknown reflection (``det J < 0``: marker
   coordinates are right-handed seen from above, image coordinates u right,
   v down are not).
3. **Initial point, start of the code.** In the disc-whitened frame
   ``L^-1 (p - c)`` the marks lie near a circle. The initial point is the one
   component that has another (bit 0's dot, always set) on the segment from
   the centre to it, at about 0.6/0.85 of its distance: centre, bit 0 and
   initial point are collinear in any perspective view (collinearity is
   projective), and no other pair of marks is (the ring dots all lie on one
   circle). Its direction fixes ``Q``; the distances of bit 0 and the initial
   point along the ray fix the perspective along it (the 1-D projective map
   ``t = a s / (1 + b s)``, Hartley & Zisserman 2003, sec. 2.5), which gives
   a first homography marker -> image.
4. **Homography and bits.** Components are assigned to the nearest of the 14
   ring slots (in marker coordinates, through the inverse homography); the
   homography (linear least squares with h33 = 1 on normalised image
   points, as in Hartley & Zisserman's normalised DLT, alg. 4.2) is refitted
   from centre, initial point and assigned dots, and assignment and fit are
   repeated until they agree. The bits are read by sampling the image at the
   14 slot centres mapped by the final homography (bilinear), against the
   segmentation threshold.
5. **Validation** (never pass on a wrong ID; any failure drops the marker):
   every bit sample is at least ``min_bit_margin`` of the contrast away from
   the threshold; the bits agree with the component assignment (a slot read
   as 1 holds a component, no component lies in the ring band outside a 1
   slot); fitted dots lie within ``max_fit_residual`` (marker units) of their
   slots; the disc predicted by the homography matches the measured one; the
   whole marker (its outer circle through the homography) lies inside the
   image with ``border_px`` to spare; :func:`landsim.target.markers.identify` finds
   the word with at most ``max_errors`` corrected bits *and* at rotation 0
   (the start found from the initial point must agree with the code's own
   rotation); the ID belongs to the target; when a neighbour's mark also
   lines up as an initial point, exactly one hypothesis may pass; no ID is
   decoded twice (both reads are dropped).

   ``max_errors = 0`` is the default. The code's minimum distance 3 (over all
   rotations) either corrects one error or detects two; detecting is the
   right use here: a dropped marker costs one of >= 8 measurements, a wrong
   ID corrupts the pose. With 0 corrections a wrong ID needs 3 wrong bits
   that all pass the margin test and the component cross-check. (Pass
   ``max_errors=1`` to trade that safety for a few more decoded markers.)
6. **Centre.** The sub-pixel centre is the grey-level centroid of the disc
   over its component dilated by 2 px (so it holds the anti-aliased edge;
   other marks excluded), the local board level (median of a band 3-5 px
   outside) subtracted: the centroid of the disc's image, which is the
   centre of its image ellipse. That is *not* the image of the marker
   centre: under perspective the ellipse centre is displaced by about
   ``f r^2 sin(t) cos(t) / Z^2`` (DESIGN.md; r disc radius, t tilt, Z depth),
   0.05-0.15 px for the paper target on the bench but 2.7 px for the
   stretched landing markers at 30 m and 4.2 px at 25 m.
   :func:`solve_detections` corrects it iteratively: solve, compute each
   disc's image-conic centre ``C = H^-T Q H^-1`` (``H = K [r1 r2 t]``, ``Q``
   the disc's conic on the plane) minus the projected centre, subtract, solve
   again.

Frames and units: pixels in OpenCV's convention (u right, v down, pixel
centres at integers); W the target/runway frame (metres, z_W = 0 is the
target plane); C the OpenCV camera frame; ``p_C = R_CW p_W + t_CW``.

Measured accuracy on rendered 1292 x 964 frames (:mod:`landsim.vision.fast`
has the calibration): ellipse centres 0.018 px RMS per coordinate against
the exact conic centre (max 0.07 px, over 2704 centres of both targets),
0.024 px for the smallest discs (13 px minor axis), 0.012 px for 45 px
discs; after the correction the centres match the projected marker centres
to the same level (0.02 px RMS at 25-150 m on the approach). The chain's
remaining bias is the renderer's: isotropic (trilinear) mip filtering of
the obliquely seen board blurs far parts more, which shifts centres by up
to ~0.04 px along the tilt, worth ~0.004 deg of pitch on the bench.

Every decoded marker that passes the visibility criterion of
:mod:`landsim.vision.fast` (ring dots >= 3 px, whole marker in frame) was
found in 80 rendered test frames; markers with dots down to ~2 px often
decode too.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from landsim.target import markers
from landsim.target import Target
from landsim.vision.solver import solve_rac, solve_refined

__all__ = [
    "DetectorConfig",
    "Detection",
    "PoseMeasurement",
    "PoseFailure",
    "detect_markers",
    "solve_detections",
    "measure_pose",
    "disc_ellipse_centres_px",
]


# ---------------------------------------------------------------- configuration


@dataclass(frozen=True)
class DetectorConfig:
    """Detector settings (pixels, 8-bit grey levels "DN", marker units of R).

    ``min_contrast_dn``: least difference between the marks' white and the
    board's black.
    ``min_disc_area_px``: smallest centre disc (pixels of its component).
    ``max_errors``: bit errors :func:`landsim.target.markers.identify` may correct
    (0 or 1; see the module docstring). ``min_bit_margin``: each bit sample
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
    if (isinstance(x, np.ndarray) and x.base is None and not x.flags.writeable and x.dtype == np.float64
            and x.shape == shape and np.isfinite(x).all()):
        return x  # a read-only array that owns its data (e.g. another Detection's): share it
    a = np.array(x, dtype=float)
    if a.shape != shape or not np.isfinite(a).all():
        raise ValueError(f"{what} must be a finite array of shape {shape}, got {a.shape}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Detection:
    """One decoded marker.

    ``uv_px`` (2,): best estimate of the image of the marker centre [px].
    Straight from :func:`detect_markers` it equals ``uv_ellipse_px``; after
    :func:`solve_detections` (and :func:`measure_pose`) it is corrected for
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
    :func:`solve_detections` was called with ``closed_form=False``.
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


# ---------------------------------------------------------------- geometry helpers

_GEOM = markers.DEFAULT_GEOMETRY
_RING = markers.ring_points(_GEOM)  # (14, 2), marker units
_START = markers.start_point(_GEOM)  # (2,)
_SIZE_PROBES = tuple(map(tuple, np.vstack([_RING[[0, 3, 7, 10]], _START]).tolist()))  # where dot sizes are checked
_BIT_WEIGHTS = 1 << np.arange(markers.CODE_BITS)  # word = sum(bit_k << k)
_COS_7DEG = float(np.cos(np.radians(7.0)))
_ORIGIN_START = np.vstack([np.zeros(2), _START])  # marker centre and initial point
_OPPOSITE_SLOT = markers.CODE_BITS // 2  # the slot opposite bit 0: on the line centre - initial point
assert abs(_RING[0, 0]) < 1e-12 and abs(_RING[_OPPOSITE_SLOT, 0]) < 1e-12 and abs(_START[0]) < 1e-12
_CIRCLE16 = np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 16, endpoint=False)),
                             np.sin(np.linspace(0, 2 * np.pi, 16, endpoint=False))])
_OUTLINE_AND_SLOTS = np.vstack([_CIRCLE16, _RING])  # the marker's outer circle, then the 14 slots


def _apply_h(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Homography (3, 3) applied to points (N, 2)."""
    p = pts @ H[:, :2].T + H[:, 2]
    return p[:, :2] / p[:, 2:3]


def _adjugate3(H: np.ndarray) -> np.ndarray:
    """Adjugate of a 3x3 matrix: its inverse times its determinant, which
    is the same homography as the inverse (scale does not matter) and, in
    scalar arithmetic, several times cheaper than ``np.linalg.inv``."""
    (a, b, c), (d, e, f), (g, h, i) = H.tolist()
    return np.array([
        [e * i - f * h, c * h - b * i, b * f - c * e],
        [f * g - d * i, a * i - c * g, c * d - a * f],
        [d * h - e * g, b * g - a * h, a * e - b * d],
    ])


def _fit_homography(src: np.ndarray, dst: np.ndarray, *, general_position: bool = False) -> np.ndarray | None:
    """Least-squares homography H (H[2, 2] = 1) with dst ~ H src from N >= 4
    point pairs (N, 2); None if the points do not fix a unique homography
    (e.g. too many of them collinear).

    ``src`` are marker coordinates (|x| < 1, the marker centre among them,
    so H[2, 2] = 1 is never at the vanishing line); ``dst`` (pixels) are
    centred and scaled to unit RMS radius sqrt(2) first, as in the
    normalised DLT (Hartley & Zisserman 2003, alg. 4.2). The linear
    equations (the DLT's, with h33 = 1) are solved through their 8x8 normal
    matrix: a Cholesky factor whose pivots span more than 1e6 (a condition
    number above ~1e12) means a degenerate configuration. With
    ``general_position`` the caller vouches that ``src`` holds four points
    with no three collinear and that test is skipped. This runs once or
    twice per marker, so it is written for few numpy calls."""
    n = len(src)
    if n < 4:
        return None
    md = dst.sum(axis=0) / n
    d0 = dst - md
    kd = math.sqrt(2.0 * n / max(float(np.einsum("ij,ij->", d0, d0)), 1e-300))
    d0 *= kd
    # rows [x, y, 1, 0, 0, 0, -u x, -u y] h = u and [0, 0, 0, x, y, 1, -v x, -v y] h = v
    A = np.zeros((2 * n, 8))
    A[0::2, 0:2] = A[1::2, 3:5] = src
    A[0::2, 2] = A[1::2, 5] = 1.0
    A[0::2, 6:8] = -d0[:, :1] * src
    A[1::2, 6:8] = -d0[:, 1:2] * src
    N = A.T @ A
    try:
        if not general_position:
            pivots = np.diagonal(np.linalg.cholesky(N))
            if pivots.min() < 1e-6 * pivots.max():
                return None
        h = np.linalg.solve(N, A.T @ d0.reshape(-1))
    except np.linalg.LinAlgError:
        return None
    # undo the scaling of dst: H = [[I / kd, md], [0, 1]] Hn
    g = np.array([h[6], h[7], 1.0])
    return np.array([h[0:3] / kd + md[0] * g, h[3:6] / kd + md[1] * g, g])


def _min_singular_h(H: np.ndarray, pts) -> float:
    """Smallest singular value of the homography's Jacobian (2x2, closed
    form) over marker points ``pts`` (a few (x, y) pairs): the local scale
    [px per marker unit] in the direction of strongest foreshortening.
    Scalar arithmetic: it runs once per marker, on five points."""
    (h00, h01, h02), (h10, h11, h12), (h20, h21, h22) = H.tolist()
    s_min2 = math.inf
    for x, y in pts:
        w = h20 * x + h21 * y + h22
        u, v = (h00 * x + h01 * y + h02) / w, (h10 * x + h11 * y + h12) / w
        # J = (H[:2, :2] - (u, v)^T H[2, :2]) / w
        a, b = (h00 - u * h20) / w, (h01 - u * h21) / w
        c, d = (h10 - v * h20) / w, (h11 - v * h21) / w
        s1 = a * a + b * b + c * c + d * d
        det = a * d - b * c
        s_min2 = min(s_min2, 0.5 * (s1 - math.sqrt(max(s1 * s1 - 4.0 * det * det, 0.0))))
    return math.sqrt(max(s_min2, 0.0))


@functools.lru_cache(maxsize=4096)
def _identify(word: int, max_errors: int):
    """:func:`landsim.target.markers.identify` over all rotations, memoised."""
    return markers.identify(word, max_errors=max_errors, any_rotation=True)


def disc_ellipse_centres_px(
    *,
    target: Target,
    marker_ids,
    R_CW: np.ndarray,
    t_CW: np.ndarray,
    f_px: float,
    principal_point,
) -> tuple[np.ndarray, np.ndarray]:
    """Image ellipse centres of the markers' centre discs and the projections
    of the marker centres, each (N, 2) [px], for a pose ``p_C = R_CW p_W +
    t_CW``, focal length ``f_px`` and principal point (c_x, c_y).

    The disc of marker i (semi-axes ``stretch_x r_d R`` along x_W and
    ``r_d R`` along y_W, ``r_d`` = ``geometry.centre_radius``) is the plane
    conic ``Q``; its image is ``C = H^-T Q H^-1`` with the plane homography
    ``H = K [r1 r2 t]``, whose centre is ``-C[:2,:2]^-1 C[:2,2]`` (Hartley &
    Zisserman 2003, sec. 2.2.3 and 2.8). The difference of the two results is
    the offset that :func:`solve_detections` removes.
    """
    pp = np.asarray(principal_point, dtype=float).reshape(2)
    K = np.array([[f_px, 0.0, pp[0]], [0.0, f_px, pp[1]], [0.0, 0.0, 1.0]])
    R_CW = np.asarray(R_CW, dtype=float)
    H = K @ np.column_stack([R_CW[:, 0], R_CW[:, 1], np.asarray(t_CW, dtype=float)])
    Hi = np.linalg.inv(H)
    r = target.geometry.centre_radius * target.marker_radius_m
    ax2, ay2 = (target.stretch_x * r) ** 2, r**2
    XY = np.array([target.marker(i).centre_W_m[:2] for i in marker_ids], dtype=float).reshape(-1, 2)
    X, Y = XY[:, 0], XY[:, 1]
    n = len(XY)
    # plane conic of each disc: (x - X)^2 / ax^2 + (y - Y)^2 / ay^2 = 1
    Q = np.zeros((n, 3, 3))
    Q[:, 0, 0] = 1.0 / ax2
    Q[:, 1, 1] = 1.0 / ay2
    Q[:, 0, 2] = Q[:, 2, 0] = -X / ax2
    Q[:, 1, 2] = Q[:, 2, 1] = -Y / ay2
    Q[:, 2, 2] = X**2 / ax2 + Y**2 / ay2 - 1.0
    C = np.einsum("ji,njk,kl->nil", Hi, Q, Hi)  # image conics H^-T Q H^-1
    a, b, d = C[:, 0, 0], C[:, 0, 1], C[:, 1, 1]
    det = a * d - b * b
    ellipse = np.column_stack([-(d * C[:, 0, 2] - b * C[:, 1, 2]) / det, -(a * C[:, 1, 2] - b * C[:, 0, 2]) / det])
    p = np.column_stack([XY, np.ones(n)]) @ H.T
    centre = p[:, :2] / p[:, 2:3]
    return ellipse, centre


# ---------------------------------------------------------------- image helpers


def _to_grey(image) -> np.ndarray:
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (3, 4)):
        raise ValueError("image must be a uint8 array of shape (H, W), (H, W, 3) RGB or (H, W, 4) RGBA")
    if img.shape[0] < 16 or img.shape[1] < 16:
        raise ValueError(f"image must be at least 16 x 16 px, got {img.shape[1]} x {img.shape[0]}")
    if img.ndim == 2:
        return np.ascontiguousarray(img)
    code = cv2.COLOR_RGB2GRAY if img.shape[2] == 3 else cv2.COLOR_RGBA2GRAY
    return cv2.cvtColor(np.ascontiguousarray(img), code)


def _sample(grey: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Grey values (N,) at sub-pixel points (N, 2) (u, v), bilinear between
    pixel centres (``cv2.remap``, rounded to whole DN); points outside the
    image read 0."""
    import cv2

    mx = np.ascontiguousarray(pts[:, 0], dtype=np.float32).reshape(1, -1)
    my = np.ascontiguousarray(pts[:, 1], dtype=np.float32).reshape(1, -1)
    return cv2.remap(grey, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)[0].astype(float)


def _kth(values: np.ndarray, fraction: float) -> float:
    """The ``fraction`` quantile of an array (nearest rank, no interpolation)."""
    flat = values.ravel()
    k = int(fraction * (flat.size - 1))
    return float(np.partition(flat, k)[k])


_KERNEL5 = np.ones((5, 5), np.uint8)
_KERNEL11 = np.ones((11, 11), np.uint8)


# ---------------------------------------------------------------- decoding one marker


@dataclass(slots=True)  # internal, one per candidate: not frozen (cheaper to build)
class _Read:
    marker_id: int
    uv: np.ndarray
    quality: float
    n_errors: int
    disc_minor_px: float
    dot_minor_px: float


@dataclass(frozen=True, eq=False)
class _Frame:
    """Image-wide data shared by all candidates: the grey image, the
    board's black level ``bg``, the marks' threshold ``level`` and the
    contours of ``grey > level`` with their centroids, areas and boxes."""

    grey: np.ndarray
    binary: np.ndarray
    bg: float
    level: float
    contours: tuple
    cents: np.ndarray  # (n, 2) image coordinates
    area: np.ndarray  # (n,) polygon area [px^2]
    rects: np.ndarray  # (n, 4) x, y, w, h


@dataclass(slots=True, eq=False)  # internal, one per candidate: not frozen (cheaper to build)
class _Local:
    """One candidate marker: grey levels, the disc (area, moments, local
    affine ``L`` up to a reflection, centroids) and the other marks nearby
    (centroids, whitened polar coordinates). Image coordinates."""

    fg: float
    bg: float
    level: float
    disc_area_px: float
    disc_c: np.ndarray  # binary centroid
    disc_minor_px: float  # minor axis of the disc's image
    L: np.ndarray
    pts: np.ndarray  # (n, 2) mark centroids
    r: np.ndarray  # (n,) whitened radius (units of R)
    ang: np.ndarray  # (n,) whitened angle [rad]
    uv: np.ndarray  # grey-level centroid of the disc


#: Most black/white transitions per pixel (along every 4th row) of a usable
#: segmentation. Rendered frames have 0.002-0.01; an image of noise ~0.5.
_MAX_TRANSITION_DENSITY = 0.05


def _grey_levels(grey: np.ndarray) -> tuple[float, float]:
    """(black, white): the 2nd and 99.95th percentiles of the grey levels,
    from every 4th pixel in each direction (see :func:`detect_markers`)."""
    import cv2

    H_img, W_img = grey.shape
    small = cv2.resize(grey, (max(W_img // 4, 1), max(H_img // 4, 1)), interpolation=cv2.INTER_NEAREST)
    hist = np.cumsum(cv2.calcHist([small], [0], None, [256], [0, 256]).ravel())
    return float(np.searchsorted(hist, 0.02 * hist[-1])), float(np.searchsorted(hist, 0.9995 * hist[-1]))


def _polygon_stats(contours) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Area (n,), centroid (n, 2) and bounding box (n, 4: x, y, w, h) of
    each closed polygon (an OpenCV contour, (k, 1, 2) int), in one pass over
    all of them (a frame has a few hundred; one ``cv2.moments`` call each
    cost ~1 ms a frame). Area and centroid by Green's theorem, as
    ``cv2.moments`` computes them for a contour (m00, m10 / m00, m01 / m00);
    a polygon of (nearly) zero area gets the mean of its vertices."""
    n = len(contours)
    if n == 0:
        return np.zeros(0), np.zeros((0, 2)), np.zeros((0, 4), int)
    lengths = np.fromiter((len(c) for c in contours), dtype=np.intp, count=n)
    start = np.zeros(n, dtype=np.intp)
    np.cumsum(lengths[:-1], out=start[1:])
    pts = np.concatenate(contours).reshape(-1, 2)
    nxt = np.arange(1, len(pts) + 1)
    nxt[start + lengths - 1] = start  # each polygon closes on its first vertex
    x, y = pts[:, 0].astype(float), pts[:, 1].astype(float)
    xn, yn = x[nxt], y[nxt]
    cross = x * yn - xn * y
    a2 = np.add.reduceat(cross, start)  # twice the signed area
    mx6 = np.add.reduceat((x + xn) * cross, start)  # 6 m10, signed like a2
    my6 = np.add.reduceat((y + yn) * cross, start)
    area = 0.5 * np.abs(a2)
    solid = area >= 0.5
    a2_safe = np.where(solid, a2, 1.0)
    mean = np.column_stack([np.add.reduceat(x, start), np.add.reduceat(y, start)]) / lengths[:, None]
    cents = np.where(solid[:, None], np.column_stack([mx6, my6]) / (3.0 * a2_safe[:, None]), mean)
    lo = np.column_stack([np.minimum.reduceat(pts[:, 0], start), np.minimum.reduceat(pts[:, 1], start)])
    hi = np.column_stack([np.maximum.reduceat(pts[:, 0], start), np.maximum.reduceat(pts[:, 1], start)])
    rects = np.column_stack([lo, hi - lo + 1])
    return area, cents, rects


def _make_frame(grey: np.ndarray, bg: float, white: float) -> _Frame | None:
    """Segment at the grey level halfway between ``bg`` and ``white``. If
    that level cuts through a large noisy surface (e.g. grass that the gain
    has brought to mid-grey: speckle everywhere), try 65 % and 35 % of the
    way instead; None if every level gives clutter."""
    import cv2

    for fraction in (0.5, 0.65, 0.35):
        level = bg + fraction * (white - bg)
        _, binary = cv2.threshold(grey, level, 1, cv2.THRESH_BINARY)
        rows = binary[::4]  # 0/1: |a - b| is 1 at a transition
        if cv2.countNonZero(cv2.absdiff(rows[:, 1:], rows[:, :-1])) <= _MAX_TRANSITION_DENSITY * rows.size:
            break
    else:
        return None
    # outer boundaries of all components, also those inside holes of others
    # (the black board is a hole in a bright surround when the ground is
    # brighter than the threshold); single-pixel specks dropped
    found, hierarchy = cv2.findContours(binary, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if hierarchy is None:
        contours = []
    else:
        contours = [c for c, hrc in zip(found, hierarchy[0]) if hrc[3] < 0 and len(c) >= 2]
    area, cents, rects = _polygon_stats(contours)
    return _Frame(grey=grey, binary=binary, bg=bg, level=level, contours=tuple(contours), cents=cents, area=area, rects=rects)


def _decode_candidate(frame: _Frame, disc: int, fg: float, cfg: DetectorConfig, valid_ids: frozenset, taken: list):
    """Decode the marker whose centre disc is contour ``disc`` of the frame,
    with white level ``fg``. ``taken``: binary centroids of the discs
    examined so far (this disc's is appended). Returns a _Read or the reason
    (str) for rejecting it."""
    import cv2

    grey = frame.grey
    H_img, W_img = grey.shape
    bg, level = frame.bg, frame.level
    if fg - bg < cfg.min_contrast_dn:
        return "low contrast"
    if not (bg + 0.25 * (fg - bg) < level < fg - 0.25 * (fg - bg)):
        return "threshold far from this marker's mid-grey"
    cents = frame.cents
    dx, dy, dw, dh = frame.rects[disc].tolist()
    if dx <= 0 or dy <= 0 or dx + dw >= W_img or dy + dh >= H_img:
        return "disc touches the image border"
    # pixel moments of the filled disc (exact area and second moments)
    pad = 6
    px0, py0 = max(dx - pad, 0), max(dy - pad, 0)
    px1, py1 = min(dx + dw + pad, W_img), min(dy + dh + pad, H_img)
    mask = np.zeros((py1 - py0, px1 - px0), np.uint8)
    # (one contour passed: OpenCV converts the whole list on every call)
    cv2.drawContours(mask, (frame.contours[disc],), 0, 1, thickness=cv2.FILLED, offset=(-px0, -py0))
    mom = cv2.moments(mask, binaryImage=True)
    area = mom["m00"]
    if area < cfg.min_disc_area_px:
        return "disc too small"
    c_disc = np.array([mom["m10"] / area + px0, mom["m01"] / area + py0])
    if any(abs(t[0] - c_disc[0]) < 1.0 and abs(t[1] - c_disc[1]) < 1.0 for t in taken):
        return "disc already examined"
    taken.append(c_disc)
    s20, s11, s02 = mom["mu20"] / area, mom["mu11"] / area, mom["mu02"] / area
    det_s = s20 * s02 - s11 * s11
    if det_s <= 0.0:
        return "degenerate disc"
    # a filled ellipse has area pi * sqrt(det(4 Sigma)); reject other shapes
    fill = area / (4.0 * np.pi * np.sqrt(det_s))
    if not 0.85 < fill < 1.12:
        return "disc is not an ellipse"
    half_tr = 0.5 * (s20 + s02)
    ev_min = half_tr - np.sqrt(max(half_tr * half_tr - det_s, 0.0))
    # L = (2 / r_d) Sigma^(1/2): marker units -> px, up to a reflection. For
    # a symmetric positive-definite 2x2 S: sqrt(S) = (S + sqrt(det S) I) / sqrt(tr S + 2 sqrt(det S))
    rd = np.sqrt(det_s)
    k = (2.0 / _GEOM.centre_radius) / np.sqrt(s20 + s02 + 2.0 * rd)
    L = k * np.array([[s20 + rd, s11], [s11, s02 + rd]])
    det_L = L[0, 0] * L[1, 1] - L[0, 1] * L[1, 0]
    Li = np.array([[L[1, 1], -L[0, 1]], [-L[1, 0], L[0, 0]]]) / det_L

    # the other marks, whitened: radius in units of R (ring ~0.6, initial point ~0.85)
    d = cents - c_disc
    wpts = d @ Li.T
    r = np.hypot(wpts[:, 0], wpts[:, 1])
    near = (r > 0.35) & (r < 1.15) & (frame.area < 0.7 * frame.area[disc])
    near[disc] = False
    if np.count_nonzero(near) < 4:
        return "too few marks near the disc"
    pts, wpts, r = cents[near], wpts[near], r[near]
    ang = np.arctan2(wpts[:, 1], wpts[:, 0])

    # sub-pixel centre: grey-level centroid over the disc dilated by 2 px
    # (other marks excluded), above the local board level (median of a ring
    # 3-5 px outside the disc)
    # (masks are 0/1 uint8, so "a and not b" is a > b)
    patch = grey[py0:py1, px0:px1]
    marks = frame.binary[py0:py1, px0:px1] > mask  # other marks
    grown5 = cv2.dilate(mask, _KERNEL5)
    window = grown5 > marks
    ring = cv2.dilate(mask, _KERNEL11) > (grown5 | marks)
    board = patch[ring]
    if board.size < 8:
        return "no board around the disc"
    bg_local = _kth(board, 0.5)
    weights = np.where(window, patch.astype(np.float32) - np.float32(bg_local), np.float32(0.0))
    gm = cv2.moments(weights)  # grey-level moments (float image)
    if not gm["m00"] > 0:
        return "empty disc"
    uv = np.array([gm["m10"] / gm["m00"] + px0, gm["m01"] / gm["m00"] + py0])
    uv.setflags(write=False)  # shared by the Detection's uv_px and uv_ellipse_px

    local = _Local(
        fg=fg, bg=bg, level=level, disc_area_px=area, disc_c=c_disc, disc_minor_px=4.0 * np.sqrt(ev_min), L=L, pts=pts, r=r, ang=ang, uv=uv,
    )
    # initial point: a mark with another (bit 0) on the segment from the
    # centre to it. A neighbouring marker's mark can line up too, so every
    # such pair is a hypothesis; exactly one may pass the checks.
    ratio = r[None, :] / r[:, None]  # [i, j] = r_j / r_i
    cos_dang = (wpts @ wpts.T) / np.outer(r, r)
    ok = (ratio > 0.55) & (ratio < 0.85) & (cos_dang > _COS_7DEG)
    starts, bit0s = np.nonzero(ok)
    if starts.size == 0:
        return "no initial point"
    results = [_try_start(grey, local, i, j, cfg, valid_ids) for i, j in zip(starts.tolist(), bit0s.tolist())]
    reads = [res for res in results if isinstance(res, _Read)]
    if not reads:
        return results[0]
    if len(reads) > 1:
        return "more than one consistent reading"
    return reads[0]


def _try_start(grey: np.ndarray, loc: _Local, i_start: int, i_bit0: int, cfg: DetectorConfig, valid_ids: frozenset):
    """Decode one marker assuming mark ``i_start`` is its initial point and
    mark ``i_bit0`` bit 0's dot. Returns a _Read or the reason (str)."""
    H_img, W_img = grey.shape
    pts, c = loc.pts, loc.disc_c
    cx, cy = float(c[0]), float(c[1])
    # Q: the reflection that turns marker +y (towards the initial point) onto
    # the whitened direction of the initial point: Q e2 = q, det Q = -1;
    # J0 = L Q (scalar arithmetic: these are 2x2)
    q0, q1 = math.cos(loc.ang[i_start]), math.sin(loc.ang[i_start])
    (l00, l01), (l10, l11) = loc.L
    j00, j01 = -l00 * q1 + l01 * q0, l00 * q0 + l01 * q1
    j10, j11 = -l10 * q1 + l11 * q0, l10 * q0 + l11 * q1
    # perspective along the ray, t = a s / (1 + b s), from the image distances
    # of bit 0 (s = 0.60) and the initial point (s = 0.85)
    tD = math.hypot(pts[i_bit0, 0] - cx, pts[i_bit0, 1] - cy)
    tB = math.hypot(pts[i_start, 0] - cx, pts[i_start, 1] - cy)
    sD, sB = _GEOM.ring_radius, _GEOM.start_radius
    if tB <= tD:
        return "initial point inside the ring"
    b = min(max((sB * tD - sD * tB) / (sB * sD * (tB - tD)), -0.8), 0.8)
    k = tD * (1.0 + b * sD) / sD / math.hypot(j01, j11)  # scale J0 to the measured bit-0 distance
    j00, j01, j10, j11 = k * j00, k * j01, k * j10, k * j11
    # x = c + J0 m / (1 + b m_y): H = [[J0 + c v^T, c], [v^T, 1]], v = (0, b)
    H = np.array([[j00, j01 + cx * b, cx], [j10, j11 + cy * b, cy], [0.0, b, 1.0]])

    # assign marks to the nearest ring slot (in marker coordinates, through
    # the inverse homography), refit the homography from centre, initial
    # point and assigned dots; repeat until the assignment settles
    n_pts = len(pts)
    is_other = np.ones(n_pts, bool)
    is_other[i_start] = False
    tol = 0.12
    previous = None
    rows = np.arange(n_pts)
    # points beyond the marker's vanishing line map to +-inf; their distances
    # come out nan or inf and fail the tolerance test below
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        for _ in range(4):
            m_all = _apply_h(_adjugate3(H), pts)
            # squared distances to the 14 slots: |m|^2 - 2 m.s + |s|^2 (|s| = ring radius)
            rad2 = (m_all * m_all).sum(axis=1)
            d2 = rad2[:, None] - 2.0 * (m_all @ _RING.T) + _GEOM.ring_radius**2
            k_best = np.argmin(d2, axis=1)
            d_best = np.sqrt(np.maximum(d2[rows, k_best], 0.0))
            sel = is_other & (d_best < tol)
            key = np.where(sel, k_best, -1).tolist()  # (lists: cheaper to compare than arrays)
            if key == previous:
                break
            slots = k_best[sel]
            if len(set(slots.tolist())) < len(slots):
                return "two marks in one slot"
            if not (sel[i_bit0] and k_best[i_bit0] == 0):
                return "bit 0 not where expected"
            if previous is None and d_best[sel].max() < 0.5 * cfg.max_fit_residual:
                break  # the initial model already fits (weak perspective): keep it
            # centre, initial point, bit 0 and slot 7 lie on one line; with two
            # more marks off it the points are in general position
            if len(slots) - sum(1 for k in slots.tolist() if k == 0 or k == _OPPOSITE_SLOT) < 2:
                return "degenerate homography"
            H_new = _fit_homography(np.vstack([_ORIGIN_START, _RING[slots]]), np.vstack([c, pts[i_start], pts[sel]]),
                                    general_position=True)
            if H_new is None:
                return "degenerate homography"
            H, previous, tol = H_new, key, 0.08
        else:
            return "slot assignment does not settle"
    if d_best[sel].max() > cfg.max_fit_residual:
        return "dot off its slot"
    if math.hypot(m_all[i_start, 0] - _START[0], m_all[i_start, 1] - _START[1]) > cfg.max_fit_residual:
        return "initial point off its place"
    # no unexplained mark in the ring band or near the initial point (0.4 < r < 1)
    if ((is_other > sel) & (rad2 > 0.16) & (rad2 < 1.0)).any():  # (bool a > b: a and not b)
        return "unexplained mark in the ring"
    # orientation: marker coordinates seen from above map with det < 0
    # d(image)/d(marker) at the centre: J_c = h[:2, :2] - h[:2, 2] h[2, :2] (h = H / H[2, 2])
    (h00, h01, h02), (h10, h11, h12), (h20, h21, h22) = H.tolist()
    h02, h12, h20, h21 = h02 / h22, h12 / h22, h20 / h22, h21 / h22
    det = ((h00 / h22 - h02 * h20) * (h11 / h22 - h12 * h21)
           - (h01 / h22 - h02 * h21) * (h10 / h22 - h12 * h20))
    if det >= 0.0:
        return "mirrored marker"
    # the disc predicted by H must match the measured disc
    pred_area = -det * np.pi * _GEOM.centre_radius**2
    if not 0.75 < loc.disc_area_px / pred_area < 1.33:
        return "disc inconsistent with the homography"
    # the whole marker inside the image (outer circle), the slot centres
    mapped = _apply_h(H, _OUTLINE_AND_SLOTS)
    outline, slots_px = mapped[:16], mapped[16:]
    lo, hi = outline.min(axis=0), outline.max(axis=0)
    bpx = cfg.border_px
    if not (lo[0] >= bpx and lo[1] >= bpx and hi[0] <= W_img - 1 - bpx and hi[1] <= H_img - 1 - bpx):
        return "marker touches the image border"  # (NaN compares False: rejected too)

    # read the bits at the slot centres
    samples = _sample(grey, slots_px)
    bits = samples > loc.level
    margins = np.abs(samples - loc.level) / (loc.fg - loc.bg)
    if margins.min() < cfg.min_bit_margin:
        return "ambiguous bit"
    word = int(_BIT_WEIGHTS @ bits)  # sum(bit_k << k), bit 0 read first
    if word != int(_BIT_WEIGHTS[slots].sum()):
        return "bits disagree with the marks found"
    match = _identify(word, cfg.max_errors)
    if match is None:
        return "not a codeword"
    if match.rotation != 0:
        return "code rotation disagrees with the initial point"
    if match.marker_id not in valid_ids:
        return "ID not on this target"
    dot_minor = 2.0 * _GEOM.dot_radius * _min_singular_h(H, _SIZE_PROBES)
    return _Read(
        marker_id=match.marker_id,
        uv=loc.uv,
        quality=float(min(1.0, 2.0 * margins.min())),
        n_errors=match.n_errors,
        disc_minor_px=float(loc.disc_minor_px),
        dot_minor_px=dot_minor,
    )


# ---------------------------------------------------------------- public API


def detect_markers(
    image,
    target: Target,
    *,
    config: DetectorConfig = DEFAULT_CONFIG,
    rejections: list | None = None,
) -> list[Detection]:
    """Decoded markers of ``target`` in ``image``, sorted by ID.

    Args:
        image: (H, W, 3) RGB or (H, W) grey uint8 image.
        target: the target whose markers to look for (IDs not on it are
            rejected; world coordinates come from it).
        config: keyword-only, :class:`DetectorConfig`.
        rejections: keyword-only; if a list is given, ``(uv_px, reason)``
            is appended to it for every disc candidate that was examined and
            dropped (for diagnostics).

    Returns:
        One :class:`Detection` per marker decoded and validated (see the
        module docstring); ``uv_px`` is the disc's ellipse centre, not yet
        corrected to the projected marker centre (:func:`solve_detections`).
    """

    if not isinstance(target, Target):
        raise ValueError(f"target must be a landsim.target.Target, got {type(target).__name__}")
    if not isinstance(config, DetectorConfig):
        raise ValueError(f"config must be a DetectorConfig, got {type(config).__name__}")
    grey = _to_grey(image)
    H_img, W_img = grey.shape
    # One threshold halfway between the board's black and the marks' white
    # (the board is lit evenly): black = the 2nd percentile of the image,
    # white = its 99.95th (the top ~600 px of a 1292 x 964 frame: the marks
    # are the brightest thing in the scene and cover more than that whenever
    # enough of them are large enough to decode), both from every 4th pixel.
    bg, white = _grey_levels(grey)
    if white - bg < config.min_contrast_dn:
        return []
    frame = _make_frame(grey, bg, white)
    if frame is None:
        if rejections is not None:
            rejections.append((np.array([np.nan, np.nan]), "image too cluttered to segment"))
        return []
    if frame.area.size == 0:
        return []
    x, y, w, h = frame.rects.T
    area = frame.area
    centres = frame.cents
    size = np.maximum(w, h)
    inside = (x > 0) & (y > 0) & (x + w < W_img) & (y + h < H_img)
    # disc candidates: big enough, not box-like (a filled ellipse covers
    # pi/4 of its box, a rectangle all of it), not touching the border
    cand = np.nonzero(
        inside & (area >= 0.6 * config.min_disc_area_px) & (area <= 0.86 * w * h) & (area < 0.1 * H_img * W_img)
    )[0]
    if cand.size == 0:
        return []
    # ... with >= 4 smaller marks (ring dots, initial point) within reach
    dx = centres[cand, 0][:, None] - centres[:, 0]
    dy = centres[cand, 1][:, None] - centres[:, 1]
    reach = 1.9 * size[cand][:, None]
    smaller = (area[None, :] < 0.5 * area[cand][:, None]) & (size[None, :] < size[cand][:, None])
    n_near = np.count_nonzero((dx * dx + dy * dy < reach * reach) & smaller, axis=1)
    cand = cand[n_near >= 4]
    cand = cand[np.argsort(-area[cand])][: config.max_candidates]
    fgs = [_kth(grey[y[k]:y[k] + h[k], x[k]:x[k] + w[k]], 0.9) for k in cand]

    valid_ids = frozenset(target.marker_ids)
    reads: list[_Read] = []
    taken: list[np.ndarray] = []
    for k, fg in zip(cand, fgs):
        read = _decode_candidate(frame, int(k), float(fg), config, valid_ids, taken)
        if isinstance(read, _Read):
            reads.append(read)
        elif rejections is not None:
            rejections.append((centres[k].copy(), read))
    # an ID read twice is ambiguous: drop every read of it
    counts: dict[int, int] = {}
    for rd in reads:
        counts[rd.marker_id] = counts.get(rd.marker_id, 0) + 1
    out = []
    for rd in reads:
        if counts[rd.marker_id] != 1:
            if rejections is not None:
                rejections.append((rd.uv.copy(), f"ID {rd.marker_id} decoded more than once"))
            continue
        out.append(
            Detection(
                marker_id=rd.marker_id,
                uv_px=rd.uv,
                world_W_m=target.marker(rd.marker_id).centre_W_m,
                quality=rd.quality,
                uv_ellipse_px=rd.uv,
                n_bit_errors=rd.n_errors,
                disc_minor_px=rd.disc_minor_px,
                dot_minor_px=rd.dot_minor_px,
            )
        )
    return sorted(out, key=lambda d: d.marker_id)


#: Change of the ellipse-centre offsets [px] below which the correction stops.
_OFFSET_SETTLED_PX = 0.002


def _fail(reason: str, detections, raise_on_failure: bool):
    if raise_on_failure:
        raise PoseFailure(reason, tuple(detections))
    return None


def solve_detections(
    detections,
    target: Target,
    principal_point,
    *,
    pixel_sigma: float | None = None,
    correct_centres: bool = True,
    correction_iterations: int = 2,
    outlier_px: float = 1.0,
    min_markers: int = 5,
    raise_on_failure: bool = False,
    closed_form: bool = True,
) -> PoseMeasurement | None:
    """Pose, focal length and covariance from decoded markers.

    1. Refined solve (:func:`landsim.vision.solve_refined`: RAC start, then
       Levenberg-Marquardt over rotation, translation and focal length) from
       the measured ellipse centres ``uv_ellipse_px``.
    2. If ``correct_centres``, first for the RAC pose of the measured
       centres (in place of step 1's solve) and then ``correction_iterations``
       times for the current refined pose: the offset of each disc's
       image-ellipse centre from the projection of the marker centre
       (:func:`disc_ellipse_centres_px`) is subtracted from the measured
       ellipse centre, and the pose solved again (stopping early once the
       offsets change by < 0.002 px). The offset depends smoothly on the
       pose: two rounds leave < 1e-3 px.
    3. Outliers: while more than ``min_markers`` remain, the marker with the
       largest reprojection error is dropped if that error exceeds
       ``max(outlier_px, 5 sigma)`` (sigma: ``pixel_sigma`` or the robust
       residual scale 1.4826 median|r|), and the pose solved again.
    4. Final refined solve with ``pixel_sigma`` (its chi-square gate rejects
       fits inconsistent with that noise level) and, from the same corrected
       centres, the closed-form RAC pose (the paper's method).

    Args:
        detections: sequence of :class:`Detection` (from
            :func:`detect_markers` or :class:`landsim.vision.fast.FastVision`).
        target: the target they belong to (disc size, marker positions).
        principal_point: (c_x, c_y) [px].
        pixel_sigma: keyword-only; noise of a centre per image coordinate
            [px]; None = estimate from the residuals.
        correct_centres: keyword-only; apply step 2.
        correction_iterations: keyword-only, >= 1.
        outlier_px: keyword-only, floor of the outlier threshold [px].
        min_markers: keyword-only, fewest markers to solve from (>= 5).
        raise_on_failure: keyword-only; raise :class:`PoseFailure` instead
            of returning None.
        closed_form: keyword-only; also the RAC pose of step 4 (False: the
            ``*_rac`` fields are None, e.g. in the loop, which flies on the
            refined pose only).

    Returns:
        :class:`PoseMeasurement`, or None (fewer than ``min_markers``
        markers, or the solver refused: degenerate geometry, no convergence,
        residuals inconsistent with ``pixel_sigma``).
    """
    dets = tuple(detections)
    if not all(isinstance(d, Detection) for d in dets):
        raise ValueError("detections must be Detection instances")
    if not isinstance(target, Target):
        raise ValueError(f"target must be a landsim.target.Target, got {type(target).__name__}")
    pp = np.asarray(principal_point, dtype=float).reshape(-1)
    if pp.shape != (2,) or not np.all(np.isfinite(pp)):
        raise ValueError(f"principal_point must be two finite numbers, got {principal_point!r}")
    if pixel_sigma is not None and not (np.isfinite(pixel_sigma) and pixel_sigma > 0):
        raise ValueError(f"pixel_sigma must be a positive number or None, got {pixel_sigma!r}")
    if not isinstance(correction_iterations, (int, np.integer)) or correction_iterations < 1:
        raise ValueError(f"correction_iterations must be a positive integer, got {correction_iterations!r}")
    if not (np.isfinite(outlier_px) and outlier_px > 0):
        raise ValueError(f"outlier_px must be positive, got {outlier_px!r}")
    if not isinstance(min_markers, (int, np.integer)) or min_markers < 5:
        raise ValueError(f"min_markers must be an integer >= 5, got {min_markers!r}")
    ids = [d.marker_id for d in dets]
    if len(set(ids)) != len(ids):
        raise ValueError("detections contain the same marker twice")
    if len(dets) < min_markers:
        return _fail(f"{len(dets)} markers decoded, {min_markers} needed", dets, raise_on_failure)

    keep = list(range(len(dets)))
    world = np.array([d.world_W_m[:2] for d in dets])
    measured = np.array([d.uv_ellipse_px for d in dets])
    offset = np.zeros_like(measured)
    n_rejected = 0

    def solve(idx, uv, sigma=None, start=None):
        return solve_refined(world[idx], uv[idx], pp, sigma, gate_probability=1e-6 if sigma else None, initial=start)

    try:
        while True:
            uv = measured - offset
            if correct_centres and n_rejected == 0 and not offset.any():
                # First pass: offsets from the closed-form RAC pose of the raw
                # ellipse centres. They come within ~1e-3 px of their final
                # values (~0.05 px at 30 m on the approach, where the rounds
                # below refine them), which saves a refined solve.
                R, t, f = solve_rac(world[keep], uv[keep], pp)
                ellipse, centre = disc_ellipse_centres_px(
                    target=target, marker_ids=ids, R_CW=R, t_CW=t, f_px=f, principal_point=pp
                )
                offset = ellipse - centre
                uv = measured - offset
                R, t, f, cov = solve(keep, uv, start=(R, t, f))
            else:
                R, t, f, cov = solve(keep, uv)
            if correct_centres:
                for _ in range(correction_iterations):
                    ellipse, centre = disc_ellipse_centres_px(
                        target=target, marker_ids=ids, R_CW=R, t_CW=t, f_px=f, principal_point=pp
                    )
                    if np.abs(ellipse - centre - offset)[keep].max() < _OFFSET_SETTLED_PX:
                        break  # the pose would not change: done
                    offset = ellipse - centre
                    uv = measured - offset
                    # the points moved by the offsets (< 1 px): start from the last pose
                    R, t, f, cov = solve(keep, uv, start=(R, t, f))
            # outliers: the worst marker, if clearly off
            proj = _project_plane(world[keep], R, t, f, pp)
            err = np.linalg.norm(proj - uv[keep], axis=1)
            scale = pixel_sigma if pixel_sigma is not None else 1.4826 * _median(err) / math.sqrt(2.0)
            worst = int(np.argmax(err))
            if err[worst] > max(outlier_px, 5.0 * scale) and len(keep) > min_markers:
                del keep[worst]
                n_rejected += 1
                continue
            if err[worst] > max(outlier_px, 5.0 * scale):
                return _fail(
                    f"reprojection error {err[worst]:.2f} px of marker {ids[keep[worst]]} with only "
                    f"{len(keep)} markers left", dets, raise_on_failure,
                )
            break
        if pixel_sigma is not None:  # the same fit, with the given noise level and its gate
            R, t, f, cov = solve(keep, uv, pixel_sigma, start=(R, t, f))
        R_rac, t_rac, f_rac = solve_rac(world[keep], uv[keep], pp) if closed_form else (None, None, None)
    except ValueError as exc:
        return _fail(f"solver refused: {exc}", dets, raise_on_failure)
    proj = _project_plane(world[keep], R, t, f, pp)
    rms = float(np.sqrt(np.mean((proj - uv[keep]) ** 2)))
    used = tuple(
        dataclasses.replace(dets[i], uv_px=uv[i]) for i in sorted(keep, key=lambda i: dets[i].marker_id)
    )
    return PoseMeasurement(
        detections=used,
        R_CW=R,
        t_CW=t,
        f_px=float(f),
        cov=cov,
        R_CW_rac=R_rac,
        t_CW_rac=t_rac,
        f_px_rac=None if f_rac is None else float(f_rac),
        reprojection_rms_px=rms,
        n_rejected=n_rejected,
    )


def _median(x: np.ndarray) -> float:
    """Median of a short 1-D array (``np.median`` costs ~30 us of overhead)."""
    v = sorted(x.tolist())
    n = len(v)
    return 0.5 * (v[(n - 1) // 2] + v[n // 2])


def _project_plane(world_xy: np.ndarray, R: np.ndarray, t: np.ndarray, f: float, pp: np.ndarray) -> np.ndarray:
    """Pinhole projection (N, 2) [px] of plane points (N, 2) [m] (z_W = 0)."""
    p = world_xy @ R[:, :2].T + t
    return f * p[:, :2] / p[:, 2:3] + pp


def measure_pose(
    image,
    target: Target,
    principal_point,
    *,
    pixel_sigma: float | None = None,
    config: DetectorConfig = DEFAULT_CONFIG,
    correct_centres: bool = True,
    min_markers: int = 5,
    raise_on_failure: bool = False,
) -> PoseMeasurement | None:
    """Camera pose from one image: :func:`detect_markers` then
    :func:`solve_detections` (see both for the arguments). Returns None, or
    raises :class:`PoseFailure` if ``raise_on_failure``, when fewer than
    ``min_markers`` markers decode or the solver refuses."""
    dets = detect_markers(image, target, config=config)
    return solve_detections(
        dets,
        target,
        principal_point,
        pixel_sigma=pixel_sigma,
        correct_centres=correct_centres,
        min_markers=min_markers,
        raise_on_failure=raise_on_failure,
    )
