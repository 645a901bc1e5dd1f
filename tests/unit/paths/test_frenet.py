"""Frenet-like curves: interpolation, arc length, the normal frames, branches, ends, bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import OperationalSpace, PathDefinitionError, PathDomainError, ShapeError
from pathtrack.paths import FrenetCurve
from pathtrack.paths import _arclength as arclength
from tests.unit.paths.cases import BEND_3D, HELIX_3D, S_CURVE_2D, SPIRAL_2D

CURVES = {
    "s-curve-2d": S_CURVE_2D,
    "spiral-2d": SPIRAL_2D,
    "helix-3d": HELIX_3D,
    "bend-3d": BEND_3D,
}


@pytest.fixture(params=list(CURVES), scope="module")
def curve(request):
    return FrenetCurve(CURVES[request.param])


def _tangent(curve, s):
    return curve.jacobian(curve.desired(s))[:, -1]  # c'(s) on the path (x = 0)


def _normals(curve, s):
    return curve.jacobian(curve.desired(s))[:, :-1]


def test_passes_through_the_waypoints(curve):
    assert curve.s_waypoints[0] == 0.0
    assert curve.s_waypoints[-1] == pytest.approx(curve.length, abs=1e-15)
    for s, w in zip(curve.s_waypoints, curve.waypoints, strict=True):
        np.testing.assert_allclose(curve.path_point(s), w, atol=1e-12)


def test_s_is_arc_length(curve):
    s = np.linspace(0.0, curve.length, 4001)
    speed = [np.linalg.norm(_tangent(curve, v)) for v in s]
    assert np.max(np.abs(np.array(speed) - 1.0)) < 1e-10
    # The length agrees with a fine polyline through the curve (error ~ kappa^2 h^2 L / 24).
    points = np.array([curve.path_point(v) for v in np.linspace(0.0, curve.length, 20001)])
    polyline = np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1))
    assert polyline == pytest.approx(curve.length, rel=1e-7)


def test_max_curvature_bounds_the_curvature(curve):
    # On the path at unit speed the drift is c''(s): its length is the curvature.
    rate = np.zeros(curve.dim)
    rate[-1] = 1.0
    kappa = [np.linalg.norm(curve.drift(curve.desired(s), rate))
             for s in np.linspace(0.0, curve.length, 4001)]
    assert max(kappa) == pytest.approx(curve.max_curvature, rel=1e-3)


def test_planar_normal_is_the_left_normal():
    curve = FrenetCurve(S_CURVE_2D)
    assert curve.space is OperationalSpace.PLANAR
    for s in np.linspace(0.0, curve.length, 50):
        t, n = _tangent(curve, s), _normals(curve, s)[:, 0]
        np.testing.assert_allclose(n, [-t[1], t[0]], atol=0)
    # Travelling along +x near the end, points above the curve have x > 0.
    s_hint = curve.length - 0.15
    assert curve.to_path([0.85, 0.02], s_hint)[0] > 0 > curve.to_path([0.85, -0.02], s_hint)[0]


def test_spatial_frame_is_rotation_minimising_and_orthonormal():
    for waypoints in (HELIX_3D, BEND_3D):
        curve = FrenetCurve(waypoints)
        previous = None
        h = 1e-6
        for s in np.linspace(-curve.extension + h, curve.length + curve.extension - h, 3001):
            N, t = _normals(curve, s), _tangent(curve, s)
            frame = np.column_stack([N, t])
            np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-8)
            assert np.linalg.det(frame) > 0.999
            # No twist about the tangent: n1' . n2 = 0.
            dn1 = (_normals(curve, s + h)[:, 0] - _normals(curve, s - h)[:, 0]) / (2 * h)
            assert abs(dn1 @ N[:, 1]) < 1e-6
            if previous is not None:  # no flips
                assert np.max(np.abs(N - previous)) < 0.05
            previous = N


def test_planar_curve_in_space_keeps_its_plane_normal_through_the_inflection():
    # The S-curve turns left, then right: the Frenet-Serret normal flips at the inflection;
    # a rotation-minimising frame started on the plane normal keeps it all along.
    rotation = np.linalg.qr(np.array([[1.0, 0.2, 0.3], [-0.4, 1.0, 0.1], [0.2, -0.3, 1.0]]))[0]
    waypoints = np.column_stack([S_CURVE_2D, np.zeros(len(S_CURVE_2D))]) @ rotation.T
    plane_normal = rotation[:, 2]
    curve = FrenetCurve(waypoints, normal=plane_normal)
    for s in np.linspace(0.0, curve.length, 500):
        np.testing.assert_allclose(_normals(curve, s)[:, 0], plane_normal, atol=1e-8)


def test_collinear_waypoints_give_a_straight_line_with_fixed_normals():
    direction = np.array([2.0, -1.0, 2.0]) / 3.0
    waypoints = [0.1 + u * direction for u in (0.0, 0.05, 0.3, 0.35, 0.6)]
    curve = FrenetCurve(waypoints, normal=[0.0, 0.0, 1.0])
    assert curve.length == pytest.approx(0.6, rel=1e-14)
    first = _normals(curve, 0.0)
    np.testing.assert_allclose(first[:, 0], [-4 / 3 / 5**0.5, 2 / 3 / 5**0.5, 5**0.5 / 3],
                               atol=1e-12)
    for s in np.linspace(0.0, 0.6, 40):
        np.testing.assert_allclose(curve.path_point(s), 0.1 + s * direction, atol=1e-12)
        np.testing.assert_allclose(_normals(curve, s), first, atol=1e-12)


def test_two_waypoints_give_the_straight_line():
    a, b = np.array([0.2, 0.3, 0.1]), np.array([0.5, -0.1, 0.4])
    curve = FrenetCurve([a, b])
    L = np.linalg.norm(b - a)
    assert curve.length == pytest.approx(L, rel=1e-14)
    for s in np.linspace(0.0, L, 7):
        np.testing.assert_allclose(curve.path_point(s), a + s * (b - a) / L, atol=1e-14)
        np.testing.assert_allclose(curve.drift(curve.desired(s), np.ones(3)), 0.0, atol=1e-10)


def test_continues_straight_beyond_the_ends_within_the_extension():
    curve = FrenetCurve(S_CURVE_2D)
    L = curve.length
    assert curve.s_domain == (pytest.approx(-0.1 * L), pytest.approx(1.1 * L))
    t0, tf = _tangent(curve, 0.0), _tangent(curve, L)
    np.testing.assert_allclose(curve.path_point(-0.05), curve.path_point(0.0) - 0.05 * t0,
                               atol=1e-15)
    np.testing.assert_allclose(curve.path_point(L + 0.05), curve.path_point(L) + 0.05 * tf,
                               atol=1e-15)
    y = curve.path_point(L) + 0.05 * tf + 0.003 * np.array([-tf[1], tf[0]])
    np.testing.assert_allclose(curve.to_path(y, s_hint=L), [0.003, L + 0.05], atol=1e-12)
    with pytest.raises(PathDomainError, match="outside the domain") as info:
        curve.to_path(curve.path_point(L) + 0.2 * tf, s_hint=L)
    assert info.value.s == pytest.approx(L + 0.2)
    with pytest.raises(PathDomainError, match="outside the domain"):
        curve.to_operational(np.array([0.0, -0.2 * L]))
    short = FrenetCurve(S_CURVE_2D, extension=0.0)
    with pytest.raises(PathDomainError, match="outside the domain"):
        short.to_path(curve.path_point(-0.01))


def test_derivatives_are_continuous_across_the_ends():
    curve = FrenetCurve(BEND_3D)
    pd = np.array([0.3, -0.2, 1.5])
    for s_end in (0.0, curve.length):
        before, after = np.array([0.02, -0.01, s_end - 1e-9]), np.array([0.02, -0.01, s_end + 1e-9])
        np.testing.assert_allclose(curve.jacobian(before), curve.jacobian(after), atol=1e-7)
        np.testing.assert_allclose(curve.drift(before, pd), curve.drift(after, pd), atol=1e-6)


def test_hint_keeps_the_branch_near_a_self_approach_in_2d():
    curve = FrenetCurve(SPIRAL_2D)  # the second turn passes ~0.04 m outside the first
    s_a = 0.3 * curve.length
    y = curve.to_operational(np.array([-0.03, s_a]))  # 0.03 m towards the outer turn
    np.testing.assert_allclose(curve.to_path(y, s_hint=s_a + 0.01), [-0.03, s_a], atol=1e-12)
    x_other, s_other = curve.to_path(y)  # without a hint the nearer, outer turn wins
    assert abs(x_other) < 0.03
    assert s_other > s_a + 0.3 * curve.length


def test_hint_keeps_the_branch_near_a_self_approach_in_3d():
    curve = FrenetCurve(HELIX_3D)  # turns 0.06 m apart along z
    s_a = 0.3 * curve.length
    assert _normals(curve, s_a)[2, 0] > 0.98  # n1 points up, towards the next turn
    y = curve.to_operational(np.array([0.04, 0.0, s_a]))
    np.testing.assert_allclose(curve.to_path(y, s_hint=s_a), [0.04, 0.0, s_a], atol=1e-12)
    assert curve.to_path(y)[2] > s_a + 0.3 * curve.length


def test_a_stale_hint_still_finds_the_nearby_point():
    curve = FrenetCurve(BEND_3D)
    p = np.array([0.01, 0.02, 0.8 * curve.length])
    np.testing.assert_allclose(curve.to_path(curve.to_operational(p), s_hint=0.0), p, atol=1e-12)


@pytest.mark.parametrize(
    ("waypoints", "kwargs", "error", "match"),
    [
        ([[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]], {}, ShapeError, r"\(K, 2\) or \(K, 3\)"),
        ([0.0, 1.0, 2.0], {}, ShapeError, r"\(K, 2\) or \(K, 3\)"),
        ([[0.0, 0.0]], {}, PathDefinitionError, "at least 2 waypoints, got 1"),
        ([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [2.0, 1.0]], {}, PathDefinitionError,
         "consecutive waypoints 1 and 2 coincide"),
        ([[0.0, 0.0], [np.nan, 0.0], [2.0, 1.0]], {}, PathDefinitionError,
         r"finite, got waypoint 1"),
        ([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]], {}, PathDefinitionError, "double back"),
        ([[0.0, 0.0], [1.0, 0.0]], {"normal": [0.0, 1.0]}, PathDefinitionError, "only used by 3-D"),
        ([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], {"normal": [1.0, 0.0, 0.0]}, PathDefinitionError,
         "must not be parallel"),
        ([[0.0, 0.0], [1.0, 0.0]], {"extension": -1.0}, PathDefinitionError, "extension must be"),
    ],
)
def test_bad_definitions(waypoints, kwargs, error, match):
    with pytest.raises(error, match=match):
        FrenetCurve(waypoints, **kwargs)


def test_curves_that_cannot_reach_arc_length_accuracy_are_rejected(monkeypatch):
    FrenetCurve(S_CURVE_2D)  # reaches ~1e-12 ...
    monkeypatch.setattr(arclength, "SPEED_LIMIT", 1e-30)  # ... but not an impossible target
    with pytest.raises(PathDefinitionError, match=r"cannot parameterise the curve by arc length"):
        FrenetCurve(S_CURVE_2D)


def test_bad_call_shapes_and_read_only_storage():
    curve = FrenetCurve(BEND_3D)
    with pytest.raises(ShapeError, match=r"path coordinates p must have shape \(3,\)"):
        curve.to_operational(np.zeros(2))
    with pytest.raises(ShapeError, match=r"operational point y must have shape \(3,\)"):
        curve.to_path(np.zeros(2))
    with pytest.raises(ShapeError, match="path velocity pd must be finite"):
        curve.drift(curve.desired(0.1), [0.0, np.inf, 0.0])
    for array in (curve.waypoints, curve.s_waypoints, curve.x_desired):
        assert not array.flags.writeable
