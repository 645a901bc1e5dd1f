"""More of the proposed controller's details, each against a hand computation: the checks
of its arguments, the start of a run, arrival, the end of the nominal's acceleration, the
guards of eq (23) and the stall guard, the friction's creep, the torque check, a redundant
arm's sdd interval and null-space torque, and the controllable boundary's refresh."""

from __future__ import annotations

import dataclasses
import functools
import math
import types

import numpy as np
import pytest

from pathtrack import PolarCircle
from pathtrack.control.base import ControlStatus, PlantState
from pathtrack.control.estimation import CorrectionSettings
from pathtrack.control.gains import TrackingGains
from pathtrack.control.null_space import PostureGains
from pathtrack.control.path_tracking import (
    STALL_GAIN,
    Arrival,
    PathTrackingController,
    SpeedLaw,
    final_braking_start,
    sdd_command,
)
from pathtrack.dynamics import PathDynamics, solve_ik
from pathtrack.exceptions import KinematicsError, ModelError, ShapeError, SimulationDiverged
from tests._experiments import planned
from tests.unit.control.test_mutants_path_tracking import _refresher

DT = 1e-3
OFF = CorrectionSettings(enabled=False)


def _on_path(dynamics, plan, k, speed=1.0):
    """The plant state on the plan's node ``k`` at ``speed`` times the nominal's sd."""
    return PlantState(0.0, plan.joint_path.q[k],
                      plan.joint_path.dq[k] * speed * math.sqrt(plan.profile.x[k]))


# ------------------------------------------------------------ arguments
@pytest.mark.parametrize("name", ["kp", "kv", "ki"])
def test_a_gain_of_the_wrong_shape_is_named_in_the_error(paper_coarse, name):
    dynamics, plan = paper_coarse  # one normal component: (1,) or (1, 1)
    gains = TrackingGains(**{name: [1.0, 2.0, 3.0]})
    with pytest.raises(ShapeError, match=rf"^gain {name} must be a scalar, \(1,\) or \(1, 1\)"):
        PathTrackingController(dynamics, plan.profile, gains, correction=OFF)


def test_a_redundant_arm_without_its_joint_path_is_told_what_to_pass():
    _, dynamics, plan = planned("panda", 100)
    with pytest.raises(ModelError, match=r"redundant on this path \(nv - m = 1\).* needs the "
                                         r"plan's joint path; pass joint_path=plan\.joint_path$"):
        PathTrackingController(dynamics, plan.profile)


def test_the_estimator_gets_the_settings_and_a_redundant_arm_semidefinite_inertias(
        paper_coarse):
    # a redundant arm's data leave some inertial directions unexcited: its estimate is
    # written into the model as the nearest physical (semidefinite) pseudo-inertias
    settings = CorrectionSettings(update_every=7)
    dynamics, plan = paper_coarse
    square = PathTrackingController(dynamics, plan.profile, correction=settings)
    assert square._estimator.settings is settings
    assert square._estimator._semidefinite is False  # redundancy 0
    _, panda, panda_plan = planned("panda", 100)
    redundant = PathTrackingController(panda, panda_plan.profile, correction=settings,
                                       joint_path=panda_plan.joint_path)
    assert redundant._estimator.settings is settings
    assert redundant._estimator._semidefinite is True  # redundancy 1


def test_the_estimated_model_keeps_the_singularity_guard_of_the_given_dynamics(paper_coarse):
    dynamics, plan = paper_coarse
    strict = PathDynamics(dynamics.robot, dynamics.coords, cond_max=1.5)
    state = _on_path(dynamics, plan, 100)
    with pytest.raises(KinematicsError):
        strict.state(state.q, state.v, None)  # J is worse conditioned than 1.5 there
    controller = PathTrackingController(strict, plan.profile, dt=DT)  # correction on
    controller.reset(state)
    with pytest.raises(KinematicsError):
        controller.compute(state)


def test_the_posture_task_gets_the_given_gains():
    _, dynamics, plan = planned("panda", 100)
    gains = PostureGains(kp=400.0, kv=40.0, band=0.02)
    controller = PathTrackingController(dynamics, plan.profile, joint_path=plan.joint_path,
                                        posture=gains, correction=OFF)
    assert controller._posture.gains is gains
    assert controller.speed_law is SpeedLaw.CONTROLLABLE


def test_a_fresh_controller_reports_no_boundary_failure(paper_coarse):
    dynamics, plan = paper_coarse
    controller = PathTrackingController(dynamics, plan.profile, joint_path=plan.joint_path)
    assert controller.last_boundary_error == ""
    assert controller.boundary_failures == controller.boundary_recomputes == 0
    controller.last_boundary_error = "no controllable set at node 7"
    controller.reset(_on_path(dynamics, plan, 0, 0.0))
    assert controller.last_boundary_error == ""


# ------------------------------------------------------------ the start of a run
def test_a_first_step_without_reset_has_no_integral_and_locates_the_arm(paper_coarse):
    """compute before any reset: s found on the whole range, the integral of eq (20) zero
    (a stale or non-zero start value adds Ki times it to xdd_c)."""
    dynamics, plan = paper_coarse
    robot = dynamics.robot
    gains = TrackingGains()
    controller = PathTrackingController(dynamics, plan.profile, gains, dt=DT, correction=OFF)
    k = 120
    q = robot.integrate(plan.joint_path.q[k], np.array([1e-4, -1e-4]))
    state = PlantState(0.0, q, plan.joint_path.dq[k] * 0.5 * math.sqrt(plan.profile.x[k]))
    out = controller.compute(state)
    assert out.status in (ControlStatus.OK, ControlStatus.SATURATED)
    ps = dynamics.state(state.q, state.v, None)
    assert out.diagnostics["s"] == pytest.approx(ps.s, abs=1e-12)
    pdd = ps.J @ robot.forward_dynamics(state.q, state.v, out.tau) + ps.Jdot_v
    xdd_c = gains.kp * (dynamics.coords.x_desired - ps.x) - gains.kv * ps.xd
    np.testing.assert_allclose(pdd[:-1], xdd_c, rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize("robot_name", ["planar2", "planar3"])
def test_a_run_locates_its_start_on_the_branch_nearest_s0(robot_name):
    """A closed circle over ``s`` in [4, 4 + 2 pi]: an arm 0.01 rad short of the start is
    at s = 3.99 (the hint s0), not 3.99 + 2 pi (no hint: the first branch in the range)
    nor 3.99 - 2 pi (a hint of 0, the other coordinates' size)."""
    from pathtrack.paths import HeadingCoordinates
    from pathtrack.robot import load_robot

    _, paper, plan = planned("paper", 300)
    circle = PolarCircle([0.4, 0.0], 0.1, s_range=(4.0, 4.0 + 2.0 * math.pi))
    if robot_name == "planar2":
        dynamics, seed = PathDynamics(paper.robot, circle), np.array([-0.5, 1.2])
    else:  # p = [r, heading, s]: p[1] is not s
        dynamics = PathDynamics(load_robot("planar3"), HeadingCoordinates(circle, 0.0))
        seed = np.array([-0.6, 1.2, -0.6])
    q = solve_ik(dynamics, 3.99, solve_ik(dynamics, 3.99, seed, damped=True))
    state = PlantState(0.0, q, np.zeros_like(q))
    controller = PathTrackingController(dynamics, plan.profile, dt=DT, correction=OFF)
    controller.reset(state)
    out = controller.compute(state)
    assert out.diagnostics["s"] == pytest.approx(3.99, abs=1e-9)


# ------------------------------------------------------------ arrival
def test_arrival_holds_on_each_of_its_three_bounds(paper_coarse):
    """At rest on the end: ``|x - x_d| = path_error``, ``|sf - s| = s_tolerance L`` and
    ``max |v| = joint_speed`` each still count as arrived (the bounds are inclusive); an
    arc of length 4 and a tolerance of 2^-10 make the second bound exact in floats."""
    dynamics, plan = paper_coarse
    arc = PathDynamics(dynamics.robot, PolarCircle([0.4, 0.0], 0.1, s_range=(0.0, 4.0)))
    arrival = Arrival(s_tolerance=2.0**-10, joint_speed=1e-2, path_error=1e-3)
    controller = PathTrackingController(arc, plan.profile, arrival=arrival, correction=OFF)
    sf, tol = 4.0, 2.0**-8
    assert controller._s_tol == tol
    rest = np.zeros(2)
    assert controller._arrived(sf, 0.0, [1e-3], rest)
    assert not controller._arrived(sf, 0.0, [1.001e-3], rest)
    assert controller._arrived(sf - tol, 0.0, [0.0], rest)
    assert not controller._arrived(sf - 1.01 * tol, 0.0, [0.0], rest)
    assert controller._arrived(sf, 0.0, [0.0], np.array([1e-2, -1e-3]))
    assert not controller._arrived(sf, 0.0, [0.0], np.array([1e-3, -1.001e-2]))


def test_the_arrival_tolerance_is_a_fraction_of_the_length_of_an_arc_that_starts_elsewhere(
        paper_coarse):
    dynamics, plan = paper_coarse
    arc = PathDynamics(dynamics.robot, PolarCircle([0.4, 0.0], 0.1, s_range=(1.0, 3.0)))
    controller = PathTrackingController(arc, plan.profile, correction=OFF)  # x_end = 0
    rest = np.zeros(2)
    assert controller._s_tol == pytest.approx(2e-4, rel=1e-12)  # 1e-4 of the length 2
    assert controller._arrived(3.0 - 1.9e-4, 0.0, [0.0], rest)
    assert not controller._arrived(3.0 - 2.1e-4, 0.0, [0.0], rest)


# ------------------------------------------------------------ the end of the acceleration
def test_final_braking_starts_after_the_last_accelerating_segment():
    s = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    # accelerating, coasting (u = 0 is not accelerating), barely accelerating, braking
    profile = types.SimpleNamespace(s=np.array(s), u=np.array([2.0, 0.0, 0.5, 0.0, -1.0]))
    assert final_braking_start(profile) == 3.0  # the end of segment 2
    profile = types.SimpleNamespace(s=np.array(s), u=np.array([2.0, 3.0, 0.0, -1.0, -1.0]))
    assert final_braking_start(profile) == 2.0
    # never accelerating: the braking is the whole path
    profile = types.SimpleNamespace(s=np.array(s) + 1.0, u=np.array([0.0, -1.0, -1.0, 0.0,
                                                                     -2.0]))
    assert final_braking_start(profile) == 1.0


# ------------------------------------------------------------ eq (23) and its guards
def _speed_controller(paper_coarse, law=SpeedLaw.CONTROLLABLE):
    dynamics, plan = paper_coarse
    controller = PathTrackingController(dynamics, plan.profile, dt=DT, speed_law=law,
                                        correction=OFF)
    return controller, controller._lookup, final_braking_start(plan.profile)


@pytest.mark.parametrize("k", [20, 40])
def test_the_controllable_law_caps_eq_23_by_the_boundary_one_period_ahead(paper_coarse, k):
    """On the boundary (the nominal rides it at nodes 20 and 40), 0.1 % below it: eq (23)
    would lift sd above 0.999 of the boundary at ``s + sd dt + sdd dt^2 / 2`` one period
    later; the controllable law takes the sdd that lands on it, the paper's law eq (23)."""
    paper, lookup, s_brake = _speed_controller(paper_coarse, SpeedLaw.PAPER)
    capped, _, _ = _speed_controller(paper_coarse)
    profile = paper_coarse[1].profile
    s = 0.5 * (profile.s[k] + profile.s[k + 1])
    sd = 0.999 * lookup.sd_controllable(s)
    sdd_c = sdd_command(lookup, s, sd, 20.0, s_brake)
    cap = (0.999 * lookup.sd_controllable(s + sd * DT + 0.5 * sdd_c * DT * DT) - sd) / DT
    assert cap < sdd_c - 3.0  # measured 4.1 and 4.0 below
    assert capped._sdd(s, sd, -1e9, 1e9) == pytest.approx(cap, rel=1e-12)
    assert paper._sdd(s, sd, -1e9, 1e9) == pytest.approx(sdd_c, rel=1e-12)
    # within [lo, hi] the clip
    assert capped._sdd(s, sd, cap + 1.0, cap + 2.0) == cap + 1.0
    assert paper._sdd(s, sd, sdd_c - 2.0, sdd_c - 1.0) == sdd_c - 1.0


def test_no_command_turns_a_forward_arm_back_within_one_period(paper_coarse):
    """Eq (23) near the end can ask for more deceleration than stops the arm in a
    period: sdd is held to ``-sd / dt``. An arm at rest past sf keeps its command back."""
    controller, lookup, s_brake = _speed_controller(paper_coarse, SpeedLaw.PAPER)
    sf = lookup.sf
    for s, sd in ((sf - 1e-6, 0.01), (sf + 1e-4, 1e-4)):
        sdd_c = sdd_command(lookup, s, sd, 20.0, s_brake)
        assert sdd_c * DT < -sd  # measured -0.050 and -3.6e-4 (sd 0.01 and 1e-4)
        assert controller._sdd(s, sd, -1e9, 1e9) == -sd / DT
    s = sf + 1e-3
    back = sdd_command(lookup, s, 0.0, 20.0, s_brake)
    assert back < -3.0  # measured -3.57
    assert controller._sdd(s, 0.0, -1e9, 1e9) == back


def test_eq_23_at_sf_and_at_the_start_of_the_final_braking(paper_coarse):
    """Exactly at sf the nominal's own deceleration holds (the mirror starts beyond it);
    exactly at s_brake the braking feedforward ``(sd_end^2 - sd^2) / (2 (sf - s))`` does;
    past sf a forward arm gets the mirrored braking without feedforward."""
    _, lookup, s_brake = _speed_controller(paper_coarse)
    ks, sf = 20.0, lookup.sf
    sd_n, sdd_n = lookup.sd_and_sdd(sf)
    assert sd_n == 0.0 and sdd_n < -80.0  # measured -89.3
    assert sdd_command(lookup, sf, 0.5, ks, s_brake) == pytest.approx(sdd_n - ks * 0.25,
                                                                      rel=1e-12)
    sd = 2.0
    sd_n, sdd_n = lookup.sd_and_sdd(s_brake)
    braking = (lookup.x_end - sd * sd) / (2.0 * (sf - s_brake))
    assert abs(braking - sdd_n) > 50.0  # measured 92
    assert sdd_command(lookup, s_brake, sd, ks, s_brake) == pytest.approx(
        braking + ks * (sd_n**2 - sd * sd), rel=1e-12)
    s = sf + 1e-3
    sd_m = lookup.sd(2.0 * sf - s)
    assert sd_m > 0.1  # measured 0.42
    assert sdd_command(lookup, s, 0.3, ks, s_brake) == pytest.approx(
        ks * (-sd_m * sd_m - 0.09), rel=1e-12)


# ------------------------------------------------------------ the stall guard
def test_the_stall_guard_integrates_the_shortfall_of_a_slow_arm(paper_coarse):
    """Slower than half the nominal, the acceleration realised over the last period short
    of the command by ``d`` adds ``STALL_GAIN d`` to the offset, which eq (23) gets."""
    controller, lookup, s_brake = _speed_controller(paper_coarse, SpeedLaw.PAPER)
    profile = paper_coarse[1].profile
    s = 0.5 * (profile.s[40] + profile.s[41])
    assert lookup.sd(s) > 9.0  # measured 10.0: sd = 1 is slower than half
    controller._last_sdd, controller._last_sd = 50.0, 0.998
    sdd = controller._sdd(s, 1.0, -1e9, 1e9)  # realised (1 - 0.998) / dt = 2: short by 48
    bias = STALL_GAIN * 48.0
    assert controller._sdd_bias == pytest.approx(bias, rel=1e-9)
    assert sdd == pytest.approx(sdd_command(lookup, s, 1.0, 20.0, s_brake) + bias, rel=1e-12)
    controller._last_sdd, controller._last_sd = 2.5, 0.998  # short by 0.5
    controller._stall_bias(s, 1.0)
    assert controller._sdd_bias == pytest.approx(bias + STALL_GAIN * 0.5, rel=1e-9)


def test_the_stall_guard_is_off_at_sf_and_where_the_nominal_is_at_rest(paper_coarse):
    controller, lookup, _ = _speed_controller(paper_coarse, SpeedLaw.PAPER)
    controller._last_sdd, controller._last_sd = 5.0, 0.0
    # at s0 the nominal is at rest: an arm at rest there is not slower than half of it
    assert lookup.sd(0.0) == 0.0
    assert controller._stall_bias(0.0, 0.0) == 0.0
    controller._sdd_bias = 1.0
    assert controller._stall_bias(lookup.sf, 0.0) == 0.0  # exactly at sf: none
    assert controller._sdd_bias == 0.0


# ------------------------------------------------------------ the estimated friction
def _wide(robot):
    """The same arm with torque limits no command reaches."""
    from pathtrack.robot import RobotModel

    return RobotModel.from_pinocchio(robot.model, name=robot.name, tool_frame=robot.tool_frame,
                                     torque_limits=[1e6] * robot.nv, friction=robot.friction)


@pytest.mark.parametrize(("name", "remaining", "factor"), [
    ("paper", 1.5, 1.0), ("paper", -1.5, -1.0), ("planar3", None, 1.0)])
def test_the_coulomb_creep_is_full_beyond_the_tolerance_and_along_the_paths_tangent(
        name, remaining, factor):
    """An arm at rest on the path, a Coulomb estimate of 0.3 N m per joint: the torque
    gains ``f_c tanh(direction / eps)`` with ``direction`` the joint tangent
    ``H[:, -1]`` scaled to the creep speed, in full more than a tolerance short of sf,
    reversed in full more than a tolerance past it. planar3's ``H`` has three columns:
    the tangent is the last, not the second."""
    _, dynamics, plan = planned(name, 300 if name == "paper" else 100)
    wide = PathDynamics(_wide(dynamics.robot), dynamics.coords)
    s0, sf = dynamics.coords.s_range
    s = 0.5 * (s0 + sf) if remaining is None else sf - remaining * 1e-4 * (sf - s0)
    q = solve_ik(wide, s, plan.joint_path.evaluate(min(s, sf), wide.robot)[0])
    nv = wide.robot.nv
    state = PlantState(0.0, q, np.full(nv, 1e-6))
    taus = []
    for coulomb in (0.3, 0.0):
        controller = PathTrackingController(wide, plan.profile, dt=DT,
                                            arrival=Arrival(joint_speed=1e-7))
        controller.reset(state)
        controller._s_hint = s
        estimator = controller._estimator
        phi = estimator.nominal.copy()
        phi[estimator.n_inertial: estimator.n_inertial + nv] = coulomb
        estimator.estimate = phi
        estimator._write(phi)
        out = controller.compute(state)
        assert out.status is ControlStatus.OK
        assert out.diagnostics["s"] == pytest.approx(s, abs=1e-9)
        taus.append(out.tau)
    ps = wide.state(q, state.v, s)
    hs = ps.H[:, -1]
    settings = controller.correction
    towards = ps.H[:, :-1] @ np.linalg.solve(controller._Kv, controller._Kp @ (
        np.asarray(wide.coords.x_desired) - ps.x))
    direction = hs * settings.creep_speed / np.max(np.abs(hs)) * factor + towards
    expected = 0.3 * np.tanh(direction / settings.coulomb_smoothing)
    np.testing.assert_allclose(taus[0] - taus[1], expected, rtol=1e-7, atol=1e-12)
    assert np.max(np.abs(expected)) > 0.2  # measured 0.289 N m


# ------------------------------------------------------------ the torque check
def test_a_wrong_sdd_interval_is_reported_with_the_torque_it_gives(paper_coarse, monkeypatch):
    """The message names the torque ``M~x xdd + m~s sdd + b~`` of the wrong sdd and what
    is wrong, so the numbers can be checked by hand."""
    import re

    dynamics, plan = paper_coarse
    monkeypatch.setattr("pathtrack.control.path_tracking.interval_from_torques",
                        lambda *args: (1e3, 1e3))
    gains = TrackingGains(ki=0.0)
    controller = PathTrackingController(dynamics, plan.profile, gains, dt=DT, correction=OFF)
    state = _on_path(dynamics, plan, 100)
    controller.reset(state)
    with pytest.raises(SimulationDiverged, match="the projection or the sdd interval is "
                                                 "wrong$") as info:
        controller.compute(state)
    ps = dynamics.state(state.q, state.v, None)
    xdd = gains.kp * (np.asarray(dynamics.coords.x_desired) - ps.x) - gains.kv * ps.xd
    expected = ps.M_tilde[:, :-1] @ xdd + ps.M_tilde[:, -1] * 1e3 + ps.b_tilde
    printed = re.search(r"controller torque \[([^\]]*)\]", str(info.value)).group(1)
    np.testing.assert_allclose([float(t) for t in printed.split()], expected, rtol=1e-6)
    assert np.max(np.abs(ps.b_tilde)) > 0.05 * np.max(np.abs(expected))  # measured 1.8 of 17


def test_a_nan_torque_on_the_first_joint_is_an_error_not_a_command(paper_coarse, monkeypatch):
    """A NaN on joint 1 and a finite torque within the limits on joint 2: the largest
    excess is NaN (it sticks), and the step raises."""
    dynamics, plan = paper_coarse
    controller = PathTrackingController(dynamics, plan.profile, dt=DT, correction=OFF)
    state = _on_path(dynamics, plan, 100, 0.5)
    controller.reset(state)
    exact = controller._model.state

    def poisoned(q, v, hint):
        ps = exact(q, v, hint)
        return ps._replace(b_tilde=np.array([math.nan, ps.b_tilde[1]]))

    # without correction the controller's model is the fixture's own PathDynamics:
    # monkeypatch, so that later tests get the real state back
    monkeypatch.setattr(controller._model, "state", poisoned)
    with pytest.raises(SimulationDiverged, match=r"leaves the limits by nan"):
        controller.compute(state)


# ------------------------------------------------------------ a redundant arm
@functools.cache
def _ur5_locked():
    """ur5 with its last joint locked on the position circle: two null directions;
    ``(dynamics, plan)``, planned on 60 segments once."""
    from pathtrack.experiment import load_experiment
    from pathtrack.planning.planner import MinTimePlanner
    from pathtrack.robot import load_robot

    experiment = load_experiment("ur5_position")
    robot = load_robot("ur5", locked_joints={"wrist_3_joint": 0.0},
                       tool_frame=experiment.robot.tool_frame)
    dynamics = PathDynamics(robot, experiment.coords)
    assert dynamics.redundancy == 2
    plan = MinTimePlanner(dynamics, dataclasses.replace(experiment.planner, grid_points=60)
                          ).plan(experiment.q_start[:5])
    return dynamics, plan


def _redundant_state(name, k, scale, speed, *, coulomb=False):
    """A fresh controller (correction on only with a Coulomb estimate of a fifth of the
    limits) and its plant state near node ``k`` of a 100-segment plan: panda on a pose
    circle (one null direction), ur5 on a position circle (three)."""
    dynamics, plan = _ur5_locked() if name == "ur5_locked" else planned(name, 100)[1:]
    robot = dynamics.robot
    controller = PathTrackingController(dynamics, plan.profile, joint_path=plan.joint_path,
                                        dt=DT, correction=None if coulomb else OFF)
    rng = np.random.default_rng(k)
    q = robot.integrate(plan.joint_path.q[k], rng.normal(scale=scale, size=robot.nv))
    v = plan.joint_path.dq[k] * speed * np.sqrt(plan.profile.x[k]) + rng.normal(
        scale=1e-3, size=robot.nv)
    state = PlantState(0.0, q, v)
    controller.reset(state)
    if coulomb:
        estimator = controller._estimator
        phi = estimator.nominal.copy()
        phi[estimator.n_inertial: estimator.n_inertial + robot.nv] = 0.2 * robot.tau_max
        estimator.estimate = phi
        estimator._write(phi)
    return controller, state


def _on_the_box(controller, out):
    robot = controller.dynamics.robot
    assert np.all(out.tau <= robot.tau_max) and np.all(out.tau >= robot.tau_min)
    ratio = np.max(np.maximum(out.tau / robot.tau_max, out.tau / robot.tau_min))
    assert ratio == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize(("name", "k", "scale", "speed", "coulomb"), [
    ("ur5_position", 6, 1e-4, 1.0, False),  # the posture's w below a joint's lower limit
    ("panda", 10, 1e-2, 0.5, False),  # no sdd keeps the posture's w: posture first
    ("panda", 2, 1e-4, 0.5, True),  # the box shifted by the friction, one null direction
    ("ur5_position", 26, 1e-4, 0.5, True),  # and three
])
def test_a_redundant_arms_torque_is_on_the_box_it_was_given(name, k, scale, speed, coulomb):
    """The plan uses the whole box: the torque saturates a joint and stays within every
    limit, where the posture's null-space acceleration must be cut back (a QP for three
    directions), where it goes first, and where the estimated friction shifts the box."""
    controller, state = _redundant_state(name, k, scale, speed, coulomb=coulomb)
    out = controller.compute(state)
    assert out.status in (ControlStatus.SATURATED, ControlStatus.PROJECTED)
    _on_the_box(controller, out)


def test_a_failing_null_space_qp_falls_back_to_a_torque_within_the_box():
    from pathtrack.exceptions import SolverError

    controller, state = _redundant_state("ur5_position", 6, 1e-4, 1.0)
    calls = []

    def failing(goal, rows):
        calls.append(goal)
        raise SolverError("simulated solver failure")

    controller.projector.project = failing
    out = controller.compute(state)
    assert len(calls) == 1 and calls[0].shape == (3,)  # the null space's w, not xdd
    assert out.status is ControlStatus.SATURATED
    _on_the_box(controller, out)


@pytest.mark.parametrize(("name", "k", "scale", "speed"), [
    ("ur5_position", 50, 1e-4, 0.5), ("ur5_position", 46, 1e-4, 0.5),
    ("ur5_locked", 26, 1e-4, 0.5), ("panda", 2, 1e-4, 0.5)])
def test_a_redundant_arms_sdd_interval_is_the_whole_zonotopes(name, k, scale, speed):
    """eq (22) on a redundant arm: the sdd interval is the one the zonotope of the whole
    box leaves at xdd_c, with all null directions in the budget (three, two, and one
    direction, where the rows come by pairs of joints)."""
    from pathtrack.control.projection import interval_from_torques, zonotope_rows

    controller, state = _redundant_state(name, k, scale, speed)
    intervals = []
    sdd = controller._sdd
    controller._sdd = lambda s, sd, lo, hi: intervals.append((lo, hi)) or sdd(s, sd, lo, hi)
    out = controller.compute(state)
    assert out.status is ControlStatus.SATURATED
    dynamics = controller.dynamics
    ps = dynamics.state(state.q, state.v, None)
    gains = controller.gains
    xdd = gains.kp * (np.asarray(dynamics.coords.x_desired) - ps.x) - gains.kv * ps.xd
    G, lower, upper = zonotope_rows(ps.J_Minv, ps.tau_lower, ps.tau_upper,
                                    ps.M @ ps.null_basis)
    lo, hi = interval_from_torques((G[:, :-1] @ xdd).tolist(), G[:, -1].tolist(),
                                   lower.tolist(), upper.tolist())
    assert hi - lo > 400.0  # measured 526 to 3.4e3
    np.testing.assert_allclose(intervals, [(lo, hi)], rtol=1e-9, atol=1e-9 * (hi - lo))


def test_the_speed_gives_the_posture_back_its_share_of_the_interval():
    """Given the interval that keeps the posture's w: an sdd outside it is moved toward
    it by ``null_error / band`` of the way, all of it at the band; inside it stays."""
    controller, _ = _redundant_state("panda", 2, 1e-4, 0.5)
    band = controller._posture.gains.band

    def share(keeping, sdd, error):
        return controller._share_with_posture(keeping, None, None, None, None, None, sdd,
                                              None, None, error)

    assert share((1.0, 2.0), 0.0, 0.25 * band) == pytest.approx(0.25, rel=1e-12)
    assert share((1.0, 2.0), 3.0, 0.25 * band) == pytest.approx(2.75, rel=1e-12)
    assert share((1.0, 2.0), 1.5, 0.25 * band) == 1.5
    assert share((1.0, 2.0), 0.0, 2.0 * band) == 1.0
    assert share((1.0, 2.0), 3.0, band) == 2.0


# ------------------------------------------------------------ the boundary refresh
def _expected(controller, plan, start, *, margin=True):
    """The boundary from node ``start`` rebuilt from the planner's parts: the estimate's
    rows, friction linearised about the lookup's current boundary, the interior margin
    (``margin``), a reserve, the plan's velocity limits and end speed."""
    from pathtrack.planning.parametric import ParametricTorqueRows
    from pathtrack.planning.planner import interior_margin
    from pathtrack.planning.topp import controllable_boundary

    estimator, robot, profile = controller._estimator, controller.dynamics.robot, plan.profile
    rows = ParametricTorqueRows(robot, plan.joint_path)
    x_ref = np.asarray(controller._lookup.boundary(start))
    n = estimator.n_inertial
    a, b, c = rows.coefficients(estimator.estimate[:n], start=start,
                                coulomb=estimator.estimate[n:n + 2],
                                viscous=estimator.estimate[n + 2:], sd_ref=np.sqrt(x_ref))
    bulge = interior_margin(profile.s[start:], a, b, c, profile.u[start:],
                            profile.x[start:]) if margin else 0.0
    settings = controller.correction
    limit = np.maximum(np.abs(robot.tau_min), np.abs(robot.tau_max))
    share = max(settings.torque_reserve, settings.noise_reserve * 0.02)
    inequalities = rows.inequalities(a, b, c, robot.tau_min, robot.tau_max,
                                     bulge + share * limit)
    x_max = profile.metadata.get("x_max")
    x_ctrl, x_mvc = controllable_boundary(
        profile.s[start:], inequalities,
        x_max=None if x_max is None else np.asarray(x_max)[start:],
        sd_end=math.sqrt(profile.x[-1]))
    return np.minimum(x_ctrl, x_mvc)


def test_the_friction_is_linearised_about_the_boundarys_speed_also_below_1(paper_coarse):
    """The lookup's boundary held at 1e-4 of the plan's (sd below 1 rad/s everywhere):
    the viscous friction of the rows is taken at that speed, not at 1 rad/s."""
    dynamics, plan = paper_coarse
    controller = _refresher(dynamics, plan)
    profile = plan.profile
    controller._lookup.replace_boundary(0, (1e-4 * profile.x_ctrl).tolist(),
                                        (1e-4 * profile.x_mvc).tolist())
    assert max(controller._lookup.boundary(100)) < 0.05  # measured 0.024
    expected = _expected(controller, plan, 100)
    controller._refresh_boundary(profile.s[100])
    assert controller.boundary_recomputes == 1
    np.testing.assert_allclose(controller._lookup.boundary(100), expected, rtol=1e-12,
                               atol=1e-12)


def test_two_segments_from_the_end_the_boundary_keeps_its_interior_margin(paper_coarse):
    dynamics, plan = paper_coarse
    controller = _refresher(dynamics, plan)
    start = plan.profile.n_segments - 2
    with_margin = _expected(controller, plan, start)
    without = _expected(controller, plan, start, margin=False)
    assert np.max(np.abs(with_margin - without)) > 0.1  # measured 0.42
    controller._refresh_boundary(plan.profile.s[start])
    assert controller.boundary_recomputes == 1
    np.testing.assert_allclose(controller._lookup.boundary(start), with_margin, rtol=1e-12,
                               atol=1e-12)


def test_the_first_recompute_waits_for_a_sample(paper_coarse):
    dynamics, plan = paper_coarse
    for samples, recomputes in ((0, 0), (1, 1)):
        controller = _refresher(dynamics, plan)
        controller._estimator._samples = samples
        controller._refresh_boundary(plan.profile.s[100])
        assert controller.boundary_recomputes == recomputes


def test_the_recomputed_boundary_keeps_the_plans_velocity_limits(paper_coarse):
    """A plan whose velocity curve ``x_max`` is half its boundary: the boundary
    recomputed on a lighter estimate (which alone would be higher) stays under it."""
    dynamics, plan = paper_coarse
    profile = plan.profile
    x_max = 0.5 * np.minimum(profile.x_ctrl, profile.x_mvc)
    limited = dataclasses.replace(plan, profile=dataclasses.replace(
        profile, metadata={**profile.metadata, "x_max": x_max.tolist()}))
    controller = _refresher(dynamics, limited)
    estimator = controller._estimator
    estimator.estimate[:estimator.n_inertial] /= 1.3 ** 2  # lighter than the model
    estimator._write(estimator.estimate)
    expected = _expected(controller, limited, 100)
    controller._refresh_boundary(profile.s[100])
    got = np.asarray(controller._lookup.boundary(100))
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    assert np.all(got <= x_max[100:] * (1 + 1e-12))
    assert np.mean(got[:-1] / x_max[100:-1]) > 0.99  # on it: measured 1.0 (min 1.0)


def test_the_recomputed_boundary_ends_at_the_plans_end_speed(paper_coarse):
    from pathtrack.planning.planner import MinTimePlanner, PlannerSettings

    dynamics, _ = paper_coarse
    moving = MinTimePlanner(dynamics, PlannerSettings(grid_points=100)).plan(
        np.array([-0.5, 1.2]), sd_end=2.0)
    assert moving.profile.x[-1] == pytest.approx(4.0, rel=1e-12)
    controller = _refresher(dynamics, moving)
    expected = _expected(controller, moving, 60)
    assert expected[-1] == pytest.approx(4.0, rel=1e-9)
    controller._refresh_boundary(moving.profile.s[60])
    assert controller.boundary_recomputes == 1
    np.testing.assert_allclose(controller._lookup.boundary(60), expected, rtol=1e-12,
                               atol=1e-12)


@pytest.mark.parametrize(("row", "node", "size", "recomputed"), [
    ("a", 5, 0.5, False), ("a", 5, 2.0, True), ("b", 149, 0.5, False), ("b", 107, 2.0, True),
    ("c", 5, 0.5, False), ("c", 5, 2.0, True)])
def test_the_rows_change_is_measured_along_the_nominal_motion(paper_coarse, row, node, size,
                                                              recomputed):
    """After a recompute from node 100, a look from node 150 whose torque rows
    ``a sdd + b sd^2 + c`` moved at one node by ``size`` boundary tolerances of joint 1's
    limit along the nominal (``|da| |u|``, ``|db| x``, ``|dc|``, ``u`` and ``x`` of that
    node: there ``|u| = 23.4`` (node 5), ``x`` 0.046 (149) and 1.59 (107) times the start's)
    recomputes the boundary if ``size > 1``."""
    dynamics, plan = paper_coarse
    controller = _refresher(dynamics, plan, viscous=(0.0, 0.0))  # rows free of sd_ref
    controller._refresh_boundary(plan.profile.s[100])
    assert controller.boundary_recomputes == 1
    start = 150
    weight = {"a": abs(plan.profile.u[start + node]), "b": plan.profile.x[start + node],
              "c": 1.0}[row]
    step = size * controller.correction.boundary_tolerance / (weight * controller._inv_limit[0])
    coefficients = controller._rows.coefficients

    def moved(*args, **kwargs):
        rows = dict(zip("abc", (np.array(r) for r in coefficients(*args, **kwargs)),
                        strict=True))
        rows[row][node, 0] += step
        return rows["a"], rows["b"], rows["c"]

    controller._rows.coefficients = moved
    controller._estimator.updates += 1
    controller._refresh_boundary(plan.profile.s[start])
    assert controller.boundary_recomputes == (2 if recomputed else 1)
