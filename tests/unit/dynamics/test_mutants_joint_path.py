"""The joint path: the cases the mutation run found untested (issue 15).

Newton's default, damping, least-squares fallback and error text; the settings and
null rows passed on; quintic Hermite segments of a continuous-joint arm and the sampled
speed factor; the continuation's stride and last node; the refinement's fallback and
halves; the closest configuration on the path; the position limits' boundary and text.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import KinematicsError, OperationalSpace, PolarCircle, load_robot
from pathtrack.dynamics import IKSettings, PathDynamics, compute_joint_path, solve_ik
from pathtrack.dynamics import joint_path as jp
from pathtrack.dynamics.joint_path import (
    POSITION_LIMIT_TOL,
    JointPath,
    _hermite,
    _Nodes,
    check_position_limits,
    closest_on_path,
    solve_ik_point,
)
from pathtrack.paths import StraightLine
from pathtrack.robot import RobotModel

PLANAR = OperationalSpace.PLANAR
CENTER, RADIUS = [0.4, 0.0], 0.1
Q3 = np.array([-0.6, 1.2, -0.6])  # planar3's seed, off the circle
LOOSE = IKSettings(interpolation_tolerance=1.0, interpolation_q_tolerance=1.0)


def _planar2_circle():
    return PathDynamics(load_robot("planar2"), PolarCircle(CENTER, RADIUS))


def _planar3_circle():
    return PathDynamics(load_robot("planar3"), PolarCircle(CENTER, RADIUS))


def _near_stretched(robot):
    """A target of planar2 with its elbow bent by 0.1 rad (|J|'s smaller singular value
    0.0134) and a seed 0.05 rad off it."""
    q = np.array([-0.05, 0.1])
    return robot.operational_point(q, PLANAR), np.array([-0.05, 0.15])


# ------------------------------------------------------------------ Newton
def test_the_default_newton_is_undamped_and_fast_near_a_singularity():
    # guards the default damped=False of solve_ik and solve_ik_point: damped least
    # squares with lambda = sigma_min converges only linearly (halving) there
    dynamics = _planar2_circle()
    robot = dynamics.robot
    target, seed = _near_stretched(robot)
    settings = IKSettings(max_iterations=8, damping=0.0134)  # undamped: 6 iterations
    q = solve_ik_point(robot, PLANAR, target, seed, settings)
    assert np.max(np.abs(robot.operational_point(q, PLANAR) - target)) <= 1e-12
    with pytest.raises(KinematicsError, match="after 8 iterations"):
        solve_ik_point(robot, PLANAR, target, seed, settings, damped=True)
    x = dynamics.coords.to_path(target)[:-1]  # the same target as path coordinates at s = 0
    q = solve_ik(dynamics, 0.0, seed, settings, x=x)
    assert np.max(np.abs(robot.operational_point(q, PLANAR) - target)) <= 1e-12
    with pytest.raises(KinematicsError, match="after 8 iterations"):
        solve_ik(dynamics, 0.0, seed, settings, x=x, damped=True)


def test_damped_newton_converges_at_the_rate_its_damping_sets():
    # lambda^2 = sigma_min^2 halves the error in the near-singular direction per
    # iteration: measured 31 iterations (lambda^2 = 2 lambda: > 300; lambda^3: 7)
    robot = load_robot("planar2")
    target, seed = _near_stretched(robot)
    q = solve_ik_point(robot, PLANAR, target, seed,
                       IKSettings(max_iterations=40, damping=0.0134), damped=True)
    assert np.max(np.abs(robot.operational_point(q, PLANAR) - target)) <= 1e-12
    with pytest.raises(KinematicsError, match="after 20 iterations"):
        solve_ik_point(robot, PLANAR, target, seed,
                       IKSettings(max_iterations=20, damping=0.0134), damped=True)


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_a_singular_seed_falls_back_to_the_least_squares_step():
    robot = load_robot("planar2")
    target = np.array([0.5, 0.1])
    # q = 0: the arm stretched, J singular, the plain solve not finite
    q = solve_ik_point(robot, PLANAR, target, np.zeros(2))
    assert np.max(np.abs(robot.operational_point(q, PLANAR) - target)) <= 1e-12
    assert q[1] == pytest.approx(1.1102423, abs=1e-6)  # the elbow-up branch, 1.11 rad


def test_an_integer_seed_already_on_the_target_comes_back_as_floats():
    robot = load_robot("planar2")
    q = solve_ik_point(robot, PLANAR, np.array([0.6, 0.0]), [0, 0])  # y(0, 0) = (0.6, 0)
    assert q.dtype == np.float64
    np.testing.assert_array_equal(q, [0.0, 0.0])


def test_a_heading_error_across_pi_is_wrapped():
    # the seed's heading is 3.1 rad, the target's 3.18 - 2 pi: unwrapped, the error would be
    # 6.2 rad and Newton would turn the arm by a full turn
    robot = load_robot("planar3")
    heading = OperationalSpace.PLANAR_HEADING
    q_target = np.array([0.3, 1.0, 1.88])
    target = robot.operational_point(q_target, heading)
    assert target[2] == pytest.approx(3.18 - 2 * np.pi, abs=1e-12)
    q = solve_ik_point(robot, heading, target, np.array([0.3, 1.0, 1.8]))
    np.testing.assert_allclose(q, q_target, atol=1e-10)


def test_the_settings_reach_the_solve():
    dynamics = _planar2_circle()
    seed = solve_ik(dynamics, 0.5, np.array([-0.5, 1.2])) + 0.1
    with pytest.raises(KinematicsError, match=r"after 1 iterations"):
        solve_ik(dynamics, 0.5, seed, IKSettings(max_iterations=1))


def test_the_failure_names_s_the_target_and_the_likely_causes():
    dynamics = _planar2_circle()
    robot = dynamics.robot
    far = np.array([0.123456789, 0.7])  # 0.71 m: beyond planar2's 0.6 m reach
    with pytest.raises(KinematicsError, match=r"target at s = 0\.25: residual") as info:
        solve_ik_point(robot, PLANAR, far, np.array([0.3, 0.5]), s=0.25)
    assert info.value.s == 0.25
    message = (r"^inverse kinematics did not reach the target: residual .* after 60 "
               r"iterations; the point \[0\.1235 0\.7   \] is probably out of the arm's "
               r"reach or at a singular configuration$")
    with pytest.raises(KinematicsError, match=message) as info:
        solve_ik_point(robot, PLANAR, far, np.array([0.3, 0.5]))
    assert info.value.s is None
    with pytest.raises(KinematicsError, match=r"residual inf after 0 iterations"):
        solve_ik_point(robot, PLANAR, far, np.array([0.3, 0.5]), IKSettings(max_iterations=0))
    # through solve_ik: the path's s
    with pytest.raises(KinematicsError, match=r"at s = 0\.5: residual") as info:
        solve_ik(dynamics, 0.5, np.array([0.3, 0.5]), x=[0.5])  # 0.5 m from the centre
    assert info.value.s == 0.5


def test_null_rows_hold_a_redundant_arms_null_space_coordinates():
    dynamics = _planar3_circle()
    path = compute_joint_path(dynamics, [0.0, 0.5], Q3)
    C, q0 = path.null_constraint
    seed = path.q[1] + np.array([0.05, -0.1, 0.2])
    for q in (solve_ik(dynamics, 0.5, seed, null_rows=(C, q0)),
              solve_ik_point(dynamics.robot, PLANAR, dynamics.coords.path_point(0.5), seed,
                             null_rows=(C, q0))):
        assert np.max(np.abs(C @ (q - q0))) <= 1e-12
        np.testing.assert_allclose(q, path.q[1], atol=1e-10)
    # without them the (damped) least-squares step leaves them near the seed's
    q = solve_ik(dynamics, 0.5, seed, damped=True)
    assert np.max(np.abs(C @ (q - q0))) > 0.01  # measured 0.21


# ------------------------------------------------------------------ JointPath
def _continuous_segment():
    """kinova (continuous joints 1, 4, 6: nq 9, nv 6) on one segment of unit length whose
    tangent offset is tau v: q' = v, q'' = 0."""
    robot = load_robot("kinova")
    q0 = pin.neutral(robot.model)
    v = np.array([0.3, -0.2, 0.1, 0.5, -0.4, 0.25])
    q1 = robot.integrate(q0, v)
    path = JointPath(s=np.array([0.0, 1.0]), q=np.array([q0, q1]), dq=np.array([v, v]),
                     ddq=np.zeros((2, 6)))
    return robot, path, q0, v


