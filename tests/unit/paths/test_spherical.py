"""Spherical coordinates: elevation, the singular centre and poles, several turns, bad inputs."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import PathDefinitionError, PathDomainError, ShapeError
from pathtrack.paths import CylindricalCircle, SphericalCircle

CENTER = np.array([0.0, 0.1, 0.5])
R = pin.exp3(np.array([0.5, -0.4, 1.0]))


def test_same_circle_as_the_cylindrical_system():
    sphere = SphericalCircle(CENTER, 0.2, rotation=R, start_angle=0.3, clockwise=True)
    cylinder = CylindricalCircle(CENTER, 0.2, rotation=R, start_angle=0.3, clockwise=True)
    for s in (0.0, 1.0, 4.0):
        np.testing.assert_allclose(sphere.path_point(s), cylinder.path_point(s), atol=1e-15)
        # On the path both move along the circle at the same rate.
        np.testing.assert_allclose(sphere.jacobian(sphere.desired(s))[:, 2],
                                   cylinder.jacobian(cylinder.desired(s))[:, 2], atol=1e-15)
    np.testing.assert_array_equal(sphere.x_desired, [0.2, 0.0])


def test_rho_is_distance_to_centre_and_beta_the_elevation():
    sphere = SphericalCircle(CENTER, 0.2, rotation=R)
    rho, beta, theta = 0.25, 0.6, 2.0
    local = rho * np.array([np.cos(beta) * np.cos(theta), np.cos(beta) * np.sin(theta),
                            np.sin(beta)])
    p = sphere.to_path(CENTER + R @ local, s_hint=2.1)
    np.testing.assert_allclose(p, [rho, beta, theta], atol=1e-14)
    assert np.linalg.norm(sphere.to_operational(p) - CENTER) == pytest.approx(rho)


def test_several_turns_with_hints():
    sphere = SphericalCircle(CENTER, 0.2, s_range=(0.5, 7.5))
    s_hint = 0.5
    for s in np.linspace(0.5, 7.5, 300):
        s_hint = sphere.to_path(sphere.to_operational([0.21, 0.1, s]), s_hint)[2]
        assert s_hint == pytest.approx(s, abs=1e-12)


def test_centre_and_poles_are_rejected():
    sphere = SphericalCircle(CENTER, 0.2, rotation=R)
    axis = R[:, 2]
    with pytest.raises(PathDomainError, match=r"from the circle's centre.*singular") as info:
        sphere.to_path(CENTER + 0.01 * axis, s_hint=0.4)
    assert info.value.s == 0.4
    with pytest.raises(PathDomainError, match=r"pole.*\|beta\| <= 1.396"):
        sphere.to_path(CENTER + 0.2 * axis + 0.001 * R[:, 0])
    with pytest.raises(PathDomainError, match="pole"):
        sphere.to_path(CENTER - 0.2 * axis)
    with pytest.raises(PathDomainError, match="pole"):
        sphere.to_operational(np.array([0.2, 1.4, 0.0]))
    with pytest.raises(PathDomainError, match="centre"):
        sphere.to_operational(np.array([0.01, 0.0, 0.0]))


def test_max_elevation_sets_the_pole_limit():
    strict = SphericalCircle(CENTER, 0.2, max_elevation=0.5)
    loose = SphericalCircle(CENTER, 0.2, max_elevation=1.5)
    p = np.array([0.2, 1.45, 0.3])
    with pytest.raises(PathDomainError, match="pole"):
        strict.to_operational(np.array([0.2, 0.6, 0.3]))
    np.testing.assert_allclose(loose.to_path(loose.to_operational(p), 0.3), p, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"max_elevation": 0.0}, PathDefinitionError, r"max_elevation must be in \(0, pi/2\)"),
        ({"max_elevation": np.pi / 2}, PathDefinitionError, "max_elevation must be in"),
        ({"radius": -1.0}, PathDefinitionError, "radius must be positive"),
        ({"min_radius": 0.3}, PathDefinitionError, "min_radius must be in"),
        ({"s_range": (0.0, 0.0)}, PathDefinitionError, "s0 < sf"),
        ({"rotation": R[:, :2]}, ShapeError, r"rotation must have shape \(3, 3\)"),
        ({"rotation": R @ np.diag([1.0, 2.0, 1.0])}, PathDefinitionError, "orthonormal"),
        ({"center": [0.0, np.inf, 0.0]}, ShapeError, "circle center must be finite"),
    ],
)
def test_bad_definitions(kwargs, error, match):
    args = {"center": CENTER, "radius": 0.2} | kwargs
    with pytest.raises(error, match=match):
        SphericalCircle(**args)


def test_bad_call_shapes():
    sphere = SphericalCircle(CENTER, 0.2)
    with pytest.raises(ShapeError, match=r"operational point y must have shape \(3,\)"):
        sphere.to_path(np.zeros(2))
    with pytest.raises(ShapeError, match=r"path velocity pd must have shape \(3,\)"):
        sphere.drift(sphere.desired(0.0), np.zeros(4))
