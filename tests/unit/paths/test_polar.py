"""Polar coordinates: the paper's circle, its full turn, and its singular centre."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import PathDefinitionError, PathDomainError, ShapeError
from pathtrack.paths import PolarCircle


def test_paper_circle_starts_at_the_tool_point_and_turns_once():
    circle = PolarCircle([0.4, 0.0], 0.1)
    np.testing.assert_allclose(circle.path_point(0.0), [0.5, 0.0], atol=1e-15)
    np.testing.assert_allclose(circle.path_point(np.pi / 2), [0.4, 0.1], atol=1e-15)
    assert circle.length == pytest.approx(2 * np.pi)
    # Past pi the angle keeps growing instead of jumping to -pi.
    p = circle.to_path(circle.path_point(3.5), s_hint=3.4)
    assert p[1] == pytest.approx(3.5)
    # Without a hint, the end of the full turn maps into s_range.
    assert circle.to_path(circle.path_point(6.0))[1] == pytest.approx(6.0)


def test_radius_is_the_normal_coordinate():
    circle = PolarCircle([0.4, 0.0], 0.1)
    p = circle.to_path(np.array([0.515, 0.0]), s_hint=0.0)
    np.testing.assert_allclose(p, [0.115, 0.0], atol=1e-15)


def test_centre_is_rejected():
    circle = PolarCircle([0.4, 0.0], 0.1)
    with pytest.raises(PathDomainError, match=r"singular at the centre"):
        circle.to_path(np.array([0.4005, 0.0]), s_hint=0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"radius": -0.1}, "radius must be positive"),
        ({"radius": float("inf")}, "positive and finite"),
        ({"s_range": (1.0, 0.0)}, "s0 < sf"),
        ({"start_angle": float("nan")}, "start_angle must be finite"),
        ({"min_radius": 0.2}, r"min_radius must be in \(0, radius"),
    ],
)
def test_bad_definitions(kwargs, match):
    args = {"center": [0.4, 0.0], "radius": 0.1} | kwargs
    with pytest.raises(PathDefinitionError, match=match):
        PolarCircle(**args)


def test_centre_of_wrong_shape():
    with pytest.raises(ShapeError, match=r"circle center must have shape \(2,\)"):
        PolarCircle([0.4, 0.0, 0.0], 0.1)


def test_start_of_a_full_turn_maps_to_s0_without_a_hint():
    circle = PolarCircle([0.4, 0.0], 0.1)
    y = circle.path_point(-1e-15)  # round-off just below s0 = 0
    assert circle.to_path(y)[1] == pytest.approx(0.0, abs=1e-12)
    assert circle.to_path(circle.path_point(2 * np.pi - 1e-6))[1] == pytest.approx(2 * np.pi - 1e-6)