def test_a_continuous_joint_segment_uses_the_robots_tangent_step():
    robot, path, q0, v = _continuous_segment()
    C = path.monomials(robot)
    np.testing.assert_allclose(C[0], np.vstack([v, np.zeros((4, 6))]), atol=1e-12)
    np.testing.assert_allclose(path.max_speed_factor(robot)[0], np.abs(v), atol=1e-12)
    q, dq, ddq = path.evaluate(0.4, robot)
    np.testing.assert_allclose(robot.difference(robot.integrate(q0, 0.4 * v), q), 0.0,
                               atol=1e-12)
    np.testing.assert_allclose(dq, v, atol=1e-12)
    np.testing.assert_allclose(ddq, 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="needs the robot when nq != nv"):
        path.monomials()


def test_the_speed_factor_is_the_largest_slope_at_ten_samples():
    # one joint, s in [0, 2], q 0 -> 1 with q' = 0 at both ends and q'' = (4, -7): the
    # slope peaks inside, between samples, so 8 interior samples (10 in all) are pinned
    path = JointPath(s=np.array([0.0, 2.0]), q=np.array([[0.0], [1.0]]),
                     dq=np.zeros((2, 1)), ddq=np.array([[4.0], [-7.0]]))
    _, dq, _ = path.evaluate_many(np.linspace(0.0, 2.0, 10))
    expected = float(np.max(np.abs(dq)))
    _, dense, _ = path.evaluate_many(np.linspace(0.0, 2.0, 2001))
    assert float(np.max(np.abs(dense))) - expected > 1e-4  # between samples: measured 0.042
    assert path.max_speed_factor()[0, 0] == pytest.approx(expected, rel=1e-13)
    _, dq, _ = path.evaluate_many(np.linspace(0.0, 2.0, 6))
    assert path.max_speed_factor(samples=4)[0, 0] == pytest.approx(np.max(np.abs(dq)),
                                                                   rel=1e-13)


