"""Closed Frenet-like curves: periodic spline, seam, periodic 3-D frame, branches of s."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import PathDefinitionError, PathDomainError
from pathtrack.experiment import build_path
from pathtrack.paths import FrenetCurve
from pathtrack.paths._frames import double_reflection
from pathtrack.robot import difference
from tests._finite_diff import assert_close, numerical_jacobian
from tests.unit.paths.cases import LEMNISCATE_2D, LOOP_2D, TREFOIL_3D

CLOSED = {
    "loop-2d": (LOOP_2D, 0.02),
    "lemniscate-2d": (LEMNISCATE_2D, 0.01),
    "trefoil-3d": (TREFOIL_3D, 0.015),
}


@pytest.fixture(params=list(CLOSED), scope="module")
def closed(request):
    waypoints, x_noise = CLOSED[request.param]
    return FrenetCurve(waypoints, closed=True), x_noise


def _tangent(curve, s):
    return curve.jacobian(curve.desired(s))[:, -1]


def _normals(curve, s):
    return curve.jacobian(curve.desired(s))[:, :-1]


def _seam_points(curve, x):
    """``p`` on both sides of ``s = 0`` and ``s = L``, and exactly at them."""
    L = curve.length
    return [np.append(x, s) for s in (-3e-7, 0.0, 2e-7, L - 2e-7, L, L + 3e-7)]


# --------------------------------------------------------------- the loop itself
def test_passes_through_the_waypoints_and_closes(closed):
    curve, _ = closed
    L = curve.length
    assert curve.closed
    assert curve.s_range == (0.0, L)
    assert curve.s_domain == (-np.inf, np.inf)
    assert curve.s_waypoints[0] == 0.0
    assert curve.s_waypoints[-1] < L
    for s, w in zip(curve.s_waypoints, curve.waypoints, strict=True):
        np.testing.assert_allclose(curve.path_point(s), w, atol=1e-12)
    np.testing.assert_allclose(curve.path_point(L), curve.path_point(0.0), atol=1e-14)
    # L is the loop's length: a fine closed polyline through the curve agrees.
    points = np.array([curve.path_point(v) for v in np.linspace(0.0, L, 20001)])
    polyline = np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1))
    assert polyline == pytest.approx(L, rel=1e-7)


def test_a_repeated_first_waypoint_is_dropped():
    curve = FrenetCurve(LOOP_2D, closed=True)
    again = FrenetCurve(np.vstack([LOOP_2D, LOOP_2D[:1]]), closed=True)
    assert again.waypoints.shape == LOOP_2D.shape
    assert again.length == curve.length
    np.testing.assert_array_equal(again.s_waypoints, curve.s_waypoints)


def test_s_is_arc_length_over_the_whole_lap(closed):
    curve, _ = closed
    speed = [np.linalg.norm(_tangent(curve, v)) for v in np.linspace(0.0, curve.length, 4001)]
    assert np.max(np.abs(np.array(speed) - 1.0)) < 1e-10


def test_periodic_in_s(closed):
    curve, x_noise = closed
    rng = np.random.default_rng(3)
    L = curve.length
    for _ in range(20):
        p = np.append(rng.uniform(-x_noise, x_noise, curve.dim - 1), rng.uniform(0.0, L))
        pd = rng.normal(size=curve.dim)
        for laps in (-1, 1, 3):
            q = p.copy()
            q[-1] += laps * L
            np.testing.assert_allclose(curve.to_operational(q), curve.to_operational(p),
                                       atol=1e-13)
            np.testing.assert_allclose(curve.jacobian(q), curve.jacobian(p), atol=1e-9)
            np.testing.assert_allclose(curve.drift(q, pd), curve.drift(p, pd), atol=1e-7)


def test_position_tangent_curvature_and_frame_are_continuous_across_the_seam(closed):
    curve, x_noise = closed
    x = np.full(curve.dim - 1, 0.5 * x_noise)
    pd = np.linspace(0.4, 1.3, curve.dim)
    before, at_0, after, before_L, at_L, after_L = _seam_points(curve, x)
    y = [curve.to_operational(p) for p in (before, at_0, after, before_L, at_L, after_L)]
    np.testing.assert_allclose(y[1], y[4], atol=1e-14)  # y(x, 0) == y(x, L)
    # y(p) is continuous: moving 3e-7 m along s moves y by about that much, not more.
    for a, b in ((before_L, at_L), (at_L, after_L), (before, at_0), (at_0, after)):
        gap = np.linalg.norm(curve.to_operational(b) - curve.to_operational(a))
        assert gap < 1.1 * (b[-1] - a[-1]) * (1 + curve.max_curvature * x_noise)
    L, d = curve.length, 1e-10
    for s_a, s_b in ((L - d, d), (-d, L + d), (0.0, L), (-d, d), (L - d, L + d)):
        a, b = np.append(x, s_a), np.append(x, s_b)
        # J1 = [N, c' + N' x] (tangent and frame), and J1dot pd (curvature, c''', N'')
        np.testing.assert_allclose(curve.jacobian(a), curve.jacobian(b), atol=1e-8)
        np.testing.assert_allclose(curve.drift(a, pd), curve.drift(b, pd), atol=1e-6)
    # the same on the path: curvature c'' at unit speed
    rate = np.zeros(curve.dim)
    rate[-1] = 1.0
    kappa = [np.linalg.norm(curve.drift(curve.desired(s), rate))
             for s in (-1e-9, 0.0, 1e-9, curve.length - 1e-9, curve.length)]
    np.testing.assert_allclose(kappa, kappa[1], rtol=1e-6)


def test_jacobian_matches_finite_differences_across_the_seam(closed):
    curve, x_noise = closed
    rng = np.random.default_rng(11)
    for _ in range(3):
        x = rng.uniform(-x_noise, x_noise, curve.dim - 1)
        for p in _seam_points(curve, x):  # the stencil (eps = 1e-6) straddles the seam
            numeric = numerical_jacobian(curve.to_operational, p, eps=1e-6,
                                         difference=lambda a, b: difference(curve.space, a, b))
            assert_close(curve.jacobian(p), numeric, rtol=1e-6, atol=1e-8,
                         what=f"J1 at s = {p[-1]:.3g}")


def test_drift_matches_finite_differences_across_the_seam(closed):
    curve, x_noise = closed
    rng = np.random.default_rng(12)
    eps = 1e-6
    for _ in range(3):
        x = rng.uniform(-x_noise, x_noise, curve.dim - 1)
        pd = rng.normal(size=curve.dim)
        for p in _seam_points(curve, x):
            numeric = (curve.jacobian(p + eps * pd) - curve.jacobian(p - eps * pd)) @ pd / (2 * eps)
            assert_close(curve.drift(p, pd), numeric, rtol=1e-5, atol=1e-7,
                         what=f"J1dot pdot at s = {p[-1]:.3g}")


# ------------------------------------------------------------- the 3-D frame
def test_3d_frame_is_periodic_orthonormal_and_twists_at_a_constant_rate():
    curve = FrenetCurve(TREFOIL_3D, closed=True)
    L = curve.length
    rate = -curve.closing_angle / L  # n1' . n2: the closing twist, spread evenly
    assert abs(curve.closing_angle) > 1.0  # a trefoil's frame does not close by itself
    np.testing.assert_allclose(_normals(curve, L), _normals(curve, 0.0), atol=1e-12)
    previous = None
    h = 1e-6
    for s in np.linspace(-0.2 * L, 1.2 * L, 3001):
        N, t = _normals(curve, s), _tangent(curve, s)
        frame = np.column_stack([N, t])
        np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-8)
        assert np.linalg.det(frame) > 0.999
        dn1 = (_normals(curve, s + h)[:, 0] - _normals(curve, s - h)[:, 0]) / (2 * h)
        assert dn1 @ N[:, 1] == pytest.approx(rate, abs=1e-6)
        if previous is not None:  # no flips, across the seam too
            assert np.max(np.abs(N - previous)) < 0.05
        previous = N


def test_closing_angle_is_the_holonomy_of_the_rotation_minimising_frame():
    """An independent transport on a fine sampling of the curve turns by closing_angle."""
    curve = FrenetCurve(TREFOIL_3D, closed=True)
    s = np.linspace(0.0, curve.length, 20001)
    points = np.array([curve.path_point(v) for v in s])
    tangents = np.array([_tangent(curve, v) for v in s])
    n1, n2 = _normals(curve, 0.0).T
    n_end = double_reflection(points, tangents, n1)[-1]
    holonomy = np.arctan2(n_end @ n2, n_end @ n1)
    assert holonomy == pytest.approx(curve.closing_angle, abs=1e-6)


def test_planar_loop_in_space_keeps_its_plane_normal_and_needs_no_twist():
    rotation = np.linalg.qr(np.array([[1.0, 0.2, 0.3], [-0.4, 1.0, 0.1], [0.2, -0.3, 1.0]]))[0]
    waypoints = np.column_stack([LOOP_2D, np.zeros(len(LOOP_2D))]) @ rotation.T
    curve = FrenetCurve(waypoints, closed=True, normal=rotation[:, 2])
    assert abs(curve.closing_angle) < 1e-9
    for s in np.linspace(0.0, curve.length, 200):
        np.testing.assert_allclose(_normals(curve, s)[:, 0], rotation[:, 2], atol=1e-8)
    assert FrenetCurve(LOOP_2D, closed=True).closing_angle == 0.0  # 2-D: nothing to close


# ---------------------------------------------------------------- branches of s
def test_start_point_gives_s_zero_without_a_hint(closed):
    curve, x_noise = closed
    L = curve.length
    one_lap = np.append(np.zeros(curve.dim - 1), L)
    for x in (0.0, 0.5 * x_noise, -0.5 * x_noise):
        p0 = curve.desired(0.0)
        p0[0] = x
        for y in (curve.to_operational(p0), curve.to_operational(p0 + one_lap)):
            p = curve.to_path(y)
            assert p[-1] == pytest.approx(0.0, abs=1e-12), f"start point gave s = {p[-1]} of {L}"
            np.testing.assert_allclose(p, p0, atol=1e-12)
    # Without a hint s is in [0, L): just behind the start is near L ...
    behind = curve.to_operational(curve.desired(-1e-3))
    assert curve.to_path(behind)[-1] == pytest.approx(L - 1e-3, abs=1e-12)
    # ... and with a hint at the start, just below 0.
    assert curve.to_path(behind, s_hint=0.0)[-1] == pytest.approx(-1e-3, abs=1e-12)


def test_hint_near_the_end_of_a_lap_keeps_s_near_L(closed):
    curve, x_noise = closed
    L = curve.length
    x = np.full(curve.dim - 1, 0.3 * x_noise)
    for hint in (L - 5e-3, L, L + 1e-3):
        for s in (L - 2e-3, L, L + 3e-3):
            p = curve.to_path(curve.to_operational(np.append(x, s)), s_hint=hint)
            np.testing.assert_allclose(p, np.append(x, s), atol=1e-12)
    # on later laps too: the hint's lap is kept
    p = curve.to_path(curve.to_operational(np.append(x, 0.1 * L)), s_hint=2.1 * L)
    assert p[-1] == pytest.approx(2.1 * L, abs=1e-12)


def test_round_trip_at_random_points(closed):
    curve, x_noise = closed
    rng = np.random.default_rng(5)
    L = curve.length
    for _ in range(200):
        p = np.append(rng.uniform(-x_noise, x_noise, curve.dim - 1), rng.uniform(-0.5 * L, 2.5 * L))
        y = curve.to_operational(p)
        hint = p[-1] + rng.uniform(-1e-2, 1e-2) * L
        np.testing.assert_allclose(curve.to_path(y, s_hint=hint), p, atol=1e-10)
        np.testing.assert_allclose(curve.to_operational(curve.to_path(y, hint)), y, atol=1e-12)


def test_round_trip_without_a_hint_gives_s_in_the_first_lap():
    curve = FrenetCurve(LOOP_2D, closed=True)  # no self-approach: the nearest point is unique
    rng = np.random.default_rng(6)
    L = curve.length
    for _ in range(100):
        p = np.array([rng.uniform(-0.02, 0.02), rng.uniform(-2 * L, 3 * L)])
        expected = np.array([p[0], p[1] % L])
        np.testing.assert_allclose(curve.to_path(curve.to_operational(p)), expected, atol=1e-10)


def test_s_is_continuous_over_several_laps(closed):
    curve, x_noise = closed
    L = curve.length
    rng = np.random.default_rng(8)
    s_values = np.linspace(-0.1 * L, 2.6 * L, 3001)
    s_hint = s_values[0]
    recovered = []
    for s in s_values:
        x = rng.uniform(-0.3, 0.3, curve.dim - 1) * x_noise
        p = curve.to_path(curve.to_operational(np.append(x, s)), s_hint)
        recovered.append(p[-1])
        s_hint = p[-1]
    np.testing.assert_allclose(recovered, s_values, rtol=0, atol=1e-9)


def test_lemniscate_crossing_stays_on_the_hint_branch():
    curve = FrenetCurve(LEMNISCATE_2D, closed=True)
    L = curve.length
    crossing = np.array([0.45, 0.0])
    x1, s1 = curve.to_path(crossing)  # no hint: the smaller of the two branches
    assert abs(x1) < 1e-12
    assert s1 == pytest.approx(0.25 * L, abs=1e-9)
    x2, s2 = curve.to_path(crossing, s_hint=0.7 * L)
    assert abs(x2) < 1e-12
    assert s2 == pytest.approx(0.75 * L, abs=1e-9)
    # Exactly at the crossing, and through it with offsets, s keeps the hint's branch.
    for s_branch in (s1, s2):
        for delta in (-1e-3, 1e-3):
            assert curve.to_path(crossing, s_hint=s_branch + delta)[-1] == pytest.approx(s_branch)
        s_hint = s_branch - 0.05
        for s in np.linspace(s_branch - 0.05, s_branch + 0.05, 201):
            for x in (-0.004, 0.0, 0.004):
                p = curve.to_path(curve.to_operational(np.array([x, s])), s_hint)
                np.testing.assert_allclose(p, [x, s], atol=1e-10)
            s_hint = s


# ---------------------------------------------- open curves that return to the start
def test_open_curve_back_at_its_start_gives_the_smallest_s_without_a_hint():
    waypoints = np.vstack([LOOP_2D, LOOP_2D[:1]])  # open: ends where it starts, with a kink
    curve = FrenetCurve(waypoints)
    L = curve.length
    assert not curve.closed
    np.testing.assert_allclose(curve.path_point(L), curve.path_point(0.0), atol=1e-12)
    np.testing.assert_allclose(curve.to_path(waypoints[0]), [0.0, 0.0], atol=1e-12)
    p = curve.to_path(waypoints[0], s_hint=L - 0.01)  # with a hint near the end: s = L
    np.testing.assert_allclose(p, [0.0, L], atol=1e-12)
    # The lemniscate's crossing, open: also the smaller s without a hint.
    open_eight = FrenetCurve(np.vstack([LEMNISCATE_2D, LEMNISCATE_2D[:1]]))
    s_small = open_eight.to_path([0.45, 0.0])[-1]
    s_large = open_eight.to_path([0.45, 0.0], s_hint=0.7 * open_eight.length)[-1]
    assert s_small < 0.5 * open_eight.length < s_large


# ------------------------------------------------------------------- definitions
@pytest.mark.parametrize(
    ("waypoints", "kwargs", "match"),
    [
        ([[0.0, 0.0], [1.0, 0.0]], {}, "at least 3 distinct waypoints, got 2"),
        ([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]], {}, "at least 3 distinct waypoints, got 2"),
        ([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.0], [0.0, 0.0]], {},
         "consecutive waypoints 3 and 0 coincide"),
        ([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], {"extension": 0.1},
         "extension is only used by open curves"),
    ],
)
def test_bad_closed_definitions(waypoints, kwargs, match):
    with pytest.raises(PathDefinitionError, match=match):
        FrenetCurve(waypoints, closed=True, **kwargs)


def test_a_non_finite_hint_is_rejected_by_name():
    curve = FrenetCurve(LOOP_2D, closed=True)
    with pytest.raises(PathDomainError, match="s_hint must be finite, got inf"):
        curve.to_path(LOOP_2D[0], s_hint=np.inf)


def test_experiment_path_table_accepts_closed():
    coords = build_path({"type": "frenet", "waypoints": LOOP_2D.tolist(), "closed": True})
    assert isinstance(coords, FrenetCurve)
    assert coords.closed
    assert coords.length == FrenetCurve(LOOP_2D, closed=True).length
