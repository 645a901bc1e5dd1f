"""The joint path's interpolation between solved nodes: its error estimates and step control.

`compute_joint_path` solves a subset of the grid and interpolates the rest (see its
docstring); these tests pin the rules that choose the subset: the expected error of a
segment's halves, the tangent check of the continuation, the jump check, and the
tolerances met on paths the rules were not tuned on.
"""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import KinematicsError, PolarCircle, load_robot
from pathtrack.dynamics import IKSettings, PathDynamics, compute_joint_path
from pathtrack.dynamics.joint_path import _halves_error, _Nodes
from pathtrack.paths import FrenetCurve, StraightLine
from tests.unit.dynamics.systems import build_system


@pytest.mark.parametrize(("error", "parent", "smooth", "expected"), [
    (1.0, None, 16.0, 0.5),  # no parent: two orders below smooth (ratio 4), x2 to spare
    (1.0, None, 32.0, 2.0 / 8.0),
    (1.0, 8.0, 16.0, 0.25),  # the ratio seen from the parent
    (1.0, 100.0, 16.0, 0.125),  # at most the smooth ratio
    (1.0, 100.0, 32.0, 2.0 / 32.0),
    (1.0, 1.5, 16.0, 1.0),  # at least 2: an error that hardly shrinks
    (1.0, 0.5, 16.0, 1.0),  # one that grew
    (0.0, 3.0, 16.0, 0.0),  # exact: nothing to expect
    (0.25, 1.0, 16.0, 0.125),
])
def test_the_halves_error_follows_the_ratio_measured_from_the_parent(error, parent, smooth,
                                                                     expected):
    assert _halves_error(error, parent, smooth) == pytest.approx(expected, rel=1e-15)


def _nodes_with_tangents(da, db):
    dynamics, _, _ = build_system("planar2-polar")
    nodes = _Nodes(dynamics, np.linspace(0.0, 1.0, 5), IKSettings())
    nodes.dQ[0], nodes.dQ[4] = da, db
    return nodes


@pytest.mark.parametrize(("angle_deg", "stretch", "agree"), [
    (0.0, 1.0, True), (24.0, 1.0, True), (26.5, 1.0, False), (90.0, 1.0, False),
    (0.0, 1.24, True), (0.0, 1.26, False), (0.0, 0.81, True), (0.0, 0.79, False),
    (180.0, 1.0, False),
])
def test_a_long_continuation_step_needs_tangents_that_agree(angle_deg, stretch, agree):
    """q' may turn by less than 25.8 deg (cos >= 0.9) and stretch by 0.8-1.25 between the
    two ends of a continuation step longer than one node."""
    a = np.radians(angle_deg)
    nodes = _nodes_with_tangents(np.array([2.0, 0.0]),
                                 2.0 * stretch * np.array([np.cos(a), np.sin(a)]))
    assert nodes._tangents_agree(0, 4) is agree


def test_the_jump_check_allows_half_the_predicted_step():
    nodes = _nodes_with_tangents(np.array([3.0, 4.0]), np.array([3.0, 4.0]))  # |q'| = 5
    step = 5.0 * 0.25  # |q'| times the s between nodes 0 and 1
    nodes._check_jump(0, 1, np.array([0.0, 0.5 * step]))  # on the allowance: passes
    with pytest.raises(KinematicsError, match=r"jumped between s = 0 and s = 0\.25 \(\|dq\| "
                                              r"0\.625 rad against a predicted 1\.25 rad\)"):
        nodes._check_jump(0, 1, np.array([0.0, 0.5 * step + 2e-6]))


@pytest.mark.parametrize("name", ["planar2-polar", "planar3-heading-frenet",
                                  "ur5-pose-cylindrical"])
def test_every_tolerance_is_met_and_a_looser_one_solves_no_more_nodes(name):
    dynamics, _, q_seed = build_system(name)
    s0, sf = dynamics.coords.s_range
    grid = np.linspace(s0, sf, 801)
    exact = compute_joint_path(dynamics, grid, q_seed, IKSettings(interpolation_tolerance=0.0))
    scale = float(np.max(np.abs(exact.ddq)))
    counts = []
    for tolerance in (1e-7, 1e-6, 1e-5, 1e-4):
        # q'' alone (q left free), then q alone
        path = compute_joint_path(dynamics, grid, q_seed, IKSettings(
            interpolation_tolerance=tolerance, interpolation_q_tolerance=1.0))
        assert np.max(np.abs(path.ddq - exact.ddq)) <= tolerance * scale
        counts.append(int(path.solved.sum()))
        q_only = compute_joint_path(dynamics, grid, q_seed, IKSettings(
            interpolation_tolerance=1.0, interpolation_q_tolerance=tolerance * 1e-3))
        assert np.max(np.abs(q_only.q - exact.q)) <= tolerance * 1e-3
    assert counts == sorted(counts, reverse=True) and counts[0] > counts[-1], counts


