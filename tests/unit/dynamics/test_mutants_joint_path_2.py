"""The joint path: more cases the mutation run found untested (issue 15).

Newton's exact-zero residual and its plain solve at a numerically singular seed; the
damped first node; the float64 grid; the nodes' derivatives taken on the path; the
solved nodes kept as solved; continuous joints skipped by the position limits.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import KinematicsError, OperationalSpace, PolarCircle, load_robot
from pathtrack.dynamics import IKSettings, PathDynamics, compute_joint_path
from pathtrack.dynamics.joint_path import _Nodes, check_position_limits, solve_ik_point
from pathtrack.paths import StraightLine
from pathtrack.robot import RobotModel

PLANAR = OperationalSpace.PLANAR
CENTER, RADIUS = [0.4, 0.0], 0.1
SEED = [-0.5, 1.2]


def _planar2_circle():
    return PathDynamics(load_robot("planar2"), PolarCircle(CENTER, RADIUS))


# ------------------------------------------------------------------ Newton
def test_a_zero_residual_meets_a_zero_tolerance():
    """The convergence test is ``residual <= tolerance``: a seed exactly on the target
    returns at once even with tolerance 0 (a strict test would step by 0 until it gives
    up)."""
    robot = load_robot("planar2")
    seed = np.array([0.3, 1.0])
    target = robot.operational_point(seed, PLANAR)  # the same kinematics: error exactly 0
    q = solve_ik_point(robot, PLANAR, target, seed, IKSettings(tolerance=0.0))
    np.testing.assert_array_equal(q, seed)


@pytest.mark.parametrize(
    ("seed", "elbow"),
    [
        ([0.3, 1e-15], 1.1102423),  # cond(J) 4.5e15: solve finite, lstsq would cut sigma_min
        ([0.0, -1e-17], -1.1102423),
    ],
)
def test_a_numerically_singular_square_seed_takes_the_plain_solve(seed, elbow):
    """A square J is solved directly while the solve is finite, even when lstsq's
    machine-precision cutoff would drop its smallest singular value: the clamped step
    then leaves the stretched arm on the elbow side of the seed's hair-thin bend (the
    least-squares step lands on the other branch)."""
    robot = load_robot("planar2")
    target = np.array([0.5, 0.1])
    q = solve_ik_point(robot, PLANAR, target, np.array(seed))
    assert np.max(np.abs(robot.operational_point(q, PLANAR) - target)) <= 1e-12
    assert q[1] == pytest.approx(elbow, abs=1e-6)


# ------------------------------------------------------------------ compute_joint_path
def test_the_first_node_is_solved_with_the_settings_damping():
    """The first node's solve is damped: damping 0.3 (above J's singular values) makes it
    converge only linearly, short of the tolerance after 60 iterations (residual
    5e-9), reached within 200; an undamped solve converges in a few iterations."""
    dynamics = _planar2_circle()
    with pytest.raises(KinematicsError, match="after 60 iterations") as info:
        compute_joint_path(dynamics, [0.0, 0.1, 0.2], SEED, IKSettings(damping=0.3))
    assert info.value.s == 0.0
    path = compute_joint_path(
        dynamics, [0.0, 0.1, 0.2], SEED, IKSettings(damping=0.3, max_iterations=200)
    )
    np.testing.assert_allclose(path.q[0], [-0.58568554, 1.17137109], atol=1e-8)


def test_a_float32_grid_is_computed_in_float64():
    """The grid is converted to float64 first: a float32 grid gives the same joint path as
    its float64 copy (float32 segment lengths and Hermite tau would move the
    interpolated q'' by 1.3e-8)."""
    dynamics = _planar2_circle()
    grid = np.linspace(0.1, 2.0, 65, dtype=np.float32)  # not dyadic: float32 round-off
    single = compute_joint_path(dynamics, grid, SEED)
    double = compute_joint_path(dynamics, grid.astype(float), SEED)
    assert not single.solved.all()
    np.testing.assert_array_equal(single.solved, double.solved)
    for a, b in ((single.q, double.q), (single.dq, double.dq), (single.ddq, double.ddq)):
        assert np.max(np.abs(a - b)) <= 1e-15


def test_the_nodes_derivatives_are_taken_at_the_path_point_not_the_tools():
    """A node's q', q'' use p = [x_d, s] (``on_path``), not the tool's point mapped to
    path coordinates: with a loose IK tolerance (1e-6) the two differ by 8e-9."""
    dynamics = _planar2_circle()
    settings = IKSettings(tolerance=1e-6, interpolation_tolerance=0.0)
    path = compute_joint_path(dynamics, np.linspace(0.0, 2.0, 17), SEED, settings)
    off_path = 0.0
    for q, s, dq, ddq in zip(path.q, path.s, path.dq, path.ddq, strict=True):
        expected = dynamics.joint_derivatives(q, s, on_path=True)
        assert np.max(np.abs(dq - expected[0])) <= 1e-15
        assert np.max(np.abs(ddq - expected[1])) <= 1e-15
        off_path = max(off_path, np.max(np.abs(dynamics.joint_derivatives(q, s)[0] - dq)))
    assert off_path > 1e-9  # measured 7.8e-9: the test can tell the two apart


def test_the_solved_nodes_keep_their_own_values(monkeypatch):
    """Only the unsolved nodes are interpolated: the solved ones keep q, q', q'' of their
    solve bit for bit (re-interpolating them moves q' and q'' by round-off, 1e-15 and
    5e-14)."""
    stored = {}
    original = _Nodes._solve

    def spy(self, i, guess):
        step = original(self, i, guess)
        stored[i] = (self.Q[i].copy(), self.dQ[i].copy(), self.ddQ[i].copy())
        return step

    monkeypatch.setattr(_Nodes, "_solve", spy)
    path = compute_joint_path(_planar2_circle(), np.linspace(0.0, 2.0, 65), SEED)
    solved = np.flatnonzero(path.solved)
    assert 2 < solved.size < 65 and sorted(stored) == solved.tolist()
    for j, values in enumerate((path.q, path.dq, path.ddq)):
        np.testing.assert_array_equal(values[solved], [stored[i][j] for i in solved])


def _cartesian_xy():
    """Two prismatic joints along x and y, the tool at their origin: y(q) = q, J = I."""
    model = pin.Model()
    parent = 0
    for k, joint in enumerate([pin.JointModelPX(), pin.JointModelPY()], start=1):
        parent = model.addJoint(parent, joint, pin.SE3.Identity(), f"joint{k}")
        model.appendBodyToJoint(
            parent, pin.Inertia(1.0, np.zeros(3), 1e-3 * np.eye(3)), pin.SE3.Identity()
        )
    model.addFrame(pin.Frame("tool", parent, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model.lowerPositionLimit = np.full(2, -10.0)
    model.upperPositionLimit = np.full(2, 10.0)
    return RobotModel.from_pinocchio(model, tool_frame="tool", torque_limits=[10.0, 10.0])


def test_an_exactly_interpolated_segment_is_not_split():
    """Halves are split only where their expected error *exceeds* the tolerance: a
    Cartesian arm on a straight line has q'' = 0 exactly (q'' tolerance 0) and its
    midpoints are interpolated exactly (error 0), so the refinement stops at the first
    level: every 4th node continued and the midpoints between them, 33 of 65."""
    dynamics = PathDynamics(_cartesian_xy(), StraightLine([0.0, 0.25], [1.0, 0.25]))
    path = compute_joint_path(dynamics, np.linspace(0.0, 1.0, 65), [0.0, 0.25])
    assert np.max(np.abs(path.ddq)) == 0.0
    np.testing.assert_array_equal(np.flatnonzero(path.solved), np.arange(0, 65, 2))
    np.testing.assert_allclose(path.q[:, 0], np.linspace(0.0, 1.0, 65), atol=1e-15)


# ------------------------------------------------------------------ position limits
def test_continuous_joints_are_not_checked_whatever_their_limits():
    """Only the coordinates of one-coordinate joints are checked: kinova's continuous
    joints 4 and 6, after revolute ones, are skipped even with limits that their unit
    (cos, sin) pairs break (checking from a joint's first coordinate to the end would
    catch them)."""
    kinova = load_robot("kinova")
    model = pin.Model(kinova.model)
    lower = model.lowerPositionLimit.copy()
    lower[[4, 8]] = 0.5  # joint 4's cos and joint 6's sin >= 0.5
    model.lowerPositionLimit = lower
    robot = RobotModel(
        model, name="kinova", urdf_path=kinova.urdf_path, tool_frame=kinova.tool_frame
    )
    q = pin.neutral(model)
    revolute = [2, 3, 6]
    q[revolute] = 0.5 * (model.lowerPositionLimit + model.upperPositionLimit)[revolute]
    q[4:6] = [0.0, 1.0]  # joint 4 at 90 degrees, joint 6 at 0: cos 0 and sin 0
    check_position_limits(robot, [q], [0.0])
    q[2] = model.lowerPositionLimit[2] - 1e-6  # a revolute joint still is
    with pytest.raises(KinematicsError, match="'j2s6s200_joint_2' past its lower"):
        check_position_limits(robot, [q], [0.0])
