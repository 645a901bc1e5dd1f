"""StraightLine: the cases mutation testing found untested (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import PathDefinitionError, ShapeError
from pathtrack.paths import StraightLine


def test_the_attributes_hold_the_given_line():
    line = StraightLine([0.3, -0.1, 0.2], [0.5, 0.2, 0.8], extension=0.05)
    np.testing.assert_array_equal(line.start, [0.3, -0.1, 0.2])
    np.testing.assert_array_equal(line.end, [0.5, 0.2, 0.8])
    assert line.extension == 0.05
    assert line.s_domain == (-0.05, pytest.approx(0.7 + 0.05, rel=1e-15))  # L = 0.7 m
    default = StraightLine([0.0, 0.0], [2.0, 0.0])
    assert default.extension == pytest.approx(0.2, rel=1e-15)  # 10 % of L = 2 m


def test_errors_name_the_bad_argument():
    with pytest.raises(ShapeError, match=r"^line start must be finite"):
        StraightLine([np.nan, 0.0], [1.0, 0.0])
    with pytest.raises(PathDefinitionError, match=r"^normal is only used by 3-D lines; got a 2-D"):
        StraightLine([0.0, 0.0], [1.0, 0.0], normal=[0.0, 1.0])


def test_call_errors_name_the_bad_argument():
    line = StraightLine([0.0, 0.0], [1.0, 0.0])
    with pytest.raises(ShapeError, match=r"^path coordinates p must have shape \(2,\)"):
        line.to_operational(np.zeros(3))
    with pytest.raises(ShapeError, match=r"^path coordinates p must have shape \(2,\)"):
        line.drift(np.zeros(3), np.zeros(2))


def test_a_large_normal_nearly_along_the_line_is_rejected():
    # The normal keeps 5e-7 of its length (1000 m) across the line: below 1e-6 of it.
    with pytest.raises(PathDefinitionError, match="must not be parallel"):
        StraightLine([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], normal=[1000.0, 5e-4, 0.0])
    # 2e-6 of its length is enough.
    line = StraightLine([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], normal=[1000.0, 2e-3, 0.0])
    np.testing.assert_allclose(line.normals[:, 0], [0.0, 1.0, 0.0], rtol=0, atol=1e-15)


def test_normal_errors_name_the_normal_and_the_tangent():
    with pytest.raises(ShapeError, match=r"^normal must be finite"):
        StraightLine([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], normal=[np.nan, 1.0, 0.0])
    with pytest.raises(PathDefinitionError,
                       match=r"path tangent \[0\.707106781187, 0\.707106781187, 0\.0\] "
                             r"\(or zero\)$"):
        StraightLine([0.0, 0.0, 0.0], [1.0, 1.0, 0.0], normal=[2.0, 2.0, 0.0])
