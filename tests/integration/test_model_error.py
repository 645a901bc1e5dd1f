"""The arm a user really has: plants the controller does not know, in closed loop.

planar2 on the paper's circle, plan at 100 % of the model's limits; the plant has
scaled masses, a payload or seeded per-link errors (+-30 %), with and without the
paper's friction. The proposed controller (online model correction on) must stay
within 2 mm of the path and arrive (lambda = 1, at rest, on the path) within
1.10 times the larger of the plan's duration and the plant's own minimum time.
``benchmarks/bench_model_error.py`` runs the whole table and 50 random draws.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pathtrack import runs
from pathtrack.control.estimation import CorrectionSettings
from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import load_experiment
from pathtrack.paths import FrenetCurve
from pathtrack.planning.parametric import ParametricTorqueRows
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings
from pathtrack.planning.uncertainty import UncertaintySet
from pathtrack.sim import PAPER_FRICTION_PLANAR2, Disturbances

FRICTION = Disturbances(friction=PAPER_FRICTION_PLANAR2)


@pytest.fixture(scope="module")
def paper():
    experiment = load_experiment("paper")
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics).plan(experiment.q_start)
    return dynamics, plan, ParametricTorqueRows(dynamics.robot, plan.joint_path)


def _check_arrival(result, plan, settings, dynamics, rows, slack=1.10):
    summary = result.summary
    assert summary.end_reason == "arrived", summary.end_reason
    t_min = runs.plant_minimum_time(settings, dynamics, plan, rows=rows)
    assert summary.completion_time_s <= slack * max(plan.duration, t_min), (
        summary.completion_time_s, plan.duration, t_min)
    return t_min


@pytest.mark.parametrize("friction", [False, True], ids=["no_friction", "friction"])
@pytest.mark.parametrize("plant", [
    {"mass_scale": 0.8}, {"mass_scale": 1.05}, {"mass_scale": 1.2}, {"mass_scale": 1.3},
    {"payload": 0.05}, {"payload": 0.1}, {"payload": 0.3},
], ids=lambda kw: "_".join(f"{k}{v}" for k, v in kw.items()))
def test_unknown_masses_and_payloads_stay_within_2_mm_and_arrive_in_time(paper, plant, friction):
    dynamics, plan, rows = paper
    settings = runs.PlantSettings(**plant, **({"disturbances": FRICTION} if friction else {}))
    result = runs.run(runs.RunSpec(case="model_error", plant=settings), dynamics, plan)
    assert result.summary.max_path_error_mm <= 2.0
    _check_arrival(result, plan, settings, dynamics, rows)


def test_without_the_correction_the_same_plants_leave_the_path(paper):
    """The paper's controller on its model alone: the failure the correction removes."""
    dynamics, plan, _ = paper
    off = CorrectionSettings(enabled=False)
    for plant in ({"mass_scale": 1.2}, {"payload": 0.2}):
        settings = runs.PlantSettings(**plant)
        paper_law = runs.run(runs.RunSpec(case="x", plant=settings, correction=off),
                             dynamics, plan).summary
        corrected = runs.run(runs.RunSpec(case="x", plant=settings), dynamics, plan).summary
        assert paper_law.max_path_error_mm > 20.0
        assert corrected.max_path_error_mm < paper_law.max_path_error_mm / 100
        # it overshoots the end and comes back (the stall guard once held it, at rest,
        # lambda = 1.0003 past the end, until the time limit)
        assert paper_law.end_reason == "arrived", (plant, paper_law.end_reason)


def test_the_conventional_controller_leaves_the_path_on_the_same_plants(paper):
    dynamics, plan, _ = paper
    settings = runs.PlantSettings(mass_scale=1.2, disturbances=FRICTION)
    proposed = runs.run(runs.RunSpec(case="x", plant=settings), dynamics, plan).summary
    conventional = runs.run(runs.RunSpec(case="x", plant=settings,
                                         controller=runs.ControllerKind.CONVENTIONAL),
                            dynamics, plan).summary
    assert conventional.max_path_error_mm > 30.0
    assert proposed.max_path_error_mm < conventional.max_path_error_mm / 100
    assert conventional.end_reason.startswith("finished")  # its time law ends off the path
    assert "off the path" in conventional.end_reason


