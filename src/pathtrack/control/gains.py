"""Feedback gains of the controllers (eqs 20 and 23)."""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray
from pathtrack.exceptions import ShapeError


@dataclasses.dataclass(frozen=True)
class TrackingGains:
    """Gains of eqs (20) and (23).

    Attributes:
        kp: Proportional gain on ``x_d - x``: a scalar or an ``(m-1, m-1)``
            matrix, in [1/s^2].
        kv: Derivative gain on ``-xd``, scalar or matrix, in [1/s].
        ki: Integral gain, scalar or matrix, in [1/s^3]. The paper's eq (20)
            is a PID law; the integral removes the slowly varying error that
            friction unknown to the controller leaves (with Kp = 1e4, Kv = 200
            the paper's friction leaves 1.52 mm without it, 1.45 mm with it).
        ks: Gain of the ``sd^2`` feedback of eq (23), in [1/(path unit)].
    """

    kp: float | FloatArray = 1e4
    kv: float | FloatArray = 200.0
    ki: float | FloatArray = 1e5
    ks: float = 20.0

    def as_dict(self) -> dict[str, object]:
        """Return the gains as JSON-ready values."""
        return {k: np.asarray(v).tolist() for k, v in dataclasses.asdict(self).items()}


def gain_matrix(value: float | npt.ArrayLike, dim: int, name: str) -> FloatArray:
    """Return a gain given as a scalar, a diagonal or a matrix as a ``(dim, dim)`` matrix."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        return np.eye(dim) * float(array)
    if array.shape == (dim,):
        return np.diag(array)
    if array.shape != (dim, dim):
        raise ShapeError(f"gain {name} must be a scalar, ({dim},) or ({dim}, {dim}); "
                         f"got shape {array.shape}")
    return array
