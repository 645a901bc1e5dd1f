"""The TOPP core's boundary checks, error texts, metadata and node times on small
hand-checkable problems (found by mutation testing, issue 15).

Most problems here have two rows per node: ``'v'``, ``0 u + 1 x in [x_lo, x_hi]`` (a
velocity window), and ``'a'``, ``1 u + 0 x in [-1, 1]`` (an acceleration limit), on a
uniform grid of 10 segments of length h = 0.1. Braking and speeding up then change
``x`` by at most ``2 h = 0.2`` per segment, so the controllable sets are
``KU_i = min(x_hi_i, KU_{i+1} + 0.2)`` and ``KL_i = max(x_lo_i, KL_{i+1} - 0.2)``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from pathtrack.exceptions import InfeasiblePathError, LimitsError
from pathtrack.planning import (
    PathInequalities,
    admissible_velocity_curve,
    controllable_sets,
    solve_topp,
)
from pathtrack.planning.topp import node_times

N = 10
S = np.linspace(0.0, 1.0, N + 1)


def _box(x_lo, x_hi, a_lo=-1.0, a_hi=1.0):
    """Rows 'v' (x in [x_lo, x_hi]) and 'a' (u in [a_lo, a_hi]), each broadcast to 11 nodes."""
    full = lambda v: np.array(np.broadcast_to(np.asarray(v, dtype=float), (N + 1,)))  # noqa: E731
    A = np.tile([0.0, 1.0], (N + 1, 1))
    B = np.tile([1.0, 0.0], (N + 1, 1))
    L = np.c_[full(x_lo), full(a_lo)]
    U = np.c_[full(x_hi), full(a_hi)]
    return PathInequalities(A, B, L, U, ("v", "a"))


def _error(ineq, **kw):
    with pytest.raises(InfeasiblePathError) as info:
        solve_topp(S, ineq, **kw)
    return info.value


# ------------------------------------------------------------------ end velocity
def test_end_velocity_on_the_edges_of_the_last_node_range_is_accepted():
    """x in [1, 4] at every node: sd_end = 2 (x_end = x_mvc = 4), 1 (x_end = x_mvc_lo = 1)
    and 1.2 (x_end = 1.44, inside) are all admissible; the profile ends there exactly.
    Guards the slack of the last node's range check (x_mvc (1 + X_RTOL) above,
    x_mvc_lo (1 - X_RTOL) below)."""
    ineq = _box(1.0, 4.0)
    for sd_end in (2.0, 1.0, 1.2):
        profile = solve_topp(S, ineq, sd_start=sd_end, sd_end=sd_end)
        assert profile.x[-1] == sd_end**2
        assert profile.x[0] == sd_end**2


def test_end_velocity_below_the_range_blames_the_lower_limit():
    """x >= 1 from row 'v' (index 0), x <= 4 from x_max: sd_end = 0.5 is too slow, and
    the lower end's LP names row 'v' of the last node (not the x_max row that bounds
    it from above)."""
    err = _error(_box(1.0, np.inf), x_max=4.0, sd_start=1.0, sd_end=0.5)
    assert str(err) == (
        "infeasible path at s = 1 (node 10): sd_end = 0.5 is outside the admissible range "
        "[1, 2] of the last node. Limiting: 'v' at s = 1: 0 sdd + 1 sd^2 in [1, inf]"
    )
    assert (err.s_index, err.joint) == (10, "v")


def test_end_velocity_above_the_range_blames_the_upper_limit():
    """Same problem, sd_end = 2.5 is too fast: the upper end's LP names x_max; with the
    velocity window in row 'v' (index 0) instead, that row is named."""
    err = _error(_box(1.0, np.inf), x_max=4.0, sd_start=1.0, sd_end=2.5)
    assert str(err).endswith("[1, 2] of the last node. Limiting: x_max[10] = 4")
    assert err.joint == "x_max"
    err = _error(_box(1.0, 4.0), sd_start=1.0, sd_end=2.5)
    assert str(err).endswith("Limiting: 'v' at s = 1: 0 sdd + 1 sd^2 in [1, 4]")
    assert err.joint == "v"


# ------------------------------------------------------------------ start velocity
def test_start_velocity_on_the_controllable_edges_is_accepted():
    """x in [1, 4], sd_end = 1: K_0 = [1, 3]. sd_start = 1 (x_start = KL_0) and
    sqrt(3) (x_start = KU_0 up to rounding) are admissible and start the profile;
    guards the tolerances of the start check and the clamp to K_0 (not to K_1 = [1, 2.8])."""
    ineq = _box(1.0, 4.0)
    KL, KU = controllable_sets(S, ineq, sd_end=1.0)
    np.testing.assert_allclose(KU, 3.0 - 0.2 * np.arange(N + 1), rtol=1e-12)
    np.testing.assert_allclose(KL, 1.0, rtol=1e-12)
    profile = solve_topp(S, ineq, sd_start=1.0, sd_end=1.0)
    assert profile.x[0] == 1.0
    profile = solve_topp(S, ineq, sd_start=math.sqrt(3.0), sd_end=1.0)
    assert profile.x[0] == pytest.approx(3.0, rel=1e-15)
    assert profile.x[1] == pytest.approx(2.8, rel=1e-12)


def test_start_velocity_exactly_at_the_tolerance_is_clamped():
    """x in [1, 4] and sd_end = 2: KU_0 = 4. sd_start = 2.000000001 gives
    x_start = 4 (1 + 1e-9) exactly, the largest accepted value: it is clamped to 4.
    Guards the strict '>' of the start check."""
    sd_start = 2.000000001
    assert sd_start * sd_start == 4.0 * (1 + 1e-9)
    profile = solve_topp(S, _box(1.0, 4.0), sd_start=sd_start, sd_end=2.0)
    np.testing.assert_array_equal(profile.x, 4.0)


def test_start_velocity_between_the_first_two_lower_ends_is_kept():
    """x >= 2 at node 1 only: KL_1 = 2, KL_0 = 2 - 0.2 = 1.8. x_start = 1.9 is admissible
    (>= KL_0) and is the profile's first value; it is not raised to KL_1."""
    x_lo = np.ones(N + 1)
    x_lo[1] = 2.0
    ineq = _box(x_lo, 4.0)
    KL, _ = controllable_sets(S, ineq, sd_end=1.0)
    assert KL[:3] == pytest.approx([1.8, 2.0, 1.0], rel=1e-12)
    sd_start = math.sqrt(1.9)
    profile = solve_topp(S, ineq, sd_start=sd_start, sd_end=1.0)
    assert profile.x[0] == sd_start**2
    assert profile.x[1] == pytest.approx(2.1, rel=1e-12)


