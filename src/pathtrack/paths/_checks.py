"""Light input checks for the per-call methods of the path coordinate systems.

They raise the same :class:`~pathtrack.ShapeError` messages as
:func:`pathtrack.arrays.as_vector` at a fraction of its cost, and hand back
Python floats for the scalar arithmetic that follows.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from pathtrack.exceptions import PathDefinitionError, ShapeError
from pathtrack.paths.base import PathCoordinates
from pathtrack.robot.spaces import OperationalSpace


def as_floats(value: npt.ArrayLike, size: int, name: str) -> list[float]:
    """Return ``value`` as a list of ``size`` finite floats.

    Raises:
        ShapeError: If the shape is not ``(size,)`` or an entry is not finite.
    """
    array = np.asarray(value, dtype=float)
    if array.shape != (size,):
        raise ShapeError(f"{name} must have shape ({size},), got shape {array.shape}")
    out = array.tolist()
    if not all(map(math.isfinite, out)):
        raise ShapeError(f"{name} must be finite, got {array}")
    return out


def check_position_system(position: object, space: OperationalSpace) -> None:
    """Raise :class:`~pathtrack.PathDefinitionError` unless ``position`` is a system in ``space``.

    Args:
        position: What the caller passed as the position system.
        space: The operational space it must map to.
    """
    if not (isinstance(position, PathCoordinates) and position.space is space):
        got = getattr(getattr(position, "space", None), "value", type(position).__name__)
        raise PathDefinitionError(
            f"position must be PathCoordinates in the {space.value!r} space, got {got!r}"
        )
