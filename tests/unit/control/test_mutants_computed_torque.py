"""The conventional baseline (computed torque in operational space) term by term: the tool
acceleration it commands, its time law, its clip and its redundant inverse."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.control.base import ControlStatus, PlantState
from pathtrack.control.computed_torque import ComputedTorqueController
from pathtrack.control.gains import TrackingGains
from pathtrack.dynamics import PathDynamics
from pathtrack.dynamics.joint_path import compute_joint_path
from pathtrack.exceptions import ModelError
from pathtrack.paths import CylindricalCircle
from pathtrack.robot import load_robot
from tests._experiments import planned

#: Coupled, not symmetric gains: a transposed or swapped matrix changes the command.
KP = np.array([[9e3, 2e3], [-1e3, 1.2e4]])
KV = np.array([[150.0, 40.0], [-20.0, 250.0]])


@pytest.fixture(scope="module")
def paper():
    """The paper's plan, and the same arm and path with limits no command reaches."""
    _, dynamics, plan = planned("paper", 300)
    wide = load_robot("planar2", torque_limits=[1e6, 1e6])
    return dynamics, PathDynamics(wide, dynamics.coords), plan


def _off_nominal_state(dynamics, plan, k, t):
    """A state near node ``k`` of the plan, moved off it in position and velocity."""
    q = plan.joint_path.q[k] + np.array([2e-3, -1.5e-3])
    v = plan.joint_path.dq[k] * np.sqrt(plan.profile.x[k]) + np.array([0.05, -0.08])
    return PlantState(t=t, q=q, v=v)


def _tool(dynamics, q, v, a):
    """The tool's position, velocity and acceleration for joint acceleration ``a``."""
    kin = dynamics.robot.tool_kinematics(q, v, dynamics.space)
    return kin.y, kin.jacobian @ v, kin.jacobian @ a + kin.drift


def _y_nominal(dynamics, plan, t):
    return dynamics.coords.to_operational(
        np.append(dynamics.coords.x_desired, float(plan.profile.s_at_time(t))))


@pytest.mark.parametrize("t0", [0.0, 0.25])
def test_the_tool_accelerates_by_the_computed_torque_law(paper, t0):
    """Within the limits the tool's acceleration is ydd_d + Kv (yd_d - yd) + Kp (y_d - y),
    ``y_d`` the nominal at the time since reset (its derivatives by finite differences)."""
    _, wide, plan = paper
    controller = ComputedTorqueController(wide, plan.profile, TrackingGains(kp=KP, kv=KV))
    assert controller.name == "conventional"
    controller.reset(PlantState(t=t0, q=plan.joint_path.q[0], v=np.zeros(2)))
    for k, t in [(60, 0.08), (150, 0.21), (240, 0.33)]:
        state = _off_nominal_state(wide, plan, k, t0 + t)
        out = controller.compute(state)
        assert out.status is ControlStatus.OK
        a = wide.robot.forward_dynamics(state.q, state.v, out.tau)
        y, yd, ydd = _tool(wide, state.q, state.v, a)
        h = 1e-4
        y_m, y_0, y_p = (_y_nominal(wide, plan, t + d) for d in (-h, 0.0, h))
        yd_d, ydd_d = (y_p - y_m) / (2 * h), (y_p - 2 * y_0 + y_m) / h**2
        expected = ydd_d + KV @ (yd_d - yd) + KP @ (y_0 - y)
        # finite differences of the nominal: measured agreement 2e-5 m/s^2 of ~30
        np.testing.assert_allclose(ydd, expected, rtol=0, atol=2e-3)
        s_n = float(plan.profile.s_at_time(t))
        assert out.diagnostics["s_nominal"] == pytest.approx(s_n, rel=1e-12)
        s = float(wide.coords.to_path(y, s_n)[-1])
        assert out.diagnostics["s"] == pytest.approx(s, abs=1e-9)
        s0, sf = wide.coords.s_range
        assert out.progress == pytest.approx((s - s0) / (sf - s0), abs=1e-9)


