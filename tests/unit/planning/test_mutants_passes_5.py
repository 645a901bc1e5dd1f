"""The forward pass at exact ties (fifth set, found by mutation testing, issue 15): which
line is active where a steep line ties the stage's cap or another line, and a line whose
step falls exactly as fast as x_i rises.

Every problem has rows ``A u + B x in [L, U]`` per node on s = 0, 1/4, ..., 1 (h = 1/4,
so steep means ``q < -1/h = -4``); all numbers are exact in binary.
"""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.planning import PathInequalities, controllable_sets, solve_topp
from tests.unit.planning._problems import lp_max

inf = np.inf
S = np.arange(5) / 4.0


def _rows(spec, names):
    """Rows ``A u + B x in [L, U]``, one per (node, A, B, L, U) of ``spec``, absent elsewhere."""
    k = len(spec)
    A, B = np.ones((S.size, k)), np.zeros((S.size, k))
    L, U = np.full((S.size, k), -inf), np.full((S.size, k), inf)
    for j, (node, a, b, lo, up) in enumerate(spec):
        A[node, j], B[node, j], L[node, j], U[node, j] = a, b, lo, up
    return PathInequalities(A, B, L, U, names)


def _largest_x(ineq, i, x_start, x_end=0.0):
    """The largest x_i of any feasible motion (LP reference)."""
    w = np.zeros(S.size)
    w[i] = 1.0
    return lp_max(S, ineq, x_start=x_start, x_end=x_end, weights=w)[i]


def _stop_problem(first, start_row):
    """Node 2: ``first`` rows on stage 1, and 'c' (u_1 <= 1 + x_1); node 1: 'v' x >= 1/4;
    'u': ``start_row`` at node 0, |u| <= 1 at nodes 3 and 4."""
    spec = [*first, (2, 1.5, -1.0, -inf, 1.0), (1, 0.0, 1.0, 0.25, inf), start_row,
            (3, 1.0, 0.0, -1.0, 1.0), (4, 1.0, 0.0, -1.0, 1.0)]  # fmt: skip
    names = [*"ba"[: len(first)], "c", "v", "u", "u3", "u4"]
    return _rows(spec, names)


# ------------------------------------------------------------------ first candidate
def test_a_stop_at_a_tie_keeps_the_line_lowest_at_the_stage_lower_end():
    # As test_a_stop_at_a_tie_of_a_flat_and_a_steep_line_is_kept (test_mutants_passes_3):
    # node 2 'b' u_1 <= 3 - 8 x_1 (steep), 'a' u_1 <= 1/2 - 3 x_1, K_1 = [1/4, 1/2], here
    # with node 0 pinned to x_0 >= 9/16 ('u' 0 u + x >= 9/16) and sd_start = 3/4. The greedy
    # reaches x_1 = KU_1 = 1/2 (u_0 = -1/8), where 'a' and 'b' tie at u_1 = -1: x_2 = 0, a
    # stop before a segment that can start from rest. The pass meets 'a', the line lowest
    # at KL_1 = 1/4, first, so no repair runs. At KL_0 = 9/16 the steep 'b' is the lowest:
    # a pass that took stage 1's first line at KL_0 would meet 'b' first and its repair
    # would lower x_1 to 1/4 (guards the lower ends KL[:-1] of the forward lines).
    first = [(2, -3.0, 8.0, -inf, 3.0), (2, -0.5, 3.0, -inf, 0.5)]
    ineq = _stop_problem(first, (0, 0.0, 1.0, 9 / 16, inf))
    KL, KU = controllable_sets(S, ineq)
    np.testing.assert_array_equal(KL[:2], [0.5625, 0.25])
    assert KU[1] == 0.5
    profile = solve_topp(S, ineq, sd_start=0.75)
    np.testing.assert_allclose(profile.x, [0.5625, 0.5, 0.0, 1 / 3, 0.0], rtol=1e-15, atol=0)
    np.testing.assert_allclose(profile.u, [-0.125, -1.0, 2 / 3, -2 / 3], rtol=1e-15, atol=0)
    assert _largest_x(ineq, 1, 0.5625) == pytest.approx(profile.x[1], abs=1e-9)
    assert not profile.metadata["stop_avoided"]


