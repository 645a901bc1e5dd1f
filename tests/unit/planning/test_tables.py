"""Direct tests of the TOPP core's tables (``planning._tables``): the validated problem,
the node and stage ranges against LP references, every stage table against a scalar
re-derivation from the row definitions, and the infeasibility messages (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from pathtrack.exceptions import InfeasiblePathError, ShapeError
from pathtrack.planning import PathInequalities
from pathtrack.planning._lp2 import Rows, UpperEnd, upper_end
from pathtrack.planning._tables import (
    SNAP,
    _lower_ends,
    _node_ranges,
    _node_rows,
    _pick,
    _Problem,
    _raise,
    _row_desc,
    _stage_node,
    _stages,
)
from tests.unit.planning._problems import coarse_random_problem, lp_stage_range

INF = np.inf


def _ineq(A, B, L, U, names=None):
    return PathInequalities(np.array(A, float), np.array(B, float), np.array(L, float),
                            np.array(U, float), names=names)  # fmt: skip


def _prob(s, A, B, L, U, x_max=None, names=None):
    return _Problem.build(np.array(s, float), _ineq(A, B, L, U, names), x_max)


# --------------------------------------------------------------------------- build
def test_build_rejects_bad_inputs_with_their_messages():
    """Type, shape, finiteness, monotonicity and x_max checks, each with its message."""
    ineq = _ineq([[1.0]] * 3, [[0.0]] * 3, [[-1.0]] * 3, [[1.0]] * 3)
    with pytest.raises(TypeError, match="^constraints must be a PathInequalities, got dict$"):
        _Problem.build([0, 1, 2], {}, None)
    with pytest.raises(ShapeError, match=r"^grid s must have shape \(3,\) like the constraints' "
                       r"nodes, got \(2,\)"):  # fmt: skip
        _Problem.build([0, 1], ineq, None)
    with pytest.raises(ShapeError, match="^grid s must be finite$"):
        _Problem.build([0, 1, np.inf], ineq, None)
    # integer grid, two bad steps: the first one is named, with float values
    with pytest.raises(
        ShapeError, match=r"^grid s must be strictly increasing, got s\[1\] = 1.0 >= s\[2\] = 1.0$"
    ):
        _Problem.build([0, 1, 1], ineq, None)
    ineq4 = _ineq([[1.0]] * 4, [[0.0]] * 4, [[-1.0]] * 4, [[1.0]] * 4)
    with pytest.raises(ShapeError, match=r"got s\[1\] = 2.0 >= s\[2\] = 1.0$"):
        _Problem.build([0, 2, 1, 0.5], ineq4, None)
    with pytest.raises(ShapeError, match=r"^x_max must be >= 0 \(inf allowed\), got min -1.0$"):
        _Problem.build([0, 1, 2], ineq, [1.0, -1.0, 2.0])
    with pytest.raises(ShapeError, match=r"^x_max must be >= 0 \(inf allowed\), got min nan$"):
        _Problem.build([0, 1, 2], ineq, [1.0, np.nan, 2.0])
    # steps below 1, x_max = 0 and 0.5 are fine
    p = _Problem.build([0, 0.5, 0.75], ineq, [0.0, 0.5, INF])
    np.testing.assert_array_equal(p.xmax, [0.0, 0.5, INF])


def test_build_keeps_the_problem_and_defaults():
    """Fields copied as floats, x_max broadcast (None -> inf), xmin zeros unless given."""
    p = _prob([0, 1, 3], [[1, 2]] * 3, [[3, 4]] * 3, [[-1, -2]] * 3, [[1, 2]] * 3,
              names=["a", "b"])  # fmt: skip
    assert p.s.dtype == float and p.N == 2 and p.k == 2
    np.testing.assert_array_equal(p.s, [0, 1, 3])
    np.testing.assert_array_equal(p.h, [1, 2])
    np.testing.assert_array_equal(p.A, [[1, 2]] * 3)
    np.testing.assert_array_equal(p.B, [[3, 4]] * 3)
    np.testing.assert_array_equal(p.L, [[-1, -2]] * 3)
    np.testing.assert_array_equal(p.U, [[1, 2]] * 3)
    np.testing.assert_array_equal(p.xmax, [INF] * 3)
    np.testing.assert_array_equal(p.xmin, [0.0] * 3)
    assert p.names == ("a", "b")
    q = _Problem.build([0, 1, 3], _ineq(p.A, p.B, p.L, p.U), 2)
    np.testing.assert_array_equal(q.xmax, [2.0] * 3)
    assert q.xmax.dtype == float and q.names == ("row 0", "row 1")
    r = _Problem(p.s, p.h, p.A, p.B, p.L, p.U, p.xmax, p.names, xmin=np.array([0.0, 0.5, 0.0]))
    np.testing.assert_array_equal(r.xmin, [0.0, 0.5, 0.0])


def test_build_snaps_negligible_u_coefficients():
    """coef_u is zeroed where |a| <= 1e-12 * max(column max |a|, |b| * path length)."""
    s = [1.0, 1.5, 3.0]  # length 2; s[1]-s[0] = s[-2]-s[0] = 0.5, s[-1]-s[1] = 1.5, sum 4
    A = [
        [3e-12, 1.8e-12, 1e-3, 1e6, 1.0],
        [3e-12, 1.8e-12, 1e-14, 1e6, 1e-7],
        [3e-12, 1.8e-12, 1e-3, 1e6, 1.0],
    ]
    B = [[1.0, 1.0, 0.0, 0.0, 0.0]] * 3
    p = _prob(s, A, B, [[-1.0] * 5] * 3, [[1.0] * 5] * 3)
    # col 0: 3e-12 > 2e-12 kept; col 1: 1.8e-12 <= 2e-12 snapped;
    # col 2: 1e-14 > 1e-15 (its column max 1e-3) kept; col 4: 1e-7 kept (own column)
    np.testing.assert_array_equal(p.A[:, 0], 3e-12)
    np.testing.assert_array_equal(p.A[:, 1], 0.0)
    np.testing.assert_array_equal(p.A[:, 2], [1e-3, 1e-14, 1e-3])
    np.testing.assert_array_equal(p.A[:, 4], [1.0, 1e-7, 1.0])
    # the threshold itself is snapped (<=): scale 1 (b = 1, length 1)
    q = _prob([0.0, 1.0], [[1e-12, 2e-12]] * 2, [[1.0, 1.0]] * 2, [[-1, -1]] * 2, [[1, 1]] * 2)
    np.testing.assert_array_equal(q.A, [[0.0, 2e-12]] * 2)


def test_rest_ok_is_node_wise():
    """(u, x) = (0, 0) admissible: every row has l <= 0 <= r and xmin <= 0."""
    L = [[-1, -1], [0, -1], [-1, 0.5], [-1, -1], [-1, -1], [-1, -1]]
    U = [[1, 1], [1, 0], [1, 1], [-0.5, 1], [1, 0.5], [1, 1]]
    p = _prob(np.arange(6.0), [[1, 1]] * 6, [[0, 0]] * 6, L, U)
    np.testing.assert_array_equal(p.rest_ok(), [True, True, False, False, True, True])
    p.xmin = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    np.testing.assert_array_equal(p.rest_ok(), [True, True, False, False, True, False])
    p.xmin = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
    assert not p.rest_ok()[2]


# --------------------------------------------------------------------------- messages
def _msg_prob():
    return _prob([0.0, 0.5, 2.0], [[1, 2]] * 3, [[0.5, 0]] * 3,
                 [[-1, 0], [-1, 0.5], [-1, -2]], [[1, 1], [1, 1], [1, -0.5]],
                 x_max=[1.0, 2.0, 3.0], names=["j0", "j1"])  # fmt: skip


def test_row_desc_names_the_row_or_x_max():
    p = _msg_prob()
    assert _row_desc(p, 1, 0) == "'j0' at s = 0.5: 1 sdd + 0.5 sd^2 in [-1, 1]"
    assert _row_desc(p, 2, 1) == "'j1' at s = 2: 2 sdd + 0 sd^2 in [-2, -0.5]"
    assert _row_desc(p, 1, 2) == "x_max[1] = 2"


def test_pick_prefers_rows_that_rest_violates():
    """Rows before x_max; among them the first with l > 0 or r < 0, else the first."""
    p = _msg_prob()
    k = p.k
    assert _pick(p, []) is None
    assert _pick(p, [(1, k)]) == (1, k)
    assert _pick(p, [(1, k), (0, 0)]) == (0, 0)
    # node 0 row 1 has l = 0 (not violating): the first real row stays
    assert _pick(p, [(0, 0), (0, 1)]) == (0, 0)
    assert _pick(p, [(0, 1), (0, 0)]) == (0, 1)
    assert _pick(p, [(0, 0), (1, 1)]) == (1, 1)  # l = 0.5 > 0
    assert _pick(p, [(0, 0), (2, 1)]) == (2, 1)  # r = -0.5 < 0
    p2 = _prob([0.0, 1.0], [[1, 1]] * 2, [[0, 0]] * 2, [[-1, -1], [-1, -1]],
               [[0.5, 0.0], [0.5, -0.5]])  # fmt: skip
    assert _pick(p2, [(0, 0), (0, 1), (1, 1)]) == (1, 1)  # r = 0 and 0.5 are not < 0
    p3 = _prob([0.0, 1.0], [[1, 1]] * 2, [[0, 0]] * 2, [[-1, 0.5], [-1, -1]], [[1, 1]] * 2)
    assert _pick(p3, [(1, 0), (0, 1)]) == (0, 1)  # l > 0 alone is enough


def test_raise_message_and_attributes():
    p = _msg_prob()
    with pytest.raises(InfeasiblePathError) as err:
        _raise(p, 1, "what happened", [(1, 0), (2, 1), (1, 0), (1, 2)])
    e = err.value
    assert str(e) == (
        "infeasible path at s = 0.5 (node 1): what happened. Limiting: "
        "'j0' at s = 0.5: 1 sdd + 0.5 sd^2 in [-1, 1]; "
        "'j1' at s = 2: 2 sdd + 0 sd^2 in [-2, -0.5]; x_max[1] = 2"
    )
    assert (e.s, e.s_index, e.joint) == (0.5, 1, "j1")
    assert type(e.s) is float and type(e.s_index) is int
    with pytest.raises(InfeasiblePathError) as err:
        _raise(p, 2, "x", [(2, 2)])
    assert err.value.joint == "x_max" and str(err.value).endswith("Limiting: x_max[2] = 3")
    with pytest.raises(InfeasiblePathError) as err:
        _raise(p, 0, "x", [])
    e = err.value
    assert e.joint is None and (e.s, e.s_index) == (0.0, 0)
    assert str(e) == "infeasible path at s = 0 (node 0): x. Limiting: no row identified"


def test_stage_node_map():
    """Stage rows: node i rows, node i+1 rows, then x bounds of node i and i+1 (row k)."""
    got = [_stage_node(j, 4, 2) for j in range(6)]
    assert got == [(4, 0), (4, 1), (5, 0), (5, 1), (4, 2), (5, 2)]
    got = [_stage_node(j, 0, 3) for j in range(8)]
    assert got == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2), (0, 3), (1, 3)]
    p = _prob([0.0, 1.0, 2.0], [[1, 1]] * 3, [[0, 0]] * 3, [[-1, -1]] * 3, [[1, 1]] * 3)
    st = _stages(p, *_node_ranges(p)[::-1])
    assert [st.node_of(j, 1) for j in range(6)] == [(1, 0), (1, 1), (2, 0), (2, 1), (1, 2), (2, 2)]


# --------------------------------------------------------------------------- nodes
def test_node_rows_append_the_x_bounds_and_normalise():
    p = _prob([0.0, 1.0, 2.0], [[-2.0], [0.0], [1.0]], [[1.0], [3.0], [4.0]],
              [[-1.0], [-INF], [0.0]], [[2.0], [5.0], [INF]], x_max=[1.0, INF, 7.0])  # fmt: skip
    p.xmin = np.array([0.0, 0.25, 0.0])
    r = _node_rows(p)
    np.testing.assert_array_equal(r.a, [[2, 0], [0, 0], [1, 0]])
    np.testing.assert_array_equal(r.b, [[-1, 1], [3, 1], [4, 1]])
    np.testing.assert_array_equal(r.l, [[-2, 0], [-INF, 0.25], [0, 0]])
    np.testing.assert_array_equal(r.r, [[1, 1], [5, INF], [INF, 7]])


def test_lower_ends_by_hand():
    """x_lo is 0 where rest is allowed, else the LP lower end (>= 0); pairs name its rows."""
    # problem 0: u >= 1 - x, u <= 0 -> x >= 1 (pair 0/1); x <= 2.
    # problem 1: the same rows but rest allowed (flag) -> 0, pairs -1.
    # problem 2: u in [1, 2], 0.5 <= x <= 3 (w-only row 2 sets it).
    # problem 3: u in [1, 2], x in [0, 0]: a point range, not empty.
    # problem 4: u in [1, 2], x in [0, 1] but x >= 1.5 from row 0: empty.
    a = np.array([[1, 1, 0], [1, 1, 0], [1, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    b = np.array([[1, 0, 1], [1, 0, 1], [0, 0, 1], [0, 0, 1], [1, 0, 1]], float)
    lo = np.array([[1, -INF, 0], [1, -INF, 0], [1, -INF, 0.5], [1, -INF, 0], [1.5, 1, 0]])
    hi = np.array([[INF, 0, 2], [INF, 0, 2], [2, INF, 3], [2, INF, 0], [INF, 2, 1]])
    rows = Rows(a, b, lo, hi)
    up = upper_end(rows)
    np.testing.assert_allclose(up.w[:4], [2, 2, 3, 0])
    rest = np.array([False, True, False, False, False])
    floor = np.array([0.0, 0.5, 0.0, 0.0, 0.0])
    x_lo, empty, pairs = _lower_ends(rows, up, rest, floor)
    np.testing.assert_allclose(x_lo[:4], [1.0, 0.0, 0.5, 0.0])
    np.testing.assert_array_equal(empty, [False, False, False, False, True])
    assert pairs.shape == (5, 3) and pairs.dtype == np.intp
    np.testing.assert_array_equal(pairs[:4], [[0, 1, 2], [-1, -1, -1], [-1, -1, 2], [-1, -1, 2]])
    # x in [1, 4]: a lower end equal to the upper end is not empty; 1.5 x the upper end is
    one = Rows(np.zeros((2, 1)), np.ones((2, 1)), np.ones((2, 1)), np.full((2, 1), 4.0))
    fake = UpperEnd(np.array([1.0, 2.0 / 3.0]), np.zeros(2, bool), np.full((2, 2), -1),
                    np.full(2, -1))  # fmt: skip
    x_lo, empty, _ = _lower_ends(one, fake, np.zeros(2, bool), np.zeros(2))
    np.testing.assert_allclose(x_lo, [1.0, 1.0])
    np.testing.assert_array_equal(empty, [False, True])
    # the lower end's own emptiness counts, and an empty upper end is kept as is
    bad = Rows(np.array([[0.0, 0.0]] * 2), np.array([[1.0, 1.0]] * 2),
               np.array([[2.0, -INF]] * 2), np.array([[INF, 1.0]] * 2))  # fmt: skip
    fake = UpperEnd(np.array([INF, 1.0]), np.array([False, True]), np.full((2, 2), -1),
                    np.full(2, -1))  # fmt: skip
    x_lo, empty, pairs = _lower_ends(bad, fake, np.zeros(2, bool), np.zeros(2))
    np.testing.assert_array_equal(empty, [True, True])
    np.testing.assert_array_equal(x_lo[1], 0.0)
    np.testing.assert_array_equal(pairs[1], [-1, -1, -1])
    # rest allowed on an empty range: still empty, x_lo 0
    x_lo, empty, pairs = _lower_ends(bad, fake, np.ones(2, bool), np.full(2, 3.0))
    np.testing.assert_array_equal(empty, [False, True])
    np.testing.assert_array_equal(x_lo, [0.0, 0.0])
    np.testing.assert_array_equal(pairs, -1)
    # "not below floor": x in [0.5, 3] with floors 0.75 and 0.25 -> 0.75 and 0.5
    box = Rows(np.zeros((2, 1)), np.ones((2, 1)), np.full((2, 1), 0.5), np.full((2, 1), 3.0))
    x_lo, empty, _ = _lower_ends(box, upper_end(box), np.zeros(2, bool), np.array([0.75, 0.25]))
    np.testing.assert_allclose(x_lo, [0.75, 0.5])
    np.testing.assert_array_equal(empty, [False, False])


def _lp_node_range(A, B, L, U, xmax):
    """(min, max) of x over {(u, x): L <= A u + B x <= U, 0 <= x <= xmax}; None if empty."""
    G, g = [], []
    for a, b, lo, hi in zip(A, B, L, U, strict=True):
        if np.isfinite(hi):
            G.append([a, b])
            g.append(hi)
        if np.isfinite(lo):
            G.append([-a, -b])
            g.append(-lo)
    bounds = [(None, None), (0.0, None if not np.isfinite(xmax) else xmax)]
    out = []
    for sign in (1.0, -1.0):
        res = linprog([0.0, sign], A_ub=np.array(G).reshape(-1, 2), b_ub=np.array(g),
                      bounds=bounds, method="highs")  # fmt: skip
        if res.status == 2:
            return None
        out.append(np.inf if res.status == 3 else sign * res.fun)
    return out[0], out[1]


SEEDS = range(20)


def _coarse_cases():
    """(seed, s, ineq, x_max, x_max or +inf per node, the built problem) of each coarse seed
    that gives a problem."""
    for seed in SEEDS:
        case = coarse_random_problem(seed)
        if case is None:
            continue
        s, ineq, x_max, _, _ = case
        xm = np.full(s.size, INF) if x_max is None else x_max
        yield seed, s, ineq, x_max, xm, _Problem.build(s, ineq, x_max)


def test_node_ranges_by_hand():
    """u in [-1, 1], u + x in [-1, 1] -> x in [0, 2]; u >= 0.5 - x (rest fails) -> x >= 0 still,
    u in [1, 2] with 1 <= u + x -> x in [0, inf) (lower end from the pair, clipped at 0)."""
    p = _prob([0.0, 1.0, 2.0], [[1, 1]] * 3, [[0, 1], [0, 1], [0, 1]],
              [[-1, -1], [-1, 0.5], [1, 1]], [[1, 1], [1, INF], [2, INF]])  # fmt: skip
    lo, hi = _node_ranges(p)
    np.testing.assert_allclose(lo, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(hi, [2.0, INF, INF])
    # node 1: 3 - u <= x <= 1.5 - u is empty whatever u (a's u in [1, 2] does not matter)
    p = _prob([0.0, 1.0, 2.0], [[1, 1, 1]] * 3, [[0, 1, 1]] * 3,
              [[-1, -1, -INF], [1, -INF, 3], [-1, -1, -INF]],
              [[1, 1, INF], [2, 1.5, INF], [1, 1, INF]], names=["a", "b", "c"])  # fmt: skip
    with pytest.raises(InfeasiblePathError) as err:
        _node_ranges(p)
    e = err.value
    assert (e.s_index, e.s, e.joint) == (1, 1.0, "c")  # 3 - u <= x <= 1.5 - u; c violates rest
    assert str(e) == (
        "infeasible path at s = 1 (node 1): no path acceleration satisfies the limits here. "
        "Limiting: 'c' at s = 1: 1 sdd + 1 sd^2 in [3, inf]; "
        "'b' at s = 1: 1 sdd + 1 sd^2 in [-inf, 1.5]"
    )


def test_node_ranges_empty_by_x_only_rows_names_them():
    """x <= -1 from a row without u (a = 0) at node 1: the row and x >= 0 conflict; the
    x bounds row of a node is reported with index k, the row itself with index 0."""
    p = _prob([0.0, 1.0, 2.0], [[1.0, 0.0]] * 3, [[0.0, 1.0]] * 3,
              [[-1, -INF], [-1, -INF], [-1, -INF]], [[1, INF], [1, -1], [1, INF]],
              names=["q", "r"])  # fmt: skip
    with pytest.raises(InfeasiblePathError) as err:
        _node_ranges(p)
    e = err.value
    assert (e.s_index, e.joint) == (1, "r")
    assert str(e).endswith("Limiting: x_max[1] = inf; 'r' at s = 1: 0 sdd + 1 sd^2 in [-inf, -1]")
    # row 0 (index 0) in conflict with x >= 0.5 from xmin at the last node
    p = _prob([0.0, 1.0, 2.0], [[0.0, 1.0]] * 3, [[1.0, 0.0]] * 3,
              [[-INF, -1]] * 3, [[1, 1], [1, 1], [0.25, 1]], names=["q", "r"])  # fmt: skip
    p.xmin = np.array([0.0, 0.0, 0.5])
    with pytest.raises(InfeasiblePathError) as err:
        _node_ranges(p)
    e = err.value
    assert (e.s_index, e.joint) == (2, "q")
    assert "'q' at s = 2: 0 sdd + 1 sd^2 in [-inf, 0.25]" in str(e)
    assert "x_max[2] = inf" in str(e)


# --------------------------------------------------------------------------- stages
def _stage_rows_ref(prob, i):
    """Stage i's rows (alpha, beta, l, r) in (u_i, x_i), normalised to alpha >= 0."""
    k, h2 = prob.k, 2.0 * prob.h[i]
    out = []
    for j in range(2 * k + 2):
        if j < k:
            a, b, lo, hi = prob.A[i, j], prob.B[i, j], prob.L[i, j], prob.U[i, j]
        elif j < 2 * k:
            n, jj = i + 1, j - k
            a = prob.A[n, jj] + h2 * prob.B[n, jj]
            if abs(a) <= SNAP * (abs(prob.A[n, jj]) + h2 * abs(prob.B[n, jj])):
                a = 0.0
            b, lo, hi = prob.B[n, jj], prob.L[n, jj], prob.U[n, jj]
        elif j == 2 * k:
            a, b, lo, hi = 0.0, 1.0, prob.xmin[i], prob.xmax[i]
        else:
            a, b, lo, hi = h2, 1.0, prob.xmin[i + 1], prob.xmax[i + 1]
        if a < 0:
            a, b, lo, hi = -a, -b, -hi, -lo
        out.append((a, b, lo, hi))
    return out


