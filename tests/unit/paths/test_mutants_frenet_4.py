"""FrenetCurve: construction checks, their messages, and the initial-guess samples (issue 15).

The waypoint checks (the dropped return to the first waypoint of a loop, coinciding
waypoints, exact thresholds), the messages of bad arguments, ``max_curvature``, and
the samples that start the projection (the extension samples of open curves, the
three laps of closed ones).
"""

from __future__ import annotations

import bisect
import math

import numpy as np
import pytest

from pathtrack import PathDefinitionError, PathDomainError
from pathtrack.paths import FrenetCurve
from pathtrack.paths import frenet as frenet_module
from tests.unit.paths.cases import BEND_3D, LOOP_2D, S_CURVE_2D, SPIRAL_2D, TREFOIL_3D


def _message(exc_info: pytest.ExceptionInfo[BaseException]) -> str:
    return str(exc_info.value)


# ------------------------------------------------------------------ waypoint checks
def test_integer_waypoints_are_read_as_floats_in_the_messages():
    # np.array(waypoints, dtype=float): the coinciding waypoint is shown as floats.
    with pytest.raises(PathDefinitionError) as info:
        FrenetCurve([[0, 0], [0, 0], [1, 1]])
    assert _message(info) == (
        "consecutive waypoints 0 and 1 coincide ([0.0, 0.0], distance 0 m); "
        "remove the repeated point"
    )


def test_a_loop_end_exactly_1e_9_of_the_total_length_from_the_start_is_dropped():
    # Square of side 1 plus a last waypoint d = 1e-9 * 4 m from the first: the chords sum
    # to exactly 4.0 (the last one is sqrt(1 + d^2) = 1.0), so |W[-1] - W[0]| == 1e-9 *
    # total and "<=" drops the repeat. Pins the total as the sum of the chord lengths
    # along the rows (not a matrix norm, not a diff across the columns), the "<=" and
    # the "1e-9 * total" scale: otherwise the point is kept and coincides with the start.
    d = 1e-9 * 4.0
    W = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [d, 0.0]])
    assert np.linalg.norm(W[-1] - W[0]) == d
    curve = FrenetCurve(W, closed=True)
    np.testing.assert_array_equal(curve.waypoints, W[:4])


def test_a_closed_3d_curve_of_two_waypoints_names_the_count():
    # The count is W.shape[0] (2 points), not the dimension 3; the hint is verbatim.
    with pytest.raises(PathDefinitionError) as info:
        FrenetCurve([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], closed=True)
    assert _message(info) == (
        "a closed curve needs at least 3 distinct waypoints, got 2 "
        "(do not repeat the first one at the end)"
    )


def test_the_coincidence_threshold_of_a_loop_counts_each_chord_once():
    # Loop chords: 1, 4.8e-9, 1, 1, 1 (sum ~4): 4.8e-9 > 1e-9 * 4, so the pair is not
    # "coinciding" (adding the first chord again, 1e-9 * 5, would call it so). The
    # near-cusp is then rejected by the arc-length fit instead.
    d = 1.2e-9 * 4.0
    with pytest.raises(PathDefinitionError) as info:
        FrenetCurve([[0.0, 0.0], [1.0, 0.0], [1.0, d], [1.0, 1.0], [0.0, 1.0]], closed=True)
    assert _message(info).startswith("cannot parameterise the curve by arc length")


def test_coinciding_waypoints_are_relative_to_the_curve_length():
    # tiny = 1e-9 * (sum of the chords) = 1e-6 m on a 1 km curve: a 1e-7 m step coincides.
    with pytest.raises(PathDefinitionError) as info:
        FrenetCurve([[0.0, 0.0], [1000.0, 0.0], [1000.0, 1e-7]])
    assert _message(info) == (
        "consecutive waypoints 1 and 2 coincide ([1000.0, 0.0], distance 1e-07 m); "
        "remove the repeated point"
    )


