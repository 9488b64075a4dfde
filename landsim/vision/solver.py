"""Pose and focal length of a camera from one image of a planar target.

Pure math: no rendering, no marker decoding. Inputs are matched pairs of
target-plane points ``world_xy`` (metres, world frame W, on the plane z_W = 0)
and their image points ``image_uv`` (pixels).

Camera model (square pixels, no distortion, known principal point)::

    p_C = R_CW @ p_W + t_CW,       p_W = (X_w, Y_w, 0)
    u   = f_px * x_C / z_C + c_x,  v = f_px * y_C / z_C + c_y

with the camera frame C of OpenCV (x right, y down, z along the optical axis)
and the world frame W of DESIGN.md (x along the landing direction, y right,
z down, origin at the target centre). ``R_CW`` is the paper's R_{w-c}
(eq. 7: P_c = R_{w-c} P_w + T_{w-c}).

Solvers
-------
* :func:`solve_rac` -- Tsai's radial alignment constraint (RAC) for a coplanar
  target (Tsai 1987, IEEE J. Robotics & Automation RA-3(4), coplanar case; Zhang et al.
  2018, eq. 1): rotation and (T_x, T_y) without the focal length, then Tsai's
  second stage for f and T_z. Closed form, no iteration.
* :func:`solve_refined` -- Levenberg-Marquardt refinement of rotation,
  translation and focal length together from the RAC start, with covariance.
* :func:`solve_pnp_known_f` -- OpenCV's IPPE + LM with the focal length given:
  the reference a focal-length-free solver is compared against.
"""

from __future__ import annotations

import numpy as np

from landsim import validate
from landsim.frames import cross3, is_rotation, rotvec_to_R
from landsim.stats import chi2_quantile
from landsim.vision.geometry import project_plane

__all__ = [
    "solve_rac",
    "solve_refined",
    "solve_pnp_known_f",
    "project",
]


# --------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------


#: Default probability that a correct fit passes the solver's chi-square gate.
GATE_PROBABILITY = 1.0 - 1e-6


def _check_correspondences(world_xy, image_uv, principal_point, min_points: int = 5):
    W = validate.points2(world_xy, "world_xy")
    I = validate.points2(image_uv, "image_uv")
    if W.shape[0] != I.shape[0]:
        raise ValueError(f"world_xy has {W.shape[0]} points but image_uv has {I.shape[0]}")
    if W.shape[0] < min_points:
        raise ValueError(f"need at least {min_points} points, got {W.shape[0]}")
    pp = validate.vector(principal_point, 2, "principal_point")
    return W, I, pp


def _check_layout(Wc: np.ndarray, min_layout_ratio: float) -> None:
    """Reject (nearly) collinear target layouts (``Wc``: the world points
    minus their mean): noise-free, known geometry, so this test is exact,
    unlike a rank test on noisy image data."""
    lo, hi = _sym2_eigvals(Wc.T @ Wc)  # squared singular values of Wc
    ratio = np.sqrt(max(lo, 0.0) / hi) if hi > 0.0 else 0.0
    if ratio < min_layout_ratio:
        raise ValueError(
            "degenerate target layout: world points are (nearly) collinear or coincident "
            f"(singular value ratio {ratio:.2e} < {min_layout_ratio:.1e})"
        )


def _sym2_eigvals(A: np.ndarray) -> tuple[float, float]:
    """Eigenvalues (ascending) of a symmetric 2x2 matrix, closed form."""
    m = 0.5 * (A[0, 0] + A[1, 1])
    h = np.hypot(0.5 * (A[0, 0] - A[1, 1]), A[0, 1])
    return float(m - h), float(m + h)


# --------------------------------------------------------------------------
# projection
# --------------------------------------------------------------------------


