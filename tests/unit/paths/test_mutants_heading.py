"""HeadingCoordinates: the cases mutation testing found untested (issue 15)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pathtrack import PathDefinitionError, PathDomainError, ShapeError
from pathtrack.paths import HeadingCoordinates, PolarCircle, StraightLine


def test_the_attributes_come_from_the_position_system_and_the_keys():
    circle = PolarCircle([0.4, 0.0], 0.1, s_range=(0.5, 2.0))
    tool = HeadingCoordinates(circle, 1.0)  # a constant heading: one key at s0
    assert tool.s_keys.tolist() == [0.5]
    assert tool.angles.tolist() == [1.0]
    assert tool.s_unit == "rad"
    assert tool.s_domain == circle.s_domain == (-math.inf, math.inf)
    line = StraightLine([0.0, 0.0], [1.0, 0.0], extension=0.2)
    keyed = HeadingCoordinates(line, ([0.1, 0.6], [0, 2]))  # integer angles
    assert keyed.angles.dtype == np.float64 and keyed.angles.tolist() == [0.0, 2.0]
    assert keyed.s_unit == "m"
    assert keyed.s_domain == (-0.2, 1.2)


def test_errors_name_what_is_wrong():
    line = StraightLine([0.0, 0.0], [1.0, 0.0])
    with pytest.raises(PathDefinitionError,
                       match=r"^heading must be a float or a pair \(s_keys, angles\), got str "
                             r"'north'$"):
        HeadingCoordinates(line, "north")
    with pytest.raises(PathDefinitionError, match=r"^heading keys: s_keys must be strictly"):
        HeadingCoordinates(line, ([0.5, 0.2], [0.0, 1.0]))
    tool = HeadingCoordinates(line, 0.3)
    with pytest.raises(ShapeError, match=r"^path coordinates p must have shape \(3,\)"):
        tool.to_operational(np.zeros(2))
    with pytest.raises(PathDomainError, match="outside \\(-pi, pi\\]") as info:
        tool.to_operational(np.array([0.0, 3.5, 0.4]))
    assert info.value.s == 0.4
