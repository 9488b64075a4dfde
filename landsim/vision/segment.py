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
   circle (:func:`measure_candidates`).
3. **Centre.** The sub-pixel centre is the grey-level centroid of the disc
   over its component dilated by 2 px (so it holds the anti-aliased edge;
   other marks excluded), the local board level (median of a band 3-5 px
   outside) subtracted: the centroid of the disc's image, which is the
   centre of its image ellipse -- *not* the image of the marker centre
   (:mod:`landsim.vision.pose` corrects that).

Steps 2 and 3 run for all candidates of a frame at once
(:func:`measure_candidates`: the discs' patches side by side on one
canvas), with the same results, bit for bit, as disc by disc.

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

import threading
from dataclasses import dataclass

import numpy as np

from landsim.target import markers
from landsim.vision.detection import DetectorConfig

__all__ = [
    "Frame",
    "Candidates",
    "to_grey",
    "frame_buffer",
    "grey_levels",
    "polygon_stats",
    "make_frame",
    "disc_candidates",
    "measure_candidates",
    "Verdicts",
]

#: Radius of the centre disc [units of the marker radius R].
_CENTRE_RADIUS = markers.DEFAULT_GEOMETRY.centre_radius


def to_grey(image, *, out: np.ndarray | None = None) -> np.ndarray:
    """The image as a contiguous (H, W) uint8 grey image (RGB / RGBA
    converted by OpenCV; into ``out``, an (H, W) uint8 array, if given). A
    grey image is returned as it is."""
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (3, 4)):
        raise ValueError("image must be a uint8 array of shape (H, W), (H, W, 3) RGB or (H, W, 4) RGBA")
    if img.shape[0] < 16 or img.shape[1] < 16:
        raise ValueError(f"image must be at least 16 x 16 px, got {img.shape[1]} x {img.shape[0]}")
    if img.ndim == 2:
        return np.ascontiguousarray(img)
    code = cv2.COLOR_RGB2GRAY if img.shape[2] == 3 else cv2.COLOR_RGBA2GRAY
    return cv2.cvtColor(np.ascontiguousarray(img), code, dst=out)


class _Buffers(threading.local):
    """Image-sized arrays kept from one frame to the next, one set per thread."""

    def __init__(self) -> None:
        self.arrays: dict = {}


_BUFFERS = _Buffers()


def frame_buffer(name: str, shape: tuple[int, int]) -> np.ndarray:
    """A uint8 array of ``shape`` for ``name``, the same one on every call
    with that name and shape in this thread (its content is whatever was
    last written to it). :func:`landsim.vision.decode.detect_markers` keeps
    its grey and binary images in these: a fresh image-sized array per
    frame costs ~900 page faults (2-4 ms on a 1292 x 964 frame), because
    the C allocator hands large freed blocks back to the system, and none
    of the detector's results refers to them."""
    arr = _BUFFERS.arrays.get(name)
    if arr is None or arr.shape != shape:
        arr = _BUFFERS.arrays[name] = np.empty(shape, np.uint8)
    return arr


def _kth(values: np.ndarray, fraction: float) -> float:
    """The ``fraction`` quantile of an array (nearest rank, no interpolation)."""
    flat = values.ravel()
    k = int(fraction * (flat.size - 1))
    return float(np.partition(flat, k)[k])


_KERNEL5 = np.ones((5, 5), np.uint8)
_KERNEL7 = np.ones((7, 7), np.uint8)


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


@dataclass(frozen=True, eq=False)
class Candidates:
    """The local models of the candidate markers that passed
    :func:`measure_candidates`, stacked: K candidates with up to P marks
    each. Per candidate: its white level, the disc (area, binary centroid,
    minor axis, local affine ``L`` up to a reflection, sub-pixel centre
    ``uv``) and the other marks nearby (centroids; whitened offsets, radii
    and angles) in component order; rows ``>= n_marks[k]`` of the (K, P)
    arrays are padding (zeros). Image coordinates [px] unless marked."""

    index: np.ndarray  # (K,) position in the candidate list given to measure_candidates
    fg: np.ndarray  # (K,) white level
    disc_area_px: np.ndarray  # (K,) pixels of the filled disc
    disc_c: np.ndarray  # (K, 2) binary centroid
    disc_minor_px: np.ndarray  # (K,) minor axis of the disc's image
    L: np.ndarray  # (K, 2, 2)
    uv: np.ndarray  # (K, 2) grey-level centroid of the disc
    n_marks: np.ndarray  # (K,)
    pts: np.ndarray  # (K, P, 2) mark centroids
    wpts: np.ndarray  # (K, P, 2) whitened offsets L^-1 (pts - disc_c) (units of R)
    r: np.ndarray  # (K, P) whitened radius (units of R)
    ang: np.ndarray  # (K, P) whitened angle [rad]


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


