"""Straight lines: arc length, the normals' orientation, the extension and bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import OperationalSpace, PathDefinitionError, PathDomainError, ShapeError
from pathtrack.paths import StraightLine


def test_planar_line_s_is_arc_length_and_x_the_left_offset():
    line = StraightLine([0.3, -0.1], [0.6, 0.3])  # length 0.5, direction (0.6, 0.8)
    assert line.space is OperationalSpace.PLANAR
    assert line.s_range == (0.0, pytest.approx(0.5))
    np.testing.assert_allclose(line.path_point(0.5), [0.6, 0.3], atol=1e-15)
    # 0.1 m to the left of the point at s = 0.25.
    y = np.array([0.45, 0.1]) + 0.1 * np.array([-0.8, 0.6])
    np.testing.assert_allclose(line.to_path(y), [0.1, 0.25], atol=1e-15)


def test_spatial_line_frame_is_right_handed_and_deterministic():
    line = StraightLine([0.1, 0.2, 0.3], [0.4, -0.1, 0.5])
    assert line.space is OperationalSpace.POSITION
    frame = np.column_stack([line.normals, line.tangent])  # (n1, n2, t)
    np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-15)
    assert np.linalg.det(frame) == pytest.approx(1.0)
    again = StraightLine([0.1, 0.2, 0.3], [0.4, -0.1, 0.5])
    np.testing.assert_array_equal(again.normals, line.normals)
    np.testing.assert_allclose(line.jacobian(np.zeros(3)), frame, atol=0)


def test_given_normal_fixes_the_first_normal():
    line = StraightLine([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], normal=[0.3, 0.0, 2.0])
    np.testing.assert_allclose(line.normals[:, 0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(line.normals[:, 1], [0.0, -1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(line.to_path([0.2, 0.0, 0.05]), [0.05, 0.0, 0.2], atol=1e-15)


def test_extension_bounds_the_domain():
    line = StraightLine([0.0, 0.0], [2.0, 0.0])
    assert line.s_domain == (pytest.approx(-0.2), pytest.approx(2.2))
    np.testing.assert_allclose(line.to_path([2.15, 0.1]), [0.1, 2.15], atol=1e-15)
    with pytest.raises(PathDomainError, match=r"s = 2.25 m is outside the domain") as info:
        line.to_path([2.25, 0.0])
    assert info.value.s == pytest.approx(2.25)
    tight = StraightLine([0.0, 0.0], [2.0, 0.0], extension=0.0)
    with pytest.raises(PathDomainError, match="outside the domain"):
        tight.to_operational(np.array([0.0, -1e-9]))


def test_jacobian_is_constant_and_drift_zero():
    line = StraightLine([0.0, 0.0, 0.0], [0.0, 1.0, 1.0])
    J = line.jacobian(np.array([0.1, -0.2, 0.5]))
    np.testing.assert_array_equal(J, line.jacobian(np.array([0.0, 0.3, 1.1])))
    np.testing.assert_array_equal(line.drift(np.zeros(3), np.ones(3)), np.zeros(3))


@pytest.mark.parametrize(
    ("args", "kwargs", "error", "match"),
    [
        (([0.1, 0.2], [0.1, 0.2]), {}, PathDefinitionError, "positive length"),
        (([0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]), {}, ShapeError, r"\(2,\) or \(3,\)"),
        (([0.0, 0.0], [1.0, 0.0, 0.0]), {}, ShapeError, r"line end .* must have shape \(2,\)"),
        (([0.0, 0.0], [np.nan, 0.0]), {}, ShapeError, "must be finite"),
        (([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]), {"normal": [2.0, 0.0, 0.0]}, PathDefinitionError,
         "must not be parallel"),
        (([0.0, 0.0], [1.0, 0.0]), {"normal": [0.0, 1.0]}, PathDefinitionError, "only used by 3-D"),
        (([0.0, 0.0], [1.0, 0.0]), {"extension": -0.1}, PathDefinitionError, "extension must be"),
    ],
)
def test_bad_definitions(args, kwargs, error, match):
    with pytest.raises(error, match=match):
        StraightLine(*args, **kwargs)


def test_stored_arrays_are_read_only():
    line = StraightLine([0.0, 0.0], [1.0, 0.0])
    for array in (line.start, line.end, line.tangent, line.normals):
        assert not array.flags.writeable