def project(world_xy, R_CW, t_CW, f_px, principal_point) -> np.ndarray:
    """Pinhole projection of target-plane points.

    Args:
        world_xy: (N, 2) target-plane points (X_w, Y_w) in metres, frame W, z_W = 0.
        R_CW: (3, 3) rotation world -> camera (``p_C = R_CW @ p_W + t_CW``).
        t_CW: (3,) world origin in the camera frame C, metres.
        f_px: focal length in pixels (> 0, square pixels).
        principal_point: (c_x, c_y) in pixels.

    Returns:
        (N, 2) pixel coordinates (u, v): ``u = f x_C/z_C + c_x``, ``v = f y_C/z_C + c_y``.

    Raises:
        ValueError: on bad shapes, non-finite input, ``f_px <= 0`` or a point
            not in front of the camera (z_C <= 0).
    """
    W = validate.points2(world_xy, "world_xy")
    R = validate.finite_array(R_CW, (3, 3), "R_CW")
    t = validate.vector(t_CW, 3, "t_CW")
    f = validate.positive(f_px, "f_px")
    pp = validate.vector(principal_point, 2, "principal_point")
    if np.any(W @ R[2, :2] + t[2] <= 0.0):
        raise ValueError("a point is behind (or in the plane of) the camera: z_C <= 0")
    return project_plane(W, R, t, f, pp)


# --------------------------------------------------------------------------
# Tsai's radial alignment constraint
# --------------------------------------------------------------------------


def solve_rac(
    world_xy,
    image_uv,
    principal_point,
    *,
    pp_radius_px: float = 1e-3,
    min_layout_ratio: float = 1e-3,
    rank_tol: float = 1e-6,
    max_null_ratio: float = 0.3,
):
    """Pose and focal length from Tsai's radial alignment constraint (closed form).

    The paper's step 2 (Zhang et al. 2018, sec. 2.2, eq. 1) completed with
    Tsai's second stage (Tsai 1987): the rotation comes from the *directions*
    of the image points seen from the principal point only, so it needs no
    focal length -- the reason the paper uses it with a zoom lens.

    Args:
        world_xy: (N, 2) target-plane points in metres, frame W (z_W = 0), N >= 5.
        image_uv: (N, 2) their pixel coordinates (u right, v down).
        principal_point: (c_x, c_y) in pixels. Pixels are square; no distortion.
        pp_radius_px: keyword-only. Image points closer than this to the
            principal point give an (almost) all-zero RAC row (their direction
            is undefined); they are left out of the RAC stage (still used in
            the f / T_z stage). At least 5 must remain.
        min_layout_ratio: keyword-only. Minimum ratio of the two singular
            values of the centred world points (rejects collinear layouts).
        rank_tol: keyword-only. Minimum ratio sigma_5 / sigma_1 of the RAC
            system (and sigma_2 / sigma_1 of the f / T_z system); below it the
            system is rank deficient.
        max_null_ratio: keyword-only. Maximum ratio sigma_6 / sigma_5 of the
            RAC system: above it the null space is not unique (the data do not
            pin the solution down, e.g. most points near the principal point).

    Returns:
        ``(R_CW, t_CW, f_px)``: (3, 3) rotation W -> C, (3,) translation in
        metres (the world origin in frame C), focal length in pixels, such that
        ``p_C = R_CW @ p_W + t_CW`` and ``project(world_xy, R_CW, t_CW, f_px, pp)``
        reproduces ``image_uv``.

    Raises:
        ValueError: fewer than 5 points (or fewer than 5 away from the
            principal point); NaN / inf input; mismatched shapes; collinear or
            otherwise degenerate layout (rank-deficient RAC or f / T_z system);
            no solution with the target in front of the camera and f > 0.
    """
    W, I, pp = _check_correspondences(world_xy, image_uv, principal_point)
    return _rac(
        W, I, pp,
        pp_radius_px=validate.positive(pp_radius_px, "pp_radius_px"),
        min_layout_ratio=validate.positive(min_layout_ratio, "min_layout_ratio"),
        rank_tol=validate.positive(rank_tol, "rank_tol"),
        max_null_ratio=validate.positive(max_null_ratio, "max_null_ratio"),
    )


