"""The paper's path tracking controller, torque saturation considered (Section IV).

Each step, from the measured state:

1. the path-coordinate dynamics ``M~x xdd + m~s sdd = tau - b~`` and the box
   ``T~`` (eqs 16-19);
2. x-control, eq (20): ``xdd_c = -Kv xd + Kp (x_d - x) + Ki int (x_d - x) dt``;
3. if some ``sdd`` realises ``xdd_c`` within ``T~`` (eq 22), ``xdd_a = xdd_c``;
   otherwise ``xdd_a`` is the point of ``U~'`` closest to ``xdd_c`` (a QP);
4. s-control, eq (23): ``sdd_c = sdd_n(s) + Ks (sd_n(s)^2 - sd^2)``, by default
   also kept from lifting ``sd`` above the planner's controllable boundary at
   the next step (see :class:`SpeedLaw`), then clipped into the interval
   that ``xdd_a`` leaves (eq 22);
5. the torque of eq (16), within the limits by construction.

A redundant arm (``nv > m``) puts its null space in the budget: the rows of steps
3-4 are the facets of the zonotope of path accelerations the whole torque box
allows (:func:`~pathtrack.control.projection.zonotope_rows`), so redundancy
enlarges the reachable set instead of being held fixed; then, with ``xdd`` and
``sdd`` fixed, the null-space acceleration ``Z w`` closest to the posture task's
(:mod:`pathtrack.control.null_space`) within what the box leaves (an interval for
one redundant joint, a small QP for more). Priority is strict: normal error,
then path speed, then posture.

The inputs depend on ``s``, not on time, so the time axis stretches; the
run ends at ``lambda = (s - s0) / (sf - s0) = 1`` (eq 25).
"""

from __future__ import annotations

import dataclasses
import enum
import math

import numpy as np

from pathtrack.control._lookup import ProfileLookup
from pathtrack.control.base import Controller, ControlOutput, ControlStatus, PlantState
from pathtrack.control.estimation import CorrectionSettings, ModelEstimator
from pathtrack.control.gains import TrackingGains, gain_matrix
from pathtrack.control.null_space import PostureGains, PostureTask
from pathtrack.control.projection import (
    Projector,
    ReachableSet,
    interval_from_torques,
    interval_with_null,
    pull_inside,
    reachable_set,
    zonotope_rows,
)
from pathtrack.dynamics.joint_path import JointPath
from pathtrack.dynamics.path_dynamics import PathDynamics, PathState
from pathtrack.exceptions import ModelError, PathtrackError, SimulationDiverged, SolverError
from pathtrack.planning.parametric import ParametricTorqueRows
from pathtrack.planning.planner import interior_margin
from pathtrack.planning.profile import PathProfile
from pathtrack.planning.topp import controllable_boundary


class SpeedLaw(enum.Enum):
    """How ``sdd`` is chosen along the path.

    Members:
        PAPER: eq (23) alone, clipped into the admissible interval.
        CONTROLLABLE: eq (23), but never so large that ``sd`` at the next
            control step exceeds the planner's controllable boundary there
            (the backward max-deceleration envelope). A plan that uses the
            full torque limits leaves no margin: one step of acceleration
            above that boundary ahead of a dip of the admissible velocity
            curve leaves no torque that both slows the arm and keeps it on
            the path. This is the default.
    """

    PAPER = "paper"
    CONTROLLABLE = "controllable"


@dataclasses.dataclass(frozen=True)
class Arrival:
    """When a run has arrived: ``lambda = 1`` (eq 25), at rest, on the path.

    A plan that ends at rest (``sd_end = 0``) finishes once ``|sf - s|`` is within
    ``s_tolerance`` of the path's length, every joint is slower than
    ``joint_speed`` and the normal error ``|x - x_d|`` is within ``path_error``.
    A plan that ends moving finishes when ``s`` reaches ``sf`` within the coming
    period, on the path. Until then the controller goes on: past ``sf`` the speed
    law drives the arm back (the nominal braking, mirrored), so an arm that
    arrives fast or off the path is never reported finished.

    Attributes:
        s_tolerance: Distance to ``sf``, as a fraction of the path's length [-].
        joint_speed: Largest joint speed at rest, in [rad/s] ([m/s] for prismatic joints).
        path_error: Largest ``|x - x_d|`` (Euclidean, in the units of x: [m], or
            [rad] for orientation components).
    """

    s_tolerance: float = 1e-4
    joint_speed: float = 1e-2
    path_error: float = 1e-3

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not (isinstance(value, int | float) and not isinstance(value, bool)
                    and math.isfinite(value) and value > 0):
                raise ValueError(f"Arrival.{field.name} must be a positive number, got {value!r}")


