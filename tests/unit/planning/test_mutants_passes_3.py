"""The TOPP core's passes on small hand-made problems (third set, found by mutation
testing, issue 15): a backward pass that needs its all-lines round, the second round's
shortcut over stages whose next set did not change, the rows a start velocity outside
the controllable set blames when the stage's own end binds, and the sign of a zero
controllable bound.

Every problem has rows ``A u + B x in [L, U]`` per node; ``h`` is a power of two so that
the lines of the passes are exact in binary.
"""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.exceptions import InfeasiblePathError
from pathtrack.planning import PathInequalities, controllable_sets, solve_topp
from tests.unit.planning._problems import lp_stage_range
from tests.unit.planning.test_mutants_passes import _named_rows

inf = np.inf


def _ineq(A, B, L, U):
    return PathInequalities(*(np.array(v, dtype=float) for v in (A, B, L, U)))


# ------------------------------------------------------------------ 31 backward rounds
def test_a_backward_pass_that_needs_the_all_lines_round_is_exact():
    # h = 1/8, x_max = 4, x_end = 1, three rows at every node:
    #   'a' u >= -1/4          -> x_i <= x_{i+1} + 1/16      (the binding one)
    #   'b' u + 28 x >= -1/8   -> x_i <= 1/32 + 8 x_{i+1}    (lowest at x_{i+1} = 0)
    #   'c' u - 256 x >= -1024 -> x_i <= (256 + x_{i+1}) / 65 (lowest at x_{i+1} = 4)
    # so KU_i = 1 + (N - i) / 16. A pass step only evaluates the lines lowest at the ends
    # of [0, 4] ('b', 'c'); from a correct x_{i+1} in [1, 3.5] that gives (256 + x) / 65
    # ~ 3.95, from which the next stages are right again, so each round corrects one
    # stage and the pass needs 30 rounds, then the round that gives every stage all its
    # lines. Guards the round count and the all-lines fallback of _backward.
    N = 40
    rows = lambda v: np.tile(v, (N + 1, 1))  # noqa: E731
    ineq = _ineq(rows([1, 1, 1]), rows([0, 28, -256]), rows([-0.25, -0.125, -1024]),
                 rows([inf, inf, inf]))  # fmt: skip
    KL, KU = controllable_sets(np.arange(N + 1) / 8.0, ineq, x_max=4.0, sd_end=1.0)
    np.testing.assert_array_equal(KU, 1.0 + (N - np.arange(N + 1)) / 16.0)
    np.testing.assert_array_equal(KL, [0.0] * N + [1.0])


# ------------------------------------------------------------------ second round shortcut
def _one_row_each(n, spec):
    """Rows ``u + B x in [L, U]``, one per (node, B, L, U) of ``spec``, absent elsewhere."""
    A = np.ones((n, len(spec)))
    B, L, U = np.zeros_like(A), np.full_like(A, -inf), np.full_like(A, inf)
    for j, (node, b, lo, up) in enumerate(spec):
        B[node, j], L[node, j], U[node, j] = b, lo, up
    return PathInequalities(A, B, L, U)


def _sets(ineq, x_max=None, x_end=0.25):
    """Controllable sets on s = 0, 1/4, ..., each stage checked against the stage LP."""
    s = np.arange(ineq.n_nodes) / 4.0
    KL, KU = controllable_sets(s, ineq, x_max=x_max, sd_end=np.sqrt(x_end))
    for i in range(s.size - 1):
        lo, hi = lp_stage_range(s, ineq, i, (KL[i + 1], KU[i + 1]), x_max)
        assert KL[i] == pytest.approx(lo, abs=1e-12) and KU[i] == pytest.approx(hi, rel=1e-12)
    return KL, KU


