"""Plane geometry of the markers: homographies marker -> image (apply,
invert, fit, local scale), the image conics of the centre discs, and the
pinhole projection of target-plane points.

Marker coordinates are in units of the marker radius R (centre at the
origin, +y towards the initial point); image points in pixels (OpenCV: u
right, v down); ``p_C = R_CW p_W + t_CW`` with z_W = 0 on the target plane.
The homography functions take a stack of homographies (K, 3, 3), one per
candidate marker, so that a frame's markers are handled in a few numpy
calls; they do not validate their input.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from landsim.target import Target

__all__ = [
    "apply_h",
    "adjugate3",
    "fit_homography",
    "fit_homographies",
    "min_singular_h",
    "disc_ellipse_centres_px",
    "DiscConics",
    "project_plane",
]


def _entries(H: np.ndarray) -> np.ndarray:
    """The nine entries of a (stack of) 3x3 matrices, row by row: (9, ...)."""
    return H.reshape(-1, 9).T.reshape(9, *H.shape[:-2])


def apply_h(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Homography (3, 3) applied to points (N, 2); or a stack of them, H
    (K, 3, 3) applied to points (K, N, 2) (or the same (N, 2) for all),
    giving (K, N, 2)."""
    p = pts @ H[..., :2].swapaxes(-1, -2) + H[..., None, :, 2]
    return p[..., :2] / p[..., 2:3]


#: adj(H)[i, j] = h[p] h[q] - h[r] h[s] with the entries h[0 .. 8] of H row
#: by row: (p, q, r, s) per entry of adj(H), row by row (e i - f h, c h - b i, ...)
_ADJUGATE_TERMS = np.array([
    [4, 8, 5, 7], [2, 7, 1, 8], [1, 5, 2, 4],
    [5, 6, 3, 8], [0, 8, 2, 6], [2, 3, 0, 5],
    [3, 7, 4, 6], [1, 6, 0, 7], [0, 4, 1, 3],
])


def adjugate3(H: np.ndarray) -> np.ndarray:
    """Adjugate of a 3x3 matrix (or of each of a stack (K, 3, 3)): its
    inverse times its determinant, which is the same homography as the
    inverse (scale does not matter), in five array operations instead of a
    matrix inversion per homography."""
    t = H.reshape(*H.shape[:-2], 9)[..., _ADJUGATE_TERMS]  # (..., 9, 4)
    return (t[..., 0] * t[..., 1] - t[..., 2] * t[..., 3]).reshape(H.shape)


def fit_homography(src: np.ndarray, dst: np.ndarray, *, general_position: bool = False) -> np.ndarray | None:
    """Least-squares homography H (H[2, 2] = 1) with dst ~ H src from N >= 4
    point pairs (N, 2); None if the points do not fix a unique homography
    (e.g. too many of them collinear). One fit of :func:`fit_homographies`,
    which describes the method."""
    n = len(src)
    if n < 4:
        return None
    H, ok = fit_homographies(src[None], dst[None], np.array([n]), general_position=general_position)
    return H[0] if ok[0] else None


