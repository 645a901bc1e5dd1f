"""Arc-length fit and piecewise polynomials: the cases mutation testing found untested (issue 15).

The refinement loop of ``fit_arc_length`` (its rounding floor, its node cap, the
final accuracy check and its message), the first nodes and the speed check of
``_arclength``, and the extrapolation of ``PiecewisePolynomial`` below its first
break, and the size check of a straight line's point kernel.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import make_interp_spline

from pathtrack import PathDefinitionError
from pathtrack.dynamics import PathDynamics
from pathtrack.paths import FrenetCurve, StraightLine
from pathtrack.paths import _arclength as arclength
from pathtrack.paths._piecewise import PiecewisePolynomial
from tests.unit.paths.cases import S_CURVE_2D

_EPS = np.finfo(float).eps


def _spline(W):
    """The open quintic interpolant of ``fit_arc_length`` (natural ends), over chord length."""
    W = np.asarray(W, dtype=float)
    u_knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1))])
    natural = [(2, np.zeros(W.shape[1])), (3, np.zeros(W.shape[1]))]
    return make_interp_spline(u_knots, W, k=5, bc_type=(natural, natural)), u_knots


# ------------------------------------------------------------ nodes and defaults
def test_collinear_waypoints_give_8_pieces_per_interval_and_an_open_curve_by_default():
    # Guards the start of 8 pieces per waypoint interval (linspace's count) and the
    # default closed=False. On collinear waypoints the spline is the line itself
    # (x(u) = u meets every condition), unit speed: no piece is refined, s = u.
    fit = arclength.fit_arc_length(np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]]))
    expected = np.concatenate([np.arange(8) / 8, 1.0 + np.arange(9) / 4])  # 8 + 8 pieces
    assert fit.s_nodes.shape == (17,)
    np.testing.assert_allclose(fit.s_nodes, expected, rtol=0, atol=1e-14)
    np.testing.assert_allclose(fit.s_waypoints, [0.0, 1.0, 3.0], rtol=0, atol=1e-14)
    assert fit.coefficients.shape == (16, 8, 2)


def test_speed_error_is_checked_inside_the_piece():
    # Guards the check points 0.25 h, 0.5 h, 0.75 h. One piece of width 2 with
    # c(s) = s + a s^2: |c'| - 1 = 2 a s, largest inside at s = 0.75 * 2 = 1.5,
    # i.e. 3 a (a point at 1.25 h = 2.5 m, outside the piece, would give 5 a).
    a = 1e-3
    coef = np.zeros((1, 8, 1))
    coef[0, 1, 0], coef[0, 2, 0] = 1.0, a
    err = arclength._speed_error(coef, np.array([2.0]))
    assert err[0] == pytest.approx(3.0 * a, rel=1e-12)
    # and in 2-D the speed is the norm: c(s) = (s, b s^2 / 2), |c'| = sqrt(1 + b^2 s^2)
    b = 0.1
    coef = np.zeros((1, 8, 2))
    coef[0, 1, 0], coef[0, 2, 1] = 1.0, b / 2
    err = arclength._speed_error(coef, np.array([2.0]))
    assert err[0] == pytest.approx(np.sqrt(1.0 + (b * 1.5) ** 2) - 1.0, rel=1e-12)


def test_a_cusp_is_reported_where_the_spline_stops():
    # Guards the chord parameter in the cusp message: it names the slowest interval,
    # not the first one. Waypoints 0 -> 1 -> 0 m: the spline is symmetric about u = 1,
    # where it stops and turns back; the slow interval lies next to u = 1.
    with pytest.raises(PathDefinitionError, match="nearly stops") as info:
        FrenetCurve([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    found = re.search(r"at chord parameter ([0-9.e+-]+) m: the waypoints double back on "
                      r"themselves$", str(info.value))
    assert found is not None, str(info.value)
    assert abs(float(found.group(1)) - 1.0) < 0.02


# ------------------------------------------------------------ refinement stops
def _threshold(fit, W):
    """The refinement rule: a piece is good when its error is below max(SPEED_TOL, floor)."""
    h = np.diff(fit.s_nodes)
    scale = float(np.max(np.abs(W))) + float(np.sum(np.linalg.norm(np.diff(W, axis=0), axis=1)))
    return arclength._speed_error(fit.coefficients, h), np.maximum(
        arclength.SPEED_TOL, 16 * _EPS * scale / h)


def test_refinement_stops_at_the_rounding_floor_scaled_by_size_and_length():
    # Guards the rounding floor 16 eps (max|W| + L) / h of the refinement rule: the
    # S curve ends with pieces above SPEED_TOL = 1e-12 but within the floor (so the
    # floor stopped the halving), after 4 rounds: 57 -> 113 -> 190 -> 260 nodes. A
    # smaller scale (max|W| - L, max|W| + first chord, max|W| + all but the last
    # chord, or eps / scale) would keep halving those pieces.
    W = np.array(S_CURVE_2D)
    fit = arclength.fit_arc_length(W)
    err, limit = _threshold(fit, W)
    assert np.all(err <= limit)
    assert np.any(err > arclength.SPEED_TOL)
    assert len(fit.s_nodes) == 260
    # 100 m from the origin the floor (max|W| ~ 100 m) is higher: fewer pieces are halved.
    W = W + [100.0, 0.0]
    fit = arclength.fit_arc_length(W)
    err, limit = _threshold(fit, W)
    assert np.all(err <= limit)
    assert len(fit.s_nodes) == 164


def test_refinement_stops_before_passing_the_node_cap(monkeypatch):
    # Guards the cap rule len(u) + halved > _MAX_NODES (stop before halving). The S
    # curve has 190 nodes before its last round, which halves 70 pieces (260 nodes).
    W = np.array(S_CURVE_2D)
    monkeypatch.setattr(arclength, "_MAX_NODES", 259)  # 190 + 70 > 259: stop at 190
    fit = arclength.fit_arc_length(W)
    assert len(fit.s_nodes) == 190  # its error (~3e-10) is still below SPEED_LIMIT
    monkeypatch.setattr(arclength, "_MAX_NODES", 260)  # 190 + 70 = 260 is allowed
    fit = arclength.fit_arc_length(W)
    assert len(fit.s_nodes) == 260


def test_the_accuracy_check_names_the_worst_node(monkeypatch):
    # Guards the final check on the worst piece (not the first) and its message: s at
    # that node and the radius 1 / |c''(s)| there. With a single round the 100x S curve
    # (radius ~ metres) keeps errors up to ~5e-6 > SPEED_LIMIT in its turns while its
    # first piece is within 1e-10. The expected numbers come from the spline directly:
    # s by quadrature of |c_u|, curvature |c_u x c_uu| / |c_u|^3.
    monkeypatch.setattr(arclength, "_MAX_ROUNDS", 1)
    W = 100.0 * np.array(S_CURVE_2D)
    with pytest.raises(PathDefinitionError) as info:
        FrenetCurve(W)
    message = str(info.value)
    found = re.fullmatch(
        r"cannot parameterise the curve by arc length \(\| \|dc/ds\| - 1 \| = (\S+) > 1e-09\) "
        r"near s = (\S+) m, where it turns with radius (\S+) m: the waypoints nearly double "
        r"back; space them more evenly", message)
    assert found is not None, message
    assert float(found.group(1)) > 1e-9
    spline, u_knots = _spline(W)
    u_nodes = arclength._nodes(u_knots, np.full(len(W) - 1, 8))  # the first round's nodes

    def speed(u):
        return float(np.linalg.norm(spline(u, 1)))

    matches = []
    for u in u_nodes:
        s = quad(speed, 0.0, u, limit=200, epsabs=1e-12)[0]
        if f"{s:.4g}" == found.group(2):
            cu, cuu = spline(u, 1), spline(u, 2)
            kappa = abs(cu[0] * cuu[1] - cu[1] * cuu[0]) / np.linalg.norm(cu) ** 3
            matches.append(f"{1.0 / kappa:.2g}")
    assert matches == [found.group(3)]
    assert float(found.group(3)) > 1.0  # a radius above 1 m: kappa < 1


# ------------------------------------------------------------ PiecewisePolynomial
def test_piecewise_polynomial_extrapolates_its_first_piece_below_the_first_break():
    # Guards the clamp of the piece index to 0 for s < breaks[0] (and to the last piece
    # beyond the last break). Pieces: p0(s) = 1 + 2 s on [0, 1], p1 = 3 + 5 (s - 1) + (s - 1)^2
    # on [1, 2], p2 = 9 - (s - 2) on [2, 3].
    coef = np.zeros((3, 3, 1))
    coef[0, :, 0] = [1.0, 2.0, 0.0]
    coef[1, :, 0] = [3.0, 5.0, 1.0]
    coef[2, :, 0] = [9.0, -1.0, 0.0]
    pp = PiecewisePolynomial(np.array([0.0, 1.0, 2.0, 3.0]), coef, max_derivative=2)
    np.testing.assert_array_equal(pp.evaluate(-0.5, 2), [[0.0], [2.0], [0.0]])  # p0
    np.testing.assert_array_equal(pp.evaluate(0.0, 1), [[1.0], [2.0]])
    np.testing.assert_array_equal(pp.evaluate(1.5, 2), [[5.75], [6.0], [2.0]])  # p1
    np.testing.assert_array_equal(pp.evaluate(4.0, 1), [[7.0], [-1.0]])  # p2


# ------------------------------------------------------------ StraightLine kernel
def test_a_line_rejects_a_tool_point_of_another_size(planar2):
    # Guards the strict zip of y with the line's start in StraightLine._path_floats: a
    # tool point handed to joint_derivatives must have the line's 2 entries; a third
    # one is an error, not dropped (the result of the right point would come back).
    q = np.array([0.4, 1.1])
    y, J2 = planar2.tool_point_and_jacobian(q, StraightLine([0.0, 0.0], [1.0, 0.0]).space)
    line = StraightLine(y - [0.1, 0.05], y + [0.2, 0.1])  # through the tool point
    dyn = PathDynamics(planar2, line)
    s = float(line.to_path(y)[-1])
    assert s == pytest.approx(np.hypot(0.1, 0.05), rel=1e-12)
    dq, _ = dyn.joint_derivatives(q, s, tool=(y, J2))
    np.testing.assert_allclose(dq, np.linalg.solve(J2, line.tangent), rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match=r"^zip\(\) argument 2 is shorter than argument 1$"):
        dyn.joint_derivatives(q, s, tool=(np.append(y, 0.0), J2))
