"""The two-variable LP solver (planning/_lp2.py) and the TOPP core's tables
(planning/_tables.py) on small hand-made problems at their edges: exact ties of the
round-off tolerances and snaps, the rows an error names, and the next node's range
bounds of a stage (found by mutation testing, issue 15).

The ties are built from exactly representable numbers; each test checks the tie itself
before it checks the result, so a change of the numbers cannot hide it.
"""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.exceptions import InfeasiblePathError
from pathtrack.planning import PathInequalities, controllable_sets
from pathtrack.planning._lp2 import BIG, Rows, UpperEnd, upper_end
from pathtrack.planning._tables import SNAP, X_RTOL, _lower_ends, _node_ranges, _Problem, _stages

INF = np.inf


def _ineq(A, B, L, U, names=None):
    return PathInequalities(*(np.array(v, dtype=float) for v in (A, B, L, U)), names=names)


def _prob(s, A, B, L, U, x_max=None, names=None):
    return _Problem.build(np.array(s, dtype=float), _ineq(A, B, L, U, names), x_max)


def _rows(a, b, l, r):
    return Rows.normalised(*(np.array(v, dtype=float) for v in (a, b, l, r)))


# --------------------------------------------------------------------------- _lp2
def test_w_only_conflict_is_reported_before_newton_runs():
    """w >= 2 (row 1) and w <= 1 (row 2) conflict; the v-rows v >= w (row 0) and v <= 0
    (row 3) are in conflict too at w = 1. The problem is empty from its w-only rows alone,
    so Newton must not run on it: the pair keeps the w-only row (1, -1), not the pair
    (0, 3) a Newton step would name. Guards ``active = ~empty & has v-rows``."""
    rows = _rows([[1, 0, 0, 1]], [[-1, 1, 1, 0]], [[0, 2, -INF, -INF]], [[INF, INF, 1, 0]])
    res = upper_end(rows)
    assert res.empty.tolist() == [True]
    assert res.pair.tolist() == [[1, -1]]
    assert res.w_row.tolist() == [2]
    assert res.w[0] == 1.0  # Newton did not move w from the w-only bound


def test_a_gap_exactly_at_the_round_off_tolerance_is_not_empty():
    """v >= 5e12 + 0.5 and v <= 5e12 - 0.5 (rows without w): phi = 1 is exactly the
    accepted round-off 1e-13 (|lv| + |uv|) = 1e-13 * 1e13, so the rows count as met (the
    tolerance is inclusive) and nothing bounds w; one ulp more gap is a real conflict.
    Guards ``phi <= 1e-13 (|lv| + |uv|)`` (not ``<``)."""
    lv, uv = 5000000000000.5, 4999999999999.5
    assert lv - uv == 1e-13 * (abs(lv) + abs(uv)) == 1.0  # the tie itself
    res = upper_end(_rows([[1, 1]], [[0, 0]], [[lv, -INF]], [[INF, uv]]))
    assert res.empty.tolist() == [False]
    assert res.w.tolist() == [INF]
    over = upper_end(_rows([[1, 1]], [[0, 0]], [[np.nextafter(lv, INF), -INF]], [[INF, uv]]))
    assert over.empty.tolist() == [True]
    assert over.pair.tolist() == [[0, 1]]


def test_a_pair_root_exactly_at_the_w_only_floor_is_feasible():
    """|v| <= 1, v + w <= 0 (so w <= 1, at v = -1) and w >= 1: the Newton root 1 equals the
    floor, a one-point range, not empty (with the floor 2 it is, test_lp2). Guards
    ``w_new < w_lo`` (not ``<=``) in the emptiness test."""
    rows = _rows([[1, 1, 0]], [[0, 1, 1]], [[-1, -INF, 1]], [[1, 0, INF]])
    res = upper_end(rows, start=np.array([50.0]))
    assert res.empty.tolist() == [False]
    assert res.w.tolist() == [1.0]
    assert res.pair.tolist() == [[0, 1]]