def _check_stage_tables(prob, st):
    """Every table of _Stages (and of general()) against its definition, row by row."""
    N, k = prob.N, prob.k
    g = st.general()
    for i in range(N):
        h2 = 2.0 * prob.h[i]
        rows = _stage_rows_ref(prob, i)
        for j, (a, b, lo, hi) in enumerate(rows):
            assert (st.rows.a[i, j], st.rows.b[i, j], st.rows.l[i, j], st.rows.r[i, j]) == (
                a, b, lo, hi), (i, j)  # fmt: skip
        fm0, ylo, yhi = INF, prob.xmin[i + 1], prob.xmax[i + 1]
        ylo_rows, yhi_rows = {}, {}
        for j, (a, b, lo, hi) in enumerate(rows[: 2 * k]):
            bb = h2 * b - a
            if abs(bb) <= SNAP * (a + h2 * abs(b)):
                bb = 0.0
            line = a > 0 and bb != 0
            fp = line and bb < 0 and lo > -INF
            fm = line and bb > 0 and hi < INF
            assert st.fp[i, j] == fp and st.fm[i, j] == fm, (i, j)
            assert g["gm"][i, j] == (line and bb > 0 and lo > -INF), (i, j)
            assert g["gp"][i, j] == (line and bb < 0 and hi < INF), (i, j)
            if line:
                assert st.Q[i, j] == pytest.approx(-a / bb, rel=1e-12), (i, j)
            if fp:
                assert st.Pl[i, j] == pytest.approx(h2 * lo / bb, rel=1e-12), (i, j)
            if line and lo > -INF:
                assert g["Pl"][i, j] == pytest.approx(h2 * lo / bb, rel=1e-12), (i, j)
            if line and hi < INF:
                assert g["Pr"][i, j] == pytest.approx(h2 * hi / bb, rel=1e-12), (i, j)
            if fm:
                fm0 = min(fm0, h2 * hi / bb)
            fw = a > 0 and hi < INF and (j < k or prob.A[i + 1, j - k] != 0)
            assert st.fw[i, j] == fw, (i, j)
            if fw:
                assert st.pf[i, j] == pytest.approx(hi / a, rel=1e-12), (i, j)
                assert st.qf[i, j] == pytest.approx(-b / a, rel=1e-12, abs=1e-300), (i, j)
            if a > 0 and bb == 0:  # bounds x_{i+1} alone
                if lo > -INF:
                    ylo_rows[j] = h2 * lo / a
                    ylo = max(ylo, h2 * lo / a)
                if hi < INF:
                    yhi_rows[j] = h2 * hi / a
                    yhi = min(yhi, h2 * hi / a)
        assert st.cap[i] == pytest.approx(min(st.x_hi[i], fm0), rel=1e-12), i
        assert g["y_lo"][i] == pytest.approx(ylo, rel=1e-12), i
        assert g["y_hi"][i] == pytest.approx(yhi, rel=1e-12), i
        if ylo_rows:
            assert ylo_rows[int(g["y_lo_row"][i])] == max(ylo_rows.values()), i
        if yhi_rows:
            assert yhi_rows[int(g["y_hi_row"][i])] == min(yhi_rows.values()), i
    np.testing.assert_array_equal(st.hi_range, np.append(st.cap[1:], INF))
    np.testing.assert_array_equal(st.y_min, prob.xmin[1:])
    np.testing.assert_array_equal(st.y_max, prob.xmax[1:])
    rest = prob.rest_ok()
    np.testing.assert_array_equal(st.origin_ok, rest[:-1] & rest[1:])
    assert st.k == k and st.general() is g


