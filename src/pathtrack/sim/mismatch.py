"""Plant models that differ from the controller's: a payload, scaled masses.

Both helpers return a new :class:`~pathtrack.robot.RobotModel` (new
``pin.Model`` and ``pin.Data``) with the same frames, tool frame, torque
limits, locked joints and viscous friction; the input is never modified. Give
the result to :class:`pathtrack.sim.Plant` and the original to the controller.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from pathtrack.arrays import as_vector
from pathtrack.exceptions import ModelError
from pathtrack.robot.model import RobotModel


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