# ------------------------------------------------------------------ compute_joint_path
def test_an_integer_grid_gives_float_nodes_and_a_single_node_grid_one_node():
    dynamics = _planar2_circle()
    path = compute_joint_path(dynamics, [0, 1, 2], [-0.5, 1.2])
    assert path.s.dtype == np.float64
    np.testing.assert_array_equal(path.s, [0.0, 1.0, 2.0])
    single = compute_joint_path(dynamics, [0.5], [-0.5, 1.2])
    assert single.num_nodes == 1 and single.solved.all()
    y = dynamics.robot.operational_point(single.q[0], PLANAR)
    assert np.max(np.abs(y - dynamics.coords.path_point(0.5))) <= 1e-12


@pytest.mark.parametrize(("segments", "solved"), [
    (63, 64),  # 63 // 4 < 16: every 2nd node continued, every other a first-level midpoint
    (64, 33),  # 64 // 4 = 16: every 4th continued, the midpoints between them solved
    (65, 34),  # every 4th and the last (65 is not a multiple of 4)
])
def test_the_continuation_stride_leaves_at_least_16_segments(segments, solved):
    # tolerances so loose that no segment is split below the first level: the solved
    # nodes show the stride (guards the stride loop and the last coarse node)
    dynamics = _planar2_circle()
    grid = np.linspace(0.0, 2.0, segments + 1)
    path = compute_joint_path(dynamics, grid, [-0.5, 1.2], LOOSE)
    assert int(path.solved.sum()) == solved
    assert path.solved[-1]
    if segments == 64:
        np.testing.assert_array_equal(np.flatnonzero(path.solved), np.arange(0, 65, 2))
    y = dynamics.robot.operational_point(path.q[-1], PLANAR)
    assert np.max(np.abs(y - dynamics.coords.path_point(2.0))) <= 1e-12


