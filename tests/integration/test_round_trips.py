"""Round trips: paths and robots built in code write back as experiment tables, a run
saved from Python replays in ``pathtrack play``, and ``Plan.sample`` gives the
trajectory in time with the planner's torques."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from pathtrack import MinTimePlanner, PathDynamics, PolarCircle, load_robot, paths
from pathtrack._cli_play import RunFileError, load_run
from pathtrack.cli import main
from pathtrack.exceptions import ConfigError
from pathtrack.experiment import (
    EXPERIMENTS_DIR,
    build_path,
    experiment_from_dict,
    load_experiment,
    path_table,
    robot_table,
)
from pathtrack.planning.planner import PlannerSettings, torque_coefficients
from pathtrack.robot.loading import shipped_robots_dir
from pathtrack.runs import RunSpec, run
from tests._experiments import planned


def _same_coordinates(a, b, offset: float = 0.003) -> None:
    """The two systems map the same path coordinates to the same points and Jacobians."""
    assert type(a) is type(b) and a.s_range == b.s_range
    for s in np.linspace(*a.s_range, 7):
        p = np.array([*(np.asarray(a.x_desired) + offset), s])
        np.testing.assert_allclose(b.to_operational(p), a.to_operational(p), rtol=0, atol=1e-14)
        np.testing.assert_allclose(b.jacobian(p), a.jacobian(p), rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", sorted(p.stem for p in EXPERIMENTS_DIR.glob("*.toml")))
def test_shipped_paths_and_robots_write_back_as_tables_that_rebuild_them(name):
    experiment = load_experiment(name)
    tables = json.loads(json.dumps({"robot": robot_table(experiment.robot),
                                    "path": path_table(experiment.coords)}))  # JSON-clean
    rebuilt = experiment_from_dict(tables)
    _same_coordinates(experiment.coords, rebuilt.coords)
    robot, again = experiment.robot, rebuilt.robot
    assert (again.name, again.nq, again.tool_frame) == (robot.name, robot.nq, robot.tool_frame)
    np.testing.assert_array_equal(again.tau_min, robot.tau_min)
    np.testing.assert_array_equal(again.tau_max, robot.tau_max)
    np.testing.assert_array_equal(again.friction, robot.friction)
    assert again.locked_joints == robot.locked_joints


@pytest.mark.parametrize("coords", [
    paths.FrenetCurve([[0.4, 0.0, 0.3], [0.5, 0.1, 0.35], [0.4, 0.2, 0.3], [0.3, 0.1, 0.25]],
                      normal=[0.0, 0.0, 1.0], closed=True),
    paths.StraightLine([0.3, -0.1, 0.2], [0.5, 0.1, 0.3], extension=0.05,
                       normal=[0.0, 1.0, 0.0]),
    paths.CylindricalCircle([0.4, 0.0, 0.3], 0.1, rotation=[[1, 0, 0], [0, 0, -1], [0, 1, 0]],
                            clockwise=True, start_angle=0.5),
    paths.PoseCoordinates(paths.SphericalCircle([0.4, 0.0, 0.3], 0.1),
                          paths.KeyOrientations([0.0, 3.0], [np.eye(3), [[0, -1, 0], [1, 0, 0],
                                                                         [0, 0, 1]]])),
    paths.HeadingCoordinates(PolarCircle([0.4, 0.0], 0.1), ([0.0, 6.0], [0.1, 0.7])),
], ids=["frenet closed", "line 3-D", "cylindrical", "pose keys", "heading keys"])
def test_paths_built_in_code_write_back(coords):
    table = json.loads(json.dumps(path_table(coords)))
    _same_coordinates(coords, build_path(table))


def test_a_path_class_of_ones_own_cannot_be_written():
    class Mine(PolarCircle):
        pass

    with pytest.raises(ConfigError, match=r"a Mine cannot be written as a \[path\] table"):
        path_table(Mine([0.4, 0.0], 0.1))


@pytest.fixture(scope="module")
def quickstart_run(tmp_path_factory):
    """The README's quickstart (on a coarser grid), saved as the quickstart saves it."""
    robot = load_robot("planar2")
    dynamics = PathDynamics(robot, PolarCircle(center=[0.4, 0.0], radius=0.1))
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=200)).plan(q_start=[-0.5, 1.2])
    result = run(RunSpec(case="friction"), dynamics, plan)
    path = tmp_path_factory.mktemp("quickstart") / "friction_run.npz"
    result.rollout.save(path)
    return path, dynamics, plan


def test_the_quickstart_run_replays(quickstart_run, capsys, tmp_path):
    path, dynamics, plan = quickstart_run
    saved = load_run(path)
    _same_coordinates(dynamics.coords, saved.experiment.coords)
    assert saved.experiment.robot.name == "planar2"
    assert saved.experiment.planner.grid_points == 200
    np.testing.assert_allclose(saved.experiment.q_start, plan.joint_path.q[0])
    page = tmp_path / "run.html"
    assert main(["play", str(path), "--html", str(page)]) == 0  # it said: names no experiment
    assert page.stat().st_size > 100_000


def test_a_run_of_a_urdf_elsewhere_opens_it_only_under_experiments_dir(tmp_path, capsys):
    arms = tmp_path / "arms"
    arms.mkdir()
    shutil.copy(shipped_robots_dir() / "planar2.urdf", arms / "arm.urdf")
    robot = load_robot(arms / "arm.urdf", tool_frame="tool")
    dynamics = PathDynamics(robot, PolarCircle(center=[0.4, 0.0], radius=0.1))
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=100)).plan(q_start=[-0.5, 1.2])
    runs = tmp_path / "runs"
    runs.mkdir()
    run(RunSpec(case="elsewhere", t_max=0.1), dynamics, plan).rollout.save(runs / "r.npz")
    with pytest.raises(RunFileError, match=r"its robot is the URDF .*arm\.urdf', outside the "
                                           r"run's folder.*--experiments"):
        load_run(runs / "r.npz")
    assert load_run(runs / "r.npz", arms).experiment.robot.nv == 2


