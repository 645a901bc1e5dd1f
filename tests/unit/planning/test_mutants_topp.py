"""The TOPP core's public helpers and its stall recovery, on small hand-checkable cases
(found by mutation testing, issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.exceptions import InfeasiblePathError
from pathtrack.planning import (
    PathInequalities,
    admissible_velocity_curve,
    constraint_violation,
    controllable_sets,
    solve_topp,
)
from pathtrack.planning.topp import controllable_boundary
from tests.unit.planning._problems import coarse_random_problem, lp_stage_range


def _rows(n, A, B, lo, hi):
    """Constant rows (one column per entry) on n nodes."""
    full = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (n, len(A))).copy()  # noqa: E731
    return PathInequalities(full(A), full(B), full(lo), full(hi))


def _two_row_box(n):
    """|u| <= 1 and |u + x| <= 1: x <= 2 (at u = -1), the admissible curve is 2."""
    return _rows(n, [1.0, 1.0], [0.0, 1.0], [-1.0, -1.0], [1.0, 1.0])


# ------------------------------------------------------------------ x_max
def test_admissible_curve_is_capped_by_x_max():
    s = np.linspace(0.0, 1.0, 11)
    ineq = _two_row_box(11)
    np.testing.assert_allclose(admissible_velocity_curve(s, ineq), 2.0, rtol=1e-12)
    x_max = np.linspace(0.5, 3.0, 11)
    np.testing.assert_allclose(admissible_velocity_curve(s, ineq, x_max=x_max),
                               np.minimum(x_max, 2.0), rtol=1e-12)


def test_controllable_boundary_keeps_x_max():
    s = np.linspace(0.0, 1.0, 11)
    ineq = _two_row_box(11)
    x_ctrl, x_mvc = controllable_boundary(s, ineq, x_max=0.25)
    np.testing.assert_allclose(x_mvc, 0.25, rtol=1e-12)
    assert np.all(x_ctrl <= 0.25 * (1 + 1e-12))
    # braking at u = -1 from x = 0.25 takes s = 0.125: the last nodes are below x_max
    np.testing.assert_allclose(x_ctrl[-2:], [0.2, 0.0], rtol=1e-12, atol=1e-15)
    assert x_ctrl[0] == pytest.approx(0.25, rel=1e-12)


@pytest.mark.parametrize("function", [controllable_sets, controllable_boundary])
def test_controllable_helpers_name_a_bad_end_velocity(function):
    s = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="^sd_end must be a finite path velocity"):
        function(s, _two_row_box(11), sd_end=-0.5)


# ------------------------------------------------------------------ violation scale
def test_violation_is_relative_to_the_largest_bound_of_the_row():
    """One row on two nodes, x = 1 and u = 0: node 0 exceeds its bound by 1."""
    s = np.array([0.0, 1.0])
    x, u = np.array([1.0, 1.0]), np.array([0.0])
    # 2 x = 2 > 1 = upper; the far lower bound -100 sets the scale
    above = PathInequalities([[1.0], [1.0]], [[2.0], [0.0]], [[-100.0], [-1.0]], [[1.0], [1.0]])
    assert constraint_violation(s, above, x, u) == pytest.approx(0.01, rel=1e-12)
    # -2 x = -2 < -1 = lower; the far upper bound 100 sets the scale
    below = PathInequalities([[1.0], [1.0]], [[-2.0], [0.0]], [[-1.0], [-1.0]], [[100.0], [1.0]])
    assert constraint_violation(s, below, x, u) == pytest.approx(0.01, rel=1e-12)
    # node 1 checked with u_0: coef_u 3 there gives 3 u = 1.5 > 1, scale max(1, 1.5)
    late = PathInequalities([[1.0], [3.0]], [[0.0], [0.0]], [[-1.0], [-1.0]], [[1.0], [1.0]])
    assert constraint_violation(s, late, [0.0, 1.0], [0.5]) == pytest.approx(0.5 / 1.5)


# ------------------------------------------------------------------ stall recovery
@pytest.mark.parametrize(("seed", "node"), [(732, 16), (1170, 5)])
def test_stall_recovery_asks_a_quarter_of_the_controllable_maximum(seed, node):
    """The greedy pass stops on the last segment; the retry requires x >= x_ctrl / 4 at
    the segment's first node (the first of the levels 4^-1, 4^-2, ... that is feasible)."""
    s, ineq, x_max, sd_start, sd_end = coarse_random_problem(seed)
    profile = solve_topp(s, ineq, x_max=x_max, sd_start=sd_start, sd_end=sd_end)
    _, x_ctrl = controllable_sets(s, ineq, x_max=x_max, sd_end=sd_end)
    assert profile.metadata["stop_avoided"] is True
    assert profile.x[node] == pytest.approx(x_ctrl[node] / 4.0, rel=1e-12)
    assert np.all(profile.x[:-1] + profile.x[1:] > 0)


@pytest.mark.parametrize("seed", [8402, 14734])
def test_stall_recovery_lifts_the_segment_start_when_the_next_node_cannot_move(seed):
    """The greedy pass stalls where the controllable maximum of the segment's far node is
    0 (8402: sd_end = 0) or is the last node (14734): the retry lifts the segment's first
    node, never the far one, and finds a motion that moves on every segment."""
    s, ineq, x_max, sd_start, sd_end = coarse_random_problem(seed)
    profile = solve_topp(s, ineq, x_max=x_max, sd_start=sd_start, sd_end=sd_end)
    assert profile.metadata["stop_avoided"] is True
    assert np.all(profile.x[:-1] + profile.x[1:] > 0)
    assert np.isfinite(profile.duration)


