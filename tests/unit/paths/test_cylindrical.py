"""Cylindrical coordinates: the paper's Section II-A circle, its axis, frame and bad inputs."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import PathDefinitionError, PathDomainError, ShapeError
from pathtrack.paths import CylindricalCircle

CENTER = np.array([0.4, 0.1, 0.3])
AXIS_X = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # circle axis = world x


def test_paper_example_circle_parallel_to_xy():
    # q(s) = [r0 cos(s) + x0, r0 sin(s) + y0, z0] and x_d = [r0, 0] (z measured from z0).
    circle = CylindricalCircle(CENTER, 0.1)
    for s in (0.0, 0.7, 2.0, 5.5):
        expected = CENTER + [0.1 * np.cos(s), 0.1 * np.sin(s), 0.0]
        np.testing.assert_allclose(circle.path_point(s), expected, atol=1e-15)
    np.testing.assert_array_equal(circle.x_desired, [0.1, 0.0])
    assert circle.s_unit == "rad"
    assert circle.length == pytest.approx(2 * np.pi)


def test_rho_is_distance_to_axis_and_z_height_along_it():
    circle = CylindricalCircle(CENTER, 0.1, rotation=AXIS_X)
    # Axis along world x: a point 0.02 m along x and 0.13 m along world y (the local x axis).
    y = CENTER + [0.02, 0.13, 0.0]
    np.testing.assert_allclose(circle.to_path(y, s_hint=0.0), [0.13, 0.02, 0.0], atol=1e-15)


def test_clockwise_runs_the_other_way_from_start_angle():
    ccw = CylindricalCircle(CENTER, 0.1, start_angle=np.pi / 2)
    cw = CylindricalCircle(CENTER, 0.1, start_angle=np.pi / 2, clockwise=True)
    np.testing.assert_allclose(ccw.path_point(0.0), CENTER + [0.0, 0.1, 0.0], atol=1e-15)
    np.testing.assert_allclose(ccw.path_point(0.1)[0] - CENTER[0], -0.1 * np.sin(0.1))
    np.testing.assert_allclose(cw.path_point(0.1)[0] - CENTER[0], 0.1 * np.sin(0.1))


def test_full_turn_keeps_s_continuous_past_pi():
    circle = CylindricalCircle(CENTER, 0.1, rotation=pin.exp3(np.array([0.3, 0.2, -0.5])))
    p = circle.to_path(circle.path_point(3.5), s_hint=3.4)
    assert p[2] == pytest.approx(3.5)
    p = circle.to_path(circle.path_point(6.2 + 2 * np.pi), s_hint=6.1 + 2 * np.pi)
    assert p[2] == pytest.approx(6.2 + 2 * np.pi)


def test_axis_is_singular():
    circle = CylindricalCircle(CENTER, 0.1)
    with pytest.raises(PathDomainError, match=r"singular.*\(defined at >= 0.01 m\)") as info:
        circle.to_path(CENTER + [0.005, 0.0, 0.2], s_hint=1.0)
    assert "axis" in str(info.value)
    assert info.value.s == 1.0
    with pytest.raises(PathDomainError, match="axis"):
        circle.to_operational(np.array([0.001, 0.0, 0.0]))
    # The axis is singular at any height, not only at the centre.
    with pytest.raises(PathDomainError, match="axis"):
        circle.to_path(CENTER + [0.0, 0.0, 5.0])


def test_near_orthonormal_rotation_is_snapped_to_a_rotation():
    R = pin.exp3(np.array([0.3, 0.2, -0.5])) + 1e-8
    circle = CylindricalCircle(CENTER, 0.1, rotation=R)
    np.testing.assert_allclose(circle.rotation.T @ circle.rotation, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(circle.rotation, R, atol=1e-7)


def test_stored_arrays_are_read_only_copies():
    center = CENTER.copy()
    circle = CylindricalCircle(center, 0.1)
    center[0] = 9.0
    assert circle.center[0] == 0.4
    for array in (circle.center, circle.rotation, circle.x_desired):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"radius": 0.0}, PathDefinitionError, "radius must be positive"),
        ({"radius": float("nan")}, PathDefinitionError, "radius must be positive"),
        ({"s_range": (1.0, 0.0)}, PathDefinitionError, "s0 < sf"),
        ({"start_angle": float("inf")}, PathDefinitionError, "start_angle must be finite"),
        ({"min_radius": 0.2}, PathDefinitionError, r"min_radius must be in \(0, radius"),
        ({"min_radius": 0.0}, PathDefinitionError, r"min_radius must be in \(0, radius"),
        ({"center": [0.4, 0.0]}, ShapeError, r"circle center must have shape \(3,\)"),
        ({"rotation": np.eye(2)}, ShapeError, r"rotation must have shape \(3, 3\)"),
        ({"rotation": 1.1 * np.eye(3)}, PathDefinitionError, "orthonormal"),
        ({"rotation": np.diag([1.0, 1.0, -1.0])}, PathDefinitionError, r"det \+1.*reflection"),
    ],
)
def test_bad_definitions(kwargs, error, match):
    args = {"center": CENTER, "radius": 0.1} | kwargs
    with pytest.raises(error, match=match):
        CylindricalCircle(**args)


def test_bad_call_shapes():
    circle = CylindricalCircle(CENTER, 0.1)
    with pytest.raises(ShapeError, match=r"path coordinates p must have shape \(3,\)"):
        circle.jacobian(np.array([0.1, 0.0]))
    with pytest.raises(ShapeError, match=r"path velocity pd must have shape \(3,\)"):
        circle.drift(np.array([0.1, 0.0, 0.0]), np.zeros(2))
    with pytest.raises(ShapeError, match="operational point y must be finite"):
        circle.to_path(np.array([0.5, np.nan, 0.3]))
