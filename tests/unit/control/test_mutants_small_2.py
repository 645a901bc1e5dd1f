"""More survivors of the small control modules killed: the posture task on a robot whose
configuration is not a vector space (continuous joints), which joints count as limited,
the path parameter's hint across a closed path's seam on a path of m = 3 coordinates, and
the saturation flag of the time-scaling baseline for a clip below 1 N m."""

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
from pathtrack.paths import HeadingCoordinates
from pathtrack.robot.model import RobotModel
from tests._experiments import planned


def test_the_posture_task_of_an_arm_with_continuous_joints_is_the_pd_about_its_path():
    """kinova (nq = 9, nv = 6: joints 1, 4 and 6 continuous, stored as cos/sin) on the
    joint path ``q_n(s) = integrate(q0, a s + b s^2 / 2)``: its quintic Hermite is exact,
    ``q_n' = a + b s``, ``q_n'' = b``. With ``q = integrate(q_n, -e)`` the error is ``e``
    and the task asks ``b sd^2 + (a + b s) sdd + Kp e + Kv ((a + b s) sd - v)``.
    Guards the general (not tabulated) branch: its robot, its path and its difference."""
    robot = load_robot("kinova")
    assert (robot.nq, robot.nv) == (9, 6)
    q0 = pin.neutral(robot.model)
    q0[[2, 3, 6]] = [3.0, 3.2, 3.1]  # the limited joints mid-range, far off their limits
    a = np.array([0.3, -0.2, 0.25, 0.4, -0.35, 0.15])
    b = np.array([-0.1, 0.05, 0.12, -0.08, 0.2, -0.15])
    grid = np.linspace(0.0, 2.0, 5)
    path = JointPath(s=grid,
                     q=np.array([robot.integrate(q0, a * s + 0.5 * b * s * s) for s in grid]),
                     dq=np.array([a + b * s for s in grid]),
                     ddq=np.tile(b, (grid.size, 1)))
    gains = PostureGains(kp=900.0, kv=70.0)
    task = PostureTask(robot, path, gains)
    rng = np.random.default_rng(7)
    s, sd, sdd = 1.23, 2.5, -4.0  # inside the third segment
    q_n = robot.integrate(q0, a * s + 0.5 * b * s * s)
    e = rng.normal(scale=0.02, size=robot.nv)
    q = robot.integrate(q_n, -e)
    v = rng.normal(scale=0.3, size=robot.nv)
    slope = a + b * s
    expected = b * sd**2 + slope * sdd + 900.0 * e + 70.0 * (slope * sd - v)
    acc, error = task.acceleration(q, v, s, sd, sdd)
    np.testing.assert_allclose(acc, expected, rtol=1e-9, atol=1e-9)
    assert error == pytest.approx(np.linalg.norm(e), rel=1e-9)
    offset, dq_n, error2 = task.affine_acceleration(q, v, s, sd)
    np.testing.assert_allclose(dq_n, slope, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(offset, expected - slope * sdd, rtol=1e-9, atol=1e-9)
    assert error2 == error


def _planar2_with_limits(lower, upper):
    planar2 = load_robot("planar2")
    model = pin.Model(planar2.model)
    model.lowerPositionLimit = np.array(lower, dtype=float)
    model.upperPositionLimit = np.array(upper, dtype=float)
    return RobotModel(model, name="planar2", urdf_path=planar2.urdf_path, tool_frame="tool")


def _line(nv):
    """A straight joint path through the origin, ``q' = 0.1``: any path will do here."""
    grid = np.array([0.0, 1.0])
    return JointPath(s=grid, q=np.outer(grid, np.full(nv, 0.1)), dq=np.full((2, nv), 0.1),
                     ddq=np.zeros((2, nv)))


def test_limits_1e10_wide_are_no_limits_and_only_the_limited_joint_is_pushed():
    """Joint 1's limits ``[-1, 1e10 - 1]`` are 1e10 wide, which counts as unlimited (the
    boundary: ``<=``, ``1e10 + 1``, ``upper + lower`` (1e10 - 2) or an ``or`` for the ``and``
    would keep it): 0.02 rad above its "lower limit" it is not pushed. Joint 2 (limits
    +-2) 0.02 rad inside its upper one is pushed down by ``Kp 0.03``, and only joint 2 (not
    every joint: the pushed joints' velocity indices)."""
    robot = _planar2_with_limits([-1.0, -2.0], [1e10 - 1.0, 2.0])
    path = _line(2)
    q = np.array([-0.98, 1.98])
    v = np.array([0.2, -0.1])
    s, sd = 0.5, 1.5
    kept = PostureTask(robot, path, PostureGains(limit_margin=0.05))
    free = PostureTask(robot, path, PostureGains(limit_margin=0.0))
    push = kept.acceleration(q, v, s, sd, 0.0)[0] - free.acceleration(q, v, s, sd, 0.0)[0]
    np.testing.assert_allclose(push, [0.0, -1e4 * 0.03], rtol=1e-9, atol=1e-6)
    # one finite and one infinite limit: no limit either
    robot = _planar2_with_limits([-1.0, -2.0], [np.inf, 2.0])
    kept = PostureTask(robot, path, PostureGains(limit_margin=0.05))
    free = PostureTask(robot, path, PostureGains(limit_margin=0.0))
    push = kept.acceleration(q, v, s, sd, 0.0)[0] - free.acceleration(q, v, s, sd, 0.0)[0]
    np.testing.assert_allclose(push, [0.0, -1e4 * 0.03], rtol=1e-9, atol=1e-6)


def _heading_circle():
    """planar3 on a closed circle with a constant heading: m = 3, ``p = [r, phi, s]``."""
    robot = load_robot("planar3", torque_limits=[1e6] * 3)
    dynamics = PathDynamics(robot, HeadingCoordinates(PolarCircle([0.4, 0.0], 0.1), 0.0))
    q_seed = np.array([-0.6, 1.2, -0.6])
    cache = {}

    def q_at(s):
        seed = cache.get("last", q_seed)
        q = solve_ik(dynamics, s, solve_ik(dynamics, s, seed, damped=True))
        cache["last"] = q
        return q

    return dynamics, q_at


def test_computed_torque_reads_s_from_the_last_path_coordinate_of_three():
    """On a path of three coordinates ``p[1]`` is the heading offset (0 on the path), not
    ``s``: the progress is ``s / 2 pi`` and the hint (the last ``s``) carries the run
    across the seam (``sf + 1e-3``, not back at ``1e-3``)."""
    dynamics, q_at = _heading_circle()
    _, _, plan = planned("paper", 300)  # any profile: its time law only sets s_n(t)
    controller = ComputedTorqueController(dynamics, plan.profile)
    controller.reset(PlantState(t=0.0, q=q_at(0.0), v=np.zeros(3)))
    sf = 2 * math.pi
    for k, s in enumerate((1.5, 3.0, 4.5, sf - 0.05, sf + 1e-3)):  # steps shorter than pi
        out = controller.compute(PlantState(t=0.05 * (k + 1), q=q_at(s), v=np.zeros(3)))
        assert out.status is not ControlStatus.FINISHED
        assert out.diagnostics["s"] == pytest.approx(s, abs=1e-9)
        assert out.progress == pytest.approx(s / sf, abs=1e-9)
    done = controller.compute(PlantState(t=plan.profile.duration, q=q_at(4.5), v=np.zeros(3)))
    assert done.status is ControlStatus.FINISHED
    assert done.progress == pytest.approx(4.5 / sf, abs=1e-9)  # near the hint sf: 4.5


def test_time_scaling_carries_the_measured_s_across_the_seam():
    """The hint of the next measurement is the last measured s: a hair past sf the arm is
    at ``s > sf``, not back at ``s = 1e-3``."""
    _, dynamics, plan = planned("paper", 300)
    controller = TimeScalingController(dynamics, plan.profile, plan.joint_path)
    controller.reset(PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2)))
    sf = 2 * math.pi
    q = plan.joint_path.q[0]
    for s in (1.5, 3.0, 4.5, sf - 0.05, sf + 1e-3):
        q = solve_ik(dynamics, s, q)
        out = controller.compute(PlantState(t=0.0, q=q, v=np.zeros(2)))
        assert out.diagnostics["s"] == pytest.approx(s, abs=1e-9)
        assert out.progress == pytest.approx(s / sf, abs=1e-9)


