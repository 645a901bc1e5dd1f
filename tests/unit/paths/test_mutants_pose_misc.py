"""Pose, SO(3), frames, key schedules and circle systems: boundaries and precision that
mutation testing found untested (issue 15)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

from pathtrack import PathDefinitionError, ShapeError
from pathtrack.paths import (
    ConstantOrientation,
    CylindricalCircle,
    HeadingCoordinates,
    KeyOrientations,
    PoseCoordinates,
    SphericalCircle,
    StraightLine,
)
from pathtrack.paths._frames import double_reflection
from pathtrack.paths._smoothstep import KeySchedule
from pathtrack.paths._so3 import _rate_coefficients, jacobian_coefficients
from pathtrack.paths.pose import ANGLE_MARGIN

R0 = pin.exp3(np.array([0.4, -0.7, 0.2]))
R1 = R0 @ pin.exp3(np.array([0.3, -1.2, 0.5]))
LIMIT = math.pi - ANGLE_MARGIN  # largest error / key-to-key angle accepted


def _rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _pose() -> PoseCoordinates:
    line = StraightLine([0.4, -0.2, 0.3], [0.5, 0.3, 0.6], normal=[0.0, 0.0, 1.0])
    return PoseCoordinates(line, KeyOrientations([0.0, 0.5], [R0, R1]))


# ------------------------------------------------------------------ domain boundaries
def test_a_point_exactly_at_min_radius_is_inside_the_domain():
    # Guards `dist < min_radius` (defined at >= min_radius): rho == min_radius is accepted.
    circle = CylindricalCircle([0.4, 0.0, 0.3], 0.1, min_radius=0.05)
    np.testing.assert_allclose(circle.to_operational(np.array([0.05, 0.02, 0.5])),
                               [0.4 + 0.05 * math.cos(0.5), 0.05 * math.sin(0.5), 0.32],
                               rtol=0, atol=1e-16)
    sphere = SphericalCircle([0.0, 0.0, 0.5], 0.2, min_radius=0.05)
    np.testing.assert_allclose(sphere.to_operational(np.array([0.05, 0.0, 0.0])),
                               [0.05, 0.0, 0.5], rtol=0, atol=1e-16)


def test_an_elevation_exactly_at_max_elevation_is_inside_the_domain():
    # Guards `|beta| > max_elevation` (defined for |beta| <= max_elevation).
    sphere = SphericalCircle([0.0, 0.0, 0.5], 0.2, max_elevation=1.0)
    for beta in (1.0, -1.0):
        np.testing.assert_allclose(sphere.to_operational(np.array([0.2, beta, 0.0])),
                                   [0.2 * math.cos(1.0), 0.0, 0.5 + 0.2 * math.sin(beta)],
                                   rtol=0, atol=1e-16)


def test_an_orientation_error_exactly_at_the_limit_is_accepted():
    # Guards `angle > pi - ANGLE_MARGIN` of _check_angle: |e| == pi - 1e-6 exactly
    # (sqrt(e0 * e0) == |e0|) is inside the chart.
    pose = _pose()
    y = pose.to_operational(np.array([0.0, 0.0, LIMIT, 0.0, 0.0, 0.5]))
    R = pin.Quaternion(y[6], y[3], y[4], y[5]).matrix()  # xyzw -> (w, x, y, z)
    np.testing.assert_allclose(R, pose.desired_rotation(0.5) @ _rot_x(LIMIT), rtol=0, atol=1e-12)


def test_keys_exactly_at_the_angle_limit_are_accepted():
    # Guards `angle > pi - ANGLE_MARGIN` of KeyOrientations: Log3 of this key-to-key
    # rotation has norm pi - 1e-6 exactly, which is still a unique geodesic.
    keys = KeyOrientations([0.0, 1.0], [np.eye(3), _rot_x(LIMIT)])
    np.testing.assert_allclose(keys.evaluate(1.0)[0], _rot_x(LIMIT), rtol=0, atol=1e-15)
    np.testing.assert_allclose(keys.evaluate(0.5)[0], _rot_x(0.5 * LIMIT), rtol=0, atol=1e-9)


def test_a_quaternion_of_norm_exactly_1e_9_is_rejected():
    # Guards `not norm > 1e-9`: the quaternion must be longer than 1e-9 (sqrt(x * x) == x).
    pose = _pose()
    y = np.concatenate([pose.path_point(0.1)[:3], [1e-9, 0.0, 0.0, 0.0]])
    with pytest.raises(ShapeError, match=r"must be non-zero, got \[1e-09, 0\.0, 0\.0, 0\.0\]$"):
        pose.to_path(y)


def test_a_matrix_exactly_at_the_orthonormality_tolerance_is_snapped():
    # Guards `err > ORTHONORMAL_TOL` of as_rotation: max |R^T R - I| == 1e-6 exactly
    # (the (0, 1) entry is 1 * 1e-6) is accepted and snapped to its polar factor.
    M = np.array([[1.0, 1e-6, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    assert np.max(np.abs(M.T @ M - np.eye(3))) == 1e-6
    rotation = ConstantOrientation(M).rotation
    np.testing.assert_allclose(rotation, scipy.linalg.polar(M)[0], rtol=0, atol=1e-15)


def test_a_normal_keeping_exactly_1e_6_of_its_length_is_rejected():
    # Guards `not rest > 1e-6 * size` of first_normal: here rest == 1e-6 * |normal| exactly
    # (|normal| == 1.0), so it counts as parallel to the tangent (1, 0, 0).
    normal = [0.9999999999995001, 1e-6, 0.0]
    assert float(np.linalg.norm(normal)) == 1.0
    with pytest.raises(PathDefinitionError, match=r"must not be parallel to the path tangent"):
        StraightLine([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], normal=normal)


# ------------------------------------------------------------------ inputs kept in float64
def test_float32_inputs_are_computed_in_double_precision():
    # Guards the dtype=float conversions of KeySchedule (s_keys), HeadingCoordinates
    # (angles) and as_rotation: float32 inputs give the same floats as their float64 values
    # (key steps, heading steps and the polar decomposition are done in float64).
    k32 = np.array([0.1, 0.7, 1.3], dtype=np.float32)
    schedule32, schedule64 = KeySchedule(k32, "keys"), KeySchedule(k32.astype(float), "keys")
    for s in (0.4, 1.0):
        assert schedule32.locate(s) == schedule64.locate(s)
    line = StraightLine([0.0, 0.0], [1.0, 0.0])
    a32 = np.array([0.1, 0.7], dtype=np.float32)  # 0.7f - 0.1f is not exact in float32
    tool32 = HeadingCoordinates(line, ([0.0, 1.0], a32))
    tool64 = HeadingCoordinates(line, ([0.0, 1.0], a32.astype(float)))
    assert tool32.heading_profile(0.5) == tool64.heading_profile(0.5)
    R32 = R0.astype(np.float32)  # orthonormal only to ~1e-7
    rotation = ConstantOrientation(R32).rotation
    np.testing.assert_array_equal(rotation, ConstantOrientation(R32.astype(float)).rotation)
    assert np.max(np.abs(rotation.T @ rotation - np.eye(3))) < 4e-15


def test_complex_key_rotations_are_rejected():
    # Guards KeyOrientations' np.array(rotations, dtype=float): complex entries raise,
    # they are never cut to their real part (with only a ComplexWarning).
    rotation = (np.eye(3) * (1.0 + 0.0j)).tolist()
    with pytest.raises(TypeError, match="complex"):
        KeyOrientations([0.0, 1.0], [rotation, rotation])


# ------------------------------------------------------------------ KeyOrientations.evaluate
def test_the_orientation_turns_right_after_the_first_key():
    # Guards the shortcut `sigma == 0.0 and d_sigma == 0.0`: at tau = 1e-110 sigma underflows
    # to 0 but w_d = 30 tau^2 / h R_0 omega_0 and w_d' = 60 tau / h^2 R_0 omega_0 are not 0.
    keys = KeyOrientations([0.0, 1.0], [R0, R1])
    R_d, w_d, dw_d = keys.evaluate(1e-110)
    axis = keys.rotations[0] @ pin.log3(keys.rotations[0].T @ keys.rotations[1])
    np.testing.assert_array_equal(R_d, keys.rotations[0])  # exp3(0) = I
    np.testing.assert_allclose(w_d / 3e-219, axis, rtol=1e-12, atol=0)
    np.testing.assert_allclose(dw_d / 6e-109, axis, rtol=1e-12, atol=0)


# ------------------------------------------------------------------ pose cache
def test_after_to_path_the_jacobian_uses_the_measured_rotation():
    # Guards the cache key set by _path_floats: to_path caches terms built on R from y's
    # quaternion; jacobian at the returned p reuses them (not R_d Exp3(e), which differs
    # from R by round-off).
    pose = _pose()
    y = pose.to_operational(np.array([0.01, -0.02, 0.3, -0.2, 0.1, 0.25]))
    p = pose.to_path(y, s_hint=0.25)
    qx, qy, qz, qw = y[3:7].tolist()
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    R = pin.Quaternion(qw / norm, qx / norm, qy / norm, qz / norm).matrix()
    expected = R.dot(pin.Jexp3(np.array(p[2:5])))
    np.testing.assert_array_equal(pose.jacobian(p)[3:6, 2:5], expected)


# ------------------------------------------------------------------ _so3 coefficients
@pytest.mark.parametrize("q", [0.1152625, 0.1311475, 0.14355125000000002, 0.24706250000000002])
def test_rate_coefficients_match_the_horner_loop_where_the_last_terms_count(q):
    # Guards the last series terms of _rate_coefficients (B[7], B[8], AQ[7], BQ[7]): at these
    # q (found by a scan of [0, 0.25)) a wrong sign or index of those terms changes the
    # rounded b, a_q or b_q, which must be the same floats as jacobian_coefficients'.
    assert _rate_coefficients(q) == jacobian_coefficients(q)[1:]


def test_the_closed_forms_start_at_q_one_quarter():
    # Guards `q < 0.25` of jacobian_coefficients: at q = 0.25 (theta = 0.5) the closed forms
    # are used; the series gives different last bits there.
    th, q = 0.5, 0.25
    sn, one_minus_cos = math.sin(th), 2.0 * math.sin(0.25) ** 2
    assert jacobian_coefficients(q) == (
        one_minus_cos / q,
        (th - sn) / (q * th),
        (th * sn - 2.0 * one_minus_cos) / (2.0 * q * q),
        (th * one_minus_cos - 3.0 * (th - sn)) / (2.0 * q * q * th),
    )
    assert _rate_coefficients(q) == jacobian_coefficients(q)[1:]


# ------------------------------------------------------------------ double reflection
def test_the_second_reflection_is_skipped_only_for_a_vanishing_v2():
    # Guards `c2 > 1e-300`: with t_l = (0, 1, 0) and t_1 = (x, 1, 0), c2 = x^2. At c2 == 1e-300
    # the normal is the first reflection r_l = (-0.6, 0, 0.8); just above it the second
    # reflection (in v2 = (x, 0, 0)) flips the x component back: (0.6, 0, 0.8).
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    r0 = np.array([0.6, 0.0, 0.8])
    x = 1e-150
    assert x * x == 1e-300
    for v, expected in ((x, [-0.6, 0.0, 0.8]), (2.0 * x, [0.6, 0.0, 0.8])):
        tangents = np.array([[0.0, 1.0, 0.0], [v, 1.0, 0.0]])
        out = double_reflection(points, tangents, r0)
        np.testing.assert_allclose(out[1], expected, rtol=0, atol=1e-15)


def test_a_large_turn_between_samples_is_still_reflected_twice():
    # Guards the second reflection for c2 <= 1 (here c2 = 2 - sqrt(2)): chord along x, tangent
    # turning 45 deg about x. The double reflection is the rotation by 45 deg about x of the
    # reflected r_l = (-0.6, 0, 0.8) composed with a reflection: (-0.6, 0.8 s, -0.8 c).
    c = s = math.sqrt(0.5)
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    tangents = np.array([[0.0, 1.0, 0.0], [0.0, c, s]])
    out = double_reflection(points, tangents, np.array([0.6, 0.0, 0.8]))
    np.testing.assert_allclose(out[1], [-0.6, 0.8 * s, -0.8 * c], rtol=0, atol=1e-15)


def test_drift_along_the_tangent_is_removed_at_the_next_sample():
    # Guards the drift removal `r - (r . t_{i+1}) t_{i+1}`: a normal drifted by 1e-9 along its
    # tangent (exaggerated round-off) is perpendicular to the next tangent to round-off again.
    angles = np.linspace(0.0, 0.5 * math.pi, 5)
    points = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(5)])
    tangents = np.column_stack([-np.sin(angles), np.cos(angles), np.zeros(5)])
    r0 = np.array([0.0, 1e-9, 1.0]) / math.hypot(1e-9, 1.0)
    out = double_reflection(points, tangents, r0)
    np.testing.assert_allclose(np.sum(out[1:] * tangents[1:], axis=1), 0.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(out[1:], np.tile([0.0, 0.0, 1.0], (4, 1)), rtol=0, atol=1e-15)


def test_the_default_normal_is_the_unit_axis_minus_its_tangent_component():
    # Guards `axis[k] = 1.0` of first_normal (a unit axis, not a scaled one): n1 = e_z - t_z t
    # is exact even where t_z t is subnormal. Direction (1, 0.5, 1e-310): |d|^2 = 1.25, so
    # t_z t_x = 1e-310 / 1.25 = 8e-311 and t_z t_y = 4e-311 (a scaled axis rounds 2 t_z t_x on
    # the subnormal grid, one step off).
    line = StraightLine([0.0, 0.0, 0.0], [1.0, 0.5, 1e-310])
    assert line.normals[:, 0].tolist() == [-8e-311, -4e-311, 1.0]