def _rac(W: np.ndarray, I: np.ndarray, pp: np.ndarray, *, pp_radius_px: float = 1e-3, min_layout_ratio: float = 1e-3,
         rank_tol: float = 1e-6, max_null_ratio: float = 0.3):
    """:func:`solve_rac` on checked input: W, I (N, 2) finite float arrays
    (N >= 5), pp (2,) (as :func:`landsim.vision.pose.solve_detections`
    passes them, having checked its own input once)."""

    # Image coordinates relative to the principal point (Tsai's X_d, Y_d; the
    # paper's eq. 1 with the principal point (u_0, v_0) removed).
    d = I - pp
    xd, yd = d[:, 0], d[:, 1]

    # World frame shift and scale for conditioning only: X' = (X - X0) / L.
    # The rotation is unchanged; T is mapped back at the end
    # (t = T' - R[:, :2] @ X0). L only rescales columns of the RAC system.
    X0 = W.mean(axis=0)
    Wc = W - X0
    _check_layout(Wc, min_layout_ratio)
    L = float(np.sqrt(np.mean(np.sum(Wc**2, axis=1))))
    Wn = Wc / L

    # ---- Stage 1: radial alignment constraint (paper eq. 1; Tsai 1987, coplanar case, stage 1) ----
    # x/y = X_d/Y_d = (r1 X + r2 Y + Tx) / (r4 X + r5 Y + Ty), cross-multiplied:
    #   X_d (r4 X + r5 Y + Ty) - Y_d (r1 X + r2 Y + Tx) = 0.
    # Tsai divides by Ty and solves an inhomogeneous 5-unknown system in
    # (r1, r2, Tx, r4, r5)/Ty. That is ill-conditioned when Ty ~ 0 (the world
    # origin -- here the target centroid -- on the camera's x_C z_C plane,
    # e.g. the camera aimed at the target centre, the usual case on approach).
    # We solve the homogeneous form for the 6-vector a ~ (r1, r2, Tx, r4, r5, Ty)
    # instead: the right singular vector of the smallest singular value. It is
    # the same set of equations over all points, needs no division by Ty and
    # no world shift to move Ty away from 0, and its rank is read off the
    # singular values directly.
    keep = np.hypot(xd, yd) >= pp_radius_px
    n_keep = int(np.count_nonzero(keep))
    if n_keep < 5:
        raise ValueError(
            f"only {n_keep} image points are farther than {pp_radius_px} px from the principal "
            "point; the radial alignment constraint needs at least 5"
        )
    if n_keep == len(xd):
        Xk, Yk, xk, yk = Wn[:, 0], Wn[:, 1], xd, yd
    else:
        Xk, Yk, xk, yk = Wn[keep, 0], Wn[keep, 1], xd[keep], yd[keep]
    # Rows scaled by 1/s (uniform, only for conditioning of the SVD).
    s_img = float(np.sqrt(np.mean(xk**2 + yk**2)))
    xk, yk = xk / s_img, yk / s_img
    M = np.column_stack([-yk * Xk, -yk * Yk, -yk, xk * Xk, xk * Yk, xk])
    if M.shape[0] < 6:  # exactly 5 rows: pad so the reduced SVD has all 6 right vectors
        M = np.vstack([M, np.zeros((6 - M.shape[0], 6))])
    _, sv, Vt = np.linalg.svd(M, full_matrices=False)
    if sv[4] / sv[0] < rank_tol:
        raise ValueError(
            "degenerate configuration: the radial alignment system is rank deficient "
            f"(sigma_5/sigma_1 = {sv[4] / sv[0]:.2e})"
        )
    sigma6 = sv[5]
    if sigma6 / sv[4] > max_null_ratio:
        raise ValueError(
            "ill-determined configuration: the radial alignment system has no unique null "
            f"space (sigma_6/sigma_5 = {sigma6 / sv[4]:.2f} > {max_null_ratio})"
        )
    # Undo the world scaling: columns X', Y' carried L * r.
    a = Vt[5] / np.array([L, L, 1.0, L, L, 1.0])

    # Scale: the upper-left 2x2 block C = [[r1, r2], [r4, r5]] of a rotation
    # has singular values 1 and |r9|. a = k (r1, r2, Tx, r4, r5, Ty), so k is
    # the largest singular value of the estimated block. This is Tsai's
    # |Ty| formula (Ty^2 = (Sr - sqrt(Sr^2 - 4 det^2)) / (2 det^2) in the
    # r/Ty unknowns) written without the division by Ty.
    C = a[[0, 1, 3, 4]].reshape(2, 2)
    U2, s2, _ = np.linalg.svd(C)
    if s2[0] <= 0.0:
        raise ValueError("degenerate configuration: radial alignment gave a zero rotation block")
    a = a / s2[0]
    C = C / s2[0]
    sig2 = min(s2[1] / s2[0], 1.0)
    # Sign (Tsai's sign of Ty): x_C, y_C must have the signs of X_d, Y_d since
    # X_d = f x_C / z_C with f > 0 and z_C > 0. Use all points, not just one.
    xc = Wc @ a[0:2] + a[2]
    yc = Wc @ a[3:5] + a[5]
    if float(np.dot(xc, xd) + np.dot(yc, yd)) < 0.0:
        a, C = -a, -C
    Tx, Ty = a[2], a[5]

    # Complete the rotation (Tsai, via orthonormality; paper sec. 2.2 "the
    # unit orthogonality of R is used to determine r3, r6, r7, r8, r9").
    # The first two rows [C | c] are orthonormal iff c c^T = I - C C^T. With
    # C = U diag(1, s) V^T this is c = +-sqrt(1 - s^2) U[:, 1]: exactly
    # orthonormal rows by construction, and no loss of precision when r3 ~ 0
    # (camera x-axis parallel to the ground, the usual case), where Tsai's
    # r3 = sqrt(1 - r1^2 - r2^2) amplifies noise without bound.
    # The sign of c (the third column) is Tsai's two-fold ambiguity, resolved
    # by stage 2 below.
    c = np.sqrt(max(1.0 - sig2**2, 0.0)) * U2[:, 1]
    r_1 = np.array([C[0, 0], C[0, 1], c[0]])
    r_2 = np.array([C[1, 0], C[1, 1], c[1]])
    R = _nearest_rotation(np.vstack([r_1, r_2, cross3(r_1, r_2)]))  # SVD: det = +1 to rounding

    # ---- Stage 2: f and T_z (Tsai 1987, stage 2, without distortion) ----
    f, Tz = _tsai_stage2(R, Tx, Ty, Wc, xd, yd, rank_tol)
    if not np.isfinite(f) or f == 0.0:
        raise ValueError("degenerate configuration: stage 2 gave no finite non-zero focal length")
    if f < 0.0:
        # The other sign of the third column: r3, r6, r7, r8 change sign
        # (Tsai's rule). Stage 2's matrix depends only on r1, r2, r4, r5, Tx, Ty
        # and its right-hand side on r7, r8, so the solution is exactly (-f, -Tz).
        R = R * np.array([[1.0, 1.0, -1.0], [1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]])
        f, Tz = -f, -Tz
    t_c = np.array([Tx, Ty, Tz])
    z = Wc @ R[2, :2] + Tz
    if (z <= 0.0).any():
        raise ValueError("no valid solution: the target would be behind the camera (z_C <= 0)")
    # Back from the centred world frame: p_C = R (p_W - X0) + t_c.
    t = t_c - R[:, :2] @ X0
    return R, t, float(f)


