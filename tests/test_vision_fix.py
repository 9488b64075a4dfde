"""Solver pose -> aircraft attitude and position fix, with a consistent covariance (synthetic projections)."""

import numpy as np

from landsim.sensing.camera import R_CA_from_angles
from scipy.spatial.transform import Rotation
from landsim.frames import euler_to_R
from landsim.vision import project, solve_refined
from landsim.vision.fix import vision_fix_from_pose


def test_fix_recovers_attitude_and_cg_position_with_consistent_covariance():
    rng = np.random.default_rng(3)
    grid = np.array([(x, y) for x in np.linspace(-12, 12, 5) for y in np.linspace(-3.5, 3.5, 3)])  # landing-like board
    mount = np.array([0.35, 0.0, 0.06])
    nees_att, nees_pos, errs = [], [], []
    for _ in range(200):
        yaw, pitch, roll = rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.15), rng.uniform(-0.2, 0.2)
        R_WA = euler_to_R(yaw, pitch, roll)
        d = rng.uniform(60, 140)
        p_W = np.array([-d * np.cos(np.radians(5)), rng.uniform(-5, 5), -d * np.sin(np.radians(5))])
        c_W = p_W + R_WA @ mount
        # aim the camera at the board centre
        to = -c_W / np.linalg.norm(c_W)
        d_A = R_WA.T @ to
        pan, tilt = np.arctan2(d_A[1], d_A[0]), np.arctan2(-d_A[2], np.hypot(d_A[0], d_A[1]))
        R_CA = R_CA_from_angles(pan, tilt)
        R_CW = R_CA @ R_WA.T
        t_CW = -R_CW @ c_W
        f_px = 8000.0
        pp = (646.0, 482.0)
        sigma = 0.3
        uv = project(grid, R_CW, t_CW, f_px, pp) + rng.normal(0, sigma, (len(grid), 2))
        R_est, t_est, f_est, cov = solve_refined(grid, uv, pp, pixel_sigma=sigma)
        fix = vision_fix_from_pose(t_s=0.0, R_CW=R_est, t_CW=t_est, f_px=f_est, cov7=cov, R_CA=R_CA, mount_A_m=mount,
                                   n_markers=len(grid), rms_px=sigma)
        e = Rotation.from_matrix(R_WA.T @ fix.R_WA).as_rotvec()  # body-frame attitude error
        nees_att.append(e @ np.linalg.solve(fix.cov_att_A, e))
        dp = fix.pos_W_m - p_W
        nees_pos.append(dp @ np.linalg.solve(fix.cov_pos_W, dp))
        errs.append(np.degrees(np.linalg.norm(e)))
    assert np.mean(errs) < 0.1  # degrees, at 0.3 px on a landing-size board at 60-140 m
    assert 2.2 < np.mean(nees_att) < 3.9  # 3 dof
    assert 2.2 < np.mean(nees_pos) < 3.9
