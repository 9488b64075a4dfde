"""Image formation chain (landsim.sensing.imaging): each source against its
formula, on synthetic images where the maths is checked and on real
pyrender renders (EGL) where an image of the target is needed."""

from __future__ import annotations

import dataclasses
import itertools
import math

import cv2
import numpy as np
import pytest

from landsim.sensing import camera as cam
from landsim.sensing import imaging as im
from landsim.sensing.render import Renderer
from landsim.sensing.views import approach_view
from landsim.target import load_target

W, H = 640, 480
SENSOR = cam.sensor_preset("640x480")
K_SYN = np.array([[800.0, 0.0, (W - 1) / 2.0], [0.0, 800.0, (H - 1) / 2.0], [0.0, 0.0, 1.0]])
ZERO3 = np.zeros(3)
DIST = (-0.25, 0.08, 1e-3, -1.5e-3, -0.01)
IDEAL = im.IMAGING_IDEAL
replace = dataclasses.replace


def _srgb_to_linear(img8: np.ndarray) -> np.ndarray:
    c = np.asarray(img8, dtype=float) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _linear_to_srgb8(linear: np.ndarray) -> np.ndarray:
    x = np.clip(linear, 0.0, 1.0)
    c = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1.0 / 2.4) - 0.055)
    return np.round(255.0 * c).astype(np.uint8)


def _grey_rgb(linear: np.ndarray) -> np.ndarray:
    """(H, W) linear image -> (H, W, 3) uint8 sRGB, the same in each channel."""
    return np.repeat(_linear_to_srgb8(linear)[..., None], 3, axis=2)


def _blobs(centres_px, sigma_px: float, *, amplitude: float = 1.0) -> np.ndarray:
    """(H, W) linear image of Gaussian blobs on black."""
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    img = np.zeros((H, W))
    for cu, cv in centres_px:
        img += amplitude * np.exp(-((u - cu) ** 2 + (v - cv) ** 2) / (2.0 * sigma_px**2))
    return np.clip(img, 0.0, 1.0)


def _moments(linear: np.ndarray, centre, radius: float):
    """Intensity centroid (2,) and covariance (2, 2) in a disc around ``centre``."""
    u, v = np.meshgrid(np.arange(linear.shape[1]), np.arange(linear.shape[0]))
    mask = (u - centre[0]) ** 2 + (v - centre[1]) ** 2 <= radius**2
    w = linear * mask
    s = w.sum()
    mu = np.array([(w * u).sum(), (w * v).sum()]) / s
    du, dv = u - mu[0], v - mu[1]
    cov = np.array([[(w * du * du).sum(), (w * du * dv).sum()], [(w * du * dv).sum(), (w * dv * dv).sum()]]) / s
    return mu, cov


def _apply(config, rgb, *, depth_m=None, K=K_SYN, dist=None, rate=ZERO3, vel=ZERO3, chain_seed=1, frame_seed=2):
    chain = im.ImageChain(config, width_px=rgb.shape[1], height_px=rgb.shape[0], rng=np.random.default_rng(chain_seed))
    return chain.apply(rgb, depth_m=depth_m, K=K, dist=dist, rate_C_radps=rate, vel_C_mps=vel,
                       rng=np.random.default_rng(frame_seed))


# ------------------------------------------------------------------ renders


@pytest.fixture(scope="module")
def landing():
    return load_target("landing")


@pytest.fixture(scope="module")
def approach(landing):
    """(rgb, depth_m, K) of the landing target from the 100 m approach, 640 x 480."""
    view = approach_view(landing, 100.0, sensor=SENSOR)
    with Renderer(target=landing, width_px=W, height_px=H) as r:
        rgb, depth_m = r.render_pose(pose=view.pose, intrinsics=view.intrinsics, return_depth=True)
        plain = r.render_pose(pose=view.pose, intrinsics=view.intrinsics)
    return rgb, depth_m, view.intrinsics.K, view, plain


@pytest.fixture(scope="module")
def wide(landing):
    """The same approach at 8 mm: the horizon and sky are in view."""
    view = approach_view(landing, 100.0, sensor=SENSOR)
    intr = cam.Intrinsics.from_focal_length(sensor=SENSOR, focal_mm=8.0)
    with Renderer(target=landing, width_px=W, height_px=H) as r:
        rgb, depth_m = r.render_pose(pose=view.pose, intrinsics=intr, return_depth=True)
    return rgb, depth_m, intr.K


def test_render_depth_leaves_rgb_unchanged_and_is_z_depth(approach, wide):
    rgb, depth_m, K, view, plain = approach
    assert np.array_equal(rgb, plain)  # the default RGB path is bit-identical
    assert depth_m.shape == (H, W) and depth_m.dtype == np.float32
    # z_C of the ground (z_W = 0 within 2 cm) along pixel rays; llvmpipe's depth
    # interpolation is good to ~0.1-0.3 % (measured: a 0.37 px shift on the board)
    for u, v in ((320, 240), (100, 400), (550, 300), (320, 50)):
        ray_W = view.pose.R_WC @ np.linalg.solve(K, [u, v, 1.0])  # z_C = 1
        z_C = -view.pose.p_W_m[2] / ray_W[2]
        assert depth_m[v, u] == pytest.approx(z_C, rel=4e-3)
    assert depth_m.min() > 0.0  # no sky in the 32 mm view
    _, wide_depth, _ = wide
    assert np.all(wide_depth[:5] == 0.0) and np.all(wide_depth[-5:] > 0.0)  # sky above, ground below


