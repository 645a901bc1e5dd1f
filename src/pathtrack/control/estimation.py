"""Online model correction: what the controller's model gets wrong, estimated during the run.

The torque a rigid arm needs is linear in its inertial parameters and in its
joint friction:

.. math::
    \\tau = Y(q, \\dot q, \\ddot q)\\, \\theta
          + \\mathrm{diag}(\\tanh(\\dot q / \\epsilon))\\, f_c
          + \\mathrm{diag}(\\dot q)\\, f_v ,

with ``Y`` Pinocchio's joint-torque regressor (``computeJointTorqueRegressor``:
ten parameters per body, the mass, its first moment and its rotational inertia
about the joint frame), ``f_c`` the Coulomb levels and ``f_v`` the viscous
coefficients the model lacks. Over one control period the actuators hold the
commanded torque, so the period's average acceleration ``(v_k - v_{k-1}) / dt``
at the midpoint state gives one regression row per joint (exact to second order
in ``dt``; no differentiated velocity signal, no filter).

:class:`ModelEstimator` keeps the information form of recursive least squares
(``R = sum A^T A``, ``z = sum A^T y``, rows weighted by the inverse torque
limits) with a Gaussian prior centred on the URDF's parameters, and solves
``(R + P0^-1) phi = z + P0^-1 phi_0`` every few periods. The prior keeps the
parameters the motion does not excite where the URDF put them. The solution is
kept physically consistent: if a body's pseudo-inertia is not positive definite
(negative mass, inertia outside the triangle inequality) the step from the last
consistent estimate is halved until it is; friction stays non-negative. The
estimate is written into a private copy of the robot model, so every quantity
the controller derives from it (``M``, ``b``, the torque box, the TOPP tables)
describes the arm that is actually there.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin

from pathtrack.arrays import FloatArray
from pathtrack.exceptions import ModelError
from pathtrack.robot.model import RobotModel
from pathtrack.robot.variants import _body_sizes, _rebuilt

__all__ = ["CorrectionSettings", "ModelEstimator"]

_PARAMS_PER_BODY = 10


@dataclasses.dataclass(frozen=True)
class CorrectionSettings:
    """Settings of the online model correction of the proposed controller.

    Attributes:
        enabled: Estimate and use the correction (the default). False gives the
            paper's controller on the URDF's model alone.
        friction: Also estimate Coulomb and viscous friction per joint.
        prior: Relative spread of the prior on the inertial parameters [-]: the
            URDF's masses may be off by this fraction, all together or per body,
            and a payload of this fraction of the arm's mass may hang at the tool
            (see :meth:`ModelEstimator._prior_information`).
        friction_prior: Prior standard deviation of a Coulomb level, relative to
            the joint's torque limit [-] (viscous: the same per [rad/s]).
        noise: Standard deviation of what a regression row leaves unexplained (torque
            noise, unmodelled effects), relative to the joint's torque limit [-]:
            the weight of the data against the prior.
        forgetting: Exponential forgetting per control period, in (0, 1] [-];
            1 keeps all data (constant model errors).
        update_every: Control periods between two solves of the estimate.
        boundary_every: Control periods between two recomputations of the
            controllable boundary (only when the estimate changed).
        boundary_tolerance: Recompute only if a torque of the path's tables moved
            by more than this fraction of its limit since the last recompute [-].
        coulomb_smoothing: Velocity scale ``eps`` of the smooth sign of the
            Coulomb columns, in [rad/s].
        creep_speed: Joint speed scale at which the Coulomb compensation takes
            the direction of forward motion along the path instead of the
            measured velocity (breaks static friction at rest), in [rad/s].
    """

    enabled: bool = True
    friction: bool = True
    prior: float = 0.5
    friction_prior: float = 0.2
    noise: float = 1e-2
    forgetting: float = 1.0
    update_every: int = 5
    boundary_every: int = 20
    boundary_tolerance: float = 2e-3
    coulomb_smoothing: float = 1e-2
    torque_reserve: float = 1e-2
    creep_speed: float = 2e-2

    def __post_init__(self) -> None:
        for name in ("prior", "friction_prior", "noise", "coulomb_smoothing", "creep_speed"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ModelError(f"CorrectionSettings.{name} must be a positive number, "
                                 f"got {value!r}")
        if not (isinstance(self.forgetting, int | float) and 0 < self.forgetting <= 1):
            raise ModelError(f"CorrectionSettings.forgetting must be in (0, 1], "
                             f"got {self.forgetting!r}")
        if not (isinstance(self.boundary_tolerance, int | float)
                and self.boundary_tolerance >= 0):
            raise ModelError(f"CorrectionSettings.boundary_tolerance must be >= 0, "
                             f"got {self.boundary_tolerance!r}")
        for name in ("update_every", "boundary_every"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ModelError(f"CorrectionSettings.{name} must be an integer >= 1, "
                                 f"got {value!r}")


class ModelEstimator:
    """Recursive least-squares estimate of the arm's inertial parameters and friction.

    Args:
        robot: The controller's model (the URDF's); it is copied, never modified.
        settings: Prior, forgetting, friction columns.

    Attributes:
        robot: The private copy whose ``pin.Model`` inertias hold the current
            estimate (use it for ``M``, ``b`` and the path dynamics).
    """

    def __init__(self, robot: RobotModel, settings: CorrectionSettings | None = None) -> None:
        self.settings = settings if settings is not None else CorrectionSettings()
        model = pin.Model(robot.model)
        self.robot = _rebuilt(robot, model)
        self._model = model
        self._data = model.createData()
        nv = model.nv
        self.nv = nv
        self.n_bodies = model.njoints - 1
        n_inertial = _PARAMS_PER_BODY * self.n_bodies
        self.n_inertial = n_inertial
        self._n_friction = 2 * nv if self.settings.friction else 0
        self.n_params = n_inertial + self._n_friction
        theta = np.concatenate([model.inertias[j].toDynamicParameters()
                                for j in range(1, model.njoints)])
        self.nominal = np.concatenate([theta, np.zeros(self._n_friction)])
        self._limit = np.maximum(np.abs(robot.tau_min), np.abs(robot.tau_max))
        self._weight = 1.0 / self._limit
        self._prior_info = self._prior_information(robot) * self.settings.noise**2
        self._prior_mean = self._prior_info.dot(self.nominal)
        self._prior_scale = 1.0 / np.sqrt(np.diag(self._prior_info))
        self._viscous_model = np.diag(robot.friction).copy()
        self._A = np.zeros((nv, self.n_params))
        self._diag = np.arange(nv)
        self._eps = self.settings.coulomb_smoothing
        self._lambda = float(self.settings.forgetting)
        # bodies whose inertia is estimated (a massless body in the URDF stays as it is)
        self._active = [j for j in range(self.n_bodies)
                        if self.nominal[_PARAMS_PER_BODY * j] > 0.0]
        self.projections = 0
        self.reset()

    def _prior_information(self, robot: RobotModel) -> FloatArray:
        """The prior's information matrix ``P0^-1``, shape ``(n_params, n_params)``.

        The prior covariance is a sum of the ways a URDF is usually wrong, each a
        direction in parameter space with its own spread:

        - every body heavier or lighter together (``prior`` times ``theta theta^T``);
        - each body heavier or lighter on its own (``prior`` times ``theta_j theta_j^T``);
        - a point mass at the tool frame, a payload (spread ``prior`` times the arm's
          mass);
        - each parameter on its own (``0.3 prior`` times the body's scale: mass ``m``,
          first moment ``m L``, inertia ``m L^2``, ``L`` the body's size), for COM
          shifts and inertia shapes.

        Scaling a body keeps it physically consistent, so the first three reach the
        likely errors without leaving the consistent set. Friction parameters are
        independent.
        """
        model = self._model
        sizes = _body_sizes(model)
        total = sum(model.inertias[j].mass for j in range(1, model.njoints))
        prior = self.settings.prior
        n = self.n_inertial
        theta = self.nominal[:n]
        cov = np.zeros((self.n_params, self.n_params))
        cov[:n, :n] = prior**2 * np.outer(theta, theta)
        for j in range(self.n_bodies):
            block = slice(_PARAMS_PER_BODY * j, _PARAMS_PER_BODY * (j + 1))
            m = max(float(theta[block][0]), 1e-3 * total, 1e-6)
            L = sizes[j + 1]
            scale = np.array([m, m * L, m * L, m * L] + [m * L * L] * 6)
            cov[block, block] += prior**2 * np.outer(theta[block], theta[block])
            cov[block, block] += np.diag((0.3 * prior * scale) ** 2)
        payload = _point_mass_parameters(model, robot.tool_frame_id)
        cov[:n, :n] += (prior * total) ** 2 * np.outer(payload, payload)
        if self._n_friction:
            friction = self.settings.friction_prior * self._limit
            k = np.arange(n, self.n_params)
            cov[k, k] = np.concatenate([friction, friction]) ** 2
        return np.linalg.inv(cov)

    def reset(self) -> None:
        """Forget the data: the estimate returns to the URDF's parameters."""
        p = self.n_params
        self._R = np.zeros((p, p))
        self._z = np.zeros(p)
        self._samples = 0
        self.estimate = self.nominal.copy()
        self._write(self.estimate)

    @property
    def has_friction(self) -> bool:
        """True if friction is estimated."""
        return bool(self._n_friction)

    @property
    def samples(self) -> int:
        """Number of control periods observed since the last reset."""
        return self._samples

    def observe(
        self, q0: FloatArray, v0: FloatArray, tau: FloatArray, q1: FloatArray, v1: FloatArray,
        dt: float,
    ) -> None:
        """Add the period from ``(q0, v0)`` to ``(q1, v1)`` under the held torque ``tau``.

        Args:
            q0, v0: State at the start of the period, shapes ``(nq,)``, ``(nv,)``.
            tau: Torque held over the period, shape ``(nv,)``, in [N m].
            q1, v1: State at its end.
            dt: The period, in [s].
        """
        model, data = self._model, self._data
        q = pin.interpolate(model, q0, q1, 0.5)
        v = 0.5 * (v0 + v1)
        a = (v1 - v0) * (1.0 / dt)
        A = self._A
        A[:, : self.n_inertial] = pin.computeJointTorqueRegressor(model, data, q, v, a)
        y = tau - self._viscous_model * v
        if self._n_friction:
            nv, idx, base = self.nv, self._diag, self.n_inertial
            A[idx, base + idx] = np.tanh(v * (1.0 / self._eps))
            A[idx, base + nv + idx] = v
        w = self._weight
        Aw = A * w[:, None]
        yw = y * w
        if self._lambda < 1.0:
            self._R *= self._lambda
            self._z *= self._lambda
        self._R += Aw.T.dot(Aw)
        self._z += Aw.T.dot(yw)
        self._samples += 1

    def update(self) -> float:
        """Solve for the estimate and write it into :attr:`robot`.

        Returns:
            The largest change of a parameter, relative to its prior standard
            deviation (its conditional one, ``1 / sqrt(P0^-1_kk)``) [-].
        """
        try:
            phi = np.linalg.solve(self._R + self._prior_info, self._z + self._prior_mean)
        except np.linalg.LinAlgError:
            return 0.0
        phi = self._consistent(phi)
        change = float(np.max(np.abs(phi - self.estimate) / self._prior_scale))
        self.estimate = phi
        self._write(phi)
        return change

    def _consistent(self, phi: FloatArray) -> FloatArray:
        """Return ``phi`` made physically consistent.

        Friction is clipped (Coulomb ``>= 0``, viscous no lower than cancels the
        model's). If a body's inertial parameters are not consistent, they are
        replaced by the consistent parameters closest to ``phi`` in the metric of
        the posterior information ``R + P0^-1``: a move along directions the data
        does not see (a thin link's inertia about its own axis, say) costs nothing,
        so the fit to the measured torques is kept. The consistent set is convex
        (positive semi-definite pseudo-inertias: Wensing, Kim and Slotine 2017), so a
        log-barrier Newton method finds that point.
        """
        if self._n_friction:
            nv, base = self.nv, self.n_inertial
            phi[base: base + nv] = np.maximum(phi[base: base + nv], 0.0)
            phi[base + nv:] = np.maximum(phi[base + nv:], -self._viscous_model)
        if self._physical(phi):
            return phi
        n = self.n_inertial
        info = (self._R + self._prior_info)[:n, :n]
        try:
            phi[:n] = _closest_consistent(phi[:n], info, self.estimate[:n], self._active)
        except np.linalg.LinAlgError:
            phi[:n] = self.estimate[:n]
        self.projections += 1
        return phi

    def _physical(self, phi: FloatArray) -> bool:
        """True if every body has a positive mass and a pseudo-inertia that is positive
        semi-definite to ``1e-3`` of its trace (a rotational inertia about the COM that a
        real mass distribution can have; a URDF's thin rod sits on that boundary)."""
        for j in range(self.n_bodies):
            p = phi[_PARAMS_PER_BODY * j: _PARAMS_PER_BODY * (j + 1)]
            if self.nominal[_PARAMS_PER_BODY * j] <= 0.0:
                continue  # a massless body in the URDF: nothing to keep consistent
            if p[0] <= 0.0:
                return False
            pseudo = _pseudo_inertia(p)
            if np.linalg.eigvalsh(pseudo)[0] < -1e-3 * np.trace(pseudo):
                return False
        return True

    def _write(self, phi: FloatArray) -> None:
        model = self._model
        for j in range(self.n_bodies):
            p = phi[_PARAMS_PER_BODY * j: _PARAMS_PER_BODY * (j + 1)]
            if p[0] > 0.0:
                model.inertias[j + 1] = pin.Inertia.FromDynamicParameters(p)
        if self._n_friction:
            nv, base = self.nv, self.n_inertial
            self.coulomb = phi[base: base + nv].copy()
            self.viscous = phi[base + nv:].copy()
        else:
            self.coulomb = np.zeros(self.nv)
            self.viscous = np.zeros(self.nv)
        self._coulomb_list = self.coulomb.tolist()
        self._viscous_list = self.viscous.tolist()

    def friction_torque(self, v: list[float], direction: list[float]) -> list[float]:
        """Return the estimated friction torque the model lacks, as floats.

        Args:
            v: Joint velocity, ``nv`` floats, in [rad/s].
            direction: Joint velocity of forward motion along the path (``q'`` at
                the current ``s``, scaled to the creep speed), ``nv`` floats: where a
                joint is slower than the creep speed the Coulomb term takes this
                direction, so that the command breaks static friction at rest.
        """
        eps = self._eps
        out = []
        for c, d, vi, di in zip(self._coulomb_list, self._viscous_list, v, direction,
                                strict=True):
            w = vi if abs(vi) >= abs(di) else di
            out.append(c * math.tanh(w / eps) + d * vi)
        return out

    def inertial_parameters(self) -> FloatArray:
        """The current inertial estimate, shape ``(10 n_bodies,)`` (Pinocchio's order)."""
        return self.estimate[: self.n_inertial].copy()


#: Dynamic parameters whose pseudo-inertia is the identity (1 kg, ``I = 2 E``): the
#: direction that thickens a body into the interior of the consistent set.
_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 2.0, 0.0, 0.0, 2.0])


