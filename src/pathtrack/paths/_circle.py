"""Shared machinery of the coordinate systems built around a circle.

:class:`ArcCoordinates` holds what every such system shares, in the plane
(:class:`~pathtrack.paths.PolarCircle`) or in 3-D space: the circle's checked
parameters and ``s`` as a polar angle, ``theta = start_angle + sigma s`` with
``sigma = +1`` (counter-clockwise about the axis) or ``-1`` (clockwise). In 3-D
(:class:`CircleCoordinates`) the circle has centre ``c``, radius ``r0`` and lies
in the xy plane of the frame ``R`` (its axis is ``R``'s z axis).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import as_vector, frozen
from pathtrack.exceptions import PathDefinitionError, PathDomainError
from pathtrack.paths._angles import TWO_PI
from pathtrack.paths._kernels import KernelCoordinates
from pathtrack.paths._so3 import as_rotation
from pathtrack.robot.spaces import OperationalSpace


class ArcCoordinates(KernelCoordinates):
    """Base of the systems whose ``s`` is the polar angle about a circle's centre.

    ``theta = start_angle + sigma s`` with ``sigma = +1`` (counter-clockwise) or
    ``-1`` (clockwise); :meth:`_set_arc` checks and sets the circle's parameters.
    """

    s_unit = "rad"

    def _set_arc(self, radius: float, s_range: tuple[float, float], start_angle: float,
                 clockwise: bool, min_radius: float | None) -> None:
        """Check and set ``radius``, ``s_range``, ``start_angle``, ``sigma``, ``min_radius``."""
        radius = float(radius)
        if not (math.isfinite(radius) and radius > 0):
            raise PathDefinitionError(f"circle radius must be positive and finite, got {radius}")
        self.radius = radius
        s0, sf = (float(v) for v in s_range)
        if not (math.isfinite(s0) and math.isfinite(sf) and s0 < sf):
            raise PathDefinitionError(f"s_range must be finite with s0 < sf, got {s_range}")
        self.s_range = (s0, sf)
        start_angle = float(start_angle)
        if not math.isfinite(start_angle):
            raise PathDefinitionError(f"start_angle must be finite, got {start_angle}")
        self.start_angle = start_angle
        self.sigma = -1.0 if clockwise else 1.0
        min_radius = radius / 10.0 if min_radius is None else float(min_radius)
        if not 0.0 < min_radius < radius:
            raise PathDefinitionError(
                f"min_radius must be in (0, radius = {radius:g}) m, got {min_radius}"
            )
        self.min_radius = min_radius

    def _theta(self, s: float) -> float:
        return self.start_angle + self.sigma * s


class CircleCoordinates(ArcCoordinates):
    """Base of :class:`CylindricalCircle` and :class:`SphericalCircle` (POSITION space).

    Args:
        center: Circle centre, shape ``(3,)``, in [m].
        radius: Circle radius ``> 0``, in [m].
        rotation: Frame of the circle, shape ``(3, 3)``: its columns are the
            circle plane's x and y axes and the circle's axis, in world
            coordinates. Default identity (a circle parallel to the world xy plane).
        s_range: ``(s0, sf)`` in [rad]; default one full turn ``(0, 2 pi)``.
        start_angle: Polar angle (in the circle frame) of ``s = 0``, in [rad].
        clockwise: Travel clockwise about the axis (``theta = start_angle - s``).
        min_radius: Points closer to the singular set (the axis or the centre)
            than this raise :class:`PathDomainError`; in ``(0, radius)``,
            default ``radius / 10``, in [m].

    Attributes:
        center: Shape ``(3,)``, read-only.
        rotation: Shape ``(3, 3)``, read-only.
        radius, start_angle, min_radius: As given.
        sigma: ``+1.0`` counter-clockwise, ``-1.0`` clockwise.
    """

    def __init__(
        self,
        center: npt.ArrayLike,
        radius: float,
        *,
        rotation: npt.ArrayLike | None = None,
        s_range: tuple[float, float] = (0.0, TWO_PI),
        start_angle: float = 0.0,
        clockwise: bool = False,
        min_radius: float | None = None,
    ) -> None:
        self.space = OperationalSpace.POSITION
        self.center = frozen(as_vector(center, 3, "circle center"))
        self._set_arc(radius, s_range, start_angle, clockwise, min_radius)
        self.rotation = frozen(np.eye(3) if rotation is None else as_rotation(rotation, "rotation"))
        self.x_desired = frozen([self.radius, 0.0])
        # Python copies of the (read-only) frame for the per-call scalar arithmetic
        self._center_list = self.center.tolist()
        self._rotation_rows = self.rotation.tolist()

    # ------------------------------------------------------------------ helpers
    def _to_local(self, y: list[float]) -> list[float]:
        """Return ``R^T (y - c)`` as three floats."""
        c0, c1, c2 = self._center_list
        d0, d1, d2 = y[0] - c0, y[1] - c1, y[2] - c2
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rotation_rows
        return [d0 * r00 + d1 * r10 + d2 * r20, d0 * r01 + d1 * r11 + d2 * r21,
                d0 * r02 + d1 * r12 + d2 * r22]

    def _rotate(self, u0: float, u1: float, u2: float) -> list[float]:
        """Return ``R u`` as three floats."""
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rotation_rows
        return [r00 * u0 + r01 * u1 + r02 * u2, r10 * u0 + r11 * u1 + r12 * u2,
                r20 * u0 + r21 * u1 + r22 * u2]

    def _check_distance(self, dist: float, what: str, s: float | None) -> None:
        if dist < self.min_radius:
            raise PathDomainError(
                f"point at {dist:.4g} m from the circle's {what}: {type(self).__name__} "
                f"coordinates are singular there (defined at >= {self.min_radius:.4g} m)",
                s=s,
            )
