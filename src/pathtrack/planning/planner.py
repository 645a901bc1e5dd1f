"""The minimum-time planner along a path (Section III) for any square arm.

Pipeline: grid on ``s`` -> the arm along the path (inverse kinematics, exact
``q'`` and ``q''``, :mod:`pathtrack.dynamics.joint_path`) -> per-joint torque
constraints of eq (13) on ``(sdd, sd^2)`` at every node -> the robot-free
solver of :mod:`pathtrack.planning.topp` -> a :class:`PathProfile`.

On the path (``xd = xdd = 0``) the torque is

.. math::
    \\tau = a(s) \\ddot s + b(s) \\dot s^2 + c(s), \\quad
    a = M q', \\quad b = M q'' + C(q, q') q', \\quad c = g,

so ``a = rnea(q, 0, q') - g`` and ``b = rnea(q, q', q'') - g``.

**Torque limits between the nodes.** The solver enforces the limits at both
ends of every segment (with the segment's constant ``sdd``). Inside a segment
the torque ``f(s) = a(s) u + b(s) x(s) + c(s)`` leaves its chord by at most
``h^2 / 8 max |f''|``, ``f'' = a'' u + b'' x + 4 b' u + c''``. The planner
estimates ``f''`` from the node values of the first solution, tightens the
limits at every node by twice that bound and solves once more, so that the
trajectory resampled in time keeps every torque within its limit (checked at
1 kHz by :func:`resample_torques`).

**Robust plans.** With ``PlannerSettings(uncertainty=UncertaintySet(...))``
the rows above are built for every vertex model of the set on the same joint
path (the path is kinematic), each with its own interior margin, and stacked
into one problem: the torque is multilinear in the set's parameters, so the
profile then keeps every model of the set within its limits
(:mod:`pathtrack.planning.uncertainty`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from pathtrack.arrays import FloatArray
from pathtrack.dynamics.joint_path import (
    IKSettings,
    JointPath,
    check_position_limits,
    compute_joint_path,
    solve_ik,
)
from pathtrack.dynamics.path_dynamics import PathDynamics
from pathtrack.exceptions import InfeasiblePathError, LimitsError, PathtrackWarning
from pathtrack.planning.constraints import PathInequalities
from pathtrack.planning.profile import PathProfile
from pathtrack.planning.topp import solve_topp
from pathtrack.planning.uncertainty import UncertaintySet


@dataclasses.dataclass(frozen=True, eq=False)
class Plan:
    """A planned nominal trajectory along the path.

    Attributes:
        profile: ``sd_n(s)``, ``sdd_n(s)``, the time law and the controllable boundary.
        joint_path: The arm along the path at the grid nodes.
        inequalities: The constraints the profile satisfies at the nodes.
        timings: Wall-clock seconds of each stage (``joint_path``,
            ``constraints``, ``solve``, ``planning`` = constraints + solve(s);
            robust plans also ``vertex_models``, part of ``constraints``).
        settings: The planner settings it was planned with (None if unknown).
    """

    profile: PathProfile
    joint_path: JointPath
    inequalities: PathInequalities
    timings: Mapping[str, float]
    settings: PlannerSettings | None = None

    def sample(self, dynamics: PathDynamics, rate_hz: float = 1000.0, *,
               t: npt.ArrayLike | None = None) -> TorqueSamples:
        """The trajectory in time: ``q, qd, qdd`` and the torque ``tau`` (Pinocchio's
        rnea), at ``k / rate_hz`` or at the times ``t`` (in ``[0, duration]``).

        ``dynamics`` is the one the plan was made with (its robot and path); the
        configuration at each time comes from the inverse kinematics, as the 1 kHz
        torque check does (:func:`resample_torques`).
        """
        return resample_torques(self, dynamics, rate_hz, t=t)

    @property
    def duration(self) -> float:
        """Duration of the nominal trajectory, in [s]."""
        return self.profile.duration


@dataclasses.dataclass(frozen=True)
class PlannerSettings:
    """Settings of :class:`MinTimePlanner`.

    Attributes:
        grid_points: Number N of grid segments (N + 1 nodes, uniform in s).
        torque_scale: Plan with this fraction of the torque limits, in (0, 1].
        velocity_limits: Keep every joint speed ``|qd_k| = |q_k'(s) sd|`` within
            limits: True (default) for the URDF's ``velocity`` limits, which
            must then be positive and finite for every joint; the limits
            themselves, shape ``(nv,)``, in [rad/s] (``inf`` for none); or
            False to plan under the torque limits alone.
        acceleration_limits: Optional ``|qdd_k|`` limits, shape ``(nv,)``, in [rad/s^2].
        interior_margin: Tighten the node limits by the estimated torque bulge
            inside the segments (see the module docstring); True by default.
        uncertainty: Plan a profile within the (scaled) torque limits for every
            model of this set instead of the nominal model alone: the torque rows
            of each vertex model are stacked (named ``"joint2 @ mass x1.3"``),
            each with its own interior margin, and solved once (see
            :mod:`pathtrack.planning.uncertainty`). The nominal model is then
            constrained only if it lies in the set. None (default): nominal plan.
    """

    grid_points: int = 1000
    torque_scale: float = 1.0
    velocity_limits: bool | tuple[float, ...] = True
    acceleration_limits: tuple[float, ...] | None = None
    interior_margin: bool = True
    uncertainty: UncertaintySet | None = None

    def __post_init__(self) -> None:
        if self.grid_points < 2:
            raise ValueError(f"grid_points must be >= 2, got {self.grid_points}")
        if not 0 < self.torque_scale <= 1:
            raise LimitsError(f"torque_scale must be in (0, 1], got {self.torque_scale}")
        if self.uncertainty is not None and not isinstance(self.uncertainty, UncertaintySet):
            raise TypeError(f"PlannerSettings.uncertainty must be an UncertaintySet or None, got "
                            f"{type(self.uncertainty).__name__}")


class MinTimePlanner:
    """Plan the minimum-time motion along a path under torque limits.

    Args:
        dynamics: Robot and path coordinates (square arm).
        settings: Planner settings.
        ik: Inverse kinematics settings.

    Raises:
        ModelError: If ``settings.uncertainty`` does not fit the robot (its
            per-link intervals are not one per joint).
        LimitsError: If velocity limits are asked for and a joint has none
            (a URDF ``velocity`` of 0 or missing), or they have the wrong shape.
    """

    def __init__(
        self,
        dynamics: PathDynamics,
        settings: PlannerSettings | None = None,
        ik: IKSettings | None = None,
    ) -> None:
        self.dynamics = dynamics
        self.settings = settings if settings is not None else PlannerSettings()
        self.ik = ik if ik is not None else IKSettings()
        if self.dynamics.robot.friction.any():
            import warnings

            warnings.warn(
                "the robot model has viscous friction; the planner leaves it out (its "
                "torque is linear in sd, not in sd^2) and the controller compensates it",
                PathtrackWarning,
                stacklevel=2,
            )
        if self.settings.uncertainty is not None:
            self.settings.uncertainty.check(self.dynamics.robot)
        self._vmax = self._velocity_limits()

    def grid(self) -> FloatArray:
        """Return the grid nodes, shape ``(N+1,)``."""
        s0, sf = self.dynamics.coords.s_range
        return np.linspace(s0, sf, self.settings.grid_points + 1)

    def plan(
        self, q_start: npt.ArrayLike, *, sd_start: float = 0.0, sd_end: float = 0.0
    ) -> Plan:
        """Plan from rest to rest (or between the given path velocities).

        Args:
            q_start: Seed configuration for the inverse kinematics at ``s0``
                (its branch is kept along the path), shape ``(nq,)``.
            sd_start: Path velocity at ``s0``, in the path's unit per second.
            sd_end: Path velocity at ``sf``.

        Raises:
            KinematicsError: The path leaves the workspace or crosses a singularity.
            InfeasiblePathError: No motion satisfies the limits; names s and the joint.
        """
        start = time.perf_counter()
        joint_path = compute_joint_path(self.dynamics, self.grid(), q_start, self.ik)
        elapsed = time.perf_counter() - start
        plan = self.plan_joint_path(joint_path, sd_start=sd_start, sd_end=sd_end)
        timings = dict(plan.timings)
        timings["joint_path"] = elapsed
        timings["total"] = elapsed + timings["planning"]
        return dataclasses.replace(plan, timings=timings)

    def plan_joint_path(
        self, joint_path: JointPath, *, sd_start: float = 0.0, sd_end: float = 0.0
    ) -> Plan:
        """Plan on a given joint path (its grid is the planner's grid).

        With ``settings.uncertainty`` the torque rows of every vertex model are
        computed on this (kinematic) joint path and stacked; the profile's
        ``metadata`` then holds ``uncertainty`` (the set) and
        ``uncertainty_vertices`` (their number), and ``timings`` the seconds
        spent building the vertex models (``vertex_models``).
        """
        robot = self.dynamics.robot
        settings = self.settings
        t0 = time.perf_counter()
        labels, models = self._torque_models()
        t_models = time.perf_counter() - t0
        coefficients = [torque_coefficients(model, joint_path) for model in models]
        a, b, c = (np.hstack([coef[k] for coef in coefficients]) for k in range(3))  # (N+1, V nv)
        scale = settings.torque_scale
        count = len(models)
        names = tuple(robot.joint_names[: robot.nv]) if len(robot.joint_names) == robot.nv else None
        torque_names = names
        if settings.uncertainty is not None:
            joints = names or tuple(f"row {k}" for k in range(robot.nv))
            torque_names = tuple(f"{joint} @ {label}" for label in labels for joint in joints)
        tau_min = np.tile(robot.tau_min * scale, count)  # (V nv,)
        tau_max = np.tile(robot.tau_max * scale, count)
        torque = PathInequalities.from_affine(a, b, c, tau_min, tau_max, names=torque_names)
        extra = self._kinematic_rows(joint_path, names)
        inequalities = torque if extra is None else torque.stack(extra)
        x_max = self._velocity_curve(joint_path)
        t1 = time.perf_counter()
        profile = solve_topp(joint_path.s, inequalities, x_max=x_max,
                             sd_start=sd_start, sd_end=sd_end)
        if settings.interior_margin:
            margin = interior_margin(joint_path.s, a, b, c, profile.u, profile.x)
            lower, upper = torque.lower + margin, torque.upper - margin  # (N+1, V nv)
            if np.any(lower > upper):
                i, k = (int(v) for v in np.argwhere(lower > upper)[0])
                s_i = float(joint_path.s[i])
                # the margin shrinks as h^2: the grid that would leave half the room
                need = np.broadcast_to(margin, lower.shape)[i, k] / np.maximum(
                    torque.upper[i, k] - torque.lower[i, k], 1e-300)
                suggest = int(math.ceil(settings.grid_points * math.sqrt(4.0 * need) / 100)) * 100
                raise InfeasiblePathError(
                    f"at s = {s_i:.6g} (node {i}) the torque limits of "
                    f"'{torque.row_names[k]}' leave no room for the curvature of the torque "
                    f"between the grid nodes (the joint path bends sharply there, as near a "
                    f"singular configuration); use more grid "
                    f"points than {settings.grid_points} (planner.grid_points or "
                    f"--grid-points), about {max(suggest, 2 * settings.grid_points)}",
                    s=s_i, s_index=i, joint=torque.row_names[k],
                )
            tightened = dataclasses.replace(torque, lower=lower, upper=upper)
            inequalities = tightened if extra is None else tightened.stack(extra)
            profile = solve_topp(joint_path.s, inequalities, x_max=x_max,
                                 sd_start=sd_start, sd_end=sd_end)
        if settings.uncertainty is not None:
            profile = dataclasses.replace(profile, metadata={
                **profile.metadata,
                "uncertainty": settings.uncertainty.to_dict(),
                "uncertainty_vertices": count,
            })
        t2 = time.perf_counter()
        timings = {"constraints": t1 - t0, "solve": t2 - t1, "planning": t2 - t0}
        if settings.uncertainty is not None:
            timings["vertex_models"] = t_models
        return Plan(profile=profile, joint_path=joint_path, inequalities=inequalities,
                    timings=timings, settings=settings)

    def _torque_models(self) -> tuple[tuple[str, ...], tuple[PathDynamics, ...]]:
        """Labels and path dynamics of the models whose torque rows the plan obeys."""
        uncertainty = self.settings.uncertainty
        if uncertainty is None:
            return ("nominal",), (self.dynamics,)
        uncertainty.check(self.dynamics.robot)
        vertices = uncertainty.vertices()
        models = tuple(PathDynamics(vertex.build(self.dynamics.robot), self.dynamics.coords)
                       for vertex in vertices)
        return tuple(vertex.label for vertex in vertices), models

    def _kinematic_rows(
        self, joint_path: JointPath, names: tuple[str, ...] | None
    ) -> PathInequalities | None:
        limits = self.settings.acceleration_limits
        if limits is None:
            return None
        amax = np.asarray(limits, dtype=float)
        if amax.shape != (self.dynamics.robot.nv,) or np.any(amax <= 0):
            raise LimitsError(f"acceleration_limits must be positive with shape "
                              f"({self.dynamics.robot.nv},), got {amax}")
        acc_names = None if names is None else tuple(f"{n} acceleration" for n in names)
        return PathInequalities(coef_u=joint_path.dq, coef_x=joint_path.ddq,
                                lower=np.broadcast_to(-amax, joint_path.dq.shape),
                                upper=np.broadcast_to(amax, joint_path.dq.shape),
                                names=acc_names)

    def _velocity_limits(self) -> FloatArray | None:
        """The joint speed limits the plan keeps, shape ``(nv,)``, in [rad/s]; None for none."""
        limits = self.settings.velocity_limits
        if limits is False:
            return None
        robot = self.dynamics.robot
        names = robot.joint_names
        if limits is True:
            vmax = np.array(robot.model.velocityLimit, dtype=float)  # (nv,)
            bad = [k for k in range(robot.nv) if not 0 < vmax[k] < np.inf]
            if bad:
                listed = ", ".join(f"{names[k]!r} ({vmax[k]:g})" for k in bad)
                raise LimitsError(
                    f"{robot.name}: the URDF gives no usable velocity limit for joint(s) "
                    f"{listed}: 0 or missing; give them in the URDF (<limit velocity=...>), "
                    f"pass PlannerSettings(velocity_limits=(...)) with {robot.nv} limits in "
                    "[rad/s] (inf for none), or opt out with velocity_limits=False "
                    "([planner] velocity_limits = false)"
                )
            return vmax
        vmax = np.asarray(limits, dtype=float)
        if vmax.shape != (robot.nv,) or np.any(~(vmax > 0)):
            raise LimitsError(f"velocity limits must be positive (inf for none) with shape "
                              f"({robot.nv},), got {vmax}")
        return vmax

    def _velocity_curve(self, joint_path: JointPath) -> FloatArray | None:
        """``x = sd^2`` at which the fastest joint reaches its speed limit, per node, (N+1,).

        Within a segment ``x`` is linear in ``s`` (constant ``sdd``), so it stays below
        its larger end; ``|dq/ds|`` can bulge above both ends. Each node is therefore held
        to the largest ``|dq/ds|`` inside its two segments, and the joint speeds keep
        their limits between the nodes too (at the nodes alone they went 4e-5 over).
        """
        vmax = self._vmax
        if vmax is None:
            return None
        # sampled maxima, raised by 1e-6 for what falls between the samples (5.6e-8 measured)
        bulge = joint_path.max_speed_factor(self.dynamics.robot) * (1.0 + 1e-6)  # (N, nv)
        speed = np.abs(joint_path.dq)  # (N+1, nv)
        speed[:-1] = np.maximum(speed[:-1], bulge)
        speed[1:] = np.maximum(speed[1:], bulge)
        with np.errstate(divide="ignore"):
            ratio = (vmax[None, :] / speed) ** 2  # (N+1, nv)
        return np.min(ratio, axis=1)


def torque_coefficients(
    dynamics: PathDynamics, joint_path: JointPath
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return ``a = M q'``, ``b = M q'' + C(q, q') q'`` and ``c = g`` at every node.

    Each has shape ``(N+1, nv)``, in [N m] per unit of ``sdd``, ``sd^2`` and 1.
    Viscous friction of the model is left out (it is linear in ``sd``).
    """
    robot = dynamics.robot
    model, data = robot.model, robot.data
    n, nv = joint_path.dq.shape
    a = np.empty((n, nv))
    b = np.empty((n, nv))
    c = np.empty((n, nv))
    zero = np.zeros(nv)
    rnea, gravity = pin.rnea, pin.computeGeneralizedGravity
    rows = zip(joint_path.q, joint_path.dq, joint_path.ddq, strict=True)
    for i, (q, dq, ddq) in enumerate(rows):
        c[i] = gravity(model, data, q)
        a[i] = rnea(model, data, q, zero, dq)  # M q' + g
        b[i] = rnea(model, data, q, dq, ddq)  # M q'' + C(q, q') q' + g
    a -= c
    b -= c
    return a, b, c


def interior_margin(
    s: FloatArray, a: FloatArray, b: FloatArray, c: FloatArray, u: FloatArray, x: FloatArray
) -> FloatArray:
    """Return, per node and joint, twice the bound of the torque's bulge between nodes.

    Args:
        s: Grid, shape ``(N+1,)``.
        a, b, c: Torque coefficients, each ``(N+1, nv)``.
        u: Path acceleration per segment, ``(N,)``.
        x: Squared path velocity at the nodes, ``(N+1,)``.

    Returns:
        Margins, shape ``(N+1, nv)``, in [N m]: at each node the larger of the
        bounds of its two segments.
    """
    h = np.diff(s)  # (N,)

    def second(f: FloatArray) -> FloatArray:  # |f''| at the nodes, (N+1, nv)
        d = np.diff(f, axis=0) / h[:, None]  # (N, nv)
        dd = np.zeros_like(f)
        dd[1:-1] = np.abs(np.diff(d, axis=0)) / (0.5 * (h[1:] + h[:-1]))[:, None]
        dd[0], dd[-1] = dd[1], dd[-2]
        return dd

    def first(f: FloatArray) -> FloatArray:  # |f'| on the segments, (N, nv)
        return np.abs(np.diff(f, axis=0)) / h[:, None]

    a2, b2, c2 = second(a), second(b), second(c)
    seg = lambda f: np.maximum(f[:-1], f[1:])  # noqa: E731 - node values -> segment bound
    x_seg = np.maximum(x[:-1], x[1:])[:, None]
    u_seg = np.abs(u)[:, None]
    bulge = seg(a2) * u_seg + seg(b2) * x_seg + 4.0 * first(b) * u_seg + seg(c2)  # (N, nv)
    bound = 2.0 * (h[:, None] ** 2 / 8.0) * bulge
    margin = np.zeros_like(a)
    margin[:-1] = bound
    margin[1:] = np.maximum(margin[1:], bound)
    return margin


@dataclasses.dataclass(frozen=True, eq=False)
class TorqueSamples:
    """The nominal trajectory resampled in time, with its inverse dynamics.

    Attributes:
        t: Times, shape ``(K,)``, in [s].
        s: Path parameter, ``(K,)``.
        sd: Path velocity, ``(K,)``.
        sdd: Path acceleration, ``(K,)``.
        q: Configurations, ``(K, nq)``.
        tau: Inverse dynamics (Pinocchio's rnea), ``(K, nv)``, in [N m].
        peak_ratio: ``max |tau_k| / limit_k`` over samples and joints (the
            limit on the side of the torque's sign).
        qd: Joint velocities ``q'(s) sd``, ``(K, nv)``, in [rad/s].
        qdd: Joint accelerations ``q'(s) sdd + q''(s) sd^2``, ``(K, nv)``, in [rad/s^2].
    """

    t: FloatArray
    s: FloatArray
    sd: FloatArray
    sdd: FloatArray
    q: FloatArray
    tau: FloatArray
    peak_ratio: float
    qd: FloatArray
    qdd: FloatArray


def resample_torques(
    plan: Plan, dynamics: PathDynamics, rate_hz: float = 1000.0, *,
    t: npt.ArrayLike | None = None,
) -> TorqueSamples:
    """Resample the nominal trajectory in time and compute its torques exactly.

    At every sample the configuration comes from inverse kinematics at
    ``s(t)`` (seeded by the joint path's interpolation), ``q'`` and ``q''``
    from the path kinematics, and the torque from ``pin.rnea(q, q' sd,
    q' sdd + q'' sd^2)``, with ``sdd`` the constant acceleration of the segment.

    Raises:
        KinematicsError: If a sample puts a joint past its position limits
            (:func:`~pathtrack.dynamics.joint_path.check_position_limits`).
    """
    robot = dynamics.robot
    samples = plan.profile.sample(rate_hz) if t is None else plan.profile.sample_at(t)
    k = samples.t.size
    Q = np.empty((k, robot.nq))
    tau = np.empty((k, robot.nv))
    Qd = np.empty((k, robot.nv))
    Qdd = np.empty((k, robot.nv))
    for i in range(k):
        s = float(samples.s[i])
        q_guess, _, _ = plan.joint_path.evaluate(s, robot)
        q = solve_ik(dynamics, s, q_guess, null_rows=plan.joint_path.null_constraint)
        dq, ddq = dynamics.joint_derivatives(q, s, plan.joint_path.null_rows)
        sd, sdd = float(samples.sd[i]), float(samples.sdd[i])
        Q[i], Qd[i], Qdd[i] = q, dq * sd, dq * sdd + ddq * sd * sd
        tau[i] = pin.rnea(robot.model, robot.data, q, Qd[i], Qdd[i])
    check_position_limits(robot, Q, samples.s)
    peak = float(np.max(robot.torque_ratio(tau))) if k else 0.0
    return TorqueSamples(t=samples.t, s=samples.s, sd=samples.sd, sdd=samples.sdd, q=Q,
                         tau=tau, peak_ratio=peak, qd=Qd, qdd=Qdd)
