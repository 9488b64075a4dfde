"""The outlier gate of the pose from decoded markers (landsim.vision.pose).

A marker is dropped when its reprojection error |r| (the norm of its 2-D
residual) exceeds ``5 sigma``, sigma the per-coordinate noise. Without a
given ``pixel_sigma`` sigma is estimated robustly from the norms, which are
Rayleigh-distributed for isotropic Gaussian residuals: median |r| =
sigma sqrt(2 ln 2). Synthetic scenes: exact projections of a 20 x 20 grid of
plane points plus Gaussian noise of known sigma, one marker moved by a known
distance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from landsim.frames import rot_x
from landsim.target import load_target
from landsim.vision import Detection, project, solve_detections

PP = np.array([645.5, 481.5])
SIGMA_PX = 0.2
OUTLIER_ID = 210  # near the middle of the grid


@pytest.fixture(scope="module")
def landing():
    return load_target("landing")  # only its type matters: correct_centres=False


def _scene(seed: int, outlier_px: float) -> list[Detection]:
    """400 markers on a 30 m x 30 m grid seen from ~80 m at 35 deg tilt
    (f = 2500 px), centres with N(0, SIGMA_PX^2) noise per coordinate, but
    marker OUTLIER_ID exact and moved by ``outlier_px`` along (0.6, 0.8)."""
    rng = np.random.default_rng(seed)
    g = np.linspace(-15.0, 15.0, 20)
    world = np.array([(x, y) for x in g for y in g])
    # camera looking down (C: x along W y, y along -W x, z along W z = down), tilted by 35 deg
    R_CW = rot_x(math.radians(35.0)) @ np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    t_CW = -R_CW @ np.array([-45.0, 4.0, -65.0])
    uv = project(world, R_CW, t_CW, 2500.0, PP)
    uv = uv + SIGMA_PX * rng.standard_normal(uv.shape)
    uv[OUTLIER_ID] = project(world[OUTLIER_ID:OUTLIER_ID + 1], R_CW, t_CW, 2500.0, PP)[0] + outlier_px * np.array([0.6, 0.8])
    return [
        Detection(marker_id=i, uv_px=uv[i], world_W_m=[world[i, 0], world[i, 1], 0.0], quality=1.0, uv_ellipse_px=uv[i])
        for i in range(len(world))
    ]


def _solve(dets, target):
    pm = solve_detections(dets, target, PP, correct_centres=False, outlier_px=1e-3, closed_form=False)
    assert pm is not None
    return pm


@pytest.mark.parametrize("seed", range(4))
def test_outlier_gate_is_five_sigma(landing, seed):
    """A marker 5.6 sigma off (between the documented 5 sigma and the 6.17
    sigma of the old 1.4826 median|r| / sqrt(2) scale) is rejected; one 4.4
    sigma off is kept, and no inlier is dropped."""
    pm = _solve(_scene(seed, 5.6 * SIGMA_PX), landing)
    assert pm.n_rejected == 1
    assert OUTLIER_ID not in [d.marker_id for d in pm.detections]
    pm = _solve(_scene(seed, 4.4 * SIGMA_PX), landing)
    assert pm.n_rejected == 0 and pm.n_markers == 400


def test_robust_sigma_of_rayleigh_norms():
    """The gate's scale estimate from the norms of 2-D residuals of known
    per-coordinate sigma is within 1 % of sigma (a 1-D MAD rule on the norms
    would be 23 % high)."""
    from landsim.vision.pose import _robust_sigma_px

    rng = np.random.default_rng(5)
    for sigma in (0.05, 0.3, 2.0):
        norms = np.linalg.norm(sigma * rng.standard_normal((100_000, 2)), axis=1)
        assert _robust_sigma_px(norms) == pytest.approx(sigma, rel=0.01)