def test_the_torque_is_clipped_to_the_limits_and_says_so(paper):
    dynamics, wide, plan = paper
    gains = TrackingGains(kp=KP, kv=KV)
    clipped = ComputedTorqueController(dynamics, plan.profile, gains)
    free = ComputedTorqueController(wide, plan.profile, gains)
    start = PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2))
    clipped.reset(start)
    free.reset(start)
    robot = dynamics.robot
    saturated = 0
    for k, t in [(30, 0.04), (60, 0.08), (150, 0.21), (240, 0.33)]:
        state = _off_nominal_state(dynamics, plan, k, t)
        tau = free.compute(state).tau
        out = clipped.compute(state)
        np.testing.assert_array_equal(out.tau,
                                      np.minimum(np.maximum(tau, robot.tau_min), robot.tau_max))
        beyond = np.any(tau > robot.tau_max) or np.any(tau < robot.tau_min)
        assert out.status is (ControlStatus.SATURATED if beyond else ControlStatus.OK)
        saturated += beyond
    assert saturated >= 1  # the nominal saturates a joint: off it the command leaves the box


def test_the_run_finishes_at_the_nominal_duration_after_reset(paper):
    dynamics, _, plan = paper
    controller = ComputedTorqueController(dynamics, plan.profile)
    t0 = 0.5
    controller.reset(PlantState(t=t0, q=plan.joint_path.q[0], v=np.zeros(2)))
    duration = plan.profile.duration
    # mid-path (the closed circle's end is also its start, s = 0: the hint s0 takes that)
    q_end, s0, sf = plan.joint_path.q[150], *dynamics.coords.s_range
    before = controller.compute(PlantState(t=t0 + duration - 1e-3, q=q_end, v=np.zeros(2)))
    assert before.status is not ControlStatus.FINISHED
    assert np.any(before.tau != 0.0)
    done = controller.compute(PlantState(t=t0 + duration, q=q_end, v=np.zeros(2)))
    assert done.status is ControlStatus.FINISHED
    np.testing.assert_array_equal(done.tau, np.zeros(2))
    assert done.diagnostics == {}
    s_end = float(dynamics.coords.to_path(
        dynamics.robot.operational_point(q_end, dynamics.space), plan.profile.s[150])[-1])
    assert done.progress == pytest.approx((s_end - s0) / (sf - s0), abs=1e-9)
    assert done.progress == pytest.approx(0.5, abs=1e-3)


@pytest.fixture(scope="module")
def redundant(panda):
    """panda on a position circle (nv - m = 4), limits no command reaches, and its path."""
    q = np.array([0.0, -0.6, 0.0, -1.9, 0.3, 1.6, 0.8])
    robot = load_robot("panda", torque_limits=[1e6] * panda.nv)
    tool = robot.tool_placement(q)
    circle = CylindricalCircle(center=tool.translation - np.array([0.1, 0.0, 0.0]),
                               radius=0.1)
    dynamics = PathDynamics(robot, circle)
    return dynamics, compute_joint_path(dynamics, np.linspace(*circle.s_range, 201), q)


def test_a_redundant_arm_needs_the_joint_path(redundant, paper):
    dynamics, _ = redundant
    _, _, plan = paper
    with pytest.raises(ModelError, match=r"^robot 'panda' is redundant on this path: the "
                       r"computed-torque baseline's posture task needs the plan's joint path; "
                       r"pass joint_path=plan.joint_path$"):
        ComputedTorqueController(dynamics, plan.profile)


def test_gains_of_the_wrong_shape_are_named(paper):
    from pathtrack.exceptions import ShapeError

    dynamics, _, plan = paper
    for name in ("kp", "kv"):
        gains = TrackingGains(**{name: np.ones(3)})
        with pytest.raises(ShapeError, match=rf"^gain {name} must be a scalar, \(2,\)"):
            ComputedTorqueController(dynamics, plan.profile, gains)
    gains = TrackingGains(kp=KP)
    assert ComputedTorqueController(dynamics, plan.profile, gains).gains is gains