def polygon_stats(contours, lengths: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Area (n,), centroid (n, 2) and bounding box (n, 4: x, y, w, h) of
    each closed polygon (an OpenCV contour, (k, 1, 2) int; ``lengths``: the
    k of each, if known), in one pass over all of them (a frame has a few
    hundred; one ``cv2.moments`` call each cost ~1 ms a frame). Area and
    centroid by Green's theorem, as ``cv2.moments`` computes them for a
    contour (m00, m10 / m00, m01 / m00); a polygon of (nearly) zero area
    gets the mean of its vertices. The vertices are integers, so are the
    sums (in int64, exact), and the results do not depend on their order."""
    n = len(contours)
    if n == 0:
        return np.zeros(0), np.zeros((0, 2)), np.zeros((0, 4), int)
    if lengths is None:
        lengths = np.fromiter(map(len, contours), dtype=np.intp, count=n)
    start = np.zeros(n, dtype=np.intp)
    np.cumsum(lengths[:-1], out=start[1:])
    pts = np.concatenate(contours).reshape(-1, 2).astype(np.int64)
    nxt = np.arange(1, len(pts) + 1)
    nxt[start + lengths - 1] = start  # each polygon closes on its first vertex
    x, y = pts[:, 0], pts[:, 1]
    xn, yn = x[nxt], y[nxt]
    cross = x * yn - xn * y
    # twice the signed area, 6 m10 and 6 m01 (signed like it)
    a2, mx6, my6 = np.add.reduceat(np.column_stack([cross, (x + xn) * cross, (y + yn) * cross]), start, axis=0).T
    area = 0.5 * np.abs(a2)
    solid = area >= 0.5
    a2_safe = np.where(solid, a2, 1)
    mean = np.add.reduceat(pts, start, axis=0) / lengths[:, None]
    cents = np.where(solid[:, None], np.column_stack([mx6, my6]) / (3.0 * a2_safe[:, None]), mean)
    lo, hi = np.minimum.reduceat(pts, start, axis=0), np.maximum.reduceat(pts, start, axis=0)
    rects = np.column_stack([lo, hi - lo + 1])
    return area, cents, rects


def make_frame(grey: np.ndarray, bg: float, white: float, *, out: np.ndarray | None = None) -> Frame | None:
    """Segment at the grey level halfway between ``bg`` and ``white``. If
    that level cuts through a large noisy surface (e.g. grass that the gain
    has brought to mid-grey: speckle everywhere), try 65 % and 35 % of the
    way instead; None if every level gives clutter. ``out``: an array like
    ``grey`` to hold the binary image (the Frame's ``binary``)."""
    import cv2

    for fraction in (0.5, 0.65, 0.35):
        level = bg + fraction * (white - bg)
        _, binary = cv2.threshold(grey, level, 1, cv2.THRESH_BINARY, dst=out)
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
        lengths = np.fromiter(map(len, found), dtype=np.intp, count=len(found))
        kept = np.flatnonzero((hierarchy[0][:, 3] < 0) & (lengths >= 2))
        contours = [found[i] for i in kept.tolist()]
        lengths = lengths[kept]
    area, cents, rects = polygon_stats(contours, None if hierarchy is None else lengths)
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
    boxes = frame.rects[cand].tolist()
    return [(k, _kth(grey[v:v + hh, u:u + ww], 0.9)) for k, (u, v, ww, hh) in zip(cand.tolist(), boxes)]


#: Margin around a disc's box in its tile of :func:`measure_candidates` [px]:
#: more than the 5 px reach of its widest dilation, and the patch's origin
#: is that of the moments (their central moments round differently for
#: another origin).
_TILE_PAD = 6
#: Empty columns between the tiles: a disc at the image border has a
#: narrower margin, and its dilation must not reach the next tile.
_TILE_GAP = 6


def _kth_of_histograms(hist: np.ndarray, fraction: float) -> np.ndarray:
    """Per row of ``hist`` (n, 256), the histogram of some uint8 values, their
    ``fraction`` quantile (nearest rank, as :func:`_kth`): the first level
    whose cumulative count exceeds the rank. Returns (n,) floats
    (meaningless for an empty histogram)."""
    cum = np.cumsum(hist, axis=1)
    rank = (fraction * (cum[:, -1] - 1)).astype(np.intp)
    return np.count_nonzero(cum <= rank[:, None], axis=1).astype(float)


class Verdicts:
    """The first failed check of each of n items (candidates, hypotheses),
    for checks made one after another on all items at once: ``check``
    records a reason where its test fails for an item that passed all
    earlier ones, so that an item's reason is the one of the first check
    it fails, as if the checks ran item by item and stopped there."""

    def __init__(self, n: int) -> None:
        self.failed = np.full(n, -1)  # index into reasons, -1: passed so far
        self.reasons: list[str] = []

    def check(self, ok: np.ndarray, reason: str, at: np.ndarray | None = None) -> None:
        """Fail the items (``at``: their indices; all items if None) where
        ``ok`` is False."""
        if not ok.all():
            if at is None:
                self.failed[(self.failed < 0) & ~ok] = len(self.reasons)
            else:
                at = at[~ok]
                self.failed[at[self.failed[at] < 0]] = len(self.reasons)
        self.reasons.append(reason)

    @property
    def passing(self) -> np.ndarray:
        return self.failed < 0

    def reason(self, i: int) -> str | None:
        f = int(self.failed[i])
        return None if f < 0 else self.reasons[f]


@np.errstate(divide="ignore", invalid="ignore", over="ignore")
def measure_candidates(frame: Frame, discs, fg, cfg: DetectorConfig) -> tuple[Candidates, list]:
    """The local models of the markers whose centre discs are contours
    ``discs`` (K,) of the frame, with white levels ``fg`` (K,): each disc's
    moments and local affine map, the marks near it (whitened) and the
    disc's sub-pixel centre. Returns the :class:`Candidates` that pass and,
    per disc, None or the reason (str) for rejecting it; a disc whose
    binary centroid is within 1 px of an earlier one's (in the order given)
    is rejected as already examined.

    All candidates at once. Each disc's patch (its box and 6 px around it)
    becomes a tile of one canvas, the tiles side by side with empty
    columns between them (which count as other marks: never board, never
    disc), so that the filled discs are drawn, the dilations run and the
    masks are combined in a few calls for the whole frame. The moments (of
    the filled disc, and of its grey levels over the window) are sums of
    integers over each tile's columns, exact in floating point and hence
    equal to ``cv2.moments`` of the patch; the board levels are medians of
    per-tile histograms. The shape statistics and the whitened marks are
    computed for all discs together, and each check drops the candidates
    that fail it (:class:`Verdicts`; the values of the dropped ones may be
    nan or inf: floating-point warnings are off)."""
    import cv2

    grey = frame.grey
    H_img, W_img = grey.shape
    bg, level = frame.bg, frame.level
    discs = np.asarray(discs, dtype=np.intp)
    fg = np.asarray(fg, dtype=float)
    n = len(discs)
    if n == 0:
        return _no_candidates(), []
    verdicts = Verdicts(n)
    verdicts.check(~(fg - bg < cfg.min_contrast_dn), "low contrast")
    verdicts.check((bg + 0.25 * (fg - bg) < level) & (level < fg - 0.25 * (fg - bg)),
                   "threshold far from this marker's mid-grey")
    x, y, w, h = frame.rects[discs].T
    verdicts.check(~((x <= 0) | (y <= 0) | (x + w >= W_img) | (y + h >= H_img)), "disc touches the image border")

    # the canvas: tile t holds patch t, columns ox[t] .. ox[t] + pw[t], rows 0 .. ph[t]
    # (side by side: OpenCV's filters cost per row, so a wide canvas is cheaper)
    px0, py0 = np.maximum(x - _TILE_PAD, 0), np.maximum(y - _TILE_PAD, 0)
    ph = np.minimum(y + h + _TILE_PAD, H_img) - py0
    pw = np.minimum(x + w + _TILE_PAD, W_img) - px0
    ox = np.cumsum(pw + _TILE_GAP) - (pw + _TILE_GAP)
    shape = (int(ph.max()), int(ox[-1] + pw[-1] + _TILE_GAP))
    col_tile = np.repeat(np.arange(n), pw + _TILE_GAP)  # tile of each canvas column
    lx = np.arange(shape[1]) - ox[col_tile]  # column within the tile
    mask = np.zeros(shape, np.uint8)  # the filled discs
    shift = np.column_stack([ox - px0, -py0]).astype(np.int32)
    cv2.drawContours(mask, [frame.contours[k] + s for k, s in zip(discs.tolist(), shift)], -1, 1, thickness=cv2.FILLED)
    patch = np.zeros(shape, np.uint8)  # the grey patches
    binary = np.ones(shape, np.uint8)  # the segmented patches; 1 between them
    for t0, u0, v0, hh, ww in zip(ox.tolist(), px0.tolist(), py0.tolist(), ph.tolist(), pw.tolist()):
        patch[:hh, t0:t0 + ww] = grey[v0:v0 + hh, u0:u0 + ww]
        binary[:hh, t0:t0 + ww] = frame.binary[v0:v0 + hh, u0:u0 + ww]
    powers = np.vander(np.arange(shape[0], dtype=float), 3, increasing=True).T  # 1, y, y^2 (tile row y)

    # pixel moments of the filled discs: per column sums of 1, y, y^2 over
    # the disc, then per tile with the column's x
    s0, s1, s2 = powers @ mask.astype(float)
    m00, m01, m02, m10, m11, m20 = np.add.reduceat(
        np.column_stack([s0, s1, s2, lx * s0, lx * s1, lx * lx * s0]), ox, axis=0).T
    area = m00
    verdicts.check(~(area < cfg.min_disc_area_px), "disc too small")
    passing = verdicts.passing
    c_disc = np.column_stack([m10 / area + px0, m01 / area + py0])
    # central moments as cv2.moments computes them: mu20 = m20 - m10 x_c, ...
    x_c, y_c = m10 * (1.0 / m00), m01 * (1.0 / m00)
    s20, s11, s02 = (m20 - m10 * x_c) / area, (m11 - m10 * y_c) / area, (m02 - m01 * y_c) / area
    verdicts.check(~_seen_before(c_disc, passing), "disc already examined")
    det_s = s20 * s02 - s11 * s11
    verdicts.check(~(det_s <= 0.0), "degenerate disc")
    # a filled ellipse has area pi * sqrt(det(4 Sigma)); reject other shapes
    fill = area / (4.0 * np.pi * np.sqrt(det_s))
    verdicts.check((0.85 < fill) & (fill < 1.12), "disc is not an ellipse")
    passing = verdicts.passing
    half_tr = 0.5 * (s20 + s02)
    ev_min = half_tr - np.sqrt(np.maximum(half_tr * half_tr - det_s, 0.0))
    # L = (2 / r_d) Sigma^(1/2): marker units -> px, up to a reflection. For
    # a symmetric positive-definite 2x2 S: sqrt(S) = (S + sqrt(det S) I) / sqrt(tr S + 2 sqrt(det S))
    rd = np.sqrt(det_s)
    k = (2.0 / _CENTRE_RADIUS) / np.sqrt(s20 + s02 + 2.0 * rd)
    L = k[:, None, None] * _stack2x2(s20 + rd, s11, s11, s02 + rd)
    det_L = L[:, 0, 0] * L[:, 1, 1] - L[:, 0, 1] * L[:, 1, 0]
    Li = _stack2x2(L[:, 1, 1], -L[:, 0, 1], -L[:, 1, 0], L[:, 0, 0]) / det_L[:, None, None]

    # the other marks, whitened: radius in units of R (ring ~0.6, initial point
    # ~0.85), for the discs still in the running
    alive = np.flatnonzero(passing)
    cents = frame.cents
    wall = (cents[None, :, :] - c_disc[alive, None, :]) @ np.swapaxes(Li[alive], 1, 2)  # (K, n_comp, 2)
    rall = np.hypot(wall[..., 0], wall[..., 1])
    near = (rall > 0.35) & (rall < 1.15) & (frame.area[None, :] < 0.7 * frame.area[discs[alive]][:, None])
    near[np.arange(alive.size), discs[alive]] = False
    n_marks = np.zeros(n, np.intp)
    n_marks[alive] = np.count_nonzero(near, axis=1)
    verdicts.check(~(n_marks < 4), "too few marks near the disc")

    # sub-pixel centre: grey-level centroid over the disc dilated by 2 px
    # (other marks excluded), above the local board level (median of a ring
    # 3-5 px outside the disc)
    # (masks are 0/1, so "a and not b" is a > b)
    marks = binary > mask  # other marks
    grown5 = cv2.dilate(mask, _KERNEL5)
    window = grown5 > marks
    ring = cv2.dilate(grown5, _KERNEL7) > (grown5 | marks)  # (5 x 5 then 7 x 7: an 11 x 11 dilation)
    # the board's grey levels in each ring, as one histogram per tile
    key = col_tile.astype(np.uint16 if n <= 256 else np.int32) * 256 + patch  # tile and grey level
    hist = np.bincount(key[ring], minlength=256 * n).reshape(n, 256)
    verdicts.check(~(hist.sum(axis=1) < 8), "no board around the disc")
    bg_local = _kth_of_histograms(hist, 0.5)
    # grey-level moments over the window, per column then per tile (integers)
    weights = np.where(window, patch - bg_local[col_tile], 0.0)
    g0, g1 = powers[:2] @ weights
    gm00, gm01, gm10 = np.add.reduceat(np.column_stack([g0, g1, lx * g0]), ox, axis=0).T
    verdicts.check(gm00 > 0, "empty disc")
    passing = verdicts.passing
    uv = np.column_stack([gm10 / gm00 + px0, gm01 / gm00 + py0])

    # the marks near each disc that passed, packed to the front of its rows
    keep = np.flatnonzero(passing)
    near = near[np.searchsorted(alive, keep)]
    n_marks = n_marks[keep]
    K, P = len(keep), int(n_marks.max(initial=0))
    kk, jj = np.nonzero(near)
    slot = np.arange(kk.size) - np.repeat(np.cumsum(n_marks) - n_marks, n_marks)
    pts, wpts, r = np.zeros((K, P, 2)), np.zeros((K, P, 2)), np.zeros((K, P))
    rows = np.searchsorted(alive, keep)[kk]
    pts[kk, slot], wpts[kk, slot], r[kk, slot] = cents[jj], wall[rows, jj], rall[rows, jj]
    return Candidates(
        index=keep, fg=fg[keep], disc_area_px=area[keep], disc_c=c_disc[keep],
        disc_minor_px=4.0 * np.sqrt(ev_min[keep]), L=L[keep], uv=uv[keep], n_marks=n_marks, pts=pts, wpts=wpts, r=r,
        ang=np.arctan2(wpts[..., 1], wpts[..., 0]),
    ), [verdicts.reason(i) for i in range(n)]


def _seen_before(c: np.ndarray, examined: np.ndarray) -> np.ndarray:
    """Per disc, whether its centroid ``c`` (n, 2) is within 1 px (in u and
    in v) of an earlier examined disc's that was not itself seen before
    (``examined``: (n,) the discs that count)."""
    idx = np.flatnonzero(examined)
    d = np.abs(c[idx, None, :] - c[None, idx, :])
    close = np.tril((d[..., 0] < 1.0) & (d[..., 1] < 1.0), k=-1)  # [i, j]: disc j earlier than disc i
    seen = np.zeros(len(c), bool)
    if close.any():  # rare: in order, a disc counts only if it was not seen itself
        taken = np.zeros(len(idx), bool)
        for i in range(len(idx)):
            seen[idx[i]] = (close[i] & taken).any()
            taken[i] = not seen[idx[i]]
    return seen


def _stack2x2(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The matrices [[a, b], [c, d]] (K, 2, 2) of the entries (K,)."""
    return np.stack([np.stack([a, b], axis=-1), np.stack([c, d], axis=-1)], axis=-2)


def _no_candidates() -> Candidates:
    z = np.zeros(0)
    return Candidates(index=np.zeros(0, np.intp), fg=z, disc_area_px=z, disc_c=np.zeros((0, 2)), disc_minor_px=z,
                      L=np.zeros((0, 2, 2)), uv=np.zeros((0, 2)), n_marks=np.zeros(0, np.intp), pts=np.zeros((0, 0, 2)),
                      wpts=np.zeros((0, 0, 2)), r=np.zeros((0, 0)), ang=np.zeros((0, 0)))
