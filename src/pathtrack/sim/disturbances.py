"""Disturbances the controller does not know about: joint friction and torque noise.

The paper's Section V applies Coulomb and viscous friction to the joints of
the simulated arm while the planner and the controllers use a friction-free
model; :data:`PAPER_FRICTION_PLANAR2` is that friction. A plant model that
differs from the controller's (payload, mass errors) is built with
:func:`pathtrack.sim.with_payload` and :func:`pathtrack.sim.with_scaled_masses`.
:func:`default_friction` gives a plausible friction for every robot of the registry.

Friction model
--------------
The friction torque opposes motion,

.. math::
    \\tau_f = c \\tanh(v / \\epsilon) + d\\, v,

with a *smooth* sign ``tanh(v / eps)`` (no exact stick phase). The smoothing
``eps`` defaults to :data:`DEFAULT_SMOOTHING` = 1e-2 rad/s, not the common
1e-3: the slope ``c / eps`` near ``v = 0`` makes the dynamics stiff, with an
eigenvalue up to ``max eig(M^-1 diag(c / eps))``. For planar2 with the paper's
friction that is about 2.5e4 1/s at ``eps = 1e-3`` (``lambda h = 6.4`` at the
0.25 ms RK4 step, beyond RK4's stability limit 2.785, so velocities chatter
about zero) and 2.5e3 1/s at ``eps = 1e-2`` (``lambda h = 0.64``: stable and
accurate). The price: below the Coulomb level a joint creeps at
``|v| = eps * atanh(|tau| / c) < eps`` instead of sticking, and at
``|v| = 3 eps`` the Coulomb term is 99.5 % developed.
:meth:`pathtrack.sim.Plant.friction_stiffness` gives the eigenvalue at a configuration.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray, frozen
from pathtrack.exceptions import ModelError, ShapeError

if TYPE_CHECKING:
    from pathtrack.robot.model import RobotModel

DEFAULT_SMOOTHING = 1e-2
"""Default velocity scale ``eps`` of the smooth sign ``tanh(v / eps)``, in [rad/s]."""


def _nonnegative_vector(value: npt.ArrayLike, name: str, why: str = "friction opposes motion"
                        ) -> FloatArray:
    array = np.array(value, dtype=float)
    if array.ndim != 1:
        raise ShapeError(f"{name} must have shape (nv,), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ShapeError(f"{name} must be finite, got {array.tolist()}")
    if np.any(array < 0):
        raise ModelError(
            f"{name} must be non-negative ({why}), got {array.tolist()}"
        )
    return frozen(array)


@dataclasses.dataclass(frozen=True, eq=False)
class JointFriction:
    """Coulomb plus viscous friction per joint, opposing motion.

    ``tau_f = coulomb * tanh(v / smoothing) + viscous * v`` is subtracted from
    the actuator torque (see the module docstring for the smooth sign).

    Attributes:
        coulomb: Coulomb level ``c``, shape ``(nv,)``, in [N m].
        viscous: Viscous coefficient ``d``, shape ``(nv,)``, in [N m s/rad].
        smoothing: Velocity scale ``eps`` of the smooth sign, in [rad/s], ``> 0``.
    """

    coulomb: FloatArray
    viscous: FloatArray
    smoothing: float = DEFAULT_SMOOTHING

    def __post_init__(self) -> None:
        coulomb = _nonnegative_vector(self.coulomb, "Coulomb friction")
        viscous = _nonnegative_vector(self.viscous, "viscous friction")
        if coulomb.shape != viscous.shape:
            raise ShapeError(
                f"Coulomb friction has shape {coulomb.shape} but viscous friction has "
                f"shape {viscous.shape}; give one value per joint velocity for both"
            )
        smoothing = float(self.smoothing)
        if not (np.isfinite(smoothing) and smoothing > 0):
            raise ModelError(f"friction smoothing must be positive [rad/s], got {smoothing}")
        object.__setattr__(self, "coulomb", coulomb)
        object.__setattr__(self, "viscous", viscous)
        object.__setattr__(self, "smoothing", smoothing)

    @property
    def nv(self) -> int:
        """Number of joint velocities the friction applies to."""
        return self.coulomb.shape[0]

    @classmethod
    def paper_planar2(cls, smoothing: float = DEFAULT_SMOOTHING) -> JointFriction:
        """Return the paper's friction for the 2-DOF arm (Section V).

        Joint 1: ``0.2 sgn(v1) + 0.4 v1`` N m; joint 2: ``0.1 sgn(v2) + 0.2 v2`` N m.

        Args:
            smoothing: Velocity scale of the smooth sign, in [rad/s].
        """
        return cls(coulomb=[0.2, 0.1], viscous=[0.4, 0.2], smoothing=smoothing)

    def torque(self, v: npt.ArrayLike) -> FloatArray:
        """Return the friction torque ``tau_f`` at joint velocity ``v``.

        Args:
            v: Joint velocity, shape ``(nv,)``, in [rad/s].

        Returns:
            ``coulomb * tanh(v / smoothing) + viscous * v``, shape ``(nv,)``, in
            [N m]; it has the sign of ``v`` (the plant subtracts it).
        """
        v = np.asarray(v, dtype=float)
        if v.shape != self.coulomb.shape:
            raise ShapeError(
                f"joint velocity must have shape {self.coulomb.shape}, got {v.shape}"
            )
        return self.coulomb * np.tanh(v / self.smoothing) + self.viscous * v

    def describe(self) -> str:
        """Return a one-line description."""
        return (
            f"friction(coulomb={self.coulomb.tolist()} N m, viscous={self.viscous.tolist()} "
            f"N m s/rad, smoothing={self.smoothing:g} rad/s)"
        )


PAPER_FRICTION_PLANAR2 = JointFriction.paper_planar2()
"""The paper's joint friction for planar2 (Section V), with the default smoothing."""