# ----------------------------------------------------------- switches off


def test_all_off_is_the_identity(approach):
    rgb, depth_m, K, _, _ = approach
    frame = _apply(IDEAL, rgb, depth_m=depth_m, K=K, dist=DIST, rate=np.array([0.3, -0.2, 0.5]), vel=np.array([1.0, 2.0, 25.0]))
    assert frame.image is rgb and np.array_equal(frame.image, rgb)
    assert frame.raw_dn is None


MOTION = {"rate": np.array([0.4, -0.8, 0.6]), "vel": np.array([0.5, 1.0, 25.0])}
#: (source, on, off with every parameter of the source changed but its switch off)
SWITCHES = [
    ("haze", replace(IDEAL, haze_visibility_km=2.0),
     replace(IDEAL, haze_visibility_km=math.inf, airlight_rgb=(10, 250, 30))),
    ("haze V = 0", replace(IDEAL, haze_visibility_km=2.0), replace(IDEAL, haze_visibility_km=0.0)),
    ("lighting", replace(IDEAL, lighting_field=True),
     replace(IDEAL, illumination_gradient=0.9, cloud_shadow_cover=0.9, cloud_scale_px=20.0, diffuse_fraction=0.0)),
    ("defocus", replace(IDEAL, defocus_sigma_px=1.0), replace(IDEAL, defocus_sigma_px=0.0)),
    ("motion blur", replace(IDEAL, motion_blur=True, exposure_s=0.02),
     replace(IDEAL, motion_blur=False, exposure_s=0.02, motion_blur_max_samples=64)),
    ("rolling shutter", replace(IDEAL, rolling_shutter_line_s=50e-6), replace(IDEAL, rolling_shutter_line_s=0.0, exposure_s=0.02)),
    ("distortion", replace(IDEAL, distortion=True), replace(IDEAL, distortion=False)),
    ("sensor", replace(IDEAL, sensor_model=True),
     replace(IDEAL, read_noise_e=50.0, prnu_std=0.2, dsnu_std_e=30.0, adc_bits=8, tone_curve="linear", gain=4.0,
             colour_filter="mono", quantum_efficiency=0.1, full_well_e=100.0)),
    ("compression", replace(IDEAL, compression="jpeg"), replace(IDEAL, compression="none", compression_quality=1)),
]


@pytest.mark.parametrize("source, on, off", SWITCHES, ids=[s[0] for s in SWITCHES])
def test_each_source_switched_off_leaves_the_image_identical(approach, source, on, off):
    rgb, depth_m, K, _, _ = approach
    kw = dict(depth_m=depth_m, K=K, dist=DIST, **MOTION)
    assert np.array_equal(_apply(off, rgb, **kw).image, rgb)
    changed = _apply(on, rgb, **kw).image
    assert changed.shape == rgb.shape and changed.dtype == np.uint8
    assert np.abs(changed.astype(int) - rgb).mean() > 0.05  # and on, it does change the image


def test_auto_exposure_alone_changes_no_pixel_but_sets_the_exposure(approach):
    rgb, depth_m, K, _, _ = approach
    cfg = replace(IDEAL, auto_exposure=True, ae_target_level=0.3)
    frame = _apply(cfg, rgb, depth_m=depth_m, K=K)
    assert frame.image is rgb
    assert frame.exposure_s != cfg.exposure_s and frame.mean_level == pytest.approx(cfg.ae_target_level, rel=1e-6)
    # switched off, the exposure and gain are the fixed ones
    fixed = _apply(replace(cfg, auto_exposure=False, sensor_model=True, exposure_s=2e-4, gain=1.5), rgb)
    assert (fixed.exposure_s, fixed.gain) == (2e-4, 1.5)


# --------------------------------------------------------------- distortion


def test_distort_points_is_opencvs_projection():
    rng = np.random.default_rng(0)
    uv = rng.uniform([0, 0], [W - 1, H - 1], size=(200, 2))
    K = K_SYN.copy()
    K[0, 2] += 4.0
    K[1, 1] = 790.0
    ours = im.distort_points(uv, K, DIST)
    rays = np.column_stack([(uv[:, 0] - K[0, 2]) / K[0, 0], (uv[:, 1] - K[1, 2]) / K[1, 1], np.ones(len(uv))])
    theirs, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, np.array(DIST))
    np.testing.assert_allclose(ours, theirs.reshape(-1, 2), atol=1e-8)
    assert np.abs(ours - uv).max() > 10.0  # the coefficients do distort
    # four coefficients mean k3 = 0
    np.testing.assert_allclose(im.distort_points(uv, K, DIST[:4]), im.distort_points(uv, K, (*DIST[:4], 0.0)))


