"""A rollout resampled at the playback frame rate (plain arrays, no server)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pathtrack.arrays import FloatArray
from pathtrack.planning.planner import Plan
from pathtrack.robot.model import RobotModel
from pathtrack.sim.rollout import Rollout
from pathtrack.viewer._common import BoolArray, IntArray, PlaybackError


@dataclasses.dataclass(frozen=True, eq=False)
class PlaybackFrames:
    """A rollout resampled at the playback frame rate.

    Frame ``f`` is shown ``f / fps`` seconds after the playback starts and
    stands for rollout time ``time[f] = t0 + f * speed / fps`` (the last frame
    is the rollout's last sample).

    Attributes:
        time: Rollout time of each frame, shape ``(F,)``, in [s].
        sample: Index of the rollout sample shown (the nearest), shape ``(F,)``.
        q: Configurations shown, shape ``(F, nq)``.
        saturated: Joints at a torque limit, shape ``(F, nv)``, bool: True when
            the joint is at its limit at any sample since the previous frame,
            so short saturations are not lost between frames.
        nominal_q: Configurations of the nominal plan at ``time - t0``, shape
            ``(F, nq)``, or None without a plan.
        fps: Frames per second of the playback, in [1/s].
        speed: Rollout seconds per playback second, [-].
    """

    time: FloatArray
    sample: IntArray
    q: FloatArray
    saturated: BoolArray
    nominal_q: FloatArray | None
    fps: float
    speed: float

    def __post_init__(self) -> None:
        for name in ("time", "sample", "q", "saturated", "nominal_q"):
            value = getattr(self, name)
            if value is not None:
                array = np.array(value)
                array.setflags(write=False)
                object.__setattr__(self, name, array)

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def wall_time(self) -> FloatArray:
        """When each frame is shown after the start, shape ``(F,)``, in [s]."""
        return np.arange(len(self)) / self.fps


def playback_frames(
    rollout: Rollout,
    robot: RobotModel,
    *,
    nominal: Plan | None = None,
    fps: float = 30.0,
    speed: float = 1.0,
) -> PlaybackFrames:
    """Resample a rollout for playback at ``fps`` frames per second, time-scaled by ``speed``.

    Args:
        rollout: The run to show.
        robot: The robot it ran on (nq must match).
        nominal: The nominal plan; its configuration at time ``t`` is
            ``joint_path.evaluate(profile.s_at_time(t))`` (held at the end).
        fps: Frames per second, ``> 0``.
        speed: Rollout seconds per playback second, ``> 0`` (0.5 is half speed).

    Returns:
        The frames.

    Raises:
        PlaybackError: On an empty rollout, a robot of another size, or a
            non-positive ``fps`` or ``speed``.
    """
    if not (math.isfinite(fps) and fps > 0):
        raise PlaybackError(f"fps must be a positive number, got {fps}")
    if not (math.isfinite(speed) and speed > 0):
        raise PlaybackError(f"speed must be a positive number, got {speed}")
    if len(rollout) == 0:
        raise PlaybackError("the rollout has no samples to play")
    if rollout.nq != robot.nq:
        raise PlaybackError(
            f"the rollout has nq = {rollout.nq} but robot {robot.name!r} has nq = {robot.nq}; "
            "play it with the robot it ran on"
        )
    t = rollout.t
    step = speed / fps
    count = int(math.floor((t[-1] - t[0]) / step + 1e-9)) + 1
    times = t[0] + np.arange(count) * step
    if times[-1] < t[-1] - 1e-12:
        times = np.append(times, t[-1])
    sample = _nearest(t, times)
    # Saturation over the samples since the previous frame (at least the frame's own).
    counts = np.cumsum(rollout.saturated, axis=0, dtype=np.int64)  # (K, nv)
    previous = np.concatenate([[-1], sample[:-1]])
    low = np.minimum(previous, sample - 1)
    before = np.where(low[:, None] >= 0, counts[np.maximum(low, 0)], 0)
    saturated = (counts[sample] - before) > 0
    nominal_q = None
    if nominal is not None:
        s = np.atleast_1d(nominal.profile.s_at_time(times - t[0]))
        nominal_q = nominal.joint_path.evaluate_many(s, robot)[0]
    return PlaybackFrames(
        time=times, sample=sample, q=np.array(rollout.q[sample]), saturated=saturated,
        nominal_q=nominal_q, fps=float(fps), speed=float(speed),
    )


def _nearest(t: FloatArray, times: FloatArray) -> IntArray:
    right = np.clip(np.searchsorted(t, times), 0, t.size - 1)
    left = np.clip(right - 1, 0, t.size - 1)
    use_left = np.abs(times - t[left]) <= np.abs(t[right] - times)
    return np.where(use_left, left, right).astype(np.int64)

