"""Robot + path systems used by the dynamics tests (the helpers add more families)."""

from __future__ import annotations

import numpy as np

from pathtrack import PolarCircle, load_robot
from pathtrack.dynamics import PathDynamics, solve_ik
from pathtrack.paths import (
    ConstantOrientation,
    CylindricalCircle,
    FrenetCurve,
    HeadingCoordinates,
    PoseCoordinates,
)


def _planar2_circle():
    robot = load_robot("planar2", friction=[0.4, 0.2])
    coords = PolarCircle([0.4, 0.0], 0.1)
    return PathDynamics(robot, coords), np.array([-0.5, 1.2])


def _planar3_heading():
    robot = load_robot("planar3")
    waypoints = [[0.45, -0.15], [0.52, 0.0], [0.45, 0.12], [0.32, 0.16], [0.25, 0.05]]
    coords = HeadingCoordinates(FrenetCurve(waypoints), 0.0)
    return PathDynamics(robot, coords), np.array([-0.6, 1.2, -0.6])


def _ur5_pose():
    robot = load_robot("ur5", friction=np.linspace(0.5, 0.1, 6))
    q0 = np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0])
    placement = robot.tool_placement(q0)
    circle = CylindricalCircle(placement.translation - np.array([0.1, 0.0, 0.0]), 0.1)
    coords = PoseCoordinates(circle, ConstantOrientation(placement.rotation))
    return PathDynamics(robot, coords), q0


SYSTEMS = {"planar2-polar": _planar2_circle, "planar3-heading-frenet": _planar3_heading,
           "ur5-pose-cylindrical": _ur5_pose}


def build_system(name):
    """Return ``(dynamics, q_on_path(s), q_seed)`` for a named system."""
    dynamics, q_seed = SYSTEMS[name]()
    cache: dict[float, np.ndarray] = {}

    def q_on_path(s: float) -> np.ndarray:
        key = round(float(s), 12)
        if key not in cache:
            q = solve_ik(dynamics, s, q_seed, damped=True)
            cache[key] = solve_ik(dynamics, s, q)
        return cache[key]

    return dynamics, q_on_path, q_seed
