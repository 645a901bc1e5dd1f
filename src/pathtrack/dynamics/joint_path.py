"""The arm along the path: numerical inverse kinematics and the joint path q(s).

For every grid node ``s_i`` the configuration ``q_i`` puts the tool on the
desired path, ``y(q_i) = y_d(s_i)`` (Newton's method through Pinocchio, seeded
by a first-order predictor from the previous node, so the branch of the seed,
e.g. planar2's elbow sign, is kept). The derivatives ``q' = hs`` and
``q'' = -H Jdot q'`` come exactly from the path-coordinate kinematics (eq 9).

**Redundant arms** (``nv > m``). The path fixes only ``m`` of the ``nv`` joint
coordinates; the rest is chosen by a posture objective. The first node is the
configuration on the path closest to the seed, ``min |q - q_seed|^2`` subject to
``y(q) = y_d(s0)`` (Gauss-Newton with a null-space step). Its null-space
coordinates are then held along the whole path,

.. math::
    C \\, (q \\ominus q_0) = 0, \\qquad C = Z_0^T,

with ``Z_0`` an orthonormal basis of the null space of ``J`` at the first node:
the first-order optimality condition of the posture objective there. With these
``nv - m`` rows the system ``[p(q); C (q - q0)] = [x_d, s; 0]`` is square, so the
nodes come from the same predictor-corrector Newton method and ``q'``, ``q''``
from the inverse of ``[J; C]`` exactly as for a square arm. The curve has no
self-motion (``C q' = 0``) and depends on ``s`` alone, so a closed path gives a
closed joint path (a pseudo-inverse integral curve would drift).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray, frozen
from pathtrack.dynamics.path_dynamics import PathDynamics
from pathtrack.exceptions import KinematicsError, PathDomainError
from pathtrack.robot.model import RobotModel
from pathtrack.robot.spaces import OperationalSpace, difference


@dataclasses.dataclass(frozen=True)
class IKSettings:
    """Settings of the Newton inverse kinematics.

    Attributes:
        tolerance: Residual to reach, in [m] (and [rad] for orientations).
        max_iterations: Newton iterations per point before giving up.
        max_step: Largest joint step per iteration, in [rad] (norm of the tangent step).
        damping: Levenberg-Marquardt damping used for the first point's solve.
    """

    tolerance: float = 1e-12
    max_iterations: int = 60
    max_step: float = 0.5
    damping: float = 1e-3


def solve_ik(
    dynamics: PathDynamics,
    s: float,
    q_seed: FloatArray,
    settings: IKSettings = IKSettings(),
    *,
    damped: bool = False,
    x: npt.ArrayLike | None = None,
    null_rows: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """Return a configuration that puts the tool at path coordinates ``[x, s]``.

    Args:
        dynamics: Robot and path coordinates.
        s: Path parameter, in the path's unit.
        q_seed: Initial guess, shape ``(nq,)``; the solution stays on its branch.
        settings: Newton settings.
        damped: Use damped least squares (robust far from the solution).
        x: Normal coordinates, shape ``(m - 1,)``; default ``x_desired`` (on the path).
        null_rows: A redundant joint path's ``(C, q0)`` (:attr:`JointPath.null_constraint`):
            also hold ``C (q - q0) = 0``; without it a redundant arm's step is the
            least-squares one.

    Returns:
        The configuration, shape ``(nq,)``.

    Raises:
        KinematicsError: If Newton does not reach the tolerance: the point is
            out of the arm's reach or the arm is singular there.
    """
    coords = dynamics.coords
    if x is None:
        target = coords.path_point(s)
    else:
        target = coords.to_operational(np.append(np.asarray(x, dtype=float), s))
    return solve_ik_point(dynamics.robot, coords.space, target, q_seed, settings,
                          damped=damped, s=s, null_rows=null_rows)


def solve_ik_point(
    robot: RobotModel,
    space: OperationalSpace,
    target: FloatArray,
    q_seed: FloatArray,
    settings: IKSettings = IKSettings(),
    *,
    damped: bool = False,
    s: float | None = None,
    null_rows: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """Return a configuration whose tool is at the operational point ``target``.

    Args:
        robot: The robot.
        space: The operational space of ``target``.
        target: Operational point, shape ``(space.point_size,)``.
        q_seed: Initial guess, shape ``(nq,)``.
        settings: Newton settings.
        damped: Use damped least squares (robust far from the solution).
        s: The path parameter of the target, for error messages.
        null_rows: ``(C, q0)`` of a redundant joint path: also hold
            ``C (q - q0) = 0`` (the system is then square).

    Raises:
        KinematicsError: If Newton does not reach the tolerance.
    """
    return _newton(robot, space, target, q_seed, settings, damped=damped, s=s,
                   null_rows=null_rows)[0]


def _newton(
    robot: RobotModel,
    space: OperationalSpace,
    target: FloatArray,
    q_seed: FloatArray,
    settings: IKSettings,
    *,
    damped: bool = False,
    s: float | None = None,
    null_rows: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, tuple[FloatArray, FloatArray]]:
    """:func:`solve_ik_point`, also returning the tool's point and Jacobian at the
    solution (the last iteration computed them: the joint path's derivatives reuse them)."""
    q = np.array(q_seed, dtype=float)
    residual = math.inf
    lam2 = settings.damping**2
    for _ in range(settings.max_iterations):
        y, J2 = tool = robot.tool_point_and_jacobian(q, space)
        error = difference(space, y, target)
        if null_rows is not None:
            C, q0 = null_rows
            error = np.concatenate([error, -(C @ robot.difference(q0, q))])
            J2 = np.vstack([J2, C])
        residual = float(np.max(np.abs(error)))
        if residual <= settings.tolerance:
            return q, tool
        if damped:
            step = J2.T @ np.linalg.solve(J2 @ J2.T + lam2 * np.eye(J2.shape[0]), error)
        else:
            try:
                step = np.linalg.solve(J2, error)
            except np.linalg.LinAlgError:
                step = np.linalg.lstsq(J2, error, rcond=None)[0]
        norm = float(np.linalg.norm(step))
        if norm > settings.max_step:
            step *= settings.max_step / norm
        q = robot.integrate(q, step)
    where = "" if s is None else f" at s = {s:.6g}"
    raise KinematicsError(
        f"inverse kinematics did not reach the target{where}: residual {residual:.3g} after "
        f"{settings.max_iterations} iterations; the point "
        f"{np.array2string(target, precision=4)} is probably out of the arm's reach or at "
        "a singular configuration",
        s=s,
    )


@dataclasses.dataclass(frozen=True)
class JointPath:
    """The joint path of the arm along the desired path, at grid nodes.

    Attributes:
        s: Grid nodes, shape ``(N+1,)``, in the path's unit.
        q: Configurations, shape ``(N+1, nq)``.
        dq: ``dq/ds``, shape ``(N+1, nv)``.
        ddq: ``d2q/ds2``, shape ``(N+1, nv)``.
        null_rows: Redundant arms only (else None): ``C``, shape ``(nv - m, nv)``,
            the null-space coordinates held along the path, ``C (q - q[0]) = 0``
            (see the module docstring).
    """

    s: FloatArray
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    null_rows: FloatArray | None = None

    def monomials(self, robot: RobotModel | None = None) -> FloatArray:
        """Return the quintic Hermite segments of :meth:`evaluate` in monomials.

        ``C[i]``, shape ``(5, nv)``, gives the tangent offset from node ``i`` as
        ``[tau, tau^2, ..., tau^5] C[i]`` for ``tau = (s - s_i) / h_i`` in [0, 1]
        (``q(s) = integrate(q_i, offset)``; on a vector-space configuration simply
        ``q_i + offset``).

        Args:
            robot: Needed when the configuration is not a vector space (``nq != nv``:
                continuous joints), for the tangent step between nodes.

        Returns:
            ``C``, shape ``(N, 5, nv)``.

        Raises:
            ValueError: If ``nq != nv`` and no robot is given.
        """
        h = np.diff(self.s)[:, None]
        q = self.q
        if q.shape[1] == self.dq.shape[1]:
            d1 = q[1:] - q[:-1]
        elif robot is None:
            raise ValueError("JointPath.monomials needs the robot when nq != nv "
                             "(continuous joints)")
        else:  # a Lie-group configuration: the tangent step between nodes
            d1 = np.array([robot.difference(a, b) for a, b in zip(q[:-1], q[1:], strict=True)])
        terms = np.stack([self.dq[:-1] * h, self.ddq[:-1] * h * h, d1, self.dq[1:] * h,
                          self.ddq[1:] * h * h], axis=1)  # (N, 5, nv)
        return np.einsum("bp,nbv->npv", _HERMITE_MONOMIALS, terms)

    def max_speed_factor(self, robot: RobotModel | None = None, samples: int = 8) -> FloatArray:
        """Return, per segment and joint, the largest ``|dq/ds|`` inside the segment.

        Its quintic Hermite slope is sampled at ``samples`` interior points and both
        ends (a quartic in ``tau``: the samples bound its maximum to ``O(1/samples^2)`` of
        its variation, far below a limit's round-off at the planner's grids).

        Returns:
            Shape ``(N, nv)``.
        """
        C = self.monomials(robot)  # (N, 5, nv)
        tau = np.linspace(0.0, 1.0, samples + 2)
        dpowers = np.stack([np.ones_like(tau), 2 * tau, 3 * tau**2, 4 * tau**3, 5 * tau**4])
        slopes = np.einsum("pt,npv->ntv", dpowers, C) / np.diff(self.s)[:, None, None]
        return np.max(np.abs(slopes), axis=1)

    @property
    def null_constraint(self) -> tuple[FloatArray, FloatArray] | None:
        """``(C, q[0])``: the rows held along a redundant joint path, ``C (q - q[0]) = 0``
        (None for a square arm)."""
        return None if self.null_rows is None else (self.null_rows, self.q[0])

    @property
    def num_nodes(self) -> int:
        """N + 1."""
        return int(self.s.size)

    def evaluate(
        self, s: float, robot: RobotModel
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(q, q', q'')`` at any ``s`` by quintic Hermite interpolation.

        Within a segment the tangent offset from the left node matches
        ``q, q', q''`` at both nodes, so the error is O(h^6) in ``q``.

        Args:
            s: Path parameter, clamped to the grid.
            robot: The robot (for ``pin.integrate`` / ``pin.difference``).
        """
        grid = self.s
        s = min(max(float(s), float(grid[0])), float(grid[-1]))
        i = min(max(int(np.searchsorted(grid, s, side="right")) - 1, 0), grid.size - 2)
        h = float(grid[i + 1] - grid[i])
        tau = (s - float(grid[i])) / h
        d1 = robot.difference(self.q[i], self.q[i + 1])
        v0, v1 = self.dq[i] * h, self.dq[i + 1] * h
        a0, a1 = self.ddq[i] * h * h, self.ddq[i + 1] * h * h
        t2, t3 = tau * tau, tau * tau * tau
        t4, t5 = t3 * tau, t3 * t2
        # Quintic Hermite basis (position, slope and curvature at both ends); the
        # offset is taken from the left node, so its position basis drops out.
        h10 = tau - 6 * t3 + 8 * t4 - 3 * t5
        h20 = 0.5 * (t2 - 3 * t3 + 3 * t4 - t5)
        h01 = 10 * t3 - 15 * t4 + 6 * t5
        h11 = -4 * t3 + 7 * t4 - 3 * t5
        h21 = 0.5 * (t3 - 2 * t4 + t5)
        dh00 = -30 * t2 + 60 * t3 - 30 * t4
        dh10 = 1 - 18 * t2 + 32 * t3 - 15 * t4
        dh20 = 0.5 * (2 * tau - 9 * t2 + 12 * t3 - 5 * t4)
        dh01 = -dh00
        dh11 = -12 * t2 + 28 * t3 - 15 * t4
        dh21 = 0.5 * (3 * t2 - 8 * t3 + 5 * t4)
        ddh00 = -60 * tau + 180 * t2 - 120 * t3
        ddh10 = -36 * tau + 96 * t2 - 60 * t3
        ddh20 = 0.5 * (2 - 18 * tau + 36 * t2 - 20 * t3)
        ddh01 = -ddh00
        ddh11 = -24 * tau + 84 * t2 - 60 * t3
        ddh21 = 0.5 * (6 * tau - 24 * t2 + 20 * t3)
        offset = h10 * v0 + h20 * a0 + h01 * d1 + h11 * v1 + h21 * a1
        slope = (dh10 * v0 + dh20 * a0 + dh01 * d1 + dh11 * v1 + dh21 * a1) / h
        curv = (ddh10 * v0 + ddh20 * a0 + ddh01 * d1 + ddh11 * v1 + ddh21 * a1) / (h * h)
        return robot.integrate(self.q[i], offset), slope, curv


#: The quintic Hermite basis h10, h20, h01, h11, h21 of :meth:`JointPath.evaluate` in
#: the monomials tau^1 .. tau^5.
_HERMITE_MONOMIALS = np.array([
    [1.0, 0.0, -6.0, 8.0, -3.0],
    [0.0, 0.5, -1.5, 1.5, -0.5],
    [0.0, 0.0, 10.0, -15.0, 6.0],
    [0.0, 0.0, -4.0, 7.0, -3.0],
    [0.0, 0.0, 0.5, -1.0, 0.5],
])


def compute_joint_path(
    dynamics: PathDynamics,
    s_grid: npt.ArrayLike,
    q_start: npt.ArrayLike,
    settings: IKSettings = IKSettings(),
) -> JointPath:
    """Follow the path with inverse kinematics from a seed configuration.

    Args:
        dynamics: Robot and path coordinates.
        s_grid: Increasing grid nodes, shape ``(N+1,)``.
        q_start: Seed for the first node, shape ``(nq,)``; its branch is kept.
        settings: Newton settings.

    Returns:
        The joint path with its exact derivatives at every node.

    Raises:
        KinematicsError: Where the path leaves the workspace, passes a
            singularity, or drives a joint past its position limits (see
            :func:`check_position_limits`).
    """
    robot = dynamics.robot
    s_grid = np.asarray(s_grid, dtype=float)
    q_start = robot.check_configuration(q_start)
    n = s_grid.size
    Q = np.empty((n, robot.nq))
    dQ = np.empty((n, robot.nv))
    ddQ = np.empty((n, robot.nv))
    coords = dynamics.coords
    null: tuple[FloatArray, FloatArray] | None = None
    C = None
    try:
        q = solve_ik(dynamics, float(s_grid[0]), q_start, settings, damped=True)
        if dynamics.redundancy:
            q = closest_on_path(dynamics, float(s_grid[0]), q_start, q, settings)
            J2 = robot.tool_point_and_jacobian(q, coords.space)[1]
            C = frozen(np.linalg.svd(J2)[2][J2.shape[0]:].copy())  # (nv - m, nv)
            null = (C, q.copy())
        q, tool = _newton(robot, coords.space, coords.path_point(float(s_grid[0])), q,
                          settings, s=float(s_grid[0]), null_rows=null)
        for i, s in enumerate(s_grid):
            s = float(s)
            if i > 0:
                ds = s - float(s_grid[i - 1])
                predicted = robot.integrate(q, dQ[i - 1] * ds + 0.5 * ddQ[i - 1] * ds * ds)
                q, tool = _newton(robot, coords.space, coords.path_point(s), predicted,
                                  settings, s=s, null_rows=null)
                jump = float(np.linalg.norm(robot.difference(predicted, q)))
                step = float(np.linalg.norm(dQ[i - 1])) * abs(ds)
                if jump > 0.5 * step + 1e-6:
                    raise KinematicsError(
                        f"the inverse kinematics jumped between s = {s_grid[i - 1]:.6g} and "
                        f"s = {s:.6g} (|dq| {jump:.3g} rad against a predicted "
                        f"{step:.3g} rad): the arm passes near a singularity or the grid "
                        "is too coarse",
                        s=s,
                    )
            dq, ddq = dynamics.joint_derivatives(q, s, C, tool=tool)  # the same kinematics
            Q[i], dQ[i], ddQ[i] = q, dq, ddq
    except PathDomainError as exc:
        raise KinematicsError(f"the path leaves the domain of its coordinates: {exc}",
                              s=exc.s) from exc
    check_position_limits(robot, Q, s_grid)
    return JointPath(s=frozen(s_grid), q=frozen(Q), dq=frozen(dQ), ddq=frozen(ddQ),
                     null_rows=C)


def closest_on_path(
    dynamics: PathDynamics,
    s: float,
    q_ref: FloatArray,
    q_seed: FloatArray,
    settings: IKSettings = IKSettings(),
) -> FloatArray:
    """Return the configuration on the path at ``s`` closest to ``q_ref`` (redundant arms).

    ``min |q - q_ref|^2`` subject to ``y(q) = y_d(s)``, by Gauss-Newton steps
    ``dq = J2^+ e + (I - J2^+ J2) (q_ref - q)`` from ``q_seed`` (a point on the path):
    the task error is removed and the rest of the step moves toward ``q_ref``
    within the null space, until neither changes ``q``.

    Raises:
        KinematicsError: If the iteration does not settle.
    """
    robot, coords = dynamics.robot, dynamics.coords
    target = coords.path_point(s)
    q = np.array(q_seed, dtype=float)
    change = math.inf
    for _ in range(4 * settings.max_iterations):
        y, J2 = robot.tool_point_and_jacobian(q, coords.space)
        error = difference(coords.space, y, target)
        pinv = np.linalg.pinv(J2)
        toward = robot.difference(q, q_ref)
        step = pinv @ error + toward - pinv @ (J2 @ toward)
        norm = float(np.linalg.norm(step))
        if norm > settings.max_step:
            step *= settings.max_step / norm
        q = robot.integrate(q, step)
        change = float(np.max(np.abs(step)))
        if change <= 1e-10:
            return q
    raise KinematicsError(
        f"the configuration on the path closest to the start configuration did not settle "
        f"at s = {s:.6g} (last step {change:.3g} rad); the arm may be near a singularity "
        "there: start from another configuration q",
        s=s,
    )


#: Slack on the joint position limits, in [rad] ([m] for prismatic joints): IK round-off.
POSITION_LIMIT_TOL = 1e-9


def check_position_limits(
    robot: RobotModel, q_nodes: npt.ArrayLike, s_nodes: npt.ArrayLike
) -> None:
    """Check configurations along the path against the joints' position limits.

    Only joints with one coordinate per dof (revolute, prismatic) and finite
    limits are checked; continuous joints (``cos``/``sin`` coordinates) and
    infinite limits are skipped. The first violation along ``s`` is reported.

    Args:
        robot: The robot; its limits are ``robot.model.lowerPositionLimit`` and
            ``upperPositionLimit``, shape ``(nq,)``, in [rad] ([m] for prismatic joints).
        q_nodes: Configurations, shape ``(K, nq)``.
        s_nodes: Path parameter of each configuration, shape ``(K,)``, in the path's unit.

    Raises:
        KinematicsError: If a configuration puts a joint beyond a limit (by more
            than :data:`POSITION_LIMIT_TOL`), naming the joint, the limit, the
            value and ``s``.
    """
    model = robot.model
    Q = np.asarray(q_nodes, dtype=float)  # (K, nq)
    s_nodes = np.asarray(s_nodes, dtype=float)
    lower = np.asarray(model.lowerPositionLimit, dtype=float)  # (nq,)
    upper = np.asarray(model.upperPositionLimit, dtype=float)
    checked = np.zeros(model.nq, dtype=bool)
    dof = np.full(model.nq, -1)  # velocity index (for the joint's name) per coordinate
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq == joint.nv:
            rows = slice(joint.idx_q, joint.idx_q + joint.nq)
            checked[rows] = True
            dof[rows] = np.arange(joint.idx_v, joint.idx_v + joint.nv)
    checked &= np.isfinite(lower) & np.isfinite(upper)
    below = (Q < lower - POSITION_LIMIT_TOL) & checked  # (K, nq)
    above = (Q > upper + POSITION_LIMIT_TOL) & checked
    outside = below | above
    if not outside.any():
        return
    i = int(np.flatnonzero(outside.any(axis=1))[0])
    k = int(np.flatnonzero(outside[i])[0])
    side, limit = ("lower", lower[k]) if below[i, k] else ("upper", upper[k])
    name = robot.joint_names[dof[k]]
    s = float(s_nodes[i])
    raise KinematicsError(
        f"the path drives joint {name!r} past its {side} position limit {limit:.6g}: "
        f"q = {Q[i, k]:.6g} at s = {s:.6g} (configuration {i} of {len(Q)}); start from another "
        "configuration q (another IK branch), move the path, or widen the joint's "
        "limits in the URDF",
        s=s,
    )
