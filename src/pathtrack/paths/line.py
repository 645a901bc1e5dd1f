"""Cartesian coordinates along a straight line segment, in the plane or in 3-D space.

``s`` is the arc length from ``start`` (in [m]) and ``x`` the offsets along fixed
orthonormal normals:

.. math::
    y = y_0 + s \\, t + N x, \\qquad t = (y_1 - y_0) / L,

with ``N = [n]`` (2-D, ``n`` the left normal: ``t`` turned by +90 deg) or
``N = [n_1, n_2]`` (3-D, ``(n_1, n_2, t)`` a right-handed orthonormal frame).
The desired path is ``x == 0``. ``J1 = [N, t]`` is constant and the drift is zero.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray, as_vector, frozen
from pathtrack.exceptions import PathDefinitionError, ShapeError
from pathtrack.paths._checks import as_floats
from pathtrack.paths._frames import first_normal
from pathtrack.paths._kernels import KernelCoordinates
from pathtrack.robot.spaces import OperationalSpace

#: Default ``extension`` as a fraction of the length.
DEFAULT_EXTENSION = 0.1


def check_extension(extension: float | None, length: float) -> float:
    """Return the extension beyond each end of a path of ``length`` [m] (default 10 %)."""
    if extension is None:
        return DEFAULT_EXTENSION * length
    ext = float(extension)
    if not (math.isfinite(ext) and ext >= 0.0):
        raise PathDefinitionError(f"extension must be finite and >= 0 m, got {extension}")
    return ext


class StraightLine(KernelCoordinates):
    """Path coordinates along the segment from ``start`` to ``end``.

    Args:
        start: First point, shape ``(2,)`` (PLANAR space) or ``(3,)`` (POSITION), in [m].
        end: Last point, same shape, in [m].
        extension: How far beyond each end the coordinates stay defined, in [m];
            ``s_domain = (-extension, L + extension)``. Default 10 % of ``L``.
        normal: 3-D only: direction of the first normal ``n1``, shape ``(3,)``
            (its component along the line is removed). Default: the world axis
            least aligned with the line, made perpendicular to it.

    Attributes:
        start, end: Shape ``(d,)``, read-only.
        tangent: Unit direction ``t``, shape ``(d,)``, read-only.
        normals: ``N``, shape ``(d, d - 1)``, read-only.

    Example:
        >>> line = StraightLine([0.3, -0.1], [0.5, 0.2])
        >>> p = line.to_path([0.4, 0.05])     # [lateral offset, arc length]
    """

    def __init__(
        self,
        start: npt.ArrayLike,
        end: npt.ArrayLike,
        *,
        extension: float | None = None,
        normal: npt.ArrayLike | None = None,
    ) -> None:
        shape = np.shape(start)
        if shape not in ((2,), (3,)):
            raise ShapeError(f"line start must have shape (2,) or (3,), got shape {shape}")
        d = shape[0]
        y0 = as_vector(start, d, "line start")
        y1 = as_vector(end, d, f"line end (same size as start, {d})")
        length = float(np.linalg.norm(y1 - y0))
        if not length > 0.0:
            raise PathDefinitionError(
                f"line start and end coincide ({y0.tolist()}): a line needs a positive length"
            )
        t = (y1 - y0) / length
        if d == 2:
            if normal is not None:
                raise PathDefinitionError("normal is only used by 3-D lines; got a 2-D start")
            N = np.array([[-t[1]], [t[0]]])
        else:
            n1 = first_normal(t, normal)
            N = np.column_stack([n1, np.cross(t, n1)])
        self.space = OperationalSpace.PLANAR if d == 2 else OperationalSpace.POSITION
        self.start, self.end = frozen(y0), frozen(y1)
        self.tangent, self.normals = frozen(t), frozen(N)
        self.x_desired = frozen(np.zeros(d - 1))
        self.s_range = (0.0, length)
        ext = check_extension(extension, length)
        self.extension = ext
        self.s_domain = (-ext, length + ext)
        self._J = frozen(np.column_stack([N, t]))
        self._d = d
        self._start_list = y0.tolist()
        self._columns = self._J.T.tolist()  # N's columns, then t
        self._J_flat = self._J.ravel().tolist()

    def _check(self, p: npt.ArrayLike) -> FloatArray:
        values = as_floats(p, self._d, "path coordinates p")
        self.check_s(values[-1])
        return np.array(values)

    def to_operational(self, p: FloatArray) -> FloatArray:
        """Return ``y = start + N x + s t``, shape ``(d,)``, in [m]."""
        return self.start + self._J @ self._check(p)

    def _path_floats(self, y: list[float], s_hint: float | None) -> list[float]:
        """``p = [x, s]`` in [m] of ``y`` (``s_hint`` is not needed: one branch)."""
        d = [a - b for a, b in zip(y, self._start_list, strict=True)]
        p = [sum(c * e for c, e in zip(column, d, strict=True)) for column in self._columns]
        self.check_s(p[-1])
        return p

    def _jacobian_flat(self, p: list[float]) -> list[float]:
        """``J1 = [N, t]``, row-major, [-]."""
        self.check_s(p[-1])
        return list(self._J_flat)

    def _drift_floats(self, p: list[float], pd: list[float]) -> list[float]:
        """``J1dot @ pd = 0``, in [m/s^2]."""
        self.check_s(p[-1])
        return [0.0] * self._d
