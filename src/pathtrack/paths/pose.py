"""Pose path coordinates: a 3-D position system plus an orientation error about ``R_d(s)``.

``p = [x_pos (2), e (3), s]`` (m = 6) with the position from a
:class:`~pathtrack.paths.PathCoordinates` in POSITION space (``[x_pos, s]``) and

.. math::
    R = R_d(s) \\, \\mathrm{Exp}_3(e), \\qquad e = \\mathrm{Log}_3(R_d(s)^T R),

``e`` the orientation error in the desired (body) frame. The pose's velocity is
the world twist ``(v, omega)`` of :class:`~pathtrack.OperationalSpace`.POSE:

.. math::
    v = J_{pos} [\\dot x_{pos}, \\dot s], \\qquad
    \\omega = w_d(s) \\dot s + R \\, J_r(e) \\, \\dot e,

with ``[w_d]_x = R_d' R_d^T`` the desired world angular rate per unit ``s`` and
``J_r`` the right Jacobian of ``Exp3`` (``pin.Jexp3``). At ``pddot = 0``

.. math::
    \\dot\\omega = w_d' \\dot s^2 + \\dot s \\, w_d \\times (R J_r \\dot e)
    + R \\, \\dot J_r \\dot e.

The desired path is ``x == [x_pos_desired, 0, 0, 0]``; ``s`` and its unit
come from the position system. The chart is defined for error angles
``|e| < pi`` (less :data:`ANGLE_MARGIN`).
"""

from __future__ import annotations

import abc
import math

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from pathtrack.arrays import FloatArray, frozen
from pathtrack.exceptions import PathDefinitionError, PathDomainError, ShapeError
from pathtrack.paths._arguments import KeepsArguments
from pathtrack.paths._checks import as_floats, check_position_system
from pathtrack.paths._kernels import KernelCoordinates
from pathtrack.paths._smoothstep import KeySchedule
from pathtrack.paths._so3 import as_rotation, cross, right_jacobian_rate
from pathtrack.paths.base import PathCoordinates
from pathtrack.robot.spaces import OperationalSpace

#: Orientation errors (and key-to-key rotations) must stay below ``pi - ANGLE_MARGIN`` [rad].
ANGLE_MARGIN = 1e-6
_ZERO3 = frozen(np.zeros(3))


