"""The conventional method: computed torque in operational space, torques clipped.

The paper's baseline (Section V): the tool follows the nominal *time*
trajectory ``y_d(t) = y(x_d, s_n(t))`` of the planner with

.. math::
    \\ddot y_c = \\ddot y_d + K_v (\\dot y_d - \\dot y) + K_p (y_d \\ominus y), \\qquad
    \\tau = M J_2^{-1} (\\ddot y_c - \\dot J_2 \\dot\\theta) + b,

and the torque is clipped to the limits. The nominal plan saturates a joint
at every instant, so any feedback is cut by the clip and the arm leaves the
path. The run ends at the nominal duration.

A redundant arm (``nv > m``) uses the same inverse as the proposed controller,
the dynamically consistent ``J2^# = M^-1 J2^T (J2 M^-1 J2^T)^-1``, and the same
null-space posture task (:mod:`pathtrack.control.null_space`) about the joint
path at ``s_n(t)``, so the comparison stays fair.
"""

from __future__ import annotations

import numpy as np

from pathtrack._linalg import solve
from pathtrack.control.base import Controller, ControlOutput, ControlStatus, PlantState
from pathtrack.control.gains import TrackingGains, gain_matrix
from pathtrack.control.null_space import PostureGains, PostureTask
from pathtrack.dynamics.joint_path import JointPath
from pathtrack.dynamics.path_dynamics import PathDynamics
from pathtrack.exceptions import ModelError
from pathtrack.planning.profile import PathProfile
from pathtrack.robot.spaces import difference


class ComputedTorqueController(Controller):
    """Operational-space computed torque on the nominal time trajectory, clipped torques.

    Args:
        dynamics: Robot and path coordinates of the controller's model.
        profile: The nominal profile; its time law gives ``s_n(t)``.
        gains: ``kp`` and ``kv`` act on all m operational coordinates
            (``ki`` and ``ks`` are not used).
        joint_path: The plan's joint path; required for a redundant arm (its
            null-space posture task tracks it).
        posture: Gains of a redundant arm's posture task.

    Raises:
        ModelError: If the arm is redundant and ``joint_path`` is missing.
    """

    def __init__(
        self,
        dynamics: PathDynamics,
        profile: PathProfile,
        gains: TrackingGains | None = None,
        *,
        joint_path: JointPath | None = None,
        posture: PostureGains | None = None,
    ) -> None:
        m = dynamics.coords.dim
        self.dynamics = dynamics
        self.profile = profile
        gains = gains if gains is not None else TrackingGains()
        self.gains = gains
        self._Kp = gain_matrix(gains.kp, m, "kp")
        self._Kv = gain_matrix(gains.kv, m, "kv")
        self._x_desired = np.asarray(dynamics.coords.x_desired, dtype=float)
        self._s0, self._sf = dynamics.coords.s_range
        self._t0 = 0.0
        self._s_hint: float | None = None
        self._posture: PostureTask | None = None
        if dynamics.redundancy:
            if joint_path is None:
                raise ModelError(
                    f"robot {dynamics.robot.name!r} is redundant on this path: the "
                    "computed-torque baseline's posture task needs the plan's joint path; "
                    "pass joint_path=plan.joint_path"
                )
            self._posture = PostureTask(dynamics.robot, joint_path, posture)

    @property
    def name(self) -> str:
        """Short name used in tables."""
        return "conventional"

    def reset(self, state: PlantState) -> None:
        """Start the nominal time law at the state's time."""
        self._t0 = state.t
        self._s_hint = self._s0  # a run starts at the start of the path (a closed curve's s = 0)

    def compute(self, state: PlantState) -> ControlOutput:
        """Return the clipped computed torque for the measured state."""
        robot, coords, space = self.dynamics.robot, self.dynamics.coords, self.dynamics.space
        q, v = state.q, state.v
        t = state.t - self._t0
        duration = self.profile.duration
        kin = robot.tool_kinematics(q, v, space)
        p = coords.to_path(kin.y, self._s_hint)
        self._s_hint = float(p[-1])
        lam = (p[-1] - self._s0) / (self._sf - self._s0)
        if t >= duration:
            return ControlOutput(tau=np.zeros(robot.nv), status=ControlStatus.FINISHED,
                                 progress=float(lam), diagnostics={})
        s_n = float(self.profile.s_at_time(t))
        sd_n = float(self.profile.sd(s_n))
        sdd_n = float(self.profile.sdd(s_n))
        p_d = np.append(self._x_desired, s_n)
        pd_d = np.zeros_like(p_d)
        pd_d[-1] = sd_n
        pdd_d = np.zeros_like(p_d)
        pdd_d[-1] = sdd_n
        J1 = coords.jacobian(p_d)
        y_d = coords.to_operational(p_d)
        yd_d = J1 @ pd_d
        ydd_d = J1 @ pdd_d + coords.drift(p_d, pd_d)
        error = difference(space, kin.y, y_d)
        ydd_c = ydd_d + self._Kv @ (yd_d - kin.jacobian @ v) + self._Kp @ error
        M = robot.mass_matrix(q)
        if self._posture is None:
            a = solve(kin.jacobian, ydd_c - kin.drift)
        else:
            # the dynamically consistent inverse, and the posture in the null space
            J2 = kin.jacobian
            M_inv_JT = solve(M, J2.T)
            H2 = M_inv_JT @ solve(J2 @ M_inv_JT, np.eye(J2.shape[0]))
            acc, _ = self._posture.acceleration(q, v, s_n, sd_n, sdd_n)
            a = H2 @ (ydd_c - kin.drift) + acc - H2 @ (J2 @ acc)
        tau = M @ a + robot.bias(q, v)
        clipped = np.minimum(np.maximum(tau, robot.tau_min), robot.tau_max)
        saturated = bool(np.any(clipped != tau))
        return ControlOutput(
            tau=clipped,
            status=ControlStatus.SATURATED if saturated else ControlStatus.OK,
            progress=float(lam),
            diagnostics={"s": float(p[-1]), "s_nominal": s_n},
        )
