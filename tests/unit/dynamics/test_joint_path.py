"""Inverse kinematics along the path: accuracy, branch, exact derivatives, failures."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import KinematicsError, OperationalSpace, PolarCircle, load_robot
from pathtrack.dynamics import PathDynamics, compute_joint_path, solve_ik
from pathtrack.robot import difference
from tests._finite_diff import assert_close
from tests.unit.dynamics.systems import SYSTEMS, build_system


@pytest.fixture(params=sorted(SYSTEMS), scope="module")
def joint_path_case(request):
    dynamics, _, q_seed = build_system(request.param)
    s0, sf = dynamics.coords.s_range
    s_grid = np.linspace(s0, sf, 401)
    return dynamics, compute_joint_path(dynamics, s_grid, q_seed)


def test_every_node_is_on_the_path_to_1e_9(joint_path_case):
    dynamics, path = joint_path_case
    robot, coords = dynamics.robot, dynamics.coords
    worst = 0.0
    for s, q in zip(path.s, path.q, strict=True):
        y = robot.operational_point(q, coords.space)
        worst = max(worst, float(np.max(np.abs(difference(coords.space, coords.path_point(s), y)))))
    assert worst < 1e-9


def test_derivatives_match_finite_differences_of_the_ik(joint_path_case):
    dynamics, path = joint_path_case
    robot = dynamics.robot
    h = 1e-4
    for i in (3, 150, 333):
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
    with pytest.raises(KinematicsError, match=r"s = .* out of the arm's reach") as info:
        compute_joint_path(dynamics, np.linspace(-np.pi / 2, np.pi / 2, 101) + np.pi / 2 * 0,
                           [-0.3, 0.6])
    assert info.value.s is not None


def test_interpolation_between_nodes_matches_the_exact_ik(joint_path_case):
    dynamics, path = joint_path_case
    robot = dynamics.robot
    rng = np.random.default_rng(3)
    for s in rng.uniform(path.s[0], path.s[-1], 25):
        q, dq, ddq = path.evaluate(s, robot)
        q_exact = solve_ik(dynamics, s, q)
        dq_exact, ddq_exact = dynamics.joint_derivatives(q_exact, s)
        assert np.max(np.abs(robot.difference(q_exact, q))) < 1e-9
        assert_close(dq, dq_exact, rtol=1e-7, atol=1e-8, what="interpolated q'")
        assert_close(ddq, ddq_exact, rtol=1e-5, atol=1e-6, what="interpolated q''")
