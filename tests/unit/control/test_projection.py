"""The projection onto U~' against a closed form (n = 2) and bounded least squares (any n)."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
from hypothesis import given
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

from pathtrack import SolverError
from pathtrack.control.projection import Projector, reachable_set, sdd_interval

# proxqp is left out: at tolerances tight enough for torque limits it fails to
# converge on some n >= 6 projections (seen with seeds 79 and others).
SOLVERS = [s for s in ("daqp", "quadprog", "osqp", "clarabel")
           if s in qpsolvers.available_solvers]
seeds = st.integers(min_value=0, max_value=2**32 - 1)


def _random_problem(rng, n):
    """A well-conditioned M~ = M H and a box containing the origin's neighbourhood."""
    M_tilde = rng.normal(size=(n, n)) + 2.0 * np.eye(n)
    tau_max = rng.uniform(0.5, 3.0, n)
    b_tilde = rng.uniform(-0.4, 0.4, n) * tau_max
    lower, upper = -tau_max - b_tilde, tau_max - b_tilde
    return M_tilde[:, :-1], M_tilde[:, -1], lower, upper, np.linalg.inv(M_tilde)


def _brute_force(M_inv, lower, upper, xdd_c):
    """Closest A_x tau~ to xdd_c over the box, A = M~^-1 (scipy's bounded least squares)."""
    A_x = M_inv[:-1]
    result = lsq_linear(A_x, xdd_c, bounds=(lower, upper), method="bvls", tol=1e-14)
    return A_x @ result.x


@pytest.mark.parametrize("solver", SOLVERS)
@given(seed=seeds)
def test_n2_projection_is_the_interval_clip(solver, seed):
    rng = np.random.default_rng(seed)
    M_x, m_s, lower, upper, M_inv = _random_problem(rng, 2)
    A_x = M_inv[0]
    lo = float(np.sum(np.minimum(A_x * lower, A_x * upper)))
    hi = float(np.sum(np.maximum(A_x * lower, A_x * upper)))
    xdd_c = np.array([rng.choice([-1.0, 1.0]) * rng.uniform(1.01, 3.0) * max(abs(lo), abs(hi))])
    reachable = reachable_set(M_x, m_s, lower, upper)
    projected = Projector(solver).project(xdd_c, reachable)
    expected = np.clip(xdd_c, lo, hi)
    tol = 1e-6 if solver in ("osqp", "clarabel") else 1e-9
    np.testing.assert_allclose(projected, expected, atol=tol * (1 + abs(hi - lo)))
    # and the interval of sdd it leaves is (almost) a single point
    s_lo, s_hi = sdd_interval(M_x, m_s, lower, upper, projected)
    assert s_hi - s_lo < 1e-4 * (1 + abs(s_lo))


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("n", [3, 6, 7])
@given(seed=seeds)
def test_projection_matches_bounded_least_squares(solver, n, seed):
    rng = np.random.default_rng(seed)
    M_x, m_s, lower, upper, M_inv = _random_problem(rng, n)
    xdd_c = rng.normal(scale=20.0, size=n - 1)
    reachable = reachable_set(M_x, m_s, lower, upper)
    projected = Projector(solver).project(xdd_c, reachable)
    expected = _brute_force(M_inv, lower, upper, xdd_c)
    scale = 1 + np.abs(expected).max()
    tol = 1e-5 if solver in ("osqp", "clarabel") else 1e-8
    np.testing.assert_allclose(projected, expected, atol=tol * scale)
    s_lo, s_hi = sdd_interval(M_x, m_s, lower, upper, projected)
    assert s_lo <= s_hi + 1e-6 * scale


@given(seed=seeds)
def test_reachable_set_agrees_with_the_sdd_interval(seed):
    """xdd is in U~' exactly when eq (22) leaves a non-empty sdd interval."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    M_x, m_s, lower, upper, _ = _random_problem(rng, n)
    draw = rng.uniform()
    if draw < 0.3:
        m_s[0] = 0.0  # a joint whose m~s vanishes (eq 22's note)
    elif draw < 0.45:
        m_s[0] = 1e-300  # one so small that 1 / m~s overflows: it counts as vanished
    elif draw < 0.6:
        m_s[0] = 1e-13 * np.abs(m_s).max()  # below the interval's 1e-12 relative: vanished
    reachable = reachable_set(M_x, m_s, lower, upper)
    assert np.all(np.isfinite(reachable.G)) and np.all(np.isfinite(reachable.h))
    for _ in range(20):
        xdd = rng.normal(scale=2.0, size=n - 1)
        s_lo, s_hi = sdd_interval(M_x, m_s, lower, upper, xdd)
        margin = reachable.G @ xdd - reachable.h
        if np.max(margin) < -1e-9:
            assert s_lo <= s_hi
        elif np.max(margin) > 1e-9:
            assert s_lo > s_hi


def test_unknown_solver_lists_the_installed_ones():
    with pytest.raises(SolverError, match=r"'nosuch' is not available; installed: \[.*'daqp'"):
        Projector("nosuch")


#: One projector for every example: what it keeps between solves (daqp's bounds and
#: constraint kinds per row count) must not change an answer.
_DAQP = Projector("daqp") if "daqp" in qpsolvers.available_solvers else None


@pytest.mark.skipif(_DAQP is None, reason="daqp not installed")
@pytest.mark.parametrize("n", [2, 3, 6, 7])
@given(seed=seeds)
def test_daqp_called_directly_answers_as_through_qpsolvers(n, seed):
    """solver="daqp" calls daqp.solve itself (no qpsolvers Problem per step): the same
    arguments as qpsolvers' daqp interface, so the same answer, to the last bit."""
    rng = np.random.default_rng(seed)
    M_x, m_s, lower, upper, _ = _random_problem(rng, n)
    xdd_c = rng.normal(scale=20.0, size=n - 1)
    reachable = reachable_set(M_x, m_s, lower, upper)
    direct = _DAQP.solve(np.eye(n - 1), -xdd_c, reachable.G, reachable.h)
    problem = qpsolvers.Problem(P=np.eye(n - 1), q=-xdd_c, G=reachable.G, h=reachable.h)
    through = qpsolvers.solve_problem(problem, solver="daqp").x
    np.testing.assert_array_equal(direct, through)