def _hand_stage_problem():
    """k = 3 rows on 3 segments (N = 3 != 2k): signs, zero a, one-sided and x-only rows."""
    s = [0.0, 0.3, 0.8, 1.0]
    A = [[0.7, -1.0, 0.0], [1.0, 0.5, 0.0], [-0.6, 1.0, 0.0], [2.0, -0.4, 0.0]]
    B = [[0.7 / 0.6, 0.5, 2.0], [-0.5, 1.0, 2.0], [0.3, -0.25, 2.0], [0.1, 0.2, 2.0]]
    L = [[-1.0, -2.0, -INF], [-INF, -1.0, -1.0], [-1.5, -INF, -3.0], [-1.0, -1.0, -INF]]
    U = [[1.0, INF, 3.0], [2.0, 1.0, INF], [1.0, 2.0, 4.0], [INF, 1.5, 5.0]]
    return _prob(s, A, B, L, U, x_max=[INF, 3.0, 2.5, INF], names=["a", "b", "c"])


def test_stage_tables_by_hand():
    """A hand problem through every branch; row 0 of stage 0 has b = 2h beta - alpha equal
    to 1e-16 by rounding (alpha = 0.7, beta = 0.7 / 0.6, h = 0.3): snapped, so it bounds
    x_1 alone (2 h l / alpha <= x_1 <= 2 h r / alpha, i.e. |x_1| <= 0.6 / 0.7)."""
    prob = _hand_stage_problem()
    bb = 0.6 * prob.B[0, 0] - prob.A[0, 0]
    assert bb != 0 and abs(bb) < 1e-15
    x_lo_n, x_hi_n = _node_ranges(prob)
    st = _stages(prob, x_hi_n, x_lo_n)
    _check_stage_tables(prob, st)
    g = st.general()
    assert not st.fp[0, 0] and not st.fm[0, 0] and not g["gm"][0, 0] and not g["gp"][0, 0]
    assert g["y_hi"][0] == pytest.approx(0.6 / 0.7)
    assert g["y_hi_row"][0] == 0
    # the c rows (a = 0 at every node) bound x alone: x_{i+1} in [l/2, r/2] -> y_lo of stage 1
    assert g["y_lo"][0] == pytest.approx(0.0)
    assert g["y_hi"][1] == pytest.approx(2.0)  # node 2: c in [-3, 4] -> x <= 2 (< x_max 2.5)
    assert g["y_hi"][2] == pytest.approx(2.5)  # node 3: x <= 2.5 from c (x_max inf)
    # forward lines skip node i+1's rows without u (the c rows), keep node i's own
    assert not st.fw[:, 5].any() and not st.fw[:, 2].any()
    for i in range(prob.N):
        lp = lp_stage_range(prob.s, _ineq(prob.A, prob.B, prob.L, prob.U), i,
                            (0.0, min(prob.xmax[i + 1], 1e12)), prob.xmax)  # fmt: skip
        assert st.x_hi[i] == pytest.approx(lp[1], rel=1e-9)
        assert st.x_lo[i] == pytest.approx(lp[0], abs=1e-12)