class PathTrackingController(Controller):
    """The torque-saturation-aware path tracking controller of Arai, Tanie, Tachi.

    Args:
        dynamics: Robot and path coordinates of the controller's model.
        profile: The nominal ``sd_n(s)``, ``sdd_n(s)`` from the planner.
        gains: Gains of eqs (20) and (23).
        dt: Control period, in [s] (for the integral term and the
            controllable-boundary look-ahead).
        speed_law: See :class:`SpeedLaw`.
        solver: The ``qpsolvers`` solver for the projection QP.
        integral_band: The integral of eq (20) accumulates only while every
            normal error is within this band (in the units of x) and
            ``xdd_c`` is realised: conditional integration against wind-up.
        controllable_margin: With :attr:`SpeedLaw.CONTROLLABLE`, keep ``sd``
            this fraction below the controllable boundary: the torque is held
            over a period, so the realised acceleration differs slightly from
            the commanded one, and above the boundary the gap only grows.
        correction: Online model correction (on by default): the arm's inertial
            parameters and friction estimated from the run
            (:class:`~pathtrack.control.estimation.ModelEstimator`) and used in
            the path dynamics, the torque box and, given ``joint_path``, the
            controllable boundary. See :class:`CorrectionSettings`.
        joint_path: The plan's joint path (``plan.joint_path``): with it the
            controllable boundary is recomputed on the estimated model. Required
            for a redundant arm: the null-space posture task tracks it.
        arrival: When the run is finished (see :class:`Arrival`).
        posture: Gains of a redundant arm's null-space posture task.

    Raises:
        ModelError: If the arm is redundant and ``joint_path`` is missing.
    """

    def __init__(
        self,
        dynamics: PathDynamics,
        profile: PathProfile,
        gains: TrackingGains | None = None,
        *,
        dt: float = 1e-3,
        speed_law: SpeedLaw = SpeedLaw.CONTROLLABLE,
        solver: str = "daqp",
        controllable_margin: float = 1e-3,
        integral_band: float = 5e-4,
        correction: CorrectionSettings | None = None,
        joint_path: JointPath | None = None,
        arrival: Arrival | None = None,
        posture: PostureGains | None = None,
    ) -> None:
        dim = dynamics.coords.dim - 1
        self.dynamics = dynamics
        self.profile = profile
        gains = gains if gains is not None else TrackingGains()
        self.gains = gains
        self.dt = float(dt)
        self.speed_law = speed_law
        self._controllable = speed_law is SpeedLaw.CONTROLLABLE
        self.integral_band = float(integral_band)
        self.projector = Projector(solver)
        self._Kp = gain_matrix(gains.kp, dim, "kp")
        self._Kv = gain_matrix(gains.kv, dim, "kv")
        self._Ki = gain_matrix(gains.ki, dim, "ki")
        self._use_integral = bool(np.any(self._Ki))
        # Diagonal gains (the usual case: scalars) are applied on Python floats.
        gains_diagonal = all(np.array_equal(K, np.diag(np.diag(K)))
                             for K in (self._Kp, self._Kv, self._Ki))
        self._gain_diagonals = (
            list(zip(np.diag(self._Kp).tolist(), np.diag(self._Kv).tolist(),
                     np.diag(self._Ki).tolist(), strict=True))
            if gains_diagonal else None
        )
        # Kv^-1 Kp: the rate at which eq (20)'s PD drives a held normal error back [1/s]
        self._approach = np.linalg.solve(self._Kv, self._Kp)
        self._ks = float(gains.ks)
        self._x_desired = np.asarray(dynamics.coords.x_desired, dtype=float)
        self._x_desired_list = self._x_desired.tolist()
        self._s0, self._sf = dynamics.coords.s_range
        self._s_range = (self._s0, self._sf)
        self._tau_min = dynamics.robot.tau_min
        self._tau_max = dynamics.robot.tau_max
        self._inv_limit = 1.0 / np.maximum(np.abs(self._tau_min), np.abs(self._tau_max))
        self._tau_min_list = self._tau_min.tolist()
        self._tau_max_list = self._tau_max.tolist()
        self._inv_limit_list = self._inv_limit.tolist()
        self._integral = [0.0] * dim  # int (x_d - x) dt
        self._ctrl_margin = 1.0 - controllable_margin
        self._s_brake = final_braking_start(profile)
        self._lookup = ProfileLookup(profile)
        # the plan's velocity-limit curve alone (x <= x_max per node), for the boundary
        # recomputed on other torque rows; None without one or from an older profile
        x_max = profile.metadata.get("x_max")
        self._x_max = None if x_max is None else np.asarray(x_max, dtype=float)
        self.correction = correction if correction is not None else CorrectionSettings()
        self._estimator: ModelEstimator | None = None
        self._model = dynamics
        self._rows: ParametricTorqueRows | None = None
        if self.correction.enabled:
            self._estimator = ModelEstimator(dynamics.robot, self.correction,
                                             semidefinite=dynamics.redundancy > 0)
            self._model = PathDynamics(self._estimator.robot, dynamics.coords,
                                       cond_max=dynamics.cond_max)
            if joint_path is not None:
                self._rows = ParametricTorqueRows(dynamics.robot, joint_path)
        self._posture: PostureTask | None = None
        if dynamics.redundancy:
            if joint_path is None:
                raise ModelError(
                    f"robot {dynamics.robot.name!r} is redundant on this path (nv - m = "
                    f"{dynamics.redundancy}): its null-space posture task needs the plan's "
                    "joint path; pass joint_path=plan.joint_path"
                )
            self._posture = PostureTask(dynamics.robot, joint_path, posture)
        self.arrival = arrival if arrival is not None else Arrival()
        self._s_tol = self.arrival.s_tolerance * (self._sf - self._s0)
        self._rest_to_rest = self._lookup.x_end == 0.0
        self._forget()

    def _forget(self) -> None:
        """Clear the memory of a run (stall guard, estimator schedule, boundary updates)."""
        self._s_hint: float | None = None
        self._sdd_bias = 0.0
        self._last_sdd: float | None = None
        self._last_sd = 0.0
        self._previous: tuple | None = None
        self._periods = 0
        self._since_update = 0
        self._update_interval = self.correction.update_every
        self._boundary_rows: tuple | None = None
        self._boundary_version = -1
        self.boundary_recomputes = 0
        self.boundary_failures = 0
        self.last_boundary_error = ""  # why the last failed recompute failed

    @property
    def name(self) -> str:
        """Short name used in tables."""
        return "proposed"

    def reset(self, state: PlantState) -> None:
        """Forget the integral term and locate the arm on the path."""
        self._integral = [0.0] * len(self._integral)
        self._lookup = ProfileLookup(self.profile)
        self._forget()
        if self._estimator is not None:
            self._estimator.reset()
        y = self.dynamics.robot.operational_point(state.q, self.dynamics.space)
        # a run starts at the start of the path: the hint s0 keeps a closed curve's start
        # (also s = L) and an offset start beside a corner on the first lap's branch
        self._s_hint = float(self.dynamics.coords.to_path(y, self._s0)[-1])

    def progress(self, s: float) -> float:
        """Return ``lambda`` of eq (25).

        The run is FINISHED once :func:`reached_end` says so.
        """
        return (s - self._s0) / (self._sf - self._s0)

    def compute(self, state: PlantState) -> ControlOutput:
        """Return the joint torque for the measured state (steps 1-5 of the module doc)."""
        estimator = self._estimator
        if estimator is not None:
            self._learn(state)
        ps = self._model.state(state.q, state.v, self._s_hint)
        p, pd = ps.p.tolist(), ps.pd.tolist()
        s, sd = p[-1], pd[-1]
        self._s_hint = s
        lam = self.progress(s)
        # Eq (20) (zip stops at the m - 1 normal components)
        error = [x_d - x for x_d, x in zip(self._x_desired_list, p, strict=False)]
        if self._arrived(s, sd, error, state.v):
            return ControlOutput(tau=np.zeros_like(ps.b), status=ControlStatus.FINISHED,
                                 progress=lam, diagnostics={})
        if self._gain_diagonals is not None:
            xdd_c = np.array([
                kp * e - kv * xd + ki * integral
                for (kp, kv, ki), e, xd, integral
                in zip(self._gain_diagonals, error, pd, self._integral, strict=False)
            ])
        else:
            xdd_c = self._Kp @ np.array(error) - self._Kv @ ps.pd[:-1]
            if self._use_integral:
                xdd_c = xdd_c + self._Ki @ np.array(self._integral)
        M_x, m_s = ps.M_tilde[:, :-1], ps.M_tilde[:, -1]
        lower, upper = ps.tau_lower, ps.tau_upper
        # Eq (22) on Python floats: r = M~x xdd, then tau = r + m~s sdd + b~ below.
        sigmas, lower_l, upper_l = m_s.tolist(), lower.tolist(), upper.tolist()
        b_tilde = ps.b_tilde.tolist()
        shifted = False
        if estimator is not None and estimator.has_friction:
            # the estimated friction joins b~ (eq 17) and shifts the torque box (eq 19)
            hs = ps.H[:, -1].tolist()
            scale = self.correction.creep_speed / (max(map(abs, hs)) or 1.0)
            if self._rest_to_rest:
                # past the end the arm is driven back; within the arrival tolerance the
                # creep fades, so that it does not kick the arm to and fro across sf
                remaining = (self._sf - s) / self._s_tol
                if remaining < 1.0:
                    scale *= remaining if remaining > -1.0 else -1.0
            # a joint at rest is driven forwards along the path at the creep speed, and
            # towards the path at the rate the PD asks for (Kv^-1 Kp e): static friction
            # that holds a normal error is broken too
            towards = ps.H[:, :-1].dot(self._approach.dot(error)).tolist()
            direction = [h * scale + c for h, c in zip(hs, towards, strict=True)]
            b_tilde, lower_l, upper_l = estimator.with_friction(
                state.v.tolist(), direction, 1.0, b_tilde, lower_l, upper_l)
            shifted = True
        box = None
        pairwise = False  # one null direction: the sdd interval by interval_with_null
        if self._posture is not None:
            # the accelerations the whole box allows, the null space included
            box = (np.array(lower_l), np.array(upper_l)) if shifted else (lower, upper)
            MZ = ps.M.dot(ps.null_basis)
            if MZ.shape[1] == 1:
                pairwise = True
                mus = MZ[:, 0].tolist()
            else:  # the zonotope's facets replace the joint rows
                G, lower, upper = zonotope_rows(ps.J_Minv, *box, MZ)
                M_x, m_s = G[:, :-1], G[:, -1]
                sigmas, lower_l, upper_l = m_s.tolist(), lower.tolist(), upper.tolist()
                shifted = False
        xdd = xdd_c
        r = M_x.dot(xdd_c).tolist()
        if pairwise:
            lo, hi = interval_with_null(r, sigmas, mus, lower_l, upper_l)
        else:
            lo, hi = interval_from_torques(r, sigmas, lower_l, upper_l)
        status = ControlStatus.OK
        qp_time = 0.0
        if lo <= hi:
            if self._use_integral and max(map(abs, error)) <= self.integral_band:
                # Conditional integration (anti-windup): only near the path and only
                # while xdd_c is realised, so a large initial error does not wind it up.
                dt = self.dt
                self._integral = [i + e * dt for i, e in zip(self._integral, error, strict=True)]
        else:
            status = ControlStatus.PROJECTED
            if pairwise:
                G, z_lower, z_upper = zonotope_rows(ps.J_Minv, *box, MZ)
                reachable = reachable_set(G[:, :-1], G[:, -1], z_lower, z_upper)
            else:
                if shifted:
                    lower, upper = np.array(lower_l), np.array(upper_l)
                reachable = reachable_set(M_x, m_s, lower, upper)
            try:
                xdd_a = self.projector.project(xdd_c, reachable)
            except SolverError:
                xdd_a = pull_inside(xdd_c, reachable)
                status = ControlStatus.FALLBACK
            qp_time = self.projector.last_solve_time
            xdd = xdd_a
            r = M_x.dot(xdd_a).tolist()
            if pairwise:
                lo, hi = interval_with_null(r, sigmas, mus, lower_l, upper_l)
            else:
                lo, hi = interval_from_torques(r, sigmas, lower_l, upper_l)
            if lo > hi:  # the projection sits on a vertex: lo and hi agree to round-off
                lo = hi = 0.5 * (lo + hi)
        sdd_a = self._sdd(s, sd, lo, hi)
        diagnostics = {"s": s, "sd": sd, "sdd": sdd_a, "qp_time": qp_time}
        if box is not None:
            # a redundant arm's torque: the rows above are the zonotope's, not the joints'
            sdd_a, r, null_error = self._null_space_torque(ps, state, s, sd, xdd, sdd_a, box,
                                                           MZ)
            sigmas = [0.0] * len(r)
            diagnostics["sdd"] = sdd_a
            diagnostics["null_error"] = null_error
        # The torque of eq (16), its largest excess over a limit relative to the limit
        # (<= 0 inside the box; NaN if tau is, as numpy's max gives) and tau clipped into
        # the box (round-off only).
        excess = -math.inf
        clipped = []
        for r_i, sigma, b_i, t_min, t_max, w in zip(
            r, sigmas, b_tilde, self._tau_min_list, self._tau_max_list,
            self._inv_limit_list, strict=True,
        ):
            t = r_i + sigma * sdd_a + b_i
            above, below = t - t_max, t_min - t
            e = (above if above >= below else below) * w
            if not e <= excess:  # also takes a NaN, which then sticks
                excess = e if excess == excess else excess
            clipped.append(t_max if t > t_max else (t_min if t < t_min else t))
        if not excess <= TORQUE_CHECK_RTOL:  # round-off is clipped; more is a bug
            tau = [r_i + sigma * sdd_a + b_i for r_i, sigma, b_i in zip(r, sigmas, b_tilde,
                                                                        strict=True)]
            raise SimulationDiverged(
                f"controller torque {np.array(tau)} leaves the limits by {excess:.3g} "
                f"(relative, tolerance {TORQUE_CHECK_RTOL:g}) at s = {s:.6g}: the "
                "projection or the sdd interval is wrong"
            )
        if status is ControlStatus.OK and excess > -1e-9:
            status = ControlStatus.SATURATED
        tau_out = np.array(clipped)
        self._last_sdd, self._last_sd = sdd_a, sd
        if estimator is not None:
            self._previous = (state.q, state.v, tau_out)
        return ControlOutput._trusted(tau_out, status, lam, diagnostics)

    def _null_space_torque(
        self, ps: PathState, state: PlantState, s: float, sd: float, xdd: np.ndarray,
        sdd: float, box: tuple[np.ndarray, np.ndarray], MZ: np.ndarray,
    ) -> tuple[float, list[float], float]:
        """Return ``sdd``, ``M~ pdd + M Z w`` (the torque less ``b~``) and ``|q_n(s) - q|``.

        ``sdd`` (clipped into the interval the whole box allows) is lent to the path
        speed in full while the posture is on ``q_n(s)``, and taken back toward the
        interval that keeps the posture task's ``w`` as the posture error grows (all of
        it at ``PostureGains.band``): with strict priority of the speed, an arm slowed by
        friction it does not know drove the null space 11.7 rad away. ``w`` is the task's
        ``Z^T M theta_dd_0`` (the M-orthogonal projection of its acceleration onto the
        null space, ``Z`` M-orthonormal), moved to the closest point that keeps the
        torque within the box: an interval for one null direction, a QP through
        qpsolvers for more.
        """
        lower, upper = box
        posture = self._posture
        acc, dq_n, null_error = posture.affine_acceleration(state.q, state.v, s, sd)
        if MZ.shape[1] == 1:
            return self._one_null_direction(ps, MZ, xdd, sdd, acc, dq_n, lower, upper,
                                            null_error)
        # the torque of the posture's w, affine in sdd: MZ MZ^T (acc + q_n' sdd)
        base = ps.M_x.dot(xdd) + MZ.dot(MZ.T.dot(acc))
        slope = ps.m_s + MZ.dot(MZ.T.dot(dq_n))
        keeping = interval_from_torques(base.tolist(), slope.tolist(), lower.tolist(),
                                        upper.tolist())
        sdd = self._share_with_posture(keeping, ps, MZ, xdd, acc, dq_n, sdd, lower, upper,
                                       null_error)
        task = ps.M_tilde.dot(np.append(xdd, sdd))
        w0 = MZ.T.dot(acc + dq_n * sdd)  # Z^T M theta_dd_0
        torque = MZ.dot(w0)
        if np.all(task + torque <= upper) and np.all(task + torque >= lower):
            w = w0
        else:
            rows = ReachableSet(G=np.vstack([MZ, -MZ]),
                                h=np.concatenate([upper - task, task - lower]))
            try:
                w = self.projector.project(w0, rows)
            except SolverError:
                w = pull_inside(w0, rows)
        return sdd, (task + MZ.dot(w)).tolist(), null_error

    def _one_null_direction(
        self, ps: PathState, MZ: np.ndarray, xdd: np.ndarray, sdd: float, acc: np.ndarray,
        dq_n: np.ndarray, lower: np.ndarray, upper: np.ndarray, null_error: float,
    ) -> tuple[float, list[float], float]:
        """:meth:`_null_space_torque` for one null direction, on floats (the usual
        redundant arm: 7 joints on a pose path)."""
        mz = MZ[:, 0]
        mus = mz.tolist()
        alpha, beta = float(mz.dot(acc)), float(mz.dot(dq_n))  # w0 = alpha + beta sdd
        g = ps.M_x.dot(xdd).tolist()
        sigmas = ps.m_s.tolist()
        lower_l, upper_l = lower.tolist(), upper.tolist()
        keeping = interval_from_torques(
            [g_i + m * alpha for g_i, m in zip(g, mus, strict=True)],
            [s_i + m * beta for s_i, m in zip(sigmas, mus, strict=True)], lower_l, upper_l)
        sdd = self._share_with_posture(keeping, ps, MZ, xdd, acc, dq_n, sdd, lower, upper,
                                       null_error)
        task = [g_i + s_i * sdd for g_i, s_i in zip(g, sigmas, strict=True)]
        lo, hi = interval_from_torques(task, mus, lower_l, upper_l)
        w = alpha + beta * sdd
        w = 0.5 * (lo + hi) if lo > hi else (lo if w < lo else (hi if w > hi else w))
        return sdd, [t_i + m * w for t_i, m in zip(task, mus, strict=True)], null_error

    def _share_with_posture(
        self, keeping: tuple[float, float], ps: PathState, MZ: np.ndarray, xdd: np.ndarray,
        acc: np.ndarray, dq_n: np.ndarray, sdd: float, lower: np.ndarray, upper: np.ndarray,
        null_error: float,
    ) -> float:
        """Return ``sdd`` moved toward ``keeping``, the interval that keeps the posture's
        ``w``, by the share the posture error takes (all of it at ``PostureGains.band``);
        where that interval is empty, :meth:`_posture_first`."""
        lo, hi = keeping
        if lo > hi:  # no sdd keeps the posture's w: the (sdd, w) within the box closest to it
            return self._posture_first(ps, MZ, xdd, acc, dq_n, sdd, lower, upper)
        kept = lo if sdd < lo else (hi if sdd > hi else sdd)
        share = max(0.0, 1.0 - null_error / self._posture.gains.band)
        return kept + share * (sdd - kept)

    def _posture_first(
        self, ps: PathState, MZ: np.ndarray, xdd: np.ndarray, acc: np.ndarray,
        dq_n: np.ndarray, sdd: float, lower: np.ndarray, upper: np.ndarray,
    ) -> float:
        """Return the ``sdd`` of ``min |w - Z^T M (acc + q_n' sdd)|^2 + eps (sdd - sdd_c)^2``
        over the ``(sdd, w)`` the box allows at ``xdd`` (a QP through qpsolvers): the
        posture first where no ``sdd`` leaves its ``w`` feasible, then the speed."""
        r = MZ.shape[1]
        g = MZ.T.dot(dq_n)  # w of the posture per unit sdd
        R = np.hstack([-g[:, None], np.eye(r)])  # w - g sdd
        target = MZ.T.dot(acc)
        eps = POSTURE_SPEED_WEIGHT
        P = R.T.dot(R)
        P[0, 0] += eps
        q = -R.T.dot(target)
        q[0] -= eps * sdd
        rows = np.hstack([ps.m_s[:, None], MZ])
        fixed = ps.M_x.dot(xdd)
        try:
            z = self.projector.solve(P, q, np.vstack([rows, -rows]),
                                     np.concatenate([upper - fixed, fixed - lower]))
        except SolverError:
            return sdd
        return float(z[0])

    # ------------------------------------------------------------ model correction
    def _learn(self, state: PlantState) -> None:
        """Feed the last period to the estimator; solve and recompute the boundary when due."""
        previous = self._previous
        if previous is None:
            return
        estimator = self._estimator
        q0, v0, tau0 = previous
        estimator.observe(q0, v0, tau0, state.q, state.v, self.dt)
        self._periods += 1
        settings = self.correction
        self._since_update += 1
        if self._since_update >= self._update_interval:
            # once the estimate has settled, solve less often (up to 8 times less); a
            # change brings the interval back at once
            self._since_update = 0
            change = estimator.update()
            if change < SETTLED_CHANGE:
                self._update_interval = min(2 * self._update_interval,
                                            8 * settings.update_every)
            elif change > 10.0 * SETTLED_CHANGE:
                self._update_interval = settings.update_every
        if self._rows is not None and self._periods % settings.boundary_every == 0:
            self._refresh_boundary(self._s_hint if self._s_hint is not None else self._s0)

    def _refresh_boundary(self, s: float) -> None:
        """Recompute the controllable boundary from the segment of ``s`` to the end on the
        estimated model (the torque rows are linear in its parameters), when the rows
        moved by more than ``boundary_tolerance`` of a torque limit since the last time."""
        estimator, rows, lookup = self._estimator, self._rows, self._lookup
        if estimator.updates == self._boundary_version:
            return  # the estimate has not been solved again since the last look
        self._boundary_version = estimator.updates
        start = lookup.node(s)
        x_ref = lookup.boundary(start)
        coulomb = estimator.coulomb if estimator.has_friction else None
        viscous = estimator.viscous if estimator.has_friction else None
        a, b, c = rows.coefficients(
            estimator.inertial_parameters(), start=start, coulomb=coulomb, viscous=viscous,
            sd_ref=np.sqrt(np.maximum(x_ref, 0.0)),
        )
        profile = self.profile
        x_nom = profile.x[start:]
        u_nom = profile.u[start:]
        last = self._boundary_rows
        if last is not None and start >= last[0]:
            offset = start - last[0]
            # the rows' change along the nominal motion, per segment's left node
            change = (np.abs(a[:-1] - last[1][offset:-1]) * np.abs(u_nom)[:, None]
                      + np.abs(b[:-1] - last[2][offset:-1]) * x_nom[:-1, None]
                      + np.abs(c[:-1] - last[3][offset:-1]))
            if float(np.max(change * self._inv_limit)) <= self.correction.boundary_tolerance:
                return
        elif estimator.samples == 0:
            return
        try:
            margin = interior_margin(profile.s[start:], a, b, c, u_nom, x_nom) \
                if start < profile.n_segments - 1 else 0.0
            # torque kept in reserve: a fixed share, or more where the torque noise and
            # what the model leaves unexplained would eat it at the limits
            share = max(self.correction.torque_reserve,
                        self.correction.noise_reserve * estimator.residual_std())
            reserve = share / self._inv_limit
            inequalities = rows.inequalities(a, b, c, self._tau_min, self._tau_max,
                                             margin + reserve)
            # the plan's velocity limits hold as they are (they do not depend on the model)
            x_max = None if self._x_max is None else self._x_max[start:]
            x_ctrl, x_mvc = controllable_boundary(profile.s[start:], inequalities,
                                                  x_max=x_max, sd_end=math.sqrt(lookup.x_end))
        except PathtrackError as exc:
            self.boundary_failures += 1
            self.last_boundary_error = str(exc)
            return
        if self._x_max is None and profile.metadata.get("has_x_max"):
            # a profile without its velocity curve: the plan's curves bound the new ones
            x_mvc = np.minimum(x_mvc, profile.x_mvc[start:])
            x_ctrl = np.minimum(x_ctrl, profile.x_ctrl[start:])
        lookup.replace_boundary(start, x_ctrl.tolist(), x_mvc.tolist())
        self._boundary_rows = (start, a, b, c)
        self.boundary_recomputes += 1

    def _sdd(self, s: float, sd: float, lo: float, hi: float) -> float:
        """Eq (23) (see :func:`sdd_command`), capped by the controllable boundary,
        clipped into [lo, hi]."""
        profile = self._lookup
        sdd_c = sdd_command(profile, s, sd, self._ks, self._s_brake)
        sdd_c += self._stall_bias(s, sd)
        dt = self.dt
        if sd > 0.0 and sdd_c * dt < -sd:
            # held for a period, no more deceleration than brings sd to 0: a stop within
            # the period (the last one, braking to sf) would turn the arm back at
            # -sd (ur5's position circle bounced to sd = -0.46 and lost 4 ms there)
            sdd_c = -sd / dt
        if self._controllable:
            cap = (self._ctrl_margin * profile.sd_controllable(s + sd * dt + 0.5 * sdd_c * dt * dt)
                   - sd) / dt
            if cap < sdd_c:
                sdd_c = cap
        return lo if sdd_c < lo else (hi if sdd_c > hi else sdd_c)


    def _stall_bias(self, s: float, sd: float) -> float:
        """An ``sdd`` offset that makes the arm progress where its model is short of torque.

        While the arm is slower than half the nominal ``sd_n(s)`` (stalling against
        friction the model lacks, mostly), a shortfall of the path acceleration
        realised over the last period against the commanded one builds a positive
        offset with a time constant of ``1 / STALL_GAIN`` periods, bounded by the
        largest nominal ``|sdd|``; elsewhere the offset decays at the same rate, and past
        ``sf`` it is zero (an arm at rest there, a hair past the end, was held by an offset
        that cancelled the braking back). With the model correction on it stays near zero.
        """
        last = self._last_sdd
        if last is None or s >= self._sf:
            self._sdd_bias = 0.0  # past the end the mirrored braking governs
            return 0.0
        bias = self._sdd_bias
        if sd < 0.5 * self._lookup.sd(s):
            shortfall = last - (sd - self._last_sd) / self.dt
            if shortfall > 0.0:
                bias = min(bias + STALL_GAIN * shortfall, self._lookup.max_abs_sdd)
        else:
            bias *= 1.0 - STALL_GAIN
        self._sdd_bias = bias
        return bias

    def _arrived(self, s: float, sd: float, error: list[float], v: np.ndarray) -> bool:
        """True once the run is over (see :class:`Arrival`)."""
        arrival = self.arrival
        if sum(e * e for e in error) > arrival.path_error * arrival.path_error:
            return False
        if not self._rest_to_rest:
            return reached_end(s, sd, self._s_range, self.dt)
        if abs(self._sf - s) > self._s_tol:
            return False
        return float(np.max(np.abs(v))) <= arrival.joint_speed