def test_undistort_points_inverts_distort_points():
    rng = np.random.default_rng(1)
    uv = rng.uniform([-20, -20], [W + 19, H + 19], size=(2000, 2))
    back = im.undistort_points(im.distort_points(uv, K_SYN, DIST), K_SYN, DIST)
    assert np.abs(back - uv).max() < 1e-3
    forward = im.distort_points(im.undistort_points(uv, K_SYN, DIST), K_SYN, DIST)
    assert np.abs(forward - uv).max() < 1e-3
    # beyond the model's fold there is no inverse: NaN, not a wrong answer
    assert np.all(np.isnan(im.undistort_points([[5000.0, 4000.0]], K_SYN, (-0.5, 0.0, 0.0, 0.0, 0.0))))


def test_sensor_maps_are_exact_to_a_few_thousandths_of_a_pixel(approach):
    """The sampling maps, interpolated from their grid of nodes, against the
    exact formula at every site of a Bayer lattice: distortion, and the
    rolling-shutter shift of the flow of a rotating and moving camera over
    the rendered ground (depth from the render)."""
    _, depth_m, K, _, _ = approach
    cfg = replace(im.IMAGING_REALISTIC, rolling_shutter_line_s=50e-6)
    chain = im.ImageChain(cfg, width_px=W, height_px=H, rng=np.random.default_rng(0))
    inv_depth = np.where(depth_m > 0, 1.0 / np.maximum(depth_m, 1e-9), 0.0).astype(np.float32)
    w_C, v_C = np.array([0.3, -0.4, 0.5]), np.array([1.0, 2.0, 25.0])
    sites = (1, 0, 2)
    dist = (-0.2, 0.05, 1e-3, -1e-3, 0.0)
    for w, v in ((None, v_C), (w_C, v_C)):
        maps, _, _ = chain._sensor_maps([sites], K=K, dist=dist, depth=depth_m, w_C=w, v_C=v, exposure_s=1e-4)
        node, m0, _ = maps[sites]
        m = im._upsample(node, m0)
        u, vv = np.meshgrid(np.arange(0, W, 2), np.arange(1, H, 2))
        q = im.undistort_points(np.column_stack([u.ravel(), vv.ravel()]).astype(float), K, dist)
        if w is not None:  # q - F(q) t_row, F from the flow formula with 1/Z of the render at q
            x, y = (q[:, 0] - K[0, 2]) / K[0, 0], (q[:, 1] - K[1, 2]) / K[1, 1]
            iz = cv2.remap(inv_depth, q[:, 0].astype(np.float32).reshape(u.shape), q[:, 1].astype(np.float32).reshape(u.shape),
                           cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).ravel()
            u_dot = K[0, 0] * ((x * v[2] - v[0]) * iz + x * y * w[0] - (1 + x * x) * w[1] + y * w[2])
            v_dot = K[1, 1] * ((y * v[2] - v[1]) * iz + (1 + y * y) * w[0] - x * y * w[1] - x * w[2])
            t_row = chain.row_time_offset_s(vv.ravel())
            q = q - np.column_stack([u_dot, v_dot]) * t_row[:, None]
            assert np.abs(np.column_stack([u_dot, v_dot]) * t_row[:, None]).max() > 5.0  # the shift is large
        err = np.hypot(*(m.reshape(-1, 2) - q).T)
        assert err.max() < 0.01 and np.median(err) < 0.003


def test_distortion_remap_moves_a_point_by_the_brown_conrady_model():
    """Gaussian blobs at known pinhole positions: after the remap each
    centroid is at distort_points of its position (within 0.05 px)."""
    grid = [(u, v) for u in np.linspace(60, W - 61, 6) for v in np.linspace(50, H - 51, 5)]
    rgb = _grey_rgb(_blobs(grid, 1.5))
    frame = _apply(replace(IDEAL, distortion=True), rgb, dist=DIST)
    out = _srgb_to_linear(frame.image[..., 1])
    expected = im.distort_points(np.array(grid), K_SYN, DIST)
    moved = np.hypot(*(expected - np.array(grid)).T)
    assert moved.max() > 10.0  # the corners move by > 10 px
    errors = [np.hypot(*(_moments(out, e, 7.0)[0] - e)) for e in expected]
    assert max(errors) < 0.05


# ----------------------------------------------------------- fixed patterns


