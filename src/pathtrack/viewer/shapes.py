"""Lines drawn as thin tubes, and the desired path in 3-D."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray
from pathtrack.paths.base import PathCoordinates
from pathtrack.robot.spaces import OperationalSpace
from pathtrack.viewer._common import _PATH_SAMPLES, IntArray


def tube_mesh(points: npt.ArrayLike, radius: float,
              sides: int = 8) -> tuple[FloatArray, IntArray] | None:
    """Return a tube around a polyline as triangles, or None if it has no length.

    Args:
        points: The polyline, shape ``(N, 3)``, in [m]; points closer than
            ``radius`` to the previous kept one are dropped (not the last).
        radius: Tube radius, in [m], ``> 0``.
        sides: Vertices per ring.

    Returns:
        Vertices, shape ``(M * sides, 3)``, and faces (vertex indices), shape
        ``(2 * (M - 1) * sides, 3)``, for the M kept points.
    """
    P = np.asarray(points, dtype=float)
    # Keep points at least a radius apart (and the last one): a 1 kHz trace has far
    # more points than a tube of that width shows, and each one costs HTML bytes.
    kept = [0]
    for i in range(1, len(P)):
        if np.linalg.norm(P[i] - P[kept[-1]]) >= radius:
            kept.append(i)
    if kept[-1] != len(P) - 1 and np.linalg.norm(P[-1] - P[kept[-1]]) > 1e-9:
        kept.append(len(P) - 1)
    P = P[kept]
    if len(P) < 2:
        return None
    tangents = np.gradient(P, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    # Normals carried along the curve by projection (no twist to speak of).
    seed = np.eye(3)[int(np.argmin(np.abs(tangents[0])))]
    normals = np.empty_like(P)
    n = seed - (seed @ tangents[0]) * tangents[0]
    for i, t in enumerate(tangents):
        n = n - (n @ t) * t
        norm = np.linalg.norm(n)
        if norm < 1e-9:  # the curve turned back on itself: start a new normal
            n = np.eye(3)[int(np.argmin(np.abs(t)))]
            n = n - (n @ t) * t
            norm = np.linalg.norm(n)
        n = n / norm
        normals[i] = n
    binormals = np.cross(tangents, normals)
    angles = 2 * np.pi * np.arange(sides) / sides
    ring = np.cos(angles)[None, :, None] * normals[:, None] + (
        np.sin(angles)[None, :, None] * binormals[:, None])  # (M, sides, 3)
    vertices = (P[:, None] + radius * ring).reshape(-1, 3)
    i = np.arange(len(P) - 1)[:, None] * sides
    j = np.arange(sides)[None, :]
    a, b = i + j, i + (j + 1) % sides
    c, d = a + sides, b + sides
    faces = np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)], axis=1)
    return vertices, faces.reshape(-1, 3).astype(np.int64)


def _extent(points: np.ndarray) -> float:
    """Diagonal of the box around ``points``, at least 0.25, in [m]."""
    return max(float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))), 0.25)


def desired_path_points(coords: PathCoordinates, *, z: float = 0.0,
                        num: int = _PATH_SAMPLES) -> FloatArray:
    """Return points of the desired path in 3-D, shape ``(num, 3)``, in [m].

    Planar spaces get the height ``z`` (the tool's, for an arm moving in a
    horizontal plane); pose spaces keep the position.
    """
    s = np.linspace(coords.s_range[0], coords.s_range[1], num)
    y = np.array([coords.path_point(float(si)) for si in s])
    if coords.space in (OperationalSpace.PLANAR, OperationalSpace.PLANAR_HEADING):
        return np.column_stack([y[:, 0], y[:, 1], np.full(num, z)])
    return np.array(y[:, :3])
