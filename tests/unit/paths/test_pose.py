"""Pose coordinates: the SO(3) right Jacobian, key orientations, the twist, and bad inputs."""

from __future__ import annotations

from fractions import Fraction
from math import factorial

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import OperationalSpace, PathDefinitionError, PathDomainError, ShapeError
from pathtrack.paths import (
    ConstantOrientation,
    CylindricalCircle,
    FrenetCurve,
    KeyOrientations,
    PoseCoordinates,
    StraightLine,
)
from pathtrack.paths._so3 import jacobian_coefficients, right_jacobian_rate
from pathtrack.robot import difference
from tests._finite_diff import assert_close, numerical_jacobian
from tests.unit.paths.cases import BEND_3D

R0 = pin.exp3(np.array([0.4, -0.7, 0.2]))
R1 = R0 @ pin.exp3(np.array([0.3, -1.2, 0.5]))
R2 = R1 @ pin.exp3(np.array([1.5, 0.4, -0.9]))
ANGLES = [0.0, 1e-9, 1e-4, 0.1, 0.4999, 0.5001, 1.0, 2.5, 3.1]  # both sides of the series switch


def _direction(k: int) -> np.ndarray:
    v = np.random.default_rng(k).normal(size=3)
    return v / np.linalg.norm(v)


def _right_jacobian(e: np.ndarray) -> np.ndarray:
    """``I - a [e]x + b [e]x^2`` from the coefficients the drift is built on."""
    a, b, _, _ = jacobian_coefficients(float(e @ e))
    E = pin.skew(e)
    return np.eye(3) - a * E + b * E @ E


@pytest.mark.parametrize("angle", ANGLES)
def test_jexp3_is_the_right_jacobian_with_our_coefficients(angle):
    e = angle * _direction(1)
    # Exp(e + de) = Exp(e) Exp(Jr de) to first order: pin.Jexp3 is the right Jacobian ...
    de = 1e-7 * _direction(2)
    moved = pin.log3(pin.exp3(e).T @ pin.exp3(e + de))
    np.testing.assert_allclose(moved, pin.Jexp3(e) @ de, rtol=0, atol=1e-13)
    # ... and it is the closed form whose rate right_jacobian_rate differentiates.
    np.testing.assert_allclose(_right_jacobian(e), pin.Jexp3(e), rtol=0, atol=1e-12)


@pytest.mark.parametrize("angle", ANGLES)
def test_jacobian_coefficients_are_accurate_at_every_angle(angle):
    # Reference: the series in q = theta^2 summed in exact rational arithmetic.
    q = Fraction(angle) ** 2
    ref_a = sum((-1) ** k * q**k / factorial(2 * k + 2) for k in range(30))
    ref_b = sum((-1) ** k * q**k / factorial(2 * k + 3) for k in range(30))
    ref_aq = sum((-1) ** k * k * q ** (k - 1) / factorial(2 * k + 2) for k in range(1, 30))
    ref_bq = sum((-1) ** k * k * q ** (k - 1) / factorial(2 * k + 3) for k in range(1, 30))
    got = jacobian_coefficients(float(q))
    np.testing.assert_allclose(got, [float(v) for v in (ref_a, ref_b, ref_aq, ref_bq)],
                               rtol=1e-12, atol=0)


@pytest.mark.parametrize("angle", ANGLES)
def test_right_jacobian_rate_matches_finite_differences(angle):
    e, ed = angle * _direction(3), 0.7 * _direction(4)
    h = 1e-6
    numeric = (pin.Jexp3(e + h * ed) - pin.Jexp3(e - h * ed)) @ ed / (2 * h)
    np.testing.assert_allclose(right_jacobian_rate(e, ed), numeric, rtol=0, atol=1e-9)


def _pose() -> PoseCoordinates:
    curve = FrenetCurve(BEND_3D)
    L = curve.length
    return PoseCoordinates(curve, KeyOrientations([0.2 * L, 0.5 * L, 0.8 * L], [R0, R1, R2]))