def _closest_consistent(
    target: FloatArray, info: FloatArray, start: FloatArray, active: list[int]
) -> FloatArray:
    """Return consistent parameters minimising ``(theta - target)^T info (theta - target)``.

    The consistent set (every active body's pseudo-inertia positive semi-definite,
    Wensing et al. 2017) is convex and the objective quadratic, so a log-barrier
    Newton method finds the global minimum: ``-t sum_j log det P_j(theta)`` added,
    ``t`` lowered tenfold six times, a few damped Newton steps each (``P_j`` is
    linear in ``theta``, so gradient and Hessian of the barrier are closed-form).
    It starts from ``start`` thickened to the interior; bodies not in ``active``
    keep ``start``'s values.
    """
    k = _PARAMS_PER_BODY
    idx = np.concatenate([np.arange(k * j, k * (j + 1)) for j in active])
    Lam = info[np.ix_(idx, idx)]
    goal = target[idx]
    theta = start[idx].copy()
    for i in range(len(active)):
        block = slice(k * i, k * (i + 1))
        trace = abs(float(np.trace(_pseudo_inertia(theta[block]))))
        theta[block] += 1e-3 * trace * _IDENTITY

    def barrier(x: FloatArray) -> tuple[float, FloatArray, FloatArray] | None:
        value, grad, hess = 0.0, np.zeros(x.size), np.zeros((x.size, x.size))
        for i in range(len(active)):
            block = slice(k * i, k * (i + 1))
            P = _pseudo_inertia(x[block])
            try:
                C = np.linalg.cholesky(P)
            except np.linalg.LinAlgError:
                return None
            value -= 2.0 * float(np.sum(np.log(np.diag(C))))
            Pinv = np.linalg.inv(P)
            A = np.einsum("ij,kjl->kil", Pinv, _BASIS)  # P^-1 E_k, (10, 4, 4)
            grad[block] = -np.einsum("kii->k", A)
            hess[block, block] = np.einsum("kij,lji->kl", A, A)
        return value, grad, hess

    def objective(x: FloatArray, t: float) -> tuple[float, FloatArray, FloatArray] | None:
        b = barrier(x)
        if b is None:
            return None
        d = x - goal
        return 0.5 * float(d.dot(Lam).dot(d)) + t * b[0], Lam.dot(d) + t * b[1], Lam + t * b[2]

    t = 1e-2 * float(np.trace(Lam)) / max(theta.size, 1) * max(float(np.max(np.abs(theta))),
                                                                 1e-12) ** 2
    for _ in range(7):
        for _ in range(8):
            current = objective(theta, t)
            if current is None:
                break
            f, g, H = current
            step = np.linalg.solve(H, -g)
            alpha = 1.0
            for _ in range(30):  # backtracking: stay inside, decrease the objective
                trial = objective(theta + alpha * step, t)
                if trial is not None and trial[0] <= f + 1e-4 * alpha * float(g.dot(step)):
                    break
                alpha *= 0.5
            else:
                break
            theta = theta + alpha * step
            if -float(g.dot(step)) < 1e-12 * max(abs(f), 1e-30):
                break
        t *= 0.1
    out = start.copy()
    out[idx] = theta
    return out


