"""The equation of motion in path coordinates (Section II-B, eqs 7-19).

With ``J1 = dy/dp`` from the path coordinates and ``J2 = dy/dtheta`` from the
robot, the path Jacobian is ``J = dp/dtheta = J1^-1 J2`` (eq 7) and

.. math::
    \\dot p = J \\dot\\theta, \\qquad
    \\ddot p = J \\ddot\\theta + \\dot J \\dot\\theta, \\qquad
    \\dot J \\dot\\theta = J_1^{-1} (\\dot J_2 \\dot\\theta - \\dot J_1 \\dot p).

Substituting ``theta_dd = H (p_dd - Jdot theta_d)``, ``H = J^-1 = [Hx, hs]``, in
eq (6) gives eq (16):

.. math::
    \\tilde M_x \\ddot x + \\tilde m_s \\ddot s = \\tau - \\tilde b, \\qquad
    \\tilde M = M H, \\quad \\tilde b = b - M H \\dot J \\dot\\theta,

and the torque box ``T~ = [tau_min - b~, tau_max - b~]`` (eqs 18-19). Nothing
here is written for one robot or one path: everything comes from the
:class:`~pathtrack.robot.RobotModel` and the
:class:`~pathtrack.paths.PathCoordinates` object.

**Redundant arms** (``nv > m``: a 7-joint arm on a pose path, a 6-joint arm on a
position path). ``J`` is ``(m, nv)`` and ``H`` is its dynamically consistent
generalised inverse

.. math::
    H = M^{-1} J^T \\Lambda, \\qquad \\Lambda = (J M^{-1} J^T)^{-1}, \\qquad J H = I,

so ``M~ = M H = J^T Lambda`` and ``b~`` keep their form. The joint acceleration
``H (pdd - Jdot theta_d)`` is the one of least kinetic-energy norm; the rest,
``Z w`` with ``Z`` an M-orthonormal basis of the null space of ``J``
(``J Z = 0``, ``Z^T M Z = I``), moves no path coordinate and costs the torque
``M Z w``. Every torque the arm can apply is ``M~ pdd + b~ + M Z w``, so the
accelerations the box allows are the zonotope ``pdd in J M^-1 [tau_min - b~,
tau_max - b~]`` (the controller's reachable set, with the null space in the
budget). With ``nv == m`` nothing of this is computed: ``H = J^-1`` as before.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from pathtrack._linalg import inv
from pathtrack.arrays import FloatArray
from pathtrack.exceptions import KinematicsError, ModelError, ShapeError
from pathtrack.paths.base import PathCoordinates
from pathtrack.robot.model import RobotModel


class PathState(NamedTuple):
    """The arm's state and dynamics in path coordinates (eqs 7-19), immutable.

    Attributes:
        p: Path coordinates ``[x, s]``, shape ``(m,)``.
        pd: Their velocity ``J v``, shape ``(m,)``.
        J: Path Jacobian ``dp/dtheta``, shape ``(m, nv)``.
        H: Its inverse, shape ``(nv, m)``; ``H[:, :-1] = Hx``, ``H[:, -1] = hs``.
        Jdot_v: ``Jdot theta_d``, shape ``(m,)``.
        M: Joint-space inertia, shape ``(nv, nv)``.
        b: ``b(theta, theta_d)`` of eq (6), shape ``(nv,)``, in [N m].
        M_tilde: ``M H``, shape ``(nv, m)``: columns ``M~x`` then ``m~s``.
        b_tilde: ``b - M H Jdot theta_d``, shape ``(nv,)``, in [N m].
        tau_lower: ``tau_min - b~`` of eq (19), shape ``(nv,)``.
        tau_upper: ``tau_max - b~`` of eq (19), shape ``(nv,)``.
        null_basis: Redundant arms only (else None): ``Z``, an M-orthonormal basis of
            the null space of ``J``, shape ``(nv, nv - m)``.
        J_Minv: Redundant arms only (else None): ``J M^-1``, shape ``(m, nv)``; the
            path accelerations are ``J M^-1 (tau - b~)``.
    """

    p: FloatArray
    pd: FloatArray
    J: FloatArray
    H: FloatArray
    Jdot_v: FloatArray
    M: FloatArray
    b: FloatArray
    M_tilde: FloatArray
    b_tilde: FloatArray
    tau_lower: FloatArray
    tau_upper: FloatArray
    null_basis: FloatArray | None = None
    J_Minv: FloatArray | None = None

    @property
    def redundancy(self) -> int:
        """``nv - m``: the dimension of the null space (0 for a square arm)."""
        return 0 if self.null_basis is None else int(self.null_basis.shape[1])

    @property
    def s(self) -> float:
        """Path parameter."""
        return float(self.p[-1])

    @property
    def sd(self) -> float:
        """Path velocity ``ds/dt``."""
        return float(self.pd[-1])

    @property
    def x(self) -> FloatArray:
        """Normal components, shape ``(m - 1,)``."""
        return self.p[:-1]

    @property
    def xd(self) -> FloatArray:
        """Their velocity, shape ``(m - 1,)``."""
        return self.pd[:-1]

    @property
    def M_x(self) -> FloatArray:
        """``M~x = M Hx``, shape ``(nv, m - 1)``."""
        return self.M_tilde[:, :-1]

    @property
    def m_s(self) -> FloatArray:
        """``m~s = M hs``, shape ``(nv,)``."""
        return self.M_tilde[:, -1]

    def torque(self, xdd: FloatArray, sdd: float, w: FloatArray | None = None) -> FloatArray:
        """Return the joint torque of eq (16) for path accelerations ``(xdd, sdd)``.

        Args:
            xdd: Normal acceleration, shape ``(m - 1,)``.
            sdd: Path acceleration.
            w: Redundant arms: null-space acceleration coordinates, shape
                ``(nv - m,)`` (the torque ``M Z w`` is added; default none).
        """
        tau = self.M_x @ xdd + self.m_s * sdd + self.b_tilde
        if w is not None and self.null_basis is not None:
            tau = tau + self.M @ (self.null_basis @ w)
        return tau


class PathDynamics:
    """Evaluate the paper's path-coordinate dynamics for one robot and one path.

    Args:
        robot: The robot model (its ``friction`` enters ``b``).
        coords: The path coordinate system; its operational space sets which
            tool coordinates are used.
        cond_max: Largest accepted (Frobenius) condition number of ``J``; beyond it
            the arm is taken as singular (stretched out, or at the centre of
            a polar system) and :class:`KinematicsError` is raised.

    Raises:
        ModelError: If the arm has fewer joints than path coordinates (nv < m).
    """

    def __init__(
        self, robot: RobotModel, coords: PathCoordinates, *, cond_max: float = 1e8
    ) -> None:
        if robot.nv < coords.dim:
            raise ModelError(
                f"robot {robot.name!r} has nv = {robot.nv} joints, fewer than the "
                f"{coords.dim} path coordinates of {type(coords).__name__} "
                f"({coords.space.value}); use a smaller operational space"
            )
        self.robot = robot
        self.coords = coords
        self.space = coords.space
        self.cond_max = float(cond_max)
        #: ``nv - m``: 0 for a square arm, else the null space's dimension.
        self.redundancy = robot.nv - coords.dim

    def state(self, q: FloatArray, v: FloatArray, s_hint: float | None) -> PathState:
        """Return the path-coordinate dynamics at the joint state ``(q, v)``.

        Args:
            q: Configuration, shape ``(nq,)``.
            v: Joint velocity, shape ``(nv,)``, in [rad/s].
            s_hint: The previous ``s`` (keeps s on its branch), or None.

        Raises:
            ShapeError: If ``q`` or ``v`` has a NaN or an infinite entry.
            KinematicsError: If ``J`` is singular or worse conditioned than ``cond_max``.
            PathDomainError: If the tool is where the path coordinates are undefined.
        """
        robot, coords = self.robot, self.coords
        # one check for NaN or inf anywhere in the state (a sum of finite floats is finite)
        if not math.isfinite(sum(q.tolist()) + sum(v.tolist())):
            raise ShapeError(
                f"the joint state must be finite, got q = {np.asarray(q).tolist()}, "
                f"v = {np.asarray(v).tolist()}"
            )
        kin = robot.tool_dynamics(q, v, self.space)
        # The coordinates' float kernels (PathCoordinates.frame and drift without their
        # input checks): y, p and pd come from the finite state checked above.
        p_list, J1 = coords._frame_floats(kin.y.tolist(), s_hint)
        p = np.array(p_list)
        J1_inv = inv(J1)
        # ndarray.dot: the same product as @, with less per-call overhead at this size
        J = J1_inv.dot(kin.jacobian)  # (m, nv)
        M, b = kin.M, kin.b
        pd = J.dot(v)
        drift = coords._drift_floats(p_list, pd.tolist())
        Jdot_v = J1_inv.dot(kin.drift - np.array(drift))
        if self.redundancy:
            return self._redundant_state(p, pd, J, Jdot_v, M, b)
        H = self._inverse(J, p)
        M_tilde = M.dot(H)
        b_tilde = b - M_tilde.dot(Jdot_v)
        # positional: cheaper than keywords; the order of PathState's fields
        return PathState(p, pd, J, H, Jdot_v, M, b, M_tilde, b_tilde,
                         robot.tau_min - b_tilde, robot.tau_max - b_tilde)

    def _redundant_state(
        self, p: FloatArray, pd: FloatArray, J: FloatArray, Jdot_v: FloatArray,
        M: FloatArray, b: FloatArray,
    ) -> PathState:
        """:meth:`state` for ``nv > m``: the dynamically consistent inverse and ``Z``."""
        M_inv = inv(M)
        J_Minv = J.dot(M_inv)  # (m, nv)
        Lam = inv(J_Minv.dot(J.T))  # operational inertia in path coordinates
        M_tilde = J.T.dot(Lam)  # M H
        H = M_inv.dot(M_tilde)
        self._check_conditioning(J, H, p)
        b_tilde = b - M_tilde.dot(Jdot_v)
        Z = null_basis(J, M, H)
        robot = self.robot
        return PathState(p, pd, J, H, Jdot_v, M, b, M_tilde, b_tilde,
                         robot.tau_min - b_tilde, robot.tau_max - b_tilde, Z, J_Minv)

    def path_jacobian(self, q: FloatArray, s_hint: float | None,
                      tool: tuple[FloatArray, FloatArray] | None = None
                      ) -> tuple[FloatArray, FloatArray]:
        """Return ``(p, J)`` at ``q``: path coordinates (m,) and ``dp/dtheta`` (m, nv).

        ``tool``: the tool's operational point and Jacobian at ``q`` when already
        computed (``robot.tool_point_and_jacobian``), to save that kinematics pass.
        """
        y, J2 = self.robot.tool_point_and_jacobian(q, self.space) if tool is None else tool
        p = self.coords.to_path(y, s_hint)
        return p, inv(self.coords.jacobian(p)) @ J2

    def joint_derivatives(
        self, q: FloatArray, s: float, null_rows: FloatArray | None = None, *,
        tool: tuple[FloatArray, FloatArray] | None = None, on_path: bool = False,
    ) -> tuple[FloatArray, FloatArray]:
        """Return ``(q', q'')``, the first two derivatives of the joint path in ``s``.

        On the path (``x = x_desired`` held, ``sd = 1``, ``sdd = 0``) eq (9) gives
        ``q' = hs`` and ``q'' = -H (Jdot q')``. A redundant arm's joint path also holds
        its null-space coordinates ``C dq = 0`` (:class:`~pathtrack.dynamics.JointPath`'s
        ``null_rows``): then ``H`` is the inverse of the square ``[J; C]``.

        Args:
            q: A configuration on the path, shape ``(nq,)``.
            s: Its path parameter (hint for the branch).
            null_rows: ``C``, shape ``(nv - m, nv)``; required when ``nv > m``.
            tool: The tool's point and Jacobian at ``q``, if already computed.
            on_path: ``q`` puts the tool on the path at ``s`` (to the inverse kinematics'
                tolerance): take ``p = [x_desired, s]`` instead of mapping the tool's
                point to path coordinates (a projection, for a curve). The result moves
                by the order of that tolerance.

        Returns:
            ``dq/ds`` and ``d2q/ds2``, each shape ``(nv,)``.

        Raises:
            ModelError: If the arm is redundant and ``null_rows`` is missing.
        """
        robot, coords = self.robot, self.coords
        y, J2 = robot.tool_point_and_jacobian(q, self.space) if tool is None else tool
        # the coordinates' float kernels, as in state(): one conversion, no re-checks
        if on_path:
            p = [*coords.x_desired.tolist(), float(s)]
            J1 = np.array(coords._jacobian_flat(p)).reshape(len(p), len(p))
        else:
            p, J1 = coords._frame_floats(y.tolist(), s)
        J1_inv = inv(J1)
        J = J1_inv.dot(J2)  # (m, nv)
        m = J.shape[0]
        if self.redundancy:
            if null_rows is None or np.shape(null_rows) != (self.redundancy, J.shape[1]):
                raise ModelError(
                    f"robot {self.robot.name!r} is redundant on this path (nv - m = "
                    f"{self.redundancy}): its joint path needs null_rows of shape "
                    f"({self.redundancy}, {J.shape[1]}), got "
                    f"{None if null_rows is None else np.shape(null_rows)}; use the "
                    "joint path's (compute_joint_path)"
                )
            H = self._inverse(np.vstack([J, null_rows]), p)[:, :m]
        else:
            H = self._inverse(J, p)
        dq = H[:, -1].copy()
        drift = robot.tool_drift(q, dq, self.space)  # J2dot q' (kinematics at v = q')
        pd = J.dot(dq)
        Jdot_v = J1_inv.dot(drift - np.array(coords._drift_floats(p, pd.tolist())))
        return dq, -H.dot(Jdot_v)

    def _inverse(self, J: FloatArray, p: FloatArray | list[float]) -> FloatArray:
        H = inv(J)
        self._check_conditioning(J, H, p)
        return H

    def _check_conditioning(
        self, J: FloatArray, H: FloatArray, p: FloatArray | list[float]
    ) -> None:
        # Frobenius condition number ||J||_F ||H||_F (>= the 2-norm one): two dot
        # products, cheap, and enough to spot a singularity (NaN if J is singular)
        J_flat, H_flat = J.ravel(), H.ravel()
        cond = math.sqrt(float(J_flat.dot(J_flat)) * float(H_flat.dot(H_flat)))
        if not cond <= self.cond_max:
            raise KinematicsError(
                f"the path Jacobian J = J1^-1 J2 is singular at s = {p[-1]:.6g} "
                f"(condition number {cond:.3g} > {self.cond_max:.3g}): the arm is at a "
                "kinematic singularity (stretched out or folded) or the path coordinates "
                "are singular there; move the path away from it",
                s=float(p[-1]),
            )


def null_basis(J: FloatArray, M: FloatArray, H: FloatArray | None = None) -> FloatArray:
    """Return ``Z``, an M-orthonormal basis of the null space of ``J``.

    Args:
        J: A full-row-rank ``(m, nv)`` matrix, ``m < nv``.
        M: A symmetric positive definite ``(nv, nv)`` matrix.
        H: A right inverse of ``J`` (``J H = I``): with one null direction, the largest
            column of the projector ``I - H J`` is the basis (no SVD).

    Returns:
        ``Z``, shape ``(nv, nv - m)``, with ``J Z = 0`` and ``Z^T M Z = I``.
    """
    m, nv = J.shape
    if H is not None and nv - m == 1:
        # a column e_k - H J e_k of the projector I - H J; the one of the largest
        # diagonal 1 - (H J)_kk is the farthest from zero
        k = int(np.argmin(np.einsum("ij,ji->i", H, J)))
        z = -H.dot(J[:, k])
        z[k] += 1.0
        weight = float(z.dot(M).dot(z))
        if not weight > 0.0:
            raise _not_positive(weight)
        return (z / math.sqrt(weight))[:, None]
    # the last right singular vectors span the null space (Euclidean-orthonormal)
    Z0 = np.linalg.svd(J)[2][m:].T
    gram = Z0.T.dot(M).dot(Z0)
    if gram.shape[0] == 1:
        if not gram[0, 0] > 0.0:
            raise _not_positive(float(gram[0, 0]))
        return Z0 / math.sqrt(float(gram[0, 0]))
    try:
        L = np.linalg.cholesky(gram)
    except np.linalg.LinAlgError:
        raise _not_positive(float(np.min(np.linalg.eigvalsh(gram)))) from None
    return np.linalg.solve(L, Z0.T).T  # Z0 L^-T


def _not_positive(value: float) -> ModelError:
    return ModelError(
        f"the joint-space inertia M is not positive definite on the null space of J "
        f"(smallest value {value:.3g}): the model's inertial parameters are not physical "
        "(check the URDF's masses and inertias) or the state is not finite"
    )