@pytest.mark.parametrize("friction", [False, True], ids=["no_friction", "friction"])
def test_random_per_link_errors_stay_within_the_bounds(paper, friction):
    """Twelve of the benchmark's 50 seeded draws (+-30 % mass, COM, inertia per link)."""
    dynamics, plan, rows = paper
    errors = []
    for seed in range(12):
        settings = runs.PlantSettings(link_errors=runs.LinkErrors(seed=seed),
                                      **({"disturbances": FRICTION} if friction else {}))
        result = runs.run(runs.RunSpec(case="links", plant=settings), dynamics, plan)
        _check_arrival(result, plan, settings, dynamics, rows)
        errors.append(result.summary.max_path_error_mm)
    assert np.percentile(errors, 95) <= 2.0
    assert max(errors) <= 3.0


def test_the_estimate_learns_the_plant(paper):
    """After a run on a heavier arm with a payload, the controller's model predicts the
    plant's torque rows along the path to 1 % (the URDF's were 20 % off)."""
    dynamics, plan, rows = paper
    settings = runs.PlantSettings(mass_scale=1.2, payload=0.1, disturbances=FRICTION)
    controller = runs.make_controller(runs.RunSpec(case="x", plant=settings), dynamics, plan)
    plant = runs.make_plant(settings, dynamics)
    from pathtrack.sim import simulate

    simulate(plant, controller, runs.initial_state(runs.RunSpec(case="x"), dynamics, plan),
             t_max=2.0)
    model = plant.robot.model
    true = np.concatenate([model.inertias[j].toDynamicParameters()
                           for j in range(1, model.njoints)])
    a_true, b_true, _ = rows.coefficients(true)
    a_est, b_est, _ = rows.coefficients(controller._estimator.inertial_parameters())
    a_nom, _, _ = rows.coefficients(controller._estimator.nominal[: true.size])
    scale = np.abs(a_true).max()
    assert np.abs(a_nom - a_true).max() > 0.15 * scale
    assert np.abs(a_est - a_true).max() < 0.01 * scale
    assert np.abs(b_est - b_true).max() < 0.01 * np.abs(b_true).max()
    np.testing.assert_allclose(controller._estimator.coulomb, [0.2, 0.1], rtol=0.05)
    np.testing.assert_allclose(controller._estimator.viscous, [0.4, 0.2], rtol=0.05)


def test_a_robust_plan_is_tracked_on_every_model_of_its_set(paper):
    dynamics, plan, _ = paper
    experiment = load_experiment("paper")
    robust = MinTimePlanner(dynamics, PlannerSettings(
        uncertainty=UncertaintySet(mass_scale=(0.8, 1.3)))).plan(experiment.q_start)
    assert robust.duration > 1.1 * plan.duration  # what the guarantee costs
    for scale in (0.8, 1.05, 1.3):
        for friction in (False, True):
            settings = runs.PlantSettings(mass_scale=scale,
                                          **({"disturbances": FRICTION} if friction else {}))
            summary = runs.run(runs.RunSpec(case="robust", plant=settings), dynamics,
                               robust).summary
            assert summary.max_path_error_mm <= 0.5, (scale, friction)
            assert summary.end_reason == "arrived"


def test_a_friction_stall_on_a_lemniscate_finishes(paper):
    """A closed figure-eight on planar2 with the paper's friction: the paper's controller
    without correction stalled at lambda = 0.12; the stall guard makes it finish, and
    with the correction it finishes near the plant's minimum time."""
    dynamics, _, _ = paper
    t = np.linspace(0.0, 2.0 * np.pi, 40, endpoint=False)
    curve = FrenetCurve(np.column_stack([0.4 + 0.1 * np.sin(t), 0.06 * np.sin(2 * t)]),
                        closed=True)
    lemniscate = PathDynamics(dynamics.robot, curve)
    plan = MinTimePlanner(lemniscate).plan([-0.2, 1.6])
    rows = ParametricTorqueRows(lemniscate.robot, plan.joint_path)
    settings = runs.PlantSettings(disturbances=FRICTION)
    for enabled, bound in ((False, 5.0), (True, 0.1)):
        spec = runs.RunSpec(case="lemniscate", plant=settings,
                            correction=CorrectionSettings(enabled=enabled))
        result = runs.run(spec, lemniscate, plan)
        assert result.summary.max_path_error_mm <= bound, enabled
        t_min = _check_arrival(result, plan, settings, lemniscate, rows,
                               slack=1.10 if enabled else 2.0)
        assert t_min > plan.duration  # friction makes the real arm slower than its plan


