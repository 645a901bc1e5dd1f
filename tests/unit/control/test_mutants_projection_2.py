"""More survivors of a mutation run over control/projection.py (issue 15): the relative
thresholds at their exact ties, the sets of no joints, the empty index tables, the cache of
daqp's bounds and the dtypes the projector hands on (see docs/DEVELOPING.md, "Mutation
testing of the core")."""

from __future__ import annotations

import math

import numpy as np
import pytest
import qpsolvers

from pathtrack.control import projection
from pathtrack.control.projection import (
    Projector,
    ReachableSet,
    interval_with_null,
    reachable_set,
    zonotope_rows,
)

_OTHERS = [s for s in ("osqp", "quadprog") if s in qpsolvers.available_solvers]


def test_slopes_exactly_the_relative_tolerance_apart_are_parallel():
    """beta = slope_i - slope_j equal to flat = 1e-12 max|slope| (either sign) counts as
    parallel: the pair only checks its gap, it is not a bound gap / beta near the origin."""
    # slopes -sigma / mu: 1e-12, -0.0 and -1 (so flat = 1e-12 exactly); joint 2 bounds
    # sdd to about +-10. Joints 0 and 1: a gap of 1e-12 as the pair (0, 1) ...
    rows = (
        [0.0, 0.0, 0.0],
        [-1e-12, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [-0.5, -0.5, -10.0],
        [0.5, -0.5 + 1e-12, 10.0],
    )
    lo, hi = interval_with_null(*rows)
    assert lo == pytest.approx(-9.5, abs=1e-9) and hi == pytest.approx(10.5, abs=1e-9)
    # ... and as the pair (1, 0), where beta = -flat
    rows = (
        [0.0, 0.0, 0.0],
        [-1e-12, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [-0.5, 0.5 - 1e-12, -10.0],
        [0.5, 1.0, 10.0],
    )
    lo, hi = interval_with_null(*rows)
    assert lo == pytest.approx(-10.5, abs=1e-9) and hi == pytest.approx(9.5, abs=1e-9)


def test_reachable_set_of_no_joints_bounds_nothing():
    """No joint rows at all (m~s empty): the empty set of half-spaces, which holds every
    xdd, not an error from the largest |m~s| of nothing."""
    empty = np.zeros(0)
    reachable = reachable_set(np.zeros((0, 2)), empty, empty, empty)
    assert reachable.G.shape == (0, 2) and reachable.h.shape == (0,)
    assert reachable.contains(np.array([1e6, -1e6]))


def test_a_pair_row_of_exactly_the_relative_norm_is_dropped():
    """G = C_j - C_i of norm exactly 1e-12 of the largest counts as parallel joints (the
    threshold is strict): joints 0 and 1 (M~x 0 and 1e-12) give no row, 4 rows are left."""
    M_x = np.array([[0.0], [1e-12], [1.0]])
    reachable = reachable_set(M_x, np.ones(3), -np.ones(3), np.ones(3))
    np.testing.assert_allclose(reachable.G, [[1.0], [1.0], [-1.0], [-1.0]], rtol=1e-15)
    np.testing.assert_allclose(reachable.h, [2.0, 2.0, 2.0, 2.0], rtol=1e-11)


def test_a_facet_of_exactly_the_relative_norm_is_dropped():
    """zonotope_rows drops a facet whose normal has exactly 1e-12 of the largest norm: for
    A = diag(1e-12, 1) the normals are the rows of A^-1, of norms 1e12 and 1."""
    G, lo, hi = zonotope_rows(np.diag([1e-12, 1.0]), -np.ones(2), np.ones(2))
    np.testing.assert_allclose(G, [[1.0, 0.0]], rtol=1e-15)
    np.testing.assert_allclose(lo, [-1e-12], rtol=1e-15)
    np.testing.assert_allclose(hi, [1e-12], rtol=1e-15)


def test_the_facet_tables_of_a_square_arm_are_index_arrays(monkeypatch):
    """nv == m: one generator left out per facet, and the minor table is [[]], still of
    integer dtype (an empty list would make a float array). Built afresh: an empty
    cache, since another test may have filled it (then mutmut's run never built them)."""
    monkeypatch.setattr(projection, "_FACETS", {})
    others, minors, signs = projection._facet_tables(3, 3)
    np.testing.assert_array_equal(others, [[0], [1], [2]])
    assert minors.shape == (1, 0) and minors.dtype.kind == "i"
    assert others.dtype.kind == "i"
    np.testing.assert_array_equal(signs, [1.0])


def test_daqps_bounds_are_made_once_per_row_count():
    """The arrays (-1e30, 0) handed to daqp are cached: the same objects for a row count."""
    projector = Projector("daqp")
    blower, sense = projector._daqp_bounds(3)
    np.testing.assert_array_equal(blower, [-1e30] * 3)
    np.testing.assert_array_equal(sense, [0, 0, 0])
    assert sense.dtype == np.intc
    again = projector._daqp_bounds(3)
    assert again[0] is blower and again[1] is sense
    assert projector._daqp_bounds(4)[0].shape == (4,)
    assert projector._daqp_bounds(3)[0] is blower


def test_an_unsigned_target_is_negated_as_floats():
    """q = -xdd_c is formed on floats: an unsigned xdd_c = (3, 1) is projected as (3, 1),
    not as the wrapped-around -(3, 1) = (253, 255) of uint8."""
    box = ReachableSet(G=np.vstack([np.eye(2), -np.eye(2)]), h=np.full(4, 10.0))
    for dtype in (np.uint8, np.int64):
        xdd = Projector("daqp").project(np.array([3, 1], dtype=dtype), box)
        np.testing.assert_allclose(xdd, [3.0, 1.0], atol=1e-12)


@pytest.mark.parametrize("solver", _OTHERS)
def test_a_single_precision_answer_comes_back_in_double(solver, monkeypatch):
    """A qpsolvers interface may answer in float32 (jaxopt's, without JAX's x64): _run
    returns float64."""
    projector = Projector(solver)
    answer = qpsolvers.Solution(qpsolvers.Problem(np.eye(1), np.zeros(1)))
    answer.found, answer.x = True, np.array([0.5], dtype=np.float32)
    monkeypatch.setattr(projector, "_solve_problem", lambda problem, solver, **o: answer)
    x = projector.solve(np.eye(1), np.zeros(1), np.array([[1.0]]), np.array([1.0]))
    assert x.dtype == np.float64
    assert x.tolist() == [0.5]
    assert not math.isnan(projector.last_solve_time)
