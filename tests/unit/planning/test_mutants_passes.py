"""The TOPP core's passes (backward, forward, repair) checked step by step against
their definitions on coarse wild problems (found by mutation testing, issue 15)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from pathtrack.exceptions import InfeasiblePathError
from pathtrack.planning import PathInequalities, controllable_sets, solve_topp
from pathtrack.planning._passes import _backward, _forward, _repair
from pathtrack.planning._tables import _node_ranges, _Problem, _stages
from tests.unit.planning._problems import coarse_random_problem, lp_stage_range


def _prepared(seed):
    """(prob, st, KL, KU, x_start) of a coarse wild problem, or None if it has no motion."""
    case = coarse_random_problem(seed)
    if case is None:
        return None
    s, ineq, x_max, sd_start, sd_end = case
    try:
        prob = _Problem.build(s, ineq, x_max)
        x_mvc_lo, x_mvc = _node_ranges(prob)
        if not (x_mvc_lo[-1] <= sd_end**2 <= x_mvc[-1]):
            return None
        st = _stages(prob, x_mvc, x_mvc_lo)
        KL, KU = _backward(prob, st, sd_end**2)
    except InfeasiblePathError:
        return None
    if not (KL[0] <= sd_start**2 <= KU[0]) or not np.all(np.isfinite(KU)):
        return None
    return prob, st, KL, KU, sd_start**2


def _greedy(st, h, KL, KU, i, x):
    """One greedy step from x_i = x over all forward lines: (x_{i+1}, u, slope of the
    active line or None when the K_{i+1} cap binds)."""
    cap = (KU[i + 1] - x) / (2.0 * h[i])
    m = st.fw[i]
    vals = st.pf[i, m] + st.qf[i, m] * x
    u, slope = cap, None
    if vals.size and vals.min() < cap:
        j = int(vals.argmin())
        u, slope = float(vals[j]), float(st.qf[i, m][j])
    y = max(min(max(x + 2.0 * h[i] * u, KL[i + 1]), KU[i + 1]), 0.0)
    return y, u, slope


SEEDS = range(120)


def test_forward_pass_is_the_greedy_step_from_each_node_it_keeps():
    # each x_{i+1} is the greedy step from x_i (all lines), unless node i+1 was lowered by
    # the repair -- then only at a stage with a steep active line or a stop, and never
    # above the greedy step; the count of non-monotone stages is that of the definition.
    # Guards the comparisons, caps, clips and line choice of _forward/_forward_check.
    checked = repaired_seen = 0
    for seed in SEEDS:
        pre = _prepared(seed)
        if pre is None:
            continue
        prob, st, KL, KU, x0 = pre
        h = prob.h
        x, u, nonmono = _forward(st, h, KL, KU, x0)
        if not np.all(np.isfinite(x)):
            continue
        checked += 1
        N = h.size
        assert x[0] == x0
        assert np.all(x >= 0.0)
        assert np.all(x <= KU * (1 + 1e-12) + 1e-300)
        assert np.all(x >= KL * (1 - 1e-12) - 1e-300)
        count = 0
        for i in range(N):
            y, ug, slope = _greedy(st, h, KL, KU, i, x[i])
            if slope is not None and 1.0 + 2.0 * h[i] * slope < 0:
                count += 1
            assert x[i + 1] <= y * (1 + 1e-12) + 1e-15, (seed, i)
            if x[i + 1] < y * (1 - 1e-12) - 1e-15:
                # lowered by the repair of node i+1: only where that stage is steep or stops
                repaired_seen += 1
                assert i + 1 < N
                y1, _, s1 = _greedy(st, h, KL, KU, i + 1, y)
                assert (s1 is not None and s1 < -1.0 / h[i + 1]) or y1 == 0.0, (seed, i)
            else:
                # the step's u is the greedy u where x_{i+1} is its result (or the slope)
                assert u[i] == pytest.approx(
                    ug if x[i + 1] == y else (x[i + 1] - x[i]) / (2 * h[i]), rel=1e-9, abs=1e-12
                ), (seed, i)
            np.testing.assert_allclose(x[i] + 2 * h[i] * u[i], x[i + 1], rtol=1e-9, atol=1e-12)
        assert nonmono == count, seed
    assert checked >= 40  # measured 44
    assert repaired_seen >= 4  # measured 6


def _u_range(prob, i, x_prev):
    """Interval of u on segment i-1 from x_{i-1} = x_prev: node i-1 rows at (u, x_prev) and
    node i rows at (u, x_prev + 2 h u)."""
    h2 = 2.0 * prob.h[i - 1]
    lo, hi = -np.inf, np.inf
    for c, d, L, U in (
        (prob.A[i - 1], prob.B[i - 1] * x_prev, prob.L[i - 1], prob.U[i - 1]),
        (prob.A[i] + h2 * prob.B[i], prob.B[i] * x_prev, prob.L[i], prob.U[i]),
    ):
        for cj, dj, Lj, Uj in zip(c, d, L, U, strict=True):
            if cj > 0:
                lo, hi = max(lo, (Lj - dj) / cj), min(hi, (Uj - dj) / cj)
            elif cj < 0:
                lo, hi = max(lo, (Uj - dj) / cj), min(hi, (Lj - dj) / cj)
    return lo, hi


def _next(st, h, KU, i, z):
    """Y(z) = min(KU_{i+1}, z + 2 h min_j (p_j + q_j z)) over all forward lines (no clip)."""
    m = st.fw[i]
    z = np.asarray(z, dtype=float)
    lines = st.pf[i, m][None, :] + st.qf[i, m][None, :] * z[:, None]
    u = lines.min(axis=1, initial=np.inf)
    return np.minimum(KU[i + 1], z + 2.0 * h[i] * u)


def test_repair_returns_the_best_point_of_the_reachable_range():
    # _repair(x_i) is the point z of [a, x_i] (a: the smallest x_i reachable from x_{i-1}
    # inside K_i) that maximises z + Y(z); it keeps x_i unless that gains; z > 0 after a
    # stop; with need_positive only points with Y(z) > 0 below x_i count.
    # Checked against a dense sampling of [a, x_i] at every node of coarse wild problems.
    lowered = calls = 0
    for seed in range(150):
        pre = _prepared(seed)
        if pre is None:
            continue
        prob, st, KL, KU, x0 = pre
        h = prob.h
        x, _, _ = _forward(st, h, KL, KU, x0)
        if not np.all(np.isfinite(x)):
            continue
        h2a = 2.0 * h
        for i in range(1, h.size):
            x_prev = float(x[i - 1])
            u_lo, u_hi = _u_range(prob, i, x_prev)
            a = max(float(KL[i]), x_prev + h2a[i - 1] * u_lo, 0.0)
            top = min(float(KU[i]), x_prev + h2a[i - 1] * u_hi)
            if not (np.isfinite(top) and top > a):
                continue
            # need_positive is asked only where the greedy step stops (Y(x_i) <= 0)
            stops = float(_next(st, h, KU, i, [top])[0]) <= 0.0
            for need_positive in (False, True) if stops else (False,):
                calls += 1
                r = _repair(st, i, x_prev, top, h2a, KL, KU, need_positive)
                assert a * (1 - 1e-9) - 1e-12 <= r <= top, (seed, i)
                zs = np.linspace(a, top, 4001)
                f = zs + _next(st, h, KU, i, zs)
                fr = r + float(_next(st, h, KU, i, [r])[0])
                ok = np.ones(zs.size, dtype=bool)
                if x_prev == 0.0:
                    ok &= zs > 0.0
                if need_positive:
                    ok &= (_next(st, h, KU, i, zs) > 0.0) & (zs < top)
                if r == top:
                    # kept: no qualifying point gains more than the sampling error
                    if ok.any():
                        gain = float(np.max(f[ok])) - f[-1]
                        if not need_positive:
                            assert gain <= 1e-9 * max(1.0, abs(f[-1])), (seed, i)
                    continue
                lowered += 1
                assert r < top
                if x_prev == 0.0:
                    assert r > 0.0
                if need_positive:
                    assert float(_next(st, h, KU, i, [r])[0]) > 0.0
                else:
                    assert fr > f[-1] + 1e-12 * max(1.0, abs(f[-1])), (seed, i)
                if ok.any():
                    assert fr >= float(np.max(f[ok])) - 1e-9 * max(1.0, abs(fr)), (seed, i)
    assert lowered >= 8  # measured 11 (of 548 calls)


def _named_rows(message, s):
    """(node, row) pairs the 'Limiting:' part of an error names (row -1: x_max)."""
    limiting = message.split("Limiting: ")[1]
    named = [
        (int(np.argmin(abs(s - float(at)))), int(j))
        for j, at in re.findall(r"'row (\d+)' at s = ([-\d.e+]+)", limiting)
    ]
    return named + [(int(n), -1) for n in re.findall(r"x_max\[(\d+)\]", limiting)]


def _tail_sets(s, ineq, x_max, sd_end, n):
    """Controllable sets of nodes n..N (they depend on those nodes only)."""
    tail = PathInequalities(ineq.coef_u[n:], ineq.coef_x[n:], ineq.lower[n:], ineq.upper[n:])
    return controllable_sets(s[n:], tail, x_max=None if x_max is None else x_max[n:],
                             sd_end=sd_end)  # fmt: skip


@pytest.mark.parametrize("seed", [12, 51, 73, 255, 290])
def test_unreachable_stage_error_names_the_rows_in_conflict(seed):
    # the rows _general_step blames (the upper and lower binding ones of the stage LP) are
    # the conflict: relaxing them makes the stage reachable. Guards up_rows / low_rows.
    s, ineq, x_max, _, sd_end = coarse_random_problem(seed)
    with pytest.raises(
        InfeasiblePathError,
        match=r"\): the controllable set of the next node cannot be reached from here\. Limiting",
    ) as err:
        controllable_sets(s, ineq, x_max=x_max, sd_end=sd_end)
    i = err.value.s_index
    if i + 1 == s.size - 1:
        KL = KU = [sd_end**2]
    else:
        KL, KU = _tail_sets(s, ineq, x_max, sd_end, i + 1)
    assert lp_stage_range(s, ineq, i, (KL[0], KU[0]), x_max) is None
    named = _named_rows(str(err.value), s)
    assert named
    L, U = ineq.lower.copy(), ineq.upper.copy()
    xm = np.full(s.size, np.inf) if x_max is None else np.array(x_max, dtype=float)
    for node, j in named:
        assert node in (i, i + 1)
        if j < 0:
            xm[node] = np.inf
        else:
            L[node, j], U[node, j] = -np.inf, np.inf
    relaxed = PathInequalities(ineq.coef_u, ineq.coef_x, L, U)
    assert lp_stage_range(s, relaxed, i, (KL[0], KU[0]), xm) is not None


@pytest.mark.parametrize(("x_max_1", "sd_end"), [(0.5, 1.0), (0.0, 0.5)])
def test_a_stage_whose_controllable_set_is_one_point_is_feasible(x_max_1, sd_end):
    # |u| <= 1 on h = 0.25: x_1 in [x_2 - 0.5, x_2 + 0.5], and x_max pins x_1 to that range's
    # lower end exactly (x_lo == x_hi, also at 0): no tolerance may turn this into a failure.
    s = np.array([0.0, 0.25, 0.5])
    inf = np.inf
    ineq = PathInequalities(np.ones((3, 2)), np.tile([0.0, 0.5], (3, 1)),
                            np.tile([-1.0, -inf], (3, 1)), np.tile([1.0, 4.0], (3, 1)))  # fmt: skip
    KL, KU = controllable_sets(s, ineq, x_max=np.array([inf, x_max_1, inf]), sd_end=sd_end)
    assert KL[1] == KU[1] == x_max_1
    np.testing.assert_array_equal(KU, [x_max_1 + 0.5, x_max_1, sd_end**2])


def test_a_steep_first_stage_keeps_the_start_velocity():
    # 1e-4 u + x <= 1 at node 0 only: from x_0 = 0.99995 the active line u <= (1 - x_0) / 1e-4
    # has slope -1e4 < -1 / h (h = 1e-3), so stage 0 is steep, but x_0 = sd_start^2 is fixed:
    # the repair must never run at node 0 (guards the `i > 0` of the repair condition).
    n, inf = 4, np.inf
    s = np.linspace(0.0, 0.003, n)
    ineq = PathInequalities(np.tile([1.0, 1e-4], (n, 1)), np.tile([0.0, 1.0], (n, 1)),
                            np.tile([-1.0, -inf], (n, 1)),
                            np.array([[1.0, 1.0]] + [[1.0, inf]] * (n - 1)))  # fmt: skip
    sd_start = np.sqrt(0.99995)
    profile = solve_topp(s, ineq, sd_start=sd_start, sd_end=1.0, x_max=2.0)
    assert profile.x[0] == sd_start**2
    assert profile.u[0] == pytest.approx(0.5, rel=1e-9)  # (1 - 0.99995) / 1e-4
    assert profile.metadata["non_monotone_stages"] == 1


def test_a_stage_just_out_of_reach_is_an_error():
    # as above with x_max = 0.4 < 0.5 at node 1: x_lo = 0.5 is only 1.25 x_hi, which must
    # already fail (guards the tolerance factor of the x_lo > x_hi test).
    s = np.array([0.0, 0.25, 0.5])
    inf = np.inf
    ineq = PathInequalities(
        np.ones((3, 2)),
        np.tile([0.0, 0.5], (3, 1)),
        np.tile([-1.0, -inf], (3, 1)),
        np.tile([1.0, 4.0], (3, 1)),
    )
    with pytest.raises(InfeasiblePathError, match=r"node 1\): the controllable set of the next"):
        controllable_sets(s, ineq, x_max=np.array([inf, 0.4, inf]), sd_end=1.0)