def test_start_velocity_below_the_controllable_minimum():
    """Same problem, sd_start = 1 < sqrt(KL_0) = sqrt(1.8): the message says 'below' and
    'minimum', gives sqrt(KL_0) (not sqrt(KL_1) = 1.41421) and lists the rows that set
    KL_0 (node 1's window and node 0's acceleration limit), at their own nodes."""
    x_lo = np.ones(N + 1)
    x_lo[1] = 2.0
    err = _error(_box(x_lo, 4.0), sd_start=1.0, sd_end=1.0)
    assert str(err) == (
        "infeasible path at s = 0 (node 0): sd_start = 1 is below the controllable minimum "
        "1.34164. Limiting: 'v' at s = 0.1: 0 sdd + 1 sd^2 in [2, 4]; "
        "'a' at s = 0: 1 sdd + 0 sd^2 in [-1, 1]; 'v' at s = 0: 0 sdd + 1 sd^2 in [1, 4]"
    )
    assert (err.s_index, err.joint) == (0, "v")


def test_start_velocity_above_the_controllable_maximum():
    """x <= 2 at node 0 only and sd_end = 1: KU_0 = 2 < KU_1 = 2.8. x_start = 2.5 lies
    between them: too fast for node 0, so 'above' the 'maximum' sqrt(2) (not sqrt(2.8))."""
    x_hi = np.full(N + 1, 4.0)
    x_hi[0] = 2.0
    ineq = _box(1.0, x_hi)
    _, KU = controllable_sets(S, ineq, sd_end=1.0)
    assert KU[:2] == pytest.approx([2.0, 2.8], rel=1e-12)
    err = _error(ineq, sd_start=math.sqrt(2.5), sd_end=1.0)
    assert str(err).startswith(
        "infeasible path at s = 0 (node 0): sd_start = 1.58114 is above the controllable "
        "maximum 1.41421. Limiting: "
    )