def test_fixed_patterns_are_fixed_per_seed():
    def chain(seed):  # (the realistic profile is a clear day: the shadows switched on here)
        return im.ImageChain(replace(im.IMAGING_REALISTIC, cloud_shadow_cover=0.3), width_px=W, height_px=H,
                             rng=np.random.default_rng(seed))

    a, b, c = chain(5), chain(5), chain(6)
    for name in ("prnu", "dsnu_e"):
        assert all(np.array_equal(x, y) for x, y in zip(getattr(a, name), getattr(b, name)))
        assert not any(np.array_equal(x, y) for x, y in zip(getattr(a, name), getattr(c, name)))
    assert np.array_equal(a.lighting, b.lighting) and not np.array_equal(a.lighting, c.lighting)
    cfg = replace(im.IMAGING_REALISTIC, cloud_shadow_cover=0.3)
    assert np.std(a.prnu[0]) == pytest.approx(cfg.prnu_std, rel=0.02)
    assert np.std(a.dsnu_e[0]) == pytest.approx(cfg.dsnu_std_e, rel=0.02)
    # switching the lighting field off does not change the sensor's patterns
    d = im.ImageChain(replace(cfg, lighting_field=False), width_px=W, height_px=H, rng=np.random.default_rng(5))
    assert np.array_equal(a.prnu[0], d.prnu[0]) and d.lighting is None
    # the lighting field: the chosen share in shadow, the diffuse light there
    shadow = a.lighting < 0.5 * (1.0 + cfg.diffuse_fraction)
    assert shadow.mean() == pytest.approx(cfg.cloud_shadow_cover, abs=0.05)
    assert a.lighting.min() == pytest.approx(cfg.diffuse_fraction, abs=0.06)


def test_same_generators_give_the_same_image(approach):
    rgb, depth_m, K, _, _ = approach
    kw = dict(depth_m=depth_m, K=K, dist=DIST, **MOTION)
    a = _apply(im.IMAGING_REALISTIC, rgb, **kw).image
    assert np.array_equal(a, _apply(im.IMAGING_REALISTIC, rgb, **kw).image)
    assert not np.array_equal(a, _apply(im.IMAGING_REALISTIC, rgb, frame_seed=3, **kw).image)


def test_worker_threads_do_not_change_the_image(approach):
    rgb, depth_m, K, _, _ = approach
    images = []
    for threads in (1, 2, 3):
        for cfg in (im.IMAGING_REALISTIC, replace(im.IMAGING_REALISTIC, compression="h264-like", colour_filter="rgb")):
            chain = im.ImageChain(cfg, width_px=W, height_px=H, rng=np.random.default_rng(4), threads=threads)
            images.append(chain.apply(rgb, depth_m=depth_m, K=K, dist=DIST, rate_C_radps=MOTION["rate"],
                                      vel_C_mps=MOTION["vel"], rng=np.random.default_rng(5)).image)
            chain.close()
    assert all(np.array_equal(images[i], images[i % 2]) for i in range(2, len(images)))


def test_worker_threads_do_not_change_a_mono_or_an_ideal_sensor_image(approach):
    """The other raw-plane layouts: a mono sensor (its grey JPEG coded whole
    without threads, in strips with them) and no sensor model."""
    rgb, depth_m, K, _, _ = approach
    configs = (replace(im.IMAGING_PAPER_BENCH, compression="jpeg", motion_blur=True, rolling_shutter_line_s=30e-6),
               replace(im.IMAGING_REALISTIC, sensor_model=False))
    for cfg in configs:
        images = []
        for threads in (1, 2):
            chain = im.ImageChain(cfg, width_px=W, height_px=H, rng=np.random.default_rng(4), threads=threads)
            images.append(chain.apply(rgb, depth_m=depth_m, K=K, dist=DIST, rate_C_radps=MOTION["rate"],
                                      vel_C_mps=MOTION["vel"], rng=np.random.default_rng(5)).image)
            chain.close()
        assert np.array_equal(images[0], images[1])


def _bayer_optical(chain, rgb, depth_m, *, K, dist, rate, vel, exposure_s):
    """The optical Bayer mosaic the chain samples (one remap of its stacked
    colour planes), and each colour plane remapped on its own by the same
    map at the sites of its colour (the reference)."""
    optics = chain._optics(rgb, depth_m, K)
    sampling, n, _ = chain._sampling(optics, K=K, dist=dist, depth=depth_m, w_C=rate, v_C=vel, exposure_s=exposure_s)
    chain._wait(optics)
    chain._fill_margins()
    mosaic = np.empty((H, W), np.float32)
    for rows in ((0, chain._half), (chain._half, H)):
        chain._sample_rows(rows, chain._colour_planes(), [mosaic], sampling, n_samples=n, exposure_s=exposure_s)
    maps, _, _ = chain._sensor_maps([im._ALL], K=K, dist=dist, depth=depth_m, w_C=rate, v_C=vel, exposure_s=exposure_s)
    node, m0, flow = maps[im._ALL]
    m = im._upsample(node, m0)
    taus = [exposure_s * ((j + 0.5) / n - 0.5) for j in range(n)] if n > 1 else [0.0]
    flow = im._upsample(node, flow) if n > 1 else 0.0
    colour = np.array([[0, 1], [1, 2]])[np.arange(H)[:, None] % 2, np.arange(W) % 2]
    reference = np.empty((H, W), np.float32)
    for k, plane in enumerate(chain._colour_planes()):
        samples = [cv2.remap(plane, np.ascontiguousarray(m - flow * tau, dtype=np.float32), None, cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE) for tau in taus]
        reference[colour == k] = np.mean(samples, axis=0)[colour == k]
    return mosaic, reference, n


