"""Array aliases and the shape/unit glossary used in docstrings.

Glossary:
    nq: size of a configuration vector ``q`` (Pinocchio's ``model.nq``).
    nv: size of a joint velocity, acceleration or torque vector (``model.nv``).
    m: size of the operational space and of the path coordinates ``p = [x, s]``.
    y: operational point of the tool; planar ``(x, y)``, planar with heading
        ``(x, y, phi)``, 3-D position, or pose ``(position, quaternion xyzw)``.
    s, sd, sdd: path parameter and its first two time derivatives, in the
        path's own unit (arc length [m], or an angle [rad] for polar,
        cylindrical and spherical coordinates).

Stacked samples put the sample axis first: ``(N, nv)``; a grid of N+1 nodes is
``(N+1,)``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from pathtrack.exceptions import ShapeError

FloatArray = npt.NDArray[np.float64]


def as_vector(value: npt.ArrayLike, size: int, name: str) -> FloatArray:
    """Convert ``value`` to a finite float vector of the given size.

    Args:
        value: Anything ``np.asarray`` accepts.
        size: Expected length.
        name: Name used in the error message.

    Returns:
        A new float64 array of shape ``(size,)``.

    Raises:
        ShapeError: If the shape is not ``(size,)`` or an entry is not finite.
    """
    array = np.array(value, dtype=float)
    if array.shape != (size,):
        raise ShapeError(f"{name} must have shape ({size},), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ShapeError(f"{name} must be finite, got {array}")
    return array


def frozen(array: npt.ArrayLike) -> FloatArray:
    """Return a read-only float64 copy of ``array``."""
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out
