"""The two-variable LPs the planner's passes are built on (planning/_lp2.py), against
scipy's HiGHS on random problems and on hand-checkable ones (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from pathtrack.planning._lp2 import BIG, Rows, _w_only_bounds, lower_end, upper_end


def _reference(a, b, l, r, sense):
    """max (sense=1) or min (sense=-1) of w over l <= a v + b w <= r: a float, inf or None
    (empty), by HiGHS."""
    A, ub = [], []
    for aj, bj, lj, rj in zip(a, b, l, r, strict=True):
        if np.isfinite(rj):
            A.append([aj, bj])
            ub.append(rj)
        if np.isfinite(lj):
            A.append([-aj, -bj])
            ub.append(-lj)
    res = linprog([0.0, -sense], A_ub=np.array(A) if A else None, b_ub=ub or None,
                  bounds=[(None, None)] * 2, method="highs")
    if res.status == 2:
        return None
    if res.status == 3:
        return sense * np.inf
    assert res.status == 0, res.message
    return res.x[1]


def _random_rows(rng, n, m):
    """n problems of m rows: a mix of v-and-w rows, w-only rows (a = 0), v-only rows
    (b = 0), one-sided rows and rows whose a is negative (normalised away). Each row has
    l <= r, as PathInequalities ensures: from no finite upper bound Newton starts at BIG,
    where phi's round-off tolerance hides a conflict between two parallel v-and-w rows
    (or one row with l > r); the planner meets those from below (``_lower_ends``)."""
    a = rng.uniform(-1.0, 1.0, (n, m))
    b = rng.uniform(-1.0, 1.0, (n, m))
    a[rng.random((n, m)) < 0.2] = 0.0
    b[rng.random((n, m)) < 0.1] = 0.0
    centre = rng.uniform(-1.0, 1.0, (n, m))
    width = rng.uniform(0.0, 2.0, (n, m))
    l = centre - 0.5 * width
    r = centre + 0.5 * width
    l[rng.random((n, m)) < 0.15] = -np.inf
    r[rng.random((n, m)) < 0.15] = np.inf
    return a, b, l, r


def _check_against_highs(a, b, l, r):
    rows = Rows.normalised(a, b, l, r)
    up, down = upper_end(rows), lower_end(rows)
    kinds = {"empty": 0, "bounded": 0, "unbounded": 0}
    for i in range(a.shape[0]):
        hi = _reference(a[i], b[i], l[i], r[i], 1)
        lo = _reference(a[i], b[i], l[i], r[i], -1)
        assert up.empty[i] == (hi is None), i
        assert down.empty[i] == (lo is None), i
        if hi is None:
            kinds["empty"] += 1
            continue
        kinds["bounded" if np.isfinite(hi) else "unbounded"] += 1
        if np.isfinite(hi):
            assert up.w[i] == pytest.approx(hi, rel=1e-7, abs=1e-7), i
        else:
            assert up.w[i] == np.inf, i
        if np.isfinite(lo):
            assert down.w[i] == pytest.approx(lo, rel=1e-7, abs=1e-7), i
        else:
            assert down.w[i] == -np.inf, i
    return kinds


def test_upper_and_lower_ends_match_highs_on_random_problems():
    total = {"empty": 0, "bounded": 0, "unbounded": 0}
    for m in (1, 2, 3, 6):
        kinds = _check_against_highs(*_random_rows(np.random.default_rng(100 + m), 100, m))
        total = {key: total[key] + kinds[key] for key in total}
    # the draws reach every kind of answer (one row: mostly unbounded; six: mostly empty)
    assert min(total.values()) >= 25, total


def test_ends_match_highs_on_bounded_problems_with_many_active_pairs():
    """Many two-sided rows through a common region: Newton walks several pieces of phi."""
    rng = np.random.default_rng(7)
    n, m = 100, 12
    angle = rng.uniform(0.0, np.pi, (n, m))
    a, b = np.cos(angle), np.sin(angle)
    half = rng.uniform(0.2, 1.0, (n, m))
    offset = rng.uniform(-0.1, 0.1, (n, m))
    kinds = _check_against_highs(a, b, offset - half, offset + half)
    assert kinds == {"empty": 0, "bounded": n, "unbounded": 0}


def test_the_active_pair_meets_at_the_answer():
    """At the upper end row j's lower v-line meets row k's upper one, and v is feasible."""
    rng = np.random.default_rng(3)
    n, m = 100, 5
    angle = rng.uniform(0.05, np.pi - 0.05, (n, m))
    a, b = np.cos(angle), np.sin(angle)
    half = rng.uniform(0.2, 1.0, (n, m))
    rows = Rows.normalised(a, b, -half, half)
    res = upper_end(rows)
    assert not res.empty.any()
    assert np.all(res.pair >= 0)
    ar = np.arange(n)
    j, k = res.pair[:, 0], res.pair[:, 1]
    v_lo = (rows.l[ar, j] - rows.b[ar, j] * res.w) / rows.a[ar, j]
    v_hi = (rows.r[ar, k] - rows.b[ar, k] * res.w) / rows.a[ar, k]
    np.testing.assert_allclose(v_lo, v_hi, atol=1e-9)
    # that v satisfies every row at w
    val = rows.a * v_lo[:, None] + rows.b * res.w[:, None]
    assert np.all(val >= rows.l - 1e-9) and np.all(val <= rows.r + 1e-9)
    assert np.all(res.w_row == -1)  # no w-only row


def test_a_start_at_or_above_the_answer_gives_the_same_answer():
    rng = np.random.default_rng(11)
    a, b, l, r = _random_rows(rng, 200, 4)
    rows = Rows.normalised(a, b, l, r)
    base = upper_end(rows)
    ok = ~base.empty & np.isfinite(base.w)
    for margin in (0.0, 1e-3, 10.0):
        res = upper_end(rows, start=np.where(ok, base.w + margin, np.inf))
        np.testing.assert_allclose(res.w[ok], base.w[ok], rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(res.empty, base.empty)
    low = lower_end(rows)
    ok = ~low.empty & np.isfinite(low.w)
    res = lower_end(rows, start=np.where(ok, low.w - 1.0, -np.inf))
    np.testing.assert_allclose(res.w[ok], low.w[ok], rtol=1e-12, atol=1e-12)


def test_a_start_caps_an_unbounded_problem_where_it_is_feasible():
    """An unbounded problem's answer is the start when the start is feasible: the start is
    a promise, not checked, and it counts as the w bound."""
    rows = Rows.normalised(*(np.array([[v]]) for v in (1.0, 1.0, -1.0, 1.0)))  # |v + w| <= 1
    assert upper_end(rows).w[0] == np.inf
    res = upper_end(rows, start=np.array([5.0]))
    assert res.w[0] == 5.0 and not res.empty[0]
    assert lower_end(rows).w[0] == -np.inf
    assert lower_end(rows, start=np.array([-2.5])).w[0] == -2.5


def test_answers_beyond_half_of_big_are_unbounded():
    # w <= 0.4 BIG is kept, w <= 0.6 BIG reads as no bound
    for c, expected in ((0.4 * BIG, 0.4 * BIG), (0.6 * BIG, np.inf)):
        rows = Rows.normalised(np.array([[1.0, 1.0]]), np.array([[1.0, 0.0]]),
                               np.array([[-np.inf, -1.0]]), np.array([[c + 1.0, 1.0]]))
        # v in [-1, 1], v + w <= c + 1: the largest w is c + 2 (at v = -1)
        res = upper_end(rows)
        assert res.w[0] == (pytest.approx(expected + 2.0, rel=1e-12)
                            if np.isfinite(expected) else np.inf)


def test_hand_problem_pairs_and_w_rows():
    """Problem 0: |v| <= 1, -3 <= v - w (w <= v + 3, so w <= 4 at v = 1), w in [-5, 10]:
    the upper end 4 comes from the pair (v-row 1's lower line, v-row 0's upper line) and
    the lower end -5 from the w-only row 2. Problem 1: the w-only row 2 binds above
    (w <= 0.5) and the pair below."""
    a = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    b = np.array([[0.0, -1.0, 2.0], [0.0, -1.0, 2.0]])
    l = np.array([[-1.0, -3.0, -10.0], [-1.0, -3.0, -10.0]])
    r = np.array([[1.0, np.inf, 20.0], [1.0, np.inf, 1.0]])
    rows = Rows.normalised(a, b, l, r)
    up = upper_end(rows)
    np.testing.assert_allclose(up.w, [4.0, 0.5], rtol=1e-14)
    assert up.pair[0].tolist() == [1, 0]
    assert up.w_row.tolist() == [2, 2]  # the w-only row that gave Newton's start
    # a start below the w-only bound of problem 0 replaces it there
    assert upper_end(rows, start=np.array([5.0, 5.0])).w_row.tolist() == [-1, 2]
    assert not up.empty.any()
    down = lower_end(rows)
    np.testing.assert_allclose(down.w, [-5.0, -5.0], rtol=1e-14)
    assert down.w_row.tolist() == [2, 2]


def test_conflicting_w_only_rows_are_empty_and_named():
    """w >= 2 (row 1) and w <= 1 (row 2): empty, and pair[:, 0] names the lower-bound row."""
    a = np.array([[1.0, 0.0, 0.0]])
    b = np.array([[0.0, 1.0, 1.0]])
    l = np.array([[-1.0, 2.0, -np.inf]])
    r = np.array([[1.0, np.inf, 1.0]])
    res = upper_end(Rows.normalised(a, b, l, r))
    assert res.empty[0]
    assert res.pair[0, 0] == 1
    assert res.w_row[0] == 2


def test_a_v_and_w_conflict_is_empty_with_its_pair():
    """v + w >= 3 and v + w <= 1 cannot both hold: empty, and the pair names both rows."""
    a = np.array([[1.0, 1.0]])
    b = np.array([[1.0, 1.0]])
    l = np.array([[3.0, -np.inf]])
    r = np.array([[np.inf, 1.0]])
    res = upper_end(Rows.normalised(a, b, l, r), start=np.array([10.0]))
    assert res.empty[0]
    assert res.pair[0].tolist() == [0, 1]


def test_a_pair_root_below_the_w_only_floor_is_empty():
    """|v| <= 1, v + w <= 0 (w <= 1) and w >= 2: the Newton root 1 is below the floor 2."""
    a = np.array([[1.0, 1.0, 0.0]])
    b = np.array([[0.0, 1.0, 1.0]])
    l = np.array([[-1.0, -np.inf, 2.0]])
    r = np.array([[1.0, 0.0, np.inf]])
    res = upper_end(Rows.normalised(a, b, l, r), start=np.array([50.0]))
    assert res.empty[0]


def test_w_only_bounds_of_each_kind():
    """Rows with a = 0: b > 0, b < 0, and b = 0 with 0 inside or outside [l, r]; the
    w-only rows sit in columns 1 and 3, so the row numbers map through the columns."""
    a = np.array([[1.0, 0.0, 1.0, 0.0]] * 4)
    b = np.array([[1.0, 2.0, 1.0, -4.0],  # 2w in [-3, 2], -4w in [-8, 4]
                  [1.0, 0.0, 1.0, -4.0],    # 0 in [-2, 6]: no bound from column 1
                  [1.0, 0.0, 1.0, 1.0],     # 0 not in [1, 6]: empty
                  [1.0, 2.0, 1.0, 1.0]])
    l = np.array([[0.0, -3.0, 0.0, -8.0],
                  [0.0, -2.0, 0.0, -8.0],
                  [0.0, 1.0, 0.0, -np.inf],
                  [0.0, -np.inf, 0.0, -np.inf]])
    r = np.array([[1.0, 2.0, 1.0, 4.0],
                  [1.0, 6.0, 1.0, 4.0],
                  [1.0, 6.0, 1.0, np.inf],
                  [1.0, np.inf, 1.0, np.inf]])
    lo, hi, j_lo, j_hi = _w_only_bounds(Rows(a, b, l, r))
    np.testing.assert_allclose(lo[:2], [-1.0, -1.0], rtol=1e-15)
    np.testing.assert_allclose(hi[:2], [1.0, 2.0], rtol=1e-15)
    assert j_lo[:2].tolist() == [3, 3]
    assert j_hi[:2].tolist() == [1, 3]
    assert lo[2] == np.inf and hi[2] == -np.inf  # the 0-row that excludes 0
    assert j_lo[2] == 1 and j_hi[2] == 1
    assert lo[3] == -np.inf and hi[3] == np.inf  # no finite bound: no row
    assert j_lo[3] == -1 and j_hi[3] == -1
    # 0 on the edge of [l, r] is inside: [0, 1] and [-1, 0] bound nothing
    edge = _w_only_bounds(Rows(np.zeros((2, 1)), np.zeros((2, 1)), np.array([[0.0], [-1.0]]),
                               np.array([[1.0], [0.0]])))
    assert np.all(edge[0] == -np.inf) and np.all(edge[1] == np.inf)
    none = _w_only_bounds(Rows(a[:, [0, 2]], b[:, [0, 2]], l[:, [0, 2]], r[:, [0, 2]]))
    assert np.all(none[0] == -np.inf) and np.all(none[1] == np.inf)
    assert np.all(none[2] == -1) and np.all(none[3] == -1)
    assert none[0].shape == (4,)


def test_normalised_flips_rows_with_negative_a_and_keeps_the_set():
    a = np.array([[-2.0, 1.0, 0.0]])
    b = np.array([[3.0, -1.0, 5.0]])
    l = np.array([[-1.0, 0.5, -np.inf]])
    r = np.array([[4.0, np.inf, 7.0]])
    rows = Rows.normalised(a, b, l, r)
    assert rows.a.tolist() == [[2.0, 1.0, 0.0]]
    assert rows.b.tolist() == [[-3.0, -1.0, 5.0]]
    assert rows.l.tolist() == [[-4.0, 0.5, -np.inf]]
    assert rows.r.tolist() == [[1.0, np.inf, 7.0]]


def test_negated_w_and_take():
    rng = np.random.default_rng(5)
    a, b, l, r = _random_rows(rng, 6, 3)
    rows = Rows.normalised(a, b, l, r)
    neg = rows.negated_w()
    np.testing.assert_array_equal(neg.a, rows.a)
    np.testing.assert_array_equal(neg.b, -rows.b)
    np.testing.assert_array_equal(neg.l, rows.l)
    np.testing.assert_array_equal(neg.r, rows.r)
    part = rows.take(np.array([4, 1]))
    for name in ("a", "b", "l", "r"):
        np.testing.assert_array_equal(getattr(part, name), getattr(rows, name)[[4, 1]])