def test_a_tight_tolerance_splits_every_half_down_to_single_nodes():
    dynamics = _planar2_circle()
    tight = IKSettings(interpolation_tolerance=1e-15, interpolation_q_tolerance=1e-15)
    path = compute_joint_path(dynamics, np.linspace(0.0, 2.0, 65), [-0.5, 1.2], tight)
    assert path.solved.all()


def test_a_grid_beyond_the_paths_domain_is_a_kinematics_error_naming_s():
    dynamics = PathDynamics(load_robot("planar2"),
                            StraightLine([0.3, 0.1], [0.5, 0.1], extension=0.05))
    with pytest.raises(KinematicsError, match=r"leaves the domain of its coordinates: s = 0\.4 "
                                              r"m is outside") as info:
        compute_joint_path(dynamics, [0.1, 0.4], [-0.5, 1.2])
    assert info.value.s == pytest.approx(0.4)


def test_the_result_is_read_only_and_a_square_arm_has_no_null_rows():
    path = compute_joint_path(_planar2_circle(), np.linspace(0.0, 1.0, 5), [-0.5, 1.2])
    with pytest.raises(ValueError, match="read-only"):
        path.solved[0] = False
    assert path.null_rows is None and path.null_constraint is None


def test_the_first_nodes_solve_uses_the_callers_settings():
    dynamics = _planar2_circle()
    settings = IKSettings(max_iterations=2)
    with pytest.raises(KinematicsError, match="after 2 iterations") as info:
        compute_joint_path(dynamics, [0.0, 0.1, 0.2], [0.3, 0.4], settings)
    assert info.value.s == 0.0  # the damped solve of the first node, from far


def test_a_redundant_first_node_is_the_closest_to_the_seed_at_the_first_s(monkeypatch):
    dynamics = _planar3_circle()
    seen = []
    original = jp.closest_on_path

    def spy(*args, **kwargs):
        seen.append((args[1], (args[4:] + tuple(kwargs.values()))))
        return original(*args, **kwargs)

    monkeypatch.setattr(jp, "closest_on_path", spy)
    settings = IKSettings(max_step=0.4)
    path = compute_joint_path(dynamics, [0.0, 0.5], Q3, settings)
    assert seen == [(0.0, (settings,))]
    _, J = dynamics.robot.tool_point_and_jacobian(path.q[0], PLANAR)
    null = np.linalg.svd(J)[2][2:]
    # measured 7.9e-12; the closest point at s = 0.5 held at s = 0: 0.008
    assert np.max(np.abs(null @ (path.q[0] - Q3))) <= 1e-10


# ------------------------------------------------------------------ _Nodes
def test_the_jump_check_measures_the_step_from_node_a_to_node_b():
    dynamics = _planar2_circle()
    nodes = _Nodes(dynamics, np.array([1.0, 1.1]), IKSettings())
    nodes.dQ[0] = [1.0, 0.0]  # predicted step 0.1 rad: allowance 0.05
    nodes._check_jump(0, 1, np.array([0.0, 0.049]))
    with pytest.raises(KinematicsError, match=r"jumped between s = 1 and s = 1\.1 ") as info:
        nodes._check_jump(0, 1, np.array([0.0, 0.051]))
    assert info.value.s == pytest.approx(1.1)


def test_a_two_node_continuation_step_is_halved_where_tangents_disagree(monkeypatch):
    # every tangent check failing: each continuation step is halved down to one node, so
    # every node is solved (a 2-node step without the check would leave odd nodes)
    monkeypatch.setattr(_Nodes, "_tangents_agree", lambda self, a, b: False)
    path = compute_joint_path(_planar2_circle(), np.linspace(0.0, 2.0, 65), [-0.5, 1.2],
                              LOOSE)
    assert path.solved.all()


