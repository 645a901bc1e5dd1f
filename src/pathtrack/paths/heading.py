"""Planar position plus heading: path coordinates in the PLANAR_HEADING space.

``p = [x_pos, e_phi, s]`` (m = 3) with ``[x_pos, s]`` from a planar
:class:`~pathtrack.paths.PathCoordinates` and

.. math::
    \\phi = \\mathrm{wrap}(\\phi_d(s) + e_\\phi), \\qquad
    e_\\phi = \\mathrm{wrap}(\\phi - \\phi_d(s)) \\in (-\\pi, \\pi],

so ``y = [position (2), phi]`` with ``phi`` in (-pi, pi]. The desired heading
``phi_d(s)`` is constant or blended between key headings with the quintic
smoothstep of :mod:`pathtrack.paths._smoothstep` (C^2, zero rate at the keys).
The desired path is ``[x_pos, e_phi] == [x_pos_desired, 0]``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray, frozen
from pathtrack.exceptions import PathDefinitionError, PathDomainError, ShapeError
from pathtrack.paths._checks import as_floats, check_position_system
from pathtrack.paths._kernels import KernelCoordinates
from pathtrack.paths._smoothstep import KeySchedule, increments
from pathtrack.paths.base import PathCoordinates
from pathtrack.robot.spaces import OperationalSpace, wrap_angle


class HeadingCoordinates(KernelCoordinates):
    """Path coordinates of a planar position and a heading.

    Args:
        position: Path coordinates of the tool position, in PLANAR space
            (``[x_pos, s]``); it sets ``s``, its unit, range and domain.
        heading: The desired heading ``phi_d`` in [rad]: a float (constant) or
            a pair ``(s_keys, angles)`` of shapes ``(K,)`` and ``(K,)``, keys
            strictly increasing in ``s``'s unit. Key angles are blended as given
            (not wrapped): ``0 -> 3 pi / 2`` turns by +270 deg, ``0 -> -pi / 2``
            by -90 deg.

    Attributes:
        s_keys, angles: The heading keys, shape ``(K,)`` (one key for a constant heading).

    Example:
        >>> from pathtrack.paths import PolarCircle
        >>> tool = HeadingCoordinates(PolarCircle([0.4, 0.0], 0.1), ([0.0, 6.28], [0.0, 1.0]))
        >>> y = tool.path_point(1.0)     # [x, y, phi]
    """

    def __init__(
        self,
        position: PathCoordinates,
        heading: float | tuple[npt.ArrayLike, npt.ArrayLike],
    ) -> None:
        check_position_system(position, OperationalSpace.PLANAR)
        if isinstance(heading, tuple) and len(heading) == 2:
            s_keys, angles = heading
        elif isinstance(heading, numbers.Real):
            s_keys, angles = [position.s_range[0]], [heading]
        else:
            raise PathDefinitionError(
                "heading must be a float or a pair (s_keys, angles), got "
                f"{type(heading).__name__} {heading!r}"
            )
        self._schedule = KeySchedule(s_keys, "heading keys")
        K = self._schedule.size
        phi = np.array(angles, dtype=float)
        if phi.shape != (K,):
            raise ShapeError(f"heading angles must have shape ({K},) like s_keys, got {phi.shape}")
        if not np.all(np.isfinite(phi)):
            raise ShapeError(f"heading angles must be finite, got {phi.tolist()}")
        self.s_keys = self._schedule.s_keys
        self.angles = frozen(phi)
        self._angles = phi.tolist()
        self._steps = increments(phi).tolist()
        self.space = OperationalSpace.PLANAR_HEADING
        self.position = position
        self.x_desired = frozen([float(position.x_desired[0]), 0.0])
        self.s_range = position.s_range
        self.s_unit = position.s_unit
        self.s_domain = position.s_domain

    def heading_profile(self, s: float) -> tuple[float, float, float]:
        """Return ``phi_d(s)`` [rad], ``dphi_d/ds`` [rad/unit] and ``d2phi_d/ds2`` [rad/unit^2]."""
        i, sigma, d_sigma, dd_sigma = self._schedule.locate(s)
        step = self._steps[i]
        return self._angles[i] + sigma * step, d_sigma * step, dd_sigma * step

    def to_operational(self, p: FloatArray) -> FloatArray:
        """Return ``y = [position, wrap(phi_d(s) + e_phi)]``, shape ``(3,)``."""
        x, e, s = as_floats(p, 3, "path coordinates p")
        if not -math.pi < e <= math.pi:
            raise PathDomainError(
                f"heading error e_phi = {e:.6g} rad is outside (-pi, pi]", s=s
            )
        y = self.position.to_operational(np.array([x, s]))
        return np.array([y[0], y[1], wrap_angle(self.heading_profile(s)[0] + e)])

    def _path_floats(self, y: list[float], s_hint: float | None) -> list[float]:
        """``p = [x_pos, e_phi, s]`` of ``y = [position, phi]`` (phi any finite angle)."""
        x, s = self.position._path_floats(y[:2], s_hint)
        return [x, wrap_angle(y[2] - self.heading_profile(s)[0]), s]

    def _jacobian_flat(self, p: list[float]) -> list[float]:
        """``J1``, row-major: ``[[J_pos x, 0, J_pos s], [0, 1, phi_d']]``."""
        x, _, s = p
        J = self.position._jacobian_flat([x, s])
        return [J[0], 0.0, J[1], J[2], 0.0, J[3], 0.0, 1.0, self.heading_profile(s)[1]]

    def _drift_floats(self, p: list[float], pd: list[float]) -> list[float]:
        """``J1dot @ pd = [position drift, phi_d'' sd^2]`` for ``p = [x_pos, e_phi, s]``."""
        x, _, s = p
        xd, _, sd = pd
        a = self.position._drift_floats([x, s], [xd, sd])
        return [a[0], a[1], self.heading_profile(s)[2] * sd * sd]
