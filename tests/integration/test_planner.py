"""The planner on the three benchmark cases: toppra's durations, torques between nodes,
infeasible requests, and monotonicity in the limits."""

from __future__ import annotations

import logging

import numpy as np
import pinocchio as pin
import pytest
import toppra
import toppra.algorithm as algo
import toppra.constraint as tc
from hypothesis import given, settings
from hypothesis import strategies as st

from pathtrack import InfeasiblePathError, load_robot
from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import load_experiment
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings, resample_torques

logging.getLogger("toppra").setLevel(logging.ERROR)
CASES = ("paper", "planar3", "ur5")


@pytest.fixture(scope="module", params=CASES)
def planned(request):
    experiment = load_experiment(request.param)
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=1000)).plan(experiment.q_start)
    return request.param, dynamics, plan


def _toppra_duration(dynamics, plan) -> float:
    robot = dynamics.robot
    joint_path = plan.joint_path
    s = joint_path.s - joint_path.s[0]
    spline = toppra.SplineInterpolator(s, joint_path.q)

    def inv_dyn(q, qd, qdd):
        return pin.rnea(robot.model, robot.data, q, qd, qdd)

    torque = tc.JointTorqueConstraint(
        inv_dyn, np.vstack([robot.tau_min, robot.tau_max]).T, np.zeros(robot.nv),
        discretization_scheme=tc.DiscretizationType.Interpolation)
    # non-binding joint velocity limit: toppra's LP needs a finite x bound (STACK.md)
    vmax = 3.0 * np.max(np.abs(joint_path.dq) * np.sqrt(plan.profile.x)[:, None]) * np.ones(
        robot.nv)
    velocity = tc.JointVelocityConstraint(np.vstack([-vmax, vmax]).T)
    instance = algo.TOPPRA([torque, velocity], spline, gridpoints=s,
                           parametrizer="ParametrizeConstAccel")
    trajectory = instance.compute_trajectory(0.0, 0.0)
    assert trajectory is not None, "toppra failed"
    return float(trajectory.duration)


def test_duration_agrees_with_toppra_within_half_a_percent(planned):
    name, dynamics, plan = planned
    reference = _toppra_duration(dynamics, plan)
    assert abs(plan.duration / reference - 1) < 0.005, (name, plan.duration, reference)
    if name == "paper":
        assert plan.duration == pytest.approx(0.7588, abs=5e-4)


def test_torque_limits_hold_at_1khz_between_the_nodes(planned):
    name, dynamics, plan = planned
    samples = resample_torques(plan, dynamics, rate_hz=1000.0)
    assert samples.peak_ratio <= 1 + 1e-6, name
    assert samples.peak_ratio > 0.999, name  # and the plan does use the limits
    # the profile starts and ends at rest, and the time law is consistent
    assert plan.profile.sd(plan.profile.s[0]) == 0.0
    assert samples.t[-1] <= plan.duration + 1e-12


def test_without_the_interior_margin_the_paper_plan_breaks_the_limits_between_nodes():
    experiment = load_experiment("paper")
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    settings_ = PlannerSettings(grid_points=1000, interior_margin=False)
    plan = MinTimePlanner(dynamics, settings_).plan(experiment.q_start)
    assert resample_torques(plan, dynamics).peak_ratio > 1 + 1e-6


def test_gravity_a_joint_cannot_hold_names_the_joint_and_s():
    experiment = load_experiment("ur5")
    weak = experiment.robot.with_limits(scale=0.2 / 0.3)  # 30 % -> 20 % of the URDF's
    dynamics = PathDynamics(weak, experiment.coords)
    with pytest.raises(InfeasiblePathError, match=r"s = 0.*'shoulder_lift_joint'") as info:
        MinTimePlanner(dynamics, PlannerSettings(grid_points=200)).plan(experiment.q_start)
    assert info.value.joint == "shoulder_lift_joint"
    assert info.value.s == pytest.approx(0.0)


@settings(max_examples=8, deadline=None)
@given(scale_a=st.floats(0.3, 1.0), scale_b=st.floats(0.3, 1.0))
def test_looser_limits_never_give_a_longer_duration(scale_a, scale_b):
    lo, hi = sorted((scale_a, scale_b))
    robot = load_robot("planar2")
    experiment = load_experiment("paper")
    durations = []
    for scale in (lo, hi):
        dynamics = PathDynamics(robot.with_limits(scale=scale), experiment.coords)
        plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=200)).plan(experiment.q_start)
        durations.append(plan.duration)
    assert durations[1] <= durations[0] * (1 + 1e-9)


