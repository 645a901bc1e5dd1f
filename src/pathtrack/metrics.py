"""Numbers that describe a run: pure functions of a :class:`~pathtrack.sim.Rollout`.

The path error at a sample is the distance of the tool from the desired path
measured in the path coordinates: ``x - x_desired`` with ``p = [x, s]`` from
:meth:`~pathtrack.paths.PathCoordinates.to_path`. Its *position* part is
reported in [mm]:

- planar and 3-D position systems: all of ``x`` (every normal is a length);
- heading and pose systems, whose ``x`` is ``[position normals...,
  orientation errors...]``: the number of position components comes from the
  coordinate object, as its integer ``position_dim`` or, for systems built on
  a position system ``coords.position`` (:class:`~pathtrack.paths.HeadingCoordinates`,
  :class:`~pathtrack.paths.PoseCoordinates`), as ``coords.position.dim - 1``.
  An object that exposes neither has all of ``x`` taken as position. The
  remaining components are orientation errors in [rad], reported as the norm
  of their (wrapped) difference in [deg].

Nothing here mutates the rollout or prints.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pathtrack.arrays import FloatArray
from pathtrack.control.base import ControlStatus
from pathtrack.control.path_tracking import Arrival
from pathtrack.exceptions import ShapeError
from pathtrack.paths.base import PathCoordinates
from pathtrack.robot.model import RobotModel
from pathtrack.robot.spaces import OperationalSpace
from pathtrack.sim.rollout import Rollout


@dataclasses.dataclass(frozen=True)
class RunSummary:
    """The headline numbers of one run.

    Attributes:
        max_path_error_mm: Largest position path error, in [mm].
        rms_path_error_mm: Root mean square of the position path error over
            the samples, in [mm].
        max_orientation_error_deg: Largest orientation path error, in [deg];
            NaN when ``x`` has no orientation components.
        completion_time_s: Time from the first sample to the FINISHED one, in
            [s]; NaN if the run did not finish.
        finished: Whether the controller reported FINISHED.
        saturated_fraction: Fraction of samples with a joint at an actuator
            limit, in [0, 1].
        peak_torque_ratio: Largest ``|tau| / limit`` over samples and joints,
            with the limit of the torque's side, [-].
        simulated_time_s: Time the simulation ran, the rollout's span, in [s]: the
            completion time for a run that finished (the simulation stops there), the
            time limit or the moment of the failure otherwise.
        n_samples: Number of samples K.
        final_path_error_mm: Position path error at the last sample, in [mm].
        arrival_joint_speed: Largest ``|v|`` at the last sample, in [rad/s]: an
            arm that has arrived is at rest.
        final_progress: ``lambda`` of eq (25) at the last sample, [-] (NaN if the
            controller reports none).
        end_reason: Why the run ended: ``"arrived"`` (FINISHED at rest and on the
            path, by :class:`~pathtrack.control.path_tracking.Arrival`'s default
            bounds), ``"finished ... off the path"`` or ``"finished moving"`` (a
            controller that reported FINISHED elsewhere, e.g. the conventional one at
            the end of its time law), ``"time limit"`` (with the state it was in), or
            the failure that stopped it early (the rollout then holds what was recorded).
    """

    max_path_error_mm: float
    rms_path_error_mm: float
    max_orientation_error_deg: float
    completion_time_s: float
    finished: bool
    saturated_fraction: float
    peak_torque_ratio: float
    simulated_time_s: float
    n_samples: int
    final_path_error_mm: float = math.nan
    arrival_joint_speed: float = math.nan
    final_progress: float = math.nan
    end_reason: str = ""

    def to_dict(self) -> dict[str, float | int | bool | None]:
        """Return the fields as a JSON-ready dict; NaN becomes None (JSON ``null``)."""
        out: dict[str, float | int | bool | None] = {}
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, float) and math.isnan(value):
                value = None
            out[field.name] = value
        return out


def _check_space(coords: PathCoordinates, space: OperationalSpace | None) -> OperationalSpace:
    if space is None:
        return coords.space
    space = OperationalSpace.parse(space)
    if space is not coords.space:
        raise ValueError(
            f"operational space {space.value!r} does not match the path coordinates' space "
            f"{coords.space.value!r}"
        )
    return space


def path_coordinates(
    rollout: Rollout,
    robot: RobotModel,
    coords: PathCoordinates,
    space: OperationalSpace | None = None,
) -> FloatArray:
    """Return the tool's path coordinates ``p = [x, s]`` at every sample.

    ``s`` is chained: each sample's ``s`` is the hint of the next, so it stays
    continuous (a full circle runs past pi). The first sample's hint is the
    ``s`` of the rollout's progress ``lambda`` when it is finite, else None.

    Args:
        rollout: The run.
        robot: The model giving the tool's operational point (the
            controller's; kinematics are the same for the plant's).
        coords: The path coordinate system.
        space: The operational space; default (and the only valid value)
            ``coords.space``.

    Returns:
        Shape ``(K, m)``; ``x`` in the coordinates' units, ``s`` in ``coords.s_unit``.

    Raises:
        ShapeError: If the rollout's configurations do not fit ``robot``.
        PathDomainError: If the tool passes where the coordinates are undefined.
    """
    space = _check_space(coords, space)
    if rollout.nq != robot.nq:
        raise ShapeError(f"rollout has nq = {rollout.nq} but robot {robot.name!r} has {robot.nq}")
    K = len(rollout)
    p = np.empty((K, coords.dim))
    s_hint: float | None = None
    if K and math.isfinite(rollout.progress[0]):
        s0, sf = coords.s_range
        s_hint = s0 + float(rollout.progress[0]) * (sf - s0)
    for k in range(K):
        y = robot.operational_point(rollout.q[k], space)
        p[k] = coords.to_path(y, s_hint)
        s_hint = float(p[k, -1])
    return p


def _position_dim(coords: PathCoordinates) -> int:
    """Return how many leading components of ``x`` are positions (see the module docstring)."""
    n_x = coords.dim - 1
    n_pos = getattr(coords, "position_dim", None)
    if n_pos is None:
        position = getattr(coords, "position", None)
        if not isinstance(position, PathCoordinates):
            return n_x
        n_pos = position.dim - 1
    n_pos = int(n_pos)
    if not 0 <= n_pos <= n_x:
        raise ValueError(
            f"{type(coords).__name__} declares {n_pos} position components but x has {n_x}"
        )
    return n_pos


def path_errors(
    rollout: Rollout,
    robot: RobotModel,
    coords: PathCoordinates,
    space: OperationalSpace | None = None,
) -> tuple[FloatArray, FloatArray | None]:
    """Return the position and orientation path errors at every sample.

    Args:
        rollout: The run.
        robot: The model giving the tool's operational point.
        coords: The path coordinate system.
        space: The operational space; default ``coords.space``.

    Returns:
        The norm of the position part of ``x - x_desired``, shape ``(K,)``, in
        [m]; and the norm of the orientation part (each component wrapped to
        (-pi, pi]), shape ``(K,)``, in [rad], or None when ``x`` has no
        orientation components.
    """
    p = path_coordinates(rollout, robot, coords, space)
    error = p[:, :-1] - coords.x_desired  # (K, m - 1)
    n_pos = _position_dim(coords)
    position = np.linalg.norm(error[:, :n_pos], axis=1)
    if n_pos == error.shape[1]:
        return position, None
    angles = np.remainder(error[:, n_pos:] + np.pi, 2.0 * np.pi) - np.pi
    return position, np.linalg.norm(angles, axis=1)


def completion_time(rollout: Rollout) -> float:
    """Return the time from the first sample to the first FINISHED one, in [s]; NaN if none."""
    done = np.flatnonzero(rollout.status == int(ControlStatus.FINISHED))
    if not done.size:
        return math.nan
    return float(rollout.t[done[0]] - rollout.t[0])


def saturated_fraction(rollout: Rollout) -> float:
    """Return the fraction of samples with any joint at an actuator limit, in [0, 1]."""
    if not len(rollout):
        return math.nan
    return float(np.mean(np.any(rollout.saturated, axis=1)))


def peak_torque_ratio(rollout: Rollout, robot: RobotModel) -> float:
    """Return ``max |tau| / limit`` of the applied torque over samples and joints, [-].

    The limit is ``tau_max`` for positive torques and ``|tau_min|`` for
    negative ones, taken from ``robot``.
    """
    if rollout.nv != robot.nv:
        raise ShapeError(f"rollout has nv = {rollout.nv} but robot {robot.name!r} has {robot.nv}")
    if not len(rollout):
        return math.nan
    return float(np.max(robot.torque_ratio(rollout.tau)))


def summarize(
    rollout: Rollout,
    robot: RobotModel,
    coords: PathCoordinates,
    space: OperationalSpace | None = None,
) -> RunSummary:
    """Return the headline numbers of a run.

    Args:
        rollout: The run, with at least one sample.
        robot: The controller's model (tool kinematics and torque limits).
        coords: The path coordinate system of the desired path.
        space: The operational space; default ``coords.space``.

    Returns:
        The summary; see :class:`RunSummary` for units.

    Example:
        >>> summarize(run, robot, PolarCircle([0.4, 0.0], 0.1)).max_path_error_mm
    """
    if not len(rollout):
        raise ValueError("cannot summarize an empty rollout (no samples)")
    position, orientation = path_errors(rollout, robot, coords, space)
    return RunSummary(
        max_path_error_mm=float(np.max(position) * 1e3),
        rms_path_error_mm=float(np.sqrt(np.mean(position**2)) * 1e3),
        max_orientation_error_deg=(
            math.nan if orientation is None else float(np.degrees(np.max(orientation)))
        ),
        completion_time_s=completion_time(rollout),
        finished=bool(rollout.finished),
        saturated_fraction=saturated_fraction(rollout),
        peak_torque_ratio=peak_torque_ratio(rollout, robot),
        simulated_time_s=float(rollout.t[-1] - rollout.t[0]),
        n_samples=len(rollout),
        final_path_error_mm=float(position[-1] * 1e3),
        arrival_joint_speed=float(np.max(np.abs(rollout.v[-1]))),
        final_progress=float(rollout.progress[-1]),
        end_reason=end_reason(rollout, position, orientation),
    )


def end_reason(
    rollout: Rollout, position: FloatArray | None = None,
    orientation: FloatArray | None = None,
) -> str:
    """Return why the run ended (see :attr:`RunSummary.end_reason`).

    Args:
        rollout: The run; a stopped run carries ``metadata["end_reason"]``.
        position: Its position path errors in [m], shape ``(K,)``, for the message.
        orientation: Its orientation path errors in [rad], shape ``(K,)``, for the
            message of a run that ran out of time (an arm held by friction off its
            orientation is on the path in position).
    """
    if rollout.finished:
        # the controller's word, checked against the proposed controller's arrival rule
        # (Arrival's defaults): the conventional one finishes when its time law ends
        rule = Arrival()
        error = math.nan if position is None else float(position[-1])
        speed = float(np.max(np.abs(rollout.v[-1])))
        if error > rule.path_error:
            return f"finished {error * 1e3:.3g} mm off the path"
        if speed > rule.joint_speed:
            return f"finished moving: joints at up to {speed:.3g} rad/s"
        return "arrived"
    stored = rollout.metadata.get("end_reason")
    if stored:
        return stored
    if not len(rollout):
        return "time limit: no samples"
    lam = float(rollout.progress[-1])
    speed = float(np.max(np.abs(rollout.v[-1])))
    error = "" if position is None else f", {position[-1] * 1e3:.3g} mm off the path"
    if orientation is not None:
        turn = f"{math.degrees(orientation[-1]):.3g} deg"
        error = f", {turn} off" if position is None else error.replace(" mm ", f" mm and {turn} ")
    return (f"time limit: stopped at t = {rollout.t[-1]:.4g} s with lambda = {lam:.6g}, "
            f"joint speed {speed:.3g} rad/s{error}")


def max_path_error_after(
    rollout: Rollout,
    robot: RobotModel,
    coords: PathCoordinates,
    space: OperationalSpace | None = None,
    *,
    t0: float,
) -> float:
    """Return the largest position path error over the samples with ``t >= t0``, in [mm].

    For "the error after the first 0.1 s" of a run starting at 0, pass ``t0=0.1``.

    Args:
        rollout: The run.
        robot: The model giving the tool's operational point.
        coords: The path coordinate system.
        space: The operational space; default ``coords.space``.
        t0: Start of the window on the rollout's time axis, in [s].

    Returns:
        The error in [mm]; NaN if no sample has ``t >= t0``.
    """
    position, _ = path_errors(rollout, robot, coords, space)
    window = rollout.t >= t0
    if not np.any(window):
        return math.nan
    return float(np.max(position[window]) * 1e3)
