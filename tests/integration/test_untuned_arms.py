"""An arm nothing was tuned for: xarm7 (7 joints) on a tilted pose circle, with joint
friction the controller does not know.

Its last link weighs 0.17 kg, so Coulomb friction of 3 % of the limits makes the plant
stiff (lambda = 2.2e5 1/s): the simulator must take enough RK4 substeps to stay stable
(at the default 4 it blew up), and static friction on the light wrist must not hold an
orientation error at the end (it held 0.09 deg, and the run never arrived)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import runs
from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import experiment_from_dict
from pathtrack.planning.planner import MinTimePlanner
from pathtrack.robot import load_robot

TORQUE_LIMITS = [25.0, 25.0, 15.0, 15.0, 15.0, 10.0, 10.0]  # 50 % of the URDF's
Q_START = [0.0, -0.3, 0.0, 1.0, 0.0, 1.3, 0.0]


def _tables():
    """A 0.1 m circle through the tool's start in a plane tilted by rpy (0.4, 0.3, 0), the
    start orientation held; friction (Coulomb and viscous) of 3 % of the limits."""
    robot = load_robot("xarm7", torque_limits=TORQUE_LIMITS)
    tool = robot.tool_placement(np.array(Q_START))
    rotation = pin.rpy.rpyToMatrix(0.4, 0.3, 0.0)
    friction = [0.03 * t for t in TORQUE_LIMITS]
    return {
        "name": "xarm7",
        "robot": {"name": "xarm7", "torque_limits": TORQUE_LIMITS},
        "path": {"type": "pose",
                 "position": {"type": "cylindrical", "radius": 0.1,
                              "center": (tool.translation - 0.1 * rotation[:, 0]).tolist(),
                              "rotation": rotation.tolist()},
                 "orientation": {"rpy": pin.rpy.matrixToRpy(tool.rotation).tolist()}},
        "start": {"q": Q_START},
        "planner": {"grid_points": 300},
        "plant": {"friction_coulomb": friction, "friction_viscous": friction},
    }


@pytest.fixture(scope="module")
def xarm7_with_friction():
    experiment = experiment_from_dict(_tables())
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, experiment.planner).plan(experiment.q_start)
    (spec,) = runs.specs_from_tables(experiment.tables, experiment.robot.nv,
                                     robot=experiment.robot)
    return dynamics, plan, spec, runs.run(spec, dynamics, plan)


def test_the_stiff_friction_gets_the_substeps_it_needs(xarm7_with_friction):
    dynamics, plan, spec, result = xarm7_with_friction
    assert spec.plant.substeps is None  # automatic
    plant = runs.make_plant(spec.plant, dynamics)
    needed = plant.stable_substeps(plan.joint_path.q, spec.dt)
    assert needed >= 90  # measured 99 (lambda = 2.2e5 1/s at 1 ms)
    assert int(result.rollout.metadata["substeps"]) >= needed


def test_the_arm_arrives_on_the_path_despite_friction_on_its_light_wrist(xarm7_with_friction):
    """Measured (grid of 300): 0.030 mm and 0.29 deg at most, arrived at 0.954 s, 1.076 x
    the plant's own minimum time (0.887 s with its friction; the plan's is 0.804 s).
    Before the Coulomb compensation took the direction that closes the normal error, the
    arm came to rest at lambda = 1 with the orientation 0.09 deg off (outside the arrival
    tolerance of 1e-3) and reached its time limit."""
    dynamics, plan, spec, result = xarm7_with_friction
    summary = result.summary
    assert summary.end_reason == "arrived"
    assert summary.max_path_error_mm <= 0.1
    assert summary.max_orientation_error_deg <= 0.5
    own = runs.plant_minimum_time(spec.plant, dynamics, plan)
    assert own > plan.duration  # the friction takes torque from the motion
    assert summary.completion_time_s <= 1.10 * own
    assert summary.peak_torque_ratio <= 1.0 + 1e-9