def _nearest_rotation(R: np.ndarray) -> np.ndarray:
    """Closest rotation (Frobenius norm) via SVD, det = +1:
    ``U diag(1, 1, det(U Vt)) Vt``. ``U Vt`` is orthogonal, so its
    determinant is +-1 to rounding and its sign is read off the scalar
    cofactor expansion; scaling U's last column by it is ``U @ diag(...)``."""
    U, _, Vt = np.linalg.svd(R)
    (a, b, c), (d, e, f), (g, h, i) = (U @ Vt).tolist()
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return (U * np.array([1.0, 1.0, 1.0 if det > 0.0 else -1.0])) @ Vt


def _tsai_stage2(R, Tx, Ty, Wc, xd, yd, rank_tol):
    """Tsai's second stage (Tsai 1987, stage 2, distortion-free), both image axes.

    With x_C = r1 X + r2 Y + Tx, y_C = r4 X + r5 Y + Ty, w = r7 X + r8 Y:
        X_d (w + Tz) = f x_C,   Y_d (w + Tz) = f y_C
    i.e. [x_C, -X_d] [f, Tz]^T = X_d w (and likewise for y), linear in (f, Tz).
    """
    xc = Wc @ R[0, :2] + Tx
    yc = Wc @ R[1, :2] + Ty
    w = Wc @ R[2, :2]
    A = np.column_stack([np.concatenate([xc, yc]), -np.concatenate([xd, yd])])
    b = np.concatenate([xd * w, yd * w])
    scale = np.linalg.norm(A, axis=0)
    if (scale <= 0.0).any():
        raise ValueError("degenerate configuration: the f / T_z system has a zero column")
    An = A / scale
    N = An.T @ An  # 2x2 normal matrix, unit diagonal
    lo, hi = _sym2_eigvals(N)
    ratio = np.sqrt(max(lo, 0.0) / hi)  # sigma_2 / sigma_1 of An
    if ratio < rank_tol:
        raise ValueError(
            "degenerate configuration: focal length and distance are not separable "
            f"(target plane parallel to the image plane? sigma_2/sigma_1 = {ratio:.2e})"
        )
    sol = np.linalg.solve(N, An.T @ b)
    f, Tz = sol / scale
    return float(f), float(Tz)


