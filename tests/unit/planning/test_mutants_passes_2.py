"""The TOPP core's passes on small hand-made problems whose numbers can be checked by hand:
the stop repair of the forward pass, its round logic, the reachable range of the repair and
the rows an unreachable stage blames (found by mutation testing, issue 15).

Every problem has one row ``A u + B x in [L, U]`` per column and node; ``h`` is chosen so
that the lines ``u <= (U - B x) / A`` of the passes are exact in binary.
"""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.exceptions import InfeasiblePathError
from pathtrack.planning import PathInequalities, controllable_sets
from pathtrack.planning._passes import _backward, _forward, _repair
from pathtrack.planning._tables import _node_ranges, _Problem, _stages
from tests.unit.planning._problems import lp_stage_range
from tests.unit.planning.test_mutants_passes import _named_rows

inf = np.inf


def _ineq(A, B, L, U):
    return PathInequalities(*(np.array(v, dtype=float) for v in (A, B, L, U)))


def _setup(s, ineq, x_max=None, x_end=0.0):
    """(prob, stages, KL, KU) of a hand-made problem, as solve_topp builds them."""
    prob = _Problem.build(np.array(s, dtype=float), ineq, x_max)
    x_mvc_lo, x_mvc = _node_ranges(prob)
    st = _stages(prob, x_mvc, x_mvc_lo)
    KL, KU = _backward(prob, st, x_end)
    return prob, st, KL, KU


# ------------------------------------------------------------------ stop before a stall
def _stop_problem(u_max_2_at_rest):
    """h = (0.5, 0.25, 0.25, 0.25). Node 1: u + 3x <= 1, node 2: u - x <= c (c given).

    From x_0 = 3 the greedy step gives u_0 = -2 (exactly on node 1's row), x_1 = 1, and
    then u_1 = 1 - 3 x_1 = -2, x_2 = x_1 + 0.5 u_1 = 0: the motion stops at node 2. Stage 1
    is not steep (slope -3 > -1/h = -4). From rest, node 2 allows u_2 <= c only.
    """
    A = [[1, 1], [1, 1], [1, 1], [1, 0], [1, 0]]
    B = [[0, 0], [0, 3], [0, -1], [0, 0], [0, 0]]
    L = [[-10, -inf]] * 5
    U = [[10, inf], [10, 1], [10, u_max_2_at_rest], [10, inf], [10, inf]]
    return [0.0, 0.5, 0.75, 1.0, 1.25], _ineq(A, B, L, U)