def test_a_first_level_pair_gives_its_halves_the_ratio_of_a_smooth_path():
    """On the paper's circle (smooth) the error of the interpolation over a pair of
    continuation segments, at their shared node, is about 16x that of one segment at its
    midpoint (O(h^4) in q''): the parents the coarse pairs give are the right scale."""
    dynamics, _, q_seed = build_system("planar2-polar")
    grid = np.linspace(*dynamics.coords.s_range, 1025)
    nodes = _Nodes(dynamics, grid, IKSettings())
    nodes.start(q_seed)
    coarse = list(range(0, 1025, 64))
    for a, b in zip(coarse[:-1], coarse[1:], strict=True):
        nodes.follow(a, b)
    segments = nodes.coarse_segments(coarse)
    assert [segment[:2] for segment in segments] == list(zip(coarse[:-1], coarse[1:],
                                                             strict=True))
    assert all(parent is not None for *_, parent in segments)  # 16 segments: 8 pairs
    assert segments[0][2] == segments[1][2] != segments[2][2]
    nodes.scale = float(np.max(np.abs(nodes.ddQ[nodes.solved])))
    halves = nodes.refine(segments)  # the midpoints of the 64-node segments, measured
    assert halves  # at 4e-6 these need another level
    ratios = [parent[0] / child[0] for (_, _, parent), (_, _, child)
              in zip(segments, halves[::2], strict=True)]
    # measured 3.7 to 34.5, median 14.5 (the asymptotic 16 is not reached everywhere:
    # why the rule takes the measured ratio, capped at 16)
    assert 2.0 < min(ratios) and 10.0 < float(np.median(ratios)) < 20.0


def test_an_odd_continuation_segment_has_no_parent():
    dynamics, _, q_seed = build_system("planar2-polar")
    grid = np.linspace(*dynamics.coords.s_range, 101)
    nodes = _Nodes(dynamics, grid, IKSettings())
    nodes.start(q_seed)
    coarse = [0, 32, 64, 96, 100]
    for a, b in zip(coarse[:-1], coarse[1:], strict=True):
        nodes.follow(a, b)
    parents = [parent for *_, parent in nodes.coarse_segments(coarse)]
    assert parents[0] is not None and parents[0] == parents[1] and parents[2] == parents[3]
    # the pair (64, 96, 100) is uneven: no parent for either segment
    nodes2 = _Nodes(dynamics, grid, IKSettings())
    nodes2.start(q_seed)
    for a, b in zip([0, 32, 96], [32, 96, 100], strict=True):
        nodes2.follow(a, b)
    assert [parent is None for *_, parent in nodes2.coarse_segments([0, 32, 96, 100])] == \
        [True, True, True]


def test_a_line_beside_the_base_stays_on_one_elbow_branch():
    """planar2's elbow folds where a line passes 1 mm from the base (joint 1 turns by 3
    rad over 20 mm): a continuation over 32 nodes crossed to the other branch there
    before the tangent check. Now the interpolated path is the all-solved one."""
    robot = load_robot("planar2")
    dynamics = PathDynamics(robot, StraightLine([0.3, 0.001], [-0.3, 0.001]))
    grid = np.linspace(*dynamics.coords.s_range, 1001)
    exact = compute_joint_path(dynamics, grid, [0.0, 0.5], IKSettings(interpolation_tolerance=0))
    path = compute_joint_path(dynamics, grid, [0.0, 0.5])
    assert np.max(np.abs(path.q - exact.q)) < 1e-8  # measured 3.2e-10 rad
    solved = np.flatnonzero(path.solved)
    assert np.all(np.isin(np.arange(480, 515), solved))  # every node through the fold
    assert 100 < solved.size < 250  # measured 149 of 1001


def test_a_closed_frenet_curve_interpolates_across_its_seam():
    """A closed curve (a figure-eight through its waypoints) with the paper's arm: the
    interpolated joint path closes and meets its tolerances like the open ones."""
    robot = load_robot("planar2")
    waypoints = [[0.4, 0.0], [0.46, 0.05], [0.5, 0.0], [0.46, -0.05], [0.4, 0.0],
                 [0.34, 0.05], [0.3, 0.0], [0.34, -0.05]]
    dynamics = PathDynamics(robot, FrenetCurve(waypoints, closed=True))
    grid = np.linspace(*dynamics.coords.s_range, 801)
    exact = compute_joint_path(dynamics, grid, [-0.5, 1.2], IKSettings(interpolation_tolerance=0))
    path = compute_joint_path(dynamics, grid, [-0.5, 1.2])
    scale = float(np.max(np.abs(exact.ddq)))
    assert np.max(np.abs(path.ddq - exact.ddq)) <= IKSettings().interpolation_tolerance * scale
    assert np.max(np.abs(path.q - exact.q)) <= IKSettings().interpolation_q_tolerance
    assert np.max(np.abs(path.q[-1] - path.q[0])) < 1e-9
    assert path.solved.sum() < 0.5 * grid.size