@pytest.mark.parametrize("angle", [0.0, 1e-5, 0.5, 2.0, 2.9])
def test_large_orientation_errors_keep_the_derivatives_exact(angle):
    pose = _pose()
    rng = np.random.default_rng(11)
    for _ in range(5):
        s = rng.uniform(0.0, pose.length)
        p = np.concatenate([[0.01, -0.02], angle * _direction(int(1e6 * s)), [s]])
        y = pose.to_operational(p)
        np.testing.assert_allclose(pose.to_path(y, s_hint=s), p, atol=1e-10)
        numeric = numerical_jacobian(pose.to_operational, p, eps=1e-6,
                                     difference=lambda a, b: difference(pose.space, a, b))
        assert_close(pose.jacobian(p), numeric, rtol=1e-6, atol=1e-8, what="pose J1")
        pd = rng.normal(size=6)
        eps = 1e-6
        fd = (pose.jacobian(p + eps * pd) - pose.jacobian(p - eps * pd)) @ pd / (2 * eps)
        assert_close(pose.drift(p, pd), fd, rtol=1e-5, atol=1e-7, what="pose drift")


def test_key_orientations_blend_along_the_geodesic():
    keys = KeyOrientations([1.0, 2.0, 4.0], [R0, R1, R2])
    for s, R in ((1.0, R0), (2.0, R1), (4.0, R2), (-3.0, R0), (9.0, R2)):
        R_d, w_d, dw_d = keys.evaluate(s)
        np.testing.assert_allclose(R_d, R, atol=1e-14)
        np.testing.assert_array_equal(w_d, np.zeros(3))  # zero rate at and beyond the keys
    omega = pin.log3(R1.T @ R2)
    R_mid, w_mid, _ = keys.evaluate(3.0)  # halfway: the smoothstep is at 1/2, slope 15/8 / h
    np.testing.assert_allclose(R_mid, R1 @ pin.exp3(0.5 * omega), atol=1e-14)
    np.testing.assert_allclose(w_mid, R1 @ omega * 15 / 8 / 2.0, atol=1e-14)
    # w_d is the world rate of R_d: [w_d]x = R_d' R_d^T, and w_d' its derivative.
    for s in (1.3, 2.2, 3.7):
        h = 1e-6
        R_d, w_d, dw_d = keys.evaluate(s)
        numeric = pin.log3(keys.evaluate(s + h)[0] @ keys.evaluate(s - h)[0].T) / (2 * h)
        np.testing.assert_allclose(w_d, numeric, atol=1e-8)
        numeric = (keys.evaluate(s + h)[1] - keys.evaluate(s - h)[1]) / (2 * h)
        np.testing.assert_allclose(dw_d, numeric, atol=1e-6)


def test_error_is_in_the_desired_frame_and_the_twist_is_in_the_world():
    pose = PoseCoordinates(CylindricalCircle([0.4, 0.0, 0.3], 0.1), ConstantOrientation(R0))
    assert pose.space is OperationalSpace.POSE
    assert pose.s_unit == "rad" and pose.s_range == (0.0, 2 * np.pi)
    np.testing.assert_array_equal(pose.x_desired, [0.1, 0.0, 0.0, 0.0, 0.0])
    e = np.array([0.1, -0.2, 0.3])
    R = R0 @ pin.exp3(e)
    y = np.concatenate([[0.5, 0.0, 0.3], pin.Quaternion(R).coeffs()])
    np.testing.assert_allclose(pose.to_path(y, s_hint=0.0), [0.1, 0.0, *e, 0.0], atol=1e-14)
    # Any scale and either sign of the quaternion is the same orientation.
    for q in (3.0 * y[3:], -y[3:]):
        np.testing.assert_allclose(pose.to_path(np.concatenate([y[:3], q]), 0.0),
                                   pose.to_path(y, 0.0), atol=1e-14)
    # Turning e at ed spins the tool at omega = R Jr(e) ed, in the world frame.
    J = pose.jacobian(pose.to_path(y, 0.0))
    np.testing.assert_allclose(J[3:, 2:5], R @ pin.Jexp3(e), atol=1e-14)
    np.testing.assert_array_equal(J[3:, 5], np.zeros(3))  # constant orientation