# Node 3 (or 4) of the problems below has 'u - x >= -1/4' (x_i <= 1/8 + x_{i+1} / 2, fixed
# point 1/4) and 'u + 14 x >= -1/16' (x_i <= 1/32 + 8 x_{i+1}, lowest at x_{i+1} = 0),
# and the node after it 'u >= 0' (x_i <= x_{i+1}) with x_end = 1/4. The first pass step
# of the stage before evaluates only the steep line: 1/32 + 8 / 4 = 2.03125 instead of
# 1/4, the check adds the other line, and the second round redoes the stages below.
def test_the_second_round_redoes_the_stage_below_a_corrected_one():
    # KU = (3/8, 1/4, 1/4, 1/4): stage 1 is corrected to 1/4, which equals KU_2 and KU_3
    # (the next-but-one and the end values), so stage 0 (x_0 <= x_1 + 1/8 from u >= -1/4)
    # must be redone from its own new K_1, not skipped (guards the index of KU_old in
    # the round shortcut of _backward).
    ineq = _one_row_each(4, [(0, 0, -0.25, inf), (2, -1, -0.25, inf), (2, 14, -1 / 16, inf),
                             (3, 0, 0.0, inf)])  # fmt: skip
    KL, KU = _sets(ineq)
    np.testing.assert_array_equal(KU, [0.375, 0.25, 0.25, 0.25])
    np.testing.assert_array_equal(KL, [0.0, 0.0, 0.0, 0.25])


def test_the_second_round_redoes_a_stage_whose_next_lower_end_rose():
    # As above one node later (KU_2 corrected from 2.03125 to 1/4). Node 1: u + 4x >= 1,
    # i.e. x_1 >= 1/2 - x_2, at x_2 = KU_2: KL_1 rises from 0 to 1/4 (= x_end) while
    # KU_1 = x_max_1 = 1 stays. Node 0: u <= 1/4, x_0 >= x_1 - 1/8: KL_0 must follow to
    # 1/8 (guards the `kl == KL_old[i + 1]` part of the round shortcut).
    ineq = _one_row_each(5, [(0, 0, -inf, 0.25), (1, 4, 1.0, inf), (3, -1, -0.25, inf),
                             (3, 14, -1 / 16, inf), (4, 0, 0.0, inf)])  # fmt: skip
    KL, KU = _sets(ineq, x_max=np.array([inf, 1.0, inf, inf, inf]))
    np.testing.assert_array_equal(KU, [2.5, 1.0, 0.25, 0.25, 0.25])
    np.testing.assert_array_equal(KL, [0.125, 0.25, 0.0, 0.0, 0.25])


def test_the_second_round_redoes_two_stages_whose_lower_ends_rose():
    # As above one node later again (KU_3 corrected to 1/4). Node 2: u + 4x >= 5, i.e.
    # x_2 >= 5/2 - x_3: KL_2 rises from 0.46875 to 2.25 (KU_2 = x_max_2 = 4 stays);
    # node 1: u <= 3.5625, x_1 >= x_2 - 1.78125: KL_1 rises from 0 to 0.46875, the old
    # KL_2; node 0: u <= 1/4: KL_0 = 0.34375. Guards the indices of KL_old in the shortcut.
    ineq = _one_row_each(6, [(0, 0, -inf, 0.25), (1, 0, -inf, 3.5625), (2, 4, 5.0, inf),
                             (4, -1, -0.25, inf), (4, 14, -1 / 16, inf),
                             (5, 0, 0.0, inf)])  # fmt: skip
    KL, KU = _sets(ineq, x_max=np.array([16.0, inf, 4.0, inf, inf, inf]))
    np.testing.assert_array_equal(KU, [16.0, 9.5, 4.0, 0.25, 0.25, 0.25])
    np.testing.assert_array_equal(KL, [0.34375, 0.46875, 2.25, 0.0, 0.0, 0.25])


