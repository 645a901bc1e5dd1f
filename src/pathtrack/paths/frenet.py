"""Frenet-like coordinates around a smooth curve through waypoints, in 2-D or 3-D.

The curve ``c(s)`` interpolates the waypoints and is parameterised by arc
length ``s`` in [m]; a normal frame ``N(s)`` (``(d, d-1)``) moves along it and

.. math::
    y = c(s) + N(s) x, \\qquad
    J_1 = [N, \\; c' + N' x], \\qquad
    \\dot J_1 \\dot p = 2 N' \\dot x \\dot s + (c'' + N'' x) \\dot s^2.

In 2-D ``N`` is the tangent turned by +90 deg, so ``x`` is the signed lateral
offset (positive to the left). In 3-D ``N = [n1, n2]`` is a rotation-minimising
frame (no twist about the tangent; Wang et al. 2008's double reflection), which,
unlike the Frenet-Serret frame, is well defined on straight stretches and
through inflection points.

Construction: a quintic interpolating spline over chord length with zero second
and third derivatives at both ends, re-parameterised by arc length (Gauss-Legendre
quadrature, derivatives of ``u(s)`` by the chain rule) and stored as a piecewise
septic Hermite interpolant in ``s`` (C^3; ``|c'| = 1`` to about 1e-12, pieces
halved until it is; curves that cannot reach 1e-9, near-cusps where the waypoints
double back, are rejected). The 3-D normals are piecewise quintic Hermite (C^2)
through the double-reflection frames with the rates of the rotation-minimising
frame, ``n' = -(c'' . n) c'``, so they are orthonormal to the tangent up to about
1e-10; :meth:`FrenetCurve.to_path` inverts the forward map exactly anyway (Newton
on ``det[n1, n2, y - c(s)] = 0``). Beyond its ends the curve continues straight
along its end tangents, C^3-smoothly (the end curvature is zero), up to
``extension``.

Closed curves (``closed=True``): the spline is periodic (the waypoints, then
back to the first one), so ``c``, ``c'``, ``c''``, ``c'''`` and the normals are
continuous across the seam ``s = 0 = L``; ``s_range = (0, L)`` is one lap, and
the coordinates are defined for every ``s`` (``s_domain = (-inf, inf)``, ``s``
taken modulo ``L``), so laps can follow one another. In 3-D the
rotation-minimising frame does not close by itself: after one lap it has turned
by :attr:`FrenetCurve.closing_angle` about the tangent (its holonomy). The normals
are turned back by ``-closing_angle * s / L`` (a constant twist rate, so
``n1' . n2 = -closing_angle / L``), which makes the frame periodic and
C^2 across the seam.

Branches: :meth:`FrenetCurve.to_path` with a hint follows the branch of the
hint (downhill in distance from it), so ``s`` stays continuous near a
self-approach, a self-crossing or the seam of a closed curve (near the end of a
lap ``s`` goes on past ``L`` instead of jumping to 0). Without a hint, the
nearest point of the whole curve wins, and among equally near ones (within
``1e-9`` of the curve's size: a self-crossing, the start of a curve whose last
waypoint repeats its first) the smallest ``s``; a closed curve returns ``s`` in
``[0, L)`` (a branch within ``1e-9 L`` below 0 counts as 0, so the start point
maps to ``s = 0``, not ``L``).

The coordinates are one-to-one only within the radius of curvature of the
curve: keep ``|x| < 1 / max_curvature``.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray, frozen
from pathtrack.exceptions import PathDefinitionError, PathDomainError, ShapeError
from pathtrack.paths._arclength import fit_arc_length
from pathtrack.paths._checks import as_floats
from pathtrack.paths._frames import double_reflection, first_normal, rmf_data, twist
from pathtrack.paths._kernels import KernelCoordinates
from pathtrack.paths._piecewise import PiecewisePolynomial, hermite_coefficients
from pathtrack.paths.line import check_extension
from pathtrack.robot.spaces import OperationalSpace

_MAX_NEWTON = 60
_WINDOW = 12  # samples on each side of the hint searched at once by to_path
_TIE = 1e-9  # relative: equally near branches (no hint), and the seam tolerance below s = 0


def _normal_coefficients(
    s_nodes: FloatArray, derivs: FloatArray, normal: npt.ArrayLike | None, closed: bool
) -> tuple[FloatArray, float]:
    """Return quintic Hermite pieces of the rotation-minimising normals ``n1, n2``.

    For a closed curve the frame is made periodic: the closing angle ``phi``
    (the frame's turn about the tangent after one lap) is undone by turning the
    normals by ``-phi s / L`` (see :func:`~pathtrack.paths._frames.twist`).

    Returns:
        Coefficients of ``(s - s_i)^k`` for the columns ``n1, n2``, shape
        ``(M-1, 8, 6)`` (degree 5, padded with zeros like the septic curve pieces),
        and the closing angle ``phi`` in [rad] (0.0 for an open curve).
    """
    n1 = double_reflection(derivs[0], derivs[1], first_normal(derivs[1, 0], normal))
    n2 = np.cross(derivs[1], n1)
    a, b = rmf_data(n1, derivs), rmf_data(n2, derivs)  # (3, M, 3) each
    angle = 0.0
    if closed:  # the last node is the first again, with the same tangent
        angle = math.atan2(float(n1[-1] @ n2[0]), float(n1[-1] @ n1[0]))
        a, b = twist(a, b, s_nodes, -angle / float(s_nodes[-1]))
        a[:, -1], b[:, -1] = a[:, 0], b[:, 0]  # equal up to rounding: make the seam exact
    data = np.concatenate([a, b], axis=2)  # (3, M, 6)
    coef = hermite_coefficients(np.diff(s_nodes), data[:, :-1], data[:, 1:])  # (M-1, 6, 6)
    return np.concatenate([coef, np.zeros((len(coef), 2, 6))], axis=1), angle


def _check_waypoints(waypoints: npt.ArrayLike, closed: bool) -> FloatArray:
    W = np.array(waypoints, dtype=float)
    if W.ndim != 2 or W.shape[1] not in (2, 3):
        raise ShapeError(f"waypoints must have shape (K, 2) or (K, 3), got shape {W.shape}")
    if W.shape[0] < 2:
        raise PathDefinitionError(f"a curve needs at least 2 waypoints, got {W.shape[0]}")
    if not np.all(np.isfinite(W)):
        k = int(np.argmax(~np.all(np.isfinite(W), axis=1)))
        raise PathDefinitionError(f"waypoints must be finite, got waypoint {k} = {W[k].tolist()}")
    if closed:
        total = float(np.sum(np.linalg.norm(np.diff(W, axis=0), axis=1)))
        if np.linalg.norm(W[-1] - W[0]) <= 1e-9 * total:
            W = W[:-1]  # the return to the first waypoint, given explicitly: the loop adds it
        if W.shape[0] < 3:
            raise PathDefinitionError(
                f"a closed curve needs at least 3 distinct waypoints, got {W.shape[0]} "
                "(do not repeat the first one at the end)"
            )
    loop = np.concatenate([W, W[:1]]) if closed else W
    chords = np.linalg.norm(np.diff(loop, axis=0), axis=1)
    tiny = 1e-9 * float(np.sum(chords))
    if not np.all(chords > tiny):
        k = int(np.argmax(chords <= tiny))
        raise PathDefinitionError(
            f"consecutive waypoints {k} and {(k + 1) % len(W)} coincide ({W[k].tolist()}, "
            f"distance {chords[k]:.3g} m); remove the repeated point"
        )
    return W


def _descend(d2: list[float], k: int) -> int:
    """Return the local minimum of ``d2`` reached downhill from index ``k``.

    When the distance falls on both sides of ``k``, the lower of the two minima wins.
    """
    right = k
    while right + 1 < len(d2) and d2[right + 1] < d2[right]:
        right += 1
    left = k
    while left > 0 and d2[left - 1] < d2[left]:
        left -= 1
    return right if d2[right] <= d2[left] else left


class FrenetCurve(KernelCoordinates):
    """Path coordinates around a smooth arc-length curve through waypoints.

    Args:
        waypoints: Points the curve passes through, in order, shape ``(K, 2)``
            (PLANAR space) or ``(K, 3)`` (POSITION), ``K >= 2``, in [m].
            Consecutive waypoints must differ. Closed curves: ``K >= 3``, and
            the first waypoint is not repeated at the end (if it is, the
            duplicate is dropped).
        extension: Open curves only: how far beyond each end the coordinates
            stay defined (the curve continues straight along its end tangent),
            in [m]; ``s_domain = (-extension, L + extension)``. Default 10 % of ``L``.
        normal: 3-D only: direction of ``n1`` at ``s = 0``, shape ``(3,)`` (its
            component along the tangent is removed); default the world axis least
            aligned with the first tangent.
        closed: Make a loop: a periodic spline through the waypoints and back to
            the first one, continuous with its derivatives across ``s = 0 = L``;
            ``s_range = (0, L)`` is one lap of length ``L`` and ``s`` may run on
            past it (``s_domain = (-inf, inf)``, ``s`` taken modulo ``L``).

    Attributes:
        waypoints: Shape ``(K, d)``, read-only (without a repeated first waypoint).
        s_waypoints: Arc length at each waypoint, shape ``(K,)``, in [m], read-only.
        extension: In [m]; 0.0 for closed curves (they have no ends).
        closed: Whether the curve is a loop.
        closing_angle: 3-D closed curves: the angle by which the
            rotation-minimising frame has turned about the tangent after one lap
            (its holonomy), in [rad], in ``[-pi, pi]``. The normals are turned
            back by ``-closing_angle * s / L`` so that the frame closes (then
            ``n1' . n2 = -closing_angle / L``, not 0). 0.0 otherwise.
        max_curvature: Largest curvature ``|c''|`` at the pieces' nodes, in [1/m]:
            offsets beyond ``1 / max_curvature`` may project onto another point.

    Example:
        >>> curve = FrenetCurve([[0.3, 0.0], [0.4, 0.1], [0.5, 0.0], [0.6, -0.1]])
        >>> p = curve.to_path([0.45, 0.08], s_hint=0.1)   # [lateral offset, arc length]
        >>> loop = FrenetCurve([[0.5, 0.0], [0.4, 0.1], [0.3, 0.0], [0.4, -0.1]], closed=True)
        >>> p = loop.to_path([0.5, 0.0])                  # the start: s = 0, not L
    """

    s_unit = "m"

    def __init__(
        self,
        waypoints: npt.ArrayLike,
        *,
        extension: float | None = None,
        normal: npt.ArrayLike | None = None,
        closed: bool = False,
    ) -> None:
        closed = bool(closed)
        W = _check_waypoints(waypoints, closed)
        d = W.shape[1]
        if d == 2 and normal is not None:
            raise PathDefinitionError("normal is only used by 3-D curves; got 2-D waypoints")
        if closed and extension is not None:
            raise PathDefinitionError(
                f"extension is only used by open curves (got extension={extension} with "
                "closed=True): a closed curve has no ends, its s runs on modulo its length"
            )
        self.space = OperationalSpace.PLANAR if d == 2 else OperationalSpace.POSITION
        fit = fit_arc_length(W, closed)
        s_nodes, derivs = fit.s_nodes, fit.derivatives
        L = float(s_nodes[-1])
        coef = fit.coefficients  # (M-1, 8, d)
        self.closing_angle = 0.0
        if d == 3:  # append the normals n1, n2: (M-1, 8, 9)
            normals, self.closing_angle = _normal_coefficients(s_nodes, derivs, normal, closed)
            coef = np.concatenate([coef, normals], axis=2)
        self.closed = closed
        self._pp = PiecewisePolynomial(s_nodes, coef, max_derivative=3)
        self._cols = coef.shape[2]
        self._ends = [self._end_line(0.0), self._end_line(L)]
        self.max_curvature = float(np.max(np.linalg.norm(derivs[2], axis=1)))

        self.waypoints = frozen(W)
        self.s_waypoints = frozen(fit.s_waypoints)
        self.s_range = (0.0, L)
        self.extension = 0.0 if closed else check_extension(extension, L)
        self.s_domain = (-math.inf, math.inf) if closed else (-self.extension, L + self.extension)
        self.x_desired = frozen(np.zeros(d - 1))
        self._length = L
        self._d = d
        self._scale = L + float(np.max(np.abs(W)))  # sets the Newton tolerance
        if closed:
            self._set_loop_samples(s_nodes, derivs)
            return
        # Samples for the initial guess of to_path: the nodes plus the extensions.
        self._first_sample, self._stop_sample = 0, None  # no-hint search: all samples
        n_ext = 0 if self.extension == 0.0 else 8
        head = np.linspace(-self.extension, 0.0, n_ext, endpoint=False)
        tail = L + np.linspace(self.extension, 0.0, n_ext, endpoint=False)[::-1]
        t0, tf = derivs[1, 0], derivs[1, -1]
        self._sample_list = np.concatenate([head, s_nodes, tail]).tolist()
        self._sample_c = np.concatenate(
            [derivs[0, 0] + head[:, None] * t0, derivs[0], derivs[0, -1] + (tail[:, None] - L) * tf]
        )
        self._sample_t = np.concatenate(
            [np.tile(t0, (n_ext, 1)), derivs[1], np.tile(tf, (n_ext, 1))]
        )
        self._spacing = float(np.max(np.diff(self._sample_list)))

    def _set_loop_samples(self, s_nodes: FloatArray, derivs: FloatArray) -> None:
        """Set the samples of a closed curve: its nodes over three laps, ``s`` in ``[-L, 2 L]``.

        A hint is taken modulo ``L`` into the middle lap, so the downhill walk of
        :meth:`_nearest_sample` crosses the seam either way without wrapping indices.
        """
        L, n = self._length, len(s_nodes) - 1  # node n is node 0 again
        laps = np.array([-L, 0.0, L])
        self._sample_list = np.append((laps[:, None] + s_nodes[None, :-1]).ravel(), 2 * L).tolist()
        self._sample_c = np.concatenate([np.tile(derivs[0, :-1], (3, 1)), derivs[0, :1]])
        self._sample_t = np.concatenate([np.tile(derivs[1, :-1], (3, 1)), derivs[1, :1]])
        self._first_sample, self._stop_sample = n, 2 * n  # no-hint search: the middle lap
        self._spacing = float(np.max(np.diff(s_nodes)))

    def _end_line(self, s_end: float) -> tuple[float, FloatArray, FloatArray]:
        """Return ``(s_end, row, slope)``: the straight continuation beyond an end."""
        value, rate = self._pp.evaluate(s_end, 1)
        slope = np.zeros(self._cols)
        slope[: self.space.dim] = rate[: self.space.dim]  # c' = t; the normals stay fixed
        return s_end, value, slope

    # ---------------------------------------------------------------- evaluation
    def _evaluate(self, s: float, nder: int) -> FloatArray:
        """Return rows ``0 .. nder`` of ``d^k/ds^k [c, (n1, n2)]``, shape ``(nder + 1, cols)``."""
        if 0.0 <= s <= self._length:
            return self._pp.evaluate(s, nder)
        if self.closed:  # periodic: s modulo L (the pieces join exactly at the seam)
            return self._pp.evaluate(s - self._length * math.floor(s / self._length), nder)
        s_end, value, slope = self._ends[0 if s < 0.0 else 1]
        out = np.zeros((nder + 1, self._cols))
        out[0] = value + (s - s_end) * slope
        if nder:
            out[1] = slope
        return out

    def _check(self, p: npt.ArrayLike) -> list[float]:
        values = as_floats(p, self._d, "path coordinates p")
        self.check_s(values[-1])
        return values

    def to_operational(self, p: FloatArray) -> FloatArray:
        """Return ``y = c(s) + N(s) x``, shape ``(d,)``, in [m]."""
        values = self._check(p)
        s = values[-1]
        if self._d == 2:
            (cx, cy), (tx, ty) = self._evaluate(s, 1).tolist()
            x = values[0]
            return np.array([cx - x * ty, cy + x * tx])
        weights = np.array([1.0, values[0], values[1]])  # of c, n1, n2
        return weights @ self._evaluate(s, 0).reshape(3, 3)

    def _jacobian_flat(self, p: list[float]) -> list[float]:
        """``J1 = [N, c' + N' x]``, row-major; columns [-] and [-]."""
        s = p[-1]
        self.check_s(s)
        if self._d == 2:
            _, (tx, ty), (kx, ky) = self._evaluate(s, 2).tolist()
            x = p[0]
            return [-ty, tx - x * ky, tx, ty + x * kx]
        (c, a, b), (t, da, db) = self._evaluate(s, 1).reshape(2, 3, 3).tolist()
        x0, x1 = p[0], p[1]
        # columns n1, n2 and c' + n1' x0 + n2' x1
        return [a[0], b[0], t[0] + x0 * da[0] + x1 * db[0],
                a[1], b[1], t[1] + x0 * da[1] + x1 * db[1],
                a[2], b[2], t[2] + x0 * da[2] + x1 * db[2]]

    def _drift_floats(self, p: list[float], pd: list[float]) -> list[float]:
        """``J1dot @ pd = 2 N' xd sd + (c'' + N'' x) sd^2``, in [m/s^2].

        ``p = [x, s]`` in [m]; ``pd = [xd, sd]`` in [m/s].
        """
        s, sd = p[-1], pd[-1]
        self.check_s(s)
        sd2 = sd * sd
        if self._d == 2:
            _, _, (kx, ky), (jx, jy) = self._evaluate(s, 3).tolist()
            x, a = p[0], 2.0 * pd[0] * sd
            return [-a * ky + sd2 * (kx - x * jy), a * kx + sd2 * (ky + x * jx)]
        B = self._evaluate(s, 2)[1:].reshape(6, 3)  # rows c', n1', n2', c'', n1'', n2''
        a = 2.0 * sd
        w = np.array([0.0, a * pd[0], a * pd[1], sd2, sd2 * p[0], sd2 * p[1]])
        return w.dot(B).tolist()

    # ------------------------------------------------------------------ inverse
    def _path_floats(self, y: list[float], s_hint: float | None) -> list[float]:
        """``p = [x, s]`` (in [m]) of ``y``, on the branch nearest to ``s_hint``.

        The initial guess is the sample where the distance to ``y`` reaches
        a local minimum going downhill from ``s_hint`` (so the previous branch
        wins near a self-approach, and a stale hint walks along the curve). A
        safeguarded Newton iteration then solves ``y - c(s) in span N(s)``, and
        ``x`` follows from ``y - c = N x``. On a closed curve the hint is taken
        modulo ``L`` and its lap added back, so ``s`` is continuous across the
        seam (it runs past ``L`` at the end of a lap). Without a hint, see
        :meth:`_nearest_branch`.

        Raises:
            PathDomainError: If ``s`` falls outside :attr:`s_domain` (beyond the
                extensions), or the projection does not converge.
        """
        y_array = np.array(y)
        if s_hint is None:
            s = self._nearest_branch(y_array, y)
        else:
            lap = 0.0
            if self.closed:
                if not math.isfinite(s_hint):
                    raise PathDomainError(
                        f"s_hint must be finite, got {s_hint}: pass the previous call's s "
                        "(in [m]), or None to search the whole curve"
                    )
                lap = self._length * math.floor(s_hint / self._length)
            j = self._nearest_sample(y_array, s_hint - lap)
            s = self._project(y_array, y, j) + lap
        self.check_s(s)
        return self._offsets(y, s)

    def _nearest_branch(self, y: FloatArray, y_list: list[float]) -> float:
        """Return the ``s`` of the point of the whole curve nearest to ``y`` (no hint).

        Every local minimum of the sampled distance that may hold the nearest
        point (within one sample spacing of the nearest sample's distance) is
        projected; the nearest projection wins, and among equally near ones
        (within ``1e-9`` of the curve's size) the smallest ``s``. On a closed
        curve each ``s`` is first taken into ``[0, L)`` (a branch less than
        ``1e-9 L`` below 0 counts as 0): the start point gives 0, not ``L``.

        Raises:
            PathDomainError: If no candidate projection converges.
        """
        lo, hi = self._first_sample, self._stop_sample
        diff = self._sample_c - y
        d2 = np.einsum("ij,ij->i", diff, diff)  # (samples,)
        inner = d2[lo:hi]
        # neighbours (a closed curve's laps on either side hold the periodic ones)
        left = d2[lo - 1:hi - 1] if lo > 0 else np.append(np.inf, inner[:-1])
        right = d2[lo + 1:] if hi is None else d2[lo + 1:hi + 1]
        right = np.append(right, np.inf) if len(right) < len(inner) else right
        reach = (math.sqrt(float(inner.min())) + self._spacing) ** 2
        candidates = lo + np.flatnonzero((inner <= left) & (inner <= right) & (inner <= reach))
        L, tie = self._length, _TIE * self._scale
        found: list[tuple[float, float]] = []  # (distance, s)
        error: PathDomainError | None = None
        for j in candidates.tolist():
            try:
                s = self._project(y, y_list, j)
            except PathDomainError as exc:
                error = exc
                continue
            if self.closed:
                s = (s + _TIE * L) % L - _TIE * L
            c = self._evaluate(s, 0)[0, : self._d]
            found.append((float(np.linalg.norm(y - c)), s))
        if not found:
            assert error is not None  # the nearest sample is always a candidate
            raise error
        nearest = min(dist for dist, _ in found)
        return min(s for dist, s in found if dist <= nearest + tie)

    def _nearest_sample(self, y: FloatArray, s_hint: float) -> int:
        """Return the sample index to start the projection from.

        The local minimum of the distance reached downhill from the sample at
        ``s_hint`` (walking along the curve as far as the distance keeps
        falling), so that near a self-approach the hint's branch wins even when
        the other one is nearer. A closed curve's hint is in ``[0, L)``.
        """
        pts = self._sample_c
        S, M, w = self._sample_list, len(self._sample_list), _WINDOW
        k = min(bisect.bisect_left(S, float(s_hint)), M - 1)
        while True:
            lo, hi = max(k - w, 0), min(k + w + 1, M)
            diff = pts[lo:hi] - y
            j = lo + _descend(np.einsum("ij,ij->i", diff, diff).tolist(), k - lo)
            if not ((j == lo and lo > 0) or (j == hi - 1 and hi < M)):
                return j
            k = j  # the distance still falls beyond the window: follow it

    def _project(self, y: FloatArray, y_list: list[float], j: int) -> float:
        """Solve ``g(s) = 0`` near sample ``j``.

        ``g = c' . (y - c)`` in 2-D and ``det[n1, n2, y - c]`` in 3-D: both vanish
        exactly when ``y - c(s)`` lies in the span of the normals.
        """
        S = self._sample_list
        far = 10.0 * self._scale
        lo = S[j - 1] if j > 0 else S[0] - far
        hi = S[j + 1] if j + 1 < len(S) else S[-1] + far
        s = S[j] + float(self._sample_t[j] @ (y - self._sample_c[j]))
        s = min(max(s, lo), hi)
        tol = 1e-13 * self._scale
        g = math.inf
        for _ in range(_MAX_NEWTON):
            g, dg = self._residual(s, y_list)
            if g == 0.0:
                return s
            if g > 0.0:
                lo = s
            else:
                hi = s
            step = -g / dg if dg < 0.0 else math.inf
            if abs(step) <= tol:
                return s + step
            if hi - lo <= tol:
                return s
            s = s + step if lo < s + step < hi else 0.5 * (lo + hi)
        if abs(g) <= 1e-9 * self._scale:
            return s
        raise PathDomainError(
            f"cannot project y = {y_list} onto the curve near s = {s:.6g} m (residual "
            f"{g:.3g} m): the point is too far from the path for these coordinates",
            s=s,
        )

    def _residual(self, s: float, y: list[float]) -> tuple[float, float]:
        if self._d == 2:
            (cx, cy), (tx, ty), (kx, ky) = self._evaluate(s, 2).tolist()
            dx, dy = y[0] - cx, y[1] - cy
            return tx * dx + ty * dy, kx * dx + ky * dy - tx * tx - ty * ty
        v, r = self._evaluate(s, 1).tolist()
        d0, d1, d2 = y[0] - v[0], y[1] - v[1], y[2] - v[2]
        a0, a1, a2, b0, b1, b2 = v[3:9]
        t0, t1, t2, p0, p1, p2, q0, q1, q2 = r  # c', n1', n2'
        # g = (n1 x n2) . d  and  g' = (n1' x n2 + n1 x n2') . d - (n1 x n2) . c'
        k0, k1, k2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        m0 = p1 * b2 - p2 * b1 + a1 * q2 - a2 * q1
        m1 = p2 * b0 - p0 * b2 + a2 * q0 - a0 * q2
        m2 = p0 * b1 - p1 * b0 + a0 * q1 - a1 * q0
        g = k0 * d0 + k1 * d1 + k2 * d2
        return g, m0 * d0 + m1 * d1 + m2 * d2 - (k0 * t0 + k1 * t1 + k2 * t2)

    def _offsets(self, y: list[float], s: float) -> list[float]:
        """Return ``[x, s]`` with ``y - c(s) = N(s) x`` (exact when ``y - c`` lies in span N)."""
        if self._d == 2:
            (cx, cy), (tx, ty) = self._evaluate(s, 1).tolist()
            x = (tx * (y[1] - cy) - ty * (y[0] - cx)) / (tx * tx + ty * ty)
            return [x, s]
        v = self._evaluate(s, 0)[0].tolist()
        d = [y[0] - v[0], y[1] - v[1], y[2] - v[2]]
        a, b = v[3:6], v[6:9]
        aa = a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
        bb = b[0] * b[0] + b[1] * b[1] + b[2] * b[2]
        ab = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
        ra = a[0] * d[0] + a[1] * d[1] + a[2] * d[2]
        rb = b[0] * d[0] + b[1] * d[1] + b[2] * d[2]
        det = aa * bb - ab * ab
        return [(bb * ra - ab * rb) / det, (aa * rb - ab * ra) / det, s]