def test_the_node_by_node_fallback_stops_at_the_segment_and_meets_its_right_node(monkeypatch):
    calls = []
    original = _Nodes._check_jump

    def check_jump(self, a, b, correction):
        calls.append((a, b))
        if (a, b) == (0, 2) and calls.count((0, 2)) == 1:  # the first midpoint "jumped"
            raise KinematicsError("a planted jump", s=float(self.s[b]))
        return original(self, a, b, correction)

    monkeypatch.setattr(_Nodes, "_check_jump", check_jump)
    path = compute_joint_path(_planar2_circle(), np.linspace(0.0, 2.0, 65), [-0.5, 1.2],
                              LOOSE)
    # segment (0, 4) followed node by node: 1, 2, 3; then node 3 checked against node 4
    assert path.solved[:5].all() and not path.solved[5] and path.solved[6]
    assert calls[calls.index((0, 2)) + 1:][:4] == [(0, 1), (1, 2), (2, 3), (3, 4)]


def test_the_first_levels_parents_are_the_pairs_interpolation_errors():
    dynamics = _planar2_circle()
    grid = np.linspace(0.0, 2.0, 65)
    nodes = _Nodes(dynamics, grid, IKSettings())
    nodes.start(np.array([-0.5, 1.2]))
    coarse = list(range(0, 65, 4))
    for a, b in zip(coarse[:-1], coarse[1:], strict=True):
        nodes.follow(a, b)
    segments = nodes.coarse_segments(coarse)
    assert [segment[:2] for segment in segments] == list(zip(coarse[:-1], coarse[1:],
                                                             strict=True))
    # the pair (0, 4), (4, 8): the errors at node 4 of the segment (0, 8)
    k = [0, 8]
    q, _, ddq = _hermite(grid[k[:1]], nodes.Q[k[:1]], nodes.dQ[k[:1]], nodes.ddQ[k[:1]],
                         grid[k[1:]], nodes.Q[k[1:]], nodes.dQ[k[1:]], nodes.ddQ[k[1:]],
                         grid[[4]], None)
    expected = (np.max(np.abs(nodes.ddQ[4] - ddq[0])), np.max(np.abs(nodes.Q[4] - q[0])))
    assert expected[1] > 1e-9  # measured 2.1e-8 rad: a parent worth measuring
    for segment in segments[:2]:
        assert segment[2] == pytest.approx(expected, rel=1e-9)
    assert nodes.scale == pytest.approx(np.max(np.abs(nodes.ddQ[coarse])), rel=1e-15)


def _planar2_continuous():
    """planar2 with continuous joints (nq 4, nv 2), as in test_joint_path_interpolation."""
    model = pin.Model()
    parent = 0
    for k, (offset, mass) in enumerate([(0.0, 1.0), (0.3, 0.5)], start=1):
        placement = pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0]))
        parent = model.addJoint(parent, pin.JointModelRUBZ(), placement, f"joint{k}")
        model.appendBodyToJoint(parent, pin.Inertia(mass, np.array([0.15, 0.0, 0.0]),
                                                    np.diag([1e-4, mass * 0.0075, mass * 0.0075])),
                                pin.SE3.Identity())
    model.addFrame(pin.Frame("tool", parent, pin.SE3(np.eye(3), np.array([0.3, 0, 0])),
                             pin.FrameType.OP_FRAME))
    return RobotModel.from_pinocchio(model, tool_frame="tool", torque_limits=[2.0, 1.0])


def test_a_continuous_joint_arms_parent_error_is_a_tangent_difference():
    # the q error at a pair's middle node is measured in the tangent space (radians), not
    # as a difference of (cos, sin) coordinates
    robot = _planar2_continuous()
    dynamics = PathDynamics(robot, PolarCircle(CENTER, RADIUS))
    grid = np.linspace(0.0, 2.0, 65)
    nodes = _Nodes(dynamics, grid, IKSettings())
    nodes.start(np.array([np.cos(-0.5), np.sin(-0.5), np.cos(1.2), np.sin(1.2)]))
    coarse = list(range(0, 65, 4))
    for a, b in zip(coarse[:-1], coarse[1:], strict=True):
        nodes.follow(a, b)
    segments = nodes.coarse_segments(coarse)
    k = [0, 8]
    q, _, _ = _hermite(grid[k[:1]], nodes.Q[k[:1]], nodes.dQ[k[:1]], nodes.ddQ[k[:1]],
                       grid[k[1:]], nodes.Q[k[1:]], nodes.dQ[k[1:]], nodes.ddQ[k[1:]],
                       grid[[4]], robot)
    expected = np.max(np.abs(robot.difference(q[0], nodes.Q[4])))
    assert expected > 1e-9  # measured 2.1e-8 rad
    assert segments[0][2][1] == pytest.approx(expected, rel=1e-6)


