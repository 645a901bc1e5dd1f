"""The same code on planar3 (x, y, phi) and ur5 (pose coordinates), with friction and a
plant 20 % heavier than the controller's model: the proposed controller reaches
lambda = 1 with a bounded path error, within the limits, and beats computed torque."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import runs
from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import load_experiment
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings, resample_torques

#: Bounds on the proposed controller's path error, about 3 x what was measured
#: (planar3 0.0158 mm, ur5 0.0368 mm; the conventional one: 38.9 and 134 mm).
BOUNDS_MM = {"planar3": 0.05, "ur5": 0.1}


@pytest.fixture(scope="module", params=sorted(BOUNDS_MM))
def case(request):
    experiment = load_experiment(request.param)
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=1000)).plan(experiment.q_start)
    specs = runs.specs_from_tables(experiment.tables, experiment.robot.nv)
    results = {s.controller.value: runs.run(s, dynamics, plan) for s in specs
               if s.controller is not runs.ControllerKind.TIME_SCALING}
    return request.param, dynamics, plan, results


def test_plan_saturates_and_keeps_the_limits_at_1khz(case):
    name, dynamics, plan, _ = case
    samples = resample_torques(plan, dynamics, rate_hz=1000.0)
    assert 0.999 < samples.peak_ratio <= 1 + 1e-6, name


def test_proposed_reaches_the_end_with_a_bounded_error(case):
    name, dynamics, plan, results = case
    proposed = results["proposed"].summary
    conventional = results["conventional"].summary
    assert proposed.finished
    assert proposed.max_path_error_mm < BOUNDS_MM[name]
    assert conventional.max_path_error_mm > 20.0
    tau = results["proposed"].rollout.tau_cmd
    robot = dynamics.robot
    assert np.all(tau <= robot.tau_max * (1 + 1e-12)) and np.all(tau >= robot.tau_min * (1 + 1e-12))
    assert proposed.completion_time_s > plan.duration  # slowed down by the disturbances
