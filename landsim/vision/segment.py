"""Image to candidate markers: grey image, grey levels, one segmentation
threshold, the components' contour statistics, the centre-disc candidates,
and each candidate's local model and sub-pixel centre.

1. **Segmentation.** Grey image; one threshold halfway between the board's
   black (2nd percentile of the image) and the marks' white (99.95th
   percentile: the marks are the brightest surface of the scene) -- the
   board is lit evenly, so one level serves the whole frame. If that level
   cuts through a large noisy surface (more than 5 % black/white
   transitions along the rows, e.g. grass that the gain has brought to
   mid-grey), 65 % and 35 % of the way are tried instead; an image that is
   clutter at every level (noise) gives no detections. Outer contours of all
   components (``cv2.findContours``, ``RETR_CCOMP``: marks inside the
   board's hole of a bright surround count too), their moments and boxes
   (:func:`make_frame`).
2. **Candidates and local model.** A component is a centre-disc candidate
   if it is big enough (``min_disc_area_px``), not box-like, clear of the
   image border, and has at least four smaller components (ring dots, the
   initial point) within reach -- a cheap test that drops ring dots, runway
   markings and noise (:func:`disc_candidates`) -- and if the threshold lies
   between 25 % and 75 % of its own contrast. Its filled pixel mask must be
   an ellipse (area vs. second moments within 15 %). The disc's second
   moments give the local affine map of the marker, ``J0 = L Q``:
   ``L = (2 / r_d) Sigma^(1/2)`` (a uniformly filled ellipse with semi-axis
   matrix ``A`` has second moment ``Sigma = A A^T / 4``; here ``A = J r_d``
   for the disc radius ``r_d`` in marker units) and ``Q`` an unknown
   reflection (``det J < 0``: marker coordinates are right-handed seen from
   above, image coordinates u right, v down are not), fixed when the code
   is read (:mod:`landsim.vision.decode`). The other marks near the disc are
   kept in the disc-whitened frame ``L^-1 (p - c)``, where they lie near a
   circle (:func:`measure_candidate`).
3. **Centre.** The sub-pixel centre is the grey-level centroid of the disc
   over its component dilated by 2 px (so it holds the anti-aliased edge;
   other marks excluded), the local board level (median of a band 3-5 px
   outside) subtracted: the centroid of the disc's image, which is the
   centre of its image ellipse -- *not* the image of the marker centre
   (:mod:`landsim.vision.pose` corrects that).

Measured accuracy on rendered 1292 x 964 frames (:mod:`landsim.vision.fast`
has the calibration): ellipse centres 0.018 px RMS per coordinate against
the exact conic centre (max 0.07 px, over 2704 centres of both targets),
0.024 px for the smallest discs (13 px minor axis), 0.012 px for 45 px
discs. The chain's remaining bias is the renderer's: isotropic (trilinear)
mip filtering of the obliquely seen board blurs far parts more, which
shifts centres by up to ~0.04 px along the tilt, worth ~0.004 deg of pitch
on the bench.

Pixels in OpenCV's convention (u right, v down, pixel centres at integers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from landsim.target import markers
from landsim.vision.detection import DetectorConfig

__all__ = [
    "Frame",
    "Candidate",
    "to_grey",
    "grey_levels",
    "polygon_stats",
    "make_frame",
    "disc_candidates",
    "measure_candidate",
]

#: Radius of the centre disc [units of the marker radius R].
_CENTRE_RADIUS = markers.DEFAULT_GEOMETRY.centre_radius


def to_grey(image) -> np.ndarray:
    """The image as a contiguous (H, W) uint8 grey image (RGB / RGBA converted by OpenCV)."""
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


def _kth(values: np.ndarray, fraction: float) -> float:
    """The ``fraction`` quantile of an array (nearest rank, no interpolation)."""
    flat = values.ravel()
    k = int(fraction * (flat.size - 1))
    return float(np.partition(flat, k)[k])


_KERNEL5 = np.ones((5, 5), np.uint8)
_KERNEL11 = np.ones((11, 11), np.uint8)


@dataclass(frozen=True, eq=False)
class Frame:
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


@dataclass(slots=True, eq=False)  # one per candidate: not frozen (cheaper to build)
class Candidate:
    """One candidate marker: grey levels, the disc (area, moments, local
    affine ``L`` up to a reflection, centroids, sub-pixel centre ``uv``) and
    the other marks nearby (centroids; whitened offsets, radii and angles).
    Image coordinates [px] unless marked."""

    fg: float
    bg: float
    level: float
    disc_area_px: float
    disc_c: np.ndarray  # binary centroid
    disc_minor_px: float  # minor axis of the disc's image
    L: np.ndarray
    pts: np.ndarray  # (n, 2) mark centroids
    wpts: np.ndarray  # (n, 2) whitened offsets L^-1 (pts - disc_c) (units of R)
    r: np.ndarray  # (n,) whitened radius (units of R)
    ang: np.ndarray  # (n,) whitened angle [rad]
    uv: np.ndarray  # grey-level centroid of the disc


#: Most black/white transitions per pixel (along every 4th row) of a usable
#: segmentation. Rendered frames have 0.002-0.01; an image of noise ~0.5.
_MAX_TRANSITION_DENSITY = 0.05


def grey_levels(grey: np.ndarray) -> tuple[float, float]:
    """(black, white): the 2nd and 99.95th percentiles of the grey levels,
    from every 4th pixel in each direction (see :func:`landsim.vision.decode.detect_markers`)."""
    import cv2

    H_img, W_img = grey.shape
    small = cv2.resize(grey, (max(W_img // 4, 1), max(H_img // 4, 1)), interpolation=cv2.INTER_NEAREST)
    hist = np.cumsum(cv2.calcHist([small], [0], None, [256], [0, 256]).ravel())
    return float(np.searchsorted(hist, 0.02 * hist[-1])), float(np.searchsorted(hist, 0.9995 * hist[-1]))


def polygon_stats(contours) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


def make_frame(grey: np.ndarray, bg: float, white: float) -> Frame | None:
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
    area, cents, rects = polygon_stats(contours)
    return Frame(grey=grey, binary=binary, bg=bg, level=level, contours=tuple(contours), cents=cents, area=area, rects=rects)


def disc_candidates(frame: Frame, config: DetectorConfig) -> list[tuple[int, float]]:
    """Centre-disc candidates of the frame, largest first, at most
    ``config.max_candidates``: ``(contour index, white level)`` pairs, the
    white level being the 90th percentile of the grey levels in the
    component's box. A candidate is big enough, not box-like, clear of the
    image border and has >= 4 smaller marks within reach."""
    grey = frame.grey
    H_img, W_img = grey.shape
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
    return [(int(k), _kth(grey[y[k]:y[k] + h[k], x[k]:x[k] + w[k]], 0.9)) for k in cand]


def measure_candidate(frame: Frame, disc: int, fg: float, cfg: DetectorConfig, taken: list) -> Candidate | str:
    """The local model of the marker whose centre disc is contour ``disc``
    of the frame, with white level ``fg``: the disc's moments and local
    affine map, the marks near it (whitened) and the disc's sub-pixel
    centre. ``taken``: binary centroids of the discs examined so far (this
    disc's is appended). Returns a :class:`Candidate` or the reason (str)
    for rejecting it."""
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
    k = (2.0 / _CENTRE_RADIUS) / np.sqrt(s20 + s02 + 2.0 * rd)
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
    return Candidate(
        fg=fg, bg=bg, level=level, disc_area_px=area, disc_c=c_disc, disc_minor_px=4.0 * np.sqrt(ev_min), L=L, pts=pts,
        wpts=wpts, r=r, ang=ang, uv=uv,
    )