def test_an_answer_of_exactly_half_of_big_reads_as_unbounded():
    """w <= BIG / 2 exactly (a w-only row): answers >= BIG / 2 mean "unbounded", so it is
    inf; one ulp below it is kept. Guards ``w >= BIG / 2`` (not ``>``)."""
    half = BIG / 2
    assert half == 5e17
    below = np.nextafter(half, 0.0)
    res = upper_end(_rows([[0.0], [0.0]], [[1.0], [1.0]], [[-INF], [-INF]], [[half], [below]]))
    assert res.w.tolist() == [INF, below]
    assert res.empty.tolist() == [False, False]


# --------------------------------------------------------------------------- _tables
def test_a_lower_end_exactly_at_the_relative_slack_is_not_empty():
    """x in [t, 4] with t = 1 (1 + X_RTOL) + 1e-300 and an upper end 1 (given): the lower
    end t is exactly the accepted slack above the upper end, so the range is kept (one
    ulp more is empty). Guards ``lo > hi (1 + X_RTOL) + 1e-300`` (not ``>=``)."""
    t = 1.0 * (1 + X_RTOL) + 1e-300
    for low, empty in ((t, False), (np.nextafter(t, INF), True)):
        rows = Rows(np.zeros((1, 1)), np.ones((1, 1)), np.array([[low]]), np.array([[4.0]]))
        hi = UpperEnd(np.array([1.0]), np.zeros(1, bool), np.full((1, 2), -1), np.full(1, -1))
        x_lo, got, pairs = _lower_ends(rows, hi, np.zeros(1, bool), np.zeros(1))
        assert x_lo.tolist() == [low]
        assert got.tolist() == [empty]
        assert pairs.tolist() == [[-1, -1, 0]]


# The snap tie: with 2h = 1, |A| + |B| = S and A - |B| = T = 2^-40 = 1e-12 * S exactly.
_TIE_A, _TIE_B = 0.45474735088691887, 0.45474735088600937


def test_stage_snaps_include_their_exact_threshold():
    """Both snaps of _stages zero a coefficient equal to 1e-12 (|alpha| + 2h |beta|):
    node 0's row (A, B) has b = 2h B - A = -T, node 1's row (A, -B) has the u coefficient
    A + 2h (-B) = T, each exactly at its threshold 1e-12 S = T (2h = 1). Snapped, node 1's
    row bounds x alone in stage 0, and node 0's is no backward line (fp, Q). Guards the
    ``<=`` of both snaps (a_next and b)."""
    a, b = _TIE_A, _TIE_B
    T = 2.0**-40
    assert a - b == T and SNAP * (a + 1.0 * b) == T and 1.0 * b - a == -T  # the ties
    p = _prob([0.0, 0.5, 1.0], [[a], [a], [1.0]], [[b], [-b], [0.0]], [[-1.0]] * 3,
              [[1.0]] * 3, x_max=1.0)  # fmt: skip
    st = _stages(p, *_node_ranges(p)[::-1])
    # stage 0 rows: node 0 row, node 1 row, x_0 bounds, x_1 bounds (k = 1)
    assert st.rows.a[0].tolist() == [a, 0.0, 0.0, 1.0]
    assert st.rows.b[0].tolist() == [b, -b, 1.0, 1.0]
    assert not st.fp[0, 0] and not st.fm[0, 0]
    assert st.Q[0, 0] == 0.0 and st.Pl[0, 0] == 0.0
    assert not st.fw[0, 1]  # the snapped row has no u: no forward line
    g = st.general()
    assert not g["gm"][0, 0] and not g["gp"][0, 0]


