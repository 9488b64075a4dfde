"""Tests of the pure-math vision solver on synthetic projections (no rendering).

Camera: the paper's CCD (Zhang et al. 2018, sec. 3): 1292 x 964 px, 3.75 um
pixels, lenses 12-35 mm => f_px = f_mm / 0.00375. Target: a 5 x 4 grid of
marker centres over 0.6 x 0.4 m centred on the world origin.

Poses: camera 0.5-3 m from an aim point near the target centre, optical axis
50-75 deg from the target normal ("tilt"), any azimuth, any roll about the
optical axis. That tilt range is the paper's bench: its board lies flat on the
table and the camera looks forward and down at pitch -15 .. -40 deg, so the
optical axis is 90 - |pitch| from the board normal (``landsim.io.reproduce``
renders the same geometry). ``in_frame=True`` (the default) keeps only poses
whose 20 points all fall on the 1292 x 964 sensor (rejection sampling): with
this board that limits the accepted poses to f of about 12-22 mm at about
1.4-3 m. The ``in_frame=False`` sets cover the nominal 12-35 mm, 0.5-3 m
ranges with an unbounded image plane. A steeper, weak-perspective set (15-40
deg from the normal) is tested separately: there the focal length is less
well determined by the data, not by the solver.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from landsim.frames import R_to_rotvec, euler_to_R, rotvec_to_R, wrap_pi
from landsim.vision import (
    attitude_from_camera,
    project,
    solve_pnp_known_f,
    solve_rac,
    solve_refined,
)

PIXEL_MM = 0.00375
WIDTH_PX, HEIGHT_PX = 1292, 964
PP = np.array([(WIDTH_PX - 1) / 2.0, (HEIGHT_PX - 1) / 2.0])


def board(nx: int = 5, ny: int = 4, size_x: float = 0.6, size_y: float = 0.4) -> np.ndarray:
    gx, gy = np.meshgrid(np.linspace(-size_x / 2, size_x / 2, nx), np.linspace(-size_y / 2, size_y / 2, ny))
    return np.column_stack([gx.ravel(), gy.ravel()])


BOARD = board()
BENCH_TILT_DEG = (50.0, 75.0)  # optical axis from the board normal on the paper's bench
WEAK_TILT_DEG = (15.0, 40.0)  # nearly face-on: weak perspective


def look_at(centre_W: np.ndarray, aim_W: np.ndarray, roll_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(R_CW, t_CW) of a camera at centre_W whose optical axis passes through aim_W."""
    z = aim_W - centre_W
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, -1.0])  # horizontal, then rolled about z
    if np.linalg.norm(x) < 1e-9:
        x = np.array([0.0, 1.0, 0.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    R_WC = np.column_stack([x, y, z]) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    R_CW = R_WC.T
    return R_CW, -R_CW @ centre_W


def random_pose(rng, *, tilt_deg=BENCH_TILT_DEG, dist_m=(0.5, 3.0), f_mm=(12.0, 35.0), in_frame=True, world=BOARD):
    """One random (R_CW, t_CW, f_px, noise-free uv)."""
    for _ in range(100_000):
        f_px = rng.uniform(*f_mm) / PIXEL_MM
        d = rng.uniform(*dist_m)
        tilt = np.radians(rng.uniform(*tilt_deg))
        az = rng.uniform(-np.pi, np.pi)
        aim = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0])
        centre = aim + d * np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)])
        R, t = look_at(centre, aim, rng.uniform(-np.pi, np.pi))
        uv = project(world, R, t, f_px, PP)
        if not in_frame or (
            np.all(uv >= 0.0) and np.all(uv[:, 0] <= WIDTH_PX - 1) and np.all(uv[:, 1] <= HEIGHT_PX - 1)
        ):
            return R, t, f_px, uv
    raise RuntimeError("no pose found")