# --------------------------------------------------------------------------
# nonlinear refinement
# --------------------------------------------------------------------------


def _check_initial(initial) -> tuple[np.ndarray, np.ndarray, float]:
    """(R (3, 3) rotation, t (3,), f > 0) from ``solve_refined``'s ``initial``."""
    try:
        R, t, f = initial
        R = np.asarray(R, dtype=float)
        t = np.asarray(t, dtype=float)
        f = float(f)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"initial must be (R_CW (3, 3), t_CW (3,), f_px), got {initial!r}") from exc
    if R.shape != (3, 3) or t.shape != (3,) or not (np.isfinite(R).all() and np.isfinite(t).all()):
        raise ValueError(f"initial must be (R_CW (3, 3), t_CW (3,), f_px) of finite numbers; got shapes {R.shape}, {t.shape}")
    if not is_rotation(R):
        raise ValueError("initial R_CW must be a rotation matrix (orthonormal, det +1)")
    if not (np.isfinite(f) and f > 0.0):
        raise ValueError(f"initial f_px must be a positive number, got {f!r}")
    return R, t, f


def _residuals(W, I, pp, R, t, f):
    """Reprojection residuals r = project - image_uv, stacked (u0, v0, u1, v1, ...),
    the depths z (N,) and the intermediate values the Jacobian is made of
    (:func:`_jacobian`)."""
    Q = W @ R[:, :2].T  # R p_W (z_W = 0), shape (N, 3)
    P = Q + t
    z = P[:, 2]
    iz = 1.0 / z
    Pn = P[:, :2] * iz[:, None]  # (x/z, y/z)
    return (f * Pn + pp - I).reshape(-1), z, (Q, iz, Pn, f)


def _jacobian(parts) -> np.ndarray:
    """The analytic Jacobian (2N, 7) of the residuals wrt [d (3, rotation
    vector, R <- expm([d]x) R), t (3), f], from :func:`_residuals`' parts."""
    Q, iz, Pn, f = parts
    n = len(Q)
    # d(u, v)/dp_C = f/z [[1, 0, -x/z], [0, 1, -y/z]] = [[fz, 0, ju], [0, fz, jv]]
    fz = f * iz
    juv = -f * Pn * iz[:, None]  # (ju, jv)
    # dp_C/dd = -[Q]x with Q = R p_W, so a row a^T of d(u, v)/dp_C becomes
    # a^T (-[Q]x) = (Q x a)^T: cross(Q, Ju) and cross(Q, Jv), written out
    # using the zeros of Ju = (f/z, 0, -f x/z^2) and Jv = (0, f/z, -f y/z^2).
    J = np.empty((n, 2, 7))  # rows (u, v) of each point
    q2fz = Q[:, 2] * fz
    J[:, :, 0] = Q[:, 1:2] * juv  # u: Q1 ju; v: Q1 jv - Q2 fz (below)
    J[:, 1, 0] -= q2fz
    q0juv = Q[:, 0:1] * juv
    J[:, 0, 1] = q2fz - q0juv[:, 0]
    J[:, 1, 1] = -q0juv[:, 1]
    J[:, :, 2] = np.column_stack([-Q[:, 1], Q[:, 0]]) * fz[:, None]  # u: -Q1 fz; v: Q0 fz
    J[:, :, 3:5] = 0.0
    J[:, 0, 3] = J[:, 1, 4] = fz
    J[:, :, 5] = juv
    J[:, :, 6] = Pn
    return J.reshape(2 * n, 7)


