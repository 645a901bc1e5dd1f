"""Torque rows linear in the inertial parameters, and the controllable boundary they give."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pathtrack.dynamics import PathDynamics
from pathtrack.exceptions import InfeasiblePathError
from pathtrack.experiment import load_experiment
from pathtrack.planning import admissible_velocity_curve, controllable_sets, solve_topp
from pathtrack.planning.constraints import PathInequalities
from pathtrack.planning.parametric import ParametricTorqueRows
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings, torque_coefficients
from pathtrack.planning.topp import controllable_boundary
from pathtrack.robot import RobotModel, with_link_errors, with_scaled_masses


def _theta(robot):
    """The robot's inertial parameters, Pinocchio's order, shape (10 n_bodies,)."""
    model = robot.model
    return np.concatenate([model.inertias[j].toDynamicParameters()
                           for j in range(1, model.njoints)])


def _with_viscous(robot, diagonal):
    """A copy of ``robot`` whose model has the viscous friction ``diag(diagonal)``."""
    return RobotModel(pin.Model(robot.model), name=robot.name, urdf_path=robot.urdf_path,
                      package_dirs=robot.package_dirs, locked_joints=robot.locked_joints,
                      tool_frame=robot.tool_frame,
                      torque_limits=np.column_stack([robot.tau_min, robot.tau_max]),
                      friction=np.diag(diagonal))


@pytest.fixture(scope="module", params=[("paper", 200), ("ur5", 100)], ids=["planar2", "ur5"])
def case(request):
    name, grid = request.param
    experiment = load_experiment(name)
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=grid)).plan(experiment.q_start)
    return dynamics, plan, ParametricTorqueRows(experiment.robot, plan.joint_path)


def _assert_rows_equal(got, expected):
    scale = max(float(np.max(np.abs(e))) for e in expected)
    for g, e in zip(got, expected, strict=True):
        assert g.shape == e.shape
        np.testing.assert_allclose(g, e, rtol=0, atol=1e-10 * scale)


def test_rows_of_the_urdf_parameters_are_the_planners_rows(case):
    dynamics, plan, rows = case
    got = rows.coefficients(_theta(dynamics.robot))
    _assert_rows_equal(got, torque_coefficients(dynamics, plan.joint_path))
    np.testing.assert_array_equal(rows.s, plan.joint_path.s)
    assert rows.n_params == 10 * (dynamics.robot.model.njoints - 1)


@pytest.mark.parametrize("variant", ["mass x1.3", "link errors"])
def test_rows_of_another_arm_are_that_arms_rows_without_new_tables(case, variant):
    """The tables are built once on the URDF's arm; any other theta gives its own rows."""
    dynamics, plan, rows = case
    robot = dynamics.robot
    other = (with_scaled_masses(robot, 1.3) if variant == "mass x1.3"
             else with_link_errors(robot, np.random.default_rng(7)))
    expected = torque_coefficients(PathDynamics(other, dynamics.coords), plan.joint_path)
    _assert_rows_equal(rows.coefficients(_theta(other)), expected)
    # and they differ from the URDF's rows by much more than the tolerance
    nominal = rows.coefficients(_theta(robot))
    assert np.max(np.abs(nominal[0] - expected[0])) > 1e-3 * np.max(np.abs(expected[0]))


def test_rows_from_a_start_node_are_the_tail_of_the_rows(case):
    dynamics, _, rows = case
    theta = _theta(with_link_errors(dynamics.robot, np.random.default_rng(1)))
    full = rows.coefficients(theta)
    start = len(rows.s) // 3
    for tail, whole in zip(rows.coefficients(theta, start=start), full, strict=True):
        np.testing.assert_array_equal(tail, whole[start:])


def test_rows_give_the_inverse_dynamics_of_the_motion(case):
    """a sdd + b sd^2 + c = rnea(q, q' sd, q' sdd + q'' sd^2) of the arm theta describes."""
    dynamics, plan, rows = case
    other = with_link_errors(dynamics.robot, np.random.default_rng(11))
    a, b, c = rows.coefficients(_theta(other))
    model, data = other.model, other.model.createData()
    path = plan.joint_path
    rng = np.random.default_rng(0)
    for i in rng.choice(len(path.s), 12, replace=False):
        sd, sdd = rng.uniform(0.2, 3.0), rng.uniform(-20.0, 20.0)
        v = path.dq[i] * sd
        acc = path.dq[i] * sdd + path.ddq[i] * sd**2
        tau = pin.rnea(model, data, path.q[i], v, acc)
        np.testing.assert_allclose(a[i] * sdd + b[i] * sd**2 + c[i], tau,
                                   rtol=1e-9, atol=1e-9 * np.max(np.abs(tau)))


def test_coulomb_friction_adds_its_level_against_the_forward_motion(case):
    dynamics, _, rows = case
    theta = _theta(dynamics.robot)
    nv = dynamics.robot.nv
    coulomb = np.linspace(0.1, 0.5, nv)
    a0, b0, c0 = rows.coefficients(theta)
    a, b, c = rows.coefficients(theta, coulomb=coulomb)
    np.testing.assert_array_equal(a, a0)
    np.testing.assert_array_equal(b, b0)
    dq = rows._dq
    np.testing.assert_allclose(c - c0, coulomb * np.sign(dq), rtol=0, atol=1e-14)
    assert np.any(dq > 0) and np.any(dq < 0)  # both signs occur along the path


