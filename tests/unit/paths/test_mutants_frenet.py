"""FrenetCurve: the cases mutation testing found untested (issue 15).

The no-hint search over the whole curve (which samples are candidates, how far it
reaches, ties, failed projections), the straight extensions in 2-D, and curves of
a size far from 1 m.
"""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import PathDomainError
from pathtrack.paths import FrenetCurve
from pathtrack.paths import frenet as frenet_module
from tests.unit.paths.cases import BEND_3D, LOOP_2D, S_CURVE_2D


# ------------------------------------------------------------ the no-hint search
def test_a_long_line_projects_points_metres_away():
    # 100 m line, 8 samples 12.5 m apart: the nearest sample is 12 m away, and the
    # search must reach (12 + 12.5)^2 m^2 in squared distance (not 2 (12 + 12.5)).
    line = FrenetCurve([[0.0, 0.0], [100.0, 0.0]])
    np.testing.assert_allclose(line.to_path([50.0, 12.0]), [12.0, 50.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(line.to_path([56.25, -5.0]), [-5.0, 56.25], rtol=0, atol=1e-12)


def test_closed_curve_without_a_hint_finds_every_point_of_the_lap():
    # Every node of the lap must be searched, the last ones before the seam included.
    curve = FrenetCurve(LOOP_2D, closed=True)
    L = curve.length
    for s in np.linspace(0.0, L, 601)[:-1]:
        for x in (-0.01, 0.015):
            p = curve.to_path(curve.to_operational(np.array([x, s])))
            np.testing.assert_allclose(p, [x, s], rtol=0, atol=1e-10)


def _end_at_start(delta):
    """An open 100x LOOP_2D that ends ``delta`` m from its start, across its first tangent."""
    W = 100.0 * np.vstack([LOOP_2D, LOOP_2D[:1]])
    first = FrenetCurve(W)
    W[-1] = W[0] + delta * first.jacobian(first.desired(0.0))[:, 0]  # along the left normal
    return FrenetCurve(W), W[-1]


def test_branches_within_1e_9_of_the_curve_size_tie_and_the_smaller_s_wins():
    # The curve's size (L + max |w|) is 184 m: branches within 1.8e-7 m of equally near tie.
    curve, end = _end_at_start(2e-8)
    assert curve._scale == pytest.approx(184.19, abs=0.01)
    x, s = curve.to_path(end)  # 0 m from s = L, 2e-8 m from s = 0: a tie -> s = 0
    assert abs(s) < 1e-9
    assert x == pytest.approx(2e-8, rel=1e-4)  # measured 1.99999993e-8
    curve, end = _end_at_start(1e-6)  # 1e-6 m apart: no tie, the nearer branch (s = L) wins
    np.testing.assert_allclose(curve.to_path(end), [0.0, curve.length], rtol=0, atol=1e-9)


def test_a_branch_whose_projection_fails_is_skipped():
    # The open loop back at its start: two branches hold y, s = 0 and s = L.
    W = np.vstack([LOOP_2D, LOOP_2D[:1]])
    curve = FrenetCurve(W)
    project = curve._project
    calls = []

    def first_fails(y, y_list, j):
        calls.append(j)
        if len(calls) == 1:
            raise PathDomainError("injected failure", s=0.0)
        return project(y, y_list, j)

    curve._project = first_fails
    np.testing.assert_allclose(curve.to_path(W[0]), [0.0, curve.length], rtol=0, atol=1e-12)
    assert len(calls) == 2


def test_the_projection_error_is_raised_when_no_branch_projects(monkeypatch):
    curve = FrenetCurve(S_CURVE_2D)
    monkeypatch.setattr(frenet_module, "_MAX_NEWTON", 0)  # every projection fails
    with pytest.raises(PathDomainError, match="cannot project y = .* onto the curve"):
        curve.to_path([0.5, 0.01])


# ---------------------------------------------------------------- the extensions
@pytest.mark.parametrize("waypoints", [S_CURVE_2D, BEND_3D], ids=["2d", "3d"])
def test_beyond_the_ends_the_drift_is_zero_and_the_jacobian_constant(waypoints):
    curve = FrenetCurve(waypoints)
    L, ext = curve.length, curve.extension
    x = np.full(curve.dim - 1, 0.01)
    pd = np.append(np.full(curve.dim - 1, 0.3), 1.2)
    for s_end, beyond in ((0.0, -0.5 * ext), (L, L + 0.5 * ext)):
        p = np.append(x, beyond)
        np.testing.assert_array_equal(curve.drift(p, pd), np.zeros(curve.dim))
        np.testing.assert_allclose(curve.jacobian(p), curve.jacobian(np.append(x, s_end)),
                                   rtol=0, atol=1e-12)


# ------------------------------------------------------------------ stale hints
def test_a_hint_beyond_the_last_sample_walks_back_to_the_point():
    curve = FrenetCurve(S_CURVE_2D)
    L = curve.length
    p = np.array([0.004, 0.9 * L])
    for hint in (L + curve.extension, 3.0 * L, 1e6):
        np.testing.assert_allclose(curve.to_path(curve.to_operational(p), s_hint=hint), p,
                                   rtol=0, atol=1e-12)


def test_a_point_before_the_start_extension_is_outside_the_domain_even_with_a_far_hint():
    # The downhill walk from the hint must go on to the very first sample (s = -extension):
    # the foot point is further back, so s is outside the domain, not clamped to it.
    curve = FrenetCurve(S_CURVE_2D)
    ext = curve.extension
    t0 = curve.jacobian(curve.desired(0.0))[:, 1]
    y = curve.path_point(0.0) - 1.5 * ext * t0
    for hint in np.linspace(0.0, 0.6 * curve.length, 41):  # walks of every length mod 12
        with pytest.raises(PathDomainError, match="outside the domain") as info:
            curve.to_path(y, s_hint=hint)
        assert info.value.s == pytest.approx(-1.5 * ext, rel=1e-9)