def test_optional_joint_velocity_and_acceleration_limits_hold():
    experiment = load_experiment("paper")
    robot = experiment.robot
    dynamics = PathDynamics(robot, experiment.coords)
    free = MinTimePlanner(dynamics, PlannerSettings(grid_points=500)).plan(experiment.q_start)
    jp = free.joint_path
    v_free = np.max(np.abs(jp.dq) * np.sqrt(free.profile.x)[:, None], axis=0)
    # URDF velocity limits are 50 rad/s (not binding); ask for 60 % of the free plan's peak
    amax = (100.0, 150.0)
    settings_ = PlannerSettings(grid_points=500, velocity_limits=tuple(0.6 * v_free),
                                acceleration_limits=amax)
    plan = MinTimePlanner(dynamics, settings_).plan(experiment.q_start)
    sd = np.sqrt(plan.profile.x)
    v = np.abs(plan.joint_path.dq) * sd[:, None]
    assert np.all(v <= 0.6 * v_free * (1 + 1e-9))
    u = np.asarray(plan.profile.u)
    for i in (0, 1):  # both ends of every segment: |q' u + q'' x| <= amax
        acc = plan.joint_path.dq[i:len(u) + i] * u[:, None] + plan.joint_path.ddq[i:len(u) + i] * (
            plan.profile.x[i:len(u) + i][:, None])
        assert np.all(np.abs(acc) <= np.asarray(amax) * (1 + 1e-9))
    assert plan.duration > free.duration * 1.05


def _panda_pose_circle(settings):
    """panda (fingers and panda_joint3 locked) on a 0.1 m pose circle, planned with ``settings``."""
    from pathtrack.paths import CylindricalCircle, PoseCoordinates
    from pathtrack.paths.pose import ConstantOrientation

    robot = load_robot("panda", locked_joints=["panda_joint3"])
    q_start = np.array([0.0, -0.6, -1.9, 0.3, 1.6, 0.8])
    tool = robot.tool_placement(q_start)
    circle = CylindricalCircle(center=tool.translation - np.array([0.1, 0.0, 0.0]), radius=0.1,
                               rotation=np.eye(3))
    dynamics = PathDynamics(robot, PoseCoordinates(circle, ConstantOrientation(tool.rotation)))
    plan = MinTimePlanner(dynamics, settings).plan(q_start)
    speeds = np.abs(plan.joint_path.dq) * np.sqrt(plan.profile.x)[:, None]  # (N+1, nv)
    return plan, speeds / robot.model.velocityLimit


def test_default_plan_keeps_every_joint_speed_within_the_urdf_limits():
    """panda: the URDF limits (2.175-2.61 rad/s) bind by default; without them the plan
    drives panda_joint1 at 8.9 rad/s (4.1 x its limit)."""
    default, ratio = _panda_pose_circle(PlannerSettings(grid_points=200))
    assert np.all(ratio <= 1 + 1e-9), ratio.max()
    # the limits bind (nodes are held to the largest speed inside their segments, 1e-6 up)
    assert ratio.max() == pytest.approx(1.0, abs=1e-5)
    free, free_ratio = _panda_pose_circle(PlannerSettings(grid_points=200, velocity_limits=False))
    assert free_ratio.max() > 3.0
    assert free.duration < 0.5 * default.duration


def test_a_joint_without_a_urdf_velocity_limit_is_named(tmp_path):
    from pathtrack import LimitsError

    urdf = (load_robot("planar2").urdf_path).read_text()
    path = tmp_path / "planar2_no_velocity.urdf"
    path.write_text(urdf.replace('effort="1" velocity="50"', 'effort="1" velocity="0"'))
    robot = load_robot(path, tool_frame="tool")
    coords = load_experiment("paper").coords
    with pytest.raises(LimitsError, match=r"no usable velocity limit for joint\(s\) 'joint2' "
                                          r"\(0\).*velocity_limits=False"):
        MinTimePlanner(PathDynamics(robot, coords))
    opted_out = MinTimePlanner(PathDynamics(robot, coords),
                               PlannerSettings(grid_points=50, velocity_limits=False))
    assert opted_out.plan([-0.5, 1.2]).duration > 0
    given = PlannerSettings(grid_points=50, velocity_limits=(50.0, np.inf))
    assert MinTimePlanner(PathDynamics(robot, coords), given).plan([-0.5, 1.2]).duration > 0


def test_the_1khz_check_checks_the_joint_position_limits(tmp_path):
    """resample_torques checks every sample's q: a plan made on planar2 (+-2 pi), sampled
    on the same arm with joint2 limited to 2.09 rad (the elbow reaches 2.094 rad)."""
    from pathtrack import KinematicsError

    experiment = load_experiment("paper")
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=100)).plan(experiment.q_start)
    assert resample_torques(plan, dynamics).peak_ratio <= 1 + 1e-6
    urdf = experiment.robot.urdf_path.read_text()
    wide = 'lower="-6.283185307179586" upper="6.283185307179586" effort="1"'
    path = tmp_path / "planar2_narrow.urdf"
    path.write_text(urdf.replace(wide, 'lower="-2.09" upper="2.09" effort="1"'))
    narrow = PathDynamics(load_robot(path, tool_frame="tool"), experiment.coords)
    with pytest.raises(KinematicsError, match=r"'joint2' past its upper position limit 2\.09: "
                                              r"q = 2\.09\d* at s = 3\.01\d* \(configuration 343 "):
        resample_torques(plan, narrow)