def test_cap_is_the_f_minus_intercept_where_rounding_puts_it_below_x_hi():
    """One stage, 2h = 1: node 0 has u + 4x <= 5 (b = 2h 4 - 1 = 3 > 0: an F- line with
    F_-(0) = 2h 5 / 3), node 1 has |u| <= 10. The stage's upper end is the root 5 / 3 of
    the pair (x_1 >= 0, node 0's row), and F_-(0) = 5 * (1/3) is one ulp below it, so
    cap = min(x_hi, F_-(0)) is the latter. Guards the F- lines entering cap (fm0)."""
    p = _prob([0.0, 0.5], [[1.0], [1.0]], [[4.0], [0.0]], [[-INF], [-10.0]], [[5.0], [10.0]])
    st = _stages(p, *_node_ranges(p)[::-1])
    assert st.fm[0].tolist() == [True, False]
    assert st.x_hi[0] == 5.0 / 3.0
    assert st.cap[0] == 1.0 * 5.0 * (1.0 / 3.0) == np.nextafter(5.0 / 3.0, 0.0)


def test_stage_error_names_no_x_max_above_the_node_range():
    """x_max = 5 everywhere, but node 0 allows x <= 2 only (u >= 1, u + x <= 3); stage 0
    is empty (u >= 1 at node 0, u <= -1 at node 1). The stage LP starts from x_mvc[0] =
    2 < x_max[0], so x_max[0] gave no bound and the message names the two u rows only.
    Guards the start ``x_mvc[:-1]`` of the stage upper end (its w-only row)."""
    p = _prob([0.0, 0.5, 1.0], [[1, 1]] * 3, [[0, 1], [0, 0], [0, 0]],
              [[1, -INF], [-INF, -10], [-10, -10]], [[INF, 3], [-1, 10], [10, 10]],
              x_max=5.0, names=["a", "b"])  # fmt: skip
    x_lo_n, x_hi_n = _node_ranges(p)
    assert x_hi_n.tolist() == [2.0, 5.0, 5.0]
    with pytest.raises(InfeasiblePathError) as err:
        _stages(p, x_hi_n, x_lo_n)
    assert str(err.value) == (
        "infeasible path at s = 0 (node 0): no constant path acceleration on [0, 0.5] "
        "satisfies the limits at both ends. Limiting: 'a' at s = 0: 1 sdd + 0 sd^2 in "
        "[1, inf]; 'a' at s = 0.5: 1 sdd + 0 sd^2 in [-inf, -1]"
    )
    assert err.value.joint == "a"


def test_a_next_node_bound_above_its_controllable_set_is_named():
    """2h = 1. Node 0: u + x >= 2, i.e. x_1 = x_0 + 2h u_0 >= 2 (b = 2h - 1 = 0: a row of
    stage 0 that bounds x_1 alone); nodes 1, 2: |u| <= 1, so with sd_end = 0 K_1 = [0, 1].
    Every motion of stage 0 ends above KU_1 = 1: controllable_sets raises for node 0 and
    names that row. With a second row 0 <= 0 u + 0 x <= 1 (no u and no x: it bounds
    nothing) the same. Guards the x_{i+1} bounds of _Stages.general (y_lo from the rows
    with b = 0, and only rows with alpha > 0 among them)."""
    base = ([[1], [1], [1]], [[1], [0], [0]], [[2], [-1], [-1]], [[INF], [1], [1]])
    zero = ([[0]] * 3, [[0]] * 3, [[0]] * 3, [[1]] * 3)
    for extra in (False, True):
        A, B, L, U = (np.hstack([b, z]) if extra else b for b, z in zip(base, zero, strict=True))
        with pytest.raises(InfeasiblePathError) as err:
            controllable_sets([0.0, 0.5, 1.0], _ineq(A, B, L, U))
        e = err.value
        assert str(e) == (
            "infeasible path at s = 0 (node 0): every admissible motion on the segment "
            "ends above the controllable sd^2 = 1 of the next node. Limiting: 'row 0' at "
            "s = 0: 1 sdd + 1 sd^2 in [2, inf]"
        ), extra
        assert (e.s_index, e.joint) == (0, "row 0")
