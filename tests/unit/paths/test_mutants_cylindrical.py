"""CylindricalCircle: the cases mutation testing found untested (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import PathDomainError, ShapeError
from pathtrack.paths import CylindricalCircle


def test_errors_name_the_axis_and_carry_s():
    circle = CylindricalCircle([0.4, 0.0, 0.3], 0.1)
    near_axis = r"^point at 0\.005 m from the circle's axis: CylindricalCircle"
    with pytest.raises(PathDomainError, match=near_axis) as info:
        circle.to_operational(np.array([0.005, 0.0, 0.7]))
    assert info.value.s == 0.7
    with pytest.raises(PathDomainError, match=r"from the circle's axis: CylindricalCircle") as info:
        circle.to_path([0.4, 0.001, 0.5], s_hint=1.5)
    assert info.value.s == 1.5
    with pytest.raises(ShapeError, match=r"^path coordinates p must have shape \(3,\)"):
        circle.to_operational(np.zeros(2))