def test_a_stop_before_a_segment_that_cannot_start_from_rest_is_repaired():
    # node 2 has u <= x (0 from rest, and that row is not the first column): after the
    # greedy stop x_2 = 0 the motion could never move on (x_3 = 0 too). The repair lowers
    # x_1 to the point where Y(z) = min(0.5 - 0.5 z, 2 z) (the lines of stage 1) is
    # largest among the candidates with Y > 0: the kink z = 0.2, Y = 0.4. Guards
    # stop_next (its value, `<= 0`), the stop condition, `i > 0` at node 1, and the
    # need_positive flag and branch of _repair.
    s, ineq = _stop_problem(0.0)
    prob, st, KL, KU = _setup(s, ineq)
    x, u, _ = _forward(st, prob.h, KL, KU, 3.0)
    assert np.all(x[:-1] + x[1:] > 0.0)  # no segment at rest at both ends
    np.testing.assert_allclose(x, [3.0, 0.2, 0.4, 0.6, 0.0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(u, [-2.8, 0.4, 0.4, -1.2], rtol=1e-12, atol=1e-15)


def test_a_stop_before_a_segment_that_can_start_from_rest_is_kept():
    # node 2 now allows u <= x + 0.5 (0.25 of x_3 from rest, below 1): the greedy stop at
    # node 2 is no stall, so no repair runs and x is the plain greedy pass.
    s, ineq = _stop_problem(0.5)
    prob, st, KL, KU = _setup(s, ineq)
    x, u, _ = _forward(st, prob.h, KL, KU, 3.0)
    np.testing.assert_array_equal(x, [3.0, 1.0, 0.0, 0.25, 0.0])
    np.testing.assert_array_equal(u, [-2.0, -2.0, 0.5, -0.5])


# ------------------------------------------------------------------ repair in round two
def test_a_stop_repair_that_gained_nothing_is_redone_when_the_node_before_changes():
    # h = 0.25. Stage 0 (from x_0 = 0.5) has the lines u <= 1, u <= 3 - 4x (lowest at the
    # ends of K_0 = [0, 1]) and u <= 1.25 - 2x (lowest in between: 0.25 at x_0), so the
    # first round overestimates x_1 (0.75 = KU_1 instead of 0.625) and a second round runs.
    # At node 2 the greedy step stops in both rounds (x_2 = KU_2 = 0.25, node 2's
    # u + 6x <= 1 gives x_3 = 0.5 - 2 x_2 = 0), and the stop repair needs a lower x_2:
    # from x_1 = 0.75 none is reachable (|u_1| <= 1: x_2 >= 0.25), from x_1 = 0.625 it
    # can go down to 0.125, which gives x_3 = 0.25. Guards the repaired-node exception of
    # the round skip and the key of the no-gain cache (node, x_{i-1}, x_i).
    s = [0.0, 0.25, 0.5, 0.75, 1.0]
    A = [[1, 1, 1], [1, 0, 0], [1, 1, 0], [1, 0, 0], [1, 0, 0]]
    B = [[0, 2, 4], [0, 0, 0], [0, 6, 0], [0, 0, 0], [0, 0, 0]]
    L = [[-1, -inf, -inf], [-1, -inf, -inf]] + [[-100, -inf, -inf]] * 3
    U = [[1, 1.25, 3], [1, inf, inf], [100, 1, inf], [100, inf, inf], [100, inf, inf]]
    prob, st, KL, KU = _setup(s, _ineq(A, B, L, U))
    np.testing.assert_array_equal(KU[:3], [1.0, 0.75, 0.25])
    x, u, _ = _forward(st, prob.h, KL, KU, 0.5)
    np.testing.assert_array_equal(x, [0.5, 0.625, 0.125, 0.25, 0.0])
    np.testing.assert_array_equal(u, [0.25, -1.0, 0.25, -0.5])


# ------------------------------------------------------------------ the repair's range
def test_the_repair_stays_inside_the_controllable_set():
    # h = 0.25. Node 1: u + 6x <= 3 (steep: x_2 <= 1.5 - 2 x_1), node 2: -u + 2.5x >= 1.25,
    # i.e. x_2 >= 2.5 - 4 x_1 on stage 1: K_1 starts at x_1 = 0.5, where both meet. From
    # x_0 = 0.75 (|u_0| <= 1) x_1 could go down to 0.25 and x_1 + x_2 = 1.5 - x_1 grows
    # the lower x_1 is, but the repair must stop at KL_1 = 0.5 (guards KL_i in `a`).
    s = [0.0, 0.25, 0.5, 0.75]
    A = [[1, 1], [1, 1], [1, -1], [1, 0]]
    B = [[0, 0], [0, 6], [0, 2.5], [0, 0]]
    L = [[-1, -inf], [-10, -inf], [-10, 1.25], [-10, -inf]]
    U = [[1, inf], [10, 3], [10, inf], [10, inf]]
    prob, st, KL, KU = _setup(s, _ineq(A, B, L, U))
    assert KL[1] == 0.5
    x, _, _ = _forward(st, prob.h, KL, KU, 0.75)
    np.testing.assert_array_equal(x, [0.75, 0.5, 0.5, 0.0])


@pytest.mark.parametrize(("u_min_0", "expected"), [(-1.0, 0.8), (0.5, 0.5)])
def test_the_repair_from_rest_keeps_moving_and_respects_the_reachable_range(u_min_0, expected):
    # h = (0.5, 0.25, 0.25). Node 1 has two steep rows, u + 6x <= 8 and u + 16x <= 16:
    # Y(z) = min(4 - 2z, 8 - 7z) with the kink at z = 0.8, and z + Y(z) falls with z. From
    # x_0 = 0 with u_0 >= -1 every x_1 in [0, 0.9] is reachable; the best one, 0, would
    # leave segment 0 at rest at both ends, so the repair takes the kink (guards the
    # x_prev == 0 rule). With u_0 >= 0.5 (node 0 not at rest) x_1 >= 0.5: the repair
    # takes that end (guards the rows of u_min: the x_0 row has alpha = 0).
    s = [0.0, 0.5, 0.75, 1.0]
    A = [[1, 1, 1], [1, 1, 1], [1, 1, 1], [1, 1, 1]]
    B = [[0, 0, 0], [0, 6, 16], [0, 0, 0], [0, 0, 0]]
    L = [[u_min_0, -inf, -inf]] + [[-100, -inf, -inf]] * 3
    U = [[1, inf, inf], [100, 8, 16], [100, inf, inf], [100, inf, inf]]
    prob, st, KL, KU = _setup(s, _ineq(A, B, L, U))
    assert KL[1] == 0.0 and KU[1] >= 0.9
    r = _repair(st, 1, 0.0, 0.9, 2.0 * prob.h, KL, KU, False)
    assert r == pytest.approx(expected, rel=1e-12)


# ------------------------------------------------------------------ the stage LP's ends
def test_a_lower_end_set_by_a_row_and_the_next_upper_end():
    # h = 0.25, node 0: u + 4x >= 2 and |u| <= 1 (alone: x_0 >= 0.25); K_1 = [0, 0.5].
    # u_0 = 2 (x_1 - x_0) gives x_0 + x_1 >= 1, so x_0 >= 1 - KU_1 = 0.5 (guards the
    # lower-bound lines of _general_step that use the upper end of K_{i+1}).
    s = np.array([0.0, 0.25, 0.5])
    ineq = _ineq([[1, 1], [1, 1], [1, 1]], [[0, 4], [0, 0], [0, 0]],
                 [[-1, 2], [-1, -inf], [-1, -inf]], [[1, inf], [1, inf], [1, inf]])  # fmt: skip
    KL, KU = controllable_sets(s, ineq)
    np.testing.assert_array_equal(KU[1:], [0.5, 0.0])
    lo, hi = lp_stage_range(s, ineq, 0, (KL[1], KU[1]))
    assert KL[0] == pytest.approx(lo, abs=1e-12) and lo == pytest.approx(0.5, abs=1e-9)
    assert KU[0] == pytest.approx(hi, rel=1e-9)


def _blamed(s, ineq, sd_end):
    with pytest.raises(
        InfeasiblePathError, match=r"node 0\): the controllable set of the next node cannot"
    ) as err:
        controllable_sets(np.array(s), ineq, sd_end=sd_end)
    return set(_named_rows(str(err.value), np.array(s)))


def test_unreachable_stage_blames_the_two_lines_in_conflict():
    # h = 0.25, node 0: u + x <= 1, u >= -1, u + 4x >= 6 (alone: x_0 in [5/3, 2]), nodes 1
    # and 2: |u| <= 2, so K_1 = [0, 1]. Row 1 with x_1 <= 1 gives x_0 <= x_1 + 0.5 <= 1.5,
    # row 2 gives x_0 >= 3 - x_1 >= 2: exactly those two rows are named (not the pair that
    # sets the stage's own lower end 5/3, rows 0 and 2).
    s = [0.0, 0.25, 0.5]
    ineq = _ineq([[1, 1, 1]] * 3, [[1, 0, 4], [0, 0, 0], [0, 0, 0]],
                 [[-inf, -1, 6], [-inf, -2, -inf], [-inf, -2, -inf]],
                 [[1, inf, inf], [inf, 2, inf], [inf, 2, inf]])  # fmt: skip
    assert _blamed(s, ineq, 0.0) == {(0, 1), (0, 2)}
