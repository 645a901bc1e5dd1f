"""Redundant arms in closed loop: panda on a tilted pose circle (nv = 7, m = 6) and ur5 on
a position circle (nv = 6, m = 3), from their shipped experiment files, on plants the
controller does not know."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pathtrack import runs
from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import load_experiment
from pathtrack.planning.planner import MinTimePlanner, resample_torques


@pytest.fixture(scope="module", params=["panda", "ur5_position"])
def redundant(request):
    """``(experiment, dynamics, plan, spec)`` of a shipped redundant-arm experiment."""
    experiment = load_experiment(request.param)
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    settings = dataclasses.replace(experiment.planner, velocity_limits=True)
    plan = MinTimePlanner(dynamics, settings).plan(experiment.q_start)
    spec = runs.specs_from_tables(experiment.tables, experiment.robot.nv,
                                  robot=experiment.robot)[0]
    return experiment, dynamics, plan, spec


def _run(redundant, plant, controller=runs.ControllerKind.PROPOSED):
    experiment, dynamics, plan, spec = redundant
    result = runs.run(dataclasses.replace(spec, plant=plant, controller=controller),
                      dynamics, plan)
    robot = experiment.robot
    # every step: no torque beyond a limit, no joint beyond a position limit
    assert result.summary.peak_torque_ratio <= 1.0 + 1e-9
    q = np.asarray(result.rollout.q)
    assert np.all(q >= robot.model.lowerPositionLimit)
    assert np.all(q <= robot.model.upperPositionLimit)
    return result


def test_the_plan_keeps_torque_and_velocity_limits(redundant):
    experiment, dynamics, plan, _ = redundant
    robot = experiment.robot
    assert dynamics.redundancy > 0
    samples = resample_torques(plan, dynamics)
    assert samples.peak_ratio <= 1.0 + 1e-6
    speed = np.abs(plan.joint_path.dq) * plan.profile.sd_nodes[:, None]
    assert np.all(speed <= robot.model.velocityLimit)
    assert np.max(speed / robot.model.velocityLimit) > 0.99  # they bind somewhere
    # and between the nodes (the planned sd there, q' of the joint path's quintic)
    path = plan.joint_path
    s = np.linspace(path.s[0], path.s[-1], 10 * (path.num_nodes - 1) + 1)
    between = np.array([np.abs(path.evaluate(si, robot)[1]) for si in s])
    assert np.all(between * plan.profile.sd(s)[:, None] <= robot.model.velocityLimit)
    q = samples.q
    assert np.all(q >= robot.model.lowerPositionLimit)
    assert np.all(q <= robot.model.upperPositionLimit)


def test_undisturbed_the_arm_stays_on_the_path_and_on_its_joint_path(redundant):
    """Measured: panda 0.0139 mm, 0.0007 deg, 1.0041 x the plan, posture within 0.0017 rad;
    ur5 0.0641 mm, 1.0026 x (1.0119 x before the last period's braking was held to sd = 0:
    it bounced to sd = -0.46 at sf), 0.0003 rad. Conventional: 0.271 and 0.093 mm (ur5's
    plan is mostly at its velocity limits, where the torques leave the conventional
    controller room)."""
    _, dynamics, plan, _ = redundant
    result = _run(redundant, runs.PlantSettings())
    summary = result.summary
    assert summary.end_reason == "arrived"
    assert summary.max_path_error_mm <= 0.1
    if dynamics.coords.dim == 6:
        assert summary.max_orientation_error_deg <= 0.05
    assert summary.completion_time_s <= 1.01 * plan.duration
    assert np.nanmax(result.rollout.diagnostics["null_error"]) <= 0.05


def test_friction_and_a_payload_the_controller_does_not_know(redundant):
    """The file's plant (Coulomb and viscous friction, a 1 kg payload), and each alone:
    within 1 mm with friction, 3 mm with the payload (measured 0.014-0.069 mm), the
    posture within 0.05 rad of the joint path (0.0045-0.009 rad; 0.40 rad with the payload
    before the posture took the lead where no sdd left it feasible); the conventional
    controller leaves the path by 36.9 and 10.1 mm on the file's plant."""
    _, _, plan, spec = redundant
    friction = _run(redundant, runs.PlantSettings(disturbances=spec.plant.disturbances))
    assert friction.summary.max_path_error_mm <= 1.0
    assert friction.summary.end_reason == "arrived"
    payload = _run(redundant, runs.PlantSettings(payload=spec.plant.payload))
    assert spec.plant.payload == 1.0
    assert payload.summary.max_path_error_mm <= 3.0
    assert payload.summary.end_reason == "arrived"
    both = _run(redundant, spec.plant)
    assert both.summary.max_path_error_mm <= 3.0
    assert both.summary.end_reason == "arrived"
    for result in (friction, payload, both):
        assert np.nanmax(result.rollout.diagnostics["null_error"]) <= 0.05
    conventional = _run(redundant, spec.plant, runs.ControllerKind.CONVENTIONAL)
    assert conventional.summary.max_path_error_mm > 20 * both.summary.max_path_error_mm


def test_a_closed_figure_eight_it_was_not_tuned_for(redundant):
    """A figure-eight (a closed Frenet curve, 0.73 m long) in the tilted plane, from the
    tool's start: the joint path closes, and on the file's plant (friction and the 1 kg
    payload) the arm stays within 1 mm (measured 0.103 mm on panda, 0.146 on ur5; the
    conventional controller 286 and 29.4 mm)."""
    import pinocchio as pin

    from pathtrack.paths import FrenetCurve, PoseCoordinates
    from pathtrack.paths.pose import ConstantOrientation

    experiment, dynamics, _, spec = redundant
    robot = experiment.robot
    tool = robot.tool_placement(np.asarray(experiment.q_start, dtype=float))
    R = pin.utils.rpyToMatrix(0.4, 0.3, 0.0)
    u = np.linspace(0.0, 2 * np.pi, 41)[:-1]
    eight = np.stack([0.12 * np.sin(u), 0.12 * np.sin(u) * np.cos(u)], axis=1)
    curve = FrenetCurve(tool.translation + eight @ R[:, :2].T, closed=True)
    coords = (PoseCoordinates(curve, ConstantOrientation(tool.rotation))
              if dynamics.coords.dim == 6 else curve)
    figure = PathDynamics(robot, coords)
    plan = MinTimePlanner(figure).plan(experiment.q_start)
    assert np.abs(plan.joint_path.q[-1] - plan.joint_path.q[0]).max() < 1e-9
    result = runs.run(dataclasses.replace(spec, plant=spec.plant), figure, plan)
    assert result.summary.end_reason == "arrived"
    assert result.summary.max_path_error_mm <= 1.0
    assert result.summary.peak_torque_ratio <= 1.0 + 1e-9
