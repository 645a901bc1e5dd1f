"""Survivors of a mutation run over control/projection.py (issue 15): the sdd intervals
against linear programs, their thresholds and edge cases, the caches, and the QP paths
other than daqp's (see docs/DEVELOPING.md, "Mutation testing of the core")."""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest
import qpsolvers
from qpsolvers.warnings import SparseConversionWarning
from scipy.optimize import linprog

from pathtrack import SolverError
from pathtrack.control import projection
from pathtrack.control.projection import (
    Projector,
    ReachableSet,
    interval_from_torques,
    interval_with_null,
    pull_inside,
    reachable_set,
    sdd_interval,
    zonotope_rows,
)


def _lp_interval(r, sigmas, mus, lower, upper):
    """min and max sdd with lower <= r + sigma sdd + mu w <= upper for some w (an LP)."""
    r, sigmas, mus = np.asarray(r), np.asarray(sigmas), np.asarray(mus)
    A = np.column_stack([sigmas, mus])
    A_ub = np.vstack([A, -A])
    b_ub = np.concatenate([np.asarray(upper) - r, r - np.asarray(lower)])
    ends = []
    for sign in (1.0, -1.0):
        result = linprog([sign, 0.0], A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * 2,
                         method="highs")
        if result.status == 2:
            return math.inf, -math.inf
        ends.append(-sign * math.inf if result.status == 3 else sign * result.fun)
    return ends[0], ends[1]


def _random_rows(rng, n, scale_sigma=1.0, scale_mu=1.0, zero_mu=0):
    r = rng.normal(size=n).tolist()
    sigmas = (scale_sigma * rng.normal(size=n)).tolist()
    mus = (scale_mu * rng.normal(size=n)).tolist()
    for k in range(zero_mu):
        mus[k] = 0.0
    half = rng.uniform(0.5, 3.0, n)
    centre = np.asarray(r) + rng.uniform(-0.4, 0.4, n) * half
    return r, sigmas, mus, (centre - half).tolist(), (centre + half).tolist()


@pytest.mark.parametrize("scale", [1.0, 1e-6, 1e6])
def test_interval_with_null_is_the_linear_programs_interval(scale):
    """At any scale of mu (the thresholds are relative to the largest |mu| and slope)."""
    rng = np.random.default_rng(3)
    checked = 0
    for trial in range(60):
        n = int(rng.integers(2, 6))
        rows = _random_rows(rng, n, scale_mu=scale, zero_mu=trial % 3)
        mine = interval_with_null(*rows)
        lp = _lp_interval(*rows)
        if lp[0] > lp[1]:
            assert mine[0] > mine[1]
            continue
        checked += 1
        for got, want in zip(mine, lp, strict=True):
            if math.isinf(want):
                assert got == want
            else:
                assert abs(got - want) <= 1e-7 * (1 + abs(want))
    assert checked >= 30  # most draws are feasible


def test_interval_with_null_at_small_mu_does_not_drop_a_joint_that_bounds_w():
    # |mu| = 1e-4 and 1e-9: both lines bound w (relative 1e-5 of the largest); a
    # threshold of 1e-12 / max|mu| instead of 1e-12 max|mu| would call the second free
    rows = ([0.0, 0.0], [1.0, -1.0], [1e-4, 1e-9], [-1.0, -1.0], [1.0, 1.0])
    mine = interval_with_null(*rows)
    lp = _lp_interval(*rows)
    np.testing.assert_allclose(mine, lp, rtol=1e-6)


def test_interval_with_null_of_one_joint_is_unbounded_and_without_null_is_the_direct_one():
    # one joint that can use w: no pair, no bound at all
    assert interval_with_null([0.0], [1.0], [2.0], [-1.0], [1.0]) == (-math.inf, math.inf)
    # no joint can use w: exactly interval_from_torques
    rows = ([0.1, -0.2], [2.0, -0.5], [-1.0, -1.0], [1.0, 3.0])
    assert interval_with_null(rows[0], rows[1], [0.0, 0.0], *rows[2:]) == \
        interval_from_torques(*rows)


