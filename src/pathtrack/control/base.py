"""The controller contract: plant state in, joint torque and a status out.

A controller runs at its own period (the paper's controller samples the arm,
computes one torque, and the actuators hold it until the next sample; see
:func:`pathtrack.sim.simulate`). Each call gets the measured
:class:`PlantState` and returns a :class:`ControlOutput`: the torque command,
a :class:`ControlStatus` saying how it was obtained, the progress ``lambda``
of eq (25) and a few float diagnostics.
"""

from __future__ import annotations

import abc
import dataclasses
import enum
import math
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from pathtrack.arrays import FloatArray
from pathtrack.exceptions import ShapeError


def _read_only_vector(value: npt.ArrayLike, name: str) -> FloatArray:
    array = np.array(value, dtype=float)
    if array.ndim != 1:
        raise ShapeError(f"{name} must be a vector, got shape {array.shape}")
    array.setflags(write=False)
    return array


@dataclasses.dataclass(frozen=True, eq=False)
class PlantState:
    """The measured state of the arm at one sampling instant.

    Attributes:
        t: Time, in [s].
        q: Configuration, shape ``(nq,)``, in [rad] ([m] for prismatic joints).
        v: Joint velocity, shape ``(nv,)``, in [rad/s] ([m/s] for prismatic joints).

    The arrays are read-only copies of what was passed in.
    """

    t: float
    q: FloatArray
    v: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "t", float(self.t))
        object.__setattr__(self, "q", _read_only_vector(self.q, "configuration q"))
        object.__setattr__(self, "v", _read_only_vector(self.v, "joint velocity v"))

    @classmethod
    def _trusted(cls, t: float, q: FloatArray, v: FloatArray) -> PlantState:
        """Wrap arrays the caller owns (float, 1-D) without copying; they are made read-only.

        For the simulator's hot loop, which never touches ``q`` and ``v`` again.
        """
        q.setflags(write=False)
        v.setflags(write=False)
        state = object.__new__(cls)
        object.__setattr__(state, "t", t)
        object.__setattr__(state, "q", q)
        object.__setattr__(state, "v", v)
        return state

    def __repr__(self) -> str:
        return (
            f"PlantState(t={self.t:.6g}, q={np.array2string(self.q, precision=4)}, "
            f"v={np.array2string(self.v, precision=4)})"
        )


class ControlStatus(enum.IntEnum):
    """How a controller obtained its torque. The integer codes are stable (stored in rollouts).

    Members:
        OK: The commanded accelerations are realised within the torque limits.
        SATURATED: A joint is at its torque limit; the command is still exact.
        PROJECTED: The normal acceleration had to be projected onto the
            reachable set (Section IV-A: ``xdd_a != xdd_c``).
        FALLBACK: A QP failed and a safe command was used instead.
        FINISHED: The progress ``lambda`` of eq (25) reached 1; the run is over.
    """

    OK = 0
    SATURATED = 1
    PROJECTED = 2
    FALLBACK = 3
    FINISHED = 4


@dataclasses.dataclass(frozen=True, eq=False)
class ControlOutput:
    """One controller answer.

    Attributes:
        tau: Commanded joint torque, shape ``(nv,)``, in [N m] ([N] for
            prismatic joints); a read-only copy. It is not checked for
            finiteness here: :func:`pathtrack.sim.simulate` raises
            :class:`~pathtrack.exceptions.SimulationDiverged` on a non-finite command.
        status: How the torque was obtained.
        progress: ``lambda = (s - s0) / (sf - s0)`` of eq (25), in [-]; NaN
            when the controller has no path progress.
        diagnostics: Named floats (e.g. QP solve time in [s]); a copy.
    """

    tau: FloatArray
    status: ControlStatus = ControlStatus.OK
    progress: float = math.nan
    diagnostics: Mapping[str, float] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        tau = self.tau
        if type(tau) is np.ndarray and tau.dtype == np.float64 and tau.ndim == 1:
            tau = tau.copy()  # the common case, without np.array's conversions
            tau.setflags(write=False)
        else:
            tau = _read_only_vector(tau, "torque tau")
        object.__setattr__(self, "tau", tau)
        if type(self.status) is ControlStatus and type(self.progress) is float:
            object.__setattr__(self, "diagnostics", dict(self.diagnostics))
            return
        try:
            status = ControlStatus(self.status)
        except ValueError:
            names = [member.name for member in ControlStatus]
            raise ValueError(
                f"status {self.status!r} is not a ControlStatus; expected one of {names}"
            ) from None
        object.__setattr__(self, "status", status)
        object.__setattr__(self, "progress", float(self.progress))
        diagnostics = {str(key): float(value) for key, value in self.diagnostics.items()}
        object.__setattr__(self, "diagnostics", diagnostics)

    @classmethod
    def _trusted(
        cls, tau: FloatArray, status: ControlStatus, progress: float,
        diagnostics: dict[str, float],
    ) -> ControlOutput:
        """Wrap a fresh float64 vector and a fresh dict the caller owns, without copies.

        For a controller's hot loop: ``tau`` (made read-only here) and
        ``diagnostics`` must not be used by the caller afterwards; ``status`` is a
        :class:`ControlStatus`, ``diagnostics`` maps names to floats.
        """
        tau.setflags(write=False)
        out = object.__new__(cls)
        object.__setattr__(out, "tau", tau)
        object.__setattr__(out, "status", status)
        object.__setattr__(out, "progress", float(progress))
        object.__setattr__(out, "diagnostics", diagnostics)
        return out


class Controller(abc.ABC):
    """Base class of the controllers: a torque for each sampled plant state.

    A controller keeps whatever memory it needs (integrators, warm starts, the
    last path parameter) and initialises all of it in :meth:`reset`, which the
    simulator calls once with the initial state before the first
    :meth:`compute`.
    """

    def reset(self, state: PlantState) -> None:  # noqa: B027 - optional hook
        """Initialise the controller's memory for a run starting at ``state``.

        The default does nothing. Subclasses with memory override it; after
        ``reset`` the same sequence of states must give the same outputs.

        Args:
            state: The initial plant state.
        """

    @abc.abstractmethod
    def compute(self, state: PlantState) -> ControlOutput:
        """Return the torque command for the measured ``state``.

        The time is ``state.t``. Implementations never mutate ``state``, never
        print, sleep or touch a viewer, and report failures through
        :attr:`ControlOutput.status` (or an exception), never by returning None.

        Args:
            state: The measured plant state at the sampling instant.

        Returns:
            The torque to hold until the next sample, with its status.
        """