def test_stage_next_node_u_coefficient_is_snapped():
    """Node i+1's u coefficient in stage i is A + 2 h B, zeroed when it cancels by rounding
    (A = -2 h B (1 + 1e-15)): the row then bounds x_i only and is no forward line."""
    h, b = 0.1, 0.7
    a1 = -(2 * h) * b * (1 + 1e-15)
    assert a1 + 2 * h * b != 0
    p = _prob([0.0, h, 2 * h], [[1.0, 1.0], [1.0, a1], [1.0, 1.0]], [[0.0, 0.0], [0.0, b],
              [0.0, 0.0]], [[-1.0, -1.0]] * 3, [[1.0, 1.0]] * 3)  # fmt: skip
    st = _stages(p, *_node_ranges(p)[::-1])
    _check_stage_tables(p, st)
    assert st.rows.a[0, 3] == 0.0 and st.rows.b[0, 3] == b
    assert not st.fw[0, 3]
    assert st.x_hi[0] == pytest.approx(1.0 / b)


def test_stage_snap_thresholds():
    """Both snaps use 1e-12 (|A| + 2h|B|): with h = 0.1, |A| = 1 and |B| ~ 5 the threshold
    is 2e-12, so a residue of 1.5e-12 is snapped (a_next of node 1's row 1, b of node 0's
    row 0), and residues of 3e-12 are not (row 2 of each)."""
    h = 0.1
    A = [[1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0]]
    B = [[5 * (1 + 1.5e-12), 0.0, 5 * (1 + 3e-12), 0.0],
         [0.0, -5 * (1 - 1.5e-12), 0.0, -5 * (1 - 3e-12)], [0.0, 0.0, 0.0, 0.0]]  # fmt: skip
    p = _prob([0.0, h, 2 * h], A, B, [[-1.0] * 4] * 3, [[1.0] * 4] * 3)
    st = _stages(p, *_node_ranges(p)[::-1])
    _check_stage_tables(p, st)
    k = p.k
    assert st.rows.a[0, k + 1] == 0.0 and st.rows.a[0, k + 3] != 0.0
    g = st.general()
    # snapped b: no line (Q unused), x_1 bound alone; unsnapped: a steep line
    assert not (st.fp[0, 0] or st.fm[0, 0] or g["gm"][0, 0] or g["gp"][0, 0])
    assert st.fm[0, 2] and g["gm"][0, 2]
    assert g["y_hi"][0] == pytest.approx(2 * h * 1.0 / 1.0)


