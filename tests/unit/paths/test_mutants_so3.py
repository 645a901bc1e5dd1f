"""SO(3) helpers of the path systems: the cases mutation testing found untested (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import ShapeError
from pathtrack.paths._so3 import _SERIES_Q, _rate_coefficients, as_rotation, jacobian_coefficients


@pytest.mark.parametrize("q", [0.0, 1e-8, 0.1, 0.2499, _SERIES_Q, 0.2501, 1.0, 9.0])
def test_rate_coefficients_are_the_same_floats_as_jacobian_coefficients(q):
    # Both switch from the series to the closed forms at the same q (exactly 0.25 included),
    # so J_r and its rate are built on identical coefficients.
    assert _SERIES_Q == 0.25
    assert _rate_coefficients(q) == jacobian_coefficients(q)[1:]


def test_a_non_finite_rotation_is_rejected_by_name():
    with pytest.raises(ShapeError, match=r"^tool frame must be finite, got \[\[nan"):
        as_rotation([[np.nan, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "tool frame")