def test_start_velocity_above_the_braking_limit_blames_the_acceleration_row():
    """x in [1, 4], sd_end = 1: KU_0 = 3 is set by braking (row 'a' of node 0);
    sd_start = 2.5 is above it and that row is named, at s = 0."""
    err = _error(_box(1.0, 4.0), sd_start=2.5, sd_end=1.0)
    assert str(err) == (
        "infeasible path at s = 0 (node 0): sd_start = 2.5 is above the controllable maximum "
        "1.73205. Limiting: 'a' at s = 0: 1 sdd + 0 sd^2 in [-1, 1]"
    )
    assert err.joint == "a"


# ------------------------------------------------------------------ unbounded speed
def test_unbounded_speed_names_the_first_unbounded_node():
    """No velocity limit, and no acceleration limit at nodes 3-6: u is free on segments
    3-5, so x_4 = x_5 = x_6 = inf; the error names node 4 (the first), with the advice."""
    a_lo, a_hi = np.full(N + 1, -1.0), np.full(N + 1, 1.0)
    a_lo[3:7], a_hi[3:7] = -np.inf, np.inf
    with pytest.raises(LimitsError) as info:
        solve_topp(S, _box(-np.inf, np.inf, a_lo, a_hi))
    assert str(info.value) == (
        "nothing bounds the path velocity at s = 0.4 (node 4): "
        "add a velocity limit (x_max or velocity rows)"
    )


# ------------------------------------------------------------------ forced stop
def test_stop_forced_by_a_velocity_row_names_that_row():
    """Row 'v' (index 0) pins x = 0 at nodes 5 and 6: segment 5 cannot move and the
    error lists row 'v' of node 5, which sets the segment's upper end."""
    x_hi = np.full(N + 1, 4.0)
    x_hi[5:7] = 0.0
    err = _error(_box(-np.inf, x_hi))
    assert str(err).endswith("Limiting: 'v' at s = 0.5: 0 sdd + 1 sd^2 in [-inf, 0]")
    assert (err.s_index, err.joint) == (5, "v")


# ------------------------------------------------------------------ solve_topp API
@pytest.mark.parametrize("name", ["sd_start", "sd_end"])
def test_bad_boundary_velocity_is_named(name):
    """A negative boundary velocity is a ValueError that names the argument."""
    with pytest.raises(ValueError, match=f"^{name} must be a finite path velocity >= 0, got -1"):
        solve_topp(S, _box(1.0, 4.0), **{name: -1.0})


def test_metadata_of_a_profile():
    """The metadata names the solver and the scheme, the row names, and holds the x_max
    curve only when one was given."""
    ineq = _box(1.0, np.inf)
    profile = solve_topp(S, ineq, x_max=4.0, sd_start=1.0, sd_end=1.0)
    assert profile.metadata == {
        "solver": "pathtrack.planning.topp",
        "discretization": "interpolation",
        "sd_start": 1.0,
        "sd_end": 1.0,
        "row_names": ["v", "a"],
        "has_x_max": True,
        "x_max": [4.0] * (N + 1),
        "non_monotone_stages": 0,
        "stop_avoided": False,
    }
    profile = solve_topp(S, _box(1.0, 4.0), sd_start=1.0, sd_end=1.0)
    assert "x_max" not in profile.metadata
    assert profile.metadata["has_x_max"] is False


# ------------------------------------------------------------------ node_times
def test_node_times_compute_in_double_precision():
    """float32 inputs are converted to float64 first: the result equals the float64
    computation exactly (1 - 1e-8 and sqrt(2) are not float32 numbers)."""
    s32 = np.array([1e-8, 1.0, 2.0], dtype=np.float32)
    x32 = np.array([2.0, 2.0, 8.0], dtype=np.float32)
    s64, x64 = s32.astype(float), x32.astype(float)
    expected = np.concatenate(
        [[0.0], np.cumsum(2.0 * np.diff(s64) / (np.sqrt(x64[:-1]) + np.sqrt(x64[1:])))]
    )
    np.testing.assert_array_equal(node_times(s32, x64), expected)
    np.testing.assert_array_equal(node_times(s64, x32), expected)
    assert expected[1] == pytest.approx((1.0 - 1e-8) / math.sqrt(2.0), rel=1e-15)


