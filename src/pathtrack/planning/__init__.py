"""Minimum-time planning along a path: constraints, the TOPP core and the planned profile."""

from pathtrack.planning.constraints import PathInequalities
from pathtrack.planning.planner import (
    MinTimePlanner,
    Plan,
    PlannerSettings,
    TorqueSamples,
    resample_torques,
    torque_coefficients,
)
from pathtrack.planning.profile import PathProfile, ProfileFileError, ProfileSamples
from pathtrack.planning.topp import (
    admissible_velocity_curve,
    constraint_violation,
    controllable_sets,
    node_times,
    solve_topp,
)
from pathtrack.planning.uncertainty import MAX_VERTICES, ModelVariant, UncertaintySet

__all__ = [
    "MAX_VERTICES",
    "ModelVariant",
    "UncertaintySet",
    "MinTimePlanner",
    "Plan",
    "PlannerSettings",
    "TorqueSamples",
    "resample_torques",
    "torque_coefficients",
    "PathInequalities",
    "PathProfile",
    "ProfileFileError",
    "ProfileSamples",
    "admissible_velocity_curve",
    "constraint_violation",
    "controllable_sets",
    "node_times",
    "solve_topp",
]