def _shipped(name):
    """A shipped experiment: its path dynamics, its plan and the run its file describes."""
    experiment = load_experiment(name)
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics).plan(experiment.q_start)
    spec = runs.specs_from_tables(experiment.tables, experiment.robot.nv,
                                  robot=experiment.robot)[0]
    return dynamics, plan, spec


@pytest.mark.parametrize("name", ["ur5", "planar3"])
def test_shipped_experiments_with_friction_and_mass_error(name):
    """Their files: friction and masses x 1.2 unknown to the controller (13.1 and 9.84 mm
    before the correction); undisturbed with the 100 %-limit plan."""
    dynamics, plan, spec = _shipped(name)
    assert spec.plant.mass_scale == 1.2 and spec.plant.disturbances.friction is not None
    disturbed = runs.run(spec, dynamics, plan).summary
    assert disturbed.max_path_error_mm <= 2.0
    assert disturbed.end_reason == "arrived"
    undisturbed = runs.run(dataclasses.replace(spec, plant=runs.PlantSettings()),
                           dynamics, plan).summary
    assert undisturbed.max_path_error_mm <= 0.1
    assert undisturbed.completion_time_s <= 1.02 * plan.duration


def test_ur5_with_an_unknown_2_kg_payload_and_friction():
    dynamics, plan, spec = _shipped("ur5_payload")
    assert spec.plant.payload == 2.0 and spec.plant.disturbances.friction is not None
    summary = runs.run(spec, dynamics, plan).summary
    assert summary.max_path_error_mm <= 3.0
    assert summary.end_reason == "arrived"


@pytest.mark.parametrize("closed", [False, True], ids=["repeated_waypoint", "closed"])
def test_a_loop_is_run_once_round_not_finished_at_its_start(paper, closed):
    """A loop given by repeating its first waypoint (an open curve whose ends meet) or
    as ``closed=True``: the start is located at s = 0, not at s = L, so no controller
    reports FINISHED at t = 0 (the proposed one did, with 0 mm error) or crashes with a
    PathDomainError (the conventional one did)."""
    dynamics, _, _ = paper
    t = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=not closed)
    curve = FrenetCurve(np.column_stack([0.4 + 0.1 * np.cos(t), 0.1 * np.sin(t)]),
                        closed=closed)
    loop = PathDynamics(dynamics.robot, curve)
    plan = MinTimePlanner(loop).plan([-0.5, 1.2])
    for kind in (runs.ControllerKind.PROPOSED, runs.ControllerKind.CONVENTIONAL):
        summary = runs.run(runs.RunSpec(case="loop", controller=kind), loop, plan).summary
        assert summary.completion_time_s > 0.9 * plan.duration, kind
        # the conventional controller stops where its time law ends (about lambda = 1)
        tolerance = 1e-3 if kind is runs.ControllerKind.PROPOSED else 2e-2
        assert summary.final_progress == pytest.approx(1.0, abs=tolerance), kind
    assert summary.max_path_error_mm < 50  # the conventional one, on its own plan


def test_ur5_with_heavier_links_runs_without_a_round_off_crash():
    """masses x 1.2, no friction: this run died with 'controller torque leaves the limits
    by 4.76e-09 (relative)'; the command is now clipped and the run arrives."""
    experiment = load_experiment("ur5")
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics).plan(experiment.q_start)
    summary = runs.run(runs.RunSpec(case="x", plant=runs.PlantSettings(mass_scale=1.2)),
                       dynamics, plan).summary
    assert summary.end_reason == "arrived"
    assert summary.max_path_error_mm <= 0.1
    assert summary.peak_torque_ratio <= 1.0 + 1e-12


