"""The null-space posture task of redundant arms (``nv > m``).

A redundant arm's path coordinates leave ``nv - m`` joint directions free. The
controllers give them the last priority: after the normal error (eq 20) and the
path speed (eq 23), the null space tracks the plan's joint path ``q_n(s)``
(whose null-space coordinates the planner fixed, see
:mod:`pathtrack.dynamics.joint_path`) and keeps the joints off their position
limits. Its desired joint acceleration is

.. math::
    \\ddot\\theta_0 = q_n'' \\dot s^2 + q_n' \\ddot s
        + K_p (q_n(s) \\ominus q) + K_v (q_n' \\dot s - \\dot q)
        + K_p \\, \\mathrm{push}(q),

with ``push`` the distance by which a joint is inside ``limit_margin`` of a
limit, away from it. Only its null-space part ``N theta_dd_0`` is applied, so it
moves no path coordinate.
"""

from __future__ import annotations

import bisect
import dataclasses
import math

import numpy as np

from pathtrack.arrays import FloatArray
from pathtrack.dynamics.joint_path import JointPath
from pathtrack.robot.model import RobotModel


@dataclasses.dataclass(frozen=True)
class PostureGains:
    """Gains of the null-space posture task.

    Attributes:
        kp: Stiffness toward ``q_n(s)``, in [1/s^2] (10^4: a 100 rad/s bandwidth).
        kv: Damping, in [1/s] (200: critically damped with ``kp = 10^4``).
        limit_margin: Joints closer than this to a position limit are pushed away
            from it, in [rad] ([m] for prismatic joints).
        band: The posture error ``|q_n(s) - q|`` [rad] at which the path speed has
            given all of the null space's torque back to the posture (see
            :class:`~pathtrack.control.PathTrackingController`); must be > 0.
    """

    kp: float = 1e4
    kv: float = 200.0
    limit_margin: float = 0.05
    band: float = 0.005

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not (isinstance(value, int | float) and not isinstance(value, bool)
                    and math.isfinite(value) and value >= 0):
                raise ValueError(f"PostureGains.{field.name} must be a number >= 0, "
                                 f"got {value!r}")
        if self.band <= 0:
            raise ValueError(f"PostureGains.band must be > 0, got {self.band!r}")


class PostureTask:
    """The desired joint acceleration of the null-space posture task (module docstring).

    Args:
        robot: The robot (its position limits; infinite ones are ignored).
        joint_path: The plan's joint path ``q_n(s)``.
        gains: The task's gains.
    """

    def __init__(self, robot: RobotModel, joint_path: JointPath,
                 gains: PostureGains | None = None) -> None:
        self.robot = robot
        self.joint_path = joint_path
        self.gains = gains if gains is not None else PostureGains()
        lower = np.asarray(robot.model.lowerPositionLimit, dtype=float)
        upper = np.asarray(robot.model.upperPositionLimit, dtype=float)
        # joints whose configuration is one coordinate (revolute, prismatic) with finite
        # limits; others (continuous joints: cos/sin) have no position limit to keep
        rows = [(idx_v, idx_q) for joint in robot.model.joints[1:]
                if joint.nq == 1 and joint.nv == 1
                for idx_v, idx_q in [(joint.idx_v, joint.idx_q)]
                if math.isfinite(lower[idx_q]) and math.isfinite(upper[idx_q])
                and upper[idx_q] - lower[idx_q] < 1e10]
        self._limit_v = np.array([r[0] for r in rows], dtype=int)
        self._limit_q = np.array([r[1] for r in rows], dtype=int)
        self._lower = lower[self._limit_q] + self.gains.limit_margin
        self._upper = upper[self._limit_q] - self.gains.limit_margin
        # a vector-space configuration (nq == nv: revolute and prismatic joints only)
        # lets q_n(s) be one small matrix product of a precomputed polynomial table
        self._table = _QuinticTable(joint_path) if robot.nq == robot.nv else None

    def acceleration(self, q: FloatArray, v: FloatArray, s: float, sd: float,
                     sdd: float) -> tuple[FloatArray, float]:
        """Return ``theta_dd_0`` (shape ``(nv,)``) and the distance ``|q_n(s) - q|`` [rad]."""
        acc, dq_n, error = self.affine_acceleration(q, v, s, sd)
        return acc + dq_n * sdd, error

    def affine_acceleration(self, q: FloatArray, v: FloatArray, s: float,
                            sd: float) -> tuple[FloatArray, FloatArray, float]:
        """Return ``theta_dd_0 = a + q_n' sdd`` as ``(a, q_n')`` and ``|q_n(s) - q|`` [rad]."""
        gains = self.gains
        if self._table is not None:
            q_n, dq_n, ddq_n = self._table.evaluate(s)
            error = q_n - q
        else:
            q_n, dq_n, ddq_n = self.joint_path.evaluate(s, self.robot)
            error = self.robot.difference(q, q_n)
        acc = ddq_n * (sd * sd) + gains.kp * error + gains.kv * (dq_n * sd - v)
        if self._limit_q.size:
            qs = q[self._limit_q]
            push = np.maximum(self._lower - qs, 0.0) - np.maximum(qs - self._upper, 0.0)
            if push.any():
                acc[self._limit_v] += gains.kp * push
        return acc, dq_n, float(np.linalg.norm(error))


class _QuinticTable:
    """:meth:`JointPath.evaluate` for a vector-space configuration, from a table.

    The same quintic Hermite segments, expanded once into monomials of the segment's
    local coordinate ``tau``: ``q = q_i + [tau .. tau^5] C_i`` (and its derivatives),
    one ``(3, 5) @ (5, nv)`` product per call instead of some thirty vector operations.
    """

    def __init__(self, joint_path: JointPath) -> None:
        self._coef = joint_path.monomials()  # (N, 5 powers, nv)
        self._q = np.asarray(joint_path.q, dtype=float)
        self._grid = np.asarray(joint_path.s, dtype=float).tolist()
        self._h = np.diff(joint_path.s).tolist()

    def evaluate(self, s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(q, q', q'')`` at ``s`` (clamped to the grid)."""
        grid = self._grid
        s = min(max(float(s), grid[0]), grid[-1])
        i = min(max(bisect.bisect_right(grid, s) - 1, 0), len(grid) - 2)
        h = self._h[i]
        u = (s - grid[i]) / h
        u2 = u * u
        u3 = u2 * u
        powers = np.array([
            [u, u2, u3, u3 * u, u3 * u2],
            [1.0 / h, 2.0 * u / h, 3.0 * u2 / h, 4.0 * u3 / h, 5.0 * u3 * u / h],
            [0.0, 2.0 / (h * h), 6.0 * u / (h * h), 12.0 * u2 / (h * h), 20.0 * u3 / (h * h)],
        ])
        out = powers.dot(self._coef[i])
        return self._q[i] + out[0], out[1], out[2]