def test_time_scaling_flags_a_clip_of_a_hundredth_of_a_newton_metre():
    """Torque limits chosen so that the sdd intervals of the two joints miss each other
    by a gap ``g``: sdd is the gap's middle and each joint's torque is clipped by
    ``|alpha_k| g / 2``, here 0.01 N m at most, which is still SATURATED."""
    _, paper, plan = planned("paper", 300)
    gains = TrackingGains(kp=400.0, kv=40.0, ks=15.0)
    k = 150
    s_r = float(plan.profile.s[k])
    sd_r = float(plan.profile.sd(s_r))
    q = plan.joint_path.q[k] + np.array([1e-3, -2e-3])
    v = plan.joint_path.dq[k] * sd_r + np.array([0.03, -0.05])
    wide = load_robot("planar2", torque_limits=[1e6, 1e6])
    q_d, dq_d, ddq_d = plan.joint_path.evaluate(s_r, wide)
    M = wide.mass_matrix(q)
    alpha = M @ dq_d
    beta = M @ (ddq_d * sd_r**2 + 400.0 * (q_d - q) + 40.0 * (dq_d * sd_r - v)) \
        + wide.bias(q, v)
    centre = -beta / alpha  # joint k's sdd interval: centre +- T_k / |alpha_k|
    low, high = np.argsort(centre)
    half = 0.5 * (centre[high] - centre[low])
    gap = 0.02 / np.abs(alpha).max()
    limits = np.empty(2)
    limits[low] = abs(alpha[low]) * half
    limits[high] = abs(alpha[high]) * (half - gap)
    robot = load_robot("planar2", torque_limits=limits)
    dynamics = PathDynamics(robot, paper.coords)
    controller = TimeScalingController(dynamics, plan.profile, plan.joint_path, gains)
    controller.reset(PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2)))
    controller._s_r, controller._sd_r = s_r, sd_r
    out = controller.compute(PlantState(t=0.0, q=q, v=v))
    sdd = out.diagnostics["sdd"]
    assert sdd == pytest.approx(centre[low] + half + 0.5 * gap, rel=1e-9)
    clip = np.abs(alpha * sdd + beta - out.tau)
    np.testing.assert_allclose(clip, 0.5 * gap * np.abs(alpha), rtol=1e-6)
    assert 0.0 < clip.max() <= 0.01 + 1e-12
    assert out.status is ControlStatus.SATURATED


