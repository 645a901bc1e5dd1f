"""Variants of a robot model: a payload, scaled masses, per-link random errors.

Each helper returns a new :class:`~pathtrack.robot.RobotModel` (new
``pin.Model`` and ``pin.Data``) with the same frames, tool frame, torque
limits, locked joints and viscous friction; the input is never modified. They
describe the arm that is really there (give the result to
:class:`pathtrack.sim.Plant` and the original to the controller) and the
models of a robust plan's uncertainty set.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from pathtrack.arrays import as_vector
from pathtrack.exceptions import ModelError
from pathtrack.robot.model import RobotModel

__all__ = ["with_link_errors", "with_link_mass_scales", "with_payload", "with_scaled_masses"]


def _rebuilt(robot: RobotModel, model: pin.Model) -> RobotModel:
    """Return a RobotModel around ``model`` with everything else taken from ``robot``."""
    return RobotModel(
        model,
        name=robot.name,
        urdf_path=robot.urdf_path,
        package_dirs=robot.package_dirs,
        locked_joints=robot.locked_joints,
        tool_frame=robot.tool_frame,
        torque_limits=np.column_stack([robot.tau_min, robot.tau_max]),
        friction=robot.friction,
    )


def with_payload(
    robot: RobotModel, mass: float, offset: npt.ArrayLike = (0.0, 0.0, 0.0)
) -> RobotModel:
    """Return a copy of ``robot`` carrying a point mass at its tool frame.

    The point mass is added to the inertia of the body that carries the tool
    frame (the frame's parent joint), so ``M`` grows by ``mass * Jp^T Jp``
    with ``Jp`` the linear Jacobian of the point, and gravity acts on it.

    Args:
        robot: The model to copy; not modified.
        mass: Payload mass, in [kg], ``>= 0``.
        offset: Position of the mass in the tool frame, shape ``(3,)``, in [m].

    Returns:
        A new model; tool frame, torque limits and friction are those of ``robot``.

    Raises:
        ModelError: If ``mass`` is negative or not finite.
        ShapeError: If ``offset`` is not a finite 3-vector.

    Example:
        >>> plant_robot = with_payload(load_robot("planar2"), 0.2)
    """
    mass = float(mass)
    if not (np.isfinite(mass) and mass >= 0):
        raise ModelError(f"payload mass must be finite and >= 0 kg, got {mass}")
    offset = as_vector(offset, 3, "payload offset")
    model = pin.Model(robot.model)
    frame = model.frames[robot.tool_frame_id]
    joint = frame.parentJoint
    if joint == 0:
        raise ModelError(
            f"tool frame {robot.tool_frame!r} is fixed to the world: a payload there moves "
            "no joint"
        )
    lever = frame.placement.act(offset)  # (3,), in the parent joint's frame
    point = pin.Inertia(mass, lever, np.zeros((3, 3)))
    model.inertias[joint] = model.inertias[joint] + point
    return _rebuilt(robot, model)


def with_scaled_masses(robot: RobotModel, factor: float) -> RobotModel:
    """Return a copy of ``robot`` whose every body has ``factor`` times its mass and inertia.

    Centres of mass stay where they are, so ``M(q)`` and the gravity torque
    scale by ``factor`` (rotor armature, if any, is not scaled).

    Args:
        robot: The model to copy; not modified.
        factor: Scale of every mass and rotational inertia, ``> 0`` [-].

    Returns:
        A new model; tool frame, torque limits and friction are those of ``robot``.

    Raises:
        ModelError: If ``factor`` is not a positive finite number.

    Example:
        >>> heavier = with_scaled_masses(load_robot("ur5"), 1.1)
    """
    factor = float(factor)
    if not (np.isfinite(factor) and factor > 0):
        raise ModelError(f"mass scale factor must be positive and finite, got {factor}")
    model = pin.Model(robot.model)
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        model.inertias[j] = pin.Inertia(
            factor * inertia.mass, inertia.lever.copy(), factor * inertia.inertia
        )
    return _rebuilt(robot, model)


def with_link_mass_scales(robot: RobotModel, factors: npt.ArrayLike) -> RobotModel:
    """Return a copy of ``robot`` whose body ``j`` has ``factors[j]`` times its mass and inertia.

    The per-body form of :func:`with_scaled_masses`: one factor per joint of
    the model (``robot.joint_names``, the body each joint moves, with the
    bodies fixed to it), centres of mass unchanged.

    Args:
        robot: The model to copy; not modified.
        factors: Scale of each body's mass and rotational inertia, shape
            ``(len(robot.joint_names),)``, each ``> 0`` [-].

    Returns:
        A new model; tool frame, torque limits and friction are those of ``robot``.

    Raises:
        ShapeError: If ``factors`` has the wrong length or a non-finite entry.
        ModelError: If a factor is not positive.

    Example:
        >>> lighter_forearm = with_link_mass_scales(load_robot("planar2"), [1.0, 0.8])
    """
    names = robot.joint_names
    scales = as_vector(factors, len(names), f"link mass scales (one per joint: {names})")
    if np.any(scales <= 0):
        raise ModelError(f"link mass scales must be positive, got {scales.tolist()} for "
                         f"joints {names}")
    model = pin.Model(robot.model)
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        factor = float(scales[j - 1])
        model.inertias[j] = pin.Inertia(
            factor * inertia.mass, inertia.lever.copy(), factor * inertia.inertia
        )
    return _rebuilt(robot, model)


def with_link_errors(
    robot: RobotModel,
    rng: np.random.Generator,
    *,
    mass: float = 0.3,
    com: float = 0.3,
    inertia: float = 0.3,
) -> RobotModel:
    """Return a copy of ``robot`` with seeded random errors on every body's inertia.

    Per body, independently and uniformly: the mass times ``1 + U(-mass, mass)``;
    the centre of mass moved by ``U(-com, com)`` times the body's size in each
    axis (the size is the larger of the COM's distance from the joint and the
    distance to the next joint, so that a COM at the joint origin still moves);
    the rotational inertia about the COM times ``1 + U(-inertia, inertia)`` on
    each principal moment (kept physically consistent: positive and satisfying
    the triangle inequality).

    Args:
        robot: The model to copy; not modified.
        rng: The generator the errors are drawn from (seed it for a repeatable draw).
        mass: Largest relative mass error, in [0, 1) [-].
        com: Largest COM shift relative to the body's size, ``>= 0`` [-].
        inertia: Largest relative error of a principal moment, in [0, 1) [-].

    Returns:
        A new model; tool frame, torque limits and friction are those of ``robot``.

    Raises:
        ModelError: If a bound is negative, not finite, or (mass, inertia) ``>= 1``.

    Example:
        >>> plant_robot = with_link_errors(load_robot("ur5"), np.random.default_rng(3))
    """
    for name, value, top in (("mass", mass, 1.0), ("com", com, math.inf),
                             ("inertia", inertia, 1.0)):
        if not (math.isfinite(float(value)) and 0 <= float(value) < top):
            raise ModelError(
                f"link error bound {name} must be in [0, {top}), got {value}"
            )
    model = pin.Model(robot.model)
    sizes = _body_sizes(model)
    for j in range(1, model.njoints):
        body = model.inertias[j]
        if body.mass <= 0:
            continue
        m = body.mass * (1.0 + rng.uniform(-mass, mass))
        lever = body.lever + rng.uniform(-com, com, 3) * sizes[j]
        moments, axes = np.linalg.eigh(body.inertia)
        moments = np.maximum(moments, 0.0) * (1.0 + rng.uniform(-inertia, inertia, 3))
        moments = _triangle(moments)
        model.inertias[j] = pin.Inertia(m, lever, (axes * moments) @ axes.T)
    return _rebuilt(robot, model)


def _body_sizes(model: pin.Model) -> list[float]:
    """A length per joint's body: its COM distance or the distance to its children [m]."""
    sizes = [0.0] * model.njoints
    for j in range(1, model.njoints):
        sizes[j] = float(np.linalg.norm(model.inertias[j].lever))
    for j in range(1, model.njoints):
        parent = model.parents[j]
        if parent > 0:
            sizes[parent] = max(sizes[parent], float(np.linalg.norm(
                model.jointPlacements[j].translation)))
    floor = max(max(sizes), 1e-3) * 0.1
    return [max(size, floor) for size in sizes]


def _triangle(moments: np.ndarray) -> np.ndarray:
    """Principal moments raised where needed so that each is <= the sum of the others."""
    out = moments.copy()
    for k in range(3):
        others = out.sum() - out[k]
        if out[k] > others:
            out[k] = others
    return out