def test_a_chord_exactly_at_the_threshold_coincides_and_is_the_one_named():
    # chords [1, c] with c == 1e-9 * fl(1 + c) exactly (found by hand, checked below):
    # "chords > tiny" rejects it, and the named pair is 1 and 2 ("chords <= tiny").
    c = 1.0000000010000002e-09
    assert 1e-9 * (1.0 + c) == c
    with pytest.raises(PathDefinitionError) as info:
        FrenetCurve([[0.0, 0.0], [1.0, 0.0], [1.0, c]])
    assert _message(info) == (
        "consecutive waypoints 1 and 2 coincide ([1.0, 0.0], distance 1e-09 m); "
        "remove the repeated point"
    )


# ------------------------------------------------------------- argument messages
def test_a_normal_for_a_2d_curve_is_refused_verbatim():
    with pytest.raises(PathDefinitionError) as info:
        FrenetCurve(S_CURVE_2D, normal=[0.0, 0.0, 1.0])
    assert _message(info) == "normal is only used by 3-D curves; got 2-D waypoints"


def test_an_extension_for_a_closed_curve_is_refused_verbatim():
    with pytest.raises(PathDefinitionError) as info:
        FrenetCurve(LOOP_2D, closed=True, extension=0.1)
    assert _message(info) == (
        "extension is only used by open curves (got extension=0.1 with closed=True): "
        "a closed curve has no ends, its s runs on modulo its length"
    )


def test_a_non_finite_hint_on_a_closed_curve_is_refused_verbatim():
    curve = FrenetCurve(LOOP_2D, closed=True)
    with pytest.raises(PathDomainError) as info:
        curve.to_path(np.array([0.7, 0.0]), s_hint=math.nan)
    assert _message(info) == (
        "s_hint must be finite, got nan: pass the previous call's s "
        "(in [m]), or None to search the whole curve"
    )


# ------------------------------------------------------------------- attributes
def test_max_curvature_is_the_largest_node_curvature():
    # A closed 12-gon on a circle of radius 0.5 m: curvature ~2 1/m (not the norm of all
    # nodes' c'' together, not |c'''| ~ 4 1/m^2). Reference: |c''| = |drift| at x = 0,
    # sd = 1, at every node.
    th = np.linspace(0.0, 2 * np.pi, 13)[:-1]
    curve = FrenetCurve(0.5 * np.column_stack([np.cos(th), np.sin(th)]), closed=True)
    nodes = curve._pp._breaks
    ref = max(np.linalg.norm(curve.drift(np.array([0.0, s]), np.array([0.0, 1.0])))
              for s in nodes)
    assert curve.max_curvature == pytest.approx(ref, rel=1e-9)
    assert curve.max_curvature == pytest.approx(2.0, rel=1e-3)  # measured 2.00024


def test_a_closed_curve_has_zero_extension():
    curve = FrenetCurve(LOOP_2D, closed=True)
    assert curve.extension == 0.0
    assert curve.s_domain == (-math.inf, math.inf)


# ------------------------------------------------------------- the open samples
@pytest.mark.parametrize("end", ["start", "end"])
def test_without_extension_a_point_beyond_an_end_is_outside_the_domain_with_a_hint(end):
    # extension=0: no extension samples (not 1 or 8 copies of the end node). The walk
    # must stop at the end node itself, whose projection may go past the end.
    curve = FrenetCurve(S_CURVE_2D, extension=0.0)
    L = curve.length
    s_end, sign = (0.0, -1.0) if end == "start" else (L, 1.0)
    t = curve.jacobian(curve.desired(s_end))[:, 1]
    y = curve.path_point(s_end) + sign * 0.05 * t
    for hint in (0.1 * L, 0.5 * L, 0.9 * L):
        with pytest.raises(PathDomainError, match="outside the domain") as info:
            curve.to_path(y, s_hint=hint)
        assert info.value.s == pytest.approx(s_end + sign * 0.05, abs=1e-12)


