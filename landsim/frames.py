"""Rotations and frame conversions shared by every module.

Conventions (see DESIGN.md, "Frames and conventions"):

* ``R_<to><from>`` maps vectors: ``p_W = R_WA @ p_A``.
* Attitude is yaw psi, pitch theta, roll phi, intrinsic Z-Y-X:
  ``R_WA = Rz(psi) @ Ry(theta) @ Rx(phi)`` (the paper's eq. 5 and 11).
* Quaternions are stored scalar first, ``q = (w, x, y, z)``, unit norm,
  ``w >= 0`` after normalisation, and represent the same rotation as ``R``.
* Frames: W runway (x along landing direction, y right, z down, origin at the
  target centre on the ground); A body (x fwd, y right, z down); C camera
  (OpenCV: x right, y down, z along the optical axis); N local north-east-down.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "rot_x",
    "rot_y",
    "rot_z",
    "euler_to_R",
    "R_to_euler",
    "quat_to_R",
    "R_to_quat",
    "quat_multiply",
    "quat_exp",
    "quat_log",
    "skew",
    "rotvec_to_R",
    "R_to_rotvec",
    "wrap_pi",
    "wrap_deg",
    "is_rotation",
    "cross3",
    "R_CV_GL",
]


def rot_x(angle_rad: float) -> np.ndarray:
    """Rotation by ``angle_rad`` about x (active, right-handed), shape (3, 3)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle_rad: float) -> np.ndarray:
    """Rotation by ``angle_rad`` about y (active, right-handed), shape (3, 3)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle_rad: float) -> np.ndarray:
    """Rotation by ``angle_rad`` about z (active, right-handed), shape (3, 3)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_to_R(yaw_rad: float, pitch_rad: float, roll_rad: float) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)``: body-to-reference rotation, (3, 3)."""
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    cr, sr = np.cos(roll_rad), np.sin(roll_rad)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def R_to_euler(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`euler_to_R`: ``(yaw, pitch, roll)`` in radians.

    Pitch is in [-pi/2, pi/2] (the solution with cos(pitch) >= 0, which is the
    physical one for an aircraft; the paper's eq. 12-14 make the same choice).
    Near pitch = +-90 deg (within 1.4e-3 rad) yaw and roll are barely
    separable and ``arcsin(-R20)`` is ill-conditioned, so there the angles come
    from the sequential decomposition -- yaw = atan2(R10, R00), then pitch and
    roll from ``Rz(yaw)^T R = Ry(pitch) Rx(roll)`` -- which gives back ``R`` to
    rounding at any pitch (at exactly +-90 deg any yaw serves). Elsewhere the
    direct formulas are used (the two agree there to rounding).
    """
    R = np.asarray(R, dtype=float)
    if abs(R[2, 0]) > 1.0 - 1e-6:
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
        cy, sy = np.cos(yaw), np.sin(yaw)
        # M = Rz(yaw)^T R = Ry(pitch) Rx(roll): M00 = cos p, M20 = -sin p, M11 = cos r, M12 = -sin r
        m00 = cy * R[0, 0] + sy * R[1, 0]
        m11 = -sy * R[0, 1] + cy * R[1, 1]
        m12 = -sy * R[0, 2] + cy * R[1, 2]
        pitch = float(np.arctan2(-R[2, 0], m00))
        roll = float(np.arctan2(-m12, m11))
        return yaw, pitch, roll
    pitch = float(np.arcsin(-R[2, 0]))
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    roll = float(np.arctan2(R[2, 1], R[2, 2]))
    return yaw, pitch, roll


