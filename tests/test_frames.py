"""landsim.frames against an independent implementation: SciPy's
``scipy.spatial.transform.Rotation`` (``"ZYX"`` upper case is intrinsic
Z-Y-X, landsim's yaw-pitch-roll) and NumPy's cross product.

SciPy's quaternions are scalar last ``(x, y, z, w)``; landsim's are scalar
first ``(w, x, y, z)``: :func:`_wxyz` converts. Rotations are compared by the
angle of ``R_a^T R_b`` (rad), through SciPy, so that a wrong landsim function
cannot hide behind another.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from landsim.frames import (
    R_to_euler,
    R_to_quat,
    R_to_rotvec,
    cross3,
    euler_to_R,
    is_rotation,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_to_R,
    rot_x,
    rot_y,
    rot_z,
    rotvec_to_R,
    skew,
    wrap_deg,
    wrap_pi,
)

#: double-precision rounding of these functions (measured <= 6e-16 on elements)
TOL = 1e-13


def _wxyz(q_xyzw) -> np.ndarray:
    x, y, z, w = q_xyzw
    return np.array([w, x, y, z])


def _xyzw(q_wxyz) -> np.ndarray:
    w, x, y, z = q_wxyz
    return np.array([x, y, z, w])


def _angle_between(R_a, R_b) -> float:
    """Angle (rad) of the rotation R_a^T R_b, by SciPy."""
    return float(Rotation.from_matrix(np.asarray(R_a).T @ np.asarray(R_b)).magnitude())


def _same_quaternion(q, q_ref) -> bool:
    """q equals q_ref or -q_ref (the same rotation) to TOL."""
    q, q_ref = np.asarray(q, dtype=float), np.asarray(q_ref, dtype=float)
    return bool(np.allclose(q, q_ref, rtol=0, atol=TOL) or np.allclose(q, -q_ref, rtol=0, atol=TOL))


def _random_euler(rng, n):
    return np.column_stack([rng.uniform(-math.pi, math.pi, n), rng.uniform(-math.pi / 2, math.pi / 2, n),
                            rng.uniform(-math.pi, math.pi, n)])


# ----------------------------------------------------------------- Euler angles
def test_elementary_rotations_are_scipys():
    for a in np.linspace(-4.0, 4.0, 17):
        for f, axis in ((rot_x, "x"), (rot_y, "y"), (rot_z, "z")):
            np.testing.assert_allclose(f(a), Rotation.from_euler(axis, a).as_matrix(), rtol=0, atol=TOL)


def test_euler_to_R_is_intrinsic_zyx():
    rng = np.random.default_rng(0)
    for yaw, pitch, roll in _random_euler(rng, 500):
        R = euler_to_R(yaw, pitch, roll)
        np.testing.assert_allclose(R, Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix(), rtol=0, atol=TOL)
        np.testing.assert_allclose(R, rot_z(yaw) @ rot_y(pitch) @ rot_x(roll), rtol=0, atol=TOL)  # DESIGN.md


def test_R_to_euler_is_scipys_away_from_gimbal_lock():
    rng = np.random.default_rng(1)
    for R in Rotation.random(500, random_state=rng):
        ypr = np.array(R_to_euler(R.as_matrix()))
        ref = R.as_euler("ZYX")
        assert abs(ref[1]) < math.pi / 2 - 1e-4  # (random rotations: none near the lock)
        np.testing.assert_allclose(ypr, ref, rtol=0, atol=1e-12)
        assert -math.pi / 2 <= ypr[1] <= math.pi / 2 and abs(ypr[0]) <= math.pi and abs(ypr[2]) <= math.pi


#: distance of the pitch from +-90 deg (rad): exactly at the lock, and within 1e-6 rad of it
_NEAR_LOCK = [0.0, 1e-15, 1e-12, 1e-9, 1e-7, 5e-7, 1e-6]


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["+90", "-90"])
@pytest.mark.parametrize("delta_rad", _NEAR_LOCK)
def test_R_to_euler_near_gimbal_lock_gives_back_the_rotation(sign, delta_rad):
    """Near +-90 deg pitch yaw and roll are not separable, but the angles
    returned must still give the input rotation, and the pitch itself is well
    defined: both to 1e-12 rad (a well-conditioned decomposition: 5e-16)."""
    rng = np.random.default_rng(2)
    pitch = sign * (math.pi / 2 - delta_rad)
    worst, worst_pitch = 0.0, 0.0
    for yaw, roll in rng.uniform(-math.pi, math.pi, (200, 2)):
        R = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()  # built by SciPy, not by euler_to_R
        yaw_o, pitch_o, roll_o = R_to_euler(R)
        worst_pitch = max(worst_pitch, abs(pitch_o - pitch))
        worst = max(worst, _angle_between(R, Rotation.from_euler("ZYX", [yaw_o, pitch_o, roll_o]).as_matrix()))
    assert worst_pitch <= 1e-12, f"pitch {sign:+.0f} * (90 deg - {delta_rad:g} rad): pitch off by {worst_pitch:.3g} rad"
    assert worst <= 1e-12, f"pitch {sign:+.0f} * (90 deg - {delta_rad:g} rad): rotation off by {worst:.3g} rad"


# ------------------------------------------------------------------ quaternions
def _branch(R) -> str:
    """The branch of R_to_quat that ``R`` takes (its own conditions)."""
    if np.trace(R) > 0.0:
        return "trace"
    if R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        return "x"
    return "y" if R[1, 1] > R[2, 2] else "z"


def _branch_cases():
    """Rotations for each branch of R_to_quat: random, plus angles near pi about each axis and near the switch."""
    rng = np.random.default_rng(3)
    cases = [R.as_matrix() for R in Rotation.random(400, random_state=rng)]
    for axis in np.eye(3):
        for angle in (math.pi, math.pi - 1e-9, math.pi - 0.3, 2 * math.pi / 3 + 1e-9, 2 * math.pi / 3 - 1e-9):
            tilt = Rotation.from_rotvec(0.05 * rng.standard_normal(3))
            cases.append((tilt * Rotation.from_rotvec(angle * axis)).as_matrix())
            cases.append(Rotation.from_rotvec(angle * axis).as_matrix())
    return cases


def test_R_to_quat_on_all_four_branches():
    seen = {"trace": 0, "x": 0, "y": 0, "z": 0}
    for R in _branch_cases():
        seen[_branch(R)] += 1
        q = R_to_quat(R)
        ref = _wxyz(Rotation.from_matrix(R).as_quat(canonical=True))  # canonical: w >= 0
        assert q[0] >= 0.0 and abs(np.linalg.norm(q) - 1.0) < TOL
        if abs(ref[0]) > 1e-9:
            np.testing.assert_allclose(q, ref, rtol=0, atol=TOL)
        else:  # angle pi: q and -q both have w = 0
            assert _same_quaternion(q, ref)
        np.testing.assert_allclose(quat_to_R(q), R, rtol=0, atol=TOL)
    assert all(n >= 50 for n in seen.values()), seen


def test_quat_to_R_is_scipys():
    rng = np.random.default_rng(4)
    for R in Rotation.random(300, random_state=rng):
        q = _wxyz(R.as_quat())
        np.testing.assert_allclose(quat_to_R(q), R.as_matrix(), rtol=0, atol=TOL)
        np.testing.assert_allclose(quat_to_R(-q), R.as_matrix(), rtol=0, atol=TOL)
        np.testing.assert_allclose(quat_to_R(3.7 * q), R.as_matrix(), rtol=0, atol=TOL)  # normalised
        np.testing.assert_allclose(quat_to_R(tuple(q), normalise=False), R.as_matrix(), rtol=0, atol=TOL)


def test_quat_multiply_is_scipys_composition():
    rng = np.random.default_rng(5)
    P, Q = Rotation.random(300, random_state=rng), Rotation.random(300, random_state=rng)
    for p, q in zip(P, Q):
        pq = quat_multiply(_wxyz(p.as_quat()), _wxyz(q.as_quat()))
        assert _same_quaternion(pq, _wxyz((p * q).as_quat()))
        np.testing.assert_allclose(quat_to_R(pq), p.as_matrix() @ q.as_matrix(), rtol=0, atol=TOL)
    # the Hamilton product is not commutative: i * j = k, j * i = -k
    assert quat_multiply((0, 1, 0, 0), (0, 0, 1, 0)) == (0, 0, 0, 1)
    assert quat_multiply((0, 0, 1, 0), (0, 1, 0, 0)) == (0, 0, 0, -1)


def _rotvecs():
    """Rotation vectors (rad) of every size: the small-angle branches (|w| < 1e-8), ordinary ones, near and at pi."""
    rng = np.random.default_rng(6)
    axes = rng.standard_normal((60, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.r_[0.0, 1e-14, 1e-10, 5e-9, 1e-8, 2e-8, 1e-6, 1e-3, rng.uniform(0.0, math.pi, 40), math.pi - 1e-6, math.pi]
    return [a * axes[k % len(axes)] for k, a in enumerate(angles)] + [np.zeros(3)]


def test_quat_exp_is_scipys_from_rotvec():
    for w in _rotvecs():
        q = np.array(quat_exp(w))
        np.testing.assert_allclose(q, _wxyz(Rotation.from_rotvec(w).as_quat()), rtol=0, atol=TOL)
        assert abs(np.linalg.norm(q) - 1.0) < TOL
    # beyond pi (w < 0: the same rotation as the short way round)
    w = np.array([0.0, 0.0, 1.5 * math.pi])
    assert _same_quaternion(quat_exp(w), _wxyz(Rotation.from_rotvec(w).as_quat()))


def test_quat_log_is_scipys_as_rotvec():
    for w in _rotvecs():
        R = Rotation.from_rotvec(w)
        q = _wxyz(R.as_quat())
        for qq in (q, -q):  # both signs: the short way round, angle in [0, pi]
            v = quat_log(qq)
            if np.linalg.norm(w) < math.pi - 1e-3:
                np.testing.assert_allclose(v, R.as_rotvec(), rtol=0, atol=TOL)
            else:  # at pi, w and -w are the same rotation
                assert np.linalg.norm(v) <= math.pi + TOL
                assert _angle_between(Rotation.from_rotvec(v).as_matrix(), R.as_matrix()) < 1e-9
    # small rotation vectors keep their relative precision (the filter's error states)
    w = np.array([3e-13, -1e-13, 2e-13])
    np.testing.assert_allclose(quat_log(quat_exp(w)), w, rtol=1e-12, atol=0)


def test_rotvec_to_R_and_back_are_scipys():
    for w in _rotvecs():
        R = rotvec_to_R(w)
        np.testing.assert_allclose(R, Rotation.from_rotvec(w).as_matrix(), rtol=0, atol=TOL)
        v = R_to_rotvec(R)
        if np.linalg.norm(w) < math.pi - 1e-3:
            np.testing.assert_allclose(v, Rotation.from_matrix(R).as_rotvec(), rtol=0, atol=1e-12)
            np.testing.assert_allclose(v, w, rtol=0, atol=1e-12)
        else:
            assert np.linalg.norm(v) <= math.pi + TOL
            assert _angle_between(Rotation.from_rotvec(v).as_matrix(), R) < 1e-8
    # small angles keep full relative precision through the matrix
    w = np.array([2e-11, -3e-11, 1e-11])
    np.testing.assert_allclose(R_to_rotvec(rotvec_to_R(w)), w, rtol=1e-4, atol=0)
    for bad in ([np.nan, 0.0, 0.0], [1.0, 2.0]):
        with pytest.raises(ValueError):
            rotvec_to_R(bad)
    with pytest.raises(ValueError):
        R_to_rotvec(np.full((3, 3), np.inf))


def test_skew_and_cross3_are_numpys_cross_product():
    rng = np.random.default_rng(7)
    for v, u in rng.standard_normal((200, 2, 3)):
        np.testing.assert_allclose(skew(v) @ u, np.cross(v, u), rtol=0, atol=1e-14)
        np.testing.assert_array_equal(skew(v).T, -skew(v))
        np.testing.assert_allclose(cross3(v, u), np.cross(v, u), rtol=0, atol=1e-14)
    # the exponential of [w]x is the rotation of w (SciPy)
    w = np.array([0.3, -0.4, 1.2])
    K = skew(w)
    expm = sum(np.linalg.matrix_power(K, n) / math.factorial(n) for n in range(30))
    np.testing.assert_allclose(expm, Rotation.from_rotvec(w).as_matrix(), rtol=0, atol=1e-13)


def test_is_rotation():
    rng = np.random.default_rng(8)
    for R in Rotation.random(100, random_state=rng):
        M = R.as_matrix()
        assert is_rotation(M)
        assert not is_rotation(-M)  # det -1
        assert not is_rotation(M @ np.diag([1.0, 1.0, -1.0]))  # a reflection
        assert not is_rotation(1.001 * M)
    assert is_rotation(np.eye(3) + 1e-8) and not is_rotation(np.eye(3) + 1e-4)


# ------------------------------------------------------------------- angle wrap
def test_wrap_pi_and_wrap_deg_match_an_independent_wrap():
    """Against atan2(sin a, cos a) (SciPy-free, range (-pi, pi]), with the
    half-open range [-pi, pi) / [-180, 180) at the boundary."""
    rng = np.random.default_rng(9)
    a = np.r_[rng.uniform(-50.0, 50.0, 2000), 0.0, 1e-300, -1e-300, math.pi - 1e-12, -math.pi + 1e-12, 7.0, -7.0]
    w = wrap_pi(a)
    assert np.all(w >= -math.pi) and np.all(w < math.pi)
    ref = np.arctan2(np.sin(a), np.cos(a))
    np.testing.assert_allclose(w, ref, rtol=0, atol=1e-12 * max(1.0, float(np.abs(a).max())))
    turns = (a - w) / (2 * math.pi)
    np.testing.assert_allclose(turns, np.round(turns), rtol=0, atol=1e-12)
    assert all(float(wrap_pi(float(x))) == wi for x, wi in zip(a[:50], w[:50]))  # a scalar as in an array
    for edge in (3 * math.pi, -3 * math.pi):  # the boundary up to rounding: -pi, or just below pi
        assert -math.pi <= wrap_pi(edge) < math.pi and abs(abs(wrap_pi(edge)) - math.pi) < 1e-12
    assert wrap_pi(math.pi) == -math.pi and wrap_pi(-math.pi) == -math.pi

    d = np.r_[rng.uniform(-2000.0, 2000.0, 2000), 0.0, 179.999999, -179.999999, 359.0, -359.0]
    wd = np.array([wrap_deg(float(x)) for x in d])
    assert np.all(wd >= -180.0) and np.all(wd < 180.0)
    np.testing.assert_allclose(wd, np.degrees(np.arctan2(np.sin(np.radians(d)), np.cos(np.radians(d)))), rtol=0, atol=1e-9)
    for edge, expected in ((180.0, -180.0), (-180.0, -180.0), (540.0, -180.0), (360.0, 0.0), (-360.0, 0.0), (190.0, -170.0)):
        assert wrap_deg(edge) == expected
