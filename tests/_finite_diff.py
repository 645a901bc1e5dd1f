"""Central finite differences on manifolds, for checking hand-written derivatives."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def numerical_jacobian(
    f: Callable[[np.ndarray], np.ndarray],
    x0: np.ndarray,
    *,
    eps: float = 1e-6,
    integrate: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    difference: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    tangent_dim: int | None = None,
) -> np.ndarray:
    """Return the central-difference Jacobian of ``f`` at ``x0``.

    ``integrate(x, dx)`` moves the input along a tangent vector and
    ``difference(y0, y1)`` measures the output's change (both default to + and -).
    """
    integrate = integrate or (lambda x, dx: x + dx)
    difference = difference or (lambda a, b: b - a)
    n = tangent_dim if tangent_dim is not None else x0.size
    columns = []
    for k in range(n):
        e = np.zeros(n)
        e[k] = eps
        y_plus = f(integrate(x0, e))
        y_minus = f(integrate(x0, -e))
        columns.append(difference(y_minus, y_plus) / (2 * eps))
    return np.stack(columns, axis=-1)


def assert_close(actual, expected, *, rtol: float, atol: float, what: str) -> None:
    """Assert ``actual`` ~ ``expected`` with a message that shows the worst entry."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    err = np.abs(actual - expected)
    bound = atol + rtol * np.abs(expected)
    if not np.all(err <= bound):
        k = np.unravel_index(np.argmax(err - bound), err.shape)
        raise AssertionError(
            f"{what}: worst entry {k}: {actual[k]!r} vs {expected[k]!r} "
            f"(|diff| {err[k]:.3e} > {bound[k]:.3e})"
        )
