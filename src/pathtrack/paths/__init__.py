"""Path coordinate systems (Section II-A), one family per module."""

from pathtrack.paths.base import PathCoordinates
from pathtrack.paths.cylindrical import CylindricalCircle
from pathtrack.paths.frenet import FrenetCurve
from pathtrack.paths.heading import HeadingCoordinates
from pathtrack.paths.line import StraightLine
from pathtrack.paths.polar import PolarCircle
from pathtrack.paths.pose import (
    ConstantOrientation,
    DesiredOrientation,
    KeyOrientations,
    PoseCoordinates,
)
from pathtrack.paths.spherical import SphericalCircle

__all__ = [
    "ConstantOrientation",
    "CylindricalCircle",
    "DesiredOrientation",
    "FrenetCurve",
    "HeadingCoordinates",
    "KeyOrientations",
    "PathCoordinates",
    "PolarCircle",
    "PoseCoordinates",
    "SphericalCircle",
    "StraightLine",
]
