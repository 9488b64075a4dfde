"""Plane geometry of the markers: homographies marker -> image (apply,
invert, fit, local scale), the image conics of the centre discs, and the
pinhole projection of target-plane points.

Marker coordinates are in units of the marker radius R (centre at the
origin, +y towards the initial point); image points in pixels (OpenCV: u
right, v down); ``p_C = R_CW p_W + t_CW`` with z_W = 0 on the target plane.
These functions are written for few numpy calls (they run once or more per
marker) and do not validate their input.
"""

from __future__ import annotations

import math

import numpy as np

from landsim.target import Target

__all__ = [
    "apply_h",
    "adjugate3",
    "fit_homography",
    "min_singular_h",
    "disc_ellipse_centres_px",
    "project_plane",
]


def apply_h(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Homography (3, 3) applied to points (N, 2)."""
    p = pts @ H[:, :2].T + H[:, 2]
    return p[:, :2] / p[:, 2:3]



def adjugate3(H: np.ndarray) -> np.ndarray:
    """Adjugate of a 3x3 matrix: its inverse times its determinant, which
    is the same homography as the inverse (scale does not matter) and, in
    scalar arithmetic, several times cheaper than ``np.linalg.inv``."""
    (a, b, c), (d, e, f), (g, h, i) = H.tolist()
    return np.array([
        [e * i - f * h, c * h - b * i, b * f - c * e],
        [f * g - d * i, a * i - c * g, c * d - a * f],
        [d * h - e * g, b * g - a * h, a * e - b * d],
    ])


def fit_homography(src: np.ndarray, dst: np.ndarray, *, general_position: bool = False) -> np.ndarray | None:
    """Least-squares homography H (H[2, 2] = 1) with dst ~ H src from N >= 4
    point pairs (N, 2); None if the points do not fix a unique homography
    (e.g. too many of them collinear).

    ``src`` are marker coordinates (|x| < 1, the marker centre among them,
    so H[2, 2] = 1 is never at the vanishing line); ``dst`` (pixels) are
    centred and scaled to unit RMS radius sqrt(2) first, as in the
    normalised DLT (Hartley & Zisserman 2003, alg. 4.2). The linear
    equations (the DLT's, with h33 = 1) are solved through their 8x8 normal
    matrix: a Cholesky factor whose pivots span more than 1e6 (a condition
    number above ~1e12) means a degenerate configuration. With
    ``general_position`` the caller vouches that ``src`` holds four points
    with no three collinear and that test is skipped. This runs once or
    twice per marker, so it is written for few numpy calls."""
    n = len(src)
    if n < 4:
        return None
    md = dst.sum(axis=0) / n
    d0 = dst - md
    kd = math.sqrt(2.0 * n / max(float(np.einsum("ij,ij->", d0, d0)), 1e-300))
    d0 *= kd
    # rows [x, y, 1, 0, 0, 0, -u x, -u y] h = u and [0, 0, 0, x, y, 1, -v x, -v y] h = v
    A = np.zeros((2 * n, 8))
    A[0::2, 0:2] = A[1::2, 3:5] = src
    A[0::2, 2] = A[1::2, 5] = 1.0
    A[0::2, 6:8] = -d0[:, :1] * src
    A[1::2, 6:8] = -d0[:, 1:2] * src
    N = A.T @ A
    try:
        if not general_position:
            pivots = np.diagonal(np.linalg.cholesky(N))
            if pivots.min() < 1e-6 * pivots.max():
                return None
        h = np.linalg.solve(N, A.T @ d0.reshape(-1))
    except np.linalg.LinAlgError:
        return None
    # undo the scaling of dst: H = [[I / kd, md], [0, 1]] Hn
    g = np.array([h[6], h[7], 1.0])
    return np.array([h[0:3] / kd + md[0] * g, h[3:6] / kd + md[1] * g, g])


def min_singular_h(H: np.ndarray, pts) -> float:
    """Smallest singular value of the homography's Jacobian (2x2, closed
    form) over marker points ``pts`` (a few (x, y) pairs): the local scale
    [px per marker unit] in the direction of strongest foreshortening.
    Scalar arithmetic: it runs once per marker, on five points."""
    (h00, h01, h02), (h10, h11, h12), (h20, h21, h22) = H.tolist()
    s_min2 = math.inf
    for x, y in pts:
        w = h20 * x + h21 * y + h22
        u, v = (h00 * x + h01 * y + h02) / w, (h10 * x + h11 * y + h12) / w
        # J = (H[:2, :2] - (u, v)^T H[2, :2]) / w
        a, b = (h00 - u * h20) / w, (h01 - u * h21) / w
        c, d = (h10 - v * h20) / w, (h11 - v * h21) / w
        s1 = a * a + b * b + c * c + d * d
        det = a * d - b * c
        s_min2 = min(s_min2, 0.5 * (s1 - math.sqrt(max(s1 * s1 - 4.0 * det * det, 0.0))))
    return math.sqrt(max(s_min2, 0.0))


def disc_ellipse_centres_px(
    *,
    target: Target,
    marker_ids,
    R_CW: np.ndarray,
    t_CW: np.ndarray,
    f_px: float,
    principal_point,
) -> tuple[np.ndarray, np.ndarray]:
    """Image ellipse centres of the markers' centre discs and the projections
    of the marker centres, each (N, 2) [px], for a pose ``p_C = R_CW p_W +
    t_CW``, focal length ``f_px`` and principal point (c_x, c_y).

    The disc of marker i (semi-axes ``stretch_x r_d R`` along x_W and
    ``r_d R`` along y_W, ``r_d`` = ``geometry.centre_radius``) is the plane
    conic ``Q``; its image is ``C = H^-T Q H^-1`` with the plane homography
    ``H = K [r1 r2 t]``, whose centre is ``-C[:2,:2]^-1 C[:2,2]`` (Hartley &
    Zisserman 2003, sec. 2.2.3 and 2.8). The difference of the two results is
    the offset that :func:`landsim.vision.pose.solve_detections` removes.
    """
    pp = np.asarray(principal_point, dtype=float).reshape(2)
    K = np.array([[f_px, 0.0, pp[0]], [0.0, f_px, pp[1]], [0.0, 0.0, 1.0]])
    R_CW = np.asarray(R_CW, dtype=float)
    H = K @ np.column_stack([R_CW[:, 0], R_CW[:, 1], np.asarray(t_CW, dtype=float)])
    Hi = np.linalg.inv(H)
    r = target.geometry.centre_radius * target.marker_radius_m
    ax2, ay2 = (target.stretch_x * r) ** 2, r**2
    XY = np.array([target.marker(i).centre_W_m[:2] for i in marker_ids], dtype=float).reshape(-1, 2)
    X, Y = XY[:, 0], XY[:, 1]
    n = len(XY)
    # plane conic of each disc: (x - X)^2 / ax^2 + (y - Y)^2 / ay^2 = 1
    Q = np.zeros((n, 3, 3))
    Q[:, 0, 0] = 1.0 / ax2
    Q[:, 1, 1] = 1.0 / ay2
    Q[:, 0, 2] = Q[:, 2, 0] = -X / ax2
    Q[:, 1, 2] = Q[:, 2, 1] = -Y / ay2
    Q[:, 2, 2] = X**2 / ax2 + Y**2 / ay2 - 1.0
    C = np.einsum("ji,njk,kl->nil", Hi, Q, Hi)  # image conics H^-T Q H^-1
    a, b, d = C[:, 0, 0], C[:, 0, 1], C[:, 1, 1]
    det = a * d - b * b
    ellipse = np.column_stack([-(d * C[:, 0, 2] - b * C[:, 1, 2]) / det, -(a * C[:, 1, 2] - b * C[:, 0, 2]) / det])
    p = np.column_stack([XY, np.ones(n)]) @ H.T
    centre = p[:, :2] / p[:, 2:3]
    return ellipse, centre


def project_plane(world_xy: np.ndarray, R: np.ndarray, t: np.ndarray, f: float, pp: np.ndarray) -> np.ndarray:
    """Pinhole projection (N, 2) [px] of plane points (N, 2) [m] (z_W = 0)."""
    p = world_xy @ R[:, :2].T + t
    return f * p[:, :2] / p[:, 2:3] + pp