class DesiredOrientation(KeepsArguments, abc.ABC):
    """The desired orientation ``R_d(s)`` along a path and its rates."""

    @abc.abstractmethod
    def evaluate(self, s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(R_d, w_d, w_d')`` at ``s``.

        Args:
            s: Path parameter, in the path's unit.

        Returns:
            ``R_d(s)``, shape ``(3, 3)``; ``w_d(s)`` with ``[w_d]_x = dR_d/ds R_d^T``
            (world frame), shape ``(3,)``, in [rad/unit]; and ``dw_d/ds``, shape
            ``(3,)``, in [rad/unit^2].
        """


class ConstantOrientation(DesiredOrientation):
    """A desired orientation that does not change along the path.

    Args:
        rotation: The tool orientation in the world, shape ``(3, 3)``.

    Example:
        >>> down = ConstantOrientation(np.diag([1.0, -1.0, -1.0]))   # tool z axis down
    """

    def __init__(self, rotation: npt.ArrayLike) -> None:
        self.rotation = frozen(as_rotation(rotation, "orientation rotation"))

    def evaluate(self, s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(R, 0, 0)`` (see :meth:`DesiredOrientation.evaluate`)."""
        return self.rotation, _ZERO3, _ZERO3


class KeyOrientations(DesiredOrientation):
    """Key orientations at given ``s``, blended along geodesics with a quintic smoothstep.

    Between keys ``i`` and ``i + 1``,
    ``R_d(s) = R_i Exp3(sigma(tau) omega_i)`` with ``omega_i = Log3(R_i^T R_{i+1})``
    and the smoothstep ``sigma`` of :mod:`pathtrack.paths._smoothstep`, so ``R_d``
    is C^2 in ``s`` and turns at zero rate through every key. Before the first
    key and after the last one it is constant.

    Args:
        s_keys: Path parameters of the keys, shape ``(K,)``, strictly increasing,
            in the path's unit.
        rotations: The key orientations, shape ``(K, 3, 3)``. Consecutive keys
            must differ by less than 180 deg (the geodesic must be unique).

    Example:
        >>> keys = KeyOrientations([0.0, 0.5], [np.eye(3), pin.exp3(np.array([0, 0, 1.0]))])
    """

    def __init__(self, s_keys: npt.ArrayLike, rotations: npt.ArrayLike) -> None:
        self._schedule = KeySchedule(s_keys, "orientation keys")
        R = np.array(rotations, dtype=float)
        K = self._schedule.size
        if R.shape != (K, 3, 3):
            raise ShapeError(
                f"rotations must have shape (K, 3, 3) = ({K}, 3, 3) to match s_keys, "
                f"got shape {R.shape}"
            )
        R = np.stack([as_rotation(Ri, f"rotations[{i}]") for i, Ri in enumerate(R)])
        steps = np.zeros((K, 3))  # omega_i, body frame of key i
        for i in range(K - 1):
            steps[i] = pin.log3(R[i].T @ R[i + 1])
            angle = float(np.linalg.norm(steps[i]))
            if angle > math.pi - ANGLE_MARGIN:
                raise PathDefinitionError(
                    f"orientation keys {i} and {i + 1} differ by {math.degrees(angle):.6g} deg; "
                    f"the geodesic between them is ambiguous (expected < 180 deg): add a key"
                )
        self.s_keys = self._schedule.s_keys
        self.rotations = frozen(R)
        self._steps = frozen(steps)
        self._world_steps = frozen(np.einsum("kij,kj->ki", R, steps))  # R_i omega_i

    def evaluate(self, s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(R_d, w_d, w_d')`` at ``s`` (see :meth:`DesiredOrientation.evaluate`)."""
        i, sigma, d_sigma, dd_sigma = self._schedule.locate(float(s))
        if sigma == 0.0 and d_sigma == 0.0:
            return self.rotations[i], _ZERO3, _ZERO3
        axis = self._world_steps[i]
        return self.rotations[i] @ pin.exp3(sigma * self._steps[i]), d_sigma * axis, dd_sigma * axis


class PoseCoordinates(KernelCoordinates):
    """Path coordinates of a pose: a 3-D position system plus an orientation error.

    Args:
        position: Path coordinates of the tool position, in POSITION space
            (``[x_pos (2), s]``); it sets ``s``, its unit, range and domain.
        orientation: The desired orientation along the path:
            :class:`ConstantOrientation` or :class:`KeyOrientations`.

    Example:
        >>> from pathtrack.paths import CylindricalCircle
        >>> pose = PoseCoordinates(CylindricalCircle([0.4, 0.0, 0.3], 0.1),
        ...                        ConstantOrientation(np.eye(3)))
        >>> y = pose.path_point(1.0)        # XYZQUAT, shape (7,)
    """

    def __init__(self, position: PathCoordinates, orientation: DesiredOrientation) -> None:
        check_position_system(position, OperationalSpace.POSITION)
        if not isinstance(orientation, DesiredOrientation):
            raise PathDefinitionError(
                "orientation must be a ConstantOrientation or KeyOrientations, got "
                f"{type(orientation).__name__}"
            )
        self.space = OperationalSpace.POSE
        self.position = position
        self.orientation = orientation
        self.x_desired = frozen(np.concatenate([position.x_desired, np.zeros(3)]))
        self.s_range = position.s_range
        self.s_unit = position.s_unit
        self.s_domain = position.s_domain
        # (e, s) of the last evaluation and its terms (see _terms): the control loop
        # calls to_path, jacobian and drift at the same p, and these terms
        # (orientation schedule, Exp3, Jexp3) are most of their cost.
        self._cache_key: tuple[float, ...] | None = None
        self._cache: tuple = ()

    def _set_terms(self, e_array: FloatArray, R: FloatArray, w_d: FloatArray,
                   dw_d: FloatArray) -> tuple:
        """Compute and store the terms of :meth:`_terms` at the orientation ``R`` (the
        caller sets the key)."""
        RJ = R.dot(pin.Jexp3(e_array))
        w_list, dw_list = w_d.tolist(), dw_d.tolist()
        turning = any(w_list) or any(dw_list)  # False while R_d(s) is constant here
        self._cache = (w_list, dw_list, R.tolist(), RJ.tolist(), turning)
        return self._cache

    def _terms(self, e: list[float], s: float) -> tuple:
        """Return ``(w_d, dw_d, R, R J_r(e), turning)`` at ``(e, s)``: Python lists
        (matrices by rows) and whether ``w_d`` or ``dw_d`` is non-zero; the last
        call's if ``(e, s)`` is the same."""
        key = (e[0], e[1], e[2], s)
        if key != self._cache_key:
            R_d, w_d, dw_d = self.orientation.evaluate(s)
            e_array = np.array(e)
            self._set_terms(e_array, R_d @ pin.exp3(e_array), w_d, dw_d)
            self._cache_key = key
        return self._cache

    def _split(self, p: npt.ArrayLike, name: str) -> tuple[list[float], list[float]]:
        """Return ``[x0, x1, s]`` (position system) and ``e`` of ``p``, as floats."""
        v = as_floats(p, 6, name)
        return [v[0], v[1], v[5]], v[2:5]

    @staticmethod
    def _check_angle(e: list[float], s: float) -> None:
        angle = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
        if angle > math.pi - ANGLE_MARGIN:
            raise PathDomainError(
                f"orientation error of {math.degrees(angle):.6g} deg from the desired "
                f"orientation: pose coordinates need |e| < 180 deg",
                s=s,
            )

    def desired_rotation(self, s: float) -> FloatArray:
        """Return ``R_d(s)``, shape ``(3, 3)``."""
        return self.orientation.evaluate(s)[0]

    def to_operational(self, p: FloatArray) -> FloatArray:
        """Return the pose ``y = (position, quaternion xyzw)``, shape ``(7,)``, of ``p``."""
        pos, e = self._split(p, "path coordinates p")
        self._check_angle(e, pos[2])
        y_pos = self.position.to_operational(np.array(pos))
        R = self.orientation.evaluate(pos[2])[0] @ pin.exp3(np.array(e))
        return np.concatenate([y_pos, pin.Quaternion(R).coeffs()])

    def _path_floats(self, y: list[float], s_hint: float | None) -> list[float]:
        """``p = [x_pos, e, s]`` of the pose ``y`` (XYZQUAT).

        The quaternion is normalised; the position system picks the branch of ``s``.
        """
        qx, qy, qz, qw = y[3:7]
        norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if not norm > 1e-9:
            raise ShapeError(f"the quaternion of y must be non-zero, got {y[3:7]}")
        R = pin.Quaternion(qw / norm, qx / norm, qy / norm, qz / norm).matrix()  # (w, x, y, z)
        x0, x1, s = self.position._path_floats(y[:3], s_hint)
        R_d, w_d, dw_d = self.orientation.evaluate(s)
        e_array = pin.log3(R_d.T.dot(R))
        e = e_array.tolist()
        self._check_angle(e, s)
        self._cache_key = None  # in case of an exception below
        self._set_terms(e_array, R, w_d, dw_d)  # R = R_d Exp3(e) to round-off
        self._cache_key = (e[0], e[1], e[2], s)
        return [x0, x1, e[0], e[1], e[2], s]

    def _jacobian_flat(self, p: list[float]) -> list[float]:
        """``J1``, row-major: ``(v, omega)`` per ``[x_pos, e, s]`` rates.

        Rows 0-2 are the position system's ``J1``; rows 3-5 are ``R J_r(e)`` in
        the ``e`` columns and ``w_d(s)`` in the ``s`` column.
        """
        s = p[5]
        J = self.position._jacobian_flat([p[0], p[1], s])
        w_d, _, _, RJ, _ = self._terms(p[2:5], s)
        R0, R1, R2 = RJ
        return [
            J[0], J[1], 0.0, 0.0, 0.0, J[2],
            J[3], J[4], 0.0, 0.0, 0.0, J[5],
            J[6], J[7], 0.0, 0.0, 0.0, J[8],
            0.0, 0.0, R0[0], R0[1], R0[2], w_d[0],
            0.0, 0.0, R1[0], R1[1], R1[2], w_d[1],
            0.0, 0.0, R2[0], R2[1], R2[2], w_d[2],
        ]

    def _drift_floats(self, p: list[float], pd: list[float]) -> list[float]:
        """``J1dot @ pd``: ``(a_lin, alpha)`` in [m/s^2], [rad/s^2].

        ``p = [x_pos, e, s]`` in [m], [rad] and ``s``'s unit; ``pd`` their rates per second.
        """
        s, sd = p[5], pd[5]
        linear = self.position._drift_floats([p[0], p[1], s], [pd[0], pd[1], sd])
        w_d, dw_d, R, RJ, turning = self._terms(p[2:5], s)
        e, ed = p[2:5], pd[2:5]
        j0, j1, j2 = right_jacobian_rate(e, ed)
        alpha = [r[0] * j0 + r[1] * j1 + r[2] * j2 for r in R]  # R (J_r' ed)
        if turning:
            e0, e1, e2 = ed
            omega_e = [r[0] * e0 + r[1] * e1 + r[2] * e2 for r in RJ]  # R J_r(e) ed
            transport = cross([sd * w for w in w_d], omega_e)  # sd w_d x (R J_r ed)
            sd2 = sd * sd
            alpha = [alpha[k] + sd2 * dw_d[k] + transport[k] for k in range(3)]
        return linear + alpha
