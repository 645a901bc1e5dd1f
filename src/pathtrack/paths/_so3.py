"""SO(3) helpers for the path coordinate systems: rotation checks and the right Jacobian.

The right Jacobian of ``Exp3`` (the one ``pin.Jexp3`` returns, which the
coordinate systems use) is

.. math::
    J_r(e) = I - a(\\theta) [e]_\\times + b(\\theta) [e]_\\times^2, \\quad
    a = \\frac{1 - \\cos\\theta}{\\theta^2}, \\quad
    b = \\frac{\\theta - \\sin\\theta}{\\theta^3}, \\quad \\theta = |e|,

so that ``Exp3(e + de) = Exp3(e) Exp3(J_r(e) de)`` to first order. Small angles
use the Taylor series of ``a`` and ``b`` in ``q = theta^2``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray
from pathtrack.exceptions import PathDefinitionError, ShapeError

#: Largest ``|R^T R - I|`` entry accepted before a rotation is re-orthonormalised.
ORTHONORMAL_TOL = 1e-6

_SERIES_Q = 0.25  # below theta = 0.5 rad the closed forms lose digits; use the series
# a(q) = sum (-1)^k q^k / (2k+2)!,  b(q) = sum (-1)^k q^k / (2k+3)!
_A = [(-1) ** k / math.factorial(2 * k + 2) for k in range(9)]
_B = [(-1) ** k / math.factorial(2 * k + 3) for k in range(9)]
_AQ = [(k + 1) * _A[k + 1] for k in range(8)]
_BQ = [(k + 1) * _B[k + 1] for k in range(8)]


def as_rotation(value: npt.ArrayLike, name: str) -> FloatArray:
    """Return ``value`` as a proper rotation matrix, shape ``(3, 3)``.

    Entries within :data:`ORTHONORMAL_TOL` of an orthonormal matrix are snapped
    to the nearest rotation (polar decomposition), so that inverse maps built on
    ``R^T`` are exact.

    Raises:
        ShapeError: If the shape is not ``(3, 3)`` or an entry is not finite.
        PathDefinitionError: If the matrix is not orthonormal or is a reflection.
    """
    R = np.array(value, dtype=float)
    if R.shape != (3, 3):
        raise ShapeError(f"{name} must have shape (3, 3), got shape {R.shape}")
    if not np.all(np.isfinite(R)):
        raise ShapeError(f"{name} must be finite, got {R.tolist()}")
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if err > ORTHONORMAL_TOL:
        raise PathDefinitionError(
            f"{name} must be a rotation matrix (orthonormal columns); got max |R^T R - I| "
            f"= {err:.3g}, expected <= {ORTHONORMAL_TOL:g}"
        )
    det = float(np.linalg.det(R))
    if det < 0:
        raise PathDefinitionError(
            f"{name} must be a proper rotation (det +1), got det {det:.6g} (a reflection)"
        )
    U, _, Vt = np.linalg.svd(R)
    return U @ Vt


def _horner(coefficients: list[float], q: float) -> float:
    out = 0.0
    for c in reversed(coefficients):
        out = out * q + c
    return out


def jacobian_coefficients(q: float) -> tuple[float, float, float, float]:
    """Return ``(a, b, da/dq, db/dq)`` of :math:`J_r` at ``q = theta^2`` [rad^2]."""
    if q < _SERIES_Q:
        return _horner(_A, q), _horner(_B, q), _horner(_AQ, q), _horner(_BQ, q)
    th = math.sqrt(q)
    sn = math.sin(th)
    one_minus_cos = 2.0 * math.sin(0.5 * th) ** 2
    a = one_minus_cos / q
    b = (th - sn) / (q * th)
    a_q = (th * sn - 2.0 * one_minus_cos) / (2.0 * q * q)
    b_q = (th * one_minus_cos - 3.0 * (th - sn)) / (2.0 * q * q * th)
    return a, b, a_q, b_q


def _rate_coefficients(q: float) -> tuple[float, float, float]:
    """Return ``(b, da/dq, db/dq)`` of :func:`jacobian_coefficients`, the same floats
    (its Horner steps, unrolled: ``c0 + q (c1 + q (...))``)."""
    if q < _SERIES_Q:
        B, AQ, BQ = _B, _AQ, _BQ
        b = B[0] + q * (B[1] + q * (B[2] + q * (B[3] + q * (B[4] + q * (
            B[5] + q * (B[6] + q * (B[7] + q * B[8])))))))
        a_q = AQ[0] + q * (AQ[1] + q * (AQ[2] + q * (AQ[3] + q * (
            AQ[4] + q * (AQ[5] + q * (AQ[6] + q * AQ[7]))))))
        b_q = BQ[0] + q * (BQ[1] + q * (BQ[2] + q * (BQ[3] + q * (
            BQ[4] + q * (BQ[5] + q * (BQ[6] + q * BQ[7]))))))
        return b, a_q, b_q
    _, b, a_q, b_q = jacobian_coefficients(q)
    return b, a_q, b_q


def cross(u: list[float], v: list[float]) -> list[float]:
    """Return ``u x v`` for 3-vectors given as sequences of floats (faster than np.cross)."""
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def right_jacobian_rate(e: Sequence[float], ed: Sequence[float]) -> list[float]:
    """Return ``(d/dt J_r(e)) @ ed`` for ``e`` moving at ``ed``, shape ``(3,)``.

    .. math::
        \\dot J_r \\dot e = -\\dot a \\, e \\times \\dot e
        + \\dot b \\, e \\times (e \\times \\dot e)
        + b \\, \\dot e \\times (e \\times \\dot e),
        \\qquad \\dot a = 2 a_q \\, e \\cdot \\dot e, \\;
        \\dot b = 2 b_q \\, e \\cdot \\dot e.

    Args:
        e: Rotation vector, shape ``(3,)``, in [rad].
        ed: Its time derivative, shape ``(3,)``, in [rad/s].

    Returns:
        The product as three floats, in [rad/s^2].
    """
    e0, e1, e2 = float(e[0]), float(e[1]), float(e[2])
    d0, d1, d2 = float(ed[0]), float(ed[1]), float(ed[2])
    b, a_q, b_q = _rate_coefficients(e0 * e0 + e1 * e1 + e2 * e2)
    qd = 2.0 * (e0 * d0 + e1 * d1 + e2 * d2)
    x0, x1, x2 = e1 * d2 - e2 * d1, e2 * d0 - e0 * d2, e0 * d1 - e1 * d0  # e x ed
    ad, bd = a_q * qd, b_q * qd
    return [
        -ad * x0 + bd * (e1 * x2 - e2 * x1) + b * (d1 * x2 - d2 * x1),
        -ad * x1 + bd * (e2 * x0 - e0 * x2) + b * (d2 * x0 - d0 * x2),
        -ad * x2 + bd * (e0 * x1 - e1 * x0) + b * (d0 * x1 - d1 * x0),
    ]
