"""MinTimePlanner on the paper's circle with a coarse grid: settings, limits and timings.

Small, fast cases (planar2, 60 segments) that pin down what each planner setting does to
the rows, the velocity curve and the plan (found by mutation testing, issue 15)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import PolarCircle, UncertaintySet
from pathtrack.dynamics import IKSettings, PathDynamics, compute_joint_path
from pathtrack.exceptions import InfeasiblePathError, LimitsError, PathtrackWarning
from pathtrack.planning import PathInequalities, solve_topp
from pathtrack.planning.planner import (
    MinTimePlanner,
    PlannerSettings,
    interior_margin,
    torque_coefficients,
)
from pathtrack.robot import RobotModel

CIRCLE = PolarCircle(center=[0.4, 0.0], radius=0.1)
Q_START = [-0.5, 1.2]
N = 60


def _copy(robot, *, velocity=None, friction=None, upper=None):
    """A copy of ``robot`` with other URDF velocity limits, upper position limits or friction."""
    model = pin.Model(robot.model)
    if velocity is not None:
        model.velocityLimit = np.asarray(velocity, dtype=float)
    if upper is not None:
        model.upperPositionLimit = np.asarray(upper, dtype=float)
    return RobotModel(model, name=robot.name, urdf_path=robot.urdf_path,
                      package_dirs=robot.package_dirs, locked_joints=robot.locked_joints,
                      tool_frame=robot.tool_frame,
                      torque_limits=np.column_stack([robot.tau_min, robot.tau_max]),
                      friction=friction)


@pytest.fixture(scope="module")
def dyn(planar2):
    return PathDynamics(planar2, CIRCLE)


@pytest.fixture(scope="module")
def joint_path(dyn):
    return compute_joint_path(dyn, np.linspace(0.0, 2 * np.pi, N + 1), Q_START)


def _planner(dyn, **settings):
    return MinTimePlanner(dyn, PlannerSettings(grid_points=N, **settings))


def _speed_ratio(plan, vmax):
    """Largest |q' sd| / v_max over the nodes and joints."""
    qd = plan.joint_path.dq * plan.profile.sd_nodes[:, None]
    return float(np.max(np.abs(qd) / np.asarray(vmax)))


# ------------------------------------------------------------------ settings
@pytest.mark.parametrize(("kwargs", "error", "match"), [
    (dict(grid_points=1), ValueError, "grid_points must be >= 2"),
    (dict(torque_scale=0.0), LimitsError, r"torque_scale must be in \(0, 1\]"),
    (dict(torque_scale=1.01), LimitsError, "torque_scale"),
    (dict(uncertainty=(0.8, 1.2)), TypeError, "UncertaintySet or None, got tuple"),
])
def test_settings_are_validated(kwargs, error, match):
    with pytest.raises(error, match=match):
        PlannerSettings(**kwargs)


def test_settings_accept_the_ends_of_their_ranges():
    edge = PlannerSettings(grid_points=2, torque_scale=1.0)
    assert (edge.grid_points, edge.torque_scale) == (2, 1.0)


def test_grid_has_grid_points_segments_over_the_path(dyn):
    grid = _planner(dyn).grid()
    assert grid.shape == (N + 1,)
    assert (grid[0], grid[-1]) == dyn.coords.s_range
    np.testing.assert_allclose(np.diff(grid), 2 * np.pi / N, rtol=1e-12)


def test_friction_is_left_out_with_a_warning(planar2):
    rubbing = _copy(planar2, friction=[0.1, 0.1])
    with pytest.warns(PathtrackWarning, match=r"viscous friction; the planner leaves it out "
                      r"\(its torque is linear in sd"):
        MinTimePlanner(PathDynamics(rubbing, CIRCLE))


# ------------------------------------------------------------------ plan()
def test_plan_records_the_joint_path_time_and_the_total(dyn):
    plan = _planner(dyn).plan(Q_START)
    t = plan.timings
    assert t["joint_path"] > 0.0
    assert t["total"] == t["joint_path"] + t["planning"]
    assert t["planning"] == pytest.approx(t["constraints"] + t["solve"], rel=1e-6)
    assert plan.settings.grid_points == N
    # rest to rest by default
    assert plan.profile.x[0] == 0.0 and plan.profile.x[-1] == 0.0


def test_plan_passes_the_boundary_velocities_on(dyn, joint_path):
    planner = _planner(dyn)
    rest = planner.plan_joint_path(joint_path)
    assert rest.profile.x[0] == 0.0 and rest.profile.x[-1] == 0.0
    plan = planner.plan(Q_START, sd_start=3.0, sd_end=2.0)
    assert plan.profile.x[0] == pytest.approx(9.0, rel=1e-12)
    assert plan.profile.x[-1] == pytest.approx(4.0, rel=1e-12)
    assert plan.profile.metadata["sd_start"] == 3.0 and plan.profile.metadata["sd_end"] == 2.0