def _point_mass_parameters(model: pin.Model, frame_id: int) -> FloatArray:
    """Dynamic parameters of 1 kg at ``frame_id``, in its body's block, shape ``(10 n_bodies,)``."""
    frame = model.frames[frame_id]
    out = np.zeros(_PARAMS_PER_BODY * (model.njoints - 1))
    joint = frame.parentJoint
    if joint > 0:
        point = pin.Inertia(1.0, frame.placement.translation, np.zeros((3, 3)))
        out[_PARAMS_PER_BODY * (joint - 1): _PARAMS_PER_BODY * joint] = \
            point.toDynamicParameters()
    return out


def _pseudo_inertia(p: FloatArray) -> FloatArray:
    """The 4x4 pseudo-inertia of Pinocchio's dynamic parameters
    ``[m, mc_x, mc_y, mc_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` (about the joint frame)."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = p
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    h = np.array([hx, hy, hz])
    out = np.empty((4, 4))
    out[:3, :3] = sigma
    out[:3, 3] = h
    out[3, :3] = h
    out[3, 3] = m
    return out


#: ``E_k`` with ``pseudo_inertia(theta) = sum_k theta_k E_k``, shape ``(10, 4, 4)``.
_BASIS = np.array([_pseudo_inertia(e) for e in np.eye(_PARAMS_PER_BODY)])
