"""The proposed controller's steps that the closed-loop tests reach only as a whole: a
redundant arm's null space (one direction and several), eq (23)'s look-ahead cap, the
friction shift of the box and the statuses, each against a hand computation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pathtrack.control._lookup import ProfileLookup
from pathtrack.control.base import ControlStatus, PlantState
from pathtrack.control.gains import TrackingGains
from pathtrack.control.null_space import PostureTask
from pathtrack.control.path_tracking import (
    PathTrackingController,
    final_braking_start,
    sdd_command,
)
from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import load_experiment
from pathtrack.planning.planner import MinTimePlanner
from pathtrack.robot import RobotModel

DT = 1e-3


def _wide(robot):
    """The same arm with torque limits no command reaches."""
    return RobotModel.from_pinocchio(robot.model, name=robot.name, tool_frame=robot.tool_frame,
                                     torque_limits=[1e6] * robot.nv, friction=robot.friction)


@pytest.fixture(scope="module", params=["panda", "ur5_position"])
def redundant(request):
    """``(dynamics, wide dynamics, plan)``: panda on a pose circle (one null direction),
    ur5 on a position circle (three), planned on 100 segments."""
    experiment = load_experiment(request.param)
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, dataclasses.replace(experiment.planner, grid_points=100)
                          ).plan(experiment.q_start)
    return dynamics, PathDynamics(_wide(experiment.robot), experiment.coords), plan


def _perturbed(robot, plan, k, rng, speed=0.5):
    q = robot.integrate(plan.joint_path.q[k], rng.normal(scale=1e-4, size=robot.nv))
    v = plan.joint_path.dq[k] * speed * np.sqrt(plan.profile.x[k]) + rng.normal(
        scale=1e-3, size=robot.nv)
    return PlantState(t=0.0, q=q, v=v)


def _response(dynamics, state, tau):
    """``(ps, qdd, pdd)``: the path state, the joint and the path acceleration of ``tau``."""
    ps = dynamics.state(state.q, state.v, None)
    qdd = dynamics.robot.forward_dynamics(state.q, state.v, tau)
    return ps, qdd, ps.J @ qdd + ps.Jdot_v


def _first_steps(dynamics, plan, *, seed):
    """``(state, output)`` of a fresh controller's first step at three perturbed nodes."""
    controller = PathTrackingController(dynamics, plan.profile, joint_path=plan.joint_path,
                                        dt=DT)
    rng = np.random.default_rng(seed)
    for k in (10, 25, 40):
        state = _perturbed(dynamics.robot, plan, k, rng)
        controller.reset(state)
        yield state, controller.compute(state)


def test_within_wide_limits_every_priority_gets_what_it_asks_for(redundant):
    """Normal error: xdd_c of eq (20); speed: eq (23) under the look-ahead cap; null
    space: the posture task's acceleration, its part ``Z Z^T M`` (``Z`` M-orthonormal)."""
    _, wide, plan = redundant
    gains = TrackingGains()
    posture = PostureTask(wide.robot, plan.joint_path)
    lookup, s_brake = ProfileLookup(plan.profile), final_braking_start(plan.profile)
    for state, out in _first_steps(wide, plan, seed=0):
        assert out.status is ControlStatus.OK
        ps, qdd, pdd = _response(wide, state, out.tau)
        np.testing.assert_allclose(
            pdd[:-1], gains.kp * (wide.coords.x_desired - ps.x) - gains.kv * ps.xd,
            rtol=1e-7, atol=1e-6)
        s, sd = ps.s, ps.sd
        assert out.diagnostics["s"] == pytest.approx(s, abs=1e-12)
        assert out.diagnostics["sd"] == pytest.approx(sd, rel=1e-12)
        assert out.diagnostics["qp_time"] == 0.0  # no projection
        sdd_c = sdd_command(lookup, s, sd, gains.ks, s_brake)
        cap = (0.999 * lookup.sd_controllable(s + sd * DT + 0.5 * sdd_c * DT**2) - sd) / DT
        assert out.diagnostics["sdd"] == pytest.approx(min(sdd_c, cap), rel=1e-9)
        assert pdd[-1] == pytest.approx(out.diagnostics["sdd"], rel=1e-7)
        acc, error = posture.acceleration(state.q, state.v, s, sd, out.diagnostics["sdd"])
        assert out.diagnostics["null_error"] == pytest.approx(error, rel=1e-9)
        Z = ps.null_basis
        project = Z @ Z.T @ ps.M
        np.testing.assert_allclose(project @ qdd, project @ acc, rtol=1e-7,
                                   atol=1e-6 * np.linalg.norm(acc))
        assert np.linalg.norm(project @ acc) > 1.0  # the posture asks for something


def test_on_the_real_limits_the_torque_stays_in_the_box_and_xdd_c_is_realised(redundant):
    """The plan uses the whole box: the controller saturates a joint, realises eq (20)
    and the sdd it reports, and keeps every torque within its limit."""
    dynamics, _, plan = redundant
    robot = dynamics.robot
    gains = TrackingGains()
    for state, out in _first_steps(dynamics, plan, seed=1):
        assert out.status is ControlStatus.SATURATED
        assert np.all(out.tau <= robot.tau_max) and np.all(out.tau >= robot.tau_min)
        ratio = np.max(np.maximum(out.tau / robot.tau_max, out.tau / robot.tau_min))
        assert ratio == pytest.approx(1.0, abs=1e-9)
        ps, _, pdd = _response(dynamics, state, out.tau)
        np.testing.assert_allclose(
            pdd[:-1], gains.kp * (dynamics.coords.x_desired - ps.x) - gains.kv * ps.xd,
            rtol=1e-7, atol=1e-6)
        assert pdd[-1] == pytest.approx(out.diagnostics["sdd"], rel=1e-7)


# ------------------------------------------------------------ the boundary refresh
def _refresher(dynamics, plan, viscous=(0.1, 0.05)):
    """A controller on ``plan`` whose estimate says: 1.3 times heavier, Coulomb friction
    (0.3, 0.2) N m and ``viscous`` the model lacks, a residual RMS of 2 % of the limits
    (so the reserve is the noise's, 4 %, not the fixed 1 %), solved once on 10 samples."""
    controller = PathTrackingController(dynamics, plan.profile, joint_path=plan.joint_path,
                                        dt=DT)
    controller.reset(PlantState(0.0, plan.joint_path.q[0], np.zeros(2)))
    estimator = controller._estimator
    phi = estimator.nominal.copy()
    n = estimator.n_inertial
    phi[:n] *= 1.3
    phi[n:] = [0.3, 0.2, *viscous]  # Coulomb, then viscous
    estimator.estimate = phi
    estimator._write(phi)
    estimator.updates, estimator._samples = 1, 10
    estimator.residual_std = lambda: 0.02
    return controller


def _refreshing(paper_coarse, viscous):
    """:func:`_refresher` on the paper's plan, its torque rows' calls counted."""
    dynamics, plan = paper_coarse
    controller = _refresher(dynamics, plan, viscous)
    calls = []
    coefficients = controller._rows.coefficients
    controller._rows.coefficients = lambda *a, **k: calls.append(k["start"]) or \
        coefficients(*a, **k)
    return controller, plan, calls


@pytest.fixture
def refreshing(paper_coarse):
    return _refreshing(paper_coarse, [0.1, 0.05])


@pytest.fixture
def refreshing_coulomb(paper_coarse):
    """Without viscous friction: the rows do not depend on the boundary's own speed."""
    return _refreshing(paper_coarse, [0.0, 0.0])


def _expected_boundary(controller, plan, start, share, *, x_max=True):
    """The controllable boundary from node ``start`` on the estimated model, assembled from
    the planner's parts: the torque rows of the estimate (friction linearised about the
    current boundary's speed), the interior margin along the nominal, a reserve of
    ``share`` of every limit, the plan's velocity limits and end speed."""
    from pathtrack.planning.parametric import ParametricTorqueRows
    from pathtrack.planning.planner import interior_margin
    from pathtrack.planning.topp import controllable_boundary

    estimator, robot, profile = controller._estimator, controller.dynamics.robot, plan.profile
    rows = ParametricTorqueRows(robot, plan.joint_path)
    x_ref = np.minimum(profile.x_ctrl, profile.x_mvc)[start:]
    a, b, c = rows.coefficients(estimator.estimate[:estimator.n_inertial], start=start,
                                coulomb=[0.3, 0.2], viscous=[0.1, 0.05],
                                sd_ref=np.sqrt(np.maximum(x_ref, 0.0)))
    margin = interior_margin(profile.s[start:], a, b, c, profile.u[start:], profile.x[start:]) \
        if start < profile.n_segments - 1 else 0.0  # one segment left: no bulge to bound
    limit = np.maximum(np.abs(robot.tau_min), np.abs(robot.tau_max))
    inequalities = rows.inequalities(a, b, c, robot.tau_min, robot.tau_max,
                                     margin + share * limit)
    x_ctrl, x_mvc = controllable_boundary(
        profile.s[start:], inequalities,
        x_max=np.asarray(profile.metadata["x_max"])[start:] if x_max else None, sd_end=0.0)
    return np.minimum(x_ctrl, x_mvc)