def test_viscous_friction_is_exact_at_the_reference_velocity(case):
    """b x + ... holds d q' sd exactly at sd = sd_ref; sd_ref is floored at max / 10."""
    dynamics, plan, rows = case
    theta = _theta(dynamics.robot)
    nv = dynamics.robot.nv
    viscous = np.linspace(0.2, 0.6, nv)
    sd_ref = np.sqrt(plan.profile.x)  # zero at both ends (rest to rest)
    a0, b0, c0 = rows.coefficients(theta)
    # without a reference velocity the viscous term cannot be linearised: left out
    np.testing.assert_array_equal(rows.coefficients(theta, viscous=viscous)[1], b0)
    a, b, c = rows.coefficients(theta, viscous=viscous, sd_ref=sd_ref)
    np.testing.assert_array_equal(a, a0)
    np.testing.assert_array_equal(c, c0)
    dq = plan.joint_path.dq
    floor = 0.1 * sd_ref.max()
    moving = sd_ref > floor
    assert moving.sum() > 0.8 * len(sd_ref)
    sd = sd_ref[moving, None]
    np.testing.assert_allclose((b - b0)[moving] * sd**2, viscous * dq[moving] * sd,
                               rtol=1e-12, atol=1e-15)
    # where the reference is slower than a tenth of its largest value, the floor is used
    slow = ~moving
    np.testing.assert_allclose((b - b0)[slow], viscous * dq[slow] / floor, rtol=1e-12,
                               atol=1e-15)


def test_the_models_own_viscous_friction_joins_the_given_one(case):
    dynamics, plan, _ = case
    nv = dynamics.robot.nv
    own = np.full(nv, 0.3)
    robot = _with_viscous(dynamics.robot, own)
    rows = ParametricTorqueRows(robot, plan.joint_path)
    theta = _theta(robot)
    sd_ref = np.full(len(rows.s), 2.0)
    b0 = rows.coefficients(theta)[1]  # no reference: nothing viscous
    b_own = rows.coefficients(theta, sd_ref=sd_ref)[1]
    b_both = rows.coefficients(theta, viscous=np.full(nv, 0.1), sd_ref=sd_ref)[1]
    dq = plan.joint_path.dq
    np.testing.assert_allclose(b_own - b0, 0.3 * dq / 2.0, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(b_both - b0, 0.4 * dq / 2.0, rtol=1e-12, atol=1e-15)


def test_inequalities_move_the_constant_and_the_margin_into_the_bounds(case):
    dynamics, _, rows = case
    robot = dynamics.robot
    a, b, c = rows.coefficients(_theta(robot))
    margin = 0.01 * robot.tau_max
    ineq = rows.inequalities(a, b, c, robot.tau_min, robot.tau_max, margin)
    reference = PathInequalities.from_affine(a, b, c, robot.tau_min + margin,
                                             robot.tau_max - margin)
    for name in ("coef_u", "coef_x", "lower", "upper"):
        np.testing.assert_allclose(getattr(ineq, name), getattr(reference, name), rtol=1e-15,
                                   atol=1e-15)
    assert ineq.row_names[: robot.nv] == tuple(robot.joint_names[: robot.nv])


# ------------------------------------------------------------ controllable boundary
@pytest.fixture(scope="module")
def paper_plan():
    experiment = load_experiment("paper")
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    return MinTimePlanner(dynamics, PlannerSettings(grid_points=300)).plan(experiment.q_start)


def test_controllable_boundary_is_the_planners_boundary_and_admissible_curve(paper_plan):
    s, rows = paper_plan.joint_path.s, paper_plan.inequalities
    x_ctrl, x_mvc = controllable_boundary(s, rows)
    profile = solve_topp(s, rows)
    np.testing.assert_array_equal(x_mvc, admissible_velocity_curve(s, rows))
    np.testing.assert_array_equal(x_ctrl, controllable_sets(s, rows)[1])
    np.testing.assert_array_equal(x_mvc, profile.x_mvc)
    # the profile's x_ctrl is max(x_ctrl, x): the same wherever the motion is below it
    below = profile.x <= x_ctrl
    assert below.all()
    np.testing.assert_array_equal(x_ctrl, profile.x_ctrl)
    assert x_ctrl[-1] == 0.0 and np.all(x_ctrl <= x_mvc * (1 + 1e-12))
    # the plan is on the boundary where it brakes: the boundary binds
    assert np.sum(np.isclose(profile.x, x_ctrl, rtol=1e-9)) > 10


def test_controllable_boundary_ends_at_the_given_end_velocity(paper_plan):
    s, rows = paper_plan.joint_path.s, paper_plan.inequalities
    x_stop, _ = controllable_boundary(s, rows)
    sd_end = 0.5 * np.sqrt(np.max(x_stop))
    x_ctrl, _ = controllable_boundary(s, rows, sd_end=sd_end)
    assert x_ctrl[-1] == pytest.approx(sd_end**2, rel=1e-12)
    assert np.all(x_ctrl >= x_stop * (1 - 1e-12))  # ending faster allows more speed
    assert x_ctrl[-2] > x_stop[-2]
    np.testing.assert_array_equal(x_ctrl, controllable_sets(s, rows, sd_end=sd_end)[1])
    with pytest.raises(InfeasiblePathError, match="sd_end"):
        controllable_boundary(s, rows, sd_end=1e3)
    with pytest.raises(ValueError, match="sd_end"):
        controllable_boundary(s, rows, sd_end=-1.0)