# ------------------------------------------------------------------ a slope of exactly -1
def test_a_stop_on_a_line_of_slope_exactly_minus_one_is_kept():
    # Node 2 'b' -u + 4x <= 1, i.e. u_1 <= 1 - 4 x_1: q = -1/h exactly, so x_2 = 1/2 - x_1
    # falls exactly as fast as x_1 rises (x_1 + x_2 is the same all along it) -- not
    # steep. With 'c' and 'v' as in the test above and 'u' u <= 1 at node 0, sd_start =
    # 1/2: the greedy reaches x_1 = KU_1 = 1/2 (the largest x_1 of any motion), where
    # u_1 = -1 stops the motion (x_2 = 0) before a segment that can start from rest. No
    # repair runs and the stop is kept; a repair would lower x_1 to 1/4 (guards the strict
    # `qa < steep`).
    ineq = _stop_problem([(2, -1.0, 4.0, -inf, 1.0)], (0, 1.0, 0.0, -inf, 1.0))
    profile = solve_topp(S, ineq, sd_start=0.5)
    np.testing.assert_allclose(profile.x, [0.25, 0.5, 0.0, 1 / 3, 0.0], rtol=1e-15, atol=0)
    np.testing.assert_allclose(profile.u, [0.5, -1.0, 2 / 3, -2 / 3], rtol=1e-15, atol=0)
    assert _largest_x(ineq, 1, 0.25) == pytest.approx(profile.x[1], abs=1e-9)
    assert not profile.metadata["stop_avoided"]


# ------------------------------------------------------------------ a line tied with the cap
def test_a_steep_line_tied_with_the_cap_does_not_trigger_a_repair():
    # Node 0 'w' u <= 0; node 2 's' -3u + 8x <= 6, i.e. u_1 <= 6 - 8 x_1 (steep, the only
    # upper line of stage 1); node 3 'g' u >= 0; sd_start = 1, sd_end = 2^-30 (x_end =
    # t = 2^-60), so K_2 = [0, t] and KU_1 = 1 (1 - t/3 rounded). The greedy keeps x_1 = 1
    # (the largest x_1 of any motion); there the cap (t - 1) / (2h) rounds to -2, exactly
    # the value of 's', so the cap stays the active limit: x_2 = 1 - 1 = 0, a stop before a
    # segment that can start from rest, kept as is (t away from the exact t). Taking 's'
    # at the tie would make the step steep and its stop repair would drop x_1 to 0
    # (guards the strict `w < best` of the first candidate).
    t = 2.0**-60
    ineq = _rows([(0, 1.0, 0.0, -inf, 0.0), (2, -3.0, 8.0, -inf, 6.0), (3, 1.0, 0.0, 0.0, inf)],
                 ["w", "s", "g"])  # fmt: skip
    KL, KU = controllable_sets(S, ineq, sd_end=2.0**-30)
    np.testing.assert_array_equal(KU, [inf, 1.0, t, t, t])
    np.testing.assert_array_equal(KL, [0.0, 0.0, 0.0, 0.0, t])
    profile = solve_topp(S, ineq, sd_start=1.0, sd_end=2.0**-30)
    np.testing.assert_array_equal(profile.x, [1.0, 1.0, 0.0, t, t])
    np.testing.assert_array_equal(profile.u, [0.0, -2.0, 2 * t, 0.0])
    np.testing.assert_allclose(profile.x, lp_max(S, ineq, x_start=1.0, x_end=t), atol=1e-9)
    assert _largest_x(ineq, 1, 1.0, t) == pytest.approx(profile.x[1], abs=1e-9)
    assert not profile.metadata["stop_avoided"]
    assert profile.metadata["non_monotone_stages"] == 0
