"""Marker detection, decoding and pose on real rendered images (pyrender,
EGL), checked against the exact pinhole projection of the true pose.

Frames: the ``paper`` target on the bench (camera fixed along body x,
aimed at the board centre; landsim.io.reproduce.bench_pose) and the
``landing`` target along the default approach (5 deg glide path, gimbal on
the target centre, auto-zoom), as in examples/landing_target_visibility.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from landsim.sensing import camera as cam
from landsim.sensing.camera import project_points
from landsim.sensing.render import Renderer
from landsim.sensing.views import approach_view
from landsim.io.reproduce import BenchCase, bench_pose
from landsim.target import load_target
from landsim.vision import attitude_from_camera
from landsim.vision import (
    Detection,
    DetectorConfig,
    PoseFailure,
    detect_markers,
    disc_ellipse_centres_px,
    measure_pose,
    solve_detections,
)
from landsim.vision.fast import CALIBRATED_NOISE, FastVision, marker_view

SENSOR = cam.SensorConfig()
W, H = SENSOR.width_px, SENSOR.height_px

# (lens mm, yaw, pitch, roll) on the bench
BENCH_POSES = [
    (25.0, 0.0, -25.0, 0.0),
    (12.0, 10.0, -40.0, 15.0),
    (16.0, -15.0, -30.0, -10.0),
    (35.0, 5.0, -15.0, 5.0),
    (25.0, -30.0, -55.0, -25.0),
]


@pytest.fixture(scope="module")
def paper():
    return load_target("paper")


@pytest.fixture(scope="module")
def landing():
    return load_target("landing")


@pytest.fixture(scope="module")
def paper_renderer(paper):
    with Renderer(target=paper, width_px=W, height_px=H, runway=None) as r:
        yield r


@pytest.fixture(scope="module")
def landing_renderer(landing):
    with Renderer(target=landing, width_px=W, height_px=H) as r:
        yield r


def _bench(paper, renderer, lens, yaw, pitch, roll):
    pose, intr, R_CA, _ = bench_pose(paper, BenchCase("test", lens, yaw, pitch, roll))
    return pose, intr, R_CA, renderer.render_pose(pose=pose, intrinsics=intr)


def _approach(landing, slant_m):
    """Aircraft on the 5 deg glide path at ``slant_m`` from the target centre,
    wings level, pitch -1 deg; gimbal on the target; auto-zoom focal length."""
    v = approach_view(landing, slant_m, sensor=SENSOR)
    return v.pose, v.intrinsics, v.R_CA, v.R_WA


def _truth(target, pose, intr):
    """{id: projected centre}, {id: image-ellipse centre of the disc} [px]."""
    R_CW = pose.R_CW
    ellipse, centre = disc_ellipse_centres_px(
        target=target, marker_ids=target.marker_ids, R_CW=R_CW, t_CW=-R_CW @ pose.p_W_m,
        f_px=intr.fx_px, principal_point=(intr.cx_px, intr.cy_px),
    )
    return dict(zip(target.marker_ids, centre)), dict(zip(target.marker_ids, ellipse))


def _decodable(target, pose, intr):
    return {
        m.marker_id for m in target.markers
        if marker_view(target, m.marker_id, pose=pose, intrinsics=intr).decodable
    }


def _assert_ids_correct(dets, target, pose, intr, tol_px=1.0):
    centre, ellipse = _truth(target, pose, intr)
    for d in dets:
        assert d.marker_id in target.marker_ids
        np.testing.assert_allclose(d.world_W_m, target.marker(d.marker_id).centre_W_m)
        # a wrong ID would put the claimed marker's true projection far away
        assert np.linalg.norm(d.uv_ellipse_px - ellipse[d.marker_id]) < tol_px, f"marker {d.marker_id}: wrong ID?"


def _rotation_error_deg(R_a, R_b) -> float:
    c = (np.trace(R_a @ R_b.T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


# ---------------------------------------------------------------- paper target


@pytest.mark.parametrize("lens, yaw, pitch, roll", BENCH_POSES)
def test_paper_target_ids_centres_and_attitude(paper, paper_renderer, lens, yaw, pitch, roll):
    pose, intr, R_CA, image = _bench(paper, paper_renderer, lens, yaw, pitch, roll)
    dets = detect_markers(image, paper)
    ids = [d.marker_id for d in dets]
    assert len(ids) == len(set(ids))
    # every marker that the visibility criterion calls decodable is found
    expected = _decodable(paper, pose, intr)
    assert len(expected) >= 12
    assert expected <= set(ids)
    centre, ellipse = _truth(paper, pose, intr)
    for d in dets:
        assert np.linalg.norm(d.uv_px - centre[d.marker_id]) < 1.0  # the brief's ID check
        assert np.linalg.norm(d.uv_ellipse_px - ellipse[d.marker_id]) < 0.1  # sub-pixel centre
        assert 0.0 < d.quality <= 1.0 and d.n_bit_errors == 0
    err = np.array([d.uv_ellipse_px - ellipse[d.marker_id] for d in dets])
    assert np.sqrt(np.mean(err**2)) < 0.04

    m = measure_pose(image, paper, (intr.cx_px, intr.cy_px))
    assert m is not None and m.n_markers == len(dets) and m.n_rejected == 0
    yaw_m, pitch_m, roll_m = np.degrees(attitude_from_camera(m.R_CW, R_CA))
    assert abs(yaw_m - yaw) < 0.1 and abs(pitch_m - pitch) < 0.1 and abs(roll_m - roll) < 0.1
    assert _rotation_error_deg(m.R_CW, pose.R_CW) < 0.02
    assert _rotation_error_deg(m.R_CW_rac, pose.R_CW) < 0.05
    assert abs(m.f_px / intr.fx_px - 1.0) < 2e-3
    # corrected centres are the projected marker centres
    for d in m.detections:
        assert np.linalg.norm(d.uv_px - centre[d.marker_id]) < 0.1
    assert m.reprojection_rms_px < 0.05
    assert m.cov.shape == (7, 7) and np.all(np.linalg.eigvalsh(m.cov) > 0)


def test_image_effects_never_give_a_wrong_id(paper, paper_renderer):
    """Noise, gain and motion blur lose markers but never mislabel one."""
    rng = np.random.default_rng(7)
    effects = [
        cam.ImageEffectsConfig(read_noise_std_dn=8.0),
        cam.ImageEffectsConfig(gain=0.45, read_noise_std_dn=4.0),
        cam.ImageEffectsConfig(gain=1.4, read_noise_std_dn=3.0),
        cam.ImageEffectsConfig(read_noise_std_dn=3.0, exposure_s=0.004),
        cam.ImageEffectsConfig(read_noise_std_dn=15.0, exposure_s=0.01),
    ]
    total = 0
    for k, eff in enumerate(effects):
        lens, yaw, pitch, roll = BENCH_POSES[k % len(BENCH_POSES)]
        pose, intr, _, image = _bench(paper, paper_renderer, lens, yaw, pitch, roll)
        rate = np.array([0.08, -0.06, 0.3])  # camera rate [rad/s]: a streak of a few px
        noisy = cam.apply_image_effects(image, config=eff, rng=rng, angular_rate_C_radps=rate, intrinsics=intr)
        for max_errors in (0, 1):
            dets = detect_markers(noisy, paper, config=DetectorConfig(max_errors=max_errors))
            _assert_ids_correct(dets, paper, pose, intr, tol_px=1.0)
            total += len(dets)
        if k < 3:  # moderate effects: most markers survive
            assert len(detect_markers(noisy, paper)) >= 15
    assert total > 100


def test_no_target_no_detections(paper, paper_renderer):
    # the camera looks at the grass beside the board
    pose, intr, _, _ = _bench(paper, paper_renderer, 25.0, 0.0, -30.0, 0.0)
    away = cam.CameraPose(R_WC=pose.R_WC, p_W_m=pose.p_W_m + np.array([0.0, 3.0, 0.0]))
    grass = paper_renderer.render_pose(pose=away, intrinsics=intr)
    rng = np.random.default_rng(3)
    images = [
        grass,
        cam.apply_image_effects(grass, config=cam.ImageEffectsConfig(read_noise_std_dn=20.0), rng=rng),
        rng.integers(0, 256, size=(H, W, 3), dtype=np.uint8),
        np.zeros((H, W, 3), np.uint8),
        np.full((H, W), 255, np.uint8),
    ]
    for image in images:
        assert detect_markers(image, paper) == []
        assert measure_pose(image, paper, (intr.cx_px, intr.cy_px)) is None
    with pytest.raises(PoseFailure) as info:
        measure_pose(grass, paper, (intr.cx_px, intr.cy_px), raise_on_failure=True)
    assert "0 markers" in info.value.reason and info.value.detections == ()


def test_mirrored_image_is_rejected(paper, paper_renderer):
    """A mirror image has the wrong handedness: no marker may decode."""
    _, _, _, image = _bench(paper, paper_renderer, 25.0, 0.0, -25.0, 0.0)
    assert detect_markers(np.ascontiguousarray(image[:, ::-1]), paper) == []


def test_markers_cut_by_the_border_are_dropped(paper, paper_renderer):
    pose, intr0, _, _ = _bench(paper, paper_renderer, 25.0, 0.0, -30.0, 0.0)
    # move the principal point so that the centres of the right-hand column
    # of markers (y = 320 mm) lie 6 px inside the right image edge
    uv0 = project_points(paper.marker_centres_W_m, pose=pose, intrinsics=intr0)
    right = np.isclose(paper.marker_centres_W_m[:, 1], 0.32)
    du = (W - 1 - 6.0) - uv0[right, 0].max()
    intr = cam.Intrinsics.from_focal_length(sensor=SENSOR, focal_mm=25.0, principal_offset_px=(du, 0.0))
    image = paper_renderer.render_pose(pose=pose, intrinsics=intr)
    dets = detect_markers(image, paper)
    _assert_ids_correct(dets, paper, pose, intr)
    cut = {m.marker_id for m, r in zip(paper.markers, right) if r}
    assert all(not marker_view(paper, i, pose=pose, intrinsics=intr).in_frame for i in cut)
    found = {d.marker_id for d in dets}
    assert not (found & cut)
    assert all(marker_view(paper, i, pose=pose, intrinsics=intr).in_frame for i in found)
    assert len(found) >= 12


# ---------------------------------------------------------------- landing target


@pytest.mark.parametrize("slant_m", [150.0, 80.0, 30.0])
def test_landing_target_on_the_approach(landing, landing_renderer, slant_m):
    pose, intr, R_CA, R_WA = _approach(landing, slant_m)
    image = landing_renderer.render_pose(pose=pose, intrinsics=intr)
    dets = detect_markers(image, landing)
    assert len(dets) >= 8
    assert _decodable(landing, pose, intr) <= {d.marker_id for d in dets}
    _assert_ids_correct(dets, landing, pose, intr, tol_px=0.2)
    m = measure_pose(image, landing, (intr.cx_px, intr.cy_px))
    assert m is not None and m.n_markers == len(dets)
    centre, ellipse = _truth(landing, pose, intr)
    # at 30 m the ellipse centres are > 2 px from the projected centres;
    # the correction brings them to the rendering's noise level
    if slant_m == 30.0:
        assert max(np.linalg.norm(ellipse[i] - centre[i]) for i in centre) > 2.0
    for d in m.detections:
        assert np.linalg.norm(d.uv_px - centre[d.marker_id]) < 0.15
    yaw, pitch, roll = np.degrees(attitude_from_camera(m.R_CW, R_CA))
    assert abs(yaw) < 0.1 and abs(pitch + 1.0) < 0.1 and abs(roll) < 0.1
    assert _rotation_error_deg(m.R_CW, pose.R_CW) < 0.01
    assert abs(m.f_px / intr.fx_px - 1.0) < 1e-3


def test_centre_correction_matters_at_short_range(landing, landing_renderer):
    pose, intr, _, _ = _approach(landing, 30.0)
    image = landing_renderer.render_pose(pose=pose, intrinsics=intr)
    dets = detect_markers(image, landing)
    pp = (intr.cx_px, intr.cy_px)
    corrected = solve_detections(dets, landing, pp)
    raw = solve_detections(dets, landing, pp, correct_centres=False)
    # uncorrected, the offsets are absorbed into a biased pose (the fit
    # itself stays good): 0.4 % in f, 0.2 m in position, 0.02 deg
    t_true = -pose.R_CW @ pose.p_W_m
    assert abs(raw.f_px / intr.fx_px - 1.0) > 5 * abs(corrected.f_px / intr.fx_px - 1.0)
    assert np.linalg.norm(raw.t_CW - t_true) > 0.1 > 5 * np.linalg.norm(corrected.t_CW - t_true)
    assert _rotation_error_deg(raw.R_CW, pose.R_CW) > 5 * _rotation_error_deg(corrected.R_CW, pose.R_CW)


# ---------------------------------------------------------------- fast mode


def test_fast_mode_matches_the_rendered_chain(paper, landing, paper_renderer, landing_renderer):
    rng = np.random.default_rng(11)
    frames = [(paper, paper_renderer, *_bench(paper, paper_renderer, *p)[:2]) for p in BENCH_POSES[:3]]
    frames += [(landing, landing_renderer, *_approach(landing, s)[:2]) for s in (140.0, 60.0, 30.0)]
    z = []
    for target, renderer, pose, intr in frames:
        rendered = {d.marker_id: d for d in detect_markers(renderer.render_pose(pose=pose, intrinsics=intr), target)}
        fast = FastVision(target).detect(pose=pose, intrinsics=intr, rng=rng)
        assert len(fast) >= 8
        # the fast mode keeps the markers that pass the plot's criterion;
        # the detector reads those and sometimes a few smaller ones
        assert {d.marker_id for d in fast} <= set(rendered)
        for d in fast:
            r = rendered[d.marker_id]
            sigma = float(CALIBRATED_NOISE.sigma_px(d.disc_minor_px))
            # both estimate the same ellipse centre, each with noise sigma
            z.append((d.uv_ellipse_px - r.uv_ellipse_px) / (np.sqrt(2.0) * sigma))
            assert abs(d.disc_minor_px - r.disc_minor_px) < 0.15 * d.disc_minor_px + 1.5
    z = np.array(z)
    assert np.abs(z).max() < 5.0
    assert 0.4 < np.sqrt(np.mean(z**2)) < 1.8


def test_fast_mode_determinism_and_pose(landing):
    pose, intr, _, _ = _approach(landing, 80.0)
    fv = FastVision(landing)
    a = fv.detect(pose=pose, intrinsics=intr, rng=np.random.default_rng(5))
    b = fv.detect(pose=pose, intrinsics=intr, rng=np.random.default_rng(5))
    assert [d.marker_id for d in a] == [d.marker_id for d in b] == list(range(21, 36))
    for da, db in zip(a, b):
        np.testing.assert_array_equal(da.uv_px, db.uv_px)
    m = solve_detections(a, landing, (intr.cx_px, intr.cy_px), pixel_sigma=0.02)
    assert m is not None and _rotation_error_deg(m.R_CW, pose.R_CW) < 0.01
    assert _rotation_error_deg(m.R_CW_rac, pose.R_CW) < 0.05 and m.f_px_rac > 0
    # without the closed-form pose (as in the loop): the same refined pose
    m2 = solve_detections(a, landing, (intr.cx_px, intr.cy_px), pixel_sigma=0.02, closed_form=False)
    assert m2.R_CW_rac is None and m2.t_CW_rac is None and m2.f_px_rac is None
    np.testing.assert_array_equal(m2.R_CW, m.R_CW)
    np.testing.assert_array_equal(m2.cov, m.cov)


def test_fast_mode_views_match_marker_view(paper, landing):
    """FastVision's all-markers-at-once visibility equals marker_view, marker
    by marker, on bench and approach poses (some markers off the frame)."""
    from landsim.vision.fast import _approach_frames, _bench_frames

    rng = np.random.default_rng(3)
    n_decodable = n_out = 0
    for target, frames in ((paper, _bench_frames(paper, rng, 15)), (landing, _approach_frames(landing, rng, 15))):
        fv = FastVision(target)
        for pose, intr in frames:
            views = fv.views(pose=pose, intrinsics=intr)
            assert list(views) == list(target.marker_ids)
            for i, v in views.items():
                w = marker_view(target, i, pose=pose, intrinsics=intr)
                assert (v.in_frame, v.decodable) == (w.in_frame, w.decodable)
                assert v.disc_minor_px == pytest.approx(w.disc_minor_px, rel=1e-12)
                assert v.dot_minor_px == pytest.approx(w.dot_minor_px, rel=1e-12)
                n_decodable += v.decodable
                n_out += not v.in_frame
    assert n_decodable > 200 and n_out > 10


def test_disc_ellipse_centre_formula(landing):
    """The conic centre equals the centroid of the densely projected disc outline."""
    import cv2

    pose, intr, _, _ = _approach(landing, 30.0)
    centre, ellipse = _truth(landing, pose, intr)
    r = landing.geometry.centre_radius
    for marker_id in (21, 28, 35):
        outline = project_points(landing.marker_ellipse_W_m(marker_id, radius=r, n_points=4000), pose=pose, intrinsics=intr)
        m = cv2.moments(outline.astype(np.float64).reshape(-1, 1, 2).astype(np.float32))
        poly = np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])
        assert np.linalg.norm(poly - ellipse[marker_id]) < 0.01
        assert np.linalg.norm(poly - centre[marker_id]) > 0.05  # not the projected centre


# ---------------------------------------------------------------- argument checks


def test_bad_arguments(paper):
    with pytest.raises(ValueError):
        detect_markers(np.zeros((10, 10, 3), np.float32), paper)
    with pytest.raises(ValueError):
        detect_markers(np.zeros((100, 100, 2), np.uint8), paper)
    with pytest.raises(ValueError):
        detect_markers(np.zeros((100, 100), np.uint8), "paper")
    with pytest.raises(ValueError):
        DetectorConfig(max_errors=2)
    with pytest.raises(ValueError):
        DetectorConfig(min_bit_margin=1.5)
    with pytest.raises(ValueError):
        Detection(marker_id=1, uv_px=[1.0], world_W_m=[0, 0, 0], quality=1.0, uv_ellipse_px=[1.0, 2.0])
    d = Detection(marker_id=1, uv_px=[1.0, 2.0], world_W_m=[0, 0, 0], quality=1.0, uv_ellipse_px=[1.0, 2.0])
    with pytest.raises(ValueError):
        d.uv_px[0] = 3.0  # read-only
    with pytest.raises(ValueError):
        solve_detections([d, d], paper, (0.0, 0.0))
    with pytest.raises(ValueError):
        solve_detections([d], paper, (0.0, 0.0), pixel_sigma=-1.0)
    assert solve_detections([d], paper, (0.0, 0.0)) is None
    with pytest.raises(ValueError):
        FastVision(paper, min_dot_px=0.0)
    with pytest.raises(ValueError):
        FastVision(paper).detect(pose=None, intrinsics=None, rng=np.random.default_rng())


def test_polygon_stats_match_opencv(paper, paper_renderer):
    """The vectorised contour statistics equal cv2.moments / boundingRect
    contour by contour, on the contours of a rendered frame."""
    import cv2

    from landsim.vision.segment import polygon_stats as _polygon_stats, to_grey as _to_grey

    _, _, _, image = _bench(paper, paper_renderer, *BENCH_POSES[0])
    _, binary = cv2.threshold(_to_grey(image), 128, 1, cv2.THRESH_BINARY)
    contours = cv2.findContours(binary, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)[0]
    contours = [c for c in contours if len(c) >= 2] + [np.array([[[5, 5]], [[9, 5]]], np.int32)]  # + a zero-area one
    assert len(contours) > 40
    area, cents, rects = _polygon_stats(contours)
    for c, a, xy, rect in zip(contours, area, cents, rects):
        m = cv2.moments(c)
        assert a == pytest.approx(m["m00"], abs=1e-9)
        want = (m["m10"] / m["m00"], m["m01"] / m["m00"]) if m["m00"] >= 0.5 else c.reshape(-1, 2).mean(axis=0)
        np.testing.assert_allclose(xy, want, atol=1e-9)
        assert tuple(rect) == cv2.boundingRect(c)


def test_fit_homography_exact_and_degenerate():
    from landsim.vision.decode import _RING, _START
    from landsim.vision.geometry import apply_h as _apply_h, fit_homography as _fit_homography

    H = np.array([[30.0, 2.0, 400.0], [1.0, 25.0, 300.0], [1e-3, 2e-3, 1.0]])
    src = np.vstack([[0.0, 0.0], _START, _RING[[0, 2, 5, 9]]])
    np.testing.assert_allclose(_fit_homography(src, _apply_h(H, src)), H, rtol=1e-9, atol=1e-12)
    # centre, initial point and bit 0 lie on one ray: with slot 7 (opposite) all are collinear
    line = np.vstack([[0.0, 0.0], _START, _RING[[0, 7]]])
    assert _fit_homography(line, _apply_h(H, line)) is None
    assert _fit_homography(src[:3], _apply_h(H, src[:3])) is None  # fewer than 4 points


def test_batched_homography_fits_equal_single_fits():
    """fit_homographies on a batch of point sets of different sizes (padding
    rows holding junk) gives, bit for bit, each set's fit_homography, and
    flags the degenerate sets that fit_homography refuses."""
    from landsim.vision.decode import _RING, _START
    from landsim.vision.geometry import apply_h, fit_homographies, fit_homography

    rng = np.random.default_rng(7)
    K, P = 12, 16
    n_points = rng.integers(4, P + 1, K)
    src, dst = rng.normal(size=(K, P, 2)) * 50.0, rng.normal(size=(K, P, 2)) * 50.0  # junk in the padding
    for k, n in enumerate(n_points):
        H = np.array([[30.0, 2.0, 400.0], [1.0, -28.0, 300.0], [1e-3, 2e-3, 1.0]]) + rng.normal(size=(3, 3)) * 0.5 * [
            [1, 1, 100], [1, 1, 100], [1e-3, 1e-3, 0]]
        pts = np.vstack([[0.0, 0.0], _START, _RING[rng.choice(14, n - 2, replace=False)]])
        if k == 3:  # centre, initial point and the slots 0 and 7 on one line: degenerate
            n_points[k] = n = 4
            pts = np.vstack([[0.0, 0.0], _START, _RING[[0, 7]]])
        src[k, :n], dst[k, :n] = pts, apply_h(H, pts) + rng.normal(size=(n, 2)) * 0.1
    for general_position in (False, True):
        H, ok = fit_homographies(src, dst, n_points, general_position=general_position)
        for k, n in enumerate(n_points):
            single = fit_homography(src[k, :n], dst[k, :n], general_position=general_position)
            assert ok[k] == (single is not None)
            if single is not None:
                assert np.array_equal(H[k], single)
    assert not fit_homographies(src, dst, n_points)[1][3]


def test_candidate_moments_equal_opencv_per_patch(paper, paper_renderer, landing, landing_renderer):
    """measure_candidates (all discs on one canvas, moments as integer sums,
    board levels from histograms) gives exactly the disc area, minor axis
    and sub-pixel centre of the computation patch by patch with cv2.moments
    and sorted grey levels, on rendered frames of both targets."""
    import cv2

    from landsim.vision.detection import DEFAULT_CONFIG
    from landsim.vision.segment import disc_candidates, grey_levels, make_frame, measure_candidates, to_grey

    pose, intr, _, _ = _approach(landing, 30.0)
    images = [_bench(paper, paper_renderer, *BENCH_POSES[1])[3],
              landing_renderer.render_pose(pose=pose, intrinsics=intr)]
    k5, k11 = np.ones((5, 5), np.uint8), np.ones((11, 11), np.uint8)
    for image in images:
        grey = to_grey(image)
        frame = make_frame(grey, *grey_levels(grey))
        cands = disc_candidates(frame, DEFAULT_CONFIG)
        models, _ = measure_candidates(frame, [k for k, _ in cands], [fg for _, fg in cands], DEFAULT_CONFIG)
        assert len(models.index) >= 10
        for i, j in enumerate(models.index.tolist()):
            disc = cands[j][0]
            x, y, w, h = frame.rects[disc].tolist()
            x0, y0 = max(x - 6, 0), max(y - 6, 0)
            x1, y1 = min(x + w + 6, grey.shape[1]), min(y + h + 6, grey.shape[0])
            mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
            cv2.drawContours(mask, (frame.contours[disc],), 0, 1, thickness=cv2.FILLED, offset=(-x0, -y0))
            m = cv2.moments(mask, binaryImage=True)
            s20, s11, s02 = m["mu20"] / m["m00"], m["mu11"] / m["m00"], m["mu02"] / m["m00"]
            half_tr, det_s = 0.5 * (s20 + s02), s20 * s02 - s11 * s11
            marks = frame.binary[y0:y1, x0:x1] > mask
            grown5 = cv2.dilate(mask, k5)
            ring = cv2.dilate(mask, k11) > (grown5 | marks)
            patch = grey[y0:y1, x0:x1]
            board = np.sort(patch[ring])
            bg = float(board[int(0.5 * (board.size - 1))])
            g = cv2.moments(np.where(grown5 > marks, patch.astype(np.float32) - np.float32(bg), np.float32(0.0)))
            assert models.disc_area_px[i] == m["m00"]
            assert models.disc_minor_px[i] == 4.0 * np.sqrt(half_tr - np.sqrt(max(half_tr * half_tr - det_s, 0.0)))
            assert tuple(models.uv[i]) == (g["m10"] / g["m00"] + x0, g["m01"] / g["m00"] + y0)


def test_decoding_does_not_depend_on_the_other_candidates(paper, paper_renderer):
    """Each candidate decoded alone gives, bit for bit, the reading it gets
    among all of a frame's candidates (the vectorised steps are per
    candidate and per hypothesis)."""
    from landsim.vision.decode import _Read, _read_codes
    from landsim.vision.detection import DEFAULT_CONFIG
    from landsim.vision.segment import disc_candidates, grey_levels, make_frame, measure_candidates, to_grey

    grey = to_grey(_bench(paper, paper_renderer, *BENCH_POSES[0])[3])
    frame = make_frame(grey, *grey_levels(grey))
    cands = disc_candidates(frame, DEFAULT_CONFIG)
    ids = frozenset(paper.marker_ids)
    models, _ = measure_candidates(frame, [k for k, _ in cands], [fg for _, fg in cands], DEFAULT_CONFIG)
    together = dict(zip(models.index.tolist(), _read_codes(frame, models, DEFAULT_CONFIG, ids)))
    assert sum(isinstance(r, _Read) for r in together.values()) >= 15
    for i, (k, fg) in enumerate(cands):
        one, _ = measure_candidates(frame, [k], [fg], DEFAULT_CONFIG)
        alone = _read_codes(frame, one, DEFAULT_CONFIG, ids)[0] if len(one.index) else None
        if isinstance(together.get(i), _Read):
            r = together[i]
            assert isinstance(alone, _Read)
            assert (alone.marker_id, alone.quality, alone.dot_minor_px, alone.disc_minor_px) == (
                r.marker_id, r.quality, r.dot_minor_px, r.disc_minor_px)
            assert np.array_equal(alone.uv, r.uv)
        else:
            assert not isinstance(alone, _Read)
