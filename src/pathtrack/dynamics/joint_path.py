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
import pinocchio as pin

from pathtrack._linalg import solve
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
        interpolation_tolerance: Largest error, estimated, of an interpolated node's
            ``q''`` relative to the largest ``|q''|`` on the path (see
            :func:`compute_joint_path`); its ``q'`` and ``q`` then err by at most ``h / 2``
            and ``h^2 / 8`` of that (``h`` the length of its segment). 0 solves every node.
        interpolation_q_tolerance: Largest error, estimated, of an interpolated node's
            ``q``, in [rad] ([m] for prismatic joints). 0 solves every node.
    """

    tolerance: float = 1e-12
    max_iterations: int = 60
    max_step: float = 0.5
    damping: float = 1e-3
    interpolation_tolerance: float = 4e-6
    interpolation_q_tolerance: float = 1e-9

    def __post_init__(self) -> None:
        for name in ("interpolation_tolerance", "interpolation_q_tolerance"):
            value = getattr(self, name)
            if not value >= 0.0:
                raise ValueError(
                    f"IKSettings.{name} must be >= 0 (0 solves every node), got {value!r}"
                )

    @property
    def interpolates(self) -> bool:
        """Whether :func:`compute_joint_path` may interpolate nodes (both tolerances > 0)."""
        return self.interpolation_tolerance > 0.0 and self.interpolation_q_tolerance > 0.0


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
    model = robot.model
    pose = space is OperationalSpace.POSE
    if pose:  # the error from the placement: no quaternion round trip per iteration
        t_goal = target[:3]
        R_goal = pin.Quaternion(target[3:7]).normalized().matrix()
    for _ in range(settings.max_iterations):
        if pose:
            placement, J2 = robot.tool_placement_and_jacobian(q, space)
            J_tool = J2
            # difference(space, y, target): (t1 - t0, log3(R1 R0^T)), world frame
            error = np.concatenate([t_goal - placement.translation,
                                    pin.log3(R_goal.dot(placement.rotation.T))])
        else:
            y, J2 = tool = robot.tool_point_and_jacobian(q, space)
            error = difference(space, y, target)
        if null_rows is not None:
            C, q0 = null_rows
            error = np.concatenate([error, -C.dot(pin.difference(model, q0, q))])
            J2 = np.vstack([J2, C])
        residual = max(map(abs, error.tolist()))
        if residual <= settings.tolerance:
            if pose:
                tool = (np.asarray(pin.SE3ToXYZQUAT(placement), dtype=float), J_tool)
            return q, tool
        if damped:
            step = J2.T.dot(np.linalg.solve(J2.dot(J2.T) + lam2 * np.eye(J2.shape[0]), error))
        else:
            # non-finite if J2 is singular; a redundant arm without null rows (J2 wide)
            # takes the least-squares step, the smallest that closes the error
            square = J2.shape[0] == J2.shape[1]
            step = solve(J2, error) if square else None
            if step is None or not math.isfinite(sum(step.tolist())):
                step = np.linalg.lstsq(J2, error, rcond=None)[0]
        norm = math.sqrt(step.dot(step))
        if norm > settings.max_step:
            step *= settings.max_step / norm
        q = pin.integrate(model, q, step)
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
        solved: Which nodes were solved exactly, shape ``(N+1,)`` (the others are
            interpolated, see :func:`compute_joint_path`); None if unknown.
    """

    s: FloatArray
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray
    null_rows: FloatArray | None = None
    solved: npt.NDArray[np.bool_] | None = None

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
        return self._monomials(np.arange(self.s.size - 1), robot)

    def _monomials(self, i: npt.NDArray[np.intp], robot: RobotModel | None) -> FloatArray:
        """:meth:`monomials` of the segments ``i`` only, shape ``(len(i), 5, nv)``."""
        return _monomials(self.s[i], self.q[i], self.dq[i], self.ddq[i], self.s[i + 1],
                          self.q[i + 1], self.dq[i + 1], self.ddq[i + 1], robot)

    def max_speed_factor(self, robot: RobotModel | None = None, samples: int = 8) -> FloatArray:
        """Return, per segment and joint, the largest ``|dq/ds|`` inside the segment.

        Its quintic Hermite slope is sampled at ``samples`` interior points and both
        ends (a quartic in ``tau``: the samples bound its maximum to ``O(1/samples^2)`` of
        its variation, far below a limit's round-off at the planner's grids).

        Returns:
            Shape ``(N, nv)``.
        """
        C = self.monomials(robot)  # (N, 5, nv)
        tau = np.linspace(0.0, 1.0, samples + 2)[:, None]
        dpowers = np.hstack([np.ones_like(tau), 2 * tau, 3 * tau**2, 4 * tau**3, 5 * tau**4])
        slopes = np.matmul(dpowers, C)  # (N, samples + 2, nv), per unit of tau
        return np.max(np.abs(slopes), axis=1) / np.diff(self.s)[:, None]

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
        q, dq, ddq = self.evaluate_many([float(s)], robot)
        return q[0], dq[0], ddq[0]

    def evaluate_many(
        self, s: npt.ArrayLike, robot: RobotModel | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:meth:`evaluate` at several ``s`` at once: shapes ``(k, nq)``, ``(k, nv)``, ``(k, nv)``.

        Args:
            s: Path parameters, shape ``(k,)``, clamped to the grid.
            robot: Needed when ``nq != nv`` (continuous joints).
        """
        grid = self.s
        s = np.clip(np.asarray(s, dtype=float).reshape(-1), grid[0], grid[-1])
        i = np.clip(np.searchsorted(grid, s, side="right") - 1, 0, grid.size - 2)
        j = i + 1
        return _hermite(grid[i], self.q[i], self.dq[i], self.ddq[i], grid[j], self.q[j],
                        self.dq[j], self.ddq[j], s, robot)


def _monomials(
    s0: FloatArray, q0: FloatArray, dq0: FloatArray, ddq0: FloatArray,
    s1: FloatArray, q1: FloatArray, dq1: FloatArray, ddq1: FloatArray,
    robot: RobotModel | None,
) -> FloatArray:
    """The quintic Hermite segments between the rows of ``(s0, q0, q0', q0'')`` and
    ``(s1, q1, q1', q1'')`` in monomials of ``tau``, shape ``(k, 5, nv)`` (see
    :meth:`JointPath.monomials`)."""
    h = (s1 - s0)[:, None]
    if q0.shape[1] == dq0.shape[1]:
        d1 = q1 - q0
    elif robot is None:
        raise ValueError("JointPath.monomials needs the robot when nq != nv "
                         "(continuous joints)")
    else:  # a Lie-group configuration: the tangent step between nodes
        d1 = np.array([robot.difference(a, b) for a, b in zip(q0, q1, strict=True)])
    terms = np.stack([dq0 * h, ddq0 * h * h, d1, dq1 * h, ddq1 * h * h], axis=1)  # (k, 5, nv)
    return np.matmul(_HERMITE_MONOMIALS.T, terms)  # (5, 5) @ (k, 5, nv): rows tau^1..tau^5


def _hermite(
    s0: FloatArray, q0: FloatArray, dq0: FloatArray, ddq0: FloatArray,
    s1: FloatArray, q1: FloatArray, dq1: FloatArray, ddq1: FloatArray,
    s: FloatArray, robot: RobotModel | None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(q, q', q'')`` at ``s[k]`` of the quintic Hermite segment ``k`` between the rows
    of ``(s0, q0, ...)`` and ``(s1, q1, ...)``; shapes ``(k, nq)``, ``(k, nv)``, ``(k, nv)``."""
    C = _monomials(s0, q0, dq0, ddq0, s1, q1, dq1, ddq1, robot)  # (k, 5, nv)
    h = s1 - s0
    tau = ((s - s0) / h)[:, None]
    ones, zeros = np.ones_like(tau), np.zeros_like(tau)
    t2 = tau * tau
    powers = np.hstack([tau, t2, t2 * tau, t2 * t2, t2 * t2 * tau])  # tau^1 .. tau^5
    slopes = np.hstack([ones, 2 * tau, 3 * t2, 4 * t2 * tau, 5 * t2 * t2])
    curvatures = np.hstack([zeros, 2 * ones, 6 * tau, 12 * t2, 20 * t2 * tau])
    basis = np.stack([powers, slopes, curvatures], axis=1)  # (k, 3, 5)
    offset, slope, curvature = np.matmul(basis, C).transpose(1, 0, 2)  # each (k, nv)
    slope = slope / h[:, None]
    curvature = curvature / (h * h)[:, None]
    if q0.shape[1] == dq0.shape[1]:
        return q0 + offset, slope, curvature
    q = np.array([robot.integrate(a, d)  # type: ignore[union-attr]
                  for a, d in zip(q0, offset, strict=True)])
    return q, slope, curvature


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

    Nodes are solved exactly (Newton to ``settings.tolerance``, ``q'`` and ``q''`` from
    the path kinematics) on a coarse subset of the grid, and the others interpolated
    between them by quintic Hermite segments, with the subset refined until the
    interpolation meets ``settings.interpolation_tolerance``:

    1. continuation over every ``K``-th node (``K`` a power of two that leaves at least
       16 segments): a second-order predictor from the previous node, Newton, and a
       jump check; where the predictor does not carry (Newton fails, or the solution
       jumps away from it) the step is halved, down to one grid node;
       and where ``q'`` turns or stretches between the two nodes (near a fold of the
       arm, where another branch may lie within the jump check's allowance);
    2. each segment's midpoint node is solved from its interpolated guess; the
       difference is the interpolation error of the segment. The error of its two
       halves is expected smaller by the ratio seen from the segment's parent to it,
       at most 16 in ``q''`` and 32 in ``q`` (quintic Hermite interpolation errs by
       O(h^4) and O(h^6) on a smooth path; less where the path is less smooth), with a
       factor 2 to spare; the first level's parents are pairs of continuation segments
       (else the ratio is taken as 4 and 8). Halves
       whose expected error exceeds a tolerance are split again; a midpoint that lands
       far from its guess (another branch) makes the segment follow node by node.

    With either interpolation tolerance 0 every node is solved.

    Args:
        dynamics: Robot and path coordinates.
        s_grid: Increasing grid nodes, shape ``(N+1,)``.
        q_start: Seed for the first node, shape ``(nq,)``; its branch is kept.
        settings: Newton and interpolation settings.

    Returns:
        The joint path at every node; ``solved`` marks the nodes solved exactly.

    Raises:
        KinematicsError: Where the path leaves the workspace, passes a
            singularity, or drives a joint past its position limits (see
            :func:`check_position_limits`).
    """
    robot = dynamics.robot
    s_grid = np.asarray(s_grid, dtype=float)
    q_start = robot.check_configuration(q_start)
    nodes = _Nodes(dynamics, s_grid, settings)
    n = s_grid.size
    try:
        nodes.start(q_start)
        stride = 1
        if settings.interpolates:
            while (n - 1) // (2 * stride) >= _COARSE_SEGMENTS:
                stride *= 2
        coarse = list(range(0, n, stride))
        if coarse[-1] != n - 1:
            coarse.append(n - 1)
        for a, b in zip(coarse[:-1], coarse[1:], strict=True):
            nodes.follow(a, b)
        segments = nodes.coarse_segments(coarse)
        while segments:
            segments = nodes.refine(segments)
    except PathDomainError as exc:
        raise KinematicsError(f"the path leaves the domain of its coordinates: {exc}",
                              s=exc.s) from exc
    Q, dQ, ddQ = nodes.interpolated()
    check_position_limits(robot, Q, s_grid)
    solved = nodes.solved.copy()
    solved.setflags(write=False)
    return JointPath(s=frozen(s_grid), q=frozen(Q), dq=frozen(dQ), ddq=frozen(ddQ),
                     null_rows=nodes.C, solved=solved)


#: The continuation pass of :func:`compute_joint_path` leaves at least this many segments.
_COARSE_SEGMENTS = 16

#: How much a quintic Hermite segment's error in ``q''`` and in ``q`` shrinks at most when
#: it is halved: 16 on a smooth joint path (O(h^4) in ``q''``); 32 in ``q``, not the 64 of
#: its O(h^6): with 64 a closed figure-eight (a Frenet curve, C^3 at its knots) ended
#: 1.5e-9 rad off against 1e-9 (2.6e-10 with 32). Less smooth paths shrink less, as measured.
_SMOOTH_RATIOS = (16.0, 32.0)


def _halves_error(error: float, parent: float | None, smooth: float) -> float:
    """The error expected of a segment's halves, from its own (measured at its midpoint)
    and its parent's: shrunk by the ratio seen from the parent to it, or two orders
    less than on a smooth path where there is no parent yet, at most by ``smooth``
    and at least by 2, with a factor 2 to spare."""
    if parent is None:
        ratio = smooth / 4.0
    else:
        ratio = parent / error if error > 0.0 else smooth
    return 2.0 * error / min(max(ratio, 2.0), smooth)


class _Nodes:
    """The grid nodes of :func:`compute_joint_path`: which are solved, and their values."""

    def __init__(self, dynamics: PathDynamics, s: FloatArray, settings: IKSettings) -> None:
        robot = dynamics.robot
        self.dynamics, self.robot, self.s, self.settings = dynamics, robot, s, settings
        n = s.size
        self.Q = np.empty((n, robot.nq))
        self.dQ = np.empty((n, robot.nv))
        self.ddQ = np.empty((n, robot.nv))
        self.solved = np.zeros(n, dtype=bool)
        self.C: FloatArray | None = None
        self.null: tuple[FloatArray, FloatArray] | None = None
        #: The largest |q''| of the continuation's nodes: the interpolation's error scale
        #: (set by coarse_segments).
        self.scale = 0.0

    def start(self, q_start: FloatArray) -> None:
        """Solve the first node from the seed (damped; the closest point on the path
        and the null-space rows for a redundant arm)."""
        dynamics, robot, settings = self.dynamics, self.robot, self.settings
        s0 = float(self.s[0])
        q = solve_ik(dynamics, s0, q_start, settings, damped=True)
        if dynamics.redundancy:
            q = closest_on_path(dynamics, s0, q_start, q, settings)
            J2 = robot.tool_point_and_jacobian(q, dynamics.coords.space)[1]
            self.C = frozen(np.linalg.svd(J2)[2][J2.shape[0]:].copy())  # (nv - m, nv)
            self.null = (self.C, q.copy())
        self._solve(0, q)

    def _solve(self, i: int, guess: FloatArray) -> FloatArray:
        """Solve node ``i`` by Newton from ``guess``; store it; return the step from the guess."""
        s = float(self.s[i])
        coords = self.dynamics.coords
        q, tool = _newton(self.robot, coords.space, coords.path_point(s), guess, self.settings,
                          s=s, null_rows=self.null)
        # the last Newton iteration's kinematics; p = [x_d, s] to the Newton tolerance
        dq, ddq = self.dynamics.joint_derivatives(q, s, self.C, tool=tool, on_path=True)
        self.Q[i], self.dQ[i], self.ddQ[i] = q, dq, ddq
        self.solved[i] = True
        return self.robot.difference(guess, q)

    def follow(self, a: int, b: int) -> None:
        """Solve node ``b`` by continuation from the solved node ``a``, halving the step
        where the predictor does not carry."""
        try:
            self._check_jump(a, b, self._solve(b, self._predict(a, b)))
            if b - a > 1 and not self._tangents_agree(a, b):
                raise KinematicsError("the step is too long for the predictor", s=float(self.s[b]))
        except (KinematicsError, PathDomainError):
            self.solved[b] = False
            if b - a == 1:
                raise
            mid = (a + b) // 2
            self.follow(a, mid)
            self.follow(mid, b)

    def coarse_segments(
        self, coarse: list[int]
    ) -> list[tuple[int, int, tuple[float, float] | None]]:
        """The continuation's segments ``(a, b, parent)`` that hold unsolved nodes; a pair
        of them ``(a, m), (m, b)`` of one length gets as ``parent`` the errors ``(q'', q)``
        at ``m`` of the interpolation over ``(a, b)`` (the next level's first ratio). Also
        sets the error scale of ``q''``, the largest ``|q''|`` of the solved nodes."""
        self.scale = float(np.max(np.abs(self.ddQ[self.solved]), initial=0.0))
        segments: list[tuple[int, int, tuple[float, float] | None]] = []
        nodes = np.array(coarse)
        a, m, b = nodes[:-2:2], nodes[1:-1:2], nodes[2::2]
        pairs = np.flatnonzero(m - a == b - m)
        errors: dict[int, tuple[float, float]] = {}
        if pairs.size:
            a, m, b = a[pairs], m[pairs], b[pairs]
            q, _, ddq = _hermite(self.s[a], self.Q[a], self.dQ[a], self.ddQ[a], self.s[b],
                                 self.Q[b], self.dQ[b], self.ddQ[b], self.s[m], self.robot)
            if self.robot.nq == self.robot.nv:
                dq = self.Q[m] - q
            else:
                dq = np.array([self.robot.difference(g, e) for g, e in zip(q, self.Q[m],
                                                                           strict=True)])
            ddq_errors = np.max(np.abs(self.ddQ[m] - ddq), axis=1).tolist()
            q_errors = np.max(np.abs(dq), axis=1).tolist()
            for k, (ak, mk) in enumerate(zip(a.tolist(), m.tolist(), strict=True)):
                errors[ak] = errors[mk] = (ddq_errors[k], q_errors[k])
        for left, right in zip(coarse[:-1], coarse[1:], strict=True):
            if right - left > 1:
                segments.append((left, right, errors.get(left)))
        return segments

    def refine(
        self, segments: list[tuple[int, int, tuple[float, float] | None]]
    ) -> list[tuple[int, int, tuple[float, float] | None]]:
        """Solve the midpoints of segments ``(a, b, parent)`` between solved nodes ``a`` and
        ``b``; return the halves that still need a midpoint, each with this segment's
        errors ``(q'', q)`` as their ``parent`` (None at the first level)."""
        a, b = np.array([segment[:2] for segment in segments]).T
        c = (a + b) // 2
        guesses = _hermite(self.s[a], self.Q[a], self.dQ[a], self.ddQ[a], self.s[b],
                           self.Q[b], self.dQ[b], self.ddQ[b], self.s[c], self.robot)
        finer = []
        tolerances = (self.settings.interpolation_tolerance * self.scale,
                      self.settings.interpolation_q_tolerance)
        for k, (ak, bk, ck) in enumerate(zip(a.tolist(), b.tolist(), c.tolist(), strict=True)):
            try:
                correction = self._solve(ck, guesses[0][k])  # the tangent from the guess
                self._check_jump(ak, ck, correction)
            except (KinematicsError, PathDomainError):
                # the guess is no good (another branch lies near): node by node
                self.solved[ak + 1:bk] = False
                for i in range(ak, bk - 1):
                    self.follow(i, i + 1)
                self._check_meets(bk - 1, bk)
                continue
            errors = (max(map(abs, (self.ddQ[ck] - guesses[2][k]).tolist())),
                      max(map(abs, correction.tolist())))
            if any(_halves_error(error, parent, smooth) > tolerance
                   for error, parent, smooth, tolerance in zip(
                       errors, segments[k][2] or (None, None), _SMOOTH_RATIOS, tolerances,
                       strict=True)):
                finer.extend((*half, errors) for half in ((ak, ck), (ck, bk))
                             if half[1] - half[0] > 1)
        return finer

    def _tangents_agree(self, a: int, b: int) -> bool:
        """Whether ``q'`` turns by less than 25 degrees and changes its length by less than
        25 % from node ``a`` to node ``b``: a step of the continuation longer than one grid
        node must, or it may have crossed to another branch where ``q'`` is large (the
        jump check's allowance grows with ``|q'|``)."""
        da, db = self.dQ[a], self.dQ[b]
        na, nb = math.sqrt(da.dot(da)), math.sqrt(db.dot(db))
        return bool(da.dot(db) >= 0.9 * na * nb and 0.8 * na <= nb <= 1.25 * na)

    def _check_meets(self, a: int, b: int) -> None:
        """Raise if node ``b``, solved before, is not where continuation from ``a`` leads."""
        self._check_jump(a, b, self.robot.difference(self._predict(a, b), self.Q[b]))

    def _predict(self, a: int, b: int) -> FloatArray:
        """The second-order predictor of node ``b`` from the solved node ``a``."""
        ds = float(self.s[b] - self.s[a])
        return pin.integrate(self.robot.model, self.Q[a],
                             self.dQ[a] * ds + 0.5 * self.ddQ[a] * ds * ds)

    def _check_jump(self, a: int, b: int, correction: FloatArray) -> None:
        """Raise if node ``b`` lies farther from the predictor from node ``a`` (by the
        tangent ``correction``) than half the predicted step: another branch."""
        jump = math.sqrt(correction.dot(correction))
        dq = self.dQ[a]
        step = math.sqrt(dq.dot(dq)) * abs(float(self.s[b] - self.s[a]))
        if jump > 0.5 * step + 1e-6:
            raise KinematicsError(
                f"the inverse kinematics jumped between s = {self.s[a]:.6g} and "
                f"s = {self.s[b]:.6g} (|dq| {jump:.3g} rad against a predicted "
                f"{step:.3g} rad): the arm passes near a singularity or the grid is too coarse",
                s=float(self.s[b]),
            )

    def interpolated(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``Q, dQ, ddQ`` with the unsolved nodes interpolated between the solved."""
        Q, dQ, ddQ = self.Q, self.dQ, self.ddQ
        if self.solved.all():
            return Q, dQ, ddQ
        known = np.flatnonzero(self.solved)
        exact = JointPath(s=self.s[known], q=Q[known], dq=dQ[known], ddq=ddQ[known])
        missing = np.flatnonzero(~self.solved)
        Q[missing], dQ[missing], ddQ[missing] = exact.evaluate_many(self.s[missing], self.robot)
        return Q, dQ, ddQ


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

    Only joints with one coordinate per dof (revolute, prismatic) are checked, each
    finite limit on its own; continuous joints (``cos``/``sin`` coordinates) and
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
    # an infinite limit bounds nothing (no q is beyond it); a finite one is checked even
    # when the joint's other side is unlimited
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