def _residuals_and_jacobian(W, I, pp, R, t, f):
    """(residuals, depths, Jacobian) at the pose (R, t, f): :func:`_residuals`
    and :func:`_jacobian`."""
    r, z, parts = _residuals(W, I, pp, R, t, f)
    return r, z, _jacobian(parts)


def solve_refined(
    world_xy,
    image_uv,
    principal_point,
    pixel_sigma=None,
    *,
    max_iter: int = 30,
    max_cond: float = 1e12,
    gate_probability: float | None = GATE_PROBABILITY,
    initial=None,
    **rac_kwargs,
):
    """Pose and focal length by nonlinear least squares, with covariance.

    Starts from :func:`solve_rac` (or from ``initial``) and minimises the sum of squared reprojection
    errors over rotation, translation and focal length jointly by
    Levenberg-Marquardt with an analytic Jacobian (Marquardt's diagonal
    scaling). Rotation is updated on the manifold: ``R <- expm([d]x) R``.

    Args:
        world_xy: (N, 2) target-plane points in metres, frame W (z_W = 0), N >= 5.
        image_uv: (N, 2) their pixel coordinates.
        principal_point: (c_x, c_y) in pixels (square pixels, no distortion).
        pixel_sigma: standard deviation of the pixel noise per coordinate, px.
            If None, it is estimated from the residuals:
            ``sigma^2 = RSS / (2N - 7)``.
        max_iter: keyword-only, LM iteration limit (>= 1).
        max_cond: keyword-only, largest accepted condition number of the
            (column-scaled) normal matrix J^T J at the solution.
        gate_probability: keyword-only, used only when ``pixel_sigma`` is
            given: the fit is rejected (ValueError) when
            ``RSS / pixel_sigma^2`` exceeds the chi-square(2N - 7) quantile
            of this probability (:func:`landsim.stats.chi2_quantile`) --
            one minus the chance of rejecting a correct fit when the noise
            model holds (default ``1 - 1e-6``). It catches a wrong local
            minimum (a bad RAC start: few points, high noise) and gross
            outliers (a mis-decoded marker). None disables the test. Pass a
            realistic ``pixel_sigma``: an underestimate makes good fits fail.
        initial: keyword-only; ``(R_CW, t_CW, f_px)`` to start from instead
            of the RAC solution, e.g. the solution for slightly different
            image points (the ellipse-centre correction re-solves this way).
            It must be close: LM finds the minimum nearest to its start.
        **rac_kwargs: keyword-only tolerances passed to :func:`solve_rac`
            (ignored with ``initial``).

    Returns:
        ``(R_CW, t_CW, f_px, cov)``: rotation W -> C (3, 3), translation (3,)
        in metres (world origin in C), focal length in px, and the 7x7
        covariance ``cov = sigma^2 (J^T J)^-1`` of the state ordered

            [d_x, d_y, d_z (rad), t_x, t_y, t_z (m), f (px)],

        where ``d`` is the rotation-vector error *in the camera frame C*,
        left-multiplied: ``R_CW_true = expm([d]x) @ R_CW_est``
        (``d = R_to_rotvec(R_CW_true @ R_CW_est.T)``), and the translation and
        focal errors are additive (``t_true = t_est + dt``).
        For the body attitude R_WA = R_CW^T R_CA (fixed R_CA) the error is
        ``R_WA_true = expm([e]x) R_WA_est`` with ``e = -R_CW_est.T @ d``, so its
        covariance in the world frame is ``R_CW.T @ cov[:3, :3] @ R_CW``; as a
        body-frame (right) error ``R_WA_true = R_WA_est expm([e_A]x)`` it is
        ``e_A = -R_CA.T @ d`` with covariance ``R_CA.T @ cov[:3, :3] @ R_CA``.

    Raises:
        ValueError: everything :func:`solve_rac` raises; bad ``pixel_sigma``;
            a singular / ill-conditioned normal matrix (degenerate geometry);
            a reprojection error inconsistent with ``pixel_sigma`` (see
            ``gate_probability``);
            no convergence within ``max_iter``; a solution with f <= 0 or a
            point behind the camera.
    """
    W, I, pp = _check_correspondences(world_xy, image_uv, principal_point)
    if pixel_sigma is not None:
        pixel_sigma = validate.positive(pixel_sigma, "pixel_sigma")
    if not validate.is_int(max_iter) or max_iter < 1:
        raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")
    max_cond = validate.positive(max_cond, "max_cond")
    if gate_probability is not None:
        gate_probability = validate.positive(gate_probability, "gate_probability")
        if gate_probability >= 1.0:
            raise ValueError(f"gate_probability must be in (0, 1), got {gate_probability!r}")

    if initial is None:
        R, t, f = solve_rac(W, I, pp, **rac_kwargs)
    else:
        R, t, f = _check_initial(initial)
    return _refine(W, I, pp, pixel_sigma, R, t, f, max_iter=max_iter, max_cond=max_cond,
                   gate_probability=gate_probability)


