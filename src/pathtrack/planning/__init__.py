"""Minimum-time planning along a path: constraints, the TOPP core and the planned profile."""

from pathtrack.planning.constraints import PathInequalities
from pathtrack.planning.profile import PathProfile, ProfileFileError, ProfileSamples
from pathtrack.planning.topp import (
    admissible_velocity_curve,
    constraint_violation,
    controllable_sets,
    node_times,
    solve_topp,
)

__all__ = [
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
