"""PathCoordinates: the paper's curvilinear frame around one desired path (Section II-A).

A path coordinate system maps an operational point ``y`` (the paper's ``q``)
to path coordinates ``p = [x, s]``: ``s`` runs along the path, the ``m - 1``
components ``x`` are normal to it, and the desired path is ``x == x_desired``
(eq 3). Velocities are tangent vectors of the operational space, so

.. math::
    \\dot y = J_1(p) \\dot p, \\qquad
    \\ddot y = J_1(p) \\ddot p + \\dot J_1 \\dot p,

with ``J1 = dy/dp`` from :meth:`PathCoordinates.jacobian` and ``J1dot pdot``
from :meth:`PathCoordinates.drift`.
"""

from __future__ import annotations

import abc
import math

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray, as_vector
from pathtrack.exceptions import PathDomainError
from pathtrack.paths._arguments import KeepsArguments
from pathtrack.robot.spaces import OperationalSpace


class PathCoordinates(KeepsArguments, abc.ABC):
    """Base class of the path coordinate systems.

    Subclasses set, in ``__init__``:

    Attributes:
        space: The operational space ``y`` lives in.
        x_desired: The desired normal components, shape ``(m - 1,)``.
        s_range: ``(s0, sf)``, the stretch of the path to travel, ``s0 < sf``,
            in :attr:`s_unit`.
        s_unit: ``"m"`` (arc length) or ``"rad"`` (an angle).
        s_domain: ``(lo, hi)``, where the coordinates are defined (contains
            ``s_range``; ``(-inf, inf)`` for periodic systems such as a circle).
    """

    space: OperationalSpace
    x_desired: FloatArray
    s_range: tuple[float, float]
    s_unit: str = "m"
    s_domain: tuple[float, float] = (-math.inf, math.inf)

    @property
    def dim(self) -> int:
        """Size m of ``p = [x, s]`` (and of the operational tangent space)."""
        return self.space.dim

    @property
    def length(self) -> float:
        """``sf - s0``, in :attr:`s_unit`."""
        return self.s_range[1] - self.s_range[0]

    # ---------------------------------------------------------------- contract
    @abc.abstractmethod
    def to_operational(self, p: FloatArray) -> FloatArray:
        """Map path coordinates to the operational point, eq (5).

        Args:
            p: Path coordinates ``[x, s]``, shape ``(m,)``.

        Returns:
            The operational point ``y``, shape ``(space.point_size,)``.

        Raises:
            PathDomainError: If ``s`` is outside :attr:`s_domain` or ``x`` is
                where the system is singular.
        """

    @abc.abstractmethod
    def to_path(self, y: FloatArray, s_hint: float | None = None) -> FloatArray:
        """Map an operational point to path coordinates, continuous in ``s``.

        Args:
            y: Operational point, shape ``(space.point_size,)``.
            s_hint: The ``s`` of the previous call. The returned ``s`` is the
                branch nearest to it: a full turn of a circle runs ``s`` past
                ``pi`` without a jump, and near a self-approach of a curve the
                previous branch wins. None searches the whole of
                :attr:`s_range`.

        Returns:
            ``p = [x, s]``, shape ``(m,)``.

        Raises:
            PathDomainError: If ``y`` is where the system is not defined (the
                centre of a polar system, beyond a curve's ends).
        """

    @abc.abstractmethod
    def jacobian(self, p: FloatArray) -> FloatArray:
        """Return ``J1 = dy/dp``, shape ``(m, m)``, eq (7)'s ``J1``."""

    @abc.abstractmethod
    def drift(self, p: FloatArray, pd: FloatArray) -> FloatArray:
        """Return ``J1dot @ pd``, shape ``(m,)``.

        Args:
            p: Path coordinates, shape ``(m,)``.
            pd: Their time derivative, shape ``(m,)``.
        """

    def frame(self, y: FloatArray, s_hint: float | None = None) -> tuple[FloatArray, FloatArray]:
        """Return ``(p, J1)`` at the operational point ``y``: :meth:`to_path` and
        :meth:`jacobian` in one call (the control loop's entry).

        Args:
            y: Operational point, shape ``(space.point_size,)``.
            s_hint: As for :meth:`to_path`.

        Returns:
            ``p``, shape ``(m,)``, and ``J1 = dy/dp`` there, shape ``(m, m)``.
        """
        p = self.to_path(y, s_hint)
        return p, self.jacobian(p)

    # ------------------------------------------------------------ float kernels
    # Unchecked versions of the contract on Python floats, for the package's hot
    # paths: composite systems (pose, heading) call their position system's, and
    # PathDynamics calls ``_frame_floats`` and ``_drift_floats``. The defaults go
    # through the public methods; the shipped families (see
    # ``_kernels.KernelCoordinates``) are written as these kernels, and their
    # public methods check input and convert.
    def _path_floats(self, y: list[float], s_hint: float | None) -> list[float]:
        """:meth:`to_path` on a list of floats (no shape or finiteness check)."""
        return self.to_path(np.array(y), s_hint).tolist()

    def _jacobian_flat(self, p: list[float]) -> list[float]:
        """:meth:`jacobian` on a list of floats, row-major, ``m * m`` floats."""
        return self.jacobian(np.array(p)).ravel().tolist()

    def _drift_floats(self, p: list[float], pd: list[float]) -> list[float]:
        """:meth:`drift` on lists of floats."""
        return self.drift(np.array(p), np.array(pd)).tolist()

    def _frame_floats(self, y: list[float], s_hint: float | None) -> tuple[list[float], FloatArray]:
        """:meth:`frame` on a list of floats: ``p`` as floats, ``J1`` as an ``(m, m)`` array."""
        p = self._path_floats(y, s_hint)
        m = len(p)
        return p, np.array(self._jacobian_flat(p)).reshape(m, m)

    # ------------------------------------------------------------------ helpers
    def path_point(self, s: float) -> FloatArray:
        """Return the operational point of the desired path at ``s``."""
        return self.to_operational(np.append(self.x_desired, s))

    def desired(self, s: float) -> FloatArray:
        """Return ``p = [x_desired, s]``, shape ``(m,)``."""
        return np.append(self.x_desired, s)

    def check_point(self, y: npt.ArrayLike) -> FloatArray:
        """Return ``y`` as a float vector of the space's point size (ShapeError otherwise)."""
        return as_vector(y, self.space.point_size, "operational point y")

    def check_p(self, p: npt.ArrayLike) -> FloatArray:
        """Return ``p`` as a float vector of size m (ShapeError otherwise)."""
        return as_vector(p, self.dim, "path coordinates p")

    def check_s(self, s: float) -> None:
        """Raise :class:`PathDomainError` if ``s`` is outside :attr:`s_domain`."""
        lo, hi = self.s_domain
        if not lo <= s <= hi:
            raise PathDomainError(
                f"s = {s:.6g} {self.s_unit} is outside the domain [{lo:.6g}, {hi:.6g}] "
                f"of {type(self).__name__} (path s_range {self.s_range})",
                s=s,
            )

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(space={self.space.value}, s_range={self.s_range}, "
            f"x_desired={np.array2string(self.x_desired, precision=4)})"
        )