def test_stall_that_no_lower_bound_removes_is_an_error():
    """Seed 19461: the greedy pass stops on segment 14 and no x >= 4^-k x_ctrl at node 14
    (k = 1..12) is feasible: the stop is forced."""
    s, ineq, x_max, sd_start, sd_end = coarse_random_problem(19461)
    with pytest.raises(InfeasiblePathError, match="limits force sd = 0") as info:
        solve_topp(s, ineq, x_max=x_max, sd_start=sd_start, sd_end=sd_end)
    assert info.value.s_index == 14
    assert f"[{s[14]:.6g}, {s[15]:.6g}]" in str(info.value)
    reason = ("(infinite time: with constant sdd on a segment, sd = 0 at both ends means no "
              "motion; a grid of one segment cannot go from rest to rest). Limiting: ")
    assert reason in str(info.value)


def test_pinned_segment_error_names_the_segment_and_the_reason():
    N = 30
    s = np.linspace(0.0, 1.0, N + 1)
    x_max = np.full(N + 1, np.inf)
    x_max[10:12] = 0.0
    with pytest.raises(InfeasiblePathError) as info:
        solve_topp(s, _rows(N + 1, [1.0], [0.0], [-1.0], [1.0]), x_max=x_max)
    text = str(info.value)
    assert f"on the whole segment [{s[10]:.6g}, {s[11]:.6g}]" in text
    assert "a grid of one segment cannot go from rest to rest" in text


def _free(n):
    """A row that never binds: 0 u + 0 x in (-inf, inf)."""
    return _rows(n, [0.0], [0.0], [-np.inf], [np.inf])


@pytest.mark.parametrize(("x", "u", "x_max", "expected"), [
    ([-0.5, -0.5], [0.0], None, 0.5),  # x < 0, relative to max(1, |x|) = 1
    ([-3.0, -3.0], [0.0], None, 1.0),  # relative to |x| = 3
    ([3.0, 1.0], [-1.0], 1.5, 1.0),  # x - x_max = 1.5 over |x_max| = 1.5
    ([3.0, 1.0], [-1.0], [1.0, 1.0], 2.0),  # over max(1, |x_max|) = 1
    ([0.0, 1.5], [0.0], None, 1.0),  # x_1 - x_0 - 2 h u_0 = 1.5 over |x_1| = 1.5
    ([0.0, 0.5], [0.0], None, 0.5),  # over max(1, |x_1|) = 1
])
def test_violation_of_the_x_limits_and_the_step(x, u, x_max, expected):
    s = np.array([0.0, 1.0])
    assert constraint_violation(s, _free(2), x, u, x_max=x_max) == pytest.approx(expected)


# ------------------------------------------------------------------ controllable sets
@pytest.mark.parametrize("seed", [1, 7, 8, 23, 27, 54, 131, 300, 361, 394])
def test_controllable_sets_of_coarse_wild_problems_are_exact_stage_lps(seed):
    """Every stage (not a sample): K_i is the x_i range of stage i's LP given K_{i+1}."""
    s, ineq, x_max, _, sd_end = coarse_random_problem(seed)
    KL, KU = controllable_sets(s, ineq, x_max=x_max, sd_end=sd_end)
    checked = 0
    for i in range(s.size - 1):
        if np.isfinite(KU[i + 1]):
            lo, hi = lp_stage_range(s, ineq, i, (KL[i + 1], KU[i + 1]), x_max)
            assert KU[i] == pytest.approx(hi, rel=1e-7, abs=1e-9)
            assert KL[i] == pytest.approx(lo, rel=1e-7, abs=1e-9)
            checked += 1
    assert checked >= 2


# ------------------------------------------------------------------ error blame
def _conflict(lo8, hi8, lo9, hi9):
    """Rows j1, j2 = u in [-1, 1]; node 8's j1 and node 9's j2 get other bounds."""
    N = 20
    s = np.linspace(0.0, 1.0, N + 1)
    lo, hi = np.full((N + 1, 2), -1.0), np.full((N + 1, 2), 1.0)
    lo[8, 0], hi[8, 0], lo[9, 1], hi[9, 1] = lo8, hi8, lo9, hi9
    ineq = PathInequalities(np.ones((N + 1, 2)), np.zeros((N + 1, 2)), lo, hi, ("j1", "j2"))
    with pytest.raises(InfeasiblePathError) as info:
        solve_topp(s, ineq)
    return info.value


@pytest.mark.parametrize(("bounds", "blamed", "listed"), [
    ((0.0, 1.0, -1.0, -0.5), "j2", ("'j1' at s = 0.4: 1 sdd + 0 sd^2 in [0, 1]; "
                                    "'j2' at s = 0.45: 1 sdd + 0 sd^2 in [-1, -0.5]")),
    ((-1.0, -0.5, 0.0, 1.0), "j1", ("'j2' at s = 0.45: 1 sdd + 0 sd^2 in [0, 1]; "
                                    "'j1' at s = 0.4: 1 sdd + 0 sd^2 in [-1, -0.5]")),
])
def test_the_row_that_cannot_hold_at_rest_is_blamed(bounds, blamed, listed):
    """Segment 8 needs u >= 0 at one end and u <= -0.5 at the other: both rows are listed,
    the one with a bound of 0 first, but only the other one excludes rest, so it is named."""
    err = _conflict(*bounds)
    assert (err.s_index, err.joint) == (8, blamed)
    assert str(err).endswith("Limiting: " + listed)


def test_an_error_without_a_limiting_row_names_no_joint():
    s, ineq, x_max, sd_start, sd_end = coarse_random_problem(19461)
    with pytest.raises(InfeasiblePathError) as info:
        solve_topp(s, ineq, x_max=x_max, sd_start=sd_start, sd_end=sd_end)
    assert info.value.joint is None
    assert str(info.value).endswith("Limiting: no row identified")
