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
            the weight of the data against the prior. The residual RMS seen in the run
            replaces it when larger.
        forgetting: Exponential forgetting per control period, in (0, 1] [-];
            1 keeps all data (constant model errors).
        update_every: Control periods between two solves of the estimate (up to 8
            times more once the estimate has settled, see
            :data:`pathtrack.control.path_tracking.SETTLED_CHANGE`).
        project_every: Updates between two projections onto the consistent set,
            when the least-squares estimate is not consistent (in between, its inertial
            part stays at the last consistent estimate).
        boundary_every: Control periods between two recomputations of the
            controllable boundary (only when the estimate changed).
        boundary_tolerance: Recompute only if a torque of the path's tables moved
            by more than this fraction of its limit since the last recompute [-].
        torque_reserve: Share of every torque limit the recomputed boundary leaves for
            the normal-error control [-] (near a tangency of the boundary with the
            admissible curve the interval of ``sdd`` is a point: 0 % leaves nothing).
        noise_reserve: The reserve is at least this many times the estimate's residual
            RMS (torque noise, unmodelled effects), relative to the limits [-].
        coulomb_smoothing: Velocity scale ``eps`` of the smooth sign of the
            Coulomb columns, in [rad/s].
        creep_speed: Joint speed scale at which the Coulomb compensation takes
            the direction of forward motion along the path instead of the
            measured velocity (breaks static friction at rest), in [rad/s]. The
            controller adds the joint rates that close the normal error at eq (20)'s
            rate (``Kv^-1 Kp e``), so that friction does not hold an error either.
    """

    enabled: bool = True
    friction: bool = True
    prior: float = 0.5
    friction_prior: float = 0.2
    noise: float = 1e-2
    forgetting: float = 1.0
    update_every: int = 5
    project_every: int = 4
    boundary_every: int = 20
    boundary_tolerance: float = 2e-3
    coulomb_smoothing: float = 1e-2
    torque_reserve: float = 1e-2
    noise_reserve: float = 2.0
    creep_speed: float = 2e-2

    def __post_init__(self) -> None:
        for name in ("prior", "friction_prior", "noise", "coulomb_smoothing", "creep_speed",
                     "noise_reserve"):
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
        for name in ("update_every", "boundary_every", "project_every"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ModelError(f"CorrectionSettings.{name} must be an integer >= 1, "
                                 f"got {value!r}")


class ModelEstimator:
    """Recursive least-squares estimate of the arm's inertial parameters and friction.

    Args:
        robot: The controller's model (the URDF's); it is copied, never modified.
        settings: Prior, forgetting, friction columns.
        semidefinite: Write every body's pseudo-inertia into the model as the nearest
            positive semi-definite one (the estimate may sit up to ``1e-3`` of its trace
            outside, see ``_physical``). A redundant arm needs it: its null-space inertia
            must stay positive (kinova on a position path met -8e-5 and failed).
            Off by default, which keeps the square arms' figures as published (the
            paper's friction run would move from 0.014 to 0.012 mm).

    Attributes:
        robot: The private copy whose ``pin.Model`` inertias hold the current
            estimate (use it for ``M``, ``b`` and the path dynamics).
    """

    def __init__(self, robot: RobotModel, settings: CorrectionSettings | None = None, *,
                 semidefinite: bool = False) -> None:
        self.settings = settings if settings is not None else CorrectionSettings()
        self._semidefinite = bool(semidefinite)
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
        # the prior's information in units of the weighted rows: P0^-1 sigma^2, with sigma
        # the rows' noise (the larger of the setting and the residual seen, see update)
        self._prior_unit = self._prior_information(robot)
        self._prior_unit_mean = self._prior_unit.dot(self.nominal)
        self._prior_scale = 1.0 / np.sqrt(np.diag(self._prior_unit))
        self._prior_info = self._prior_unit * self.settings.noise**2
        self._viscous_model = np.diag(robot.friction).copy()
        self._diag = np.arange(nv)
        self._coulomb_cols = self.n_inertial + self._diag
        self._viscous_cols = self.n_inertial + nv + self._diag
        # configurations that interpolate linearly (revolute and prismatic joints only)
        self._flat = model.nq == model.nv
        self._eps = self.settings.coulomb_smoothing
        self._lambda = float(self.settings.forgetting)
        # bodies whose inertia is estimated (a massless body in the URDF stays as it is)
        self._active = [j for j in range(self.n_bodies)
                        if self.nominal[_PARAMS_PER_BODY * j] > 0.0]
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
        self.updates = 0  # solves since the last reset
        self._skipped = 0
        self.projections = 0
        self._queue: list[tuple] = []
        self._yy = 0.0  # sum of the weighted torques squared
        self._rows_seen = 0.0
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

        The period is queued (the arrays are kept, not copied: do not modify them)
        and its regression rows are built and folded into the normal equations at
        the next :meth:`update`, for all queued periods at once: the control step
        between two updates pays nothing.

        Args:
            q0, v0: State at the start of the period, shapes ``(nq,)``, ``(nv,)``.
            tau: Torque held over the period, shape ``(nv,)``, in [N m].
            q1, v1: State at its end.
            dt: The period, in [s].
        """
        self._queue.append((q0, v0, tau, q1, v1, dt))
        self._samples += 1

    def _fold(self) -> None:
        """Build the queued periods' rows and fold them into ``R = sum A^T A`` and
        ``z = sum A^T y`` (rows weighted by the inverse torque limits)."""
        queue = self._queue
        if not queue:
            return
        nv, n_inertial = self.nv, self.n_inertial
        count = len(queue)
        rows = np.zeros((count * nv, self.n_params))
        y = np.empty(count * nv)
        model, data = self._model, self._data
        regressor = pin.computeJointTorqueRegressor
        for k, (q0, v0, tau, q1, v1, dt) in enumerate(queue):
            lo = k * nv
            q = 0.5 * (q0 + q1) if self._flat else pin.interpolate(model, q0, q1, 0.5)
            v = 0.5 * (v0 + v1)
            rows[lo: lo + nv, :n_inertial] = regressor(model, data, q, v, (v1 - v0) / dt)
            y[lo: lo + nv] = tau - self._viscous_model * v
            if self._n_friction:
                block = rows[lo: lo + nv]
                block[self._diag, self._coulomb_cols] = np.tanh(v / self._eps)
                block[self._diag, self._viscous_cols] = v
        weight = np.tile(self._weight, count)
        if self._lambda < 1.0:  # the k-th of `count` periods is lambda^(count-1-k) old
            age = np.repeat(np.arange(count - 1, -1, -1), nv)
            weight = weight * np.sqrt(self._lambda) ** age
        A = rows * weight[:, None]
        yw = y * weight
        if self._lambda < 1.0:
            decay = self._lambda**count
            self._R *= decay
            self._z *= decay
            self._yy *= decay
            self._rows_seen *= decay
        self._R += A.T.dot(A)
        self._z += A.T.dot(yw)
        self._yy += float(yw.dot(yw))
        # the rows count as their squares weigh: nv rows a period, lambda^age each
        self._rows_seen += (yw.size if self._lambda == 1.0
                            else nv * float(np.sum(self._lambda ** np.arange(count))))
        queue.clear()

    def update(self) -> float:
        """Solve for the estimate and write it into :attr:`robot`.

        Returns:
            The largest change of a parameter, relative to its prior standard
            deviation (its conditional one, ``1 / sqrt(P0^-1_kk)``) [-].
        """
        self._fold()
        self.updates += 1
        try:
            sigma2 = max(self.settings.noise, self.residual_std()) ** 2
            self._prior_info = self._prior_unit * sigma2
            phi = np.linalg.solve(self._R + self._prior_info,
                                  self._z + self._prior_unit_mean * sigma2)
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
        self._skipped += 1
        if self._skipped < self.settings.project_every and self.projections:
            # the projection costs milliseconds: between two, the inertial part stays at
            # the last consistent estimate (the friction part moves on)
            phi[:n] = self.estimate[:n]
            return phi
        self._skipped = 0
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
        blocks = phi[: self.n_inertial].reshape(self.n_bodies, _PARAMS_PER_BODY)[self._active]
        if np.any(blocks[:, 0] <= 0.0):
            return False
        pseudo = blocks.dot(_BASIS.reshape(_PARAMS_PER_BODY, 16)).reshape(-1, 4, 4)
        lowest = np.linalg.eigvalsh(pseudo)[:, 0]
        return bool(np.all(lowest >= -1e-3 * np.einsum("kii->k", pseudo)))

    def _write(self, phi: FloatArray) -> None:
        model = self._model
        for j in range(self.n_bodies):
            p = phi[_PARAMS_PER_BODY * j: _PARAMS_PER_BODY * (j + 1)]
            if p[0] > 0.0:
                if self._semidefinite:
                    p = _semidefinite(p)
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

    def friction_torque(self, v: list[float], forward: list[float], scale: float) -> list[float]:
        """Return the estimated friction torque the model lacks, as floats.

        Args:
            v: Joint velocity, ``nv`` floats, in [rad/s].
            forward: The joint velocity the arm is to take from rest, ``nv`` floats:
                forward motion along the path (``q'`` at the current ``s``), plus the
                controller's approach to the path.
            scale: Factor on ``forward``. Where a joint is slower than
                ``scale * forward`` the Coulomb term takes that direction, so that
                the command breaks static friction at rest.
        """
        zeros = [0.0] * len(v)
        return self.with_friction(v, forward, scale, zeros, zeros, zeros)[0]

    def with_friction(
        self, v: list[float], forward: list[float], scale: float, b: list[float],
        lower: list[float], upper: list[float],
    ) -> tuple[list[float], list[float], list[float]]:
        """Return ``b + f``, ``lower - f`` and ``upper - f`` for the friction torque ``f``
        of :meth:`friction_torque` (one pass over the joints, for the control step)."""
        inv_eps = 1.0 / self._eps
        tanh = math.tanh
        b_out, lower_out, upper_out = [], [], []
        for c, d, vi, fi, bi, lo, hi in zip(self._coulomb_list, self._viscous_list, v, forward,
                                            b, lower, upper, strict=True):
            di = fi * scale
            f = c * tanh((vi if abs(vi) >= abs(di) else di) * inv_eps) + d * vi
            b_out.append(bi + f)
            lower_out.append(lo - f)
            upper_out.append(hi - f)
        return b_out, lower_out, upper_out

    def residual_std(self) -> float:
        """RMS of what the estimate leaves unexplained in the rows seen, relative to the
        torque limits [-]: torque noise and unmodelled effects (0 before any data)."""
        if self._rows_seen <= self.n_params:
            return 0.0
        phi = self.estimate
        ssr = self._yy - 2.0 * float(phi.dot(self._z)) + float(phi.dot(self._R).dot(phi))
        return math.sqrt(max(ssr, 0.0) / self._rows_seen)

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
    ``t`` lowered a hundredfold per level over ten levels, damped Newton steps at each
    (``P_j`` is linear in ``theta``, so gradient and Hessian of the barrier are
    closed-form).
    It starts from ``start`` (thickened into the interior if it is on the boundary);
    bodies not in ``active`` keep ``start``'s values.
    """
    k = _PARAMS_PER_BODY
    idx = np.concatenate([np.arange(k * j, k * (j + 1)) for j in active])
    Lam = info[np.ix_(idx, idx)]
    goal = target[idx]
    theta = start[idx].copy()
    pseudo = [_pseudo_inertia(theta[k * i: k * (i + 1)]) for i in range(len(active))]
    interior = all(np.linalg.eigvalsh(P)[0] > 1e-9 * abs(np.trace(P)) for P in pseudo)
    if not interior:  # thicken into the interior, then run the whole barrier schedule
        for i, P in enumerate(pseudo):
            theta[k * i: k * (i + 1)] += 1e-3 * abs(float(np.trace(P))) * _IDENTITY

    nb = len(active)
    basis = _BASIS.reshape(k, 16)
    rows, cols = np.arange(nb)[:, None, None] * k + np.arange(k)[None, :, None], \
        np.arange(nb)[:, None, None] * k + np.arange(k)[None, None, :]

    def value(x: FloatArray, t: float) -> tuple[float, FloatArray] | None:
        P = x.reshape(nb, k).dot(basis).reshape(nb, 4, 4)  # pseudo-inertias, (nb, 4, 4)
        try:
            C = np.linalg.cholesky(P)
        except np.linalg.LinAlgError:
            return None
        d = x - goal
        return 0.5 * float(d.dot(Lam).dot(d)) - 2.0 * t * float(
            np.sum(np.log(np.einsum("bii->bi", C)))), P

    def objective(x: FloatArray, t: float) -> tuple[float, FloatArray, FloatArray] | None:
        evaluated = value(x, t)
        if evaluated is None:
            return None
        f, P = evaluated
        d = x - goal
        try:
            P_inv = np.linalg.inv(P)
        except np.linalg.LinAlgError:  # on the boundary to round-off: no Newton step here
            return None
        A = np.einsum("bij,kjl->bkil", P_inv, _BASIS)  # P^-1 E_k, (nb, 10, 4, 4)
        grad = Lam.dot(d) - t * np.einsum("bkii->bk", A).ravel()
        hess = Lam.copy()
        hess[rows, cols] += t * np.einsum("bkij,blji->bkl", A, A)
        return f, grad, hess

    # The barrier weight, lowered a hundredfold per level over ten levels: at the last
    # the barrier is negligible against every direction of the metric, also those only
    # the prior holds (a body's mass on a vertical first joint), which a larger final
    # weight pushed away from the target a little at every projection (an estimate that
    # grew without bound on ur5). A warm start does not shorten the schedule: from a
    # point near the boundary Newton steps at a small weight crawl.
    t = 1e-2 * float(np.trace(Lam)) / max(theta.size, 1) * max(float(np.max(np.abs(theta))),
                                                                 1e-12) ** 2
    t_final = t * 1e-18
    while True:
        for _ in range(50):
            current = objective(theta, t)
            if current is None:
                break
            f, g, H = current
            ridge = 1e-12 * float(np.trace(H)) / H.shape[0]  # a singular metric
            step = np.linalg.solve(H + ridge * np.eye(H.shape[0]), -g)
            decrement = -float(g.dot(step))
            if decrement < max(1e-3 * 4.0 * nb * t, 1e-13 * abs(f)):
                break  # within the level's duality gap, or at the objective's round-off
            alpha = min(1.0, 0.99 * _feasible_step(theta, step, nb))
            for _ in range(30):  # backtracking: stay inside, decrease the objective
                trial = value(theta + alpha * step, t)
                if trial is not None and trial[0] <= f - 1e-4 * alpha * decrement:
                    break
                alpha *= 0.5
            else:
                break
            theta = theta + alpha * step
        if t <= t_final:
            break
        t = max(t * 1e-2, t_final)
    for i in range(nb):  # strictly inside, whatever the round-off of the last step
        block = slice(k * i, k * (i + 1))
        P = _pseudo_inertia(theta[block])
        floor = 1e-12 * abs(float(np.trace(P)))
        lowest = float(np.linalg.eigvalsh(P)[0])
        if lowest < floor:
            theta[block] += (floor - lowest) * _IDENTITY
    out = start.copy()
    out[idx] = theta
    return out


def _feasible_step(theta: FloatArray, step: FloatArray, bodies: int) -> float:
    """Largest ``alpha`` with every body's pseudo-inertia ``P(theta + alpha step)`` still
    positive definite (``inf`` if none bounds it): from the eigenvalues of
    ``C^-1 dP C^-T`` with ``P = C C^T``."""
    k = _PARAMS_PER_BODY
    basis = _BASIS.reshape(k, 16)
    P = theta.reshape(bodies, k).dot(basis).reshape(bodies, 4, 4)
    dP = step.reshape(bodies, k).dot(basis).reshape(bodies, 4, 4)
    try:
        C_inv = np.linalg.inv(np.linalg.cholesky(P))
    except np.linalg.LinAlgError:
        return 0.0
    lowest = np.linalg.eigvalsh(C_inv @ dP @ np.swapaxes(C_inv, 1, 2))[:, 0]
    shrinking = lowest < 0.0
    return float(np.min(-1.0 / lowest[shrinking])) if np.any(shrinking) else math.inf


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
#: Least-squares map from a pseudo-inertia (16 entries) back to the 10 parameters.
_UNBASIS = np.linalg.pinv(_BASIS.reshape(_PARAMS_PER_BODY, 16))


def _semidefinite(p: FloatArray) -> FloatArray:
    """Return one body's parameters with the negative eigenvalues of its pseudo-inertia
    raised to zero (``p`` itself when there are none: the usual case)."""
    pseudo = p.dot(_BASIS.reshape(_PARAMS_PER_BODY, 16)).reshape(4, 4)
    values, vectors = np.linalg.eigh(pseudo)
    if values[0] >= 0.0:
        return p
    fixed = (vectors * np.maximum(values, 0.0)).dot(vectors.T)
    return fixed.reshape(16).dot(_UNBASIS)