_EYE7 = np.eye(7)


def _refine(W: np.ndarray, I: np.ndarray, pp: np.ndarray, pixel_sigma: float | None, R: np.ndarray, t: np.ndarray,
            f: float, *, max_iter: int = 30, max_cond: float = 1e12, gate_probability: float | None = GATE_PROBABILITY):
    """:func:`solve_refined` on checked input, from the pose (R, t, f): W, I
    (N, 2) finite float arrays (N >= 5), pp (2,), pixel_sigma > 0 or None
    (the gate is used only with a pixel_sigma)."""
    n = W.shape[0]

    # Levenberg-Marquardt on x = [d (3), t (3), f], R <- expm([d]x) R.
    # Normal equations in Marquardt's scaling: columns of J divided by their
    # norms D, so (J^T J)_n has a unit diagonal and the damping lam acts
    # evenly on radians, metres and pixels.
    r, _, J = _residuals_and_jacobian(W, I, pp, R, t, f)
    cost = float(r @ r)
    lam = 1e-6
    converged = False
    for _ in range(max_iter):
        D = np.sqrt(np.einsum("ij,ij->j", J, J))
        if (D <= 0.0).any():
            raise ValueError("degenerate configuration: a parameter does not affect the residuals")
        Jn = J / D
        An = Jn.T @ Jn
        gn = Jn.T @ r
        while True:
            step_n = np.linalg.solve(An + lam * _EYE7, -gn)
            # Decrease predicted by the linear model. Below the rounding level
            # of the cost (relative 1e-12, or residuals ~1e-12 px with exact
            # data) there is nothing left to gain: converged.
            predicted = -(2.0 * gn @ step_n + step_n @ An @ step_n)
            if predicted <= 1e-12 * cost + 1e-24 * n:
                converged = True
                break
            step = step_n / D
            R_new = rotvec_to_R(step[:3]) @ R
            t_new = t + step[3:6]
            f_new = f + step[6]
            r_new, z_new, parts = _residuals(W, I, pp, R_new, t_new, f_new)
            cost_new = float(r_new @ r_new)
            if f_new > 0.0 and (z_new > 0.0).all() and cost_new < cost:
                break
            lam *= 10.0
            if lam > 1e12:
                # Not even a tiny gradient step lowers the cost: the gradient
                # is zero to rounding, i.e. we are at the minimum.
                converged = True
                break
        if converged:
            break
        decrease = cost - cost_new
        R, t, f, cost = R_new, t_new, f_new, cost_new
        r, J = r_new, _jacobian(parts)  # (the residuals at the accepted step are those of the trial)
        lam = max(lam * 0.1, 1e-12)
        if decrease <= 1e-10 * cost:  # relative cost change negligible
            converged = True
            break
    if not converged:
        raise ValueError(f"Levenberg-Marquardt did not converge in {max_iter} iterations")
    R = _nearest_rotation(R)

    # Covariance (Gauss-Newton approximation) at the solution.
    r, z, J = _residuals_and_jacobian(W, I, pp, R, t, f)
    if (z <= 0.0).any():
        raise ValueError("refinement put a point behind the camera")
    D = np.sqrt(np.einsum("ij,ij->j", J, J))
    Jn = J / D
    ev, V = np.linalg.eigh(Jn.T @ Jn)
    if not (ev[0] > 0.0) or ev[-1] / ev[0] > max_cond:
        cond = ev[-1] / ev[0] if ev[0] > 0.0 else np.inf
        raise ValueError(f"degenerate configuration: normal matrix condition number {cond:.2e} > {max_cond:.1e}")
    rss = float(r @ r)
    if pixel_sigma is None:
        sigma2 = rss / (2 * n - 7)  # unbiased residual variance, 7 parameters
    else:
        sigma2 = pixel_sigma**2
        if gate_probability is not None and rss / sigma2 > chi2_quantile(gate_probability, 2 * n - 7):
            raise ValueError(
                f"reprojection error inconsistent with pixel_sigma={pixel_sigma} px: RMS "
                f"{np.sqrt(rss / (2 * n)):.3g} px (wrong local minimum, an outlier, or sigma too small)"
            )
    # cov = sigma^2 (J^T J)^-1 = sigma^2 D^-1 (Jn^T Jn)^-1 D^-1
    cov = sigma2 * ((V / ev) @ V.T) / np.outer(D, D)
    cov = 0.5 * (cov + cov.T)
    return R, t, float(f), cov