def test_daqp_called_directly_reports_an_infeasible_qp_with_its_problem(monkeypatch):
    projector = Projector("daqp")
    monkeypatch.setattr(qpsolvers, "solve_problem", None)  # not on this path
    G = np.array([[1.0], [-1.0]])
    with pytest.raises(SolverError, match=r"'daqp' found no solution \(exit flag -?\d+\)") as info:
        projector.solve(np.eye(1), np.zeros(1), G, np.array([-1.0, -1.0]))  # x <= -1, x >= 1
    assert info.value.problem is not None and np.array_equal(info.value.problem.G, G)


def test_contains_is_the_half_spaces_with_their_tolerance():
    from pathtrack.control.projection import ReachableSet

    box = ReachableSet(G=np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]]),
                       h=np.array([1.0, 2.0, 0.5]))
    assert box.contains(np.array([0.5, 0.0])) and box.contains(np.array([-2.0, 0.5]))
    assert box.contains(np.array([1.0 + 5e-10, 0.0]))  # within the default 1e-9
    assert not box.contains(np.array([1.0 + 2e-9, 0.0]))
    assert not box.contains(np.array([1.0 + 5e-10, 0.0]), 0.0)
    assert not box.contains(np.array([0.0, 0.6])) and not box.contains(np.array([-2.1, 0.0]))
    assert not box.contains(np.array([np.nan, 0.0]))
    assert ReachableSet(G=np.zeros((0, 2)), h=np.zeros(0)).contains(np.array([1e9, -1e9]))


def test_pull_inside_scales_toward_the_origin_onto_the_boundary():
    from pathtrack.control.projection import ReachableSet, pull_inside

    box = ReachableSet(G=np.array([[1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]),
                       h=np.array([1.0, 2.0, 2.0]))
    inside = np.array([0.5, -1.0])
    np.testing.assert_array_equal(pull_inside(inside, box), inside)  # alpha = 1
    outside = np.array([4.0, 2.0])  # rows 1 and 2 ahead: alpha = min(1/4, 2/2) = 0.25
    np.testing.assert_allclose(pull_inside(outside, box), [1.0, 0.5], rtol=1e-15)
    # a set that leaves out the origin: alpha < 0 is clipped to 0 (the origin)
    away = ReachableSet(G=np.array([[1.0, 0.0]]), h=np.array([-1.0]))
    np.testing.assert_array_equal(pull_inside(np.array([3.0, 1.0]), away), [0.0, 0.0])


def test_reachable_set_rows_are_unit_and_a_parallel_pair_bounds_nothing():
    """Two joints whose rows M~x_i / m~s_i coincide give a pair row of zero: it is dropped
    (it bounds nothing), the other rows are unit normals, and the set agrees with eq 22."""
    rng = np.random.default_rng(11)
    M_x, m_s, lower, upper, _ = _random_problem(rng, 4)
    M_x[1] = M_x[0] * (m_s[1] / m_s[0])  # joints 0 and 1: parallel in (xdd, sdd)
    reachable = reachable_set(M_x, m_s, lower, upper)
    assert reachable.G.shape == (4 * 3 - 2, 3)  # 12 ordered pairs less the parallel two
    np.testing.assert_allclose(np.linalg.norm(reachable.G, axis=1), 1.0, rtol=1e-14)
    for _ in range(200):
        xdd = rng.normal(scale=2.0, size=3)
        s_lo, s_hi = sdd_interval(M_x, m_s, lower, upper, xdd)
        margin = float(np.max(reachable.G @ xdd - reachable.h))
        if abs(margin) > 1e-9:
            assert (margin < 0) == (s_lo <= s_hi)


@pytest.mark.skipif(_DAQP is None, reason="daqp not installed")
def test_a_daqp_exception_is_a_solver_error_with_its_problem_and_the_time_is_kept(monkeypatch):
    projector = Projector("daqp")
    P, q, G, h = np.eye(2), np.array([1.0, -2.0]), np.array([[1.0, 1.0]]), np.array([0.5])
    x = projector.solve(P, q, G, h)
    # -q = (-1, 2) leaves x1 + x2 <= 0.5 by 0.5: projected along (1, 1) / 2
    np.testing.assert_allclose(x, [-1.25, 1.75], atol=1e-12)
    assert 0.0 < projector.last_solve_time < 0.5

    def broken(*args):
        raise ValueError("planted")

    monkeypatch.setattr(projector, "_daqp", broken)
    with pytest.raises(SolverError, match=r"QP solver 'daqp' failed: planted") as info:
        projector.solve(P, q, G, h)
    problem = info.value.problem
    for name, value in (("P", P), ("q", q), ("G", G), ("h", h)):
        np.testing.assert_array_equal(getattr(problem, name), value)
    assert 0.0 < projector.last_solve_time < 0.5