def test_a_redundant_arm_puts_the_posture_in_the_dynamically_consistent_null_space(
        redundant, paper):
    """The tool still accelerates by the law; the joint acceleration's part in the
    null space of ``H2 = M^-1 J^T (J M^-1 J^T)^-1`` is the posture task's."""
    dynamics, joint_path = redundant
    _, _, plan = paper  # any profile: its time law only sets s_n(t)
    robot = dynamics.robot
    from pathtrack.control.null_space import PostureGains, PostureTask

    posture_gains = PostureGains(kp=2500.0, kv=100.0)
    controller = ComputedTorqueController(dynamics, plan.profile, joint_path=joint_path,
                                          posture=posture_gains)
    controller.reset(PlantState(t=0.0, q=joint_path.q[0], v=np.zeros(robot.nv)))
    rng = np.random.default_rng(4)
    t = 0.1
    q = joint_path.q[20] + rng.normal(scale=2e-3, size=robot.nv)
    v = rng.normal(scale=0.1, size=robot.nv)
    out = controller.compute(PlantState(t=t, q=q, v=v))
    a = robot.forward_dynamics(q, v, out.tau)
    kin = robot.tool_kinematics(q, v, dynamics.space)
    J, M = kin.jacobian, robot.mass_matrix(q)
    M_inv_JT = np.linalg.solve(M, J.T)
    H2 = M_inv_JT @ np.linalg.inv(J @ M_inv_JT)
    N = np.eye(robot.nv) - H2 @ J
    s_n = float(plan.profile.s_at_time(t))
    acc, _ = PostureTask(robot, joint_path, posture_gains).acceleration(
        q, v, s_n, float(plan.profile.sd(s_n)), float(plan.profile.sdd(s_n)))
    s = float(dynamics.coords.to_path(robot.operational_point(q, dynamics.space), 0.0)[-1])
    assert out.diagnostics["s"] == pytest.approx(s, abs=1e-9)  # p[-1], not p[1] (m = 3)
    np.testing.assert_allclose(N @ a, N @ acc, rtol=1e-7, atol=1e-6)
    assert np.linalg.norm(N @ acc) > 1.0  # the posture is asked for (measured 37 rad/s^2)
    gains = TrackingGains()
    h = 1e-4
    y_m, y_0, y_p = (dynamics.coords.to_operational(np.append(
        dynamics.coords.x_desired, float(plan.profile.s_at_time(t + d)))) for d in (-h, 0, h))
    yd_d, ydd_d = (y_p - y_m) / (2 * h), (y_p - 2 * y_0 + y_m) / h**2
    expected = ydd_d + gains.kv * (yd_d - J @ v) + gains.kp * (y_0 - kin.y)
    np.testing.assert_allclose(J @ a + kin.drift, expected, rtol=0, atol=2e-3)


def test_the_path_parameter_follows_the_run_across_the_closed_circles_seam(paper):
    """The hint is s0 at reset, then the last s: an arm a hair behind the start is at
    s < 0 (not near sf), and one a hair past sf is at s > sf (not back at 0)."""
    dynamics, _, plan = paper
    from pathtrack.dynamics.joint_path import solve_ik

    controller = ComputedTorqueController(dynamics, plan.profile)
    controller.reset(PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2)))
    sf = dynamics.coords.s_range[1]

    def at(s, t):
        q = solve_ik(dynamics, s, plan.joint_path.evaluate(s % sf, dynamics.robot)[0])
        return controller.compute(PlantState(t=t, q=q, v=np.zeros(2))).diagnostics["s"]

    assert at(-1e-3, 0.01) == pytest.approx(-1e-3, abs=1e-9)
    for k, s in enumerate((1.5, 3.0, 4.5, sf - 0.05, sf + 1e-3)):  # steps shorter than pi
        assert at(s, 0.1 * (k + 1)) == pytest.approx(s, abs=1e-9)


def test_progress_is_lambda_on_an_arc_that_starts_elsewhere(paper):
    from pathtrack import PolarCircle

    dynamics, _, plan = paper
    arc = PathDynamics(dynamics.robot, PolarCircle([0.4, 0.0], 0.1, s_range=(1.0, 3.0)))
    controller = ComputedTorqueController(arc, plan.profile)
    controller.reset(PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2)))
    from pathtrack.dynamics.joint_path import solve_ik

    q = solve_ik(arc, 2.5, plan.joint_path.evaluate(2.5, dynamics.robot)[0])
    done = controller.compute(PlantState(t=plan.profile.duration, q=q, v=np.zeros(2)))
    assert done.status is ControlStatus.FINISHED
    assert done.progress == pytest.approx(0.75, abs=1e-9)
