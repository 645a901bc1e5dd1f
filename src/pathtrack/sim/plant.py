"""The simulated arm: Pinocchio forward dynamics, fixed-step RK4, actuator saturation.

The plant integrates

.. math::
    \\dot q = v, \\qquad
    \\dot v = \\mathrm{aba}(q, v, \\tau - \\Gamma v - \\tau_f(v)),

with the plant robot's own viscous friction ``Gamma`` (eq 6) and the
disturbance friction ``tau_f`` of :class:`~pathtrack.sim.JointFriction`. The
actuator torque ``tau`` is held over a control period (zero-order hold); the
actuator clips the command (plus noise, if any) to the plant robot's
``[tau_min, tau_max]``.

Integrator
----------
Classical RK4 with :data:`DEFAULT_SUBSTEPS` = 4 steps per control period,
i.e. h = 0.25 ms at a 1 kHz controller. Stage configurations are
``pin.integrate(q, c h v_i)`` (so continuous and free joints stay on their
manifold). Why 0.25 ms: over 1 s of free motion the energy of planar2 and
ur5 stays within 1e-10 of their peak kinetic energy (measured: 3e-14 and
9e-11), 0.5 s of constant torque agrees with DOP853 (rtol 1e-12) to 2e-11
(2e-9 with friction, whose smoothed Coulomb slope makes the dynamics stiff;
one step per period would give 2e-9 and 7e-7), and the cost stays at 16
``aba`` calls per period (about 40 us for planar2 from Python). Halving h
divides the error by 16. The scheme is exactly 4th order for joints whose
configuration space is commutative (revolute, prismatic, continuous); for
spherical and free-flyer joints the stage velocities are combined without
the ``dexp`` correction, which makes it second order in their rotation.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from pathtrack.arrays import FloatArray, as_vector, frozen
from pathtrack.exceptions import ShapeError
from pathtrack.robot.model import RobotModel, dof_names
from pathtrack.sim.disturbances import Disturbances

DEFAULT_SUBSTEPS = 4
"""RK4 steps per control period: a 0.25 ms plant step at a 1 kHz controller."""

RK4_STABILITY_LIMIT = 2.785
"""Classical RK4 is stable for a real eigenvalue ``-lambda`` while ``lambda h`` is below this."""

STIFFNESS_SAFETY = 0.8
"""Automatic substeps keep the friction's ``lambda h`` within this fraction of the limit."""

SATURATION_RTOL = 1e-9
"""A joint counts as saturated when its torque is within this fraction of a limit."""

BoolArray = npt.NDArray[np.bool_]


