"""Gains as matrices: float whatever the input, and as JSON."""

from __future__ import annotations

import numpy as np

from pathtrack.control.gains import TrackingGains, gain_matrix


def test_integer_gains_give_float_matrices():
    for value, expected in ((3, 3.0 * np.eye(2)), ([1, 2], np.diag([1.0, 2.0])),
                            ([[1, 2], [3, 4]], np.array([[1.0, 2.0], [3.0, 4.0]]))):
        matrix = gain_matrix(value, 2, "kp")
        assert matrix.dtype == np.float64
        np.testing.assert_array_equal(matrix, expected)


def test_gains_as_json_values():
    gains = TrackingGains(kp=np.diag([1.0, 2.0]), kv=3.0)
    assert gains.as_dict() == {"kp": [[1.0, 0.0], [0.0, 2.0]], "kv": 3.0, "ki": 1e5,
                               "ks": 20.0}


def test_a_gain_of_another_shape_names_the_shapes_it_takes():
    import pytest

    from pathtrack.exceptions import ShapeError

    with pytest.raises(ShapeError, match=r"gain kv must be a scalar, \(2,\) or \(2, 2\); "
                                         r"got shape \(3,\)"):
        gain_matrix([1.0, 2.0, 3.0], 2, "kv")