# --------------------------------------------------------------------------
# OpenCV reference
# --------------------------------------------------------------------------


def solve_pnp_known_f(world_xy, image_uv, f_px, principal_point):
    """Reference pose with a *known* focal length: OpenCV IPPE then LM.

    ``cv2.solvePnP(..., flags=cv2.SOLVEPNP_IPPE)`` (planar target) followed by
    ``cv2.solvePnPRefineLM``; no distortion.

    Args:
        world_xy: (N, 2) target-plane points in metres, frame W (z_W = 0), N >= 4.
        image_uv: (N, 2) pixel coordinates.
        f_px: focal length in pixels (> 0, square pixels).
        principal_point: (c_x, c_y) in pixels.

    Returns:
        ``(R_CW, t_CW)``: (3, 3) rotation W -> C and (3,) translation in metres.

    Raises:
        ValueError: bad shapes, non-finite input, fewer than 4 points,
            ``f_px <= 0``, or OpenCV failing to find a pose.
    """
    import cv2

    W, I, pp = _check_correspondences(world_xy, image_uv, principal_point, min_points=4)
    f = validate.positive(f_px, "f_px")
    obj = np.column_stack([W, np.zeros(W.shape[0])])
    K = np.array([[f, 0.0, pp[0]], [0.0, f, pp[1]], [0.0, 0.0, 1.0]])
    try:
        ok, rvec, tvec = cv2.solvePnP(obj, I, K, None, flags=cv2.SOLVEPNP_IPPE)
    except cv2.error as exc:
        raise ValueError(f"cv2.solvePnP failed: {exc}") from exc
    if not ok:
        raise ValueError("cv2.solvePnP (IPPE) found no pose")
    rvec, tvec = cv2.solvePnPRefineLM(obj, I, K, None, rvec, tvec)
    R, _ = cv2.Rodrigues(rvec)
    return R, tvec.reshape(3)
