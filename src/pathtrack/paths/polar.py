"""Polar coordinates around a circle in the plane: the paper's Section III example.

``p = [r, s]`` with ``y = c + r (cos theta, sin theta)``, ``theta = theta0 + sigma s``
(``sigma = +1`` counter-clockwise, ``-1`` clockwise). The desired path is
``r == radius``; ``s`` is an angle in [rad].
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray, as_vector, frozen
from pathtrack.exceptions import PathDomainError
from pathtrack.paths._angles import TWO_PI, nearest_branch
from pathtrack.paths._circle import ArcCoordinates
from pathtrack.robot.spaces import OperationalSpace


class PolarCircle(ArcCoordinates):
    """Polar path coordinates for a circle in the xy plane.

    Args:
        center: Circle centre, shape ``(2,)``, in [m].
        radius: Circle radius ``> 0``, in [m].
        s_range: ``(s0, sf)`` in [rad]; default one full turn ``(0, 2 pi)``.
        start_angle: Polar angle ``theta0`` of ``s = 0``, in [rad].
        clockwise: Travel clockwise (``theta = theta0 - s``).
        min_radius: Points closer to the centre than this raise
            :class:`PathDomainError` (the system is singular at the centre);
            default ``radius / 10``.
    """

    def __init__(
        self,
        center: npt.ArrayLike,
        radius: float,
        *,
        s_range: tuple[float, float] = (0.0, TWO_PI),
        start_angle: float = 0.0,
        clockwise: bool = False,
        min_radius: float | None = None,
    ) -> None:
        self.space = OperationalSpace.PLANAR
        self.center = frozen(as_vector(center, 2, "circle center"))
        self._set_arc(radius, s_range, start_angle, clockwise, min_radius)
        self.x_desired = frozen([self.radius])
        self._center_list = self.center.tolist()

    def _check_radius(self, r: float, s: float | None = None) -> None:
        if r < self.min_radius:
            raise PathDomainError(
                f"point at radius {r:.4g} m from the circle centre {self.center.tolist()}: "
                f"polar coordinates are singular at the centre (defined for r >= "
                f"{self.min_radius:.4g} m)",
                s=s,
            )

    def to_operational(self, p: FloatArray) -> FloatArray:
        r, s = p
        self._check_radius(r, s)
        theta = self._theta(s)
        return self.center + r * np.array([math.cos(theta), math.sin(theta)])

    def _path_floats(self, y: list[float], s_hint: float | None) -> list[float]:
        """``[r, s]`` ([m], [rad]) of the point ``y`` ([m])."""
        c0, c1 = self._center_list
        dx, dy = y[0] - c0, y[1] - c1
        r = math.hypot(dx, dy)
        self._check_radius(r, s_hint)
        s_raw = self.sigma * (math.atan2(dy, dx) - self.start_angle)
        return [r, nearest_branch(s_raw, s_hint, self.s_range)]

    def _jacobian_flat(self, p: list[float]) -> list[float]:
        """``J1 = dy/d[r, s]``, row-major; columns [-], [m/rad]."""
        r, s = p
        theta = self._theta(s)
        c, sn = math.cos(theta), math.sin(theta)
        sig = self.sigma
        return [c, -sig * r * sn, sn, sig * r * c]

    def _drift_floats(self, p: list[float], pd: list[float]) -> list[float]:
        """``J1dot @ pd`` in [m/s^2] for ``p = [r, s]``, ``pd = [rd, sd]``."""
        r, s = p
        rd, sd = pd
        theta = self._theta(s)
        c, sn = math.cos(theta), math.sin(theta)
        k = 2.0 * self.sigma * rd * sd
        w = r * sd * sd
        return [-k * sn - w * c, k * c - w * sn]
