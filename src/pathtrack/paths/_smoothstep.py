"""Key schedules along a path: quintic smoothstep blending between keys in ``s``.

In the segment ``s_i <= s <= s_{i+1}`` (length ``h_i``) a quantity moves from
key ``i`` to key ``i + 1`` by the fraction

.. math::
    \\sigma(\\tau) = 10 \\tau^3 - 15 \\tau^4 + 6 \\tau^5, \\qquad
    \\tau = (s - s_i) / h_i,

whose first and second derivatives vanish at both keys, so the blended
quantity is C^2 in ``s`` and its rate is zero at every key. Before the first
key and after the last one it stays at the end key.
"""

from __future__ import annotations

import bisect

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray, frozen
from pathtrack.exceptions import PathDefinitionError, ShapeError


class KeySchedule:
    """Where ``s`` falls among the keys, and the smoothstep fraction there.

    Args:
        s_keys: Path parameters of the keys, shape ``(K,)``, ``K >= 1``, strictly
            increasing, in the path's ``s`` unit.
        name: What the keys are, for error messages (e.g. ``"orientation keys"``).

    Attributes:
        s_keys: The keys, shape ``(K,)``, read-only.
    """

    def __init__(self, s_keys: npt.ArrayLike, name: str) -> None:
        keys = np.array(s_keys, dtype=float)
        if keys.ndim != 1 or keys.size < 1:
            raise ShapeError(f"{name}: s_keys must have shape (K,) with K >= 1, got {keys.shape}")
        if not np.all(np.isfinite(keys)):
            raise ShapeError(f"{name}: s_keys must be finite, got {keys.tolist()}")
        steps = np.diff(keys)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise PathDefinitionError(
                f"{name}: s_keys must be strictly increasing, got s_keys[{k}] = {keys[k]:.6g} "
                f">= s_keys[{k + 1}] = {keys[k + 1]:.6g}"
            )
        self.s_keys = frozen(keys)
        self._keys = keys.tolist()
        self._inv_h = (1.0 / steps).tolist()

    @property
    def size(self) -> int:
        """Number K of keys."""
        return len(self._keys)

    def locate(self, s: float) -> tuple[int, float, float, float]:
        """Return ``(i, sigma, dsigma/ds, d2sigma/ds2)`` at ``s``.

        The blended value is ``key_i + sigma (key_{i+1} - key_i)``; outside the
        keys ``sigma = 0`` and ``i`` is the end key (0 or K - 1).

        Args:
            s: Path parameter, in the path's unit.

        Returns:
            Segment index ``i``, the fraction ``sigma`` [-], and its first and
            second derivatives in [1/unit] and [1/unit^2].
        """
        keys = self._keys
        if s <= keys[0]:
            return 0, 0.0, 0.0, 0.0
        if s >= keys[-1]:
            return len(keys) - 1, 0.0, 0.0, 0.0
        i = bisect.bisect_right(keys, s) - 1
        inv_h = self._inv_h[i]
        tau = (s - keys[i]) * inv_h
        u = 1.0 - tau
        sigma = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        d_sigma = 30.0 * tau * tau * u * u * inv_h
        dd_sigma = 60.0 * tau * u * (1.0 - 2.0 * tau) * inv_h * inv_h
        return i, sigma, d_sigma, dd_sigma


def increments(values: FloatArray) -> FloatArray:
    """Return ``values[i+1] - values[i]`` along axis 0, padded with a zero row (shape kept)."""
    out = np.zeros_like(values)
    out[:-1] = np.diff(values, axis=0)
    return out
