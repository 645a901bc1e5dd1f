"""Robot + path systems used by the dynamics tests (the helpers add more families)."""

from __future__ import annotations

import numpy as np

from pathtrack import PolarCircle, load_robot
from pathtrack.dynamics import PathDynamics, solve_ik


def _planar2_circle():
    robot = load_robot("planar2", friction=[0.4, 0.2])
    coords = PolarCircle([0.4, 0.0], 0.1)
    return PathDynamics(robot, coords), np.array([-0.5, 1.2])


SYSTEMS = {"planar2-polar": _planar2_circle}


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
