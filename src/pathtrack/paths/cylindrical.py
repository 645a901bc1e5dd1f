"""Cylindrical coordinates around a circle in 3-D space: the paper's Section II-A example.

``p = [rho, z, s]`` with

.. math::
    y = c + R \\, [\\rho \\cos\\theta, \\; \\rho \\sin\\theta, \\; z]^T, \\qquad
    \\theta = \\theta_0 + \\sigma s,

``rho`` the distance from the circle's axis (``R``'s z axis through ``c``) and
``z`` the height above the circle's plane. The desired path is
``[rho, z] == [radius, 0]``; ``s`` is an angle in [rad]. The system is singular
on the axis (``rho = 0``).
"""

from __future__ import annotations

import math

import numpy as np

from pathtrack.arrays import FloatArray
from pathtrack.paths._angles import nearest_branch
from pathtrack.paths._checks import as_floats
from pathtrack.paths._circle import CircleCoordinates


class CylindricalCircle(CircleCoordinates):
    """Cylindrical path coordinates ``[rho, z, s]`` for a circle in 3-D space.

    Args:
        center: Circle centre, shape ``(3,)``, in [m].
        radius: Circle radius ``> 0``, in [m].
        rotation: Frame of the circle, shape ``(3, 3)``, orthonormal with det +1;
            its z axis is the circle's axis. Default identity.
        s_range: ``(s0, sf)`` in [rad]; default one full turn ``(0, 2 pi)``.
        start_angle: Polar angle ``theta0`` of ``s = 0`` in the circle frame, in [rad].
        clockwise: Travel clockwise about the axis (``theta = theta0 - s``).
        min_radius: Points closer to the axis than this raise
            :class:`~pathtrack.PathDomainError`; default ``radius / 10``, in [m].

    Example:
        >>> circle = CylindricalCircle([0.4, 0.0, 0.3], 0.1)
        >>> circle.path_point(0.0).tolist()
        [0.5, 0.0, 0.3]
    """

    def to_operational(self, p: FloatArray) -> FloatArray:
        """Return ``y = c + R [rho cos(theta), rho sin(theta), z]``, shape ``(3,)``, in [m]."""
        rho, z, s = as_floats(p, 3, "path coordinates p")
        self._check_distance(rho, "axis", s)
        theta = self._theta(s)
        return self.center + self.rotation @ np.array(
            [rho * math.cos(theta), rho * math.sin(theta), z]
        )

    def _path_floats(self, y: list[float], s_hint: float | None) -> list[float]:
        """``[rho, z, s]`` ([m], [m], [rad]) of the point ``y`` ([m])."""
        u0, u1, z = self._to_local(y)
        rho = math.hypot(u0, u1)
        self._check_distance(rho, "axis", s_hint)
        s_raw = self.sigma * (math.atan2(u1, u0) - self.start_angle)
        return [rho, z, nearest_branch(s_raw, s_hint, self.s_range)]

    def _jacobian_flat(self, p: list[float]) -> list[float]:
        """``J1 = dy/d[rho, z, s]``, row-major; columns in [-], [-], [m/rad]."""
        rho, _, s = p
        theta = self._theta(s)
        c, sn = math.cos(theta), math.sin(theta)
        sr = self.sigma * rho
        a, b = -sr * sn, sr * c
        # R [[c, 0, a], [sn, 0, b], [0, 1, 0]]
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rotation_rows
        return [r00 * c + r01 * sn, r02, r00 * a + r01 * b,
                r10 * c + r11 * sn, r12, r10 * a + r11 * b,
                r20 * c + r21 * sn, r22, r20 * a + r21 * b]

    def _drift_floats(self, p: list[float], pd: list[float]) -> list[float]:
        """``J1dot @ pd`` in [m/s^2] for ``p = [rho, z, s]``, ``pd = [rhod, zd, sd]``."""
        rho, _, s = p
        rhod, _, sd = pd
        theta = self._theta(s)
        c, sn = math.cos(theta), math.sin(theta)
        k = 2.0 * self.sigma * rhod * sd
        w = rho * sd * sd
        return self._rotate(-k * sn - w * c, k * c - w * sn, 0.0)
