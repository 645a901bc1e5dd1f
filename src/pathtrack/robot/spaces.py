"""Operational spaces: which coordinates of the tool frame the paper's ``q`` holds.

The paper writes the operational point as ``q`` (eq 5); pathtrack calls it ``y``
to keep ``q`` for Pinocchio configurations. Velocities in every space are
*tangent* vectors: for the pose space the twist ``(v, omega)`` of the tool
frame, both expressed in the world frame (Pinocchio's ``LOCAL_WORLD_ALIGNED``),
so that ``ydot = J2 @ v`` and ``yddot = J2 @ a + J2dot @ v`` hold in every space.
"""

from __future__ import annotations

import enum
import math

import numpy as np
import pinocchio as pin

from pathtrack.arrays import FloatArray


class OperationalSpace(enum.Enum):
    """The operational space of the tool.

    Members:
        PLANAR: ``y = (x, y)`` of the tool in the world xy plane; m = 2.
        PLANAR_HEADING: ``y = (x, y, phi)``, ``phi`` the tool's heading about
            the world z axis in (-pi, pi]; m = 3.
        POSITION: ``y = (x, y, z)``; m = 3.
        POSE: position and orientation; ``y`` is stored as
            ``(x, y, z, qx, qy, qz, qw)`` (Pinocchio's XYZQUAT) and its velocity
            is the twist ``(v, omega)`` in the world frame; m = 6.
    """

    PLANAR = "planar"
    PLANAR_HEADING = "planar_heading"
    POSITION = "position"
    POSE = "pose"

    @property
    def dim(self) -> int:
        """Size m of the tangent space (of p = [x, s] and of the twist)."""
        return _DIMS[self]

    @property
    def point_size(self) -> int:
        """Length of the stored operational point ``y``."""
        return 7 if self is OperationalSpace.POSE else _DIMS[self]

    @classmethod
    def parse(cls, value: str | OperationalSpace) -> OperationalSpace:
        """Return the member named by ``value`` (its value string or the member)."""
        if isinstance(value, OperationalSpace):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            names = [member.value for member in cls]
            message = f"operational space {value!r} unknown; expected one of {names}"
            raise ValueError(message) from None


_DIMS = {
    OperationalSpace.PLANAR: 2,
    OperationalSpace.PLANAR_HEADING: 3,
    OperationalSpace.POSITION: 3,
    OperationalSpace.POSE: 6,
}


def difference(space: OperationalSpace, y0: FloatArray, y1: FloatArray) -> FloatArray:
    """Return the tangent vector from ``y0`` to ``y1``, shape ``(space.dim,)``.

    Plain subtraction, except that a heading difference is wrapped to
    (-pi, pi] and a pose difference is ``(p1 - p0, log3(R1 R0^T))`` (world frame).
    """
    if space is OperationalSpace.PLANAR_HEADING:
        d = y1 - y0
        d[2] = wrap_angle(d[2])
        return d
    if space is OperationalSpace.POSE:
        R0 = pin.Quaternion(y0[3:7]).normalized().matrix()
        R1 = pin.Quaternion(y1[3:7]).normalized().matrix()
        return np.concatenate([y1[:3] - y0[:3], pin.log3(R1 @ R0.T)])
    return y1 - y0


def integrate(space: OperationalSpace, y: FloatArray, dy: FloatArray) -> FloatArray:
    """Return ``y`` moved by the tangent vector ``dy`` (the inverse of :func:`difference`)."""
    if space is OperationalSpace.PLANAR_HEADING:
        out = y + dy
        out[2] = wrap_angle(out[2])
        return out
    if space is OperationalSpace.POSE:
        R = pin.Quaternion(y[3:7]).normalized().matrix()
        R1 = pin.exp3(dy[3:6]) @ R
        quat = pin.Quaternion(R1).coeffs()
        return np.concatenate([y[:3] + dy[:3], quat])
    return y + dy


def wrap_angle(angle: float) -> float:
    """Return ``angle`` wrapped to (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped
