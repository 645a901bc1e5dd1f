"""Exceptions and warnings raised by pathtrack.

Every error a user can cause derives from :class:`PathtrackError`, so one
``except PathtrackError`` catches them all; messages say what was received and
what was expected, and lookups that fail list the valid names.
"""

from __future__ import annotations

from typing import Any


class PathtrackError(Exception):
    """Base class of every error raised by pathtrack."""


class ShapeError(PathtrackError, ValueError):
    """An array has the wrong shape or holds a non-finite value."""


class ModelError(PathtrackError):
    """A robot model cannot be built: bad URDF, unknown robot, frame or joint."""


class LimitsError(PathtrackError):
    """Torque (or other) limits are missing, not positive, or of the wrong shape."""


class PathDefinitionError(PathtrackError):
    """A path coordinate system was defined with inconsistent parameters."""


class PathDomainError(PathtrackError):
    """A point lies where a path coordinate system is not defined.

    Attributes:
        s: The path parameter at or near the failure, when known.
    """

    def __init__(self, message: str, s: float | None = None) -> None:
        super().__init__(message)
        self.s = s


class KinematicsError(PathtrackError):
    """Inverse kinematics failed, or the arm passes a singular configuration.

    Attributes:
        s: The path parameter where it failed, when known.
    """

    def __init__(self, message: str, s: float | None = None) -> None:
        super().__init__(message)
        self.s = s


class InfeasiblePathError(PathtrackError):
    """No motion along the path satisfies the limits.

    Attributes:
        s: Path parameter where the motion becomes impossible.
        s_index: Grid index of that point, when the failure is on a grid.
        joint: Name of the joint whose limit makes it fail, when known.
    """

    def __init__(
        self,
        message: str,
        s: float | None = None,
        s_index: int | None = None,
        joint: str | None = None,
    ) -> None:
        super().__init__(message)
        self.s = s
        self.s_index = s_index
        self.joint = joint


class SolverError(PathtrackError):
    """A QP solver failed.

    Attributes:
        problem: The problem that failed (a ``qpsolvers.Problem``), when available.
        solution: The solver's answer, when available.
    """

    def __init__(self, message: str, problem: Any = None, solution: Any = None) -> None:
        super().__init__(message)
        self.problem = problem
        self.solution = solution


class SimulationDiverged(PathtrackError):
    """The simulated state became non-finite or left the model's domain."""


class ConfigError(PathtrackError):
    """An experiment file is missing a key or holds a value of the wrong kind."""


class PathtrackWarning(UserWarning):
    """Base class of the warnings pathtrack issues."""
