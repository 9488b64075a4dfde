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
    "wrap_pi",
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
    At pitch = +-90 deg yaw and roll are not separable; roll is then set to 0.
    """
    R = np.asarray(R, dtype=float)
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    if abs(R[2, 0]) > 1.0 - 1e-12:
        yaw = float(np.arctan2(-R[0, 1], R[1, 1]))
        return yaw, pitch, 0.0
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    roll = float(np.arctan2(R[2, 1], R[2, 2]))
    return yaw, pitch, roll


def quat_to_R(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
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


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p * q`` of ``(w, x, y, z)`` quaternions:
    ``quat_to_R(p * q) == quat_to_R(p) @ quat_to_R(q)``."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


def wrap_pi(angle_rad):
    """Wrap an angle (or array of angles) to [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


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
