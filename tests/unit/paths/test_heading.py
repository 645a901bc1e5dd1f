"""Heading coordinates: wrapping at +-pi, key headings, the Jacobian's layout, bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import OperationalSpace, PathDefinitionError, PathDomainError, ShapeError
from pathtrack.paths import FrenetCurve, HeadingCoordinates, PolarCircle, StraightLine

LINE = StraightLine([0.3, -0.1], [0.5, 0.2])


def test_constant_heading_wraps_across_pi():
    tool = HeadingCoordinates(PolarCircle([0.4, 0.0], 0.1), 3.1)
    assert tool.space is OperationalSpace.PLANAR_HEADING
    np.testing.assert_array_equal(tool.x_desired, [0.1, 0.0])
    y = tool.to_operational(np.array([0.1, 0.1, 0.5]))
    assert y[2] == pytest.approx(3.2 - 2 * np.pi)  # wrapped into (-pi, pi]
    np.testing.assert_allclose(tool.to_path(y, s_hint=0.5), [0.1, 0.1, 0.5], atol=1e-15)
    # A heading given with extra turns is the same heading.
    y_turned = y + [0.0, 0.0, 4 * np.pi]
    np.testing.assert_allclose(tool.to_path(y_turned, s_hint=0.5), [0.1, 0.1, 0.5], atol=1e-14)


def test_key_headings_are_blended_as_given_with_zero_rate_at_keys():
    tool = HeadingCoordinates(LINE, ([0.1, 0.3], [0.0, 1.5 * np.pi]))
    for s, phi in ((0.0, 0.0), (0.1, 0.0), (0.3, 1.5 * np.pi), (0.36, 1.5 * np.pi)):
        phi_d, dphi, ddphi = tool.heading_profile(s)
        assert phi_d == pytest.approx(phi)
        assert dphi == 0.0 and ddphi == 0.0
    # Halfway the heading has turned by half of +270 deg (not the short way, -90 deg).
    phi_d, dphi, _ = tool.heading_profile(0.2)
    assert phi_d == pytest.approx(0.75 * np.pi)
    assert dphi == pytest.approx(1.5 * np.pi * 15 / 8 / 0.2)
    h = 1e-6
    for s in (0.12, 0.2, 0.27):
        numeric = (tool.heading_profile(s + h)[0] - tool.heading_profile(s - h)[0]) / (2 * h)
        assert tool.heading_profile(s)[1] == pytest.approx(numeric, rel=1e-8)
        numeric = (tool.heading_profile(s + h)[1] - tool.heading_profile(s - h)[1]) / (2 * h)
        assert tool.heading_profile(s)[2] == pytest.approx(numeric, rel=1e-6)


def test_jacobian_and_drift_layout():
    curve = FrenetCurve([[0.3, 0.0], [0.4, 0.1], [0.5, 0.0], [0.6, -0.1]])
    tool = HeadingCoordinates(curve, ([0.0, curve.length], [0.5, -1.0]))
    p, pd = np.array([0.01, 0.2, 0.13]), np.array([0.3, -0.4, 0.7])
    J, J_pos = tool.jacobian(p), curve.jacobian(p[[0, 2]])
    np.testing.assert_array_equal(J[:2, 0], J_pos[:, 0])
    np.testing.assert_array_equal(J[:2, 2], J_pos[:, 1])
    np.testing.assert_array_equal(J[:, 1], [0.0, 0.0, 1.0])
    assert J[2, 2] == tool.heading_profile(0.13)[1]
    drift = tool.drift(p, pd)
    np.testing.assert_array_equal(drift[:2], curve.drift(p[[0, 2]], pd[[0, 2]]))
    assert drift[2] == pytest.approx(tool.heading_profile(0.13)[2] * 0.7**2)


def test_heading_error_outside_minus_pi_pi_is_rejected():
    tool = HeadingCoordinates(LINE, 0.0)
    with pytest.raises(PathDomainError, match=r"e_phi = -3.14159 rad is outside \(-pi, pi\]"):
        tool.to_operational(np.array([0.0, -np.pi, 0.1]))
    tool.to_operational(np.array([0.0, np.pi, 0.1]))  # pi itself is inside
    with pytest.raises(PathDomainError, match="outside the domain"):  # from the position
        tool.to_path(np.array([0.9, 0.9, 0.0]))


@pytest.mark.parametrize(
    ("args", "error", "match"),
    [
        ((StraightLine([0, 0, 0], [1, 0, 0]), 0.0), PathDefinitionError,
         r"'planar' space, got 'position'"),
        ((LINE, "north"), PathDefinitionError, "float or a pair"),
        ((LINE, [0.0, 1.0]), PathDefinitionError, "float or a pair"),
        ((LINE, ([0.0, 0.1], [0.0])), ShapeError, r"angles must have shape \(2,\)"),
        ((LINE, ([0.1, 0.0], [0.0, 1.0])), PathDefinitionError, "strictly increasing"),
        ((LINE, ([0.0, 0.1], [0.0, np.nan])), ShapeError, "angles must be finite"),
        ((LINE, float("inf")), ShapeError, "angles must be finite"),
    ],
)
def test_bad_definitions(args, error, match):
    with pytest.raises(error, match=match):
        HeadingCoordinates(*args)


def test_bad_call_shapes():
    tool = HeadingCoordinates(LINE, 0.0)
    with pytest.raises(ShapeError, match=r"operational point y must have shape \(3,\)"):
        tool.to_path(np.array([0.4, 0.0]))
    with pytest.raises(ShapeError, match=r"path coordinates p must have shape \(3,\)"):
        tool.jacobian(np.zeros(2))
    assert not tool.angles.flags.writeable and not tool.s_keys.flags.writeable