def test_plan_uses_its_ik_settings(dyn):
    ik = IKSettings(interpolation_tolerance=0.0, interpolation_q_tolerance=0.0)
    plan = MinTimePlanner(dyn, PlannerSettings(grid_points=N), ik=ik).plan(Q_START)
    grid = np.linspace(0.0, 2 * np.pi, N + 1)
    solved = compute_joint_path(dyn, grid, Q_START, ik)
    default = compute_joint_path(dyn, grid, Q_START)
    assert not np.array_equal(solved.ddq, default.ddq)  # the settings do matter here
    np.testing.assert_array_equal(plan.joint_path.ddq, solved.ddq)


# ------------------------------------------------------------------ rows
def test_torque_rows_are_named_after_the_joints(dyn, joint_path):
    plan = _planner(dyn).plan_joint_path(joint_path)
    assert plan.inequalities.row_names == ("joint1", "joint2")


def test_acceleration_limits_add_named_rows_that_hold(dyn, joint_path):
    amax = np.array([20.0, 30.0])
    free = _planner(dyn).plan_joint_path(joint_path)
    plan = _planner(dyn, acceleration_limits=tuple(amax)).plan_joint_path(joint_path)
    assert plan.inequalities.row_names == ("joint1", "joint2", "joint1 acceleration",
                                           "joint2 acceleration")
    # the limits bind: slower than the torque limits alone
    assert plan.duration > free.duration * 1.05  # measured 2.21 s vs 0.77 s
    prof, jp = plan.profile, plan.joint_path
    for nodes, x in ((slice(0, -1), prof.x[:-1]), (slice(1, None), prof.x[1:])):
        qdd = jp.dq[nodes] * prof.u[:, None] + jp.ddq[nodes] * x[:, None]
        assert np.max(np.abs(qdd) / amax) <= 1 + 1e-9
    qdd = jp.dq[:-1] * prof.u[:, None] + jp.ddq[:-1] * prof.x[:-1, None]
    assert np.max(np.abs(qdd) / amax) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("limits", [(20.0,), (20.0, 0.0), (20.0, -1.0)])
def test_acceleration_limits_must_be_positive_one_per_joint(dyn, joint_path, limits):
    match = r"acceleration_limits must be positive with shape \(2,\)"
    with pytest.raises(LimitsError, match=match):
        _planner(dyn, acceleration_limits=limits).plan_joint_path(joint_path)


def test_acceleration_limits_accept_any_positive_value(dyn, joint_path):
    plan = _planner(dyn, acceleration_limits=(1e6, 1e-3)).plan_joint_path(joint_path)
    assert plan.inequalities.n_rows == 4


# ------------------------------------------------------------------ velocity limits
def test_velocity_curve_holds_each_node_to_the_fastest_joint_inside_its_segments(dyn, joint_path):
    vmax = np.array([2.0, 3.0])
    plan = _planner(dyn, velocity_limits=tuple(vmax)).plan_joint_path(joint_path)
    x_max = np.array(plan.profile.metadata["x_max"])
    bulge = joint_path.max_speed_factor(dyn.robot) * (1.0 + 1e-6)  # (N, nv)
    speed = np.abs(joint_path.dq)
    speed[:-1] = np.maximum(speed[:-1], bulge)
    speed[1:] = np.maximum(speed[1:], bulge)
    np.testing.assert_allclose(x_max, np.min((vmax / speed) ** 2, axis=1), rtol=1e-14)
    # the curve is at or below the node speeds' own bound, strictly somewhere
    at_nodes = np.min((vmax / np.abs(joint_path.dq)) ** 2, axis=1)
    assert np.all(x_max <= at_nodes)
    assert np.any(x_max < at_nodes * (1 - 1e-7))


def test_velocity_limits_bind_and_hold(dyn, joint_path):
    vmax = (2.0, 3.0)
    free = _planner(dyn, velocity_limits=False).plan_joint_path(joint_path)
    plan = _planner(dyn, velocity_limits=vmax).plan_joint_path(joint_path)
    assert free.profile.metadata["has_x_max"] is False
    assert plan.profile.metadata["has_x_max"] is True
    assert _speed_ratio(free, vmax) > 1.5  # measured 3.2: the limits matter
    assert _speed_ratio(plan, vmax) <= 1.0
    # measured 1 - 3.8e-4: a node is held to the fastest speed inside its segments
    assert _speed_ratio(plan, vmax) == pytest.approx(1.0, abs=1e-3)
    assert plan.duration > free.duration * 1.2  # measured 1.022 s vs 0.773 s
    # after the interior-margin re-solve too: both solves get the curve
    assert np.max(plan.profile.x / np.array(plan.profile.metadata["x_max"])) <= 1.0


