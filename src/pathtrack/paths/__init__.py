"""Path coordinate systems (Section II-A), one family per module."""

from pathtrack.paths.base import PathCoordinates
from pathtrack.paths.polar import PolarCircle

__all__ = ["PathCoordinates", "PolarCircle"]