class Plant:
    """A robot arm to simulate, with its actuators and disturbances.

    The plant is stateless: :meth:`advance` maps a state and a held torque to
    the next state. It owns its own ``pin.Data``, so the controller may use
    the same :class:`~pathtrack.robot.RobotModel` object.

    Args:
        robot: The plant's model (use :func:`~pathtrack.sim.with_payload` or
            :func:`~pathtrack.sim.with_scaled_masses` for one that differs from
            the controller's). Its ``tau_min``/``tau_max`` are the actuator
            limits and its viscous friction ``Gamma`` acts on the arm.
        disturbances: Friction and torque noise; default none.
        substeps: RK4 steps per control period, ``>= 1``.

    Raises:
        ShapeError: If a disturbance has the wrong number of joints.
        ValueError: If ``substeps`` is not a positive integer.

    Example:
        >>> plant = Plant(load_robot("planar2"), Disturbances(friction=PAPER_FRICTION_PLANAR2))
    """

    def __init__(
        self,
        robot: RobotModel,
        disturbances: Disturbances | None = None,
        *,
        substeps: int = DEFAULT_SUBSTEPS,
    ) -> None:
        if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer):
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        if substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps}")
        disturbances = Disturbances() if disturbances is None else disturbances
        if not isinstance(disturbances, Disturbances):
            raise TypeError(f"disturbances must be a Disturbances, got {type(disturbances)}")
        nv = robot.nv
        for what, part in (("friction", disturbances.friction), ("noise", disturbances.noise)):
            if part is not None and part.nv != nv:
                raise ShapeError(
                    f"{what} is given for {part.nv} joints but robot {robot.name!r} has nv = {nv}"
                )
        self._robot = robot
        self._disturbances = disturbances
        self._substeps = int(substeps)
        self._model = robot.model
        self._data = robot.model.createData()
        self._tau_min = robot.tau_min
        self._tau_max = robot.tau_max
        self._sat_hi = frozen(robot.tau_max * (1.0 - SATURATION_RTOL))
        self._sat_lo = frozen(robot.tau_min * (1.0 - SATURATION_RTOL))
        self._damping = self._damping_matrix()
        self._accel = self._make_acceleration()
        # integrate(q, dv): on revolute and prismatic joints pin.integrate is q + dv, which
        # numpy adds with less per-call overhead (the same sums, to the bit)
        vector_space = all(self._model.joints[j].shortname() in _VECTOR_SPACE_JOINTS
                           for j in range(1, self._model.njoints))
        self._integrate = np.add if vector_space else functools.partial(pin.integrate,
                                                                        self._model)
        self._steps: dict[float, tuple[FloatArray, ...]] = {}

    # ------------------------------------------------------------ read-only
    @property
    def robot(self) -> RobotModel:
        """The plant's model (actuator limits, inertias, viscous friction)."""
        return self._robot

    @property
    def disturbances(self) -> Disturbances:
        """The plant's friction and torque noise."""
        return self._disturbances

    @property
    def substeps(self) -> int:
        """RK4 steps per control period."""
        return self._substeps

    @property
    def nq(self) -> int:
        """Size of a configuration vector."""
        return self.robot.nq

    @property
    def nv(self) -> int:
        """Number of joint velocities."""
        return self.robot.nv

    @property
    def tau_min(self) -> FloatArray:
        """Actuator lower limits, shape ``(nv,)``, in [N m]."""
        return self._tau_min

    @property
    def tau_max(self) -> FloatArray:
        """Actuator upper limits, shape ``(nv,)``, in [N m]."""
        return self._tau_max

    @property
    def dof_names(self) -> list[str]:
        """One name per joint velocity (``name[i]`` for multi-dof joints)."""
        return dof_names(self._model)

    def __repr__(self) -> str:
        return (
            f"Plant({self.robot.name!r}, substeps={self.substeps}, "
            f"disturbances={self.disturbances.describe()})"
        )

    # -------------------------------------------------------------- actuator
    def actuate(
        self, tau_cmd: npt.ArrayLike, noise: npt.ArrayLike | None = None
    ) -> tuple[FloatArray, BoolArray]:
        """Return the torque the actuators deliver for a command, and which joints saturate.

        Args:
            tau_cmd: Commanded torque, shape ``(nv,)``, in [N m].
            noise: Actuator noise added to the command before clipping,
                shape ``(nv,)``, in [N m]; None for none.

        Returns:
            ``tau = clip(tau_cmd + noise, tau_min, tau_max)``, shape ``(nv,)``,
            and the saturation flags, shape ``(nv,)`` bool: True where ``tau``
            is at a limit (within :data:`SATURATION_RTOL`).
        """
        tau = as_vector(tau_cmd, self.nv, "commanded torque")
        if noise is not None:
            tau = tau + as_vector(noise, self.nv, "torque noise")
        return self._actuate(tau)

    def _actuate(self, tau: FloatArray) -> tuple[FloatArray, BoolArray]:
        applied = self._clip(tau)
        return applied, self._saturation_flags(applied)

    def _clip(self, tau: FloatArray) -> FloatArray:
        return np.minimum(np.maximum(tau, self._tau_min), self._tau_max)

    def _saturation_flags(self, applied: FloatArray) -> BoolArray:
        """Return where applied torques, shape ``(..., nv)``, are at a limit."""
        return (applied >= self._sat_hi) | (applied <= self._sat_lo)

    def draw_noise(self, rng: np.random.Generator) -> FloatArray | None:
        """Draw one period's actuator noise, shape ``(nv,)`` in [N m]; None without noise."""
        noise = self.disturbances.noise
        return None if noise is None else noise.sample(rng)

    # -------------------------------------------------------------- dynamics
    def friction_torque(self, v: npt.ArrayLike) -> FloatArray:
        """Return the total friction ``Gamma v + tau_f(v)`` acting against the joints.

        Args:
            v: Joint velocity, shape ``(nv,)``, in [rad/s].

        Returns:
            Shape ``(nv,)``, in [N m]; it is subtracted from the actuator torque.
        """
        v = as_vector(v, self.nv, "joint velocity v")
        total = self.robot.friction @ v
        if self.disturbances.friction is not None:
            total = total + self.disturbances.friction.torque(v)
        return total

    def acceleration(self, q: npt.ArrayLike, v: npt.ArrayLike, tau: npt.ArrayLike) -> FloatArray:
        """Return the joint acceleration under actuator torque ``tau`` and friction.

        Args:
            q: Configuration, shape ``(nq,)``.
            v: Joint velocity, shape ``(nv,)``, in [rad/s].
            tau: Actuator torque (already saturated), shape ``(nv,)``, in [N m].

        Returns:
            ``aba(q, v, tau - Gamma v - tau_f(v))``, shape ``(nv,)``, in [rad/s^2].
        """
        q = as_vector(q, self.nq, "configuration q")
        v = as_vector(v, self.nv, "joint velocity v")
        tau = as_vector(tau, self.nv, "actuator torque")
        return self._accel(q, v, tau)

    def advance(
        self, q: npt.ArrayLike, v: npt.ArrayLike, tau: npt.ArrayLike, dt: float
    ) -> tuple[FloatArray, FloatArray]:
        """Integrate over one control period with the actuator torque held.

        Args:
            q: Configuration at the start, shape ``(nq,)``.
            v: Joint velocity at the start, shape ``(nv,)``, in [rad/s].
            tau: Actuator torque held over the period, shape ``(nv,)``, in [N m].
            dt: Control period, in [s], ``> 0``; the RK4 step is ``dt / substeps``.

        Returns:
            ``(q, v)`` at ``t + dt``, shapes ``(nq,)`` and ``(nv,)``; non-finite
            entries are returned as they are (the caller checks).
        """
        q = as_vector(q, self.nq, "configuration q")
        v = as_vector(v, self.nv, "joint velocity v")
        tau = as_vector(tau, self.nv, "actuator torque")
        return self._advance(q, v, tau, _positive_dt(dt))

    def _advance(
        self, q: FloatArray, v: FloatArray, tau: FloatArray, dt: float
    ) -> tuple[FloatArray, FloatArray]:
        """RK4 over ``dt`` in ``substeps`` steps; inputs already checked. The hot loop."""
        steps = self._steps.get(dt)
        if steps is None:
            steps = self._step_constants(dt)
        HH, H, H6, H2_6 = steps  # (nv,) each: h/2, h, h/6, h^2/6
        accel, integrate = self._accel, self._integrate
        for _ in range(self._substeps):
            a1 = accel(q, v, tau)
            v2 = v + HH * a1
            a2 = accel(integrate(q, HH * v), v2, tau)
            v3 = v + HH * a2
            a3 = accel(integrate(q, HH * v2), v3, tau)
            v4 = v + H * a3
            a4 = accel(integrate(q, H * v3), v4, tau)
            # h/6 (v + 2 v2 + 2 v3 + v4) = h v + h^2/6 (a1 + a2 + a3)
            a23 = a2 + a3
            s = a1 + a23
            q = integrate(q, H * v + H2_6 * s)
            v = v + H6 * (s + a23 + a4)
        return q, v

    def _step_constants(self, dt: float) -> tuple[FloatArray, ...]:
        h = dt / self.substeps
        nv = self.nv
        constants = tuple(np.full(nv, c) for c in (0.5 * h, h, h / 6.0, h * h / 6.0))
        if len(self._steps) > 8:
            self._steps.clear()
        self._steps[dt] = constants
        return constants

    def _damping_matrix(self) -> FloatArray:
        """Return the linearised friction ``Gamma + diag(c / eps + d)`` at v = 0, (nv, nv)."""
        damping = np.array(self.robot.friction, dtype=float)
        friction = self.disturbances.friction
        if friction is not None:
            damping += np.diag(friction.coulomb / friction.smoothing + friction.viscous)
        return frozen(damping)

    def _make_acceleration(self) -> Callable[[FloatArray, FloatArray, FloatArray], FloatArray]:
        """Return ``accel(q, v, tau)`` with only the friction terms this plant has."""
        model, data, aba, tanh = self._model, self._data, pin.aba, np.tanh
        gamma = np.array(self.robot.friction, dtype=float)
        friction = self.disturbances.friction
        if not np.any(gamma - np.diag(np.diag(gamma))):
            viscous = np.diag(gamma).copy()  # diagonal Gamma: fold it into a vector
            gamma = None
        else:
            viscous = np.zeros(self.nv)
        if friction is not None:
            viscous += friction.viscous
            coulomb = friction.coulomb
            inv_eps = np.full(self.nv, 1.0 / friction.smoothing)
        if gamma is not None:  # full viscous matrix: the general (slow) path
            zeros = np.zeros(self.nv)
            coulomb = coulomb if friction is not None else zeros
            inv_eps = inv_eps if friction is not None else zeros

            def accel_general(q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
                tau_f = coulomb * tanh(inv_eps * v) + viscous * v + gamma @ v
                return aba(model, data, q, v, tau - tau_f)

            return accel_general
        if friction is not None:

            def accel_friction(q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
                return aba(model, data, q, v, tau - coulomb * tanh(inv_eps * v) - viscous * v)

            return accel_friction
        if np.any(viscous):

            def accel_viscous(q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
                return aba(model, data, q, v, tau - viscous * v)

            return accel_viscous
        return functools.partial(aba, model, data)

    # ----------------------------------------------------------- diagnostics
    def friction_stiffness(self, q: npt.ArrayLike) -> float:
        """Return the stiffest friction eigenvalue at ``q``: ``max Re eig(M^-1 D)``, in [1/s].

        ``D = Gamma + diag(coulomb / smoothing + viscous)`` is the friction's
        slope at ``v = 0``. Explicit RK4 is stable for ``lambda h < 2.785``.

        Args:
            q: Configuration, shape ``(nq,)``.
        """
        if not np.any(self._damping):
            return 0.0
        q = as_vector(q, self.nq, "configuration q")
        M = pin.crba(self._model, self._data, q)
        eigenvalues = np.linalg.eigvals(np.linalg.solve(M, self._damping))
        return float(np.max(eigenvalues.real))

    def stable_substeps(self, configurations: npt.ArrayLike, dt: float) -> int:
        """Return the fewest RK4 steps per period ``dt`` that are stable at every configuration.

        The count keeps :meth:`friction_stiffness` times the step within
        :data:`STIFFNESS_SAFETY` of :data:`RK4_STABILITY_LIMIT`, and is at least
        :data:`DEFAULT_SUBSTEPS`. A light joint with Coulomb friction is stiff: xarm7's
        last link (0.17 kg) with 0.3 N m of friction has ``lambda`` = 2.2e5 1/s, 99 steps
        per millisecond, where RK4 at the default 0.25 ms blows up.

        Args:
            configurations: The configurations the run passes through, shape ``(k, nq)``
                (the joint path's nodes, say).
            dt: Control period, in [s].
        """
        dt = _positive_dt(dt)
        stiffness = max((self.friction_stiffness(q) for q in np.atleast_2d(configurations)),
                        default=0.0)
        needed = math.ceil(stiffness * dt / (STIFFNESS_SAFETY * RK4_STABILITY_LIMIT))
        return max(DEFAULT_SUBSTEPS, needed)

    def mechanical_energy(self, q: npt.ArrayLike, v: npt.ArrayLike) -> float:
        """Return kinetic plus gravitational potential energy, in [J].

        Args:
            q: Configuration, shape ``(nq,)``.
            v: Joint velocity, shape ``(nv,)``, in [rad/s].
        """
        q = as_vector(q, self.nq, "configuration q")
        v = as_vector(v, self.nv, "joint velocity v")
        kinetic = pin.computeKineticEnergy(self._model, self._data, q, v)
        potential = pin.computePotentialEnergy(self._model, self._data, q)
        return float(kinetic + potential)


#: Pinocchio joints whose configuration is a vector space (``integrate(q, v) = q + v``).
_VECTOR_SPACE_JOINTS = frozenset({
    "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
    "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
    "JointModelTranslation",
})


def _positive_dt(dt: float) -> float:
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"time step dt must be positive and finite [s], got {dt}")
    return dt
