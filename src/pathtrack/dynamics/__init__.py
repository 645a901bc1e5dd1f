"""The equation of motion in path coordinates and the arm along the path."""

from pathtrack.dynamics.joint_path import (
    IKSettings,
    JointPath,
    check_position_limits,
    compute_joint_path,
    solve_ik,
    solve_ik_point,
)
from pathtrack.dynamics.path_dynamics import PathDynamics, PathState

__all__ = [
    "IKSettings",
    "JointPath",
    "PathDynamics",
    "PathState",
    "check_position_limits",
    "compute_joint_path",
    "solve_ik",
    "solve_ik_point",
]
