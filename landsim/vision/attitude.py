"""Aircraft attitude from the camera's pose: the paper's steps 3-4.

Zhang et al. 2018, sec. 2.3-2.4. With the camera pose ``R_CW`` (the paper's
R_{w-c}, eq. 7) and the camera-to-body rotation ``R_CA`` (the paper's R_{a-c},
eq. 8: p_C = R_CA p_A + T_CA), eq. 10-11 give

    R_WA = R_CW^-1 @ R_CA = R_CW.T @ R_CA = Rz(yaw) Ry(pitch) Rx(roll)

and eq. 12-14 the angles. ``R_CA`` comes from the gimbal / mount kinematics,
which live elsewhere (it is the paper's eq. 5-6 for a fixed mount).
"""

from __future__ import annotations

import numpy as np

from landsim import validate
from landsim.frames import R_to_euler

__all__ = ["attitude_from_camera"]


def attitude_from_camera(R_CW, R_CA, *, tol: float = 1e-6) -> tuple[float, float, float]:
    """Yaw, pitch, roll of the aircraft (radians) from the camera's rotation.

    Args:
        R_CW: (3, 3) rotation world W -> camera C (``p_C = R_CW p_W + t_CW``),
            e.g. from :func:`landsim.vision.solve_refined`.
        R_CA: (3, 3) rotation body A -> camera C (``p_C = R_CA p_A + T_CA``),
            from the gimbal angles / mount; given, not computed here.
        tol: keyword-only, tolerance for the orthonormality check.

    Returns:
        ``(yaw, pitch, roll)`` in radians with ``R_WA = R_CW.T @ R_CA =
        Rz(yaw) Ry(pitch) Rx(roll)`` (W: x landing direction, y right, z down;
        A: x fwd, y right, z down). Of the paper's two solutions (eq. 12:
        pitch_2 = pi - pitch_1) the one with cos(pitch) > 0 is returned, i.e.
        pitch in [-pi/2, pi/2], yaw and roll in (-pi, pi]. At pitch = +-90 deg
        (gimbal lock) yaw and roll are not separable; roll is then 0, as in
        :func:`landsim.frames.R_to_euler`.

    Raises:
        ValueError: if either matrix is not a finite proper rotation, or
            ``tol`` is not positive.
    """
    tol = validate.positive(tol, "tol")
    R_CW = validate.rotation(R_CW, "R_CW", tol=tol)
    R_CA = validate.rotation(R_CA, "R_CA", tol=tol)
    R = R_CW.T @ R_CA  # eq. 10-11: R_{a-w} = R_{w-c}^-1 R_{a-c}
    R31 = float(np.clip(R[2, 0], -1.0, 1.0))
    if abs(R31) > 1.0 - 1e-12:  # gimbal lock: cos(pitch) = 0
        return R_to_euler(R)
    # eq. 12: the two pitch solutions; keep the one with cos(pitch) > 0.
    pitch_1 = -np.arcsin(R31)
    pitch_2 = np.pi - pitch_1
    pitch = pitch_1 if np.cos(pitch_1) > 0.0 else pitch_2
    cp = np.cos(pitch)
    roll = np.arctan2(R[2, 1] / cp, R[2, 2] / cp)  # eq. 13 (the paper's lambda)
    yaw = np.arctan2(R[1, 0] / cp, R[0, 0] / cp)  # eq. 14 (the paper's phi)
    return float(yaw), float(pitch), float(roll)
