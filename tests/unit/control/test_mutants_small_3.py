"""Survivors of the small control modules killed (third round): the posture task of a robot
with no limited joint and of one whose limited joints' velocity and configuration indices
differ (kinova), the time-scaling baseline on a path of m = 3 coordinates, on an arm with
continuous joints, with a feedback that overflows and with a clip of exactly 1e-12 N m,
and the computed-torque baseline's heading error across +-pi."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import PolarCircle, load_robot
from pathtrack.control._lookup import ProfileLookup
from pathtrack.control.base import ControlStatus, PlantState
from pathtrack.control.computed_torque import ComputedTorqueController
from pathtrack.control.gains import TrackingGains
from pathtrack.control.null_space import PostureGains, PostureTask
from pathtrack.control.path_tracking import final_braking_start, sdd_command
from pathtrack.control.time_scaling import TimeScalingController
from pathtrack.dynamics import PathDynamics
from pathtrack.dynamics.joint_path import JointPath, solve_ik
from pathtrack.paths import HeadingCoordinates, StraightLine
from pathtrack.robot.spaces import OperationalSpace
from tests._experiments import planned
from tests.unit.control.test_mutants_small_2 import (
    _massless_link_time_scaling,
    _planar2_with_limits,
)


def _still(q):
    """A joint path that stays at ``q`` (two nodes on ``s`` in [0, 1])."""
    nv = 6 if q.size == 9 else q.size
    return JointPath(
        s=np.array([0.0, 1.0]), q=np.array([q, q]), dq=np.zeros((2, nv)), ddq=np.zeros((2, nv))
    )


def test_the_posture_task_of_an_arm_without_limited_joints_is_the_plain_pd():
    """planar2 with infinite limits on both joints has no limit rows (an empty index
    list, which must still index the limits as integers): far from the origin no joint
    is pushed and the task is ``Kp (q_n - q) + Kv (q_n' sd - v)``."""
    robot = _planar2_with_limits([-np.inf, -np.inf], [np.inf, np.inf])
    task = PostureTask(robot, _still(np.array([0.2, -0.3])), PostureGains(kp=100.0, kv=20.0))
    assert task._limit_q.size == 0
    q, v = np.array([100.0, -50.0]), np.array([0.5, -0.25])
    acc, error = task.acceleration(q, v, 0.5, 1.0, 2.0)
    np.testing.assert_allclose(acc, 100.0 * (np.array([0.2, -0.3]) - q) - 20.0 * v, rtol=1e-12)
    assert error == pytest.approx(math.hypot(99.8, 49.7), rel=1e-12)


def test_the_limit_push_of_kinova_acts_on_the_velocity_index_of_the_joint():
    """kinova's joint 2 (limits [0.82, 5.46]) has configuration index 2 but velocity
    index 1 (joint 1 is continuous: cos, sin). 0.01 rad above its lower limit, with a
    margin 0.05, it is pushed up by ``Kp 0.04`` in its velocity coordinate 1, and only
    there."""
    robot = load_robot("kinova")
    q0 = pin.neutral(robot.model)
    q0[[2, 3, 6]] = [3.0, 3.2, 3.1]
    lower = float(robot.model.lowerPositionLimit[2])
    q = q0.copy()
    q[2] = lower + 0.01
    v = np.array([0.1, -0.2, 0.3, 0.0, 0.1, -0.1])
    path = _still(q0)
    kept = PostureTask(robot, path, PostureGains(limit_margin=0.05))
    free = PostureTask(robot, path, PostureGains(limit_margin=0.0))
    push = kept.acceleration(q, v, 0.5, 1.0, 0.0)[0] - free.acceleration(q, v, 0.5, 1.0, 0.0)[0]
    np.testing.assert_allclose(push, [0.0, 1e4 * 0.04, 0.0, 0.0, 0.0, 0.0], rtol=1e-9, atol=1e-6)


def test_time_scaling_reads_s_from_the_last_path_coordinate_of_three():
    """planar3 on a circle with a constant heading: ``p = [r, e_phi, s]``, and ``p[1]``
    (the heading error, 0 on the path) is not ``s``: the measured s and the progress
    ``s / 2 pi`` follow the arm."""
    robot = load_robot("planar3", torque_limits=[1e6] * 3)
    dynamics = PathDynamics(robot, HeadingCoordinates(PolarCircle([0.4, 0.0], 0.1), 0.0))
    _, _, plan = planned("paper", 300)  # any profile on [0, 2 pi]
    controller = TimeScalingController(dynamics, plan.profile, _still(np.zeros(3)))
    q = np.array([-0.6, 1.2, -0.6])
    q = solve_ik(dynamics, 0.0, solve_ik(dynamics, 0.0, q, damped=True))
    controller.reset(PlantState(t=0.0, q=q, v=np.zeros(3)))
    for s in (1.5, 3.0):
        q = solve_ik(dynamics, s, q)
        out = controller.compute(PlantState(t=0.0, q=q, v=np.zeros(3)))
        assert out.diagnostics["s"] == pytest.approx(s, abs=1e-9)
        assert out.progress == pytest.approx(s / (2 * math.pi), abs=1e-9)


def test_time_scaling_on_an_arm_with_continuous_joints_is_the_pd_about_its_path():
    """kinova (nq = 9, nv = 6) on a straight line, with the exact quintic joint path
    ``q_d(s) = integrate(q0, a s + b s^2 / 2)`` (whose evaluation needs the robot). At the
    start (``s_r = 0``, ``sd_r = 0``, at rest) with ``q = integrate(q0, -e)`` the torque is
    ``M (a sdd + Kp e) + b(q, 0)``."""
    robot = load_robot("kinova", torque_limits=[1e6] * 6)
    q0 = pin.neutral(robot.model)
    q0[[2, 3, 6]] = [3.0, 3.2, 3.1]
    y0 = robot.operational_point(q0, OperationalSpace.POSITION)
    dynamics = PathDynamics(robot, StraightLine(y0, y0 + np.array([0.1, 0.05, 0.0]), extension=0.5))
    a = np.array([0.3, -0.2, 0.25, 0.4, -0.35, 0.15])
    b = np.array([-0.1, 0.05, 0.12, -0.08, 0.2, -0.15])
    grid = np.linspace(0.0, 0.2, 5)
    path = JointPath(
        s=grid,
        q=np.array([robot.integrate(q0, a * s + 0.5 * b * s * s) for s in grid]),
        dq=np.array([a + b * s for s in grid]),
        ddq=np.tile(b, (grid.size, 1)),
    )
    _, _, plan = planned("paper", 300)  # any profile starting at rest
    controller = TimeScalingController(
        dynamics, plan.profile, path, TrackingGains(kp=400.0, kv=40.0, ks=15.0)
    )
    controller.reset(PlantState(t=0.0, q=q0, v=np.zeros(6)))
    e = np.array([0.01, -0.02, 0.015, 0.005, -0.01, 0.02])
    q = robot.integrate(q0, -e)
    out = controller.compute(PlantState(t=0.0, q=q, v=np.zeros(6)))
    sdd = out.diagnostics["sdd"]
    assert sdd == pytest.approx(92.98951463802364, rel=1e-9)  # eq (23) at rest at s = 0
    expected = robot.mass_matrix(q) @ (a * sdd + 400.0 * e) + robot.bias(q, np.zeros(6))
    np.testing.assert_allclose(out.tau, expected, rtol=1e-9, atol=1e-9)
    assert out.status is ControlStatus.OK


def test_time_scaling_falls_back_to_eq_23_when_the_feedback_overflows():
    """A stiffness of 1e308 on joint 1 and a 2 rad error make the feedback, and so the
    torque at ``sdd = 0``, infinite: the sdd interval collapses onto an infinity. Then sdd
    is eq (23)'s ``sdd_c`` (finite), and the torques are clipped onto their limits."""
    _, paper, plan = planned("paper", 300)
    gains = TrackingGains(kp=np.array([1e308, 0.0]), kv=40.0, ks=15.0)
    controller = TimeScalingController(paper, plan.profile, plan.joint_path, gains)
    q0 = plan.joint_path.q[0]
    controller.reset(PlantState(t=0.0, q=q0, v=np.zeros(2)))
    with np.errstate(over="ignore", invalid="ignore"):
        out = controller.compute(PlantState(t=0.0, q=q0 + np.array([-2.0, 0.0]), v=np.zeros(2)))
    sdd_c = sdd_command(
        ProfileLookup(plan.profile),
        0.0,
        float(plan.profile.sd(0.0)),
        15.0,
        final_braking_start(plan.profile),
    )
    assert math.isfinite(sdd_c)
    assert out.diagnostics["sdd"] == sdd_c
    assert out.status is ControlStatus.SATURATED
    assert np.all(np.isfinite(out.tau))
    assert np.all(np.abs(out.tau) == paper.robot.tau_max)
    assert controller._sd_r == pytest.approx(sdd_c * 1e-3, rel=1e-12)


def test_time_scaling_does_not_flag_a_clip_of_exactly_1e_12():
    """planar2 with a massless second link: ``alpha_2 = 0`` and ``beta_2`` is its friction
    ``1.0 * v_2 = 2e-12`` exactly, so its torque 2e-12 is clipped to its limit 1e-12 by
    exactly 1e-12 N m, which is not more than the 1e-12 tolerance: the status is OK."""
    robot, plan, controller, s_r, sd_r = _massless_link_time_scaling([1e3, 1e-12])
    k = 150
    q = plan.joint_path.q[k] + np.array([1e-3, -2e-3])
    v = np.array([plan.joint_path.dq[k][0] * sd_r, 2e-12])
    assert robot.bias(q, v)[1] == 2e-12 and robot.mass_matrix(q)[1].tolist() == [0.0, 0.0]
    out = controller.compute(PlantState(t=0.0, q=q, v=v))
    assert out.tau[1] == 1e-12 and abs(out.tau[1] - 2e-12) == 1e-12
    assert abs(out.tau[0]) < 1e3
    assert out.status is ControlStatus.OK


def test_computed_torque_wraps_the_heading_error_across_pi():
    """planar3 on a circle with the heading pi: the tool at heading pi + 0.01 is measured
    as -pi + 0.01, and the heading error is wrap(pi - (-pi + 0.01)) = -0.01 (not
    2 pi - 0.01). At rest at the start, with a constant heading, the commanded heading
    acceleration ``J2 M^-1 (tau - b)`` is ``Kp (-0.01) = -9``."""
    robot = load_robot("planar3", torque_limits=[1e6] * 3)
    dynamics = PathDynamics(robot, HeadingCoordinates(PolarCircle([0.4, 0.0], 0.1), math.pi))
    _, _, plan = planned("paper", 300)  # any profile: its time law only sets s_n(t)
    controller = ComputedTorqueController(dynamics, plan.profile, TrackingGains(kp=900.0, kv=60.0))
    q = np.array([0.3, 0.5, math.pi + 0.01 - 0.8])
    v = np.zeros(3)
    assert robot.operational_point(q, OperationalSpace.PLANAR_HEADING)[2] == pytest.approx(
        -math.pi + 0.01, abs=1e-12
    )
    controller.reset(PlantState(t=0.0, q=q, v=v))
    out = controller.compute(PlantState(t=0.0, q=q, v=v))
    assert out.status is ControlStatus.OK
    acc = np.linalg.solve(robot.mass_matrix(q), out.tau - robot.bias(q, v))
    jacobian = robot.tool_kinematics(q, v, OperationalSpace.PLANAR_HEADING).jacobian
    assert (jacobian @ acc)[2] == pytest.approx(-9.0, rel=1e-9)
