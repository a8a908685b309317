"""Rotation helpers: conventions against independent constructions, round trips, the exp map and dexp⁻¹."""

import math
from fractions import Fraction

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fmu_plant import rotations as rot


def _Rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _Ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _Rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _random_quaternions(n, seed=0):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return [tuple(float(c) for c in row / np.linalg.norm(row)) for row in q]


def _random_euler(n, seed=1):
    rng = np.random.default_rng(seed)
    return [
        (float(rng.uniform(-math.pi, math.pi)), float(rng.uniform(-1.5, 1.5)), float(rng.uniform(-math.pi, math.pi)))
        for _ in range(n)
    ]


def test_euler_to_matrix_is_rz_ry_rx():
    for roll, pitch, yaw in _random_euler(50):
        expected = _Rz(yaw) @ _Ry(pitch) @ _Rx(roll)
        np.testing.assert_allclose(rot.euler_to_matrix((roll, pitch, yaw)), expected, atol=1e-15)


def test_quaternion_convention_matches_scipy_and_body_to_world():
    for q in _random_quaternions(50):
        w, x, y, z = q
        expected = Rotation.from_quat([x, y, z, w]).as_matrix()
        R = np.array(rot.quat_to_matrix(q))
        np.testing.assert_allclose(R, expected, atol=1e-15)
        # x_W = q ⊗ (0, x_B) ⊗ q*
        v = (0.3, -1.2, 0.7)
        qv = rot.quat_multiply(rot.quat_multiply(q, (0.0,) + v), rot.quat_conjugate(q))
        np.testing.assert_allclose(qv[1:], R @ v, atol=1e-15)
        assert abs(qv[0]) < 1e-15


def test_euler_to_quat_matches_matrix():
    for e in _random_euler(50):
        q = rot.euler_to_quat(e)
        assert math.sqrt(sum(c * c for c in q)) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(rot.quat_to_matrix(q), rot.euler_to_matrix(e), atol=1e-15)
        roll, pitch, yaw = e
        ref = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat(scalar_first=True)
        assert abs(abs(np.dot(ref, q)) - 1.0) < 1e-15


def test_matrix_euler_round_trip():
    for e in _random_euler(200, seed=3):
        back = rot.matrix_to_euler(rot.euler_to_matrix(e))
        np.testing.assert_allclose(back, e, atol=1e-13)
        np.testing.assert_allclose(rot.quat_to_euler(rot.euler_to_quat(e)), e, atol=1e-13)


@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2, math.pi / 2 - 1e-12, -math.pi / 2 + 1e-13])
@pytest.mark.parametrize("roll, yaw", [(0.4, 0.0), (0.4, -1.1), (-2.9, 2.5)])
def test_euler_near_gimbal_lock_reproduces_the_rotation(roll, pitch, yaw):
    R = rot.euler_to_matrix((roll, pitch, yaw))
    r, p, y = rot.matrix_to_euler(R)
    assert p == pytest.approx(pitch, abs=1e-7)
    np.testing.assert_allclose(rot.euler_to_matrix((r, p, y)), R, atol=1e-9)
    if math.cos(pitch) < rot.GIMBAL_LOCK_THRESHOLD:
        assert y == 0.0


def test_matrix_to_quat_all_branches():
    # near-identity, and rotations by ~π about each axis (each Shepperd pivot)
    cases = [(0.1, 0.2, -0.3), (3.1, 0.0, 0.0), (0.0, 3.1, 0.05), (0.02, 0.0, 3.13), (math.pi, 0.0, 0.0)]
    cases += [tuple(float(c) for c in v) for v in np.random.default_rng(4).normal(size=(50, 3))]
    for theta in cases:
        R = rot.so3_exp(theta)
        q = rot.matrix_to_quat(R)
        assert q[0] >= 0.0
        assert math.sqrt(sum(c * c for c in q)) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(rot.quat_to_matrix(q), R, atol=2e-15)


def test_exp_log_round_trip_and_scipy():
    rng = np.random.default_rng(5)
    directions = [d / np.linalg.norm(d) for d in rng.normal(size=(6, 3))]
    vectors = [d * a for d, a in zip(directions, (1e-12, 1e-9, 1e-5, 0.1, 1.0, 3.0))]  # angles below π
    vectors += [np.array([0.0, 0.0, 0.0]), np.array([math.pi - 1e-9, 0.0, 0.0])]
    for v in vectors:
        theta = tuple(float(c) for c in v)
        q = rot.quat_exp(theta)
        assert math.sqrt(sum(c * c for c in q)) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(rot.so3_exp(theta), Rotation.from_rotvec(v).as_matrix(), atol=1e-15)
        back = rot.quat_log(q)
        np.testing.assert_allclose(back, theta, rtol=1e-12, atol=1e-15)


def test_quat_normalize_refuses_zero():
    with pytest.raises(ValueError):
        rot.quat_normalize((0.0, 0.0, 0.0, 0.0))


def _c_exact(a):
    """(1 - x cot x) / a², x = a/2, in exact rational arithmetic (Taylor series of sin and cos)."""
    if a == 0.0:
        return Fraction(1, 12)
    x = Fraction(a) / 2
    sin_x, cos_x, term = Fraction(0), Fraction(0), Fraction(1)
    for k in range(60):  # term = x^k / k!
        if k % 2 == 0:
            cos_x += term if k % 4 == 0 else -term
        else:
            sin_x += term if k % 4 == 1 else -term
        term = term * x / (k + 1)
    return (1 - x * cos_x / sin_x) / Fraction(a) ** 2


@pytest.mark.parametrize("a", [0.0, 1e-9, 1e-4, 0.01, 0.0999, 0.1, 0.1001, 0.5, 1.0, 2.5, 5.0])
def test_dexpinv_coefficient_against_exact_arithmetic(a):
    assert rot.dexpinv_coefficient(a) == pytest.approx(float(_c_exact(a)), rel=4e-16)


@pytest.mark.parametrize("scale", [1e-3, 0.05, 0.5, 2.0])
def test_dexpinv_is_the_body_rate_chart(scale):
    """d/ds R0 exp(Θ(s)) = R0 exp(Θ) S(ω) when Θ̇ = dexpinv(Θ, ω), by central differences."""
    rng = np.random.default_rng(6)
    for _ in range(5):
        theta = tuple(float(c) for c in rng.normal(size=3) * scale)
        w = tuple(float(c) for c in rng.normal(size=3))
        theta_dot = rot.dexpinv(theta, w)
        eps = 1e-6
        plus = np.array(rot.so3_exp(tuple(t + eps * d for t, d in zip(theta, theta_dot))))
        minus = np.array(rot.so3_exp(tuple(t - eps * d for t, d in zip(theta, theta_dot))))
        R = np.array(rot.so3_exp(theta))
        S = R.T @ (plus - minus) / (2 * eps)
        np.testing.assert_allclose(S, np.array(rot.skew(w)), atol=1e-8)


def test_cross_dot_skew():
    a, b = (1.0, -2.0, 0.5), (0.3, 0.7, -1.1)
    np.testing.assert_allclose(rot.cross(a, b), np.cross(a, b), atol=1e-15)
    assert rot.dot(a, b) == pytest.approx(float(np.dot(a, b)), abs=1e-15)
    np.testing.assert_allclose(np.array(rot.skew(a)) @ b, np.cross(a, b), atol=1e-15)
    np.testing.assert_allclose(rot.quat_rotate((1.0, 0.0, 0.0, 0.0), a), a)