def test_plan_sample_gives_the_trajectory_in_time_with_the_planners_torques():
    _, dynamics, plan = planned("paper", 300)
    profile = plan.profile
    nodes = np.arange(1, 300)
    samples = plan.sample(dynamics, t=profile.t[nodes])
    np.testing.assert_allclose(samples.s, profile.s[nodes], rtol=0, atol=1e-12)
    a, b, c = torque_coefficients(dynamics, plan.joint_path)
    expected = a[nodes] * profile.u[nodes, None] + b[nodes] * profile.x[nodes, None] + c[nodes]
    # the samples' torques are exact (IK at each time): the planner's rows equal them at
    # the joint path's solved nodes, and within the interpolation's error elsewhere
    # (measured 2.9e-11 and 3.0e-6 N m, against limits of 2 and 1 N m)
    solved = plan.joint_path.solved[nodes].astype(bool)
    assert 30 < solved.sum() < 150
    np.testing.assert_allclose(samples.tau[solved], expected[solved], rtol=0, atol=1e-9)
    np.testing.assert_allclose(samples.tau, expected, rtol=0, atol=1e-5)
    # At 1 kHz: q, qd, qdd are each other's time derivatives, and the torque check holds.
    dense = plan.sample(dynamics, 1000.0)
    assert dense.t[1] == pytest.approx(1e-3) and dense.peak_ratio <= 1.0 + 1e-6
    qd = np.gradient(dense.q, dense.t, axis=0)
    qdd = np.gradient(dense.qd, dense.t, axis=0)
    # qdd jumps where sdd switches (each grid node): central differences only within
    # a segment
    steady = np.abs(np.diff(dense.sdd)) < 1e-12
    inside = np.zeros(len(dense.t), bool)
    inside[1:-1] = steady[:-1] & steady[1:]
    assert inside.sum() > 100  # of 751 samples, on 300 segments
    assert np.max(np.abs(qd - dense.qd)[inside]) < 1e-4 * np.abs(dense.qd).max()
    assert np.max(np.abs(qdd - dense.qdd)[inside]) < 1e-3 * np.abs(dense.qdd).max()
    with pytest.raises(ValueError, match=r"sample times must lie in \[0, "):
        plan.sample(dynamics, t=[plan.duration + 0.1])


def _planar2_in_code():
    """planar2 built in code, as a pink or toppra user builds a model."""
    import pinocchio as pin

    model = pin.Model()
    model.name = "coded"
    parent = 0
    for k, (offset, mass) in enumerate([(0.0, 1.0), (0.3, 0.5)], start=1):
        placement = pin.SE3(np.eye(3), np.array([offset, 0.0, 0.0]))
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{k}")
        inertia = pin.Inertia(mass, np.array([0.15, 0.0, 0.0]),
                              np.diag([0.0, mass * 0.09 / 12, mass * 0.09 / 12]))
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
        model.addFrame(pin.Frame(f"link{k}", parent, pin.SE3.Identity(), pin.FrameType.BODY))
    model.addFrame(pin.Frame("tool", parent, pin.SE3(np.eye(3), np.array([0.3, 0, 0])),
                             pin.FrameType.OP_FRAME))
    return model


def test_a_robot_built_in_code_plans_as_its_urdf_twin():
    from pathtrack.robot import RobotModel

    coded = RobotModel.from_pinocchio(_planar2_in_code(), tool_frame="tool",
                                      torque_limits=[2.0, 1.0])
    assert (coded.name, coded.urdf_path, coded.nv) == ("coded", None, 2)
    settings = PlannerSettings(grid_points=300, velocity_limits=False)
    circle = PolarCircle(center=[0.4, 0.0], radius=0.1)
    twin = MinTimePlanner(PathDynamics(load_robot("planar2"), circle), settings).plan([-0.5, 1.2])
    plan = MinTimePlanner(PathDynamics(coded, circle), settings).plan([-0.5, 1.2])
    assert plan.duration == pytest.approx(twin.duration, rel=1e-9)
    with pytest.raises(ConfigError, match="built in code"):
        robot_table(coded)
    from pathtrack.exceptions import LimitsError, ModelError

    with pytest.raises(LimitsError):  # pin.Model's default effort limits are not limits
        RobotModel.from_pinocchio(_planar2_in_code(), tool_frame="tool")
    with pytest.raises(ModelError, match="expected a pinocchio.Model, got str"):
        RobotModel.from_pinocchio("planar2")


def test_profiles_and_rollouts_name_their_version_alike(tmp_path, quickstart_run):
    """One key, format_version, in both formats; a profile saved with the old key loads."""
    from pathtrack.planning.profile import PathProfile

    path, _, plan = quickstart_run
    profile_file = plan.profile.save(tmp_path / "profile.npz")
    for name in (profile_file, path):
        with np.load(name) as archive:
            assert "format_version" in archive.files and "version" not in archive.files
    arrays = dict(np.load(profile_file))
    arrays["version"] = arrays.pop("format_version")
    np.savez(tmp_path / "old.npz", **arrays)
    np.testing.assert_array_equal(PathProfile.load(tmp_path / "old.npz").x, plan.profile.x)