def quat_to_R(q, *, normalise: bool = True) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion ``(w, x, y, z)``.

    With ``normalise=False`` the quaternion is taken as unit already (4 floats
    or an array; no division by its norm: the filter's hot path).
    """
    if normalise:
        w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    else:
        w, x, y, z = q
    return np.array(
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    )


def R_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of a rotation matrix."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array([(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s])
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = np.array([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s])
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = np.array([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return -q if q[0] < 0.0 else q


def quat_multiply(p, q) -> tuple[float, float, float, float]:
    """Hamilton product ``p * q`` of ``(w, x, y, z)`` quaternions, as 4 floats:
    ``quat_to_R(p * q) == quat_to_R(p) @ quat_to_R(q)``."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


def quat_exp(rotvec) -> tuple[float, float, float, float]:
    """Quaternion ``(w, x, y, z)`` of the rotation vector ``rotvec`` (rad), as 4 floats."""
    x, y, z = float(rotvec[0]), float(rotvec[1]), float(rotvec[2])
    n2 = x * x + y * y + z * z
    if n2 > 1e-16:
        n = math.sqrt(n2)
        s = math.sin(0.5 * n) / n
        return math.cos(0.5 * n), s * x, s * y, s * z
    return 1.0 - n2 / 8.0, 0.5 * x, 0.5 * y, 0.5 * z  # Taylor, exact to O(n^3)


def quat_log(q) -> np.ndarray:
    """Rotation vector (3,) of a unit quaternion, angle in [0, pi]."""
    w, x, y, z = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    if w < 0.0:  # q and -q are the same rotation; take the short way
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return np.array([2.0 * x, 2.0 * y, 2.0 * z])
    k = 2.0 * math.atan2(s, w) / s
    return np.array([k * x, k * y, k * z])


def skew(v) -> np.ndarray:
    """[v]x, (3, 3): ``[v]x @ u = v x u``."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _as_vector3(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers, got {v!r}")
    return a


def rotvec_to_R(rotvec) -> np.ndarray:
    """Rotation matrix ``expm([w]x)`` (3, 3) of a rotation vector ``w`` (3,), rad (Rodrigues).

    Raises:
        ValueError: if ``rotvec`` is not 3 finite numbers.
    """
    w = _as_vector3(rotvec, "rotvec")
    theta = float(np.sqrt(w @ w))
    K = skew(w)
    if theta < 1e-8:  # second-order series, exact to rounding at this size
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + (np.sin(theta) / theta) * K + ((1.0 - np.cos(theta)) / theta**2) * K @ K


def R_to_rotvec(R) -> np.ndarray:
    """Rotation vector ``w`` (3,), rad, ``|w| <= pi``, with ``expm([w]x) = R``.

    Uses the quaternion of ``R`` so that small angles keep full precision.

    Raises:
        ValueError: if ``R`` is not a finite (3, 3) array.
    """
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ValueError(f"R must be a finite (3, 3) array, got shape {R.shape}")
    q = R_to_quat(R)
    s = float(np.linalg.norm(q[1:]))
    if s < 1e-12:
        return 2.0 * q[1:] / max(q[0], 1e-300)
    angle = 2.0 * np.arctan2(s, q[0])
    return q[1:] * (angle / s)


def wrap_pi(angle_rad):
    """Wrap an angle (or array of angles) to [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


def wrap_deg(angle_deg: float) -> float:
    """Wrap an angle in degrees to [-180, 180)."""
    return (angle_deg + 180.0) % 360.0 - 180.0


#: Camera-frame change between OpenCV (x right, y down, z forward) and OpenGL
#: (x right, y up, z backward): ``p_GL = R_CV_GL @ p_CV`` and, since it is its
#: own inverse, ``p_CV = R_CV_GL @ p_GL``. The renderer is the only user.
R_CV_GL = np.diag([1.0, -1.0, -1.0])


_EYE3 = np.eye(3)
_ROTATION_TOL = 1e-6 + 1e-5 * _EYE3  # as np.allclose(R R^T, I, atol=1e-6), element by element


def is_rotation(R: np.ndarray) -> bool:
    """True if the (3, 3) array ``R`` is a rotation: orthonormal to 1e-6 and
    det R > 0. Cheap (scalar determinant): it runs for every camera pose."""
    if not (np.abs(R @ R.T - _EYE3) <= _ROTATION_TOL).all():
        return False
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) > 0.0


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for two (3,) vectors, in scalar arithmetic (cheaper than np.cross)."""
    (a0, a1, a2), (b0, b1, b2) = np.asarray(a).tolist(), np.asarray(b).tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
