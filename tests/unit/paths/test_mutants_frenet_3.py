"""FrenetCurve: the projection's details that mutation testing found untested (issue 15).

The downhill walk over the sampled distance (``_descend``), the derivative of the
projection residual, the brackets and tolerances of the safeguarded Newton iteration of
``_project`` (checked against an independent bisection of the residual, and against a
brute-force minimisation of the distance), its fallback, and its error.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from pathtrack import PathDomainError
from pathtrack.paths import FrenetCurve
from pathtrack.paths import frenet as frenet_module
from pathtrack.paths.frenet import _descend
from tests.unit.paths.cases import BEND_3D, S_CURVE_2D, TREFOIL_3D


# ------------------------------------------------------------------ helpers
def _g_2d(curve, y, s):
    """``c'(s) . (y - c(s))`` from the curve's polynomial pieces (independent of _residual)."""
    (cx, cy), (tx, ty) = curve._pp.evaluate(s, 1).tolist()
    return tx * (y[0] - cx) + ty * (y[1] - cy)


def _root_2d(curve, y, a, b):
    """The root of ``_g_2d`` in ``[a, b]`` by plain bisection down to adjacent floats."""
    ga = _g_2d(curve, y, a)
    assert ga * _g_2d(curve, y, b) < 0.0
    while True:
        m = 0.5 * (a + b)
        if m in (a, b):
            return a if abs(ga) < abs(_g_2d(curve, y, b)) else b
        gm = _g_2d(curve, y, m)
        if (gm > 0.0) == (ga > 0.0):
            a, ga = m, gm
        else:
            b = m


def _brute_force_s(curve, y, lo, hi, n=4001):
    """``s`` of the nearest point of the curve on ``[lo, hi]``: dense samples, then polished."""
    y = np.asarray(y, dtype=float)

    def dist(s):
        return float(np.linalg.norm(curve.to_operational(np.append(np.zeros(curve.dim - 1), s))
                                    - y))

    grid = np.linspace(lo, hi, n)
    k = int(np.argmin([dist(s) for s in grid]))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, n - 1)]
    return minimize_scalar(dist, bounds=(a, b), method="bounded",
                           options={"xatol": 1e-12}).x


# ------------------------------------------------------------------ _descend
def test_descend_walks_only_while_the_distance_strictly_falls():
    # A flat stretch stops the walk on either side: downhill means strictly lower, so the
    # walk does not cross [2, 2] to the lower minimum 1 beyond it (nor [2, 2] to the left).
    assert _descend([3.0, 2.0, 2.0, 1.0, 5.0], 1) == 1
    assert _descend([1.0, 2.0, 2.0, 3.0], 2) == 2


def test_descend_prefers_the_forward_minimum_on_a_tie():
    # Falling both ways to equally low minima: the one ahead (larger index, larger s) wins.
    assert _descend([1.0, 2.0, 1.0], 1) == 2
    assert _descend([0.5, 2.0, 3.0, 0.5], 1) == 0  # strictly lower on the left: it wins


def test_descend_stops_at_the_first_index():
    # At index 0 the walk stops: d2[-1] (the window's last entry) is not a neighbour.
    assert _descend([1.0, 2.0, 3.0, 0.5], 0) == 0


# ------------------------------------------------------------- closing angle
def test_an_open_3d_curve_has_a_zero_closing_angle():
    # Only a closed curve's frame has a holonomy to undo; an open one reports 0.0.
    assert FrenetCurve(BEND_3D).closing_angle == 0.0
    assert FrenetCurve(TREFOIL_3D, closed=True).closing_angle != 0.0


# ------------------------------------------------------------ the residual
@pytest.mark.parametrize(
    ("waypoints", "closed", "offsets"),
    [(S_CURVE_2D, False, [[0.03], [-0.02]]),
     (BEND_3D, False, [[0.02, -0.03], [-0.01, 0.025]]),
     (TREFOIL_3D, True, [[0.02, -0.03], [-0.01, 0.025]])],
    ids=["2d", "3d-open", "3d-closed"],
)
def test_the_residual_derivative_is_the_derivative_of_the_residual(waypoints, closed, offsets):
    # dg/ds (Newton's slope) against a central difference of g itself, at points off the
    # curve (both normals in 3-D) in its bends: every term of dg matters (the normals'
    # rates, the curvature terms, -|c'|^2 and -(n1 x n2) . c').
    curve = FrenetCurve(waypoints, closed=closed)
    L, h = curve.length, 1e-6
    checked = 0
    for s0 in np.linspace(0.05 * L, 0.95 * L, 9):
        for x in offsets:
            y = curve.to_operational(np.append(x, s0)).tolist()
            s = s0 + 0.013 * L  # not the foot point: g != 0 there
            dg = curve._residual(s, y)[1]
            fd = (curve._residual(s + h, y)[0] - curve._residual(s - h, y)[0]) / (2 * h)
            assert dg == pytest.approx(fd, rel=1e-6, abs=1e-7)
            checked += 1
    assert checked == 18


# ------------------------------------------------- Newton: brackets and precision
@pytest.mark.parametrize("size", [1.0, 0.001], ids=["1m", "1mm"])
def test_newton_reaches_the_root_of_the_residual_to_a_few_ulps(size):
    # The projection must end with a full Newton step (error ~ step^2), not stop within the
    # 1e-13 tolerance of the root, and that tolerance scales with the curve (1e-13 * size:
    # a 1 mm curve gets 1.9e-16 m): s against an independent bisection of c' . (y - c) down
    # to adjacent floats, at 80 points in the S-curve's turns (x within the radius).
    curve = FrenetCurve(size * np.asarray(S_CURVE_2D))
    L = curve.length
    for s0 in np.linspace(0.02 * size, L - 0.02 * size, 40):
        for x in (-0.03 * size, 0.02 * size):
            y = curve.to_operational(np.array([x, s0])).tolist()
            s_ref = _root_2d(curve, y, s0 - 0.01 * size, s0 + 0.01 * size)
            x_new, s_new = curve.to_path(y, s_hint=s0)
            assert abs(s_new - s_ref) <= 3e-16 * size
            assert x_new == pytest.approx(x, rel=0, abs=1e-15 * size)


def test_a_foot_point_beyond_the_bracket_far_before_the_start_stops_at_its_end():
    # The first sample's bracket reaches 10 curve sizes (10 * _scale) before it: a point
    # whose foot lies 10.5 sizes before the start projects to the bracket's end, and that
    # s (outside the domain) is reported by the error.
    curve = FrenetCurve(S_CURVE_2D)
    S, scale = curve._sample_list, curve._scale
    t0 = curve.jacobian(curve.desired(0.0))[:, 1]
    n0 = curve.jacobian(curve.desired(0.0))[:, 0]
    y = curve.path_point(0.0) - (10.5 * scale) * t0 + 0.01 * n0
    with pytest.raises(PathDomainError, match="outside the domain") as info:
        curve.to_path(y)
    assert info.value.s == pytest.approx(S[0] - 10.0 * scale, rel=1e-12)


def test_a_foot_point_beyond_the_bracket_far_after_the_end_stops_at_its_end():
    # Likewise after the end: the last sample's bracket ends 10 sizes beyond it.
    curve = FrenetCurve(S_CURVE_2D)
    S, scale, L = curve._sample_list, curve._scale, curve.length
    tf = curve.jacobian(curve.desired(L))[:, 1]
    nf = curve.jacobian(curve.desired(L))[:, 0]
    y = curve.path_point(L) + (S[-1] - L + 10.5 * scale) * tf - 0.01 * nf
    with pytest.raises(PathDomainError, match="outside the domain") as info:
        curve.to_path(y)
    assert info.value.s == pytest.approx(S[-1] + 10.0 * scale, rel=1e-12)


@pytest.mark.parametrize("k", [1, 2, -2, -1])
def test_points_on_the_extensions_next_to_their_samples_project_exactly(k):
    # On the straight extensions the foot point is exact: s = t . (y - c(end)), x = n . (y -
    # c(end)). Points next to the second and the second-to-last samples (whose brackets use
    # their neighbours, S[j - 1] and S[j + 1]), with a hint there and without one.
    curve = FrenetCurve(S_CURVE_2D)
    S, L = curve._sample_list, curve.length
    s = S[k] + 0.3 * (S[k + 1] - S[k]) if k > 0 else S[k] - 0.3 * (S[k] - S[k - 1])
    end = 0.0 if s < 0.0 else L
    t = curve.jacobian(curve.desired(end))[:, 1]
    n = curve.jacobian(curve.desired(end))[:, 0]
    y = curve.path_point(end) + (s - end) * t + 0.004 * n
    for hint in (s, S[k], None):
        np.testing.assert_allclose(curve.to_path(y, s_hint=hint), [0.004, s], rtol=0, atol=1e-14)


# --------------------------------------------------- Newton: fallback and error
def _bend_point_of_the_large_curve():
    """A 100x S-curve (size 189 m), a point 3 m off its first turn, hint at the foot.

    Newton's residuals from the hint's sample: 2.3e-3, 2.6e-8, 3e-15 m.
    """
    curve = FrenetCurve(100.0 * np.asarray(S_CURVE_2D))
    s0 = 0.3 * curve.length
    return curve, curve.to_operational(np.array([3.0, s0])), s0


def test_after_the_last_iteration_a_residual_below_1e_9_of_the_size_is_accepted(monkeypatch):
    # Two iterations end with |g| = 2.6e-8 m <= 1e-9 * 189 m: accepted (the last Newton step
    # is taken), not rejected as it would be against 1e-9 / 189 m. This also pins the start
    # (the tangent projection from the hint's sample) and Newton's quadratic convergence from
    # it: a worse start, or bisecting instead of stepping, is not there in two iterations.
    curve, y, s0 = _bend_point_of_the_large_curve()
    monkeypatch.setattr(frenet_module, "_MAX_NEWTON", 2)
    np.testing.assert_allclose(curve.to_path(y, s_hint=s0), [3.0, s0], rtol=0, atol=1e-9)


def test_after_the_last_iteration_a_larger_residual_is_rejected(monkeypatch):
    # One iteration ends with |g| = 2.3e-3 m > 1e-9 * 189 m: the projection fails, and the
    # error carries the s reached (one Newton step from the start).
    curve, y, s0 = _bend_point_of_the_large_curve()
    monkeypatch.setattr(frenet_module, "_MAX_NEWTON", 1)
    with pytest.raises(PathDomainError, match="cannot project y = .* onto the curve") as info:
        curve.to_path(y, s_hint=s0)
    assert info.value.s == pytest.approx(s0, abs=1e-3)


def test_the_projection_error_carries_the_s_it_reached(monkeypatch):
    # No iteration at all: the error's s (and its message) is the start, the tangent
    # projection s_j + t_j . (y - c_j) from the nearest sample, exact on a straight line.
    line = FrenetCurve([[0.0, 0.0], [1.0, 0.0]])
    monkeypatch.setattr(frenet_module, "_MAX_NEWTON", 0)
    with pytest.raises(PathDomainError, match=r"near s = 0\.37 m") as info:
        line.to_path([0.37, 0.02], s_hint=0.37)
    assert info.value.s == pytest.approx(0.37, rel=0, abs=1e-12)


# ------------------------------------------ Newton: steps that leave the bracket
@pytest.mark.parametrize(
    "y", [[-2.074024487810761, -109.59223582816676], [-0.3877694493396149, 19.75543405902233]],
    ids=["110m-away", "20m-away"],
)
def test_a_far_point_without_a_hint_projects_onto_the_nearest_point(y):
    # Far from the S-curve (110 m and 20 m; it is 0.9 m long) the distance is nearly flat
    # along it and Newton's first steps jump far: they must stay in the candidate's bracket
    # (between its neighbouring samples, the start and end ones 10 sizes beyond the ends),
    # else the iteration ends on another foot or fails. s against a brute-force minimisation.
    curve = FrenetCurve(S_CURVE_2D)
    lo, hi = curve.s_domain
    x, s = curve.to_path(y)
    assert s == pytest.approx(_brute_force_s(curve, y, lo, hi), rel=0, abs=1e-7)
    c = curve.path_point(s)
    assert abs(x) == pytest.approx(float(np.linalg.norm(np.asarray(y) - c)), rel=1e-9)


@pytest.mark.parametrize(
    ("waypoints", "p"),
    [(BEND_3D, [-0.24424984661647697, -0.16119029162913634, 0.8762649061612916]),
     (S_CURVE_2D, [-0.5994571967441981, 0.2522453865275017]),
     (S_CURVE_2D, [-0.09896769536308009, 0.19005213847109742])],
    ids=["3d", "2d", "2d-first-turn"],
)
def test_a_point_near_the_centre_of_curvature_round_trips_with_its_hint(waypoints, p):
    # |x| is 0.99 (3-D), 0.89 and 0.93 (2-D) of the local radius of curvature: a Newton step
    # leaves the bracket (an unguarded one runs off the curve: s = inf), and the iteration
    # bisects it (midpoint 0.5 (lo + hi)) before converging to the hint's foot point.
    curve = FrenetCurve(waypoints)
    y = curve.to_operational(np.array(p))
    np.testing.assert_allclose(curve.to_path(y, s_hint=p[-1]), p, rtol=0, atol=1e-12)
