"""PolarCircle: the cases mutation testing found untested (issue 15)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pathtrack import PathDefinitionError, PathDomainError
from pathtrack.paths import PolarCircle


def test_clockwise_runs_the_other_way_from_start_angle():
    circle = PolarCircle([0.1, -0.2], 0.25, start_angle=0.7, clockwise=True)
    assert circle.sigma == -1.0
    # theta = 0.7 - s
    np.testing.assert_allclose(circle.path_point(0.5),
                               [0.1 + 0.25 * math.cos(0.2), -0.2 + 0.25 * math.sin(0.2)],
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(circle.to_path([0.1, -0.2 + 0.3], s_hint=0.0),
                               [0.3, 0.7 - 0.5 * math.pi], rtol=0, atol=1e-15)
    # J1's s column is the velocity per unit s: clockwise, r (sin theta, -cos theta)
    J = circle.jacobian(np.array([0.25, 0.5]))
    np.testing.assert_allclose(J[:, 1], [0.25 * math.sin(0.2), -0.25 * math.cos(0.2)],
                               rtol=0, atol=1e-15)


def test_without_a_hint_s_is_the_branch_nearest_to_the_range():
    # s_range (0, 1) rad: an angle outside it maps to the branch nearest to the range.
    circle = PolarCircle([0.0, 0.0], 1.0, s_range=(0.0, 1.0))
    for angle, s in ((0.5, 0.5), (3.0, 3.0), (5.5, 5.5 - 2 * math.pi), (-0.4, -0.4)):
        y = [math.cos(angle), math.sin(angle)]
        assert circle.to_path(y)[1] == pytest.approx(s, abs=1e-14)


def test_domain_errors_carry_s():
    circle = PolarCircle([0.4, 0.0], 0.1)
    with pytest.raises(PathDomainError, match=r"^point at radius 0\.005 m") as info:
        circle.to_operational(np.array([0.005, 0.7]))
    assert info.value.s == 0.7
    with pytest.raises(PathDomainError, match="singular at the centre") as info:
        circle.to_path([0.4, 0.001], s_hint=1.5)
    assert info.value.s == 1.5


def test_min_radius_must_be_below_the_radius():
    with pytest.raises(PathDefinitionError, match=r"min_radius must be in \(0, radius"):
        PolarCircle([0.0, 0.0], 0.1, min_radius=0.1)
    assert PolarCircle([0.0, 0.0], 0.1, min_radius=0.099).min_radius == 0.099
