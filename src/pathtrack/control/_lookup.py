"""A scalar view of a :class:`PathProfile` for the control loop.

``PathProfile.sd`` and friends are vectorised and check their input; at one
``s`` per control step their numpy overhead (~30 us for the three queries)
dominates the step. This view answers the same queries for a single float
with ``bisect`` on Python lists: the same values (tested against the profile),
``s`` clamped into the grid.
"""

from __future__ import annotations

import bisect
import math

from pathtrack.planning.profile import PathProfile


class ProfileLookup:
    """Scalar ``sd_n(s)``, ``sdd_n(s)`` and the controllable boundary of a profile."""

    def __init__(self, profile: PathProfile) -> None:
        self._s = [float(v) for v in profile.s]
        self._x = [float(v) for v in profile.x]
        self._u = [float(v) for v in profile.u]
        self._x_ctrl = [float(v) for v in profile.x_ctrl]
        self._x_mvc = [float(v) for v in profile.x_mvc]
        self._last = len(self._u) - 1
        self.s0, self.sf = self._s[0], self._s[-1]
        self.x_end = self._x[-1]
        self.max_abs_sdd = max(map(abs, self._u), default=0.0)

    def node(self, s: float) -> int:
        """Index of the segment that holds ``s`` (clamped to the grid)."""
        return self._segment(s)[0]

    def boundary(self, start: int) -> list[float]:
        """``min(x_ctrl, x_mvc)`` at the nodes from ``start`` on."""
        return [min(c, m) for c, m in zip(self._x_ctrl[start:], self._x_mvc[start:],
                                          strict=True)]

    def replace_boundary(self, start: int, x_ctrl: list[float], x_mvc: list[float]) -> None:
        """Use a recomputed controllable boundary and admissible curve from node ``start``."""
        self._x_ctrl[start:] = x_ctrl
        self._x_mvc[start:] = x_mvc

    def _segment(self, s: float) -> tuple[int, float]:
        # min(max(s, s0), sf) and min(max(i, 0), last), written as comparisons (faster)
        if s < self.s0:
            s = self.s0
        elif s > self.sf:
            s = self.sf
        i = bisect.bisect_right(self._s, s) - 1
        if i < 0:
            i = 0
        elif i > self._last:
            i = self._last
        return i, s - self._s[i]

    def sd(self, s: float) -> float:
        """Nominal path velocity ``sqrt(x(s))``, x linear within the segment."""
        i, sigma = self._segment(s)
        return math.sqrt(max(self._x[i] + 2.0 * self._u[i] * sigma, 0.0))

    def sdd(self, s: float) -> float:
        """Nominal path acceleration: ``u`` of the segment."""
        return self._u[self._segment(s)[0]]

    def sd_and_sdd(self, s: float) -> tuple[float, float]:
        """Both of the above with one segment search."""
        i, sigma = self._segment(s)
        return math.sqrt(max(self._x[i] + 2.0 * self._u[i] * sigma, 0.0)), self._u[i]

    def sd_controllable(self, s: float) -> float:
        """``sqrt(min(x_ctrl, x_mvc))``, each interpolated linearly in x."""
        i, sigma = self._segment(s)
        w = sigma / (self._s[i + 1] - self._s[i])
        x_ctrl, x_mvc = self._x_ctrl, self._x_mvc
        if w == 0.0:  # _lerp, inlined for both curves
            ctrl, mvc = x_ctrl[i], x_mvc[i]
        elif w == 1.0:
            ctrl, mvc = x_ctrl[i + 1], x_mvc[i + 1]
        else:
            ctrl = _lerp(x_ctrl[i], x_ctrl[i + 1], w)
            mvc = _lerp(x_mvc[i], x_mvc[i + 1], w)
        return math.sqrt(max(min(ctrl, mvc), 0.0))


def _lerp(a: float, b: float, w: float) -> float:
    """As ``PathProfile``'s: exact at w = 0 and 1, infinite when an end is infinite."""
    if w == 0.0:
        return a
    if w == 1.0:
        return b
    if math.isinf(a) or math.isinf(b):
        return math.inf
    return (1.0 - w) * a + w * b
