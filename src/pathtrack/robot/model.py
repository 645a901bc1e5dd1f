"""RobotModel: a URDF arm through Pinocchio, with its tool frame and torque limits.

The equation of motion is the paper's eq (6),

.. math::
    M(\\theta) \\ddot\\theta + b(\\theta, \\dot\\theta) = \\tau, \\qquad
    b = h(\\theta, \\dot\\theta) + \\Gamma \\dot\\theta + g(\\theta),

with ``M`` from ``pin.crba``, ``h + g`` from ``pin.nonLinearEffects`` and the
viscous friction matrix ``Gamma`` of the model (zero unless given). The tool's
operational point ``y``, its Jacobian ``J2 = dy/dtheta`` and the drift
``J2dot @ v`` come from Pinocchio's frame kinematics in ``LOCAL_WORLD_ALIGNED``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from pathtrack.arrays import FloatArray, as_vector, frozen
from pathtrack.exceptions import LimitsError, ModelError, ShapeError
from pathtrack.robot.spaces import OperationalSpace

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ToolKinematics(NamedTuple):
    """The tool's operational point, Jacobian and drift at one state (immutable).

    Attributes:
        y: Operational point, shape ``(space.point_size,)``; [m] and [rad].
        jacobian: ``J2 = dy/dtheta``, shape ``(m, nv)``.
        drift: ``J2dot @ v``, shape ``(m,)``; [m/s^2] and [rad/s^2].
        rotation: Tool orientation in the world, shape ``(3, 3)``.
    """

    y: FloatArray
    jacobian: FloatArray
    drift: FloatArray
    rotation: FloatArray


class ToolDynamics(NamedTuple):
    """The tool kinematics and the joint-space dynamics at one state (immutable).

    Attributes:
        y, jacobian, drift: As in :class:`ToolKinematics`.
        M: Joint-space inertia, shape ``(nv, nv)``, in [kg m^2].
        b: ``h(q, v) + Gamma v + g(q)`` of eq (6), shape ``(nv,)``, in [N m].
    """

    y: FloatArray
    jacobian: FloatArray
    drift: FloatArray
    M: FloatArray
    b: FloatArray


class RobotModel:
    """A robot arm: Pinocchio model and data, tool frame, torque limits, friction.

    Build one with :func:`pathtrack.load_robot`. The object is not thread-safe
    (it owns one ``pin.Data``); call :meth:`copy` for another thread.

    Attributes:
        name: Robot name (registry name or the URDF's robot name).
        model: The Pinocchio model (with locked joints removed).
        urdf_path: The URDF it was built from (None for :meth:`from_pinocchio`).
        package_dirs: Folders that ``package://`` mesh URIs resolve against.
        locked_joints: Names of the joints fixed at build time, with their values.
        tool_frame: Name of the tool frame.
        tool_frame_id: Its Pinocchio frame index.
        tau_min: Lower torque limits, shape ``(nv,)``, in [N m].
        tau_max: Upper torque limits, shape ``(nv,)``, in [N m].
        friction: Viscous friction matrix ``Gamma`` of eq (6), shape ``(nv, nv)``,
            in [N m s/rad].
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        name: str,
        urdf_path: Path | None,
        package_dirs: Sequence[Path] = (),
        locked_joints: Mapping[str, float] | None = None,
        tool_frame: str | None = None,
        torque_limits: npt.ArrayLike | Mapping[str, float | tuple[float, float]] | None = None,
        friction: npt.ArrayLike | None = None,
    ) -> None:
        self.name = name
        self.model = model
        self.data = model.createData()
        self.urdf_path = None if urdf_path is None else Path(urdf_path)
        self.package_dirs = tuple(Path(p) for p in package_dirs)
        self.locked_joints = dict(locked_joints or {})
        self.tool_frame = tool_frame if tool_frame is not None else _last_frame(model)
        self.tool_frame_id = _frame_id(model, self.tool_frame)
        self.tau_min, self.tau_max = _torque_limits(model, torque_limits)
        self.friction = _friction_matrix(friction, model.nv)
        self._has_friction = bool(np.any(self.friction))
        self._zero_v = np.zeros(model.nv)

    @classmethod
    def from_pinocchio(
        cls,
        model: pin.Model,
        *,
        name: str | None = None,
        tool_frame: str | None = None,
        torque_limits: npt.ArrayLike | Mapping[str, float | tuple[float, float]] | None = None,
        friction: npt.ArrayLike | None = None,
    ) -> RobotModel:
        """A robot from a Pinocchio model built in code (as pink and toppra take one).

        The model is copied. It has no URDF, so there are no shapes for the viewer
        and a run of it cannot name its robot for ``pathtrack play``.

        Args:
            model: The kinematic and inertial model.
            name: Default: the model's name, else ``"robot"``.
            tool_frame, torque_limits, friction: As for :func:`~pathtrack.robot.load_robot`;
                torque limits default to the model's ``effortLimit``.

        Raises:
            ModelError: Not a ``pin.Model``, no joint, or a body with a mass or an
                inertia that is not finite, or negative.
            LimitsError: Missing or non-positive torque limits.
        """
        if not isinstance(model, pin.Model):
            raise ModelError(f"expected a pinocchio.Model, got {type(model).__name__}")
        if model.nv == 0:
            raise ModelError("the model has no moving joint")
        check_inertias(model, "the model")
        return cls(pin.Model(model), name=name or model.name or "robot", urdf_path=None,
                   tool_frame=tool_frame, torque_limits=torque_limits, friction=friction)

    # ------------------------------------------------------------------ sizes
    @property
    def nq(self) -> int:
        """Size of a configuration vector."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Number of joint velocities (degrees of freedom)."""
        return self.model.nv

    @property
    def joint_names(self) -> list[str]:
        """Names of the moving joints, in velocity order (one per dof for 1-dof joints)."""
        return [self.model.names[j] for j in range(1, self.model.njoints)]

    def __repr__(self) -> str:
        return (
            f"RobotModel({self.name!r}, nq={self.nq}, nv={self.nv}, tool={self.tool_frame!r}, "
            f"tau_max={np.array2string(self.tau_max, precision=3)})"
        )

    def summary(self) -> str:
        """Return a multi-line human-readable description."""
        lines = [
            f"robot      {self.name}  ({self.urdf_path})",
            f"dof        nq = {self.nq}, nv = {self.nv}",
            f"tool frame {self.tool_frame}",
        ]
        for k, joint in enumerate(self.joint_names):
            lines.append(
                f"  {joint:<24s} tau in [{self.tau_min[k]:9.3f}, {self.tau_max[k]:9.3f}] N m"
            )
        if self.locked_joints:
            locked = ", ".join(f"{k}={v:g}" for k, v in self.locked_joints.items())
            lines.append(f"locked     {locked}")
        q = self.neutral()
        y = self.operational_point(q, OperationalSpace.POSITION)
        lines.append(f"tool at neutral q: {np.array2string(y, precision=4)} m")
        return "\n".join(lines)

    def copy(self) -> RobotModel:
        """Return a copy with its own ``pin.Data`` (the ``pin.Model`` is shared, never mutated)."""
        other = object.__new__(RobotModel)
        other.__dict__.update(self.__dict__)
        other.data = self.model.createData()
        return other

    def with_limits(
        self,
        torque_limits: npt.ArrayLike | Mapping[str, float | tuple[float, float]] | None = None,
        *,
        scale: float = 1.0,
    ) -> RobotModel:
        """Return a copy with other torque limits (or these limits times ``scale``).

        Args:
            torque_limits: As for :func:`pathtrack.load_robot`; None keeps the current ones.
            scale: Factor applied to both bounds, ``> 0``.
        """
        if not scale > 0:
            raise LimitsError(f"torque limit scale must be positive, got {scale}")
        other = self.copy()
        if torque_limits is not None:
            other.tau_min, other.tau_max = _torque_limits(self.model, torque_limits)
        other.tau_min = frozen(other.tau_min * scale)
        other.tau_max = frozen(other.tau_max * scale)
        return other

    def with_friction(self, friction: npt.ArrayLike | None) -> RobotModel:
        """Return a copy whose model has the viscous friction ``Gamma`` (matrix or diagonal)."""
        other = self.copy()
        other.friction = _friction_matrix(friction, self.nv)
        other._has_friction = bool(np.any(other.friction))
        return other

    # ------------------------------------------------------------ configurations
    def neutral(self) -> FloatArray:
        """Return Pinocchio's neutral configuration, shape ``(nq,)``."""
        return np.asarray(pin.neutral(self.model), dtype=float)

    def random_configuration(self, rng: np.random.Generator) -> FloatArray:
        """Draw a configuration uniformly within the joint limits (bounded to +-pi).

        Args:
            rng: The random generator to draw from.

        Returns:
            A configuration, shape ``(nq,)``.
        """
        lower = np.maximum(self.model.lowerPositionLimit, -np.pi)
        upper = np.minimum(self.model.upperPositionLimit, np.pi)
        tangent = rng.uniform(-np.pi, np.pi, self.nv)
        q = pin.integrate(self.model, self.neutral(), tangent)
        # Joints with a bounded 1-dof coordinate get a draw within their limits.
        for j in range(1, self.model.njoints):
            joint = self.model.joints[j]
            if joint.nq == 1:
                k = joint.idx_q
                q[k] = rng.uniform(lower[k], upper[k])
        return q

    def check_configuration(self, q: npt.ArrayLike) -> FloatArray:
        """Return ``q`` as a float vector, raising :class:`ShapeError` on a bad shape or NaN."""
        return as_vector(q, self.nq, "configuration q")

    def check_velocity(self, v: npt.ArrayLike, name: str = "joint velocity v") -> FloatArray:
        """Return ``v`` as a float vector, raising :class:`ShapeError` on a bad shape or NaN."""
        return as_vector(v, self.nv, name)

    # ------------------------------------------------------------------ dynamics
    def mass_matrix(self, q: FloatArray) -> FloatArray:
        """Return the joint-space inertia matrix ``M(q)``, shape ``(nv, nv)``, in [kg m^2]."""
        return pin.crba(self.model, self.data, q)

    def bias(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """Return ``b = h(q, v) + Gamma v + g(q)`` of eq (6), shape ``(nv,)``, in [N m]."""
        b = pin.nonLinearEffects(self.model, self.data, q, v)
        if self._has_friction:
            b = b + self.friction @ v
        return b

    def gravity(self, q: FloatArray) -> FloatArray:
        """Return the gravity torque ``g(q)``, shape ``(nv,)``, in [N m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, q)

    def inverse_dynamics(self, q: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
        """Return ``tau = M a + b`` (rnea plus the model's friction), shape ``(nv,)``."""
        tau = pin.rnea(self.model, self.data, q, v, a)
        if self._has_friction:
            tau = tau + self.friction @ v
        return tau

    def forward_dynamics(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        """Return the joint acceleration ``M^-1 (tau - b)`` (Pinocchio's aba), shape ``(nv,)``."""
        if self._has_friction:
            tau = tau - self.friction @ v
        return pin.aba(self.model, self.data, q, v, tau)

    # ---------------------------------------------------------------- kinematics
    def tool_kinematics(
        self, q: FloatArray, v: FloatArray, space: OperationalSpace
    ) -> ToolKinematics:
        """Return the tool's point ``y``, Jacobian ``J2`` and drift ``J2dot v`` in ``space``.

        Args:
            q: Configuration, shape ``(nq,)``.
            v: Joint velocity, shape ``(nv,)``, in [rad/s].
            space: The operational space.

        Returns:
            The tool kinematics; the drift is Pinocchio's frame classical
            acceleration at zero joint acceleration.
        """
        pin.forwardKinematics(self.model, self.data, q, v, self._zero_v)
        pin.computeJointJacobians(self.model, self.data)
        placement, J2, drift = self._tool_terms(space)
        # positional: cheaper than keywords; y, jacobian, drift, rotation
        return ToolKinematics(_operational_point(placement, space), J2, drift, placement.rotation)

    def tool_dynamics(self, q: FloatArray, v: FloatArray, space: OperationalSpace) -> ToolDynamics:
        """Return :meth:`tool_kinematics`, :meth:`mass_matrix` and :meth:`bias` from one pass.

        Pinocchio's ``computeAllTerms`` runs the kinematics, ``crba`` and the
        nonlinear effects together: the path dynamics' entry. It costs about
        what the three calls cost (it also computes terms nobody reads, such as
        the energies); inside ``PathDynamics.state`` it measured 0.4-1 us less.

        Args:
            q: Configuration, shape ``(nq,)``.
            v: Joint velocity, shape ``(nv,)``, in [rad/s].
            space: The operational space of ``y``, ``J2`` and the drift.
        """
        data = self.data
        pin.computeAllTerms(self.model, data, q, v)  # kinematics at zero joint acceleration
        placement, J2, drift = self._tool_terms(space)
        b = data.nle + self.friction @ v if self._has_friction else data.nle.copy()
        return ToolDynamics(_operational_point(placement, space), J2, drift, data.M.copy(), b)

    def _tool_terms(self, space: OperationalSpace) -> tuple[pin.SE3, FloatArray, FloatArray]:
        """Return the tool placement, ``J2`` and ``J2dot v`` after a kinematics pass
        (joint placements, velocities, accelerations at zero qdd, joint Jacobians)."""
        model, data, fid = self.model, self.data, self.tool_frame_id
        placement = pin.updateFramePlacement(model, data, fid)
        J6 = pin.getFrameJacobian(model, data, fid, _LWA)  # (6, nv)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector  # (6,)
        rows = _ROWS[space]
        return placement, J6[rows], acc[rows]

    def operational_point(self, q: FloatArray, space: OperationalSpace) -> FloatArray:
        """Return the tool's operational point ``y(q)``, shape ``(space.point_size,)``."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return _operational_point(self.data.oMf[self.tool_frame_id], space)

    def tool_placement(self, q: FloatArray) -> pin.SE3:
        """Return the tool frame's placement in the world."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMf[self.tool_frame_id])

    def torque_ratio(self, tau: npt.ArrayLike) -> FloatArray:
        """``|tau| / limit`` per joint, with the limit on the side of the torque's sign
        (``tau_max`` for ``tau >= 0``, ``|tau_min|`` below), shape of ``tau`` (..., nv)."""
        tau = np.asarray(tau, dtype=float)
        return np.abs(tau) / np.where(tau >= 0, self.tau_max, -self.tau_min)

    def tool_point_and_jacobian(
        self, q: FloatArray, space: OperationalSpace
    ) -> tuple[FloatArray, FloatArray]:
        """Return ``y(q)`` and ``J2(q)`` from one kinematics pass (for Newton's method)."""
        placement, J2 = self.tool_placement_and_jacobian(q, space)
        return _operational_point(placement, space), J2

    def tool_placement_and_jacobian(
        self, q: FloatArray, space: OperationalSpace
    ) -> tuple[pin.SE3, FloatArray]:
        """Return the tool's placement and ``J2(q)`` from one kinematics pass (the
        placement is Pinocchio's ``data.oMf`` entry: valid until the next pass)."""
        J6 = pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame_id, _LWA)
        return self.data.oMf[self.tool_frame_id], J6[_ROWS[space]]

    def tool_jacobian(self, q: FloatArray, space: OperationalSpace) -> FloatArray:
        """Return ``J2 = dy/dq`` in ``space``, shape ``(m, nv)``."""
        J6 = pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame_id, _LWA)
        return J6[_ROWS[space]]

    def tool_drift(self, q: FloatArray, v: FloatArray, space: OperationalSpace) -> FloatArray:
        """Return ``J2dot @ v`` in ``space``, shape ``(m,)``."""
        pin.forwardKinematics(self.model, self.data, q, v, self._zero_v)
        acc = pin.getFrameClassicalAcceleration(self.model, self.data, self.tool_frame_id, _LWA)
        return acc.vector[_ROWS[space]]

    def difference(self, q0: FloatArray, q1: FloatArray) -> FloatArray:
        """Return the tangent vector from ``q0`` to ``q1`` (``pin.difference``), shape ``(nv,)``."""
        return pin.difference(self.model, q0, q1)

    def integrate(self, q: FloatArray, dv: FloatArray) -> FloatArray:
        """Return ``q`` moved by the tangent vector ``dv`` (``pin.integrate``), shape ``(nq,)``."""
        return pin.integrate(self.model, q, dv)


# Rows of Pinocchio's 6-D (linear, angular) frame quantities that each space keeps.
_ROWS = {
    OperationalSpace.PLANAR: slice(0, 2),
    OperationalSpace.PLANAR_HEADING: np.array([0, 1, 5]),
    OperationalSpace.POSITION: slice(0, 3),
    OperationalSpace.POSE: slice(0, 6),
}


def _operational_point(placement: pin.SE3, space: OperationalSpace) -> FloatArray:
    t = placement.translation
    if space is OperationalSpace.PLANAR:
        return t[:2].copy()
    if space is OperationalSpace.PLANAR_HEADING:
        R = placement.rotation
        return np.array([t[0], t[1], math.atan2(R[1, 0], R[0, 0])])
    if space is OperationalSpace.POSITION:
        return np.array(t)
    return np.asarray(pin.SE3ToXYZQUAT(placement), dtype=float)


def _last_frame(model: pin.Model) -> str:
    return model.frames[len(model.frames) - 1].name


def _frame_id(model: pin.Model, name: str) -> int:
    names = [frame.name for frame in model.frames]
    matches = [k for k, frame_name in enumerate(names) if frame_name == name]
    if not matches:
        raise ModelError(f"frame {name!r} not found; frames: {names}")
    # A link and the fixed joint leading to it may share a name: prefer the link.
    priority = {pin.FrameType.BODY: 0, pin.FrameType.OP_FRAME: 1, pin.FrameType.FIXED_JOINT: 2}
    return min(matches, key=lambda k: priority.get(model.frames[k].type, 3))


def check_inertias(model: pin.Model, source: str) -> None:
    """Raise a ModelError naming the joint of the first body whose mass or inertia is not
    finite, or negative (``source`` names the model in the message)."""
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        values = np.concatenate([[inertia.mass], inertia.lever, inertia.inertia.ravel()])
        eigenvalues = np.linalg.eigvalsh(inertia.inertia) if np.all(np.isfinite(values)) \
            else np.full(3, np.nan)
        if not (np.all(np.isfinite(values)) and inertia.mass >= 0
                and np.all(eigenvalues >= -1e-12)):
            raise ModelError(
                f"{source}: the body of joint {model.names[j]!r} has a non-physical inertia "
                f"(mass {inertia.mass:g} kg, inertia eigenvalues "
                f"{eigenvalues.round(6).tolist()}); mass and principal inertias must be "
                "finite and non-negative"
            )


#: An effort limit this large is Pinocchio's default, "no limit" (1.8e308), not a limit.
UNLIMITED_EFFORT = 1e300


def _torque_limits(
    model: pin.Model,
    torque_limits: npt.ArrayLike | Mapping[str, float | tuple[float, float]] | None,
) -> tuple[FloatArray, FloatArray]:
    """Combine the URDF efforts with user overrides into checked (tau_min, tau_max)."""
    nv = model.nv
    tau_max = np.array(model.effortLimit, dtype=float).copy()
    tau_min = -tau_max
    joints = [model.names[j] for j in range(1, model.njoints)]
    dofs = dof_names(model)  # per velocity index
    if isinstance(torque_limits, Mapping):
        for joint, limit in torque_limits.items():
            if joint not in joints:
                raise ModelError(f"joint {joint!r} not found; joints: {joints}")
            j = model.getJointId(joint)
            if model.joints[j].nv != 1:
                raise LimitsError(f"joint {joint!r} has {model.joints[j].nv} dofs; give an array")
            k = model.joints[j].idx_v
            lo, hi = _limit_pair(limit, joint)
            tau_min[k], tau_max[k] = lo, hi
    elif torque_limits is not None:
        array = np.array(torque_limits, dtype=float)
        if array.shape == (nv,):
            tau_min, tau_max = -np.abs(array), array.copy()
            if np.any(array <= 0):
                bad = [dofs[k] for k in np.flatnonzero(array <= 0)]
                raise LimitsError(
                    f"torque limits must be positive, got {array.tolist()} (joints {bad}); "
                    "give |tau| limits in N m"
                )
        elif array.shape == (nv, 2):
            tau_min, tau_max = array[:, 0].copy(), array[:, 1].copy()
        else:
            raise LimitsError(
                f"torque limits must have shape ({nv},) or ({nv}, 2), got {array.shape}"
            )
    for k in range(nv):
        # Pinocchio's "no limit" is the largest double (a model built in code has it)
        unlimited = max(abs(tau_max[k]), abs(tau_min[k])) >= UNLIMITED_EFFORT
        if not (np.isfinite(tau_max[k]) and np.isfinite(tau_min[k])) or tau_max[k] <= 0 \
                or unlimited:
            raise LimitsError(
                f"joint {dofs[k]!r} has no usable torque limit (effort = {tau_max[k]:g}); "
                "set a positive <limit effort=...> in the URDF or pass torque_limits="
                f"{{{dofs[k]!r}: value}}"
            )
        if not tau_min[k] < 0 < tau_max[k]:
            raise LimitsError(
                f"joint {dofs[k]!r}: torque limits [{tau_min[k]:g}, {tau_max[k]:g}] N m "
                "must contain zero with tau_min < 0 < tau_max"
            )
    return frozen(tau_min), frozen(tau_max)


def _limit_pair(limit: float | tuple[float, float], joint: str) -> tuple[float, float]:
    if np.ndim(limit) == 0:
        value = float(limit)  # type: ignore[arg-type]
        if not value > 0:
            raise LimitsError(f"torque limit of joint {joint!r} must be positive, got {value:g}")
        return -value, value
    lo, hi = (float(v) for v in limit)  # type: ignore[union-attr]
    return lo, hi


def dof_names(model: pin.Model) -> list[str]:
    """Return one name per joint velocity of ``model`` (``name[i]`` for multi-dof joints)."""
    names: list[str] = []
    for j in range(1, model.njoints):
        nv = model.joints[j].nv
        names += [model.names[j]] if nv == 1 else [f"{model.names[j]}[{i}]" for i in range(nv)]
    return names


def _friction_matrix(friction: npt.ArrayLike | None, nv: int) -> FloatArray:
    if friction is None:
        return frozen(np.zeros((nv, nv)))
    array = np.array(friction, dtype=float)
    if array.shape == (nv,):
        array = np.diag(array)
    if array.shape != (nv, nv):
        raise ShapeError(f"friction must have shape ({nv},) or ({nv}, {nv}), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ShapeError("friction must be finite")
    return frozen(array)
