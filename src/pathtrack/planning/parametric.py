"""The planner's torque rows as linear functions of the arm's parameters.

On a fixed joint path the torque rows of eq (13) are

.. math::
    \\tau(s) = a(s) \\ddot s + b(s) \\dot s^2 + c(s), \\qquad
    a = Y(q, 0, q') \\theta - g, \\quad b = Y(q, q', q'') \\theta - g, \\quad
    c = g = Y(q, 0, 0) \\theta,

with ``Y`` Pinocchio's joint-torque regressor and ``theta`` the inertial
parameters (ten per body). :class:`ParametricTorqueRows` evaluates the
regressors once per node, so the rows of any other parameter vector (an
online estimate, the vertex of an uncertainty set) cost one tensor product and
no inverse kinematics. Joint friction enters as ``f_c sgn(q')`` in ``c`` (the
motion runs forward, ``sd > 0``) and the viscous ``f_v q' sd`` as
``f_v q' sd^2 / sd_ref`` in ``b``: exact at a reference velocity ``sd_ref(s)``
(the boundary being recomputed, where it matters), zero at rest (``sd_ref`` is
floored at a tenth of its largest value).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from pathtrack.arrays import FloatArray
from pathtrack.dynamics.joint_path import JointPath
from pathtrack.planning.constraints import PathInequalities
from pathtrack.planning.profile import PathProfile
from pathtrack.planning.topp import solve_topp
from pathtrack.robot.model import RobotModel

__all__ = ["ParametricTorqueRows"]


class ParametricTorqueRows:
    """Regressor tables of the torque rows along a joint path.

    Args:
        robot: The arm (only its kinematics is used: the regressor does not depend
            on the inertias).
        joint_path: The arm along the path at the grid nodes.

    Attributes:
        s: The grid, shape ``(N+1,)``.
    """

    def __init__(self, robot: RobotModel, joint_path: JointPath) -> None:
        model = pin.Model(robot.model)
        data = model.createData()
        n, nv = joint_path.dq.shape
        p = 10 * (model.njoints - 1)
        Ya = np.empty((n, nv, p))
        Yb = np.empty((n, nv, p))
        Yc = np.empty((n, nv, p))
        zero = np.zeros(nv)
        regressor = pin.computeJointTorqueRegressor
        for i in range(n):
            q, dq = joint_path.q[i], joint_path.dq[i]
            Yc[i] = regressor(model, data, q, zero, zero)
            Ya[i] = regressor(model, data, q, zero, dq) - Yc[i]
            Yb[i] = regressor(model, data, q, dq, joint_path.ddq[i]) - Yc[i]
        self.s = joint_path.s
        self._Ya, self._Yb, self._Yc = Ya, Yb, Yc
        self._dq = np.array(joint_path.dq)
        self._sign = np.sign(self._dq)
        self._viscous_model = np.diag(robot.friction).copy()
        self.n_params = p
        self.names = tuple(robot.joint_names[: robot.nv]) if len(robot.joint_names) == nv \
            else None

    def coefficients(
        self,
        theta: npt.ArrayLike,
        *,
        start: int = 0,
        coulomb: npt.ArrayLike | None = None,
        viscous: npt.ArrayLike | None = None,
        sd_ref: npt.ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(a, b, c)`` from node ``start`` on, each ``(N+1-start, nv)``.

        Args:
            theta: Inertial parameters, shape ``(10 n_bodies,)`` (Pinocchio's order).
            start: First node.
            coulomb: Coulomb levels the model lacks, shape ``(nv,)``, in [N m].
            viscous: Viscous coefficients the model lacks, shape ``(nv,)``, in
                [N m s/rad]; the model's own viscous friction is added to them.
            sd_ref: Reference path velocity per node from ``start`` (the viscous
                term's linearisation point), shape ``(N+1-start,)``, in [L/s];
                required with friction.
        """
        theta = np.asarray(theta, dtype=float)
        sl = slice(start, None)
        a = self._Ya[sl].dot(theta)
        b = self._Yb[sl].dot(theta)
        c = self._Yc[sl].dot(theta)
        if coulomb is not None:
            c = c + self._sign[sl] * np.asarray(coulomb, dtype=float)
        d = self._viscous_model if viscous is None else \
            self._viscous_model + np.asarray(viscous, dtype=float)
        if np.any(d) and sd_ref is not None:
            ref = np.asarray(sd_ref, dtype=float)
            finite = ref[np.isfinite(ref)]
            floor = 0.1 * float(finite.max()) if finite.size else 1.0
            ref = np.clip(ref, max(floor, 1e-9), None)
            b = b + self._dq[sl] * d / ref[:, None]
        return a, b, c

    def minimum_time_profile(
        self,
        theta: npt.ArrayLike,
        tau_min: FloatArray,
        tau_max: FloatArray,
        *,
        coulomb: npt.ArrayLike | None = None,
        viscous: npt.ArrayLike | None = None,
        iterations: int = 8,
    ) -> PathProfile:
        """Return the minimum-time profile (rest to rest) of the arm with parameters ``theta``.

        With viscous friction the rows depend on ``sd`` itself; the profile is solved
        again with the viscous term taken at the last profile's velocity until the
        duration settles (relative change below 1e-6, at most ``iterations`` solves):
        the arm's own minimum time, friction included.

        Args:
            theta: Inertial parameters, shape ``(10 n_bodies,)``.
            tau_min: Lower torque limits, shape ``(nv,)``, in [N m].
            tau_max: Upper torque limits, shape ``(nv,)``, in [N m].
            coulomb: Coulomb levels, shape ``(nv,)``, in [N m].
            viscous: Viscous coefficients beyond the model's, shape ``(nv,)``.
            iterations: Largest number of solves.
        """
        sd_ref = None
        profile = None
        for _ in range(max(int(iterations), 1)):
            a, b, c = self.coefficients(theta, coulomb=coulomb, viscous=viscous, sd_ref=sd_ref)
            previous = profile
            profile = solve_topp(self.s, self.inequalities(a, b, c, tau_min, tau_max))
            if sd_ref is None and not (np.any(self._viscous_model) or viscous is not None):
                break
            if previous is not None and abs(profile.duration - previous.duration) <= \
                    1e-6 * previous.duration:
                break
            sd_ref = np.sqrt(profile.x)
        return profile

    def inequalities(
        self,
        a: FloatArray,
        b: FloatArray,
        c: FloatArray,
        tau_min: FloatArray,
        tau_max: FloatArray,
        margin: FloatArray | float = 0.0,
    ) -> PathInequalities:
        """Return ``tau_min + margin <= a u + b x + c <= tau_max - margin`` as rows."""
        return PathInequalities(coef_u=a, coef_x=b, lower=tau_min[None, :] - c + margin,
                                upper=tau_max[None, :] - c - margin, names=self.names)