def test_urdf_velocity_limits_are_the_default(planar2, joint_path):
    slow = _copy(planar2, velocity=[2.0, 3.0])
    plan = MinTimePlanner(PathDynamics(slow, CIRCLE),
                          PlannerSettings(grid_points=N)).plan_joint_path(joint_path)
    assert _speed_ratio(plan, (2.0, 3.0)) == pytest.approx(1.0, abs=1e-3)  # measured 1 - 3.8e-4
    given = _planner(PathDynamics(planar2, CIRCLE),
                     velocity_limits=(2.0, 3.0)).plan_joint_path(joint_path)
    np.testing.assert_array_equal(plan.profile.x, given.profile.x)


@pytest.mark.parametrize("velocity", [[0.0, 50.0], [50.0, np.inf]])
def test_urdf_without_a_usable_velocity_limit_is_an_error_that_names_the_joint(planar2, velocity):
    bad = _copy(planar2, velocity=velocity)
    joint = "joint1" if velocity[0] == 0 else "joint2"
    match = f"no usable velocity limit for joint.s. '{joint}'"
    with pytest.raises(LimitsError, match=match) as info:
        MinTimePlanner(PathDynamics(bad, CIRCLE))
    assert "velocity_limits=False" in str(info.value)
    assert "with 2 limits" in str(info.value)
    MinTimePlanner(PathDynamics(bad, CIRCLE), PlannerSettings(velocity_limits=False))


@pytest.mark.parametrize("limits", [(2.0,), (2.0, 0.0), (2.0, np.nan), (2.0, 3.0, 4.0)])
def test_given_velocity_limits_must_be_positive_one_per_joint(dyn, limits):
    with pytest.raises(LimitsError, match=r"velocity limits must be positive .* shape \(2,\)"):
        _planner(dyn, velocity_limits=limits)


def test_infinite_velocity_limits_mean_none(dyn, joint_path):
    plan = _planner(dyn, velocity_limits=(np.inf, np.inf)).plan_joint_path(joint_path)
    free = _planner(dyn, velocity_limits=False).plan_joint_path(joint_path)
    assert np.all(np.isinf(plan.profile.metadata["x_max"]))
    np.testing.assert_array_equal(plan.profile.x, free.profile.x)


# ------------------------------------------------------------------ robust plans
def test_robust_plan_times_its_vertex_models_within_the_constraints(dyn, joint_path):
    plan = _planner(dyn, uncertainty=UncertaintySet(mass_scale=(0.8, 1.3)))
    robust = plan.plan_joint_path(joint_path)
    t = robust.timings
    assert 0.0 < t["vertex_models"] <= t["constraints"]
    assert robust.profile.metadata["uncertainty_vertices"] == 2
    assert robust.profile.metadata["uncertainty"]["mass_scale"] == [0.8, 1.3]
    assert "vertex_models" not in _planner(dyn).plan_joint_path(joint_path).timings


def test_interior_margin_off_solves_the_node_limits_alone(dyn, joint_path):
    tight = _planner(dyn).plan_joint_path(joint_path)
    loose = _planner(dyn, interior_margin=False).plan_joint_path(joint_path)
    # planar2 has no gravity: without the margin the bounds are the torque limits
    np.testing.assert_array_equal(loose.inequalities.upper,
                                  np.broadcast_to(dyn.robot.tau_max, (N + 1, 2)))
    assert np.all(tight.inequalities.upper < loose.inequalities.upper)
    assert loose.duration < tight.duration


def test_a_grid_too_coarse_for_the_interior_margin_says_how_many_points_to_use(dyn):
    """On 4 segments the torque bulge between the nodes exceeds joint1's room at node 3."""
    planner = _planner(dyn, velocity_limits=False)
    settings = dataclasses.replace(planner.settings, grid_points=4)
    planner = MinTimePlanner(dyn, settings)
    with pytest.raises(InfeasiblePathError) as info:
        planner.plan(Q_START)
    err = info.value
    assert (err.s_index, err.joint) == (3, "joint1")
    assert err.s == pytest.approx(1.5 * np.pi, rel=1e-12)
    text = str(err)
    assert text.startswith("at s = 4.71239 (node 3) the torque limits of 'joint1' leave no room")
    assert "use more grid points than 4 (planner.grid_points or --grid-points), about" in text
    # the suggestion: the margin shrinks as h^2, so N sqrt(4 margin / room), rounded up to
    # hundreds, and at least twice the grid
    jp = compute_joint_path(dyn, planner.grid(), Q_START)
    a, b, c = torque_coefficients(dyn, jp)
    first = solve_topp(jp.s, PathInequalities.from_affine(a, b, c, dyn.robot.tau_min,
                                                          dyn.robot.tau_max))
    margin = interior_margin(jp.s, a, b, c, first.u, first.x)
    need = margin[3, 0] / (dyn.robot.tau_max[0] - dyn.robot.tau_min[0])
    assert need > 0.5  # more than half the room: the limits cross
    suggest = max(int(np.ceil(4 * np.sqrt(4 * need) / 100)) * 100, 8)
    assert text.endswith(f"about {suggest}")