def test_stage_error_names_the_rows_of_both_nodes():
    """u >= 1 at node 0 and u <= -1 at node 1: each node alone is fine, no constant u is."""
    p = _prob([0.0, 0.5, 1.0], [[1.0]] * 3, [[0.0]] * 3, [[1.0], [-INF], [-INF]],
              [[INF], [-1.0], [INF]], names=["j"])  # fmt: skip
    x_lo_n, x_hi_n = _node_ranges(p)
    with pytest.raises(InfeasiblePathError) as err:
        _stages(p, x_hi_n, x_lo_n)
    e = err.value
    assert (e.s_index, e.s, e.joint) == (0, 0.0, "j")
    assert str(e) == (
        "infeasible path at s = 0 (node 0): no constant path acceleration on [0, 0.5] "
        "satisfies the limits at both ends. Limiting: 'j' at s = 0: 1 sdd + 0 sd^2 in "
        "[1, inf]; 'j' at s = 0.5: 1 sdd + 0 sd^2 in [-inf, -1]"
    )


def test_stage_error_on_the_second_stage_with_its_lower_end():
    """Stage 1 (nodes 1, 2): x_1 >= 1 from the lower pair but x_1 + 2 h u = x_2 <= 0.5 with
    u >= 0: the stage's lower end exceeds its upper end; stage 0 is fine."""
    s = [0.0, 0.5, 1.0]
    A = [[1.0, 0.0], [1.0, 1.0], [1.0, 0.0]]
    B = [[0.0, 0.0], [0.0, 1.0], [0.0, 1.0]]
    L = [[-1.0, -1.0], [0.0, 1.0], [-1.0, -INF]]
    U = [[1.0, 1.0], [1.0, INF], [1.0, 0.5]]
    p = _prob(s, A, B, L, U, names=["u", "v"])
    x_lo_n, x_hi_n = _node_ranges(p)
    with pytest.raises(InfeasiblePathError) as err:
        _stages(p, x_hi_n, x_lo_n)
    e = err.value
    assert e.s_index == 1 and e.s == 0.5
    msg = str(e)
    assert msg.startswith(
        "infeasible path at s = 0.5 (node 1): no constant path acceleration "
        "on [0.5, 1] satisfies the limits at both ends. Limiting: "
    )
    assert "'v' at s = 1: 0 sdd + 1 sd^2 in [-inf, 0.5]" in msg


