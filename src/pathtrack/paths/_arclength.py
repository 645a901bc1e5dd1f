"""Arc-length re-parameterisation of a quintic interpolating spline (for FrenetCurve).

The waypoints are interpolated over chord length ``u`` by a quintic spline with
zero second and third derivatives at both ends (so the curve joins straight
extensions C^3-smoothly), or, for a closed curve, by a periodic quintic spline
through the waypoints and back to the first one (C^4 across the seam). The arc
length ``s(u)`` comes from Gauss-Legendre quadrature and the derivatives of
``u(s)`` from ``du/ds = 1 / g``, ``g = |c_u|``:

.. math::
    u' = 1/g, \\quad u'' = -g_u / g^3, \\quad u''' = -g_{uu} / g^4 + 3 g_u^2 / g^5,

then ``c', c'', c'''`` in ``s`` by the chain rule, at nodes uniform in ``u``. A
septic Hermite interpolant in ``s`` through those values and derivatives is C^3
and unit-speed to :data:`SPEED_TOL`; pieces are halved where it is not.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pathtrack.arrays import FloatArray
from pathtrack.exceptions import PathDefinitionError
from pathtrack.paths._piecewise import hermite_coefficients

#: Target max ``| |c'(s)| - 1 |`` of the Hermite curve, checked inside every piece
#: (pieces narrower than ~1e-4 of the curve's size reach only their rounding level).
SPEED_TOL = 1e-12
#: Curves that cannot reach this after refinement are rejected.
SPEED_LIMIT = 1e-9
_START_PIECES = 8  # Hermite pieces per waypoint interval before refinement
_MAX_ROUNDS = 30  # rounds of halving the pieces that miss SPEED_TOL
_MAX_NODES = 100_000
_ROUNDING = 16 * np.finfo(float).eps
_GAUSS = np.polynomial.legendre.leggauss(8)
_MIN_SPEED = 1e-3  # |dc/du| below this (chord-length parameter) is a cusp


class ArcLengthFit(NamedTuple):
    """An arc-length curve through waypoints, as septic Hermite pieces.

    Attributes:
        s_nodes: Piece boundaries in arc length, shape ``(M,)``, in [m].
        derivatives: ``c, c', c'', c'''`` at the nodes, shape ``(4, M, d)``.
        coefficients: Coefficients of ``(s - s_i)^k``, shape ``(M - 1, 8, d)``.
        s_waypoints: Arc length at each waypoint, shape ``(K,)``, in [m].
    """

    s_nodes: FloatArray
    derivatives: FloatArray
    coefficients: FloatArray
    s_waypoints: FloatArray


def fit_arc_length(waypoints: FloatArray, closed: bool = False) -> ArcLengthFit:
    """Return the arc-length curve through ``waypoints`` (shape ``(K, d)``, already checked).

    Pieces whose speed misses :data:`SPEED_TOL` are halved (in ``u``) until
    they meet it.

    With ``closed``, the curve runs on from the last waypoint back to the first
    (which must not be repeated) as a periodic spline: the last node is the
    first one again, ``s_nodes[-1]`` is the loop length, and the derivatives at
    the last node are set equal to those at the first, so the Hermite pieces
    join exactly across the seam. ``s_waypoints`` keeps shape ``(K,)``.

    Raises:
        PathDefinitionError: If the spline nearly stops (a cusp: the waypoints
            double back on themselves) or turns too sharply to re-parameterise.
    """
    if closed:  # interpolate the loop back to the first waypoint
        waypoints = np.concatenate([waypoints, waypoints[:1]])
    K, d = waypoints.shape
    chords = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    u_knots = np.concatenate([[0.0], np.cumsum(chords)])
    natural = [(2, np.zeros(d)), (3, np.zeros(d))]
    # imported here: scipy.interpolate costs ~0.35 s, more than the rest of `import pathtrack`
    from scipy.interpolate import make_interp_spline

    bc_type = "periodic" if closed else (natural, natural)
    spline = make_interp_spline(u_knots, waypoints, k=5, bc_type=bc_type)
    u = _nodes(u_knots, np.full(K - 1, _START_PIECES))
    scale = float(np.max(np.abs(waypoints))) + u_knots[-1]
    for _ in range(_MAX_ROUNDS):
        h = _arc_lengths(spline, u)  # (M-1,), not diff(s_nodes): exact to 1e-16 relative
        s_nodes = np.concatenate([[0.0], np.cumsum(h)])
        derivs = _arc_length_derivatives(spline, u)  # (4, M, d)
        if closed:  # equal up to rounding already: make the seam exact
            derivs[:, -1] = derivs[:, 0]
        coef = hermite_coefficients(h, derivs[:, :-1], derivs[:, 1:])  # (M-1, 8, d)
        err = _speed_error(coef, h)
        # Below ~eps |c| / h the error is rounding in the end values: halving cannot help.
        bad = err > np.maximum(SPEED_TOL, _ROUNDING * scale / h)
        if not bad.any() or len(u) + np.count_nonzero(bad) > _MAX_NODES:
            break
        u = np.sort(np.concatenate([u, 0.5 * (u[:-1] + u[1:])[bad]]))  # halve those pieces
    worst = int(np.argmax(err))
    if err[worst] > SPEED_LIMIT:
        kappa = float(np.linalg.norm(derivs[2, worst]))
        raise PathDefinitionError(
            f"cannot parameterise the curve by arc length (| |dc/ds| - 1 | = {err[worst]:.2g} "
            f"> {SPEED_LIMIT:g}) near s = {s_nodes[worst]:.4g} m, where it turns with radius "
            f"{1.0 / max(kappa, 1e-300):.2g} m: the waypoints nearly double back; space them "
            "more evenly"
        )
    s_waypoints = s_nodes[np.searchsorted(u, u_knots)]
    if closed:
        s_waypoints = s_waypoints[:-1]  # the return to the first waypoint is s = L
    return ArcLengthFit(s_nodes, derivs, coef, s_waypoints)


def _arc_length_derivatives(spline, u: FloatArray) -> FloatArray:
    """Return ``c, dc/ds, d2c/ds2, d3c/ds3`` at the chord parameters ``u``, shape ``(4, M, d)``."""
    cu, cuu, cuuu = (spline(u, k) for k in (1, 2, 3))
    g = np.linalg.norm(cu, axis=1)
    gu = np.sum(cu * cuu, axis=1) / g
    guu = (np.sum(cuu * cuu, axis=1) + np.sum(cu * cuuu, axis=1) - gu * gu) / g
    u1 = 1.0 / g
    u2 = -gu * u1**3
    u3 = -guu * u1**4 + 3.0 * gu * gu * u1**5
    u1, u2, u3 = u1[:, None], u2[:, None], u3[:, None]
    return np.stack(
        [spline(u), cu * u1, cuu * u1**2 + cu * u2, cuuu * u1**3 + 3.0 * cuu * u1 * u2 + cu * u3]
    )


def _nodes(u_knots: FloatArray, pieces: np.ndarray) -> FloatArray:
    bounds = zip(u_knots[:-1], u_knots[1:], pieces, strict=True)
    parts = [np.linspace(a, b, n, endpoint=False) for a, b, n in bounds]
    return np.concatenate(parts + [u_knots[-1:]])


def _arc_lengths(spline, u: FloatArray) -> FloatArray:
    """Return the arc length between consecutive chord parameters ``u``, shape ``(M - 1,)``.

    Gauss-Legendre quadrature of ``|dc/du|`` on each interval.
    """
    xg, wg = _GAUSS
    mid, half = 0.5 * (u[1:] + u[:-1]), 0.5 * np.diff(u)
    pts = mid[:, None] + half[:, None] * xg  # (M-1, G)
    speed = np.linalg.norm(spline(pts.ravel(), 1), axis=1).reshape(pts.shape)
    if speed.min() < _MIN_SPEED:
        k = int(np.argmin(speed.min(axis=1)))
        raise PathDefinitionError(
            f"the interpolating curve nearly stops (|dc/du| = {speed.min():.2g}) at chord "
            f"parameter {mid[k]:.4g} m: the waypoints double back on themselves"
        )
    return half * (speed @ wg)


def _speed_error(coef: FloatArray, h: FloatArray) -> FloatArray:
    """Return max | |c'| - 1 | at 3 interior points of each Hermite piece, shape ``(n,)``."""
    D = coef.shape[1]
    err = np.zeros(len(h))
    for frac in (0.25, 0.5, 0.75):
        tau = frac * h
        w = np.arange(1, D) * tau[:, None] ** np.arange(D - 1)  # (n, D-1)
        d1 = np.einsum("nk,nkc->nc", w, coef[:, 1:])
        err = np.maximum(err, np.abs(np.linalg.norm(d1, axis=1) - 1.0))
    return err