def fit_homographies(
    src: np.ndarray, dst: np.ndarray, n_points: np.ndarray, *, general_position: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares homographies H (H[2, 2] = 1), dst ~ H src, of K point
    sets at once: ``src``, ``dst`` (K, P, 2), of which the first
    ``n_points[k]`` (>= 4) rows of set k are used (the rest is padding,
    any value). Returns H (K, 3, 3) and ok (K,) bool: False where the
    points do not fix a unique homography (H is then undefined).

    ``src`` are marker coordinates (|x| < 1, the marker centre among them,
    so H[2, 2] = 1 is never at the vanishing line); ``dst`` (pixels) are
    centred and scaled to unit RMS radius sqrt(2) first, as in the
    normalised DLT (Hartley & Zisserman 2003, alg. 4.2). The linear
    equations (the DLT's, with h33 = 1) are solved through their 8x8 normal
    matrix: a Cholesky factor whose pivots span more than 1e6 (a condition
    number above ~1e12) means a degenerate configuration. With
    ``general_position`` the caller vouches that each ``src`` holds four
    points with no three collinear and that test is skipped.

    Vectorised over the sets: the padding rows are zeroed, so they add
    exact zeros to every sum, and the normalising scale is one ``einsum``
    per set over its own rows (a batched one would group the terms by the
    batch's padded length). A set's homography is thus the same, bit for
    bit, whatever else is in the batch, and the same as fitted alone."""
    K, P = src.shape[:2]
    n = np.asarray(n_points)
    valid = (np.arange(P) < n[:, None])[..., None]  # (K, P, 1)
    src = np.where(valid, src, 0.0)
    dst = np.where(valid, dst, 0.0)
    md = dst.sum(axis=1) / n[:, None]  # (K, 2)
    d0 = np.where(valid, dst - md[:, None, :], 0.0)
    ss = np.array([np.einsum("ij,ij->", d[:m], d[:m]) for d, m in zip(d0, n.tolist())])
    kd = np.sqrt(2.0 * n / np.maximum(ss, 1e-300))
    d0 *= kd[:, None, None]
    # rows [x, y, 1, 0, 0, 0, -u x, -u y] h = u and [0, 0, 0, x, y, 1, -v x, -v y] h = v
    A = np.zeros((K, 2 * P, 8))
    A[:, 0::2, 0:2] = A[:, 1::2, 3:5] = src
    A[:, 0::2, 2] = A[:, 1::2, 5] = valid[..., 0]
    A[:, 0::2, 6:8] = -d0[:, :, :1] * src
    A[:, 1::2, 6:8] = -d0[:, :, 1:2] * src
    At = np.swapaxes(A, 1, 2)
    N = At @ A  # (K, 8, 8)
    rhs = At @ d0.reshape(K, 2 * P, 1)  # (K, 8, 1)
    ok = np.ones(K, bool)
    if not general_position:
        for k in range(K):
            try:
                pivots = np.diagonal(np.linalg.cholesky(N[k]))
                ok[k] = pivots.min() >= 1e-6 * pivots.max()
            except np.linalg.LinAlgError:
                ok[k] = False
    try:
        h = np.linalg.solve(N, rhs)[..., 0]
    except np.linalg.LinAlgError:  # one of them is singular: find it
        h = np.zeros((K, 8))
        for k in range(K):
            try:
                h[k] = np.linalg.solve(N[k], rhs[k])[:, 0]
            except np.linalg.LinAlgError:
                ok[k] = False
    # undo the scaling of dst: H = [[I / kd, md], [0, 1]] Hn
    H = np.empty((K, 3, 3))
    H[:, 2, :2], H[:, 2, 2] = h[:, 6:8], 1.0
    H[:, :2] = h[:, :6].reshape(K, 2, 3) / kd[:, None, None] + md[:, :, None] * H[:, None, 2]
    return H, ok


def min_singular_h(H: np.ndarray, pts) -> np.ndarray:
    """Smallest singular value of each homography's Jacobian (2x2, closed
    form) over marker points ``pts`` (a few (x, y) pairs), for a stack H
    (K, 3, 3): the local scale (K,) [px per marker unit] in the direction of
    strongest foreshortening."""
    x, y = np.asarray(pts, dtype=float).T  # (n,) each, against (K, 1) entries of H
    h00, h01, h02, h10, h11, h12, h20, h21, h22 = _entries(H)[..., None]
    w = h20 * x + h21 * y + h22
    u, v = (h00 * x + h01 * y + h02) / w, (h10 * x + h11 * y + h12) / w
    # J = (H[:2, :2] - (u, v)^T H[2, :2]) / w
    a, b = (h00 - u * h20) / w, (h01 - u * h21) / w
    c, d = (h10 - v * h20) / w, (h11 - v * h21) / w
    s1 = a * a + b * b + c * c + d * d
    det = a * d - b * c
    s_min2 = np.fmin.reduce(0.5 * (s1 - np.sqrt(np.maximum(s1 * s1 - 4.0 * det * det, 0.0))), axis=-1, initial=np.inf)
    return np.sqrt(np.maximum(s_min2, 0.0))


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
    XY = np.array([target.marker(i).centre_W_m[:2] for i in marker_ids], dtype=float).reshape(-1, 2)
    return DiscConics.of(target, XY).image_centres(np.asarray(R_CW, dtype=float), np.asarray(t_CW, dtype=float), f_px,
                                                   np.asarray(principal_point, dtype=float).reshape(2))


@dataclass(frozen=True, eq=False)
class DiscConics:
    """The centre discs of N markers of a target on the plane: their conics
    ``Q`` (N, 3, 3) and centres ``XY1`` (N, 3) = (X, Y, 1) [m, W], for the
    image ellipse centres at one pose after another
    (:meth:`image_centres`; :func:`landsim.vision.pose.solve_detections`
    corrects the centres this way)."""

    Q: np.ndarray
    XY1: np.ndarray

    @classmethod
    def of(cls, target: Target, XY: np.ndarray) -> DiscConics:
        """The discs of ``target``'s markers centred at ``XY`` (N, 2) [m, W]."""
        r = target.geometry.centre_radius * target.marker_radius_m
        ax2, ay2 = (target.stretch_x * r) ** 2, r**2
        X, Y = XY[:, 0], XY[:, 1]
        n = len(XY)
        # plane conic of each disc: (x - X)^2 / ax^2 + (y - Y)^2 / ay^2 = 1
        Q = np.zeros((n, 3, 3))
        Q[:, 0, 0] = 1.0 / ax2
        Q[:, 1, 1] = 1.0 / ay2
        Q[:, 0, 2] = Q[:, 2, 0] = -X / ax2
        Q[:, 1, 2] = Q[:, 2, 1] = -Y / ay2
        Q[:, 2, 2] = X**2 / ax2 + Y**2 / ay2 - 1.0
        return cls(Q=Q, XY1=np.column_stack([XY, np.ones(n)]))

    def image_centres(self, R_CW: np.ndarray, t_CW: np.ndarray, f_px: float,
                      pp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ellipse centres, projected disc centres), each (N, 2) [px], for
        the pose R_CW (3, 3), t_CW (3,), f_px and principal point pp (2,)
        (float arrays; see :func:`disc_ellipse_centres_px`)."""
        K = np.array([[f_px, 0.0, pp[0]], [0.0, f_px, pp[1]], [0.0, 0.0, 1.0]])
        H = K @ np.column_stack([R_CW[:, 0], R_CW[:, 1], t_CW])
        Hi = np.linalg.inv(H)
        C = np.einsum("ji,njk,kl->nil", Hi, self.Q, Hi)  # image conics H^-T Q H^-1
        a, b, d = C[:, 0, 0], C[:, 0, 1], C[:, 1, 1]
        det = a * d - b * b
        ellipse = np.column_stack([-(d * C[:, 0, 2] - b * C[:, 1, 2]) / det, -(a * C[:, 1, 2] - b * C[:, 0, 2]) / det])
        p = self.XY1 @ H.T
        return ellipse, p[:, :2] / p[:, 2:3]


def project_plane(world_xy: np.ndarray, R: np.ndarray, t: np.ndarray, f: float, pp: np.ndarray) -> np.ndarray:
    """Pinhole projection (N, 2) [px] of plane points (N, 2) [m] (z_W = 0)."""
    p = world_xy @ R[:, :2].T + t
    return f * p[:, :2] / p[:, 2:3] + pp