#: Largest torque excess over a limit, relative to the limit, that the controller
#: takes as round-off and clips (more raises SimulationDiverged: a bug) [-].
TORQUE_CHECK_RTOL = 1e-6

#: An estimate whose parameters moved by less than this (relative to the prior's spread)
#: at an update has settled: the next update comes twice as late (up to 8 times) [-].
SETTLED_CHANGE = 1e-3

#: Weight of the path speed against the posture where no sdd keeps the posture's
#: null-space acceleration (``PathTrackingController._posture_first``) [-].
POSTURE_SPEED_WEIGHT = 1e-4

#: Gain of the stall guard's acceleration shortfall integrator, per period [-].
STALL_GAIN = 0.02


def final_braking_start(profile: PathProfile) -> float:
    """Return the ``s`` where the nominal's last deceleration to the end begins."""
    accelerating = np.flatnonzero(np.asarray(profile.u) > 0)
    return float(profile.s[accelerating[-1] + 1]) if accelerating.size else float(profile.s[0])


def sdd_command(
    profile: ProfileLookup, s: float, sd: float, ks: float, s_brake: float
) -> float:
    """Return eq (23), ``sdd_n(s) + Ks (sd_n(s)^2 - sd^2)``, with guards for the end.

    ``sd^2`` is taken with its sign (``sd |sd|``), so an arm pushed backwards is
    driven forwards again instead of further back. On the final braking stretch
    (``s >= s_brake``) the feedforward ``sdd_n`` is replaced by the deceleration that
    takes the *actual* ``sd`` to the plan's end velocity exactly at ``sf``,
    ``(sd_end^2 - sd |sd|) / (2 (sf - s))``: on the nominal, the nominal's mean
    deceleration over what is left (``sdd_n`` itself where the last braking is one
    constant deceleration), zero for an arm at rest short of the end (which eq (23)
    alone would drive backwards within ``1 / (2 Ks)`` of ``sf``), and never more
    deceleration than arrives at
    ``sf``. Past ``sf`` on a plan that ends at rest the nominal braking is mirrored
    about ``sf``: the arm is driven back and stops there.

    Args:
        profile: Scalar view of the nominal profile (``s`` is clamped into its range).
        s: Path parameter.
        sd: Path velocity.
        ks: The gain ``Ks``.
        s_brake: Start of the final braking stretch (:func:`final_braking_start`).
    """
    sf, x_end = profile.sf, profile.x_end
    remaining = sf - s
    signed = sd * abs(sd)
    if remaining < 0.0 and x_end == 0.0:
        sd_m, _ = profile.sd_and_sdd(2.0 * sf - s)
        feedforward = signed / (2.0 * remaining) if sd < 0.0 else 0.0
        return feedforward + ks * (-sd_m * sd_m - signed)
    sd_n, sdd_n = profile.sd_and_sdd(s)
    if s >= s_brake and remaining > 0.0:
        sdd_n = (x_end - signed) / (2.0 * remaining)
    return sdd_n + ks * (sd_n * sd_n - signed)


def reached_end(s: float, sd: float, s_range: tuple[float, float], dt: float) -> bool:
    """Return True once ``lambda = 1`` (eq 25) is reached within the coming period.

    That is ``sf - s <= sd dt``, or ``s`` within ``1e-6`` of the path's length of ``sf``.
    """
    s0, sf = s_range
    return sf - s <= max(sd * dt, 1e-6 * (sf - s0))