@pytest.mark.parametrize("case", ["rolling shutter", "motion blur", "beyond the largest margin"])
def test_bayer_mosaic_is_each_colour_plane_sampled_on_its_own(approach, monkeypatch, case):
    """The mosaic's one remap of the stacked planes against a remap of each
    plane: the same samples (to cv2.remap's 1/32 px), also where the map
    reaches far beyond the image (its margins widened, or the rows clamped
    to the largest margin)."""
    rgb, depth_m, K, _, _ = approach
    cfg = replace(im.IMAGING_REALISTIC, rolling_shutter_line_s=100e-6)
    rate, vel, exposure_s = np.array([-0.4, -0.2, 0.3]), np.array([0.5, 1.0, 25.0]), 2e-5  # 40 px out of the image
    if case == "motion blur":
        exposure_s = 4e-3
    if case == "beyond the largest margin":
        monkeypatch.setattr(im, "_MAX_SOURCE_ROWS", 3 * (H + 2 * 40))
    chain = im.ImageChain(cfg, width_px=W, height_px=H, rng=np.random.default_rng(0), threads=1)
    mosaic, reference, n = _bayer_optical(chain, rgb, depth_m, K=K, dist=DIST, rate=rate, vel=vel,
                                          exposure_s=exposure_s)
    assert (n > 1) == (case == "motion blur")
    assert chain._margin == (40 if case == "beyond the largest margin" else 64)
    assert chain._clamp_rows == (case == "beyond the largest margin")
    err = np.abs(mosaic - reference)
    assert err.max() < 0.01 and err.mean() < 1e-5
    assert np.abs(mosaic - cv2.GaussianBlur(reference, (0, 0), 3.0)).mean() > 1e-3  # (a comparison that can fail)


# -------------------------------------------------------------- motion blur


def _exact_displacement(uv, *, K, rate, vel, depth_m, exposure_s):
    """Pixel displacement of the scene point seen at ``uv`` from the start to
    the end of the exposure (centred on the render instant), by projecting
    the point: dP/dt = -v - w x P in the camera frame."""
    ray = np.linalg.solve(K, [uv[0], uv[1], 1.0]) * depth_m

    def at(t):
        w = np.asarray(rate, dtype=float)
        R, _ = cv2.Rodrigues(-w * t)  # P(t) = exp(-[w]x t) P(0) for a pure rotation
        p = R @ ray - np.asarray(vel, dtype=float) * t
        return (K @ p)[:2] / p[2]

    return at(exposure_s / 2.0) - at(-exposure_s / 2.0)


def _streak(frame, centre, n_samples, sigma_px):
    """Length [px] and direction of the streak of a blob: the spread along the
    major axis beyond the minor one (the blob's own width and the bilinear
    interpolation cancel), for N equally spaced samples."""
    out = _srgb_to_linear(frame.image[..., 1])
    mu, cov = _moments(out, centre, 25.0 + 4 * sigma_px)
    evals, evecs = np.linalg.eigh(cov)
    length = math.sqrt(max(12.0 * (evals[1] - evals[0]) / (1.0 - 1.0 / n_samples**2), 0.0))
    return length, evecs[:, 1], mu


CORNER = (40.0, 40.0)
CENTRE = ((W - 1) / 2.0, (H - 1) / 2.0)
EXPOSURE_S = 0.01
STREAK_CASES = [
    # name, rate_C_radps, vel_C_mps, depth_m (None: rotation only)
    ("roll about the optical axis", (0.0, 0.0, 5.8), (0.0, 0.0, 0.0), None),
    ("pan", (0.0, 2.5, 0.0), (0.0, 0.0, 0.0), None),
    ("tilt and roll", (1.6, 0.0, 2.0), (0.0, 0.0, 0.0), None),
    ("translation along the optical axis", (0.0, 0.0, 0.0), (0.0, 0.0, 50.0), 10.0),
    ("sideways translation", (0.0, 0.0, 0.0), (15.0, 0.0, 0.0), 10.0),
]


@pytest.mark.parametrize("name, rate, vel, depth", STREAK_CASES, ids=[c[0] for c in STREAK_CASES])
def test_blur_streak_is_the_image_motion_during_the_exposure(name, rate, vel, depth):
    sigma = 1.2
    rgb = _grey_rgb(_blobs([CENTRE, CORNER], sigma))
    cfg = replace(IDEAL, motion_blur=True, exposure_s=EXPOSURE_S, motion_blur_max_samples=64)
    depth_m = None if depth is None else np.full((H, W), depth, np.float32)
    frame = _apply(cfg, rgb, depth_m=depth_m, rate=np.array(rate), vel=np.array(vel))
    for where in (CENTRE, CORNER):
        expected = _exact_displacement(where, K=K_SYN, rate=rate, vel=vel, depth_m=depth or 1e9, exposure_s=EXPOSURE_S)
        length, direction, centroid = _streak(frame, where, frame.motion_samples, sigma)
        L = np.hypot(*expected)
        if L < 1.0:  # no motion here (the centre of a roll or of a zoom-in)
            assert length < 1.0
        else:
            assert length == pytest.approx(L, rel=0.05)
            assert abs(direction @ expected) / L > 0.998  # along the flow
        # centred on the render instant (zooming in, the later copies are also
        # larger: a textured surface keeps its radiance, not its flux)
        assert np.hypot(*(centroid - where)) < (0.3 if vel[2] else 0.1)
    assert frame.motion_samples >= 10 and frame.max_streak_px > 10.0


