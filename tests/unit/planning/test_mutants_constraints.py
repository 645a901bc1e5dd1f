"""PathInequalities: names through the constructors, stacking and selection, and the
texts of its errors (found by mutation testing, issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.exceptions import ShapeError
from pathtrack.planning import PathInequalities


def _ineq(k, names=None, n=3):
    a = np.arange(1.0, n * k + 1).reshape(n, k)
    return PathInequalities(a, -a, -np.ones((n, k)), np.ones((n, k)), names)


def test_velocity_rows_keep_their_names_and_report_the_bad_limits():
    dq = np.array([[1.0, 0.0], [2.0, -1.0]])
    assert PathInequalities.velocity_rows(dq, 2.0, names=["v1", "v2"]).names == ("v1", "v2")
    assert PathInequalities.velocity_rows(dq, 2.0).names is None
    with pytest.raises(ShapeError, match=r"v_max must be positive, got \[-1\.  2\.\]"):
        PathInequalities.velocity_rows(dq, [2.0, -1.0])
    with pytest.raises(ShapeError, match=r"^dq_ds must have shape \(N\+1, n\), got shape \(2,\)$"):
        PathInequalities.velocity_rows([1.0, 2.0], 1.0)


def test_from_affine_errors_say_what_is_wrong():
    a = np.ones((3, 2))
    with pytest.raises(ShapeError, match=r"^coef_u must have shape \(N\+1, k\), got shape \(3,\)$"):
        PathInequalities.from_affine(np.ones(3), np.ones(3), 0.0, -1.0, 1.0)
    with pytest.raises(ShapeError, match="^const must be finite$"):
        PathInequalities.from_affine(a, a, [0.0, np.inf], -1.0, 1.0)


def test_stacked_unnamed_parts_are_numbered_in_the_result():
    both = _ineq(1).stack(_ineq(2, ("j1", "j2")), _ineq(2))
    assert both.names == ("row 0", "j1", "j2", "row 3", "row 4")
    assert _ineq(2).stack(_ineq(1)).names is None
    np.testing.assert_array_equal(both.coef_u[:, 3:], _ineq(2).coef_u)


def test_selecting_rows_of_unnamed_inequalities_keeps_them_unnamed():
    picked = _ineq(3).select_rows([2, 0])
    assert picked.names is None
    assert picked.row_names == ("row 0", "row 1")
    np.testing.assert_array_equal(picked.coef_u, _ineq(3).coef_u[:, [2, 0]])


def test_evaluate_is_linear_in_u_and_x_at_every_node():
    ineq = _ineq(2)
    values = ineq.evaluate([1, 0, 2], [0, 1, 1])  # integers are taken as floats
    np.testing.assert_array_equal(values, [[1.0, 2.0], [-3.0, -4.0], [5.0, 6.0]])


def test_repr_names_the_nodes_and_rows():
    assert repr(_ineq(2, ("j1", "j2"))) == "PathInequalities(nodes=3, rows=['j1', 'j2'])"