# ------------------------------------------------------------------ closest_on_path
def test_closest_on_path_reaches_the_closest_configuration_in_clamped_steps():
    dynamics = _planar3_circle()
    robot = dynamics.robot
    q_on = solve_ik(dynamics, 0.5, Q3, damped=True)  # on the path, 0.09 rad from the closest
    q = closest_on_path(dynamics, 0.5, Q3, q_on)
    _, J = robot.tool_point_and_jacobian(q, PLANAR)
    null = np.linalg.svd(J)[2][2:]
    assert np.max(np.abs(null @ (q - Q3))) <= 1e-10  # measured 1.3e-11; the seed's 0.09
    assert np.max(np.abs(robot.operational_point(q, PLANAR)
                         - dynamics.coords.path_point(0.5))) <= 1e-12
    # steps of at most 0.005 rad: settles within 4 x 8 = 32 iterations but not 4 x 7
    # (measured; guards the clamp and the 4 x max_iterations budget)
    slow = closest_on_path(dynamics, 0.5, Q3, q_on, IKSettings(max_step=0.005, max_iterations=8))
    np.testing.assert_allclose(slow, q, atol=1e-9)
    with pytest.raises(KinematicsError, match="did not settle"):
        closest_on_path(dynamics, 0.5, Q3, q_on, IKSettings(max_step=0.005, max_iterations=7))


def test_closest_on_path_that_does_not_settle_names_s_and_the_remedy():
    dynamics = _planar3_circle()
    message = (r"^the configuration on the path closest to the start configuration did not "
               r"settle at s = 0\.5 \(last step inf rad\); the arm may be near a singularity "
               r"there: start from another configuration q$")
    with pytest.raises(KinematicsError, match=message) as info:
        closest_on_path(dynamics, 0.5, Q3, Q3, IKSettings(max_iterations=0))
    assert info.value.s == 0.5


# ------------------------------------------------------------------ position limits
def _planar2_limited(lower, upper):
    planar2 = load_robot("planar2")
    model = pin.Model(planar2.model)
    model.lowerPositionLimit = np.array(lower, dtype=float)
    model.upperPositionLimit = np.array(upper, dtype=float)
    return RobotModel(model, name="planar2", urdf_path=planar2.urdf_path, tool_frame="tool")


def test_the_first_joint_is_checked_and_the_message_names_the_remedies():
    robot = load_robot("planar2")  # +-2 pi
    message = (r"'joint1' past its upper position limit 6\.28319: q = 7 at s = 0\.3 "
               r"\(configuration 1 of 2\); start from another configuration q \(another IK "
               r"branch\), move the path, or widen the joint's limits in the URDF$")
    with pytest.raises(KinematicsError, match=message):
        check_position_limits(robot, [[0.0, 0.0], [7.0, 0.0]], [0.0, 0.3])


def test_a_joint_exactly_at_its_limit_plus_the_slack_passes():
    robot = _planar2_limited([-1.0, 1.0], [1.0, 2.0])
    check_position_limits(robot, [[0.0, 1.0 - POSITION_LIMIT_TOL],
                                  [0.0, 2.0 + POSITION_LIMIT_TOL]], [0.0, 0.1])
    with pytest.raises(KinematicsError, match="upper position limit 2"):
        check_position_limits(robot, [[0.0, 2.0 + 2 * POSITION_LIMIT_TOL]], [0.0])
    assert math.isclose(POSITION_LIMIT_TOL, 1e-9)