def _massless_link_time_scaling(torque_limits, k=150):
    """planar2 with a massless second link and viscous friction 1.0 on it, and the
    time-scaling baseline on the paper's plan with its reference held at node ``k``:
    (robot, plan, controller, s_r, sd_r)."""
    _, paper, plan = planned("paper", 300)
    planar2 = load_robot("planar2")
    model = pin.Model(planar2.model)
    model.inertias[2] = pin.Inertia.Zero()
    robot = RobotModel(model, name="planar2", urdf_path=planar2.urdf_path, tool_frame="tool",
                       torque_limits=torque_limits, friction=[0.0, 1.0])
    gains = TrackingGains(kp=400.0, kv=40.0, ks=15.0)
    controller = TimeScalingController(PathDynamics(robot, paper.coords), plan.profile,
                                       plan.joint_path, gains)
    controller.reset(PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2)))
    s_r = float(plan.profile.s[k])
    sd_r = float(plan.profile.sd(s_r))
    controller._s_r, controller._sd_r = s_r, sd_r
    return robot, plan, controller, s_r, sd_r


def test_a_joint_whose_torque_does_not_depend_on_sdd_leaves_sdd_to_the_others():
    """planar2 with a massless second link: ``M``'s second row is 0, so ``alpha_2 = 0``
    exactly, and its torque is its friction ``1.0 * v_2 = -0.05``, beyond its limit 0.02
    whatever sdd. Joint 1's box (+-0.5) alone sets sdd: eq (23) asks sdd_c = -31.5 (measured),
    below joint 1's interval, so sdd is that interval's lower end (7.68, measured) and joint
    1's torque is on its limit. (Dividing by ``alpha_2 = 0`` would empty the interval.)"""
    robot, plan, controller, s_r, sd_r = _massless_link_time_scaling([0.5, 0.02])
    k = 150
    q = plan.joint_path.q[k] + np.array([1e-3, -2e-3])
    v = plan.joint_path.dq[k] * sd_r + np.array([0.03, -0.05])
    q_d, dq_d, ddq_d = plan.joint_path.evaluate(s_r, robot)
    M = robot.mass_matrix(q)
    alpha = M @ dq_d
    beta = M @ (ddq_d * sd_r**2 + 400.0 * (q_d - q) + 40.0 * (dq_d * sd_r - v)) \
        + robot.bias(q, v)
    assert alpha[1] == 0.0 and beta[1] == pytest.approx(v[1], rel=1e-12)  # -0.05
    assert alpha[0] < 0.0
    lo, hi = (0.5 - beta[0]) / alpha[0], (-0.5 - beta[0]) / alpha[0]
    sdd_c = sdd_command(ProfileLookup(plan.profile), s_r, sd_r, 15.0,
                        final_braking_start(plan.profile))
    assert sdd_c < lo < hi
    out = controller.compute(PlantState(t=0.0, q=q, v=v))
    assert out.diagnostics["sdd"] == pytest.approx(lo, rel=1e-12)
    np.testing.assert_allclose(out.tau, [0.5, -0.02], rtol=1e-9)
    assert out.status is ControlStatus.SATURATED
    assert controller._sd_r == pytest.approx(sd_r + lo * 1e-3, rel=1e-14)