DEFAULT_FRICTION: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    # name: (Coulomb [N m], viscous [N m s/rad]), one value per joint of the robot as
    # load_robot(name) builds it (registry's locked joints locked). Not identified
    # values: planar2 is the paper's (10 % of the limits); the others are about 2-4 %
    # of the URDF's effort limit for the Coulomb level and the same number per rad/s
    # for the viscous coefficient.
    "planar2": ((0.2, 0.1), (0.4, 0.2)),
    "planar3": ((0.1, 0.05, 0.02), (0.1, 0.05, 0.02)),  # limits 3, 1.5, 0.5
    "ur3": ((10.0, 10.0, 4.5, 1.6, 1.6, 1.6), (10.0, 10.0, 4.5, 1.6, 1.6, 1.6)),  # 330/150/54
    "ur5": ((4.5, 4.5, 4.5, 0.8, 0.8, 0.8), (4.5, 4.5, 4.5, 0.8, 0.8, 0.8)),  # 150/28
    "ur10": ((10.0, 10.0, 4.5, 1.6, 1.6, 1.6), (10.0, 10.0, 4.5, 1.6, 1.6, 1.6)),  # 330/150/54
    "panda": ((1.7, 1.7, 1.7, 1.7, 0.25, 0.25, 0.25),
              (1.7, 1.7, 1.7, 1.7, 0.25, 0.25, 0.25)),  # 87/12
    "kinova": ((1.2, 2.4, 1.2, 0.6, 0.6, 0.6), (1.2, 2.4, 1.2, 0.6, 0.6, 0.6)),  # 40/80/40/20
    "xarm7": ((1.5, 1.5, 0.9, 0.9, 0.9, 0.6, 0.6),
              (1.5, 1.5, 0.9, 0.9, 0.9, 0.6, 0.6)),  # 50/50/30/30/30/20/20
    "z1": ((0.9, 1.8, 0.9, 0.9, 0.9, 0.9), (0.9, 1.8, 0.9, 0.9, 0.9, 0.9)),  # 30/60/30
    "so101": ((0.3, 0.3, 0.3, 0.3, 0.3), (0.3, 0.3, 0.3, 0.3, 0.3)),  # 10
}
"""Default joint friction per robot name (see :func:`default_friction`)."""


