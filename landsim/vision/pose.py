"""Pose from decoded markers: :func:`solve_detections` (refined pose, focal
length and covariance, the ellipse-centre correction, the outlier gate, the
closed-form pose of the paper) and :func:`measure_pose` (image in, pose out).

**Ellipse-centre correction.** A detection's centre is the centre of the
centre disc's image ellipse (:mod:`landsim.vision.segment`). That is *not*
the image of the marker centre: under perspective the ellipse centre is
displaced by about ``f r^2 sin(t) cos(t) / Z^2`` (DESIGN.md; r disc radius,
t tilt, Z depth), 0.05-0.15 px for the paper target on the bench but 2.7 px
for the stretched landing markers at 30 m and 4.2 px at 25 m.
:func:`solve_detections` corrects it iteratively: solve, compute each
disc's image-conic centre ``C = H^-T Q H^-1`` (``H = K [r1 r2 t]``, ``Q``
the disc's conic on the plane; :func:`landsim.vision.geometry.disc_ellipse_centres_px`)
minus the projected centre, subtract, solve again. After the correction the
centres match the projected marker centres to the level of the ellipse
centres themselves (0.02 px RMS at 25-150 m on the approach).

**Outlier gate.** The marker with the largest reprojection error ``|r|``
(the norm of its 2-D residual) is dropped while that exceeds
``max(outlier_px, 5 sigma)``, sigma being the per-coordinate noise: the
given ``pixel_sigma`` or, without it, the robust estimate
``median|r| / sqrt(2 ln 2)``. For isotropic Gaussian residuals of
per-coordinate sigma s, ``|r|`` is Rayleigh-distributed with median
``s sqrt(2 ln 2) = 1.1774 s`` (the 1-D rule ``1.4826 MAD`` does not apply to
norms).

Frames and units: pixels in OpenCV's convention (u right, v down, pixel
centres at integers); W the target/runway frame (metres, z_W = 0 is the
target plane); C the OpenCV camera frame; ``p_C = R_CW p_W + t_CW``.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from landsim import validate
from landsim.target import Target
from landsim.vision.decode import detect_markers
from landsim.vision.detection import (
    DEFAULT_CONFIG,
    Detection,
    DetectorConfig,
    PoseFailure,
    PoseMeasurement,
)
from landsim.vision.geometry import DiscConics, project_plane
from landsim.vision.solver import GATE_PROBABILITY, _check_initial, _rac, _refine

__all__ = ["solve_detections", "measure_pose"]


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
       largest reprojection error ``|r|`` (norm of its 2-D residual) is
       dropped if that exceeds ``max(outlier_px, 5 sigma)`` (sigma, per
       image coordinate: ``pixel_sigma``, or the robust residual scale
       ``median|r| / sqrt(2 ln 2)`` -- see the module docstring), and the
       pose solved again.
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
    pp = validate.vector(principal_point, 2, "principal_point")
    if pixel_sigma is not None:
        pixel_sigma = validate.positive(pixel_sigma, "pixel_sigma")
    if not isinstance(correction_iterations, (int, np.integer)) or correction_iterations < 1:
        raise ValueError(f"correction_iterations must be a positive integer, got {correction_iterations!r}")
    outlier_px = validate.positive(outlier_px, "outlier_px")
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
    # the inputs are checked here once; the solver's cores take them as they are

    @functools.cache  # made at the first correction (only then must the markers be the target's)
    def discs() -> DiscConics:
        xy = np.array([target.marker(i).centre_W_m[:2] for i in ids], dtype=float).reshape(-1, 2)
        return DiscConics.of(target, xy)

    def centre_offsets(R, t, f):
        ellipse, centre = discs().image_centres(R, t, f, pp)
        return ellipse - centre

    def rac(idx, uv):
        return _rac(world[idx], _finite(uv[idx]), pp)

    def solve(idx, uv, sigma=None, start=None):
        W, I = world[idx], _finite(uv[idx])
        R, t, f = _rac(W, I, pp) if start is None else _check_initial(start)
        return _refine(W, I, pp, sigma, R, t, f, gate_probability=GATE_PROBABILITY if sigma else None)

    try:
        while True:
            uv = measured - offset
            if correct_centres and n_rejected == 0 and not offset.any():
                # First pass: offsets from the closed-form RAC pose of the raw
                # ellipse centres. They come within ~1e-3 px of their final
                # values (~0.05 px at 30 m on the approach, where the rounds
                # below refine them), which saves a refined solve.
                R, t, f = rac(keep, uv)
                offset = centre_offsets(R, t, f)
                uv = measured - offset
                R, t, f, cov = solve(keep, uv, start=(R, t, f))
            else:
                R, t, f, cov = solve(keep, uv)
            if correct_centres:
                for _ in range(correction_iterations):
                    new_offset = centre_offsets(R, t, f)
                    if np.abs(new_offset - offset)[keep].max() < _OFFSET_SETTLED_PX:
                        break  # the pose would not change: done
                    offset = new_offset
                    uv = measured - offset
                    # the points moved by the offsets (< 1 px): start from the last pose
                    R, t, f, cov = solve(keep, uv, start=(R, t, f))
            # outliers: the worst marker, if clearly off
            proj = project_plane(world[keep], R, t, f, pp)
            err = np.linalg.norm(proj - uv[keep], axis=1)
            scale = pixel_sigma if pixel_sigma is not None else _robust_sigma_px(err)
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
        R_rac, t_rac, f_rac = rac(keep, uv) if closed_form else (None, None, None)
    except ValueError as exc:
        return _fail(f"solver refused: {exc}", dets, raise_on_failure)
    proj = project_plane(world[keep], R, t, f, pp)
    rms = float(np.sqrt(np.mean((proj - uv[keep]) ** 2)))
    used = tuple(dets[i].with_uv(uv[i]) for i in sorted(keep, key=lambda i: dets[i].marker_id))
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


#: Median of the norm of an isotropic 2-D Gaussian residual, in units of its
#: per-coordinate sigma: the Rayleigh distribution's median sqrt(2 ln 2).
_RAYLEIGH_MEDIAN = math.sqrt(2.0 * math.log(2.0))  # 1.1774


def _finite(image_uv: np.ndarray) -> np.ndarray:
    """``image_uv`` if all finite (a corrected centre can be inf at a
    degenerate pose), else the solver's ValueError."""
    if not np.isfinite(image_uv).all():
        raise ValueError("image_uv contains NaN or inf")
    return image_uv


def _robust_sigma_px(err: np.ndarray) -> float:
    """Robust per-coordinate noise [px] from the norms ``err`` (N,) of 2-D
    residuals: ``median|r| / sqrt(2 ln 2)``, consistent for isotropic
    Gaussian residuals (|r| Rayleigh). In scalar arithmetic (``np.median``
    costs ~30 us of overhead on a short array)."""
    v = sorted(err.tolist())
    n = len(v)
    return 0.5 * (v[(n - 1) // 2] + v[n // 2]) / _RAYLEIGH_MEDIAN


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