def test_streaks_differ_between_centre_and_corner_as_the_flow_does():
    """The pan streak is f w T at the centre and (1 + x^2) longer (plus the
    x y term) at the corner: the blur is per pixel, not one kernel."""
    rate = (0.0, 2.5, 0.0)
    centre_L = np.hypot(*_exact_displacement(CENTRE, K=K_SYN, rate=rate, vel=ZERO3, depth_m=1e9, exposure_s=EXPOSURE_S))
    corner_L = np.hypot(*_exact_displacement(CORNER, K=K_SYN, rate=rate, vel=ZERO3, depth_m=1e9, exposure_s=EXPOSURE_S))
    assert centre_L == pytest.approx(800.0 * 2.5 * EXPOSURE_S, rel=1e-3)
    assert corner_L / centre_L > 1.1


def test_rolling_shutter_skews_a_vertical_line_by_the_row_times():
    """Panning at w_y: row r shows the scene (r - (H - 1)/2) line_s after
    the render, displaced by u' = -fx w_y at the image's centre column."""
    u, _ = np.meshgrid(np.arange(W), np.arange(H))
    rgb = _grey_rgb(np.exp(-((u - CENTRE[0]) ** 2) / (2 * 1.5**2)))
    line_s, wy = 50e-6, 1.0
    cfg = replace(IDEAL, rolling_shutter_line_s=line_s)
    chain = im.ImageChain(cfg, width_px=W, height_px=H, rng=np.random.default_rng(0))
    frame = chain.apply(rgb, depth_m=None, K=K_SYN, dist=None, rate_C_radps=np.array([0.0, wy, 0.0]),
                        vel_C_mps=ZERO3, rng=np.random.default_rng(0))
    out = _srgb_to_linear(frame.image[..., 1])
    for row in (20, 240, 460):
        profile = out[row]
        x = (profile * np.arange(W)).sum() / profile.sum()
        expected = CENTRE[0] + (-K_SYN[0, 0] * wy) * chain.row_time_offset_s(row)
        assert x == pytest.approx(expected, abs=0.1)
    assert abs(chain.row_time_offset_s(0)) * K_SYN[0, 0] * wy > 9.0  # the skew is large


# ------------------------------------------------------------------- sensor


def _flat_sensor_frame(linear_level, *, colour_filter="mono", mean_e=2000.0, exposure_s=None, **sensor):
    """A flat frame; the sensor's noise sources off unless given in ``sensor``."""
    params = {"adc_bits": 16, "prnu_std": 0.0, "dsnu_std_e": 0.0, "read_noise_e": 0.0, "dark_current_e_per_s": 0.0, "tone_curve": "linear"}
    cfg = replace(IDEAL, sensor_model=True, colour_filter=colour_filter, **{**params, **sensor})
    rate = cfg.white_electron_rate_per_s * max(_srgb_to_linear(_linear_to_srgb8(linear_level)), 1e-9)
    cfg = replace(cfg, exposure_s=mean_e / rate if exposure_s is None else exposure_s)
    rgb = np.full((H, W, 3), _linear_to_srgb8(linear_level), np.uint8)
    frame = _apply(cfg, rgb)
    electrons = (frame.raw_dn.astype(float) - cfg.black_level_dn) * cfg.electrons_per_dn
    return cfg, frame, electrons


@pytest.mark.parametrize("colour_filter", ["mono", "bayer", "rgb"])
def test_shot_noise_variance_equals_the_mean_in_electrons(colour_filter):
    _cfg, frame, electrons = _flat_sensor_frame(0.2, colour_filter=colour_filter, mean_e=2000.0)
    assert electrons.mean() == pytest.approx(2000.0, rel=0.01)
    assert electrons.var() == pytest.approx(electrons.mean(), rel=0.03)
    assert frame.raw_dn.shape == ((H, W, 3) if colour_filter == "rgb" else (H, W))


def test_read_noise_floor_in_the_dark():
    _, _, electrons = _flat_sensor_frame(0.0, read_noise_e=3.0)
    assert abs(electrons.mean()) < 0.05
    assert electrons.std() == pytest.approx(3.0, rel=0.03)
    # and at the default 12 bits the ADC step (2.6 e-) adds its 1/12 DN^2
    cfg, _frame, electrons = _flat_sensor_frame(0.0, read_noise_e=3.0, adc_bits=12)
    assert electrons.var() == pytest.approx(9.0 + cfg.electrons_per_dn**2 / 12.0, rel=0.05)