def test_node_times_of_a_stop_are_infinite_without_a_warning():
    """A segment with x = 0 at both ends takes infinite time; the division by zero
    is expected and raises no RuntimeWarning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        t = node_times([0.0, 1.0, 2.0], [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(t, [0.0, 2.0, np.inf])


def _with_row_b(ineq, b_lo, b_hi):
    """Add row 'b', u + 2.5 x in [b_lo, b_hi], at node 0 only (free elsewhere).

    In stage 0 (h = 0.1) with y = x_1 it bounds x_0 by the line 2 y - 0.4 b_hi (from
    below) or 2 y - 0.4 b_lo (from above); row 'a' gives y - 0.2 and y + 0.2."""
    lo, hi = np.full(N + 1, -np.inf), np.full(N + 1, np.inf)
    lo[0], hi[0] = b_lo, b_hi
    return PathInequalities(
        np.c_[ineq.coef_u, np.ones(N + 1)],
        np.c_[ineq.coef_x, np.full(N + 1, 2.5)],
        np.c_[ineq.lower, lo],
        np.c_[ineq.upper, hi],
        ("v", "a", "b"),
    )


def test_too_fast_start_names_the_row_binding_at_the_next_upper_end():
    """x <= 0.05 at node 2, sd_end = 0: KU_2 = 0.05, KU_1 = 0.25. With 'b' >= -0.25 at
    node 0, x_0 <= min(KU_1 + 0.2, 2 KU_1 + 0.1) = 0.45 is set by row 'a' (at
    y = KU_2 row 'b' would be the lower line): sd_start = 1 is too fast because of 'a'."""
    x_hi = np.full(N + 1, 4.0)
    x_hi[2] = 0.05
    ineq = _with_row_b(_box(0.0, x_hi), -0.25, np.inf)
    _, KU = controllable_sets(S, ineq)
    assert KU[:3] == pytest.approx([0.45, 0.25, 0.05], rel=1e-12)
    err = _error(ineq, sd_start=1.0)
    assert str(err) == (
        "infeasible path at s = 0 (node 0): sd_start = 1 is above the controllable maximum "
        "0.67082. Limiting: 'a' at s = 0: 1 sdd + 0 sd^2 in [-1, 1]"
    )


def test_too_slow_start_names_the_row_binding_at_the_next_lower_end():
    """x >= 0.5 at node 2, sd_end = 1: KL_2 = 0.5, KL_1 = 0.3. With 'b' <= 1.5 at node 0,
    x_0 >= max(KL_1 - 0.2, 2 KL_1 - 0.6) = 0.1 is set by row 'a' (at y = KL_2 row 'b'
    would be the higher line): sd_start = 0 is too slow because of 'a'."""
    x_lo = np.zeros(N + 1)
    x_lo[2] = 0.5
    ineq = _with_row_b(_box(x_lo, 4.0), -np.inf, 1.5)
    KL, _ = controllable_sets(S, ineq, sd_end=1.0)
    assert KL[:3] == pytest.approx([0.1, 0.3, 0.5], rel=1e-12)
    err = _error(ineq, sd_start=0.0, sd_end=1.0)
    assert str(err) == (
        "infeasible path at s = 0 (node 0): sd_start = 0 is below the controllable minimum "
        "0.316228. Limiting: 'a' at s = 0: 1 sdd + 0 sd^2 in [-1, 1]"
    )


# ------------------------------------------------------------------ stall recovery
def _stall_problem(N, steep, rest, c):
    """A mid-path stop that the greedy pass cannot avoid but a lower speed earlier can.

    h = 0.5 (2 h = 1, so x_{i+1} = x_i + u_i), x_max = 4, sd_start = 1, sd_end = 0, and
    rows 'a' (|u| <= 1, every node), 'st' (0.25 u + x <= 0.75 at the nodes ``steep``)
    and 'r' (u + (1 - c) x <= 0 at the nodes ``rest``). After a node j in ``steep``
    x_{j+1} <= 3 - 3 x_j (a steep fall, 0 at x_j = 1 = KU_j); after a node m in ``rest``
    x_{m+1} <= c x_m (no start from rest). The greedy pass runs x = 1, 2, then must
    brake to x_j = 1 (the braking limit leaves no lower x_j to repair to), so
    x_{j+1} = x_{j+2} = 0 with j + 1 = m: a stall on segment m, although KU_{m+1} > 0.
    """
    n = N + 1
    A, B = np.zeros((n, 3)), np.zeros((n, 3))
    L, U = np.full((n, 3), -np.inf), np.full((n, 3), np.inf)
    A[:, 0], L[:, 0], U[:, 0] = 1.0, -1.0, 1.0
    A[steep, 1], B[steep, 1], U[steep, 1] = 0.25, 1.0, 0.75
    A[rest, 2], B[rest, 2], U[rest, 2] = 1.0, 1.0 - c, 0.0
    return 0.5 * np.arange(n), PathInequalities(A, B, L, U, ("a", "st", "r"))


def _solve_stall(s, ineq):
    return solve_topp(s, ineq, x_max=4.0, sd_start=1.0)


def test_mid_path_stall_lifts_the_far_node_of_the_segment():
    """Stall on segment 3 of 5 (the second-to-last, KU_4 = 1 > 0, not above 1): the
    retry requires x_4 >= KU_4 / 4 = 1/4, so x_3 = 1/8 (x_4 <= 2 x_3), x_2 = (3 - 1/8) / 3
    and x_1 = x_2 + 1. Lifting node 3 instead (or node 2, or the last node) would give
    another profile or no recovery at all."""
    s, ineq = _stall_problem(5, [2], [3], 2.0)
    _, KU = controllable_sets(s, ineq, x_max=4.0)
    np.testing.assert_allclose(KU, [3.0, 2.0, 1.0, 2.0, 1.0, 0.0], rtol=1e-12)
    profile = _solve_stall(s, ineq)
    assert profile.metadata["stop_avoided"] is True
    np.testing.assert_allclose(
        profile.x, [1.0, 47 / 24, 23 / 24, 1 / 8, 1 / 4, 0.0], rtol=1e-12, atol=1e-15
    )


def test_stall_recovery_tries_smaller_lifts_after_an_infeasible_one():
    """c = 0.2: x_4 <= 0.2 x_3 and x_3 <= x_2 / 1.8 (row 'r' at node 3 seen from
    stage 2) with x_3 <= 3 - 3 x_2 give x_4 <= 0.09375, so x_4 >= 1/4 is infeasible and
    the next try, x_4 >= 1/16, is taken: x_3 = 5/16, x_2 = (3 - 5/16) / 3."""
    s, ineq = _stall_problem(5, [2], [3], 0.2)
    profile = _solve_stall(s, ineq)
    np.testing.assert_allclose(
        profile.x, [1.0, 1 + 43 / 48, 43 / 48, 5 / 16, 1 / 16, 0.0], rtol=1e-12, atol=1e-15
    )


def test_stall_recovery_gives_up_below_the_twelfth_lift():
    """c = 1e-7: x_4 <= 1e-7 x_3 <= 1e-7 * 3 / 7 = 4.3e-8 < 4^-12 KU_4 = 6.0e-8. A
    motion exists (x_4 = 4^-13 KU_4 = 1.5e-8 is reachable) but lies below the last
    try, so the stop is reported as forced, on segment 3."""
    s, ineq = _stall_problem(5, [2], [3], 1e-7)
    with pytest.raises(InfeasiblePathError, match="limits force sd = 0") as info:
        _solve_stall(s, ineq)
    assert info.value.s_index == 3
    assert "on the whole segment [1.5, 2] (infinite time" in str(info.value)


def test_two_stalls_are_recovered_one_after_the_other():
    """Two copies of the stall (segments 3 and 8 of 10): the first retry lifts x_4 to
    KU_4 / 4 = 1 (x_3 = 1/2, x_2 = 5/6), its pass still stalls on segment 8, and the
    second retry keeps that lift and adds x_9 >= KU_9 / 4 = 1/4, as in the single case."""
    s, ineq = _stall_problem(10, [2, 7], [3, 8], 2.0)
    _, KU = controllable_sets(s, ineq, x_max=4.0)
    assert (KU[4], KU[9]) == pytest.approx((4.0, 1.0), rel=1e-12)
    profile = _solve_stall(s, ineq)
    np.testing.assert_allclose(
        profile.x,
        [1.0, 11 / 6, 5 / 6, 0.5, 1.0, 2.0, 47 / 24, 23 / 24, 1 / 8, 1 / 4, 0.0],
        rtol=1e-12,
        atol=1e-15,
    )


def test_stall_after_the_first_node_lifts_node_1_within_the_start_tolerance():
    """N = 2, h = 0.5: node 0 has 2^-10 u + x <= 1 - 2^-10, so x_1 <= 1023 (1 - x_0), 0
    at x_0 = sd_start^2 = 1; node 1 has u <= x (no start from rest) and sd_end = 0: the
    greedy pass stalls on segment 1 (x_1 = x_2 = 0). Lifting node 1 (KU_1 = 1) needs
    x_0 <= 1 - 4^-k / 1023, inside the start check's slack of 1e-9 from k = 10 on: the
    retry takes x_1 = 4^-10 and x_0 = 1 - 4^-10 / 1023."""
    n = 3
    A, B = np.zeros((n, 3)), np.zeros((n, 3))
    L, U = np.full((n, 3), -np.inf), np.full((n, 3), np.inf)
    A[:, 0], L[:, 0], U[:, 0] = 1.0, -1.0, 1.0
    A[0, 1], B[0, 1], U[0, 1] = 2.0**-10, 1.0, 1.0 - 2.0**-10
    A[1, 2], B[1, 2], U[1, 2] = 1.0, -1.0, 0.0
    s = np.array([0.0, 0.5, 1.0])
    profile = _solve_stall(s, PathInequalities(A, B, L, U, ("a", "st", "r")))
    assert profile.metadata["stop_avoided"] is True
    # x_1 = 1023 (1 - x_0) carries the rounding of 1 - x_0 ~ 1e-9 (about 1e-7 relative)
    assert profile.x[1] == pytest.approx(4.0**-10, rel=1e-6)
    assert profile.x[0] == pytest.approx(1.0 - 4.0**-10 / 1023, rel=1e-15)
    assert profile.x[2] == 0.0


def test_end_velocity_at_the_top_of_a_rounding_inverted_range_blames_the_lower_end():
    """At the last node u >= 1e-280 + 1e-295 + 1e6 (x - x0) ('r1'),
    u >= 1e-280 + 1e-295 - 1e6 (x - x0) ('r2') and u <= 1e-280 ('r3'), x0 = 1.0256e-292:
    no (u, x) meets all three exactly, and the two LPs stop within their rounding slack
    on either side of x0, the upper end 2e-301 below the lower one (more than 1e-9
    relative, within the absolute 1e-300 a node accepts). sd_end^2 equal to the upper
    end is below the lower end: the lower end's rows ('r2', 'r3' and the x_max column)
    are named, not the upper end's ('r1', 'r3')."""
    n, w0 = 3, 1.0256410256410257e-292
    A, B = np.ones((n, 3)), np.zeros((n, 3))
    L, U = np.full((n, 3), -np.inf), np.full((n, 3), np.inf)
    B[2] = [-1e6, 1e6, 0.0]
    L[2, :2] = 1e-280 + 1e-295 - 1e6 * w0, 1e-280 + 1e-295 + 1e6 * w0
    U[2, 2] = 1e-280
    s = np.array([0.0, 0.5, 1.0])
    ineq = PathInequalities(A, B, L, U, ("r1", "r2", "r3"))
    sd_end = 1.012739366615747e-146
    assert sd_end**2 == admissible_velocity_curve(s, ineq)[2]
    with pytest.raises(InfeasiblePathError) as info:
        solve_topp(s, ineq, sd_end=sd_end)
    assert str(info.value).endswith(
        "Limiting: 'r2' at s = 1: 1 sdd + 1e+06 sd^2 in [1e-280, inf]; "
        "'r3' at s = 1: 1 sdd + 0 sd^2 in [-inf, 1e-280]; x_max[2] = inf"
    )