def test_position_system_decides_s():
    pose = _pose()
    assert pose.s_domain == pose.position.s_domain and pose.s_unit == "m"
    with pytest.raises(PathDomainError, match="outside the domain"):
        pose.to_operational(np.array([0.0, 0.0, 0.0, 0.0, 0.0, pose.length + 0.5]))
    end = pose.position.path_point(pose.length)
    tangent = pose.position.jacobian(pose.position.desired(pose.length))[:, 2]
    y = np.concatenate([end + 0.5 * tangent, pin.Quaternion(R2).coeffs()])
    with pytest.raises(PathDomainError, match="outside the domain") as info:
        pose.to_path(y, s_hint=pose.length)
    assert info.value.s == pytest.approx(pose.length + 0.5)


def test_error_angles_near_pi_are_rejected():
    pose = PoseCoordinates(StraightLine([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]), ConstantOrientation(R0))
    with pytest.raises(PathDomainError, match=r"orientation error of 180 deg.*< 180 deg"):
        pose.to_operational(np.array([0.0, 0.0, np.pi, 0.0, 0.0, 0.5]))
    flipped = R0 @ pin.exp3(np.array([0.0, 0.0, np.pi]))
    y = np.concatenate([[0.5, 0.0, 0.0], pin.Quaternion(flipped).coeffs()])
    with pytest.raises(PathDomainError, match="orientation error") as info:
        pose.to_path(y)
    assert info.value.s == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("make", "error", "match"),
    [
        (lambda: PoseCoordinates(StraightLine([0, 0], [1, 0]), ConstantOrientation(R0)),
         PathDefinitionError, r"'position' space, got 'planar'"),
        (lambda: PoseCoordinates("line", ConstantOrientation(R0)), PathDefinitionError,
         "got 'str'"),
        (lambda: PoseCoordinates(StraightLine([0, 0, 0], [1, 0, 0]), R0), PathDefinitionError,
         "ConstantOrientation or KeyOrientations, got ndarray"),
        (lambda: ConstantOrientation(np.diag([1.0, 1.0, -1.0])), PathDefinitionError, "det"),
        (lambda: ConstantOrientation(np.eye(4)), ShapeError, r"shape \(3, 3\)"),
        (lambda: KeyOrientations([0.0, 1.0], [R0]), ShapeError, r"\(2, 3, 3\) to match s_keys"),
        (lambda: KeyOrientations([0.0, 0.0], [R0, R1]), PathDefinitionError,
         "strictly increasing"),
        (lambda: KeyOrientations([], np.zeros((0, 3, 3))), ShapeError, "K >= 1"),
        (lambda: KeyOrientations([0.0, np.nan], [R0, R1]), ShapeError, "finite"),
        (lambda: KeyOrientations([0.0, 1.0], [R0, 2 * R1]), PathDefinitionError,
         r"rotations\[1\] must be a rotation matrix"),
        (lambda: KeyOrientations([0.0, 1.0], [R0, R0 @ pin.exp3(np.array([np.pi, 0, 0]))]),
         PathDefinitionError, r"differ by 180 deg.*ambiguous"),
    ],
)
def test_bad_definitions(make, error, match):
    with pytest.raises(error, match=match):
        make()


def test_bad_call_inputs():
    pose = _pose()
    with pytest.raises(ShapeError, match=r"operational point y must have shape \(7,\)"):
        pose.to_path(np.zeros(6))
    with pytest.raises(ShapeError, match="quaternion of y must be non-zero"):
        pose.to_path(np.concatenate([pose.path_point(0.1)[:3], np.zeros(4)]))
    with pytest.raises(ShapeError, match=r"path velocity pd must have shape \(6,\)"):
        pose.drift(pose.desired(0.1), np.zeros(5))
    keys = KeyOrientations([0.0, 1.0], [R0, R1])
    assert not keys.rotations.flags.writeable and not keys.s_keys.flags.writeable
