"""Path coordinate families written as float kernels.

A :class:`KernelCoordinates` subclass implements the unchecked kernels of
:class:`~pathtrack.paths.PathCoordinates` (``_path_floats``, ``_jacobian_flat``,
``_drift_floats``) on Python floats; this class builds the public methods on
them: check the input's shape and finiteness once, run the kernel, return
arrays. Composite systems call the kernels of their position system directly,
so a pose or heading evaluation checks and converts its input once, not at
every level (the control loop's cost is mostly such per-call overhead).
"""

from __future__ import annotations

import abc

import numpy as np

from pathtrack.arrays import FloatArray
from pathtrack.paths._checks import as_floats
from pathtrack.paths.base import PathCoordinates


class KernelCoordinates(PathCoordinates):
    """Base of the shipped families: public methods = input check + float kernel."""

    # The kernels: inputs already checked for shape and finiteness; domain checks
    # (the centre of a circle, beyond a curve's ends) belong in them.
    @abc.abstractmethod
    def _path_floats(self, y: list[float], s_hint: float | None) -> list[float]:
        """Return ``p = [x, s]`` of the operational point ``y``.

        Args:
            y: ``space.point_size`` floats.
            s_hint: As for :meth:`PathCoordinates.to_path`.

        Raises:
            PathDomainError: Where the coordinates are undefined.
        """

    @abc.abstractmethod
    def _jacobian_flat(self, p: list[float]) -> list[float]:
        """Return ``J1 = dy/dp`` at ``p`` (m floats), row-major: ``m * m`` floats."""

    @abc.abstractmethod
    def _drift_floats(self, p: list[float], pd: list[float]) -> list[float]:
        """Return ``J1dot @ pd`` (m floats) at ``p`` moving at ``pd`` (m floats each)."""

    def to_path(self, y: FloatArray, s_hint: float | None = None) -> FloatArray:
        """Map an operational point to ``p = [x, s]`` (see :meth:`PathCoordinates.to_path`)."""
        return np.array(self._path_floats(self._point(y), s_hint))

    def jacobian(self, p: FloatArray) -> FloatArray:
        """Return ``J1 = dy/dp``, shape ``(m, m)`` (see :meth:`PathCoordinates.jacobian`)."""
        m = self.dim
        return np.array(self._jacobian_flat(as_floats(p, m, "path coordinates p"))).reshape(m, m)

    def drift(self, p: FloatArray, pd: FloatArray) -> FloatArray:
        """Return ``J1dot @ pd``, shape ``(m,)`` (see :meth:`PathCoordinates.drift`)."""
        m = self.dim
        return np.array(self._drift_floats(as_floats(p, m, "path coordinates p"),
                                           as_floats(pd, m, "path velocity pd")))

    def frame(self, y: FloatArray, s_hint: float | None = None) -> tuple[FloatArray, FloatArray]:
        """Return ``(p, J1)`` at ``y`` with one input check (see :meth:`PathCoordinates.frame`)."""
        p, J1 = self._frame_floats(self._point(y), s_hint)
        return np.array(p), J1

    def _point(self, y: FloatArray) -> list[float]:
        return as_floats(y, self.space.point_size, "operational point y")
