"""Spherical coordinates centred on a circle in 3-D space (the paper's alternative, II-A).

``p = [rho, beta, s]`` with

.. math::
    y = c + R \\, \\rho \\, [\\cos\\beta \\cos\\theta, \\; \\cos\\beta \\sin\\theta,
    \\; \\sin\\beta]^T, \\qquad \\theta = \\theta_0 + \\sigma s,

``rho`` the distance from the circle's centre and ``beta`` the elevation above
the circle's plane. The desired path is ``[rho, beta] == [radius, 0]``; ``s`` is
an angle in [rad]. The system is singular at the centre (``rho = 0``) and at
the poles (``beta = +-pi/2``, on the circle's axis).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray
from pathtrack.exceptions import PathDefinitionError, PathDomainError
from pathtrack.paths._angles import TWO_PI, nearest_branch
from pathtrack.paths._checks import as_floats
from pathtrack.paths._circle import CircleCoordinates

#: Default largest ``|beta|``: 80 deg, in [rad].
DEFAULT_MAX_ELEVATION = math.radians(80.0)


class SphericalCircle(CircleCoordinates):
    """Spherical path coordinates ``[rho, beta, s]`` centred on a circle in 3-D space.

    Args:
        center: Circle centre (the origin of the spherical system), shape ``(3,)``, in [m].
        radius: Circle radius ``> 0``, in [m].
        rotation: Frame of the circle, shape ``(3, 3)``, orthonormal with det +1;
            its z axis is the circle's axis (the poles). Default identity.
        s_range: ``(s0, sf)`` in [rad]; default one full turn ``(0, 2 pi)``.
        start_angle: Azimuth ``theta0`` of ``s = 0`` in the circle frame, in [rad].
        clockwise: Travel clockwise about the axis (``theta = theta0 - s``).
        min_radius: Points closer to the centre than this raise
            :class:`~pathtrack.PathDomainError`; default ``radius / 10``, in [m].
        max_elevation: Points (and coordinates) with ``|beta|`` above this raise
            :class:`~pathtrack.PathDomainError` (near the poles the azimuth, hence
            ``s``, is ill-conditioned); in ``(0, pi/2)``, default 80 deg, in [rad].

    Example:
        >>> sphere = SphericalCircle([0.0, 0.0, 0.5], 0.2, start_angle=1.0)
        >>> p = sphere.to_path(sphere.path_point(0.3))   # [0.2, 0.0, 0.3]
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
        max_elevation: float = DEFAULT_MAX_ELEVATION,
    ) -> None:
        super().__init__(
            center,
            radius,
            rotation=rotation,
            s_range=s_range,
            start_angle=start_angle,
            clockwise=clockwise,
            min_radius=min_radius,
        )
        max_elevation = float(max_elevation)
        if not 0.0 < max_elevation < 0.5 * math.pi:
            raise PathDefinitionError(
                f"max_elevation must be in (0, pi/2) rad, got {max_elevation}"
            )
        self.max_elevation = max_elevation

    def _check_elevation(self, beta: float, s: float | None) -> None:
        if abs(beta) > self.max_elevation:
            raise PathDomainError(
                f"elevation beta = {beta:.4g} rad is too close to a pole of the spherical "
                f"system (defined for |beta| <= {self.max_elevation:.4g} rad)",
                s=s,
            )

    def to_operational(self, p: FloatArray) -> FloatArray:
        """Return ``y``, shape ``(3,)``, in [m], of ``p = [rho, beta, s]``."""
        rho, beta, s = as_floats(p, 3, "path coordinates p")
        self._check_distance(rho, "centre", s)
        self._check_elevation(beta, s)
        theta = self._theta(s)
        cb = math.cos(beta)
        u = [rho * cb * math.cos(theta), rho * cb * math.sin(theta), rho * math.sin(beta)]
        return self.center + self.rotation @ np.array(u)

    def _path_floats(self, y: list[float], s_hint: float | None) -> list[float]:
        """``[rho, beta, s]`` ([m], [rad], [rad]) of the point ``y`` ([m])."""
        u0, u1, u2 = self._to_local(y)
        planar = math.hypot(u0, u1)
        rho = math.hypot(planar, u2)
        self._check_distance(rho, "centre", s_hint)
        beta = math.atan2(u2, planar)
        self._check_elevation(beta, s_hint)
        s_raw = self.sigma * (math.atan2(u1, u0) - self.start_angle)
        return [rho, beta, nearest_branch(s_raw, s_hint, self.s_range)]

    def _directions(self, beta: float, s: float) -> tuple[float, float, float, float]:
        theta = self._theta(s)
        return math.cos(beta), math.sin(beta), math.cos(theta), math.sin(theta)

    def _jacobian_flat(self, p: list[float]) -> list[float]:
        """``J1 = dy/d[rho, beta, s]``, row-major; columns [-], [m/rad], [m/rad]."""
        rho, beta, s = p
        cb, sb, ct, st = self._directions(beta, s)
        sr = self.sigma * rho
        columns = ((cb * ct, cb * st, sb), (-rho * sb * ct, -rho * sb * st, rho * cb),
                   (-sr * cb * st, sr * cb * ct, 0.0))
        rotated = [self._rotate(*column) for column in columns]  # R times each column
        return [rotated[j][i] for i in range(3) for j in range(3)]

    def _drift_floats(self, p: list[float], pd: list[float]) -> list[float]:
        """``J1dot @ pd`` in [m/s^2], ``p = [rho, beta, s]``, ``pd = [rhod, betad, sd]``.

        With ``a(beta, theta)`` the unit direction and ``thetad = sigma sd``:
        ``2 rhod (a_beta betad + a_theta thetad) + rho (a_bb betad^2
        + 2 a_bt betad thetad + a_tt thetad^2)``, rotated by ``R``.
        """
        rho, beta, s = p
        rhod, betad, sd = pd
        cb, sb, ct, st = self._directions(beta, s)
        thd = self.sigma * sd
        a_b = (-sb * ct, -sb * st, cb)
        a_t = (-cb * st, cb * ct, 0.0)
        a_bb = (-cb * ct, -cb * st, -sb)
        a_bt = (sb * st, -sb * ct, 0.0)
        a_tt = (-cb * ct, -cb * st, 0.0)
        bb, bt, tt = betad * betad, 2.0 * betad * thd, thd * thd
        local = [
            2.0 * rhod * (a_b[k] * betad + a_t[k] * thd)
            + rho * (a_bb[k] * bb + a_bt[k] * bt + a_tt[k] * tt)
            for k in range(3)
        ]
        return self._rotate(*local)
