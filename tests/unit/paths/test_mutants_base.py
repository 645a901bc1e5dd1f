"""PathCoordinates' default float kernels, checks and repr (mutation testing, issue 15).

The shipped families override the float kernels; a user's system that implements only
the public contract gets them from the base class, checked here on a small one.
"""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import OperationalSpace, PathDomainError, ShapeError
from pathtrack.paths import PolarCircle, StraightLine
from pathtrack.paths.base import PathCoordinates


class Sheared(PathCoordinates):
    """``y = [x + s^2, s]``: ``J1 = [[1, 2 s], [0, 1]]``, drift ``[2 sd^2, 0]``."""

    def __init__(self) -> None:
        self.space = OperationalSpace.PLANAR
        self.x_desired = np.zeros(1)
        self.s_range = (0.0, 1.0)
        self.hints: list = []

    def to_operational(self, p):
        x, s = self.check_p(p)
        return np.array([x + s * s, s])

    def to_path(self, y, s_hint=None):
        self.hints.append(s_hint)
        y0, y1 = self.check_point(y)
        return np.array([y0 - y1 * y1, y1])

    def jacobian(self, p):
        _, s = self.check_p(p)
        return np.array([[1.0, 2.0 * s], [0.0, 1.0]])

    def drift(self, p, pd):
        return np.array([2.0 * pd[1] ** 2, 0.0])


def test_the_default_float_kernels_go_through_the_public_methods():
    coords = Sheared()
    p = coords._path_floats([0.5, 0.3], 0.25)
    assert p == pytest.approx([0.41, 0.3], abs=1e-15)
    assert isinstance(p, list) and coords.hints == [0.25]
    assert coords._jacobian_flat([0.1, 0.3]) == [1.0, 0.6, 0.0, 1.0]  # row-major
    assert coords._drift_floats([0.1, 0.3], [0.7, 0.5]) == [0.5, 0.0]
    p, J = coords._frame_floats([0.5, 0.3], 0.2)
    assert p == pytest.approx([0.41, 0.3], abs=1e-15)
    np.testing.assert_array_equal(J, [[1.0, 0.6], [0.0, 1.0]])
    assert coords.hints == [0.25, 0.2]



class Cubic(Sheared):
    """``y = [x + s^3 / 3, s]``: ``J1 = [[1, s^2], [0, 1]]``, drift ``[2 s sd^2, 0]``,
    which depends on ``p`` (the default kernel must pass it on)."""

    def to_operational(self, p):
        x, s = self.check_p(p)
        return np.array([x + s**3 / 3.0, s])

    def to_path(self, y, s_hint=None):
        y0, y1 = self.check_point(y)
        return np.array([y0 - y1**3 / 3.0, y1])

    def jacobian(self, p):
        _, s = self.check_p(p)
        return np.array([[1.0, s * s], [0.0, 1.0]])

    def drift(self, p, pd):
        return np.array([2.0 * p[1] * pd[1] ** 2, 0.0])


def test_the_default_drift_kernel_passes_p_on():
    """The drift at s = 0.3 with sd = 0.5: 2 * 0.3 * 0.25 = 0.15 (at p = 0 it would be 0)."""
    coords = Cubic()
    assert coords._drift_floats([0.1, 0.3], [0.7, 0.5]) == pytest.approx([0.15, 0.0],
                                                                          abs=1e-15)

def test_frame_is_to_path_and_the_jacobian_there():
    coords = Sheared()
    p, J = coords.frame(np.array([0.5, 0.3]), s_hint=0.35)
    np.testing.assert_allclose(p, [0.41, 0.3], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(J, [[1.0, 0.6], [0.0, 1.0]])
    assert coords.hints == [0.35]


def test_the_checks_convert_and_name_what_is_wrong():
    coords = Sheared()
    y = coords.check_point([1, 2])
    assert y.dtype == np.float64 and y.tolist() == [1.0, 2.0]
    assert coords.check_p((0.5, 3)).tolist() == [0.5, 3.0]
    with pytest.raises(ShapeError, match=r"^operational point y must have shape \(2,\)"):
        coords.check_point([1.0, 2.0, 3.0])
    with pytest.raises(ShapeError, match=r"^path coordinates p must have shape \(2,\)"):
        coords.check_p([1.0])


def test_repr_names_the_class_space_range_and_desired_offsets():
    circle = PolarCircle([0.4, 0.0], 0.123456, s_range=(0.0, 2.0))
    assert repr(circle) == "PolarCircle(space=planar, s_range=(0.0, 2.0), x_desired=[0.1235])"


def test_the_domain_error_names_the_system_and_its_range():
    line = StraightLine([0.0, 0.0], [1.0, 0.0], extension=0.1)
    message = (r"^s = 1\.5 m is outside the domain \[-0\.1, 1\.1\] of StraightLine "
               r"\(path s_range \(0\.0, 1\.0\)\)$")
    with pytest.raises(PathDomainError, match=message):
        line.check_s(1.5)