def test_a_joint_at_the_relative_threshold_bounds_sdd_directly():
    # |mu_1| = 1e-12 max|mu| exactly: joint 1 is a direct bound, -2 <= sdd <= 3, as in
    # reachable_set's rule (|m~s| <= 1e-12 max counts as vanished); w only bounds joint 0
    assert interval_with_null([0.0, 0.0], [0.0, 1.0], [1.0, 1e-12], [-1.0, -2.0],
                              [1.0, 3.0]) == (-2.0, 3.0)
    assert interval_with_null([0.0, 0.0], [0.0, 1.0], [-1.0, -1e-12], [-1.0, -2.0],
                              [1.0, 3.0]) == (-2.0, 3.0)


def test_a_point_interval_of_the_direct_joints_is_still_cut_by_the_pairs():
    # joint 0 (mu = 0) pins sdd = 1; the pair of joints 1 and 2 allows sdd <= 0.5 only
    # (w >= sdd from joint 1, w <= 0.5 from joint 2): empty
    lo, hi = interval_with_null([0.0, 0.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 1.0],
                                [1.0, 0.0, -10.0], [1.0, 10.0, 0.5])
    assert lo > hi


def test_parallel_lines_bound_w_by_their_gap_only():
    # joints 0 and 1: w >= sdd + start, w <= sdd + end (the same slope -sigma / mu = 1)
    def rows(gap):
        return [0.0, 0.0], [-1.0, -1.0], [1.0, 1.0], [0.0, -10.0], [10.0, gap]
    assert interval_with_null(*rows(0.5)) == (-math.inf, math.inf)  # a gap < 1 is fine
    assert interval_with_null(*rows(0.0)) == (-math.inf, math.inf)  # lines that touch
    assert interval_with_null(*rows(-0.5)) == (math.inf, -math.inf)  # crossed: empty


def test_nearly_parallel_lines_count_as_parallel_at_the_relative_tolerance():
    # slopes 1 and 1 + 1e-14 differ by less than 1e-12 of the largest: parallel, and
    # their gap -0.5 < 0 makes the interval empty (not a bound of -0.5 / 1e-14)
    for base in (1.0, 0.5):  # the tolerance is relative below a slope of 1 as well
        slope = base * (1.0 + 1e-14)
        rows = ([0.0, 0.0], [-base, -slope], [1.0, 1.0], [0.0, -10.0], [10.0, -0.5])
        assert interval_with_null(*rows) == (math.inf, -math.inf)
    # at slopes of 1e-3 a difference of 1e-12 (1e-9 relative) is a real crossing
    rows = ([0.0, 0.0], [-1e-3, -(1e-3 + 1e-12)], [1.0, 1.0], [0.0, -10.0], [10.0, -0.5])
    lo, hi = interval_with_null(*rows)
    assert lo <= hi


