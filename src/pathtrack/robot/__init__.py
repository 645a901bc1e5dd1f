"""Robot models: URDF arms through Pinocchio, tool frames, torque limits."""

from pathtrack.robot.loading import (
    REGISTRY,
    RobotEntry,
    example_robot_data_dir,
    load_robot,
    parse_urdf,
    robot_names,
    shipped_robots_dir,
)
from pathtrack.robot.model import RobotModel, ToolDynamics, ToolKinematics
from pathtrack.robot.spaces import OperationalSpace, difference, integrate, wrap_angle
from pathtrack.robot.variants import (
    with_link_errors,
    with_link_mass_scales,
    with_payload,
    with_scaled_masses,
)

__all__ = [
    "REGISTRY",
    "OperationalSpace",
    "RobotEntry",
    "RobotModel",
    "ToolDynamics",
    "ToolKinematics",
    "difference",
    "example_robot_data_dir",
    "integrate",
    "wrap_angle",
    "load_robot",
    "parse_urdf",
    "robot_names",
    "shipped_robots_dir",
    "with_link_errors",
    "with_link_mass_scales",
    "with_payload",
    "with_scaled_masses",
]