def test_prnu_dsnu_dark_current_and_full_well():
    # PRNU adds (prnu x mean)^2 to the variance
    _, _, electrons = _flat_sensor_frame(0.2, mean_e=5000.0, prnu_std=0.02)
    assert electrons.var() == pytest.approx(5000.0 + (0.02 * 5000.0) ** 2, rel=0.04)
    # DSNU is an offset: a dark frame's spread without read noise
    _, _, electrons = _flat_sensor_frame(0.0, dsnu_std_e=4.0)
    assert electrons.std() == pytest.approx(4.0, rel=0.03)
    # dark current: mean and shot noise of dark_current x exposure
    _, frame, electrons = _flat_sensor_frame(0.0, dark_current_e_per_s=1e5, exposure_s=0.02)
    assert electrons.mean() == pytest.approx(2000.0, rel=0.01)
    assert electrons.var() == pytest.approx(2000.0, rel=0.03)
    # beyond the full well the raw value is the ADC's maximum
    cfg, frame, _ = _flat_sensor_frame(0.5, mean_e=30_000.0)
    assert np.all(frame.raw_dn == cfg.adc_max_dn)


def test_radiometric_scale():
    cfg = im.ImagingConfig()
    # E tau / (4 N^2) lux on the sensor, 1.115e16 photons/s/m^2/lx, (3.75 um)^2, a third per colour
    expected = 1e5 * 0.9 / (4 * 2.8**2) * (6.022e17 / 54.0) * (3.75e-6) ** 2 / 3.0
    assert cfg.white_photon_rate_per_s == pytest.approx(expected, rel=1e-12)
    assert 1e8 < cfg.white_photon_rate_per_s < 2e8
    assert replace(cfg, colour_filter="mono").white_photon_rate_per_s == pytest.approx(3 * expected)
    assert cfg.electrons_per_dn == pytest.approx(10_000.0 / (4095 - 256))


# --------------------------------------------------------------------- haze