@pytest.mark.parametrize("field", ["interpolation_tolerance", "interpolation_q_tolerance"])
@pytest.mark.parametrize("value", [-1e-6, float("nan")])
def test_a_negative_or_nan_interpolation_tolerance_is_refused(field, value):
    with pytest.raises(ValueError, match=rf"IKSettings\.{field} must be >= 0 \(0 solves every "
                                         r"node\), got"):
        IKSettings(**{field: value})


def test_either_tolerance_zero_solves_every_node():
    robot = load_robot("planar2")
    dynamics = PathDynamics(robot, PolarCircle([0.4, 0.0], 0.1))
    grid = np.linspace(0.0, 2 * np.pi, 201)
    for settings in (IKSettings(interpolation_tolerance=0.0),
                     IKSettings(interpolation_q_tolerance=0.0)):
        assert not settings.interpolates
        assert compute_joint_path(dynamics, grid, [-0.5, 1.2], settings).solved.all()
    assert IKSettings().interpolates
    assert not compute_joint_path(dynamics, grid, [-0.5, 1.2]).solved.all()


def test_a_midpoint_far_from_its_guess_makes_the_segment_follow_node_by_node(monkeypatch):
    """Where a midpoint lands far from its interpolated guess (another branch near), the
    segment is solved by continuation node by node: the result is the all-solved path and
    every node of that segment is solved."""
    dynamics, _, q_seed = build_system("planar2-polar")
    grid = np.linspace(*dynamics.coords.s_range, 401)
    exact = compute_joint_path(dynamics, grid, q_seed, IKSettings(interpolation_tolerance=0))
    original_refine, original_check = _Nodes.refine, _Nodes._check_jump
    state = {"refining": False, "failed": None}

    def refine(self, segments):
        state["refining"] = True
        try:
            return original_refine(self, segments)
        finally:
            state["refining"] = False

    def check_jump(self, a, b, correction):
        if state["refining"] and state["failed"] is None:
            state["failed"] = a  # the first midpoint: as if it had jumped
            raise KinematicsError("a planted jump", s=float(self.s[b]))
        return original_check(self, a, b, correction)

    monkeypatch.setattr(_Nodes, "refine", refine)
    monkeypatch.setattr(_Nodes, "_check_jump", check_jump)
    path = compute_joint_path(dynamics, grid, q_seed)
    a = state["failed"]
    assert a == 0  # the first segment of the first level: nodes 0 .. 16
    assert path.solved[a:a + 17].all() and not path.solved.all()
    assert np.max(np.abs(path.q - exact.q)) < 1e-9


def test_a_continuous_joint_arm_interpolates_on_its_circles():
    """planar2 built with continuous joints (nq = 4, nv = 2): the interpolated nodes stay
    on the joints' unit circles and match the all-solved path."""
    import pinocchio as pin

    from pathtrack.robot import RobotModel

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
    robot = RobotModel.from_pinocchio(model, tool_frame="tool", torque_limits=[2.0, 1.0])
    dynamics = PathDynamics(robot, PolarCircle([0.4, 0.0], 0.1))
    grid = np.linspace(0.0, 2 * np.pi, 401)
    seed = np.array([np.cos(-0.5), np.sin(-0.5), np.cos(1.2), np.sin(1.2)])
    exact = compute_joint_path(dynamics, grid, seed, IKSettings(interpolation_tolerance=0))
    path = compute_joint_path(dynamics, grid, seed)
    assert not path.solved.all()
    radii = np.hypot(path.q[:, 0::2], path.q[:, 1::2])
    assert np.max(np.abs(radii - 1.0)) < 1e-12
    angles = np.arctan2(path.q[:, 1::2], path.q[:, 0::2])
    exact_angles = np.arctan2(exact.q[:, 1::2], exact.q[:, 0::2])
    assert np.max(np.abs(angles - exact_angles)) < 1e-9
    scale = float(np.max(np.abs(exact.ddq)))
    assert np.max(np.abs(path.ddq - exact.ddq)) <= IKSettings().interpolation_tolerance * scale


@pytest.mark.parametrize(("name", "most"), [("paper", 80), ("planar3", 105), ("ur5", 70)])
def test_the_shipped_paths_solve_few_of_their_1001_nodes(name, most):
    """What the interpolation saves, as a count (deterministic, unlike a time): measured
    75 / 99 / 65 solved nodes. Without the parents' measured ratios (the first level's
    from the coarse pairs, or every level's) 91 / 107-119 / 81."""
    from pathtrack.experiment import load_experiment

    experiment = load_experiment(name)
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    grid = np.linspace(*experiment.coords.s_range, 1001)
    assert compute_joint_path(dynamics, grid, experiment.q_start).solved.sum() <= most