def test_torque_noise_does_not_spoil_the_estimate(paper):
    """Torque noise of 5 % of the limits every period, friction and masses x 1.2: the
    residual it leaves weighs the prior (0.19 mm measured; with the noise level fixed at
    1 % the early estimates chased the noise: 2.1 mm on the exact model)."""
    from pathtrack.sim import TorqueNoise

    dynamics, plan, rows = paper
    noise = TorqueNoise(std=0.05 * np.maximum(np.abs(dynamics.robot.tau_min),
                                              dynamics.robot.tau_max))
    for kw in ({}, {"mass_scale": 1.2}):
        settings = runs.PlantSettings(disturbances=Disturbances(friction=PAPER_FRICTION_PLANAR2,
                                                                noise=noise), **kw)
        for seed in range(2):
            result = runs.run(runs.RunSpec(case="noise", plant=settings, seed=seed),
                              dynamics, plan)
            assert result.summary.max_path_error_mm <= 1.0, (kw, seed)
            _check_arrival(result, plan, settings, dynamics, rows, slack=1.15)


def _pose_circle_run(robot, q_start, rotation, plant):
    """A pose path: a 0.1 m circle through the tool's start, the orientation held."""
    from pathtrack.paths import CylindricalCircle, PoseCoordinates
    from pathtrack.paths.pose import ConstantOrientation

    tool = robot.tool_placement(np.asarray(q_start, dtype=float))
    circle = CylindricalCircle(center=tool.translation - rotation[:, 0] * 0.1, radius=0.1,
                               rotation=rotation)
    dynamics = PathDynamics(robot, PoseCoordinates(circle, ConstantOrientation(tool.rotation)))
    plan = MinTimePlanner(dynamics).plan(q_start)
    results = {kind: runs.run(runs.RunSpec(case="pose", controller=kind, plant=plant),
                              dynamics, plan).summary
               for kind in (runs.ControllerKind.PROPOSED, runs.ControllerKind.CONVENTIONAL)}
    return plan, results


def test_paths_and_robots_not_tuned_for():
    """ur5 on a tilted circle and panda with a joint locked, plans at 100 % of the limits
    (1.2 and 10.1 mm off undisturbed before; the conventional controller 0.45 mm on panda):
    undisturbed within 0.1 mm, and with friction and masses x 1.2 unknown within 2 mm.
    The URDF velocity limits bind on both plans, where the torques are below their limits:
    undisturbed, the conventional controller is 0.56 mm off on ur5 and 0.058 mm on panda
    (42 and 8.4 x the proposed one; 34.5 and 25.0 mm with velocity_limits=False)."""
    import pinocchio as pin

    from pathtrack import load_robot
    from pathtrack.sim import JointFriction

    ur5 = load_experiment("ur5").robot
    locks = ["panda_joint3"]  # and the fingers, locked by default
    unlimited = load_robot("panda", locked_joints=locks)
    limits = 0.3 * np.maximum(np.abs(unlimited.tau_min), unlimited.tau_max)
    panda = load_robot("panda", locked_joints=locks, torque_limits=limits)
    cases = [
        (ur5, [0.0, -1.2, 1.6, -1.9, -1.57, 0.0], pin.utils.rpyToMatrix(0.5, 0.3, 0.0),
         JointFriction(coulomb=[1.0, 1.0, 0.5, 0.1, 0.1, 0.1],
                       viscous=[2.0, 2.0, 1.0, 0.2, 0.2, 0.2])),
        (panda, [0.0, -0.6, -1.9, 0.3, 1.6, 0.8], np.eye(3),
         JointFriction(coulomb=0.03 * limits, viscous=0.03 * limits)),
    ]
    for robot, q_start, rotation, friction in cases:
        plan, calm = _pose_circle_run(robot, q_start, rotation, runs.PlantSettings())
        proposed = calm[runs.ControllerKind.PROPOSED]
        assert proposed.max_path_error_mm <= 0.1, robot.name
        assert proposed.end_reason == "arrived"
        assert proposed.completion_time_s <= 1.02 * plan.duration
        assert calm[runs.ControllerKind.CONVENTIONAL].max_path_error_mm > \
            5 * proposed.max_path_error_mm
        _, disturbed = _pose_circle_run(robot, q_start, rotation, runs.PlantSettings(
            disturbances=Disturbances(friction=friction), mass_scale=1.2))
        assert disturbed[runs.ControllerKind.PROPOSED].max_path_error_mm <= 2.0, robot.name
        assert disturbed[runs.ControllerKind.PROPOSED].end_reason == "arrived"
