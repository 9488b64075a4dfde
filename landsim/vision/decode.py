"""Reading the ring code of the candidate markers, and
:func:`detect_markers`: image in, decoded and validated markers out.

The image side (segmentation, disc candidates, their local model and
sub-pixel centre) is :mod:`landsim.vision.segment`; the homography fit is
:mod:`landsim.vision.geometry`. Per candidate:

1. **Initial point, start of the code.** In the disc-whitened frame
   ``L^-1 (p - c)`` the marks lie near a circle. The initial point is the one
   component that has another (bit 0's dot, always set) on the segment from
   the centre to it, at about 0.6/0.85 of its distance: centre, bit 0 and
   initial point are collinear in any perspective view (collinearity is
   projective), and no other pair of marks is (the ring dots all lie on one
   circle). Its direction fixes the reflection ``Q`` of the local affine map
   ``J0 = L Q``; the distances of bit 0 and the initial point along the ray
   fix the perspective along it (the 1-D projective map
   ``t = a s / (1 + b s)``, Hartley & Zisserman 2003, sec. 2.5), which gives
   a first homography marker -> image.
2. **Homography and bits.** Components are assigned to the nearest of the 14
   ring slots (in marker coordinates, through the inverse homography); the
   homography (linear least squares with h33 = 1 on normalised image
   points, as in Hartley & Zisserman's normalised DLT, alg. 4.2) is refitted
   from centre, initial point and assigned dots, and assignment and fit are
   repeated until they agree. The bits are read by sampling the image at the
   14 slot centres mapped by the final homography (bilinear), against the
   segmentation threshold.
3. **Validation** (never pass on a wrong ID; any failure drops the marker):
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

Every decoded marker that passes the visibility criterion of
:mod:`landsim.vision.fast` (ring dots >= 3 px, whole marker in frame) was
found in 80 rendered test frames; markers with dots down to ~2 px often
decode too.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from landsim.target import Target, markers
from landsim.vision.detection import DEFAULT_CONFIG, Detection, DetectorConfig
from landsim.vision.geometry import adjugate3, apply_h, fit_homography, min_singular_h
from landsim.vision.segment import (
    Candidate,
    Frame,
    disc_candidates,
    grey_levels,
    make_frame,
    measure_candidate,
    to_grey,
)

__all__ = ["detect_markers"]


# the marker layout, in marker units (radius R = 1)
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


@functools.lru_cache(maxsize=4096)
def _identify(word: int, max_errors: int):
    """:func:`landsim.target.markers.identify` over all rotations, memoised."""
    return markers.identify(word, max_errors=max_errors, any_rotation=True)


def _sample(grey: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Grey values (N,) at sub-pixel points (N, 2) (u, v), bilinear between
    pixel centres (``cv2.remap``, rounded to whole DN); points outside the
    image read 0."""
    import cv2

    mx = np.ascontiguousarray(pts[:, 0], dtype=np.float32).reshape(1, -1)
    my = np.ascontiguousarray(pts[:, 1], dtype=np.float32).reshape(1, -1)
    return cv2.remap(grey, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)[0].astype(float)


@dataclass(slots=True)  # internal, one per candidate: not frozen (cheaper to build)
class _Read:
    marker_id: int
    uv: np.ndarray
    quality: float
    n_errors: int
    disc_minor_px: float
    dot_minor_px: float


def _decode_candidate(frame: Frame, disc: int, fg: float, cfg: DetectorConfig, valid_ids: frozenset, taken: list):
    """Decode the marker whose centre disc is contour ``disc`` of the frame,
    with white level ``fg``. ``taken``: binary centroids of the discs
    examined so far (this disc's is appended). Returns a _Read or the reason
    (str) for rejecting it."""
    local = measure_candidate(frame, disc, fg, cfg, taken)
    if isinstance(local, str):
        return local
    grey, wpts, r = frame.grey, local.wpts, local.r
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


def _try_start(grey: np.ndarray, loc: Candidate, i_start: int, i_bit0: int, cfg: DetectorConfig, valid_ids: frozenset):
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
            m_all = apply_h(adjugate3(H), pts)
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
            H_new = fit_homography(np.vstack([_ORIGIN_START, _RING[slots]]), np.vstack([c, pts[i_start], pts[sel]]),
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
    mapped = apply_h(H, _OUTLINE_AND_SLOTS)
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
    dot_minor = 2.0 * _GEOM.dot_radius * min_singular_h(H, _SIZE_PROBES)
    return _Read(
        marker_id=match.marker_id,
        uv=loc.uv,
        quality=float(min(1.0, 2.0 * margins.min())),
        n_errors=match.n_errors,
        disc_minor_px=float(loc.disc_minor_px),
        dot_minor_px=dot_minor,
    )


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
        corrected to the projected marker centre
        (:func:`landsim.vision.pose.solve_detections`).
    """

    if not isinstance(target, Target):
        raise ValueError(f"target must be a landsim.target.Target, got {type(target).__name__}")
    if not isinstance(config, DetectorConfig):
        raise ValueError(f"config must be a DetectorConfig, got {type(config).__name__}")
    grey = to_grey(image)
    # One threshold halfway between the board's black and the marks' white
    # (the board is lit evenly): black = the 2nd percentile of the image,
    # white = its 99.95th (the top ~600 px of a 1292 x 964 frame: the marks
    # are the brightest thing in the scene and cover more than that whenever
    # enough of them are large enough to decode), both from every 4th pixel.
    bg, white = grey_levels(grey)
    if white - bg < config.min_contrast_dn:
        return []
    frame = make_frame(grey, bg, white)
    if frame is None:
        if rejections is not None:
            rejections.append((np.array([np.nan, np.nan]), "image too cluttered to segment"))
        return []
    candidates = disc_candidates(frame, config)
    if not candidates:
        return []
    centres = frame.cents

    valid_ids = frozenset(target.marker_ids)
    reads: list[_Read] = []
    taken: list[np.ndarray] = []
    for k, fg in candidates:
        read = _decode_candidate(frame, k, fg, config, valid_ids, taken)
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