def rot_err_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle of R_a R_b^T in degrees (precise for small angles)."""
    return float(np.degrees(np.linalg.norm(R_to_rotvec(R_a @ R_b.T))))


# ---------------------------------------------------------------------------
# accuracy
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("in_frame", [True, False])
def test_rac_recovers_rotation_and_focal_length(in_frame):
    rng = np.random.default_rng(20181)
    rot, f_rel = [], []
    for _ in range(200):
        R, t, f, uv = random_pose(rng, in_frame=in_frame)
        R_e, t_e, f_e = solve_rac(BOARD, uv + 0.01 * rng.standard_normal(uv.shape), PP)
        rot.append(rot_err_deg(R_e, R))
        f_rel.append(abs(f_e / f - 1.0))
    assert np.mean(rot) < 0.01  # measured 1.7e-3 (in frame), 7.6e-4 (unbounded)
    assert np.mean(f_rel) < 0.005  # measured 1.5e-4, 6.2e-5


def test_rac_is_exact_without_noise():
    rng = np.random.default_rng(7)
    for _ in range(50):
        R, t, f, uv = random_pose(rng, in_frame=False)
        R_e, t_e, f_e = solve_rac(BOARD, uv, PP)
        assert rot_err_deg(R_e, R) < 1e-9
        np.testing.assert_allclose(t_e, t, atol=1e-10)
        assert f_e == pytest.approx(f, rel=1e-10)
        np.testing.assert_allclose(R_e @ R_e.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R_e) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("in_frame", [True, False])
@pytest.mark.parametrize("sigma_px", [0.1, 0.3, 0.5])
def test_refined_matches_pnp_with_known_focal_length(sigma_px, in_frame):
    rng = np.random.default_rng(int(sigma_px * 1000) + 7 * in_frame)
    rot_ref, rot_pnp, rot_rac, f_rel = [], [], [], []
    for _ in range(200):
        R, t, f, uv = random_pose(rng, in_frame=in_frame)
        uv_n = uv + sigma_px * rng.standard_normal(uv.shape)
        R_e, t_e, f_e, cov = solve_refined(BOARD, uv_n, PP, pixel_sigma=sigma_px)
        R_p, _ = solve_pnp_known_f(BOARD, uv_n, f, PP)
        rot_ref.append(rot_err_deg(R_e, R))
        rot_pnp.append(rot_err_deg(R_p, R))
        rot_rac.append(rot_err_deg(solve_rac(BOARD, uv_n, PP)[0], R))
        f_rel.append(abs(f_e / f - 1.0))
    assert np.mean(rot_ref) < 1.2 * np.mean(rot_pnp)  # measured ratio 1.01-1.03
    assert np.mean(rot_ref) < np.mean(rot_rac)  # the refinement improves on the RAC start
    # measured mean |f error| 0.12 / 0.32 / 0.58 % in frame, 0.04 / 0.13 / 0.24 % unbounded (0.1 / 0.3 / 0.5 px)
    assert np.mean(f_rel) < 0.01


def test_refined_focal_error_matches_its_covariance():
    """Nearly face-on (15-40 deg from the board normal, whole board on the
    sensor) the perspective is weak and at 0.5 px the mean focal error is
    ~1.05 %. That is the information in the data (Cramer-Rao), not the
    solver: the predicted mean |error| sqrt(2/pi) sigma_f agrees with the
    measured one, and the rotation still matches solvePnP given the true f."""
    rng = np.random.default_rng(5)
    err, pred, rot_ref, rot_pnp = [], [], [], []
    for _ in range(200):
        R, t, f, uv = random_pose(rng, tilt_deg=WEAK_TILT_DEG)
        uv_n = uv + 0.5 * rng.standard_normal(uv.shape)
        R_e, _, f_e, cov = solve_refined(BOARD, uv_n, PP, pixel_sigma=0.5)
        err.append(abs(f_e - f) / f)
        pred.append(np.sqrt(2.0 / np.pi * cov[6, 6]) / f)
        rot_ref.append(rot_err_deg(R_e, R))
        rot_pnp.append(rot_err_deg(solve_pnp_known_f(BOARD, uv_n, f, PP)[0], R))
    assert np.mean(err) == pytest.approx(np.mean(pred), rel=0.2)
    assert 0.005 < np.mean(err) < 0.015  # measured ~1.0 %: weak perspective really is harder
    assert np.mean(rot_ref) < 1.2 * np.mean(rot_pnp)


def test_refined_at_grazing_angles():
    """Landing geometry: optical axis 60-80 deg from the ground normal."""
    rng = np.random.default_rng(11)
    rot_ref, rot_pnp, f_rel = [], [], []
    for _ in range(100):
        R, t, f, uv = random_pose(rng, tilt_deg=(60.0, 80.0))
        uv_n = uv + 0.3 * rng.standard_normal(uv.shape)
        R_e, _, f_e, _ = solve_refined(BOARD, uv_n, PP, pixel_sigma=0.3)
        rot_ref.append(rot_err_deg(R_e, R))
        rot_pnp.append(rot_err_deg(solve_pnp_known_f(BOARD, uv_n, f, PP)[0], R))
        f_rel.append(abs(f_e / f - 1.0))
    assert np.mean(rot_ref) < 1.2 * np.mean(rot_pnp)
    assert np.mean(f_rel) < 0.01


def test_covariance_is_consistent():
    """NEES of the rotation error (3 dof) and of the full 7-state."""
    rng = np.random.default_rng(3)
    sigma = 0.3
    nees_rot, nees_all, nees_rot_est = [], [], []
    for _ in range(300):
        R, t, f, uv = random_pose(rng)
        uv_n = uv + sigma * rng.standard_normal(uv.shape)
        R_e, t_e, f_e, cov = solve_refined(BOARD, uv_n, PP, pixel_sigma=sigma)
        assert cov.shape == (7, 7)
        np.testing.assert_allclose(cov, cov.T)
        # Convention: R_true = expm([d]x) R_est, d in the camera frame.
        d = R_to_rotvec(R @ R_e.T)
        e = np.concatenate([d, t - t_e, [f - f_e]])
        nees_rot.append(d @ np.linalg.solve(cov[:3, :3], d))
        nees_all.append(e @ np.linalg.solve(cov, e))
        _, _, _, cov_est = solve_refined(BOARD, uv_n, PP)  # sigma from the residuals
        nees_rot_est.append(d @ np.linalg.solve(cov_est[:3, :3], d))
    assert 2.0 < np.mean(nees_rot) < 4.5  # measured ~2.9
    assert 5.0 < np.mean(nees_all) < 9.0  # 7 dof
    assert 2.0 < np.mean(nees_rot_est) < 4.5


def test_rotation_error_convention_sign():
    """A wrong sign of the rotation block would show as a NEES far above 3 on
    a biased error; check the sign convention directly instead: perturb the
    truth by expm([d]x) and see the perturbation in the estimate."""
    rng = np.random.default_rng(9)
    R, t, f, uv = random_pose(rng)
    d = np.array([1e-3, -2e-3, 0.5e-3])
    R_true = rotvec_to_R(d) @ R
    uv_true = project(BOARD, R_true, t, f, PP)
    R_e, _, _, _ = solve_refined(BOARD, uv_true, PP)
    np.testing.assert_allclose(R_to_rotvec(R_true @ R.T), d, atol=1e-12)
    assert rot_err_deg(R_e, R_true) < 1e-8
    # the attitude errors documented in solve_refined, for a fixed R_CA
    R_CA = Rotation.from_euler("zyx", [0.3, -0.2, 0.1]).as_matrix()
    R_WA_est, R_WA_true = R.T @ R_CA, R_true.T @ R_CA
    np.testing.assert_allclose(R_to_rotvec(R_WA_true @ R_WA_est.T), -R.T @ d, atol=1e-9)
    np.testing.assert_allclose(R_to_rotvec(R_WA_est.T @ R_WA_true), -R_CA.T @ d, atol=1e-9)


# ---------------------------------------------------------------------------
# pitfalls
# ---------------------------------------------------------------------------


def _one_pose(seed: int = 1):
    rng = np.random.default_rng(seed)
    return random_pose(rng)


@pytest.mark.parametrize("solver", [solve_rac, solve_refined])
def test_too_few_points(solver):
    R, t, f, uv = _one_pose()
    with pytest.raises(ValueError, match="at least 5"):
        solver(BOARD[:4], uv[:4], PP)


@pytest.mark.parametrize("solver", [solve_rac, solve_refined])
def test_collinear_points(solver):
    R, t, f, _ = _one_pose()
    line = np.column_stack([np.linspace(-0.3, 0.3, 8), 0.5 * np.linspace(-0.3, 0.3, 8) + 0.05])
    uv = project(line, R, t, f, PP)
    with pytest.raises(ValueError, match="collinear"):
        solver(line, uv, PP)
    # also when the layout check is off: the RAC system itself is rank deficient
    with pytest.raises(ValueError, match="degenerate"):
        solve_rac(line, uv, PP, min_layout_ratio=1e-300)


@pytest.mark.parametrize("solver", [solve_rac, solve_refined])
@pytest.mark.parametrize("which", ["world", "image", "pp", "inf"])
def test_non_finite_input(solver, which):
    R, t, f, uv = _one_pose()
    W, I, pp = BOARD.copy(), uv.copy(), PP.copy()
    if which == "world":
        W[3, 1] = np.nan
    elif which == "image":
        I[5, 0] = np.nan
    elif which == "pp":
        pp[1] = np.nan
    else:
        I[0, 0] = np.inf
    with pytest.raises(ValueError):
        solver(W, I, pp)


def test_bad_shapes_and_arguments():
    R, t, f, uv = _one_pose()
    with pytest.raises(ValueError):
        solve_rac(BOARD, uv[:-1], PP)  # mismatched
    with pytest.raises(ValueError):
        solve_rac(np.column_stack([BOARD, np.zeros(len(BOARD))]), uv, PP)  # (N, 3)
    with pytest.raises(ValueError):
        solve_rac(BOARD, uv, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        solve_rac(BOARD, uv, PP, rank_tol=-1.0)
    with pytest.raises(ValueError):
        solve_refined(BOARD, uv, PP, pixel_sigma=0.0)
    with pytest.raises(ValueError):
        solve_refined(BOARD, uv, PP, max_iter=0)
    with pytest.raises(TypeError):
        solve_rac(BOARD, uv, PP, 1e-3)  # tolerances are keyword-only


@pytest.mark.parametrize("solver", [solve_rac, solve_refined])
def test_all_but_four_points_at_principal_point(solver):
    R, t, f, uv = _one_pose()
    uv = uv.copy()
    uv[4:] = PP
    with pytest.raises(ValueError, match="principal point"):
        solver(BOARD, uv, PP)


def test_many_points_near_principal_point_is_ill_determined():
    """4 good points and 16 within 0.01 px of the principal point (not dropped):
    the RAC null space is not unique -> ValueError, not a wrong answer."""
    rng = np.random.default_rng(2)
    R, t, f, uv = _one_pose()
    uv = uv.copy()
    uv[4:] = PP + 0.01 * rng.standard_normal((len(uv) - 4, 2))
    with pytest.raises(ValueError):
        solve_rac(BOARD, uv, PP)


@pytest.mark.parametrize("sigma_px", [0.0, 0.1])
def test_one_point_exactly_at_principal_point(sigma_px):
    rng = np.random.default_rng(4)
    k = 7  # aim the optical axis exactly at board point k
    aim = np.array([BOARD[k, 0], BOARD[k, 1], 0.0])
    direction = np.array([0.5, 0.2, -1.0])
    centre = aim + 2.0 * direction / np.linalg.norm(direction)
    R, t = look_at(centre, aim, 0.4)
    f = 16.0 / PIXEL_MM
    uv = project(BOARD, R, t, f, PP)
    assert np.allclose(uv[k], PP, atol=1e-9)
    uv = uv + sigma_px * rng.standard_normal(uv.shape)
    uv[k] = PP  # exactly
    R_e, t_e, f_e = solve_rac(BOARD, uv, PP)
    R_r, t_r, f_r, _ = solve_refined(BOARD, uv, PP)
    if sigma_px == 0.0:
        assert rot_err_deg(R_e, R) < 1e-9 and rot_err_deg(R_r, R) < 1e-9
        assert f_e == pytest.approx(f, rel=1e-10)
    else:
        assert rot_err_deg(R_e, R) < 0.3 and rot_err_deg(R_r, R) < 0.2
        assert f_r == pytest.approx(f, rel=0.02)


@pytest.mark.parametrize("tx", [0.0, 0.2])
@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.4, 0.3)])
def test_ty_zero(tx, offset):
    """Tsai's pitfall: T_y = 0 exactly (the world origin on the camera's x-z
    plane). tx = 0 is the camera aimed straight at the origin (T_x = T_y = 0).
    offset moves the board off the world origin (like the paper's board)."""
    rng = np.random.default_rng(6)
    W = BOARD + np.asarray(offset)
    R, _ = look_at(np.array([1.0, 0.4, -1.6]), np.zeros(3), 0.3)
    t = np.array([tx, 0.0, 2.0])
    f = 20.0 / PIXEL_MM
    uv = project(W, R, t, f, PP)
    R_e, t_e, f_e = solve_rac(W, uv, PP)
    assert rot_err_deg(R_e, R) < 1e-9
    np.testing.assert_allclose(t_e, t, atol=1e-10)
    assert f_e == pytest.approx(f, rel=1e-10)
    # and with noise, as good as the known-f reference within the usual margin
    rot_ref, rot_pnp = [], []
    for _ in range(50):
        uv_n = uv + 0.3 * rng.standard_normal(uv.shape)
        rot_ref.append(rot_err_deg(solve_refined(W, uv_n, PP)[0], R))
        rot_pnp.append(rot_err_deg(solve_pnp_known_f(W, uv_n, f, PP)[0], R))
    assert np.mean(rot_ref) < 1.3 * np.mean(rot_pnp)


def test_exactly_five_points():
    R, t, f, uv = _one_pose(3)
    idx = [0, 4, 9, 15, 19]
    R_e, t_e, f_e = solve_rac(BOARD[idx], uv[idx], PP)
    assert rot_err_deg(R_e, R) < 1e-8
    assert f_e == pytest.approx(f, rel=1e-8)
    R_r, _, f_r, cov = solve_refined(BOARD[idx], uv[idx], PP, pixel_sigma=0.1)
    assert rot_err_deg(R_r, R) < 1e-8 and np.all(np.isfinite(cov))


def test_fronto_parallel_is_rejected():
    """Target plane parallel to the image plane: f and T_z are not separable."""
    R = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # x_C = y_W, y_C = -x_W, z_C = z_W
    t = np.array([0.05, -0.02, 2.0])
    uv = project(BOARD, R, t, 4000.0, PP)
    with pytest.raises(ValueError, match="not separable"):
        solve_rac(BOARD, uv, PP)


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------


def test_project_and_pnp_reference():
    R, t, f, uv = _one_pose(8)
    P = BOARD @ R[:, :2].T + t
    np.testing.assert_allclose(uv, f * P[:, :2] / P[:, 2:] + PP)
    R_p, t_p = solve_pnp_known_f(BOARD, uv, f, PP)
    assert rot_err_deg(R_p, R) < 1e-6
    np.testing.assert_allclose(t_p, t, atol=1e-8)
    with pytest.raises(ValueError, match="behind"):
        project(BOARD, R, -t, f, PP)
    with pytest.raises(ValueError):
        project(BOARD, R, t, -f, PP)


def test_rotvec_round_trip():
    rng = np.random.default_rng(10)
    for w in [np.zeros(3), np.array([1e-12, 0, 0]), *rng.normal(size=(20, 3))]:
        w = w if np.linalg.norm(w) < np.pi else w / np.linalg.norm(w) * 3.0
        np.testing.assert_allclose(R_to_rotvec(rotvec_to_R(w)), w, atol=1e-12)
        np.testing.assert_allclose(rotvec_to_R(w), Rotation.from_rotvec(w).as_matrix(), atol=1e-14)


def test_attitude_round_trip():
    rng = np.random.default_rng(12)
    R_CA_all = Rotation.random(200, random_state=rng).as_matrix()
    for R_CA in R_CA_all:
        yaw, pitch, roll = rng.uniform(-np.pi, np.pi), rng.uniform(-1.5, 1.5), rng.uniform(-np.pi, np.pi)
        R_WA = euler_to_R(yaw, pitch, roll)
        R_CW = R_CA @ R_WA.T  # from R_WA = R_CW^T R_CA
        y, p, r = attitude_from_camera(R_CW, R_CA)
        assert abs(wrap_pi(y - yaw)) < 1e-9 and abs(p - pitch) < 1e-9 and abs(wrap_pi(r - roll)) < 1e-9
    # the paper's fixed mount, eq. 6, and a landing attitude (pitch -25 deg)
    R_CA = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    R_CW = R_CA @ euler_to_R(np.radians(2.0), np.radians(-25.0), np.radians(-1.0)).T
    np.testing.assert_allclose(np.degrees(attitude_from_camera(R_CW, R_CA)), [2.0, -25.0, -1.0], atol=1e-9)


def test_attitude_rejects_non_rotations():
    with pytest.raises(ValueError):
        attitude_from_camera(np.diag([1.0, 1.0, -1.0]), np.eye(3))
    with pytest.raises(ValueError):
        attitude_from_camera(np.eye(3), 1.1 * np.eye(3))
    with pytest.raises(ValueError):
        attitude_from_camera(np.full((3, 3), np.nan), np.eye(3))


def test_gate_rejects_an_outlier():
    rng = np.random.default_rng(13)
    R, t, f, uv = random_pose(rng)
    uv_n = uv + 0.3 * rng.standard_normal(uv.shape)
    solve_refined(BOARD, uv_n, PP, pixel_sigma=0.3)  # consistent: accepted
    uv_n[6] += [12.0, -9.0]  # a mis-placed marker centre
    with pytest.raises(ValueError, match="inconsistent"):
        solve_refined(BOARD, uv_n, PP, pixel_sigma=0.3)
    solve_refined(BOARD, uv_n, PP, pixel_sigma=0.3, gate_probability=None)  # gate off
    solve_refined(BOARD, uv_n, PP)  # no sigma given: no gate
    with pytest.raises(ValueError):
        solve_refined(BOARD, uv_n, PP, pixel_sigma=0.3, gate_probability=1.5)


def test_refined_from_an_initial_pose():
    """``initial`` (a nearby solution) reaches the same minimum as the RAC
    start; a bad ``initial`` is a clear ValueError."""
    rng = np.random.default_rng(21)
    for _ in range(20):
        R, t, f, uv = random_pose(rng)
        uv_n = uv + 0.3 * rng.standard_normal(uv.shape)
        R_a, t_a, f_a, cov_a = solve_refined(BOARD, uv_n, PP)
        start = (rotvec_to_R([2e-3, -1e-3, 1e-3]) @ R_a, t_a + 0.01, f_a * 1.01)
        R_b, t_b, f_b, cov_b = solve_refined(BOARD, uv_n, PP, initial=start)
        assert rot_err_deg(R_a, R_b) < 1e-6
        np.testing.assert_allclose(t_b, t_a, atol=1e-8)
        assert f_b == pytest.approx(f_a, rel=1e-6)  # LM stops at a 1e-10 relative cost change
        np.testing.assert_allclose(cov_b, cov_a, rtol=1e-4, atol=1e-14)
    for bad, match in (
        ((np.eye(3), np.zeros(3)), "initial must be"),
        ((np.eye(2), np.zeros(3), 1000.0), "shapes"),
        ((2.0 * np.eye(3), np.zeros(3), 1000.0), "rotation"),
        ((np.diag([1.0, 1.0, -1.0]), np.zeros(3), 1000.0), "rotation"),
        ((np.eye(3), np.zeros(3), -5.0), "positive"),
        ((np.eye(3), np.array([0.0, np.nan, 1.0]), 1000.0), "finite"),
    ):
        with pytest.raises(ValueError, match=match):
            solve_refined(BOARD, uv_n, PP, initial=bad)