def test_general_without_rows():
    """k = 0: no lines, y range is node i+1's x bounds."""
    p = _prob([0.0, 1.0, 2.0], np.zeros((3, 0)), np.zeros((3, 0)), np.zeros((3, 0)),
              np.zeros((3, 0)), x_max=[4.0, 3.0, 2.0])  # fmt: skip
    st = _stages(p, *_node_ranges(p)[::-1])
    g = st.general()
    np.testing.assert_array_equal(g["y_lo"], [0.0, 0.0])
    np.testing.assert_array_equal(g["y_hi"], [3.0, 2.0])
    np.testing.assert_array_equal(st.x_hi, [4.0, 3.0])  # u is free: x_i <= x_max[i] only
    np.testing.assert_array_equal(st.cap, [4.0, 3.0])


# ------------------------------------------------ LP references (slowest, last)
def test_node_ranges_match_the_lp():
    """Per node, [x_mvc_lo, x_mvc] is the LP range of x; the first empty node is the error's."""
    checked = raised = 0
    for seed, s, ineq, _, xm, prob in _coarse_cases():
        ref = [_lp_node_range(ineq.coef_u[n], ineq.coef_x[n], ineq.lower[n], ineq.upper[n],
                              xm[n]) for n in range(s.size)]  # fmt: skip
        try:
            lo, hi = _node_ranges(prob)
        except InfeasiblePathError as e:
            raised += 1
            first = next(n for n, r in enumerate(ref) if r is None)
            assert e.s_index == first and e.s == s[first], seed
            assert "no path acceleration satisfies the limits here" in str(e)
            continue
        checked += 1
        assert all(r is not None for r in ref), seed
        ref = np.array(ref)
        fin = np.isfinite(ref[:, 1])
        np.testing.assert_array_equal(np.isfinite(hi), fin)
        np.testing.assert_allclose(hi[fin], ref[fin, 1], rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(lo, ref[:, 0], rtol=1e-7, atol=1e-9)
        np.testing.assert_array_equal(lo[prob.rest_ok()], 0.0)
    assert checked >= 10 and raised >= 3


def test_stage_ranges_and_tables_on_coarse_problems():
    """x_lo/x_hi of each stage are the LP's (x_{i+1} within node i+1's bounds), the first
    empty stage is the error's, and every table follows its row definition."""
    checked = raised = 0
    for seed, s, ineq, x_max, xm, prob in _coarse_cases():
        try:
            x_lo_n, x_hi_n = _node_ranges(prob)
        except InfeasiblePathError:
            continue
        ref = []
        for i in range(prob.N):
            top = xm[i + 1] if np.isfinite(xm[i + 1]) else min(x_hi_n[i + 1], 1e12)
            ref.append(lp_stage_range(s, ineq, i, (0.0, top), x_max))
        try:
            st = _stages(prob, x_hi_n, x_lo_n)
        except InfeasiblePathError as e:
            raised += 1
            first = next(i for i, r in enumerate(ref) if r is None)
            assert e.s_index == first, seed
            assert f"no constant path acceleration on [{s[first]:.6g}, {s[first + 1]:.6g}] " \
                   "satisfies the limits at both ends" in str(e)  # fmt: skip
            continue
        checked += 1
        assert all(r is not None for r in ref), seed
        ref = np.array(ref)
        big = ref[:, 1] > 1e11
        np.testing.assert_array_equal(np.isinf(st.x_hi), big)
        np.testing.assert_allclose(st.x_hi[~big], ref[~big, 1], rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(st.x_lo, ref[:, 0], rtol=1e-7, atol=1e-9)
        np.testing.assert_array_equal(st.x_lo[st.origin_ok], 0.0)
        _check_stage_tables(prob, st)
    assert checked >= 8 and raised >= 1
