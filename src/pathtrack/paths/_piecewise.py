"""Piecewise polynomials in local power form: Hermite construction, fast scalar evaluation.

Piece ``i`` covers ``[b_i, b_{i+1}]`` and holds coefficients ``a_ik`` of
``(s - b_i)^k``. Evaluation at one ``s`` is a ``bisect`` on the breaks and one
small matrix product (no scipy call), a few microseconds from Python.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from pathtrack.arrays import FloatArray


def hermite_coefficients(h: FloatArray, left: FloatArray, right: FloatArray) -> FloatArray:
    """Return the Hermite interpolants matching ``r`` derivatives at both ends of each piece.

    Args:
        h: Piece widths, shape ``(n,)``, all positive.
        left: Derivatives ``0 .. r-1`` at the left ends, shape ``(r, n, cols)``.
        right: The same at the right ends, shape ``(r, n, cols)``.

    Returns:
        Coefficients of ``(s - b_i)^k``, ``k = 0 .. 2r - 1``, shape ``(n, 2r, cols)``.
    """
    r = left.shape[0]
    # M[j, k] = d^j/dtau^j tau^k at tau = 1, for the normalised variable tau = (s - b_i) / h.
    M = np.array(
        [[math.perm(k, j) for k in range(2 * r)] for j in range(r)], dtype=float
    )  # (r, 2r)
    hp = h[None, :, None] ** np.arange(r)[:, None, None]  # (r, n, 1)
    fact = np.array([math.factorial(j) for j in range(r)], dtype=float)[:, None, None]
    low = left * hp / fact  # (r, n, cols): coefficients of tau^0 .. tau^(r-1)
    rhs = right * hp - np.einsum("jk,knc->jnc", M[:, :r], low)
    high = np.einsum("kj,jnc->knc", np.linalg.inv(M[:, r:]), rhs)  # tau^r .. tau^(2r-1)
    b = np.concatenate([low, high])  # (2r, n, cols), in tau
    scale = h[None, :, None] ** np.arange(2 * r)[:, None, None]
    return np.ascontiguousarray((b / scale).transpose(1, 0, 2))


class PiecewisePolynomial:
    """A piecewise polynomial of degree ``< D`` with ``cols`` output columns.

    Args:
        breaks: Piece boundaries, shape ``(n + 1,)``, strictly increasing.
        coefficients: Shape ``(n, D, cols)``, coefficients of ``(s - breaks[i])^k``.
        max_derivative: Highest derivative :meth:`evaluate` will be asked for.
    """

    def __init__(self, breaks: FloatArray, coefficients: FloatArray, max_derivative: int) -> None:
        n, D, cols = coefficients.shape
        self._breaks = [float(b) for b in breaks]
        self._last = len(self._breaks) - 2
        # blocks[i, j, k]: coefficient of (s - b_i)^k in the j-th derivative on piece i.
        blocks = np.zeros((n, max_derivative + 1, D, cols))
        for j in range(max_derivative + 1):
            for k in range(D - j):
                blocks[:, j, k] = coefficients[:, k + j] * math.perm(k + j, j)
        blocks.setflags(write=False)
        self._blocks = blocks
        self._exponents = np.arange(D, dtype=float)

    def evaluate(self, s: float, nder: int) -> FloatArray:
        """Return the value and derivatives ``0 .. nder`` at ``s``, shape ``(nder + 1, cols)``.

        ``s`` outside the breaks extrapolates the end piece.
        """
        i = bisect.bisect_right(self._breaks, s) - 1
        i = 0 if i < 0 else (self._last if i > self._last else i)
        return ((s - self._breaks[i]) ** self._exponents) @ self._blocks[i, : nder + 1]
