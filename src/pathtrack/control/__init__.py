"""Controllers: the paper's path tracking controller and its baselines."""

from pathtrack.control.base import Controller, ControlOutput, ControlStatus, PlantState
from pathtrack.control.computed_torque import ComputedTorqueController
from pathtrack.control.gains import TrackingGains
from pathtrack.control.path_tracking import PathTrackingController, SpeedLaw
from pathtrack.control.projection import Projector, ReachableSet, reachable_set, sdd_interval
from pathtrack.control.time_scaling import TimeScalingController

__all__ = [
    "ComputedTorqueController",
    "ControlOutput",
    "ControlStatus",
    "Controller",
    "PathTrackingController",
    "PlantState",
    "Projector",
    "ReachableSet",
    "SpeedLaw",
    "TimeScalingController",
    "TrackingGains",
    "reachable_set",
    "sdd_interval",
]
