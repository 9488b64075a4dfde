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

**All candidates at once.** The steps above are written per candidate, but
run for all of a frame's candidates together: each initial-point
hypothesis (usually one per candidate) is a row of (M, P) arrays -- its
candidate's marks, padded to the most marks P of any -- and every step is
a few numpy operations on all rows (:func:`_read_codes`). The assignment
rounds refit the unsettled hypotheses in one batch
(:func:`~landsim.vision.geometry.fit_homographies`), all slot samples are
one ``cv2.remap``, and each check drops the rows that fail it, keeping
each hypothesis's first failure as its reason
(:class:`~landsim.vision.segment.Verdicts`). Nothing in a row depends on
another: a candidate decodes bit for bit as it would alone.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from landsim.target import Target, markers
from landsim.vision.detection import DEFAULT_CONFIG, Detection, DetectorConfig
from landsim.vision.geometry import adjugate3, apply_h, fit_homographies, min_singular_h
from landsim.vision.segment import (
    Candidates,
    Frame,
    Verdicts,
    disc_candidates,
    frame_buffer,
    grey_levels,
    make_frame,
    measure_candidates,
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

    if len(pts) == 0:
        return np.zeros(0)
    mx = np.ascontiguousarray(pts[:, 0], dtype=np.float32).reshape(1, -1)
    my = np.ascontiguousarray(pts[:, 1], dtype=np.float32).reshape(1, -1)
    return cv2.remap(grey, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)[0].astype(float)


@dataclass(slots=True)  # internal, one per decoded marker: not frozen (cheaper to build)
class _Read:
    marker_id: int
    uv: np.ndarray
    quality: float
    n_errors: int
    disc_minor_px: float
    dot_minor_px: float


def _start_hypotheses(c: Candidates) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Initial point hypotheses (candidate, start mark, bit-0 mark), each
    (M,), in candidate order: a mark with another (bit 0) on the segment
    from the centre to it. A neighbouring marker's mark can line up too, so
    every such pair is a hypothesis; exactly one per candidate may pass the
    checks."""
    P = c.r.shape[1]
    valid = np.arange(P) < c.n_marks[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = c.r[:, None, :] / c.r[:, :, None]  # [k, i, j] = r_j / r_i
        cos_dang = (c.wpts @ np.swapaxes(c.wpts, 1, 2)) / (c.r[:, :, None] * c.r[:, None, :])
    ok = (ratio > 0.55) & (ratio < 0.85) & (cos_dang > _COS_7DEG) & valid[:, :, None] & valid[:, None, :]
    return np.nonzero(ok)


def _initial_homographies(c: Candidates, hk, hi, hj, verdicts: Verdicts) -> np.ndarray:
    """The first homography marker -> image (M, 3, 3) of each hypothesis
    (candidate hk, start mark hi, bit-0 mark hj), from the disc's local
    affine map and the perspective along the ray to the initial point."""
    # Q: the reflection that turns marker +y (towards the initial point) onto
    # the whitened direction of the initial point: Q e2 = q, det Q = -1;
    # J0 = L Q (2x2, element-wise over the hypotheses)
    ang = c.ang[hk, hi].tolist()
    q0, q1 = np.array([math.cos(t) for t in ang]), np.array([math.sin(t) for t in ang])
    L = c.L[hk]
    l00, l01, l10, l11 = L[:, 0, 0], L[:, 0, 1], L[:, 1, 0], L[:, 1, 1]
    j00, j01 = -l00 * q1 + l01 * q0, l00 * q0 + l01 * q1
    j10, j11 = -l10 * q1 + l11 * q0, l10 * q0 + l11 * q1
    # perspective along the ray, t = a s / (1 + b s), from the image distances
    # of bit 0 (s = 0.60) and the initial point (s = 0.85)
    cx, cy = c.disc_c[hk, 0], c.disc_c[hk, 1]
    bit0, start = c.pts[hk, hj], c.pts[hk, hi]
    tD = np.array([math.hypot(u, v) for u, v in zip((bit0[:, 0] - cx).tolist(), (bit0[:, 1] - cy).tolist())])
    tB = np.array([math.hypot(u, v) for u, v in zip((start[:, 0] - cx).tolist(), (start[:, 1] - cy).tolist())])
    sD, sB = _GEOM.ring_radius, _GEOM.start_radius
    verdicts.check(~(tB <= tD), "initial point inside the ring")
    b = np.minimum(np.maximum((sB * tD - sD * tB) / (sB * sD * (tB - tD)), -0.8), 0.8)
    # scale J0 to the measured bit-0 distance
    k = tD * (1.0 + b * sD) / sD / np.array([math.hypot(u, v) for u, v in zip(j01.tolist(), j11.tolist())])
    # x = c + J0 m / (1 + b m_y): H = [[J0 + c v^T, c], [v^T, 1]], v = (0, b)
    H = np.zeros((len(hk), 3, 3))
    H[:, 0, 0], H[:, 0, 1], H[:, 0, 2] = k * j00, k * j01 + cx * b, cx
    H[:, 1, 0], H[:, 1, 1], H[:, 1, 2] = k * j10, k * j11 + cy * b, cy
    H[:, 2, 1], H[:, 2, 2] = b, 1.0
    return H


@dataclass(slots=True)
class _SlotFit:
    """Per hypothesis (M of them), the settled homography and, under it,
    each mark's marker coordinates ``m``, squared radius ``rad2``, nearest
    slot ``slot`` and its distance ``dist``, ``other``: the marks other
    than the initial point (and not padding), and ``sel``: those assigned
    to a slot."""

    H: np.ndarray  # (M, 3, 3)
    other: np.ndarray  # (M, P)
    m: np.ndarray  # (M, P, 2)
    rad2: np.ndarray  # (M, P)
    slot: np.ndarray  # (M, P)
    dist: np.ndarray  # (M, P)
    sel: np.ndarray  # (M, P)


def _fit_slots(c: Candidates, hk, hi, hj, H: np.ndarray, cfg: DetectorConfig, verdicts: Verdicts) -> _SlotFit:
    """Assign marks to the nearest ring slot (in marker coordinates, through
    the inverse homography), refit the homography from centre, initial
    point and assigned dots; repeat until the assignment settles. All
    hypotheses in the running step together: each round maps all their
    marks, assigns them and refits the unsettled ones in one batch
    (:func:`~landsim.vision.geometry.fit_homographies`)."""
    M, P = len(hk), c.pts.shape[1]
    pts = c.pts[hk]
    is_other = np.arange(P) < c.n_marks[hk][:, None]
    is_other[np.arange(M), hi] = False
    out = _SlotFit(H=H.copy(), other=is_other, m=np.zeros((M, P, 2)), rad2=np.zeros((M, P)),
                   slot=np.zeros((M, P), np.intp), dist=np.zeros((M, P)), sel=np.zeros((M, P), bool))
    tol = np.full(M, 0.12)
    previous = np.full((M, P), -2)  # no assignment yet
    todo = np.flatnonzero(verdicts.passing)  # hypotheses whose assignment has not settled
    for round_ in range(4):
        # points beyond the marker's vanishing line map to +-inf; their
        # distances come out nan or inf and fail the tolerance test below
        m = apply_h(adjugate3(out.H[todo]), pts[todo])
        # squared distances to the 14 slots: |m|^2 - 2 m.s + |s|^2 (|s| = ring radius)
        rad2 = (m * m).sum(axis=2)
        d2 = rad2[..., None] - 2.0 * (m @ _RING.T) + _GEOM.ring_radius**2
        slot = np.argmin(d2, axis=2)
        dist = np.sqrt(np.maximum(d2.min(axis=2), 0.0))  # (= d2 at slot, also when nan)
        sel = is_other[todo] & (dist < tol[todo, None])
        out.m[todo], out.rad2[todo], out.slot[todo], out.dist[todo], out.sel[todo] = m, rad2, slot, dist, sel
        key = np.where(sel, slot, -1)
        moving = ~(key == previous[todo]).all(axis=1)  # the others have settled
        # the checks, in order, on the unsettled ones: a slot shared by two marks
        # (a repeated value among each row's assigned slots, the others made unique)
        ranked = np.sort(np.where(sel, slot, -1 - np.arange(P)), axis=1)
        verdicts.check(~(ranked[:, 1:] == ranked[:, :-1]).any(axis=1)[moving], "two marks in one slot", at=todo[moving])
        rows = np.arange(len(todo))
        bit0 = sel[rows, hj[todo]] & (slot[rows, hj[todo]] == 0)
        verdicts.check(bit0[moving], "bit 0 not where expected", at=todo[moving])
        refit = moving
        if round_ == 0:
            # the initial model already fits (weak perspective): keep it
            refit = moving & ~(np.where(sel, dist, -np.inf).max(axis=1) < 0.5 * cfg.max_fit_residual)
        # centre, initial point, bit 0 and slot 7 lie on one line; with two
        # more marks off it the points are in general position
        n_sel = np.count_nonzero(sel, axis=1)
        on_line = np.count_nonzero(sel & ((slot == 0) | (slot == _OPPOSITE_SLOT)), axis=1)
        verdicts.check(~(n_sel - on_line < 2)[refit], "degenerate homography", at=todo[refit])
        refit &= verdicts.passing[todo]
        todo, sel, slot, key, n_sel = todo[refit], sel[refit], slot[refit], key[refit], n_sel[refit]
        if todo.size == 0:
            return out
        # the fit: centre, initial point, then the assigned marks in order
        src, dst = np.zeros((len(todo), P + 2, 2)), np.zeros((len(todo), P + 2, 2))
        src[:, 1] = _START
        dst[:, 0], dst[:, 1] = c.disc_c[hk[todo]], pts[todo, hi[todo]]
        kk, jj = np.nonzero(sel)
        at = 2 + np.arange(kk.size) - np.repeat(np.cumsum(n_sel) - n_sel, n_sel)
        src[kk, at], dst[kk, at] = _RING[slot[kk, jj]], pts[todo[kk], jj]
        H_new, ok = fit_homographies(src, dst, 2 + n_sel, general_position=True)
        verdicts.check(ok, "degenerate homography", at=todo)
        todo = todo[ok]
        out.H[todo], previous[todo], tol[todo] = H_new[ok], key[ok], 0.08
    verdicts.check(np.zeros(len(todo), bool), "slot assignment does not settle", at=todo)
    return out


@np.errstate(divide="ignore", invalid="ignore", over="ignore")
def _read_codes(frame: Frame, c: Candidates, cfg: DetectorConfig, valid_ids: frozenset) -> list:
    """Decode the candidates: for each row of ``c``, a _Read or the reason
    (str) for rejecting it. All candidates' hypotheses are examined
    together, one vectorised check after another (the module docstring
    lists them; :class:`~landsim.vision.segment.Verdicts` keeps each
    hypothesis's first failure). Values of failed hypotheses may be nan or
    inf along the way: floating-point warnings are off."""
    grey = frame.grey
    H_img, W_img = grey.shape
    hk, hi, hj = _start_hypotheses(c)
    if hk.size == 0:
        return ["no initial point"] * len(c.index)
    verdicts = Verdicts(len(hk))
    fit = _fit_slots(c, hk, hi, hj, _initial_homographies(c, hk, hi, hj, verdicts), cfg, verdicts)

    a = np.flatnonzero(verdicts.passing)  # the settled hypotheses
    sel, m, H = fit.sel[a], fit.m[a], fit.H[a]
    verdicts.check(~(np.where(sel, fit.dist[a], -np.inf).max(axis=1) > cfg.max_fit_residual), "dot off its slot", at=a)
    start_m = m[np.arange(len(a)), hi[a]].tolist()
    off = [math.hypot(u - _START[0], v - _START[1]) > cfg.max_fit_residual for u, v in start_m]
    verdicts.check(~np.array(off, bool), "initial point off its place", at=a)
    # no unexplained mark in the ring band or near the initial point (0.4 < r < 1)
    rad2 = fit.rad2[a]
    unexplained = (fit.other[a] & ~sel & (rad2 > 0.16) & (rad2 < 1.0)).any(axis=1)
    verdicts.check(~unexplained, "unexplained mark in the ring", at=a)
    # orientation: marker coordinates seen from above map with det < 0
    # d(image)/d(marker) at the centre: J_c = h[:2, :2] - h[:2, 2] h[2, :2] (h = H / H[2, 2])
    h00, h01, h02, h10, h11, h12, h20, h21, h22 = H.reshape(-1, 9).T
    h02, h12, h20, h21 = h02 / h22, h12 / h22, h20 / h22, h21 / h22
    det = ((h00 / h22 - h02 * h20) * (h11 / h22 - h12 * h21)
           - (h01 / h22 - h02 * h21) * (h10 / h22 - h12 * h20))
    verdicts.check(~(det >= 0.0), "mirrored marker", at=a)
    # the disc predicted by H must match the measured disc
    area_ratio = c.disc_area_px[hk[a]] / (-det * np.pi * _GEOM.centre_radius**2)
    verdicts.check((0.75 < area_ratio) & (area_ratio < 1.33), "disc inconsistent with the homography", at=a)
    # the whole marker inside the image (outer circle), the slot centres
    mapped = apply_h(H, _OUTLINE_AND_SLOTS)
    lo, hi_px = mapped[:, :16].min(axis=1), mapped[:, :16].max(axis=1)
    bpx = cfg.border_px
    inside = (lo[:, 0] >= bpx) & (lo[:, 1] >= bpx) & (hi_px[:, 0] <= W_img - 1 - bpx) & (hi_px[:, 1] <= H_img - 1 - bpx)
    verdicts.check(inside, "marker touches the image border", at=a)  # (NaN compares False: rejected too)
    ok = verdicts.passing[a]

    # read the bits at the slot centres
    a, H, slots_px = a[ok], H[ok], mapped[ok, 16:]
    level = frame.level
    samples = _sample(grey, slots_px.reshape(-1, 2)).reshape(len(a), markers.CODE_BITS)
    margins = np.abs(samples - level) / (c.fg[hk[a]] - frame.bg)[:, None]
    verdicts.check(~(margins.min(axis=1) < cfg.min_bit_margin), "ambiguous bit", at=a)
    word = (samples > level) @ _BIT_WEIGHTS  # sum(bit_k << k), bit 0 read first
    marked = np.where(fit.sel[a], _BIT_WEIGHTS[fit.slot[a]], 0).sum(axis=1)
    verdicts.check(word == marked, "bits disagree with the marks found", at=a)
    ok = verdicts.passing[a]
    a, H, margins, word = a[ok], H[ok], margins[ok], word[ok]
    match = [_identify(w, cfg.max_errors) for w in word.tolist()]
    verdicts.check(np.array([mt is not None for mt in match], bool), "not a codeword", at=a)
    verdicts.check(np.array([mt is None or mt.rotation == 0 for mt in match], bool),
                   "code rotation disagrees with the initial point", at=a)
    verdicts.check(np.array([mt is None or mt.marker_id in valid_ids for mt in match], bool),
                   "ID not on this target", at=a)
    ok = verdicts.passing[a]
    a, k = a[ok], hk[a[ok]]
    dot_minor = 2.0 * _GEOM.dot_radius * min_singular_h(H[ok], _SIZE_PROBES)
    quality = np.minimum(1.0, 2.0 * margins[ok].min(axis=1))
    match = [mt for mt, o in zip(match, ok) if o]
    reads = {
        i: _Read(marker_id=mt.marker_id, uv=_frozen(uv), quality=q, n_errors=mt.n_errors, disc_minor_px=dm_disc,
                 dot_minor_px=dm)
        for i, mt, uv, q, dm_disc, dm in zip(a.tolist(), match, c.uv[k], quality.tolist(), c.disc_minor_px[k].tolist(),
                                             dot_minor.tolist())
    }

    # per candidate: exactly one hypothesis may pass; if none does, the
    # first one's reason stands
    out: list = ["no initial point"] * len(c.index)
    got: dict = {}
    for i, k in enumerate(hk.tolist()):
        if k not in got:
            got[k] = []
            out[k] = verdicts.reason(i)
        if i in reads:
            got[k].append(reads[i])
    for k, passed in got.items():
        if passed:
            out[k] = passed[0] if len(passed) == 1 else "more than one consistent reading"
    return out


def _frozen(x: np.ndarray) -> np.ndarray:
    """A read-only copy (a Detection shares it between uv_px and uv_ellipse_px)."""
    x = x.copy()
    x.setflags(write=False)
    return x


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
    img = np.asarray(image)
    grey = to_grey(img, out=frame_buffer("grey", img.shape[:2]) if img.ndim == 3 else None)
    # One threshold halfway between the board's black and the marks' white
    # (the board is lit evenly): black = the 2nd percentile of the image,
    # white = its 99.95th (the top ~600 px of a 1292 x 964 frame: the marks
    # are the brightest thing in the scene and cover more than that whenever
    # enough of them are large enough to decode), both from every 4th pixel.
    bg, white = grey_levels(grey)
    if white - bg < config.min_contrast_dn:
        return []
    frame = make_frame(grey, bg, white, out=frame_buffer("binary", grey.shape))
    if frame is None:
        if rejections is not None:
            rejections.append((np.array([np.nan, np.nan]), "image too cluttered to segment"))
        return []
    candidates = disc_candidates(frame, config)
    if not candidates:
        return []
    centres = frame.cents

    discs = [k for k, _ in candidates]
    models, results = measure_candidates(frame, discs, [fg for _, fg in candidates], config)
    for i, res in zip(models.index.tolist(), _read_codes(frame, models, config, frozenset(target.marker_ids))):
        results[i] = res
    reads: list[_Read] = []
    for k, res in zip(discs, results):
        if isinstance(res, _Read):
            reads.append(res)
        elif rejections is not None:
            rejections.append((centres[k].copy(), res))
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