def test_haze_transmission_is_koschmieder():
    """Stripes at a constant depth: the contrast (in linear light) is
    multiplied by t = exp(-3.912 d / V), d the range along each ray; what
    t removes is replaced by the airlight; the sky is pure airlight."""
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    stripes = ((u // 8) % 2).astype(float)
    rgb = _grey_rgb(stripes)
    depth = np.full((H, W), 2000.0, np.float32)
    depth[:40] = 0.0  # sky
    V_km = 5.0
    cfg = replace(IDEAL, haze_visibility_km=V_km)
    out = _srgb_to_linear(_apply(cfg, rgb, depth_m=depth).image)
    rng_m = depth * np.sqrt(1 + ((u - K_SYN[0, 2]) / 800.0) ** 2 + ((v - K_SYN[1, 2]) / 800.0) ** 2)
    t = np.exp(-3.912 * rng_m / (V_km * 1000.0))
    airlight = _srgb_to_linear(np.array(cfg.airlight_rgb))
    expected = stripes[..., None] * t[..., None] + airlight * (1.0 - t[..., None])
    ground = depth > 0
    out8 = _apply(cfg, rgb, depth_m=depth).image.astype(int)
    assert np.abs(out8[ground] - _linear_to_srgb8(expected)[ground]).max() <= 1  # to the 8-bit step
    white, black = (stripes == 1) & ground, (stripes == 0) & ground
    centre = (np.abs(u - K_SYN[0, 2]) < 40) & (np.abs(v - K_SYN[1, 2]) < 40)
    contrast = out[white & centre, 1].mean() - out[black & centre, 1].mean()
    assert contrast == pytest.approx(math.exp(-3.912 * 2.0 / V_km), rel=0.02)  # 0.21, to the 8-bit step
    assert np.array_equal(_apply(cfg, rgb, depth_m=depth).image[0, 0], np.array(cfg.airlight_rgb, np.uint8))
    with pytest.raises(ValueError, match="depth"):
        _apply(cfg, rgb)


def test_haze_lowers_the_contrast_of_the_rendered_target(approach):
    rgb, depth_m, K, _view, _ = approach
    V_km = 0.5  # fog: at ~100 m a third of the contrast is lost
    out = _apply(replace(IDEAL, haze_visibility_km=V_km), rgb, depth_m=depth_m, K=K).image
    lin_in, lin_out = _srgb_to_linear(rgb[..., 1]), _srgb_to_linear(out[..., 1])
    # a window on the target's centre marker: white disc and black board
    u0, v0 = int(K[0, 2]), int(K[1, 2])
    win = np.s_[v0 - 25:v0 + 25, u0 - 40:u0 + 40]
    white, black = lin_in[win] > 0.5, lin_in[win] < 0.01
    assert white.sum() > 100 and black.sum() > 100
    d = float(np.median(depth_m[win])) * math.hypot(1.0, 0.0)
    expected = math.exp(-3.912 * d / (V_km * 1000.0))
    before = lin_in[win][white].mean() - lin_in[win][black].mean()
    after = lin_out[win][white].mean() - lin_out[win][black].mean()
    assert after / before == pytest.approx(expected, rel=0.02)
    assert expected < 0.6


# --------------------------------------------------------------- compression


def test_jpeg_error_grows_as_the_quality_falls(approach):
    rgb = approach[0]
    errors = []
    for q in (95, 85, 70, 50, 30, 10):
        out = _apply(replace(IDEAL, compression="jpeg", compression_quality=q), rgb).image
        errors.append(np.sqrt(np.mean((out.astype(float) - rgb) ** 2)))
    assert errors[0] > 0.0
    assert all(a < b for a, b in itertools.pairwise(errors)), errors
    h264 = _apply(replace(IDEAL, compression="h264-like", compression_quality=50), rgb).image
    jpeg = _apply(replace(IDEAL, compression="jpeg", compression_quality=50), rgb).image
    assert not np.array_equal(h264, jpeg)  # 4:2:0 chroma against 4:2:2


# ------------------------------------------------------------ auto-exposure


def test_auto_exposure_reaches_the_target_level_and_follows_the_light(approach):
    rgb, depth_m, K, _, _ = approach
    cfg = replace(im.IMAGING_REALISTIC, compression="none", haze_visibility_km=math.inf)  # airlight would not dim
    chain = im.ImageChain(cfg, width_px=W, height_px=H, rng=np.random.default_rng(0))
    rng = np.random.default_rng(1)

    def frame(image):
        return chain.apply(image, depth_m=depth_m, K=K, dist=None, rate_C_radps=ZERO3, vel_C_mps=ZERO3, rng=rng)

    first = frame(rgb)
    assert first.mean_level == pytest.approx(cfg.ae_target_level, rel=0.02)  # the first frame meters itself
    for _ in range(2):
        steady = frame(rgb)
    assert steady.mean_level == pytest.approx(cfg.ae_target_level, rel=0.01)
    assert cfg.min_exposure_s <= steady.exposure_s <= cfg.max_exposure_s
    # the light falls to a quarter: the next frame is dark (the AE lags a frame), the one after is right
    dark = _linear_to_srgb8(_srgb_to_linear(rgb) * 0.25)
    lagging = frame(dark)
    assert lagging.mean_level == pytest.approx(cfg.ae_target_level / 4.0, rel=0.05)
    assert lagging.exposure_s == pytest.approx(steady.exposure_s, rel=1e-3)
    recovered = frame(dark)
    assert recovered.mean_level == pytest.approx(cfg.ae_target_level, rel=0.03)
    assert recovered.exposure_s == pytest.approx(4.0 * steady.exposure_s, rel=0.05)
    # in dim light the exposure stops at its maximum and the gain makes up the rest
    dim = im.ImageChain(replace(cfg, scene_white_lux=100.0), width_px=W, height_px=H, rng=np.random.default_rng(0))
    for _ in range(3):
        f = dim.apply(rgb, depth_m=depth_m, K=K, dist=None, rate_C_radps=ZERO3, vel_C_mps=ZERO3, rng=rng)
    assert f.exposure_s == cfg.max_exposure_s and 1.0 < f.gain <= cfg.max_gain
    assert f.mean_level == pytest.approx(cfg.ae_target_level, rel=0.03)


# ------------------------------------------------------------ whole chain


def test_realistic_chain_keeps_the_target_readable(approach):
    """Every source on: the image is still the target (same structure),
    and its marker discs are where the distortion puts them."""
    rgb, depth_m, K, _, _ = approach
    kw = {"depth_m": depth_m, "K": K, "dist": (-0.05, 0.01, 0.0, 0.0, 0.0), "rate": np.array([0.02, -0.05, 0.03]),
              "vel": np.array([0.0, 2.0, 25.0])}
    for cfg in (im.IMAGING_REALISTIC, im.IMAGING_PAPER_BENCH):
        f = _apply(cfg, rgb, **kw)
        assert f.image.shape == rgb.shape and f.image.dtype == np.uint8
        assert f.mean_level == pytest.approx(cfg.ae_target_level, rel=0.05)
        grey_in = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(float)
        grey_out = cv2.cvtColor(f.image, cv2.COLOR_RGB2GRAY).astype(float)
        assert np.corrcoef(grey_in.ravel(), grey_out.ravel())[0, 1] > 0.8  # cloud shadows, noise


def test_config_validation():
    with pytest.raises(ValueError, match="colour_filter"):
        im.ImagingConfig(colour_filter="foveon")
    with pytest.raises(ValueError, match="compression"):
        im.ImagingConfig(compression="h265")
    with pytest.raises(ValueError, match="motion_blur"):
        im.ImagingConfig(motion_blur=1)
    with pytest.raises(ValueError, match="quantum_efficiency"):
        im.ImagingConfig(quantum_efficiency=1.5)
    with pytest.raises(ValueError, match="adc_bits"):
        im.ImagingConfig(adc_bits=20)
    with pytest.raises(ValueError, match="exposure"):
        im.ImagingConfig(min_exposure_s=1.0, max_exposure_s=0.1)
    with pytest.raises(ValueError, match="even"):
        im.ImageChain(IDEAL, width_px=641, height_px=480, rng=np.random.default_rng(0))
    chain = im.ImageChain(IDEAL, width_px=W, height_px=H, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="rgb"):
        chain.apply(np.zeros((H, W), np.uint8), depth_m=None, K=K_SYN, dist=None, rate_C_radps=ZERO3,
                    vel_C_mps=ZERO3, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="dist"):
        im.distort_points([[1.0, 2.0]], K_SYN, (0.1, 0.2))