# ------------------------------------------------------------------ a tie at a stop
def test_a_stop_at_a_tie_of_a_flat_and_a_steep_line_is_kept():
    # h = 1/4 (steep: q < -1/h = -4). Node 2 has three rows, each u_1 <= p + q x_1 on
    # stage 1: 'b' (q = -8, p = 3), 'a' (q = -3, p = 1/2), 'c' (q = 1, p = 1); node 1:
    # 'v' x >= 1/4, so K_1 = [1/4, 1/2]. From sd_start = 1/2 the greedy reaches x_1 =
    # KU_1 = 1/2, where 'a' and 'b' tie at u_1 = -1: x_2 = 0, a stop before a segment that
    # can start from rest, on the line 'a' that is lowest on all of K_1 and not steep.
    # So no repair runs and the stop is kept. The pass evaluates the line lowest at KL_1
    # ('a') before the one lowest at KU_1 ('b', the first column of the tie); lines
    # picked another way would meet the steep 'b' first at the tie, and its repair would
    # lower x_1 to 1/4 (guards how _Lines picks them: P + Q z, not P - Q z or P + Q / z).
    n = 5
    A, B = np.ones((n, 5)), np.zeros((n, 5))
    L, U = np.full((n, 5), -inf), np.full((n, 5), inf)
    A[2, :3], B[2, :3], U[2, :3] = [-3.0, -0.5, 1.5], [8.0, 3.0, -1.0], [3.0, 0.5, 1.0]
    A[1, 3], B[1, 3], L[1, 3] = 0.0, 1.0, 0.25
    U[0, 4], L[3:, 4], U[3:, 4] = 1.0, -1.0, 1.0  # 'u': u <= 1 at node 0, |u| <= 1 at 3, 4
    ineq = PathInequalities(A, B, L, U, ("b", "a", "c", "v", "u"))
    profile = solve_topp(np.arange(n) / 4.0, ineq, sd_start=0.5)
    np.testing.assert_allclose(profile.x, [0.25, 0.5, 0.0, 1 / 3, 0.0], rtol=1e-15, atol=0)
    np.testing.assert_allclose(profile.u, [0.5, -1.0, 2 / 3, -2 / 3], rtol=1e-15, atol=0)
    assert not profile.metadata["stop_avoided"]


def test_a_stop_at_a_tie_reached_in_the_second_round_is_repaired():
    # h = 1/4. Rows (A = 1 unless said): node 0 'w' u <= -2.75; node 1 'g' u + 4x <= 3.5,
    # 's' u + 8x <= 8.5, 't' u + 64x <= 86.25, 'v' 0 u + x >= 79/64; node 2 'f' u + 8x <= 3,
    # 'e' u + 3x <= 1/2, 'c' u <= 1/4 (stage 2 as in the test above, K_2 = [0, 1/2]);
    # node 4 'a' |u| <= 1; sd_start^2 = 2.75, sd_end = 1/4. Round one: x_1 = 11/8 ('w');
    # stage 1 evaluates the lines lowest at the ends of K_1 = [79/64, 1.391...] ('g', 't')
    # and misses 's', stage 2 misses 'e': the check adds both. Round two: 's' is steep at
    # 11/8, the repair lowers x_1 to 5/4, which gives x_2 = KU_2 = 1/2, where 'f' and 'e'
    # tie at u = -1 and x_3 = 0. The pass meets 'f' (lowest at KU_2, steep) before the
    # added 'e', so the stop repair lowers x_2 to 7/16 and the motion goes on. With the
    # line lowest at KL_2 as the only candidate the added 'e' (not steep) would decide and
    # the stop would be kept (guards the second end z1 of _Lines' candidates).
    n, k = 5, 9
    A, B = np.ones((n, k)), np.zeros((n, k))
    L, U = np.full((n, k), -inf), np.full((n, k), inf)
    for j, (node, b, up) in enumerate([(0, 0, -2.75), (1, 4, 3.5), (1, 8, 8.5), (1, 64, 86.25),
                                       (2, 8, 3.0), (2, 3, 0.5), (2, 0, 0.25)]):  # fmt: skip
        B[node, j], U[node, j] = b, up
    A[1, 7], B[1, 7], L[1, 7] = 0.0, 1.0, 79 / 64
    L[4, 8], U[4, 8] = -1.0, 1.0
    ineq = PathInequalities(A, B, L, U, ("w", "g", "s", "t", "f", "e", "c", "v", "a"))
    profile = solve_topp(np.arange(n) / 4.0, ineq, sd_start=np.sqrt(2.75), sd_end=0.25)
    np.testing.assert_array_equal(profile.x, [2.75, 1.25, 0.4375, 0.03125, 0.0625])
    np.testing.assert_array_equal(profile.u, [-3.0, -1.625, -0.8125, 0.0625])
    assert not profile.metadata["stop_avoided"]