def default_friction(robot: RobotModel, smoothing: float = DEFAULT_SMOOTHING) -> JointFriction:
    """Return a plausible joint friction for a robot of the registry, by its name.

    planar2 gets the paper's friction (:data:`PAPER_FRICTION_PLANAR2`); the other
    names of :func:`pathtrack.robot.robot_names` get the values of
    :data:`DEFAULT_FRICTION` (Coulomb levels about 2-4 % of the URDF's effort
    limits, viscous coefficients of the same number per rad/s). They are
    plausible magnitudes for a plant the controller does not know, not
    identified values.

    Args:
        robot: The robot; its ``name`` selects the entry and its ``nv`` must match.
        smoothing: Velocity scale of the smooth sign, in [rad/s].

    Returns:
        The friction, Coulomb and viscous parts of shape ``(nv,)``.

    Raises:
        ModelError: If the name has no entry, or the robot has another number of
            joints than the entry (e.g. panda with its fingers unlocked).

    Example:
        >>> friction = default_friction(load_robot("ur5"))   # coulomb[0] == 4.5 N m
    """
    entry = DEFAULT_FRICTION.get(robot.name)
    if entry is None:
        raise ModelError(
            f"no default friction for robot {robot.name!r}; default friction exists for "
            f"{sorted(DEFAULT_FRICTION)}: give the friction explicitly (JointFriction, or "
            "friction_coulomb / friction_viscous in an experiment's [plant] table)"
        )
    coulomb, viscous = entry
    if len(coulomb) != robot.nv:
        raise ModelError(
            f"the default friction of {robot.name!r} has {len(coulomb)} joints (the robot "
            f"as load_robot({robot.name!r}) builds it) but this model has nv = {robot.nv}; "
            "give the friction explicitly"
        )
    return JointFriction(coulomb=coulomb, viscous=viscous, smoothing=smoothing)


@dataclasses.dataclass(frozen=True, eq=False)
class TorqueNoise:
    """Gaussian actuator torque noise, drawn once per control period and held.

    The simulator draws ``std * N(0, 1)`` (one standard normal per joint, in
    every period, from the generator passed to it) and adds it to the command
    before actuator saturation.

    Attributes:
        std: Standard deviation per joint, shape ``(nv,)``, in [N m]; 0 for no noise.
    """

    std: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "std", _nonnegative_vector(
            self.std, "torque noise std", "a standard deviation is >= 0"))

    @property
    def nv(self) -> int:
        """Number of joints the noise applies to."""
        return self.std.shape[0]

    def sample(self, rng: np.random.Generator) -> FloatArray:
        """Draw one noise torque, shape ``(nv,)``, in [N m]."""
        return self.std * rng.standard_normal(self.std.shape[0])

    def describe(self) -> str:
        """Return a one-line description."""
        return f"torque noise(std={self.std.tolist()} N m)"


@dataclasses.dataclass(frozen=True, eq=False)
class Disturbances:
    """The disturbances of a plant: what acts on the arm besides the actuators.

    Attributes:
        friction: Joint friction, or None.
        noise: Actuator torque noise, or None.
    """

    friction: JointFriction | None = None
    noise: TorqueNoise | None = None

    def __post_init__(self) -> None:
        if self.friction is not None and not isinstance(self.friction, JointFriction):
            raise TypeError(f"friction must be a JointFriction, got {type(self.friction)}")
        if self.noise is not None and not isinstance(self.noise, TorqueNoise):
            raise TypeError(f"noise must be a TorqueNoise, got {type(self.noise)}")

    @property
    def is_empty(self) -> bool:
        """True when there is neither friction nor noise."""
        return self.friction is None and self.noise is None

    def describe(self) -> str:
        """Return a one-line description ("none" when empty)."""
        parts = [d.describe() for d in (self.friction, self.noise) if d is not None]
        return "; ".join(parts) if parts else "none"
