"""PathInequalities: validation, constructors, stacking."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.exceptions import ShapeError
from pathtrack.planning import PathInequalities


def _rows(n=4, k=2, seed=0):
    rng = np.random.default_rng(seed)
    return (
        rng.normal(size=(n, k)),
        rng.normal(size=(n, k)),
        -np.ones((n, k)),
        np.ones((n, k)),
    )


def test_arrays_are_read_only_copies():
    a, b, lo, hi = _rows()
    ineq = PathInequalities(a, b, lo, hi)
    a[0, 0] = 99.0
    assert ineq.coef_u[0, 0] != 99.0
    with pytest.raises(ValueError):
        ineq.coef_u[0, 0] = 1.0
    assert ineq.n_nodes == 4 and ineq.n_rows == 2
    assert ineq.row_names == ("row 0", "row 1")


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("coef_u", np.ones((3, 2)), "shape"),
        ("coef_x", np.ones(4), "2-D"),
        ("coef_u", np.full((4, 2), np.nan), "finite"),
        ("coef_x", np.full((4, 2), np.inf), "finite"),
        ("lower", np.full((4, 2), np.nan), "NaN"),
        ("upper", np.full((4, 2), np.nan), "NaN"),
        ("lower", np.full((4, 2), 2.0), "greater than upper"),
        ("lower", np.full((4, 2), np.inf), r"\+inf"),
        ("upper", np.full((4, 2), -np.inf), "-inf"),
    ],
)
def test_invalid_arrays_raise(field, value, match):
    a, b, lo, hi = _rows()
    kwargs = dict(coef_u=a, coef_x=b, lower=lo, upper=hi)
    kwargs[field] = value
    with pytest.raises(ShapeError, match=match):
        PathInequalities(**kwargs)


def test_error_names_node_and_row():
    a, b, lo, hi = _rows()
    lo[2, 1] = 5.0
    with pytest.raises(ShapeError, match="node 2, row 1"):
        PathInequalities(a, b, lo, hi)


def test_infinite_bounds_allowed():
    a, b, lo, hi = _rows()
    lo[:, 0] = -np.inf
    hi[:, 1] = np.inf
    ineq = PathInequalities(a, b, lo, hi)
    assert np.isinf(ineq.lower[0, 0]) and np.isinf(ineq.upper[0, 1])


def test_names_length_checked():
    a, b, lo, hi = _rows()
    with pytest.raises(ShapeError, match="names"):
        PathInequalities(a, b, lo, hi, names=("j1",))
    ineq = PathInequalities(a, b, lo, hi, names=["j1", "j2"])
    assert ineq.names == ("j1", "j2")


def test_needs_two_nodes():
    with pytest.raises(ShapeError, match="2 nodes"):
        PathInequalities(np.ones((1, 1)), np.ones((1, 1)), -np.ones((1, 1)), np.ones((1, 1)))


def test_from_affine_moves_constant_into_bounds():
    a, b, _, _ = _rows()
    c = np.array([[0.5, -0.25]] * 4)
    ineq = PathInequalities.from_affine(a, b, c, [-2.0, -1.0], [2.0, 1.0], names=["j1", "j2"])
    np.testing.assert_array_equal(ineq.lower, [[-2.5, -0.75]] * 4)
    np.testing.assert_array_equal(ineq.upper, [[1.5, 1.25]] * 4)
    u, x = np.full(4, 0.3), np.full(4, 0.7)
    tau = ineq.evaluate(u, x) + c
    np.testing.assert_allclose(tau, a * 0.3 + b * 0.7 + c)
    with pytest.raises(ShapeError, match="broadcast"):
        PathInequalities.from_affine(a, b, c, [-1.0, -1.0, -1.0], [1.0, 1.0, 1.0])


def test_velocity_rows():
    dq = np.array([[1.0, 0.0], [2.0, -1.0], [0.5, 0.5]])
    ineq = PathInequalities.velocity_rows(dq, [2.0, 3.0], names=["v1", "v2"])
    np.testing.assert_array_equal(ineq.coef_u, 0.0)
    np.testing.assert_array_equal(ineq.coef_x, dq**2)
    np.testing.assert_array_equal(ineq.upper, [[4.0, 9.0]] * 3)
    assert np.all(np.isneginf(ineq.lower))
    with pytest.raises(ShapeError, match="positive"):
        PathInequalities.velocity_rows(dq, [0.0, 1.0])


def test_stack_concatenates_rows_and_names():
    a, b, lo, hi = _rows()
    first = PathInequalities(a, b, lo, hi, names=("j1", "j2"))
    second = PathInequalities(a[:, :1], b[:, :1], lo[:, :1], hi[:, :1])
    both = first.stack(second)
    assert both.n_rows == 3
    assert both.names == ("j1", "j2", "row 2")
    np.testing.assert_array_equal(both.coef_u[:, 2], a[:, 0])
    np.testing.assert_array_equal(both.select_rows([2]).coef_u[:, 0], a[:, 0])
    assert first.stack(second).select_rows([0, 2]).names == ("j1", "row 2")
    unnamed = PathInequalities(a, b, lo, hi).stack(second)
    assert unnamed.names is None and unnamed.row_names[2] == "row 2"
    with pytest.raises(ShapeError, match="nodes"):
        first.stack(PathInequalities(a[:3], b[:3], lo[:3], hi[:3]))