# ------------------------------------------------------------------ start out of range
def _start_error(ineq, sd_start, sd_end):
    s = np.array([0.0, 0.25, 0.5])
    with pytest.raises(InfeasiblePathError, match=r"node 0\): sd_start = ") as err:
        solve_topp(s, ineq, sd_start=sd_start, sd_end=sd_end)
    return err.value, set(_named_rows(str(err.value), s))


def test_a_start_above_the_stage_upper_end_blames_its_pair():
    # h = 0.25. Node 0: 'row 0' u + x <= 1; nodes 1, 2: 'row 1' |u| <= 10 (K_1 = [0, 7]
    # for x_end = 2). Stage 0 alone allows x_0 <= 11 (u_0 >= -10 at node 1 meets
    # u_0 <= 1 - x_0 at node 0), below the line x_0 <= x_1 + 5 <= 12, so KU_0 = 11 is the
    # stage's own upper end, and sd_start = 4 (x_0 = 16) blames exactly that pair,
    # row 0 of node 0 included. Guards the ju == 0 branch of _general_step's up_rows
    # and its `j >= 0` filter.
    ineq = _ineq([[1, 1]] * 3, [[1, 0], [0, 0], [0, 0]],
                 [[-inf, -inf], [-inf, -10], [-inf, -10]],
                 [[1, inf], [inf, 10], [inf, 10]])  # fmt: skip
    err, named = _start_error(ineq, 4.0, np.sqrt(2.0))
    assert "above the controllable maximum 3.31662" in str(err)
    assert named == {(0, 0), (1, 1)}


def test_a_start_below_the_stage_lower_end_blames_its_pair():
    # h = 0.25. Node 0: 'row 0' u + x >= 1; node 1: 'row 1' u in [-10, -2]; node 2:
    # 'row 1' |u| <= 10, so K_1 = [1, 5] for x_end = 0. Stage 0 alone needs x_0 >= 3
    # (u_0 >= 1 - x_0 at node 0 meets u_0 <= -2 at node 1), above the line
    # x_0 >= x_1 + 1 >= 2, so KL_0 = 3 is the stage's own lower end, and sd_start = 1
    # blames that pair, row 0 of node 0 included (the joint: its lower limit 1 > 0
    # cannot hold at rest). Guards the jl == 0 branch of low_rows and its `j >= 0` filter.
    ineq = _ineq([[1, 1]] * 3, [[1, 0], [0, 0], [0, 0]],
                 [[1, -inf], [-inf, -10], [-inf, -10]],
                 [[inf, inf], [inf, -2], [inf, 10]])  # fmt: skip
    err, named = _start_error(ineq, 1.0, 0.0)
    assert "below the controllable minimum 1.73205" in str(err)
    assert {(0, 0), (1, 1)} <= named
    assert all(node in (0, 1) for node, _ in named)
    assert err.joint == "row 0"


# ------------------------------------------------------------------ zero without sign
def test_a_controllable_set_pinned_to_zero_is_plus_zero():
    # h = 0.25. Node 0: 'row 0' -u - 4x >= 0 (u <= -4 x_0, so x_1 <= -x_0: only x_0 = 0),
    # 'row 1' |u| <= 1 everywhere. The flipped row has the upper limit -0.0, and the
    # stage's cap comes out as -0.0; the backward step stores the bound as +0.0 (guards
    # `ku = v if v > 0.0 else 0.0`).
    ineq = _ineq([[-1, 1], [-1, 1], [-1, 1]], [[-4, 0], [0, 0], [0, 0]],
                 [[0, -1], [-inf, -1], [-inf, -1]], [[inf, 1], [inf, 1], [inf, 1]])  # fmt: skip
    KL, KU = controllable_sets(np.array([0.0, 0.25, 0.5]), ineq)
    np.testing.assert_array_equal(KU, [0.0, 0.5, 0.0])
    assert not np.signbit(KU[0])
    np.testing.assert_array_equal(KL, [0.0, 0.0, 0.0])
