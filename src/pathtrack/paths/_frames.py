"""Normal frames of curves: a deterministic first normal, rotation-minimising frames, twists."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray, as_vector
from pathtrack.exceptions import PathDefinitionError

#: A given normal must keep at least this fraction of its length once its
#: component along the tangent is removed.
_MIN_PERPENDICULAR = 1e-6


def first_normal(tangent: FloatArray, normal: npt.ArrayLike | None) -> FloatArray:
    """Return a unit vector perpendicular to the unit ``tangent`` (3-D), shape ``(3,)``.

    Args:
        tangent: Unit tangent, shape ``(3,)``.
        normal: A preferred direction, shape ``(3,)``: its component along the
            tangent is removed and the rest normalised. None picks the world axis
            least aligned with the tangent (first such axis on ties) instead.

    Raises:
        ShapeError: If ``normal`` is not a finite 3-vector.
        PathDefinitionError: If ``normal`` is (nearly) parallel to the tangent.
    """
    if normal is None:
        axis = np.zeros(3)
        axis[int(np.argmin(np.abs(tangent)))] = 1.0
        n = axis - (axis @ tangent) * tangent
        return n / np.linalg.norm(n)
    given = as_vector(normal, 3, "normal")
    size = float(np.linalg.norm(given))
    n = given - (given @ tangent) * tangent
    rest = float(np.linalg.norm(n))
    if not rest > _MIN_PERPENDICULAR * size:
        raise PathDefinitionError(
            f"normal {given.tolist()} must not be parallel to the path tangent "
            f"{np.round(tangent, 12).tolist()} (or zero)"
        )
    return n / rest


def double_reflection(points: FloatArray, tangents: FloatArray, r0: FloatArray) -> FloatArray:
    """Propagate a normal along sampled points: Wang, Juttler, Zheng, Liu (2008).

    The double reflection method approximates the rotation-minimising frame
    (no twist about the tangent) to fourth order in the sample spacing, and
    keeps every normal a unit vector exactly perpendicular to its tangent.

    Args:
        points: Curve points, shape ``(M, 3)``, in [m].
        tangents: Unit tangents there, shape ``(M, 3)``.
        r0: Unit normal at ``points[0]``, perpendicular to ``tangents[0]``, shape ``(3,)``.

    Returns:
        The normals, shape ``(M, 3)``.
    """
    out = np.empty_like(points)
    r = np.asarray(r0, dtype=float)
    out[0] = r
    for i in range(len(points) - 1):
        v1 = points[i + 1] - points[i]
        c1 = v1 @ v1
        r_l = r - (2.0 / c1) * (v1 @ r) * v1
        t_l = tangents[i] - (2.0 / c1) * (v1 @ tangents[i]) * v1
        v2 = tangents[i + 1] - t_l
        c2 = v2 @ v2
        r = r_l - (2.0 / c2) * (v2 @ r_l) * v2 if c2 > 1e-300 else r_l
        # Remove roundoff drift so that every normal stays unit and perpendicular.
        r = r - (r @ tangents[i + 1]) * tangents[i + 1]
        r = r / np.linalg.norm(r)
        out[i + 1] = r
    return out


def rmf_data(normals: FloatArray, derivs: FloatArray) -> FloatArray:
    """Return ``n, n', n''`` of a rotation-minimising frame's normal at curve nodes.

    For a unit-speed curve the normal turns only about the binormal:
    ``n' = -(c'' . n) c'`` and ``n'' = -(c''' . n) c' - (c'' . n) c''``.

    Args:
        normals: Unit normals at the nodes, shape ``(M, 3)``.
        derivs: ``c, c', c'', c'''`` in arc length at the nodes, shape ``(4, M, 3)``.

    Returns:
        ``n, n', n''``, shape ``(3, M, 3)``, in [-], [1/m], [1/m^2].
    """
    t, c2, c3 = derivs[1], derivs[2], derivs[3]
    k2 = np.sum(c2 * normals, axis=1)[:, None]
    k3 = np.sum(c3 * normals, axis=1)[:, None]
    return np.stack([normals, -k2 * t, -k3 * t - k2 * c2])


def twist(
    a: FloatArray, b: FloatArray, s: FloatArray, rate: float
) -> tuple[FloatArray, FloatArray]:
    """Turn a normal pair about the tangent by ``theta(s) = rate * s``, with the derivatives.

    ``n1 = cos(theta) a + sin(theta) b`` and ``n2 = -sin(theta) a + cos(theta) b``;
    a closed curve's frame is made periodic this way (its holonomy spread evenly).

    Args:
        a: ``n1, n1', n1''`` at the nodes, shape ``(3, M, 3)``, in [-], [1/m], [1/m^2].
        b: ``n2, n2', n2''`` there, shape ``(3, M, 3)``.
        s: The nodes, shape ``(M,)``, in [m].
        rate: ``theta'``, in [rad/m].

    Returns:
        The turned ``n1, n1', n1''`` and ``n2, n2', n2''``, each shape ``(3, M, 3)``.
    """
    theta = rate * s[None, :, None]
    C, S = np.cos(theta), np.sin(theta)
    P, Q = C * a + S * b, C * b - S * a  # (3, M, 3): the turned rows, before the chain terms
    w = rate
    n1 = np.stack([P[0], P[1] + w * Q[0], P[2] + 2.0 * w * Q[1] - w * w * P[0]])
    n2 = np.stack([Q[0], Q[1] - w * P[0], Q[2] - 2.0 * w * P[1] - w * w * Q[0]])
    return n1, n2
