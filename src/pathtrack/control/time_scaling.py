"""Online time scaling in the manner of Dahl and Nielsen (1990), the paper's ref. [7].

The controller keeps its own reference ``(s_r, sd_r)`` on the path and a
joint-space PD law around the joint path ``q_d(s)``:

.. math::
    \\tau = M(q) \\left(q_d'(s_r) \\ddot s_r + q_d''(s_r) \\dot s_r^2
            + K_p (q_d(s_r) \\ominus q) + K_v (q_d'(s_r) \\dot s_r - \\dot q)\\right)
            + b(q, \\dot q),

which is affine in ``sdd_r``. The reference acceleration follows the same
``sd^2`` feedback as eq (23) and is clipped into the interval the torque box
allows; when no ``sdd_r`` fits (the feedback alone saturates a joint) the
torques are clipped. Unlike the paper's method it gives the normal
components no priority, so the comparison shows what that priority buys.
"""

from __future__ import annotations

import math

import numpy as np

from pathtrack.control._lookup import ProfileLookup
from pathtrack.control.base import Controller, ControlOutput, ControlStatus, PlantState
from pathtrack.control.gains import TrackingGains, gain_matrix
from pathtrack.control.path_tracking import final_braking_start, reached_end, sdd_command
from pathtrack.dynamics.joint_path import JointPath
from pathtrack.dynamics.path_dynamics import PathDynamics
from pathtrack.planning.profile import PathProfile


class TimeScalingController(Controller):
    """Joint-space PD on the nominal path with on-line time scaling of ``s``.

    Args:
        dynamics: Robot and path coordinates of the controller's model.
        profile: The nominal ``sd_n(s)``, ``sdd_n(s)``.
        joint_path: The joint path ``q_d(s)`` of the plan.
        gains: ``kp``, ``kv`` act on every joint; ``ks`` as in eq (23).
        dt: Control period, in [s]: the reference is integrated at this step.
    """

    def __init__(
        self,
        dynamics: PathDynamics,
        profile: PathProfile,
        joint_path: JointPath,
        gains: TrackingGains | None = None,
        *,
        dt: float = 1e-3,
    ) -> None:
        gains = gains if gains is not None else TrackingGains()
        nv = dynamics.robot.nv
        self.dynamics = dynamics
        self.profile = profile
        self.joint_path = joint_path
        self.gains = gains
        self.dt = float(dt)
        self._Kp = gain_matrix(gains.kp, nv, "kp")
        self._Kv = gain_matrix(gains.kv, nv, "kv")
        self._ks = float(gains.ks)
        self._s0, self._sf = dynamics.coords.s_range
        self._s_r = self._s0
        self._sd_r = 0.0
        self._s_hint: float | None = None
        self._s_brake = final_braking_start(profile)
        self._lookup = ProfileLookup(profile)

    @property
    def name(self) -> str:
        """Short name used in tables."""
        return "time_scaling"

    def reset(self, state: PlantState) -> None:
        """Start the reference at the beginning of the path with the plan's start velocity."""
        self._s_r = self._s0
        self._sd_r = float(self.profile.sd(self._s0))
        self._s_hint = self._s0  # a run starts at the start of the path (a closed curve's s = 0)

    def compute(self, state: PlantState) -> ControlOutput:
        """Return the joint torque and advance the reference by one period."""
        robot = self.dynamics.robot
        q, v = state.q, state.v
        y = robot.operational_point(q, self.dynamics.space)
        s_measured = float(self.dynamics.coords.to_path(y, self._s_hint)[-1])
        self._s_hint = s_measured
        lam = (s_measured - self._s0) / (self._sf - self._s0)
        if reached_end(self._s_r, self._sd_r, (self._s0, self._sf), self.dt):
            return ControlOutput(tau=np.zeros(robot.nv), status=ControlStatus.FINISHED,
                                 progress=lam, diagnostics={})
        s_r, sd_r = self._s_r, self._sd_r
        q_d, dq_d, ddq_d = self.joint_path.evaluate(s_r, robot)
        feedback = self._Kp @ robot.difference(q, q_d) + self._Kv @ (dq_d * sd_r - v)
        M = robot.mass_matrix(q)
        alpha = M @ dq_d  # (nv,) torque per unit sdd_r
        beta = M @ (ddq_d * sd_r * sd_r + feedback) + robot.bias(q, v)
        sdd_c = sdd_command(self._lookup, s_r, sd_r, self._ks, self._s_brake)
        lo, hi = -math.inf, math.inf
        for k in range(robot.nv):
            a = alpha[k]
            if a > 0:
                lo = max(lo, (robot.tau_min[k] - beta[k]) / a)
                hi = min(hi, (robot.tau_max[k] - beta[k]) / a)
            elif a < 0:
                lo = max(lo, (robot.tau_max[k] - beta[k]) / a)
                hi = min(hi, (robot.tau_min[k] - beta[k]) / a)
        sdd = min(max(sdd_c, lo), hi) if lo <= hi else 0.5 * (lo + hi)
        if not math.isfinite(sdd):
            sdd = sdd_c
        # A reference that may not run backwards or beyond the end.
        sdd = max(sdd, -sd_r / self.dt)
        tau = alpha * sdd + beta
        clipped = np.minimum(np.maximum(tau, robot.tau_min), robot.tau_max)
        saturated = bool(np.any(np.abs(clipped - tau) > 1e-12))
        self._s_r = s_r + sd_r * self.dt + 0.5 * sdd * self.dt * self.dt
        self._sd_r = max(sd_r + sdd * self.dt, 0.0)
        return ControlOutput(
            tau=clipped,
            status=ControlStatus.SATURATED if saturated else ControlStatus.OK,
            progress=lam,
            diagnostics={"s": s_measured, "s_reference": s_r, "sdd": sdd},
        )
