"""Small dense linear algebra without numpy.linalg's per-call Python overhead.

``numpy.linalg.inv`` spends most of its ~3 us on a 2x2 matrix in Python-level
checks and an ``errstate`` context; the control loop calls it twice per step.
These helpers call the same LAPACK-backed ufunc directly and leave singular
input to the caller's finiteness check (the result is then non-finite, and
numpy warns "invalid value encountered in inv" once before the caller raises).
"""

from __future__ import annotations

import numpy as np

from pathtrack.arrays import FloatArray

try:  # numpy >= 2
    from numpy.linalg import _umath_linalg as _ufuncs
except ImportError:  # pragma: no cover - numpy 1.x
    from numpy.linalg import _umath_linalg as _ufuncs  # type: ignore[no-redef]

_INV = getattr(_ufuncs, "inv", None)
_SOLVE = getattr(_ufuncs, "solve", None)
_SOLVE1 = getattr(_ufuncs, "solve1", None)


def inv(A: FloatArray) -> FloatArray:
    """Return the inverse of a square float64 matrix (non-finite if singular)."""
    if _INV is None:  # pragma: no cover
        try:
            return np.linalg.inv(A)
        except np.linalg.LinAlgError:
            return np.full_like(A, np.nan)
    return _INV(A, signature="d->d")


def solve(A: FloatArray, B: FloatArray) -> FloatArray:
    """Return ``A^-1 B`` for a square float64 ``A`` and a vector or matrix ``B``.

    The result is non-finite if ``A`` is singular.
    """
    if B.ndim == 1:
        if _SOLVE1 is None:  # pragma: no cover
            return np.linalg.solve(A, B)
        return _SOLVE1(A, B, signature="dd->d")
    if _SOLVE is None:  # pragma: no cover
        return np.linalg.solve(A, B)
    return _SOLVE(A, B, signature="dd->d")
