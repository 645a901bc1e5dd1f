"""SphericalCircle: the cases mutation testing found untested (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import PathDomainError, ShapeError
from pathtrack.paths import SphericalCircle


def test_domain_errors_carry_s_and_name_the_singular_set():
    sphere = SphericalCircle([0.0, 0.0, 0.5], 0.2)
    with pytest.raises(PathDomainError, match=r"from the circle's centre: SphericalCircle") as info:
        sphere.to_operational(np.array([0.01, 0.0, 0.7]))
    assert info.value.s == 0.7
    with pytest.raises(PathDomainError, match="too close to a pole") as info:
        sphere.to_operational(np.array([0.2, 1.5, 0.8]))
    assert info.value.s == 0.8
    with pytest.raises(PathDomainError, match="too close to a pole") as info:
        sphere.to_path([0.001, 0.0, 0.7], s_hint=0.9)  # above the circle, near the axis
    assert info.value.s == 0.9
    with pytest.raises(ShapeError, match=r"^path coordinates p must have shape \(3,\)"):
        sphere.to_operational(np.zeros(2))