def test_the_start_extension_is_searched_without_a_hint():
    # A curve that turns back above its start: y = (-0.6, 0.1) is 0.045 m from the start
    # extension (s = -0.607) but 0.6 m from the first node, and 0.3 m from the last node.
    # Only the extension samples (extension = 1.0 m) find the near branch.
    W = [[0, 0], [1, 0], [1.4, 0.4], [1, 0.8], [0, 0.8], [-0.3, 0.5], [-0.6, 0.4]]
    curve = FrenetCurve(W, extension=1.0)
    x, s = curve.to_path(np.array([-0.6, 0.1]))
    assert s == pytest.approx(-0.60658653, abs=1e-7)
    assert x == pytest.approx(-0.04530764, abs=1e-7)
    np.testing.assert_allclose(curve.to_operational(np.array([x, s])), [-0.6, 0.1],
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("waypoints", [np.asarray(S_CURVE_2D) + [0.5, 0.3], BEND_3D],
                         ids=["2d", "3d"])
def test_the_open_samples_are_curve_points_and_tangents_covering_the_domain(waypoints):
    # Every sample is c(s_j) with its unit tangent (the extensions' samples on the end
    # lines, from the end points along the end tangents), and they run from one end of
    # s_domain to the other. (The S curve is shifted so that its end point differs from
    # its end tangent.)
    curve = FrenetCurve(waypoints)
    S = curve._sample_list
    assert len(curve._sample_c) == len(curve._sample_t) == len(S)
    assert (S[0], S[-1]) == pytest.approx(curve.s_domain, abs=1e-15)
    assert np.all(np.diff(S) > 0.0)
    d = curve.dim
    for j, s in enumerate(S):
        p = np.append(np.zeros(d - 1), s)
        np.testing.assert_allclose(curve._sample_c[j], curve.to_operational(p),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(curve._sample_t[j], curve.jacobian(p)[:, d - 1],
                                   rtol=0, atol=1e-9)


def test_the_closed_samples_are_three_laps_of_curve_points_and_tangents():
    # s in [-L, 2L]: the nodes of three laps and the closing sample; c and the tangent
    # at each (the tangent row, not the curvature, and of the same node).
    curve = FrenetCurve(LOOP_2D, closed=True)
    L, S = curve.length, curve._sample_list
    assert len(curve._sample_c) >= len(S) and len(curve._sample_t) >= len(S)
    assert S[0] == -L and S[-1] == 2 * L
    for j, s in enumerate(S):
        p = np.array([0.0, s])
        np.testing.assert_allclose(curve._sample_c[j], curve.to_operational(p),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(curve._sample_t[j], curve.jacobian(p)[:, 1],
                                   rtol=0, atol=1e-9)


def test_a_point_on_a_sample_normal_projects_in_one_newton_step(monkeypatch):
    # The initial guess s_j + t_j . (y - c_j) is the foot for y on the normal at s_j, so
    # one iteration suffices; a wrong sample tangent or point would need more.
    monkeypatch.setattr(frenet_module, "_MAX_NEWTON", 1)
    for closed, waypoints in ((False, S_CURVE_2D), (True, LOOP_2D)):
        curve = FrenetCurve(waypoints, closed=closed)
        S = curve._sample_list
        first = curve._first_sample
        for j in range(first, first + 20):
            y = curve.to_operational(np.array([0.01, S[j]]))
            np.testing.assert_allclose(curve.to_path(y, s_hint=S[j]), [0.01, S[j]],
                                       rtol=0, atol=1e-12)




@pytest.mark.parametrize("waypoints", [LOOP_2D, TREFOIL_3D], ids=["2d", "3d"])
def test_the_start_point_of_a_loop_maps_to_exactly_zero(waypoints):
    # Without a hint the middle lap [0, L) is searched, once: the s = 0 sample is the
    # point c(0) itself, so its projection returns s = 0 at once (g = 0), and the seam
    # rule keeps 0 as 0. Found from the copy at s = L instead, the seam rule gives ~1e-16.
    curve = FrenetCurve(waypoints, closed=True)
    p = curve.to_path(curve.path_point(0.0))
    assert p[-1] == 0.0
    np.testing.assert_allclose(p[:-1], 0.0, rtol=0, atol=1e-15)


# ---------------------------------------------------------------- the offsets
@pytest.mark.parametrize("waypoints", [S_CURVE_2D, BEND_3D, TREFOIL_3D], ids=["2d", "3d", "loop"])
def test_the_offsets_are_the_least_squares_solution_in_the_normals(waypoints):
    # x solves N(s) x = y - c(s) by least squares (the normal equations with the Gram
    # matrix [[aa, ab], [ab, bb]] in 3-D, divided by |t|^2 in 2-D): compared with numpy's
    # lstsq at the s found, for large offsets where the frame's rounding (|n| - 1 and
    # n1 . n2 ~ 1e-12..1e-10) shows.
    curve = FrenetCurve(waypoints, closed=waypoints is TREFOIL_3D)
    d = curve.dim
    worst = 0.0
    for s in np.linspace(0.05, 0.95, 37) * curve.length:
        y = curve.to_operational(np.append(np.full(d - 1, 0.01), s)) + [3.0, -2.0, 1.5][:d]
        p = np.array(curve._offsets(y.tolist(), float(s)))
        J = curve.jacobian(np.append(np.zeros(d - 1), s))
        ref = np.linalg.lstsq(J[:, : d - 1], y - curve.path_point(s), rcond=None)[0]
        worst = max(worst, float(np.max(np.abs(p[:-1] - ref))))
        assert p[-1] == s
    assert worst < 1e-13  # measured 1.5e-14 (3-D); a mis-scaled solution is off by >1e-11


# ------------------------------------------------------------ the hinted walk
def test_a_hint_beyond_the_end_starts_the_walk_at_the_last_sample():
    # A quarter circle without extension; y lies on the normal at the last-but-one node,
    # beyond its centre of curvature (D = 2 / curvature), so the distance has a local
    # maximum there: started at the last sample (not the one before), the walk stays
    # at the end instead of running down to the start.
    th = np.linspace(0.0, np.pi / 2, 6)
    curve = FrenetCurve(np.column_stack([np.cos(th), np.sin(th)]), extension=0.0)
    S = curve._sample_list
    kappa = np.linalg.norm(curve.drift(np.array([0.0, S[-2]]), np.array([0.0, 1.0])))
    D = 2.0 / kappa
    y = curve.to_operational(np.array([D, S[-2]]))
    assert curve._nearest_sample(y, 10.0) == len(S) - 1
    x, s = curve.to_path(y, s_hint=10.0)
    assert S[-3] < s < S[-1]
    np.testing.assert_allclose(curve.to_operational(np.array([x, s])), y, rtol=0, atol=1e-9)


# Points of SPIRAL_2D's plane and hints where the distance falls on both sides of the
# hint's sample and one descent is longer than the 12-sample window.
_WALKS = [([0.7031326868359717, 0.15932571632342718], 0.834567986038736, 1.580394307971128),
          ([0.7320480329864656, -0.1863861554754695], 0.5207924250804934, -0.18832192496213968)]


@pytest.mark.parametrize(("y", "hint", "s_expected"), _WALKS)
def test_the_windowed_walk_equals_one_walk_over_all_samples(y, hint, s_expected):
    # Reference: _descend over the whole sample list from the hint's sample. The window of
    # 12 samples each side ([k - 12, k + 13)) must give the same local minimum: a shorter
    # or longer window compares truncated descents and may pick the other side.
    curve = FrenetCurve(SPIRAL_2D)
    S = curve._sample_list
    y = np.array(y)
    d2 = np.sum((curve._sample_c - y) ** 2, axis=1).tolist()
    k = min(bisect.bisect_left(S, hint), len(S) - 1)
    assert curve._nearest_sample(y, hint) == frenet_module._descend(d2, k)
    assert curve.to_path(y, s_hint=hint)[1] == pytest.approx(s_expected, abs=1e-9)