def test_rows_of_different_lengths_are_an_error_not_a_truncation():
    with pytest.raises(ValueError, match="zip"):
        interval_from_torques([0.0, 0.0], [1.0], [-1.0, -1.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="zip"):
        interval_with_null([0.0, 0.0], [1.0, 2.0], [1.0], [-1.0, -1.0], [1.0, 1.0])


def test_interval_from_torques_is_the_linear_programs_interval_at_any_scale():
    rng = np.random.default_rng(5)
    for scale in (1.0, 0.5, 1e-6, 1e3):
        for trial in range(30):
            n = int(rng.integers(1, 6))
            r, sigmas, _, lower, upper = _random_rows(rng, n, scale_sigma=scale)
            if trial % 4 == 0:
                sigmas[0] = 0.0
            mine = interval_from_torques(r, sigmas, lower, upper)
            lp = _lp_interval(r, sigmas, [0.0] * n, lower, upper)
            if lp[0] > lp[1]:
                assert mine[0] > mine[1]
            else:
                np.testing.assert_allclose(mine, lp, rtol=1e-7, atol=1e-9)


def test_interval_from_torques_thresholds_are_relative_to_the_largest_sigma():
    # sigma = 1e-13 next to 0.5 is vanished (1e-12 relative): its torque 0 must lie in
    # its box [0.1, 0.2], which it does not: empty
    assert interval_from_torques([0.0, 0.0], [0.5, 1e-13], [-1.0, 0.1], [1.0, 0.2]) == \
        (math.inf, -math.inf)
    # sigma = 1e-9 next to 1e-6 bounds sdd: [0.1, 0.2] / 1e-9
    lo, hi = interval_from_torques([0.0, 0.0], [1e-6, 1e-9], [-1e3, 0.1], [1e3, 0.2])
    assert (lo, hi) == pytest.approx((1e8, 2e8), rel=1e-12)
    # at exactly 1e-12 of the largest, the joint is vanished (as in reachable_set): its
    # torque 0 outside [0.5, 1] empties the interval, whatever sdd (not sdd >= 5e11)
    for sigma in (1e-12, -1e-12):
        assert interval_from_torques([0.0, 0.0], [1.0, sigma], [-1.0, 0.5], [1.0, 1.0]) == \
            (math.inf, -math.inf)


def test_a_vanished_joint_at_its_torque_limit_is_within_the_box():
    # m~s = 0 and M~x xdd exactly at a limit: reachable (sdd free), not empty
    assert interval_from_torques([1.0], [0.0], [1.0], [2.0]) == (-math.inf, math.inf)
    assert interval_from_torques([2.0], [0.0], [1.0], [2.0]) == (-math.inf, math.inf)


def test_reachable_set_of_joints_that_all_vanish_is_the_box_of_their_torques():
    M_x = np.array([[1.0, 0.0], [0.0, 2.0]])
    reachable = reachable_set(M_x, np.zeros(2), np.array([-1.0, -2.0]), np.array([1.0, 4.0]))
    assert np.all(np.isfinite(reachable.G)) and reachable.G.shape == (4, 2)
    assert reachable.contains(np.array([0.99, 1.99])) and reachable.contains([-0.99, -0.99])
    assert not reachable.contains(np.array([1.01, 0.0]))
    assert not reachable.contains(np.array([0.0, 2.01]))


def _rows(n, seed, diagonal=2.0):
    """A well-conditioned M~ = M H split into (M~x, m~s), and a box around the origin."""
    rng = np.random.default_rng(seed)
    M_tilde = rng.normal(size=(n, n)) + diagonal * np.eye(n)
    lower, upper = -rng.uniform(0.5, 3.0, n), rng.uniform(0.5, 3.0, n)
    return M_tilde[:, :-1], M_tilde[:, -1], lower, upper, rng


@pytest.mark.parametrize("scale", [1e-13, 1e6])
def test_reachable_set_does_not_depend_on_the_scale_of_sdd(scale):
    """U~' is a set of xdd: m~s scaled by c only rescales sdd. Thresholds on |m~s| are
    relative, so the rows are the same."""
    M_x, m_s, lower, upper, _ = _rows(5, 8)
    base = reachable_set(M_x, m_s, lower, upper)
    scaled = reachable_set(M_x, scale * m_s, lower, upper)
    np.testing.assert_allclose(scaled.G, base.G, atol=1e-12)
    np.testing.assert_allclose(scaled.h, base.h, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("scale", [1e-8, 1e-14])
def test_reachable_set_rows_are_kept_at_any_scale_of_the_torques(scale):
    """M~x scaled by c scales U~' by 1 / c: every row is kept (none counts as parallel)."""
    n = 4
    M_x, m_s, lower, upper, _ = _rows(n, 9)
    base = reachable_set(M_x, m_s, lower, upper)
    scaled = reachable_set(scale * M_x, m_s, lower, upper)
    assert scaled.G.shape == base.G.shape == (n * (n - 1), n - 1)
    np.testing.assert_allclose(scaled.G, base.G, atol=1e-12)
    np.testing.assert_allclose(scaled.h * scale, base.h, rtol=1e-9)


def test_reachable_set_of_thirteen_joints_agrees_with_the_sdd_interval():
    # 13 joints: past the precomputed pair tables (0..12)
    n = 13
    M_x, m_s, lower, upper, rng = _rows(n, 13, diagonal=4.0)
    reachable = reachable_set(M_x, m_s, lower, upper)
    assert reachable.G.shape == (n * (n - 1), n - 1)
    for _ in range(20):
        xdd = rng.normal(scale=0.2, size=n - 1)
        s_lo, s_hi = sdd_interval(M_x, m_s, lower, upper, xdd)
        margin = float(np.max(reachable.G @ xdd - reachable.h))
        if abs(margin) > 1e-9:
            assert (margin < 0) == (s_lo <= s_hi)


def test_reachable_set_of_one_joint_has_no_rows():
    # a one-joint arm: no normal coordinate, and nothing to bound it
    reachable = reachable_set(np.zeros((1, 0)), np.array([2.0]), np.array([-1.0]),
                              np.array([1.0]))
    assert reachable.G.shape == (0, 0) and reachable.h.shape == (0,)


def _support_matches(A, lower, upper, G, lo, hi, rng):
    centre, radius = A @ (0.5 * (lower + upper)), 0.5 * (upper - lower)
    for _ in range(8):
        d = rng.standard_normal(A.shape[0])
        exact = d @ centre + np.abs(d @ A) @ radius
        lp = linprog(-d, A_ub=np.vstack([G, -G]), b_ub=np.concatenate([hi, -lo]),
                     bounds=[(None, None)] * A.shape[0], method="highs")
        assert abs(-lp.fun - exact) <= 1e-8 * (1 + abs(exact))


@pytest.mark.parametrize(("nv", "m"), [(4, 2), (5, 3)])
def test_zonotope_rows_of_two_null_directions_are_the_image_of_the_box(nv, m):
    rng = np.random.default_rng(nv)
    A = rng.standard_normal((m, nv))
    lower, upper = -rng.uniform(0.5, 2, nv), rng.uniform(0.5, 2, nv)
    G, lo, hi = zonotope_rows(A, lower, upper)
    assert G.shape == (math.comb(nv, m - 1), m)
    _support_matches(A, lower, upper, G, lo, hi, rng)


@pytest.mark.parametrize("scale", [1e8, 1e-8])
def test_zonotope_rows_keep_every_facet_at_any_scale(scale):
    rng = np.random.default_rng(2)
    nv, m = 5, 3
    A = rng.standard_normal((m, nv))
    lower, upper = -rng.uniform(0.5, 2, nv), rng.uniform(0.5, 2, nv)
    G, lo, hi = zonotope_rows(A, lower, upper)
    G_s, lo_s, hi_s = zonotope_rows(scale * A, lower, upper)
    # the image of the box under scale * A is the image under A, scaled
    np.testing.assert_allclose(G_s, G, atol=1e-9)
    np.testing.assert_allclose(lo_s, scale * lo, rtol=1e-9)
    np.testing.assert_allclose(hi_s, scale * hi, rtol=1e-9)


def test_zonotope_rows_drop_the_facets_of_dependent_generators():
    # columns 0 and 1 of A are parallel: the facet "normal to both" has no normal
    rng = np.random.default_rng(4)
    nv, m = 4, 3
    A = rng.standard_normal((m, nv))
    A[:, 1] = 2.0 * A[:, 0]
    lower, upper = -np.ones(nv), np.ones(nv)
    G, lo, hi = zonotope_rows(A, lower, upper)
    assert np.all(np.isfinite(G)) and np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
    assert G.shape[0] < math.comb(nv, m - 1)
    _support_matches(A, lower, upper, G, lo, hi, rng)


def test_the_facet_tables_built_from_an_empty_cache(monkeypatch):
    monkeypatch.setattr(projection, "_FACETS", {})
    monkeypatch.setattr(projection, "_PAIRS", {})
    others, minors, signs = projection._facet_tables(5, 3)
    np.testing.assert_array_equal(others, list(itertools.combinations(range(5), 3)))
    np.testing.assert_array_equal(minors, [[1, 2], [0, 2], [0, 1]])
    np.testing.assert_array_equal(signs, [1.0, -1.0, 1.0])
    assert others.dtype.kind == minors.dtype.kind == "i"
    assert projection._facet_tables(5, 3)[0] is others  # cached
    i, j = projection._pairs(4)
    np.testing.assert_array_equal(i, [0, 0, 0, 1, 1, 2])
    np.testing.assert_array_equal(j, [1, 2, 3, 2, 3, 3])
    assert projection._pairs(4)[0] is i
    # and the rows built from an empty cache describe the zonotope
    rng = np.random.default_rng(6)
    for nv, m in [(5, 3), (4, 3), (6, 3)]:
        monkeypatch.setattr(projection, "_FACETS", {})
        monkeypatch.setattr(projection, "_PAIRS", {})
        A = rng.standard_normal((m, nv))
        lower, upper = -rng.uniform(0.5, 2, nv), rng.uniform(0.5, 2, nv)
        _support_matches(A, lower, upper, *zonotope_rows(A, lower, upper), rng)


def test_contains_takes_the_boundary_in():
    box = ReachableSet(G=np.array([[1.0, 0.0]]), h=np.array([1.0]))
    assert box.contains(np.array([1.0, 5.0]), 0.0)


def test_pull_inside_ignores_rows_it_moves_along_and_counts_small_steps():
    # row 0 is orthogonal to xdd (g = 0) and touches the origin (h = 0): no bound
    box = ReachableSet(G=np.array([[0.0, 1.0], [1.0, 0.0]]), h=np.array([0.0, 1.0]))
    np.testing.assert_array_equal(pull_inside(np.array([2.0, 0.0]), box), [1.0, 0.0])
    # g = 0.5 < 1 still bounds: alpha = 0.1 / 0.5
    box = ReachableSet(G=np.array([[1.0, 0.0]]), h=np.array([0.1]))
    np.testing.assert_allclose(pull_inside(np.array([0.5, 0.0]), box), [0.1, 0.0],
                               rtol=1e-15)


def test_the_default_solver_is_daqp_and_no_solve_has_taken_time_yet():
    projector = Projector()
    assert projector.solver == "daqp" and projector.last_solve_time == 0.0


def test_a_missing_osqp_names_the_extra_that_installs_it(monkeypatch):
    monkeypatch.setattr(qpsolvers, "available_solvers", ["daqp"])
    with pytest.raises(SolverError) as info:
        Projector("osqp")
    assert str(info.value) == ("QP solver 'osqp' is not available; installed: ['daqp']; "
                               'pip install "pathtrack[osqp]"')
    with pytest.raises(SolverError) as info:
        Projector("proxqp")
    assert str(info.value) == "QP solver 'proxqp' is not available; installed: ['daqp']"


_OTHERS = [s for s in ("osqp", "quadprog") if s in qpsolvers.available_solvers]


def _problem(n=4, seed=0):
    rng = np.random.default_rng(seed)
    M_tilde = rng.normal(size=(n, n)) + 2.0 * np.eye(n)
    tau = rng.uniform(0.5, 3.0, n)
    return M_tilde[:, :-1], M_tilde[:, -1], -tau, tau


@pytest.mark.parametrize("solver", _OTHERS)
def test_other_solvers_go_through_qpsolvers_by_name(solver, monkeypatch):
    names = []
    real = qpsolvers.solve_problem

    def spy(problem, solver, **options):
        names.append(solver)
        return real(problem, solver=solver, **options)

    monkeypatch.setattr(qpsolvers, "solve_problem", spy)
    projector = Projector(solver)
    reachable = reachable_set(*_problem())
    with warnings.catch_warnings():
        # osqp is given sparse matrices: qpsolvers has nothing to convert
        warnings.simplefilter("error", SparseConversionWarning)
        xdd = projector.project(np.array([30.0, -20.0, 10.0]), reachable)
    assert names == [solver]
    np.testing.assert_allclose(xdd, Projector("daqp").project(np.array([30.0, -20.0, 10.0]),
                                                              reachable), atol=1e-6)
    assert 0.0 < projector.last_solve_time < 0.5


@pytest.mark.skipif("osqp" not in qpsolvers.available_solvers, reason="osqp not installed")
def test_an_iterative_solvers_projection_is_pulled_inside_the_set():
    """osqp's answer may lie just outside U~' (within its tolerance): the projection pulls
    it in, so that no torque leaves its limit."""
    projector = Projector("osqp")
    for seed in range(8):
        M_x, m_s, lower, upper = _problem(5, seed)
        reachable = reachable_set(M_x, m_s, lower, upper)
        xdd = projector.project(np.full(4, 50.0), reachable)
        # osqp's own answers leave the set by up to 2.1e-10 (seeds 1, 4, 6); pulled in,
        # what is left is the round-off of alpha xdd
        assert float(np.max(reachable.G @ xdd - reachable.h)) <= 1e-14


@pytest.mark.filterwarnings("ignore:OSQP exited with status")
@pytest.mark.parametrize("solver", ["daqp", *_OTHERS])
def test_an_empty_set_is_a_solver_error_naming_the_projection_with_its_problem(solver):
    empty = ReachableSet(G=np.array([[1.0], [-1.0]]), h=np.array([-1.0, -1.0]))
    with pytest.raises(SolverError, match=r"found no projection onto the reachable set"
                                          r"( \(exit flag -?\d+\))?$") as info:
        Projector(solver).project(np.array([0.5]), empty)
    problem = info.value.problem
    np.testing.assert_array_equal(np.asarray(problem.h), [-1.0, -1.0])
    P = problem.P.toarray() if hasattr(problem.P, "toarray") else problem.P
    np.testing.assert_array_equal(P, np.eye(1))


@pytest.mark.parametrize("solver", ["daqp", *_OTHERS])
def test_integer_arrays_are_solved_as_floats(solver):
    projector = Projector(solver)
    P, q = np.eye(2, dtype=int), np.array([1, -2])
    G, h = np.array([[1, 1]]), np.array([0])
    x = projector.solve(P, q, G, h)
    # -q = (-1, 2) leaves x1 + x2 <= 0 by 1: projected along (1, 1) / 2
    np.testing.assert_allclose(x, [-1.5, 1.5], atol=1e-6)
    assert x.dtype == np.float64


@pytest.mark.parametrize("solver", _OTHERS)
def test_a_failing_solver_is_a_solver_error_with_its_problem(solver, monkeypatch):
    projector = Projector(solver)

    def broken(problem, solver, **options):
        raise ValueError("planted")

    monkeypatch.setattr(projector, "_solve_problem", broken)
    with pytest.raises(SolverError, match=rf"^QP solver '{solver}' failed: planted$") as info:
        projector.solve(np.eye(1), np.zeros(1), np.array([[1.0]]), np.array([1.0]))
    assert np.array_equal(np.asarray(info.value.problem.h), [1.0])
    assert 0.0 < projector.last_solve_time < 0.5


@pytest.mark.parametrize(("found", "x"), [(False, [0.5]), (True, [np.nan]), (True, None)])
def test_a_solution_not_found_or_not_finite_is_a_solver_error(found, x, monkeypatch):
    projector = Projector(_OTHERS[0]) if _OTHERS else pytest.skip("no qpsolvers solver")
    answer = qpsolvers.Solution(qpsolvers.Problem(np.eye(1), np.zeros(1)))
    answer.found, answer.x = found, None if x is None else np.array(x)
    monkeypatch.setattr(projector, "_solve_problem", lambda problem, solver, **o: answer)
    with pytest.raises(SolverError, match=rf"^QP solver '{projector.solver}' found no "
                                          r"solution$") as info:
        projector.solve(np.eye(1), np.zeros(1), np.array([[1.0]]), np.array([1.0]))
    assert info.value.solution is answer and info.value.problem is not None