def test_the_refreshed_boundary_is_the_estimated_arms(refreshing):
    controller, plan, calls = refreshing
    profile = plan.profile
    nominal = np.minimum(profile.x_ctrl, profile.x_mvc)
    s = 0.5 * (profile.s[100] + profile.s[101])
    controller._refresh_boundary(s)
    assert calls == [100]
    assert controller.boundary_recomputes == 1 and controller.boundary_failures == 0
    got = np.asarray(controller._lookup.boundary(100))
    np.testing.assert_allclose(got, _expected_boundary(controller, plan, 100, 0.04),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(controller._lookup.boundary(0)[:100], nominal[:100])
    # heavier, 4 % in reserve: lower on the whole (Coulomb friction helps the braking that
    # bounds it, so not everywhere: measured mean 0.899, from 0.564 to 1.099 of the plan's)
    ratio = got[:-1] / nominal[100:-1]
    assert np.mean(ratio) <= 0.91 and np.min(ratio) <= 0.6


def test_the_boundary_is_not_recomputed_for_an_estimate_that_did_not_move(
        refreshing_coulomb):
    controller, plan, calls = refreshing_coulomb
    estimator = controller._estimator
    profile = plan.profile
    controller._refresh_boundary(profile.s[100])
    first = controller._lookup.boundary(100)
    controller._refresh_boundary(profile.s[150])  # not solved again: nothing to look at
    assert calls == [100]
    n = estimator.n_inertial
    # solved again, moved by 1e-4 (the rows by less than the 2e-3 tolerance): kept
    for start, factor in ((100, 1.0), (150, 1.0001)):
        estimator.updates += 1
        estimator.estimate[:n] *= factor
        controller._refresh_boundary(profile.s[start])
        assert calls[-1] == start
        assert controller.boundary_recomputes == 1
    assert controller._lookup.boundary(100) == first
    # joint 1's Coulomb level (its limit 2 N m) moved by 2e-3 N m: 1e-3 of the limit, kept
    estimator.updates += 1
    estimator.estimate[n] += 2e-3
    estimator._write(estimator.estimate)
    controller._refresh_boundary(profile.s[150])
    assert controller.boundary_recomputes == 1
    # the Coulomb level moved by 1 % of joint 1's limit: recomputed
    limit = float(np.max(np.abs(controller.dynamics.robot.tau_max)))
    estimator.updates += 1
    estimator.estimate[n] += 0.01 * limit
    estimator._write(estimator.estimate)
    controller._refresh_boundary(profile.s[150])
    assert controller.boundary_recomputes == 2
    assert controller._boundary_rows[0] == 150


def test_a_failed_recompute_keeps_the_boundary_and_says_why(refreshing, monkeypatch):
    from pathtrack.exceptions import InfeasiblePathError

    controller, plan, _ = refreshing

    def failing(*args, **kwargs):
        raise InfeasiblePathError("no controllable set at node 7")

    monkeypatch.setattr("pathtrack.control.path_tracking.controllable_boundary", failing)
    before = controller._lookup.boundary(0)
    controller._refresh_boundary(plan.profile.s[100])
    assert controller.boundary_failures == 1 and controller.boundary_recomputes == 0
    assert controller.last_boundary_error == "no controllable set at node 7"
    assert controller._lookup.boundary(0) == before
    controller._estimator.updates += 1
    controller._refresh_boundary(plan.profile.s[100])
    assert controller.boundary_failures == 2


# ------------------------------------------------------------ progress, gains, schedule
def test_progress_is_lambda_of_eq_25_on_an_arc_that_starts_elsewhere(paper_coarse):
    from pathtrack import PolarCircle
    from pathtrack.control.estimation import CorrectionSettings

    dynamics, plan = paper_coarse
    arc = PathDynamics(dynamics.robot, PolarCircle([0.4, 0.0], 0.1, s_range=(1.0, 3.0)))
    controller = PathTrackingController(arc, plan.profile,
                                        correction=CorrectionSettings(enabled=False))
    assert [controller.progress(s) for s in (1.0, 2.5, 3.0)] == [0.0, 0.75, 1.0]


@pytest.fixture(scope="module")
def planar3():
    from tests._experiments import planned

    return planned("planar3", 100)[1:]


def test_coupled_gains_with_an_integral_act_as_matrices(planar3):
    """Coupled, not symmetric Kp, Kv, Ki (two normal components): after one period
    within the integral band, x accelerates by Kp e - Kv xd + Ki (e_1 dt)."""
    from pathtrack.control.estimation import CorrectionSettings

    dynamics, plan = planar3
    robot = dynamics.robot
    Kp, Kv = np.array([[1e4, 3e3], [0.0, 2e4]]), np.array([[200.0, 60.0], [0.0, 300.0]])
    Ki = np.array([[1e5, -4e4], [2e4, 2e5]])
    controller = PathTrackingController(dynamics, plan.profile,
                                        TrackingGains(kp=Kp, kv=Kv, ki=Ki), dt=DT,
                                        correction=CorrectionSettings(enabled=False))
    k = 40
    sd = 0.3 * np.sqrt(plan.profile.x[k])
    first = PlantState(0.0, robot.integrate(plan.joint_path.q[k], np.array([1e-4, -1e-4, 5e-5])),
                       plan.joint_path.dq[k] * sd)
    controller.reset(first)
    out = controller.compute(first)
    ps = dynamics.state(first.q, first.v, None)
    e1 = dynamics.coords.x_desired - ps.x
    assert np.max(np.abs(e1)) <= controller.integral_band
    assert out.status in (ControlStatus.OK, ControlStatus.SATURATED)
    second = PlantState(DT, robot.integrate(first.q, first.v * DT), first.v)
    out = controller.compute(second)
    assert out.status in (ControlStatus.OK, ControlStatus.SATURATED)
    ps, _, pdd = _response(dynamics, second, out.tau)
    e2 = dynamics.coords.x_desired - ps.x
    np.testing.assert_allclose(pdd[:-1], Kp @ e2 - Kv @ ps.xd + Ki @ (e1 * DT),
                               rtol=1e-7, atol=1e-6)
    assert np.linalg.norm(Ki @ (e1 * DT)) > 1e-3  # the integral term counts here


def test_the_estimate_is_solved_on_its_schedule(paper_coarse, monkeypatch):
    """Every update_every periods, twice as late (up to 8 times) once an update moved the
    estimate by less than SETTLED_CHANGE, back to update_every once one moved it by more
    than 10 SETTLED_CHANGE; the boundary looked at every boundary_every periods."""
    from pathtrack.control import path_tracking
    from pathtrack.control.estimation import CorrectionSettings

    dynamics, plan = paper_coarse
    settings = CorrectionSettings(update_every=2, boundary_every=4)
    controller = PathTrackingController(dynamics, plan.profile, joint_path=plan.joint_path,
                                        dt=DT, correction=settings)
    state = PlantState(0.0, plan.joint_path.q[0], np.zeros(2))
    controller.reset(state)
    estimator = controller._estimator
    settled = path_tracking.SETTLED_CHANGE
    # the change each update reports: settled, exactly the threshold (not settled: kept),
    # settled three times (to the cap of 8 x 2), exactly 10 x the threshold (kept), a jump
    # (back to 2 periods), settled again
    changes = iter([0.5 * settled, settled, 0.5 * settled, 0.5 * settled, 0.0,
                    10.0 * settled, 11.0 * settled, 0.0, 0.0, 0.0, 0.0])
    solved, refreshed, clock = [], [], [0]
    monkeypatch.setattr(estimator, "observe", lambda *args: None)
    monkeypatch.setattr(estimator, "update", lambda: solved.append(clock[0]) or next(changes))
    monkeypatch.setattr(controller, "_refresh_boundary", lambda s: refreshed.append(clock[0]))
    controller._learn(state)  # no period before the first: nothing to learn
    assert controller._periods == 0
    controller._previous = (state.q, state.v, np.zeros(2))
    for period in range(1, 86):
        clock[0] = period
        controller._learn(state)
    assert solved == [2, 6, 10, 18, 34, 50, 66, 68, 72, 80]
    assert refreshed == list(range(4, 86, 4))


# ------------------------------------------------------------ the null space on the limits
def _assert_closest_feasible(w, goal, task, MZ, lower, upper):
    """``w`` minimises ``|w - goal|`` subject to ``lower <= task + MZ w <= upper``: it is
    feasible and ``goal - w`` is a non-negative combination of the normals of the rows it
    is on (the KKT conditions of this convex QP; the multipliers by NNLS)."""
    import scipy.optimize

    G = np.vstack([MZ, -MZ])
    slack = np.concatenate([upper - task, task - lower]) - G @ w
    scale = np.max(np.abs(upper))
    assert np.all(slack >= -1e-9 * scale)
    active = slack <= 1e-7 * scale
    if not np.any(active):
        np.testing.assert_allclose(w, goal, rtol=0, atol=1e-9 * (1.0 + np.abs(goal).max()))
        return
    _, residual = scipy.optimize.nnls(G[active].T, goal - w)
    assert residual <= 1e-7 * (1.0 + np.linalg.norm(goal - w))


@pytest.mark.parametrize(("k", "scale", "case"), [
    (6, 1e-4, "shared"), (46, 1e-4, "shared"), (18, 3e-3, "posture"), (30, 3e-3, "posture"),
    (10, 1e-2, "posture first"), (14, 3e-3, "posture first")])
def test_the_null_space_gets_the_feasible_acceleration_closest_to_the_postures(
        redundant, k, scale, case):
    """With ``Z`` M-orthonormal, the null coordinate of a torque is ``w = Z^T (tau - b~)``.
    Given the path accelerations the controller chose, ``w`` is the one closest to the
    posture task's ``Z^T M theta_dd_0`` that keeps the torque in the box; past the posture
    band (error >= 5 mm-rad) the speed gives the posture all of it back, unless no sdd
    lets the posture have its acceleration ("posture first": the sdd closest to that)."""

    dynamics, _, plan = redundant
    robot = dynamics.robot
    controller = PathTrackingController(dynamics, plan.profile, joint_path=plan.joint_path,
                                        dt=DT)
    posture = PostureTask(robot, plan.joint_path)
    rng = np.random.default_rng(k)
    q = robot.integrate(plan.joint_path.q[k], rng.normal(scale=scale, size=robot.nv))
    v = plan.joint_path.dq[k] * 0.5 * np.sqrt(plan.profile.x[k]) + rng.normal(
        scale=1e-3, size=robot.nv)
    state = PlantState(0.0, q, v)
    controller.reset(state)
    first = []
    posture_first = controller._posture_first
    controller._posture_first = lambda *args: first.append(args) or posture_first(*args)
    out = controller.compute(state)
    assert out.status in (ControlStatus.SATURATED, ControlStatus.PROJECTED)
    assert bool(first) == (case == "posture first")
    ps = dynamics.state(q, v, None)
    Z = ps.null_basis
    MZ = ps.M @ Z
    w = Z.T @ (out.tau - ps.b_tilde)
    acc, error = posture.acceleration(q, v, ps.s, ps.sd, out.diagnostics["sdd"])
    goal = Z.T @ ps.M @ acc
    _assert_closest_feasible(w, goal, out.tau - MZ @ w, MZ, robot.tau_min, robot.tau_max)
    band = controller._posture.gains.band
    if case == "posture":
        assert error >= band
        np.testing.assert_allclose(w, goal, rtol=0, atol=1e-6 * (1.0 + np.abs(goal).max()))
    else:
        assert (error < band) == (case == "shared")
        assert np.abs(w - goal).max() > 1.0  # the speed took some of it, or the box did
    if first:
        _assert_posture_first_optimal(first[0], out)


def _assert_posture_first_optimal(args, out):
    """(sdd, w) minimise ``|w - g sdd - target|^2 + eps (sdd - sdd_c)^2`` over the box
    (``g = Z^T M q_n'``, ``target = Z^T M a``): the KKT conditions, multipliers by NNLS."""
    import scipy.optimize

    from pathtrack.control.path_tracking import POSTURE_SPEED_WEIGHT

    ps, MZ, xdd, acc, dq_n, sdd_c, lower, upper = args
    sdd = out.diagnostics["sdd"]
    w = ps.null_basis.T @ (out.tau - ps.b_tilde)
    g, target = MZ.T @ dq_n, MZ.T @ acc
    r = w - g * sdd - target
    gradient = np.concatenate([[-g @ r + POSTURE_SPEED_WEIGHT * (sdd - sdd_c)], r])
    rows = np.hstack([ps.m_s[:, None], MZ])
    fixed = ps.M_x @ xdd
    A = np.vstack([rows, -rows])
    slack = np.concatenate([upper - fixed, fixed - lower]) - A @ np.concatenate([[sdd], w])
    scale = np.max(np.abs(upper))
    assert np.all(slack >= -1e-9 * scale)
    active = slack <= 1e-7 * scale
    assert np.any(active)  # the box binds: else the posture would have had its w
    _, residual = scipy.optimize.nnls(A[active].T, -gradient)
    assert residual <= 1e-6 * (1.0 + np.linalg.norm(gradient))


# ------------------------------------------------------------ the estimated friction
COULOMB = [0.3, 0.15]  # [N m], the estimate's Coulomb levels (no viscous)


def _with_coulomb(controller, coulomb):
    estimator = controller._estimator
    phi = estimator.nominal.copy()
    phi[estimator.n_inertial: estimator.n_inertial + 2] = coulomb
    estimator.estimate = phi
    estimator._write(phi)


def _friction_pair(dynamics, plan, q, v, s):
    """The torques of two fresh controllers at ``(q, v)`` near ``s``: one whose estimate
    has the Coulomb levels above, one without (an arm at rest, a micron-per-second off
    it, has not arrived); and the controller's path state."""
    from pathtrack.control.path_tracking import Arrival

    outs = []
    for coulomb in (COULOMB, [0.0, 0.0]):
        controller = PathTrackingController(dynamics, plan.profile, dt=DT,
                                            arrival=Arrival(joint_speed=1e-7))
        state = PlantState(0.0, q, v)
        controller.reset(state)
        controller._s_hint = s  # as a run arriving there (the closed circle's sf is s0)
        _with_coulomb(controller, coulomb)
        outs.append(controller.compute(state))
    assert outs[0].diagnostics["s"] == pytest.approx(s, abs=1e-9)
    return outs, dynamics.state(q, v, s), controller


@pytest.mark.parametrize(("remaining", "factor", "offset"), [
    (None, 1.0, 0.0), (None, 1.0, 2e-4), (0.5, 0.5, 0.0), (-0.25, -0.25, 0.0),
    (-3.0, -1.0, 0.0)])
def test_the_coulomb_estimate_is_added_in_the_direction_the_arm_is_to_take(
        paper_coarse, remaining, factor, offset):
    """Within limits no command reaches, the estimated Coulomb friction is added to the
    torque of an arm at rest in the direction it is to take: forwards, ``hs = H[:, -1]``
    scaled to the creep speed, and towards the path at eq (20)'s rate
    (``Hx Kv^-1 Kp e``). Within the arrival tolerance of sf the forward part fades
    (``(sf - s) / tolerance``); past sf it turns, at most to the full creep backwards."""
    from pathtrack.dynamics.joint_path import solve_ik

    dynamics, plan = paper_coarse
    wide = PathDynamics(_wide(dynamics.robot), dynamics.coords)
    sf = dynamics.coords.s_range[1]
    s = 3.0 if remaining is None else sf - remaining * 1e-4 * sf
    q_seed = plan.joint_path.evaluate(min(s, sf), wide.robot)[0]
    q = solve_ik(wide, s, q_seed, x=np.asarray(wide.coords.x_desired) + offset)
    v = np.full(2, 1e-6)
    (with_friction, without), ps, controller = _friction_pair(wide, plan, q, v, s)
    assert with_friction.status is without.status is ControlStatus.OK
    assert with_friction.diagnostics["sdd"] == without.diagnostics["sdd"]
    hs = ps.H[:, -1]
    gains = controller.gains
    creep = controller.correction.creep_speed
    eps = controller.correction.coulomb_smoothing
    towards = ps.H[:, :-1] @ (gains.kp / gains.kv * (wide.coords.x_desired - ps.x))
    direction = hs * creep / np.max(np.abs(hs)) * factor + towards
    assert np.all(np.abs(direction) > 1e-6)  # not the measured 1e-6 rad/s
    expected = np.array(COULOMB) * np.tanh(direction / eps)
    np.testing.assert_allclose(with_friction.tau - without.tau, expected, rtol=1e-7,
                               atol=1e-12)
    assert np.max(np.abs(expected)) > 0.1 * abs(factor)  # measured 0.22 x factor N m


def test_a_projection_keeps_the_torque_within_the_box_the_friction_shifted(paper_coarse):
    """A large normal error (projected xdd) with a Coulomb estimate of a fifth of the
    limits: the reachable set is that of the box shifted by the friction, so the torque
    with the friction added stays within the limits and on one of them."""
    from pathtrack.dynamics.joint_path import solve_ik

    dynamics, plan = paper_coarse
    robot = dynamics.robot
    big = (0.2 * robot.tau_max).tolist()
    s = 3.0
    q_seed = plan.joint_path.evaluate(s, robot)[0]
    q = solve_ik(dynamics, s, q_seed, x=np.asarray(dynamics.coords.x_desired) + 0.01)
    v = plan.joint_path.evaluate(s, robot)[1] * np.sqrt(plan.profile.x[150])
    controller = PathTrackingController(dynamics, plan.profile, dt=DT)
    state = PlantState(0.0, q, v)
    controller.reset(state)
    _with_coulomb(controller, big)
    out = controller.compute(state)
    assert out.status is ControlStatus.PROJECTED
    assert out.diagnostics["qp_time"] == controller.projector.last_solve_time > 0.0
    assert np.all(out.tau <= robot.tau_max) and np.all(out.tau >= robot.tau_min)
    assert np.max(np.maximum(out.tau / robot.tau_max, out.tau / robot.tau_min)) == \
        pytest.approx(1.0, abs=1e-9)


def test_the_last_segments_boundary_has_no_interior_margin(refreshing):
    controller, plan, calls = refreshing
    last = plan.profile.n_segments - 1
    controller._refresh_boundary(0.5 * (plan.profile.s[last] + plan.profile.s[last + 1]))
    assert calls == [last] and controller.boundary_recomputes == 1
    np.testing.assert_allclose(controller._lookup.boundary(last),
                               _expected_boundary(controller, plan, last, 0.04),
                               rtol=1e-12, atol=1e-12)


def test_a_profile_without_its_velocity_curve_bounds_the_recomputed_one_by_the_plans(
        paper_coarse):
    """An older profile (``has_x_max`` but no ``x_max``): the boundary is recomputed
    without the velocity limits, then held below the plan's own curves."""
    dynamics, plan = paper_coarse
    metadata = {k: v for k, v in plan.profile.metadata.items() if k != "x_max"}
    older = dataclasses.replace(plan, profile=dataclasses.replace(plan.profile,
                                                                  metadata=metadata))
    controller, _, _ = _refreshing((dynamics, older), [0.1, 0.05])
    controller._estimator.estimate[:controller._estimator.n_inertial] /= 1.3 ** 2  # lighter
    controller._estimator._write(controller._estimator.estimate)
    controller._refresh_boundary(plan.profile.s[100])
    assert controller.boundary_recomputes == 1
    profile = plan.profile
    free = _expected_boundary(controller, older, 100, 0.04, x_max=False)
    plans = np.minimum(profile.x_ctrl, profile.x_mvc)[100:]
    got = np.asarray(controller._lookup.boundary(100))
    np.testing.assert_allclose(got, np.minimum(free, plans), rtol=1e-9, atol=1e-9)
    assert np.any(free > plans * 1.01)  # the bound by the plan's curves is what holds


def test_reached_end_within_the_coming_period_or_a_millionth_of_the_path():
    from pathtrack.control.path_tracking import reached_end

    assert reached_end(2.5, 0.5, (1.0, 3.0), 1.0)  # sf - s = sd dt exactly
    assert not reached_end(2.5, 0.499, (1.0, 3.0), 1.0)
    # at rest: within 1e-6 of the length (2) of sf
    assert reached_end(3.0 - 1.9e-6, 0.0, (1.0, 3.0), 1e-3)
    assert not reached_end(3.0 - 2.1e-6, 0.0, (1.0, 3.0), 1e-3)

