"""ParametricTorqueRows built inside each test (a module fixture would hide its
constructor from all but the first test), and its minimum-time profile with and
without viscous friction (found by mutation testing, issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import PolarCircle
from pathtrack.dynamics import PathDynamics, compute_joint_path
from pathtrack.planning import solve_topp
from pathtrack.planning.parametric import ParametricTorqueRows
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings

CIRCLE = PolarCircle(center=[0.4, 0.0], radius=0.1)
N = 60


def _theta(robot):
    model = robot.model
    return np.concatenate([model.inertias[j].toDynamicParameters()
                           for j in range(1, model.njoints)])


@pytest.fixture(scope="module")
def joint_path(planar2):
    return compute_joint_path(PathDynamics(planar2, CIRCLE),
                              np.linspace(0.0, 2 * np.pi, N + 1), [-0.5, 1.2])


def test_rows_carry_the_joint_names_and_the_signs_of_the_tangent(planar2, joint_path):
    rows = ParametricTorqueRows(planar2, joint_path)
    assert rows.names == ("joint1", "joint2")
    assert rows.n_params == 20
    theta = _theta(planar2)
    a, b, c = rows.coefficients(theta)
    ineq = rows.inequalities(a, b, c, planar2.tau_min, planar2.tau_max)
    assert ineq.row_names == ("joint1", "joint2")
    # no margin by default: the bounds are the limits minus c (c = 0 here: no gravity)
    np.testing.assert_allclose(ineq.upper, planar2.tau_max - c, rtol=0, atol=1e-15)
    coulomb = np.array([0.2, 0.1])
    c_f = rows.coefficients(theta, coulomb=coulomb)[2]
    np.testing.assert_allclose(c_f - c, np.sign(joint_path.dq) * coulomb, rtol=0, atol=1e-15)


def test_viscous_reference_at_rest_is_floored_at_1e_9(planar2, joint_path):
    rows = ParametricTorqueRows(planar2, joint_path)
    theta = _theta(planar2)
    b0 = rows.coefficients(theta)[1]
    d = np.array([0.02, 0.01])
    b = rows.coefficients(theta, viscous=d, sd_ref=np.zeros(N + 1))[1]
    np.testing.assert_allclose(b - b0, joint_path.dq * d / 1e-9, rtol=1e-9)
    # no finite reference at all: the floor is 1, which leaves an infinite one infinite
    b_inf = rows.coefficients(theta, viscous=d, sd_ref=np.full(N + 1, np.inf))[1]
    np.testing.assert_array_equal(b_inf, b0)


def test_minimum_time_profile_without_friction_is_the_planners_node_profile(planar2, joint_path):
    rows = ParametricTorqueRows(planar2, joint_path)
    profile = rows.minimum_time_profile(_theta(planar2), planar2.tau_min, planar2.tau_max)
    planner = MinTimePlanner(PathDynamics(planar2, CIRCLE), PlannerSettings(
        grid_points=N, velocity_limits=False, interior_margin=False))
    reference = planner.plan_joint_path(joint_path).profile
    np.testing.assert_allclose(profile.x, reference.x, rtol=1e-9, atol=1e-12)
    assert profile.x[0] == 0.0 and profile.x[-1] == 0.0


def test_minimum_time_profile_with_viscous_friction_is_its_own_fixed_point(planar2, joint_path):
    rows = ParametricTorqueRows(planar2, joint_path)
    theta = _theta(planar2)
    d = np.array([0.3, 0.2])
    free = rows.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max)
    one = rows.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max, viscous=d,
                                    iterations=1)
    np.testing.assert_array_equal(one.x, free.x)  # one solve: no reference velocity yet
    # iterations below 1 still solve once
    zero = rows.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max, viscous=d,
                                     iterations=0)
    np.testing.assert_array_equal(zero.x, free.x)
    two = rows.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max, viscous=d,
                                    iterations=2)
    settled = rows.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max, viscous=d)
    assert settled.duration > free.duration * 1.03  # friction costs time: measured 1.042x
    more = rows.minimum_time_profile(theta, planar2.tau_min, planar2.tau_max, viscous=d,
                                     iterations=20)
    np.testing.assert_array_equal(more.x, settled.x)  # settled within the default 8
    # the returned profile's rows use its predecessor's velocity, and the duration settled
    a, b, c = rows.coefficients(theta, viscous=d, sd_ref=np.sqrt(settled.x))
    again = solve_topp(rows.s, rows.inequalities(a, b, c, planar2.tau_min, planar2.tau_max))
    assert again.duration == pytest.approx(settled.duration, rel=1e-5)
    assert abs(two.duration - settled.duration) > 1e-6 * settled.duration
    a, b, c = rows.coefficients(theta, viscous=d, sd_ref=np.sqrt(free.x))
    second = solve_topp(rows.s, rows.inequalities(a, b, c, planar2.tau_min, planar2.tau_max))
    np.testing.assert_array_equal(two.x, second.x)
