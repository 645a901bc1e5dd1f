"""Inverse kinematics along the path: accuracy, branch, exact derivatives, failures."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import KinematicsError, OperationalSpace, PolarCircle, load_robot
from pathtrack.dynamics import (
    IKSettings,
    PathDynamics,
    check_position_limits,
    compute_joint_path,
    solve_ik,
)
from pathtrack.robot import RobotModel, difference
from tests._finite_diff import assert_close
from tests.unit.dynamics.systems import SYSTEMS, build_system


@pytest.fixture(params=sorted(SYSTEMS), scope="module")
def joint_path_case(request):
    dynamics, _, q_seed = build_system(request.param)
    s0, sf = dynamics.coords.s_range
    s_grid = np.linspace(s0, sf, 401)
    return dynamics, compute_joint_path(dynamics, s_grid, q_seed), q_seed


def test_every_node_is_on_the_path_to_1e_9(joint_path_case):
    dynamics, path, q_seed = joint_path_case
    robot, coords = dynamics.robot, dynamics.coords
    worst = 0.0
    for s, q in zip(path.s, path.q, strict=True):
        y = robot.operational_point(q, coords.space)
        worst = max(worst, float(np.max(np.abs(difference(coords.space, coords.path_point(s), y)))))
    assert worst < 1e-9


def test_derivatives_match_finite_differences_of_the_ik(joint_path_case):
    dynamics, path, q_seed = joint_path_case
    robot = dynamics.robot
    h = 1e-4
    # solved nodes near 3, 150 and 333: an interpolated node's q is off by up to ~1e-10
    # rad, under the IK tolerance in the tool's position, and the second difference
    # would amplify that by 2 / h^2 (interpolated nodes: test_interpolated_nodes_...)
    solved = np.flatnonzero(path.solved)
    for i in solved[np.searchsorted(solved, [3, 150, 333])]:
        s, q = float(path.s[i]), path.q[i]
        q_plus = solve_ik(dynamics, s + h, q)
        q_minus = solve_ik(dynamics, s - h, q)
        d_plus = robot.difference(q, q_plus)
        d_minus = robot.difference(q, q_minus)
        assert_close(path.dq[i], (d_plus - d_minus) / (2 * h), rtol=1e-6, atol=1e-7, what="q'")
        assert_close(path.ddq[i], (d_plus + d_minus) / h**2, rtol=1e-4, atol=1e-4, what="q''")


def test_planar2_keeps_the_elbow_branch_of_the_seed():
    robot = load_robot("planar2")
    dynamics = PathDynamics(robot, PolarCircle([0.4, 0.0], 0.1))
    s = np.linspace(0, 2 * np.pi, 201)
    elbow_up = compute_joint_path(dynamics, s, [-0.5, 1.2])
    elbow_down = compute_joint_path(dynamics, s, [0.5, -1.2])
    assert np.all(elbow_up.q[:, 1] > 0) and np.all(elbow_down.q[:, 1] < 0)
    y_up = robot.operational_point(elbow_up.q[50], OperationalSpace.PLANAR)
    y_down = robot.operational_point(elbow_down.q[50], OperationalSpace.PLANAR)
    np.testing.assert_allclose(y_up, y_down, atol=1e-10)


def test_path_out_of_reach_names_the_s_where_it_fails():
    robot = load_robot("planar2")  # reach 0.6 m
    dynamics = PathDynamics(robot, PolarCircle([0.45, 0.0], 0.2))  # goes out to 0.65 m
    grid = np.linspace(-np.pi / 2, np.pi / 2, 101)
    with pytest.raises(KinematicsError, match=r"s = .* out of the arm's reach") as info:
        compute_joint_path(dynamics, grid, [-0.3, 0.6])
    # the first node whose point lies beyond the 0.6 m reach (s = -0.848)
    reach = np.hypot(0.45 + 0.2 * np.cos(grid), 0.2 * np.sin(grid))
    assert info.value.s == pytest.approx(grid[np.argmax(reach > 0.6)], abs=1e-12)


def test_interpolation_between_nodes_matches_the_exact_ik(joint_path_case):
    dynamics, _, q_seed = joint_path_case
    robot = dynamics.robot
    # every node solved: what lies between nodes is the quintic Hermite's alone
    s0, sf = dynamics.coords.s_range
    path = compute_joint_path(dynamics, np.linspace(s0, sf, 401), q_seed,
                              IKSettings(interpolation_tolerance=0.0))
    assert path.solved.all()
    rng = np.random.default_rng(3)
    for s in rng.uniform(path.s[0], path.s[-1], 25):
        q, dq, ddq = path.evaluate(s, robot)
        q_exact = solve_ik(dynamics, s, q)
        dq_exact, ddq_exact = dynamics.joint_derivatives(q_exact, s)
        assert np.max(np.abs(robot.difference(q_exact, q))) < 1e-9
        assert_close(dq, dq_exact, rtol=1e-7, atol=1e-8, what="interpolated q'")
        assert_close(ddq, ddq_exact, rtol=1e-5, atol=1e-6, what="interpolated q''")


def test_interpolated_nodes_are_within_the_tolerance_of_the_solved_ones(joint_path_case):
    dynamics, path, q_seed = joint_path_case
    s0, sf = dynamics.coords.s_range
    exact = compute_joint_path(dynamics, path.s, q_seed,
                               IKSettings(interpolation_tolerance=0.0))
    solved = path.solved.astype(bool)
    # 63-97 of the 401 nodes solved (the continuation over every 16th, then midpoints)
    assert exact.solved.all() and 0.1 < solved.mean() < 0.3
    scale = float(np.max(np.abs(exact.ddq)))
    # solved nodes: the same Newton solution from another guess
    assert np.max(np.abs(path.q[solved] - exact.q[solved])) < 1e-11
    assert np.max(np.abs(path.ddq[solved] - exact.ddq[solved])) < 1e-8 * scale
    # interpolated: q'' within the tolerance (relative to max |q''|) of IKSettings, 4e-6,
    # measured 6.4e-7 / 1.7e-6 / 1.2e-6; q' and q within h / 2 and h^2 / 8 of that
    # (q measured 2.1e-10 to 2.6e-10 rad)
    tolerance = IKSettings().interpolation_tolerance * scale
    assert np.max(np.abs(path.ddq - exact.ddq)) <= tolerance
    h = float(np.max(np.diff(path.s[solved])))
    assert np.max(np.abs(path.dq - exact.dq)) <= h / 2 * tolerance
    assert np.max(np.abs(path.q - exact.q)) <= h**2 / 8 * tolerance


def _planar2_with_joint2_limits(tmp_path, lower, upper):
    """planar2 from a copy of its URDF whose joint2 has the position limits (lower, upper)."""
    urdf = load_robot("planar2").urdf_path.read_text()
    wide = 'lower="-6.283185307179586" upper="6.283185307179586" effort="1"'
    assert urdf.count(wide) == 1
    path = tmp_path / "planar2_narrow.urdf"
    path.write_text(urdf.replace(wide, f'lower="{lower}" upper="{upper}" effort="1"'))
    return load_robot(path, tool_frame="tool")


def test_planar2_on_the_papers_circle_is_within_its_joint_limits():
    robot = load_robot("planar2")  # +-2 pi on both joints
    np.testing.assert_allclose(robot.model.upperPositionLimit, [2 * np.pi, 2 * np.pi])
    dynamics = PathDynamics(robot, PolarCircle([0.4, 0.0], 0.1))
    path = compute_joint_path(dynamics, np.linspace(0, 2 * np.pi, 201), [-0.5, 1.2])
    assert path.q[:, 1].max() == pytest.approx(2 * np.pi / 3)  # the elbow bends to 2.094 rad
    check_position_limits(robot, path.q, path.s)


def test_a_path_past_a_joint_limit_names_the_joint_the_limit_the_value_and_s(tmp_path):
    robot = _planar2_with_joint2_limits(tmp_path, -1.5, 1.5)
    dynamics = PathDynamics(robot, PolarCircle([0.4, 0.0], 0.1))
    s = np.linspace(0, 2 * np.pi, 201)
    expected = (r"drives joint 'joint2' past its upper position limit 1\.5: q = 1\.502\d* "
                r"at s = 1\.288\d* .*start from another configuration q")
    with pytest.raises(KinematicsError, match=expected) as info:
        compute_joint_path(dynamics, s, [-0.5, 1.2])
    assert info.value.s == pytest.approx(s[41])  # the first node past 1.5 rad


def test_lower_limits_are_checked_and_continuous_or_unlimited_joints_skipped(tmp_path):
    robot = _planar2_with_joint2_limits(tmp_path, 1.0, 3.0)
    with pytest.raises(KinematicsError, match=r"'joint2' past its lower position limit 1: "
                                              r"q = 0\.5 at s = 0\.2 \(configuration 2 of 3\)"):
        check_position_limits(robot, [[0.0, 1.0], [0.0, 2.0], [0.0, 0.5]], [0.0, 0.1, 0.2])
    check_position_limits(robot, [[0.0, 1.0 - 1e-12]], [0.0])  # within the IK round-off slack
    continuous = load_robot("kinova")  # joint 1 is continuous: (cos, sin) coordinates
    assert continuous.model.joints[1].nq == 2
    q = continuous.model.upperPositionLimit.copy()  # joint 2's upper limit, 5.46 rad
    q[:2] = [1.0, 0.0]
    check_position_limits(continuous, [q], [0.0])
    q[2] += 0.1
    with pytest.raises(KinematicsError, match=r"'j2s6s200_joint_2' past its upper"):
        check_position_limits(continuous, [q], [0.0])
    planar2 = load_robot("planar2")
    model = pin.Model(planar2.model)
    model.lowerPositionLimit = np.array([-np.inf, -2.0])
    model.upperPositionLimit = np.array([np.inf, 2.0])
    unlimited = RobotModel(model, name="planar2", urdf_path=planar2.urdf_path, tool_frame="tool")
    check_position_limits(unlimited, [[100.0, 1.9]], [0.0])  # joint1 has no limits
    with pytest.raises(KinematicsError, match=r"'joint2' past its lower position limit -2"):
        check_position_limits(unlimited, [[100.0, -2.1]], [0.0])


def test_a_finite_limit_is_checked_when_the_joints_other_side_is_unlimited():
    """Each finite limit bounds on its own: joint2 limited above only (a model built in
    code can have that) is still held to its upper limit."""
    planar2 = load_robot("planar2")
    model = pin.Model(planar2.model)
    model.lowerPositionLimit = np.array([-np.inf, -np.inf])
    model.upperPositionLimit = np.array([np.inf, 2.0])
    one_sided = RobotModel(model, name="planar2", urdf_path=planar2.urdf_path, tool_frame="tool")
    check_position_limits(one_sided, [[100.0, -50.0], [0.0, 2.0]], [0.0, 0.1])
    with pytest.raises(KinematicsError, match=r"'joint2' past its upper position limit 2: "
                                              r"q = 3 at s = 0\.1"):
        check_position_limits(one_sided, [[0.0, 1.0], [0.0, 3.0]], [0.0, 0.1])


def test_a_redundant_arm_without_null_rows_takes_the_least_squares_step():
    """Undamped Newton on planar3 (nv = 3, m = 2) without null rows: J2 is wide, so each
    step is the least-squares one, and the solve reaches the path."""
    dynamics = PathDynamics(load_robot("planar3"), PolarCircle([0.4, 0.0], 0.1))
    q = solve_ik(dynamics, 0.5, np.array([-0.6, 1.2, -0.6]), damped=True)
    q_again = solve_ik(dynamics, 0.5, q + 0.05)
    ps = dynamics.state(q_again, np.zeros(3), 0.5)
    assert np.abs(ps.x - dynamics.coords.x_desired).max() < 1e-9
    assert ps.s == pytest.approx(0.5, abs=1e-9)
    assert np.abs(q_again - q).max() > 1e-3  # another point of the self-motion manifold
