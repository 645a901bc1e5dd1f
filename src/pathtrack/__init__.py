"""pathtrack: minimum-time planning and torque-saturation-aware path tracking.

The method is Arai, Tanie, Tachi, "Path Tracking Control of a Manipulator
Considering Torque Saturation", IEEE Trans. Ind. Electron. 41(1), 1994.
"""

from pathtrack.control import (  # noqa: E402
    ComputedTorqueController,
    PathTrackingController,
    SpeedLaw,
    TimeScalingController,
    TrackingGains,
)

# The rest of the pipeline, for ``from pathtrack import ...`` (each imports its layer).
from pathtrack.dynamics import PathDynamics  # noqa: E402
from pathtrack.exceptions import (
    ConfigError,
    InfeasiblePathError,
    KinematicsError,
    LimitsError,
    ModelError,
    PathDefinitionError,
    PathDomainError,
    PathtrackError,
    PathtrackWarning,
    ShapeError,
    SimulationDiverged,
    SolverError,
)
from pathtrack.paths import (
    ConstantOrientation,
    CylindricalCircle,
    FrenetCurve,
    HeadingCoordinates,
    KeyOrientations,
    PathCoordinates,
    PolarCircle,
    PoseCoordinates,
    SphericalCircle,
    StraightLine,
)
from pathtrack.planning import (  # noqa: E402
    MinTimePlanner,
    PathProfile,
    PlannerSettings,
    UncertaintySet,
)
from pathtrack.robot import OperationalSpace, RobotModel, load_robot, robot_names

__version__ = "0.1.0"

__all__ = [
    "ComputedTorqueController",
    "MinTimePlanner",
    "PathDynamics",
    "PathProfile",
    "PathTrackingController",
    "PlannerSettings",
    "UncertaintySet",
    "SpeedLaw",
    "TimeScalingController",
    "TrackingGains",
    "ConfigError",
    "ConstantOrientation",
    "CylindricalCircle",
    "FrenetCurve",
    "HeadingCoordinates",
    "KeyOrientations",
    "PoseCoordinates",
    "SphericalCircle",
    "StraightLine",
    "InfeasiblePathError",
    "KinematicsError",
    "LimitsError",
    "ModelError",
    "OperationalSpace",
    "PathCoordinates",
    "PathDefinitionError",
    "PathDomainError",
    "PathtrackError",
    "PathtrackWarning",
    "PolarCircle",
    "RobotModel",
    "ShapeError",
    "SimulationDiverged",
    "SolverError",
    "__version__",
    "load_robot",
    "robot_names",
]
