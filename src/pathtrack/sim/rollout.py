"""Closed-loop simulation: a controller sampling a plant, recorded as a :class:`Rollout`.

:func:`simulate` runs the controller every ``dt`` seconds on the measured
state; its torque is held (zero-order hold) while the plant integrates to the
next sample, as in the paper's Section V where the controller runs at its own
rate and the arm's friction is a disturbance it does not model.

Sample ``k`` of a rollout holds the state at ``t[k]``, the controller's
answer to it (``tau_cmd``, ``status``, ``progress``, ``diagnostics``) and the
actuator torque ``tau`` (after noise and saturation) held over
``[t[k], t[k] + dt)``. The last sample's torque is computed and recorded but
not integrated: the run stops there.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from pathtrack._npz import read_archive
from pathtrack.arrays import FloatArray
from pathtrack.control.base import Controller, ControlOutput, ControlStatus, PlantState
from pathtrack.exceptions import PathtrackError, PathtrackWarning, ShapeError, SimulationDiverged
from pathtrack.sim.plant import (
    RK4_STABILITY_LIMIT,
    STIFFNESS_SAFETY,
    BoolArray,
    Plant,
    _positive_dt,
    dof_names,
)

ROLLOUT_FORMAT = "pathtrack.rollout"
ROLLOUT_FORMAT_VERSION = 1

_ARRAYS = ("t", "q", "v", "tau_cmd", "tau", "saturated", "status", "progress")


def _frozen_array(value: npt.ArrayLike, dtype: Any, name: str, ndim: int) -> np.ndarray:
    array = np.array(value, dtype=dtype)
    if array.ndim != ndim:
        raise ShapeError(f"rollout field {name!r} must have {ndim} dimensions, got {array.shape}")
    array.setflags(write=False)
    return array


@dataclasses.dataclass(frozen=True, eq=False)
class Rollout:
    """A recorded closed-loop run: K samples of state, command and status.

    Attributes:
        t: Sample times, shape ``(K,)``, in [s].
        q: Configurations, shape ``(K, nq)``.
        v: Joint velocities, shape ``(K, nv)``, in [rad/s].
        tau_cmd: Commanded torques, shape ``(K, nv)``, in [N m].
        tau: Actuator torques after noise and saturation, shape ``(K, nv)``, in [N m].
        saturated: Joints at an actuator limit, shape ``(K, nv)``, bool.
        status: :class:`~pathtrack.control.ControlStatus` codes, shape ``(K,)``, int.
        progress: The controller's ``lambda`` of eq (25), shape ``(K,)``, [-]
            (NaN where it reported none).
        diagnostics: Name -> values, shape ``(K,)`` each (NaN where a sample
            did not report that name).
        finished: True if the controller reported FINISHED (the last sample).
        metadata: Free-form strings (robot, controller, dt, disturbances...).

    The arrays are read-only; treat the mappings as read-only too.
    """

    t: FloatArray
    q: FloatArray
    v: FloatArray
    tau_cmd: FloatArray
    tau: FloatArray
    saturated: BoolArray
    status: npt.NDArray[np.int8]
    progress: FloatArray
    diagnostics: Mapping[str, FloatArray] = dataclasses.field(default_factory=dict)
    finished: bool = False
    metadata: Mapping[str, str] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        fields = {
            "t": (float, 1),
            "q": (float, 2),
            "v": (float, 2),
            "tau_cmd": (float, 2),
            "tau": (float, 2),
            "saturated": (bool, 2),
            "status": (np.int8, 1),
            "progress": (float, 1),
        }
        for name, (dtype, ndim) in fields.items():
            object.__setattr__(self, name, _frozen_array(getattr(self, name), dtype, name, ndim))
        K = self.t.shape[0]
        nv = self.v.shape[1]
        expected = {
            "q": (K, self.q.shape[1]),
            "v": (K, nv),
            "tau_cmd": (K, nv),
            "tau": (K, nv),
            "saturated": (K, nv),
            "status": (K,),
            "progress": (K,),
        }
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise ShapeError(
                    f"rollout field {name!r} has shape {getattr(self, name).shape}, expected "
                    f"{shape} (K = {K} samples of t, nv = {nv} from v)"
                )
        codes = {int(member) for member in ControlStatus}
        bad = sorted(set(np.unique(self.status).tolist()) - codes)
        if bad:
            raise ShapeError(f"rollout status holds codes {bad} that are not ControlStatus codes")
        diagnostics = {}
        for key, values in self.diagnostics.items():
            array = _frozen_array(values, float, f"diagnostics[{key!r}]", 1)
            if array.shape != (K,):
                raise ShapeError(
                    f"diagnostic {key!r} has shape {array.shape}, expected ({K},)"
                )
            diagnostics[str(key)] = array
        object.__setattr__(self, "diagnostics", diagnostics)
        object.__setattr__(self, "finished", bool(self.finished))
        if self.finished and K == 0:
            raise ShapeError(
                "a rollout with no samples cannot be finished: FINISHED is reported by its "
                "last sample; give finished=False (or the samples)"
            )
        object.__setattr__(self, "metadata", {str(k): str(v) for k, v in self.metadata.items()})

    # ---------------------------------------------------------------- access
    def __len__(self) -> int:
        return self.t.shape[0]

    @property
    def nq(self) -> int:
        """Size of a configuration vector."""
        return self.q.shape[1]

    @property
    def nv(self) -> int:
        """Number of joint velocities."""
        return self.v.shape[1]

    @property
    def statuses(self) -> list[ControlStatus]:
        """The status of every sample, as :class:`ControlStatus` members."""
        return [ControlStatus(int(code)) for code in self.status]

    def state(self, k: int) -> PlantState:
        """Return sample ``k`` (negative counts from the end) as a :class:`PlantState`."""
        return PlantState(t=float(self.t[k]), q=self.q[k], v=self.v[k])

    def __repr__(self) -> str:
        span = f"t in [{self.t[0]:.4g}, {self.t[-1]:.4g}] s" if len(self) else "empty"
        return (
            f"Rollout(K={len(self)}, nq={self.nq}, nv={self.nv}, {span}, "
            f"finished={self.finished}, diagnostics={sorted(self.diagnostics)})"
        )

    # --------------------------------------------------------------- storage
    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the rollout to an NPZ file at exactly ``path`` (no suffix is added).

        Args:
            path: Destination file; overwritten if it exists (whole: through a temporary
                file in the same folder).

        Raises:
            ConfigError: If the folder is missing, ``path`` is a folder, or the write fails.
        """
        names = list(self.diagnostics)
        values = (
            np.column_stack([self.diagnostics[name] for name in names])
            if names
            else np.zeros((len(self), 0))
        )
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        from pathtrack._files import write_npz

        # whole or not at all: a temporary file in the same folder, renamed over path
        write_npz(
            path,
            format=np.array(ROLLOUT_FORMAT),
            format_version=np.array(ROLLOUT_FORMAT_VERSION),
            finished=np.array(self.finished),
            metadata=np.array(json.dumps(dict(self.metadata))),
            diagnostic_names=np.array(names, dtype=str),
            diagnostic_values=values,
            **arrays,
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Rollout:
        """Read a rollout written by :meth:`save`; the round trip is exact.

        Args:
            path: An NPZ file written by :meth:`save`.

        Raises:
            FileNotFoundError: If ``path`` does not exist.
            PathtrackError: If the file is not a pathtrack rollout (not NPZ,
                another NPZ, a newer format version, missing fields).
            ShapeError: If its arrays have inconsistent shapes.
        """
        where = repr(os.fspath(path))
        contents = read_archive(
            path, kind="pathtrack rollout", writer="Rollout.save", format_key="format",
            format_value=ROLLOUT_FORMAT, version_key="format_version",
            version=ROLLOUT_FORMAT_VERSION,
            required=(*_ARRAYS, "finished", "metadata", "diagnostic_names", "diagnostic_values"),
            error=PathtrackError,
        )
        for name in _ARRAYS:
            if contents[name].dtype.kind not in "biuf":
                raise PathtrackError(f"{where}: {name} holds {contents[name].dtype} values, "
                                     "not numbers; the file is not a rollout Rollout.save "
                                     "wrote")
        for name in ("t", "q", "v", "tau_cmd", "tau"):
            bad = np.argwhere(~np.isfinite(contents[name]))
            if bad.size:
                at = tuple(int(i) for i in bad[0])
                raise PathtrackError(f"{where}: {name} is not finite at sample {at[0]}"
                                     f"{f' (column {at[1]})' if len(at) > 1 else ''}: "
                                     f"{contents[name][at]}; a rollout to play or analyse "
                                     "must be finite")
        names = [str(name) for name in contents["diagnostic_names"]]
        values = contents["diagnostic_values"]
        if values.ndim != 2 or values.shape[1] != len(names):
            raise ShapeError(
                f"{where}: diagnostic_values has shape {values.shape}, expected "
                f"(K, {len(names)})"
            )
        try:
            metadata = json.loads(str(contents["metadata"]))
        except json.JSONDecodeError as exc:
            raise PathtrackError(f"{where}: metadata is not JSON: {exc}") from exc
        return cls(
            **{name: contents[name] for name in _ARRAYS},
            diagnostics={name: values[:, i] for i, name in enumerate(names)},
            finished=bool(contents["finished"]),
            metadata=metadata,
        )


class _Recorder:
    """Preallocated rows of a rollout being recorded."""

    def __init__(self, plant: Plant, capacity: int) -> None:
        nq, nv = plant.nq, plant.nv
        self.plant = plant
        self.capacity = capacity
        self.size = 0
        self.t = np.empty(capacity)
        self.q = np.empty((capacity, nq))
        self.v = np.empty((capacity, nv))
        self.tau_cmd = np.empty((capacity, nv))
        self.tau = np.empty((capacity, nv))
        self.status = np.zeros(capacity, dtype=np.int8)
        self.progress = np.empty(capacity)
        self.diagnostics: dict[str, FloatArray] = {}

    def record(
        self,
        t: float,
        q: FloatArray,
        v: FloatArray,
        output: ControlOutput,
        tau: FloatArray,
    ) -> None:
        k = self.size
        self.t[k] = t
        self.q[k] = q
        self.v[k] = v
        self.tau_cmd[k] = output.tau
        self.tau[k] = tau
        self.status[k] = output.status
        self.progress[k] = output.progress
        if output.diagnostics:
            diagnostics = self.diagnostics
            for key, value in output.diagnostics.items():
                column = diagnostics.get(key)
                if column is None:
                    column = diagnostics[key] = np.full(self.capacity, np.nan)
                column[k] = value
        self.size = k + 1

    def rollout(self, finished: bool, metadata: Mapping[str, str]) -> Rollout:
        """Return the rows recorded so far; saturation flags come from the plant's limits."""
        n = self.size
        return Rollout(
            t=self.t[:n],
            q=self.q[:n],
            v=self.v[:n],
            tau_cmd=self.tau_cmd[:n],
            tau=self.tau[:n],
            saturated=self.plant._saturation_flags(self.tau[:n]),
            status=self.status[:n],
            progress=self.progress[:n],
            diagnostics={key: column[:n] for key, column in self.diagnostics.items()},
            finished=finished,
            metadata=metadata,
        )


def simulate(
    plant: Plant,
    controller: Controller,
    initial_state: PlantState,
    *,
    dt: float = 1e-3,
    t_max: float,
    rng: np.random.Generator | None = None,
    progress: Callable[[float], None] | None = None,
    metadata: Mapping[str, str] | None = None,
) -> Rollout:
    """Run ``controller`` on ``plant`` from ``initial_state`` until FINISHED or ``t_max``.

    The controller is reset with the initial state, then sampled every
    ``dt``: at ``t_k = t0 + k dt`` it gets the measured state and its torque
    (plus the period's noise, then clipped by the actuators) is held while the
    plant integrates to ``t_{k+1}``. The run stops at the first sample whose
    status is FINISHED, or at the last sample time ``t0 + k dt`` not beyond
    ``t_max`` (up to 1e-9 periods).

    Args:
        plant: The simulated arm.
        controller: The controller under test.
        initial_state: State at the start; ``t0 = initial_state.t``.
        dt: Control period, in [s].
        t_max: End time on the rollout's time axis, in [s], ``> t0``.
        rng: Generator for the torque noise; required when the plant has noise.
        progress: Called with the fraction of the run done, in [0, 1]: the larger
            of the fraction of ``[t0, t_max]`` simulated and the controller's
            progress (``lambda`` of eq 25, where it reports one), never
            decreasing; about every 1 % of ``t_max`` and with 1.0 at the end
            (for a CLI progress bar: a run usually ends at ``lambda = 1``, long
            before ``t_max``).
        metadata: Extra strings to store in the rollout's metadata.

    Returns:
        The recorded rollout; ``finished`` tells whether FINISHED was reached.

    Raises:
        SimulationDiverged: If the controller returns a non-finite torque or
            raises a :class:`~pathtrack.exceptions.PathtrackError`, or the state
            becomes non-finite. The exception's ``t`` [s] and
            ``joint`` attributes locate the failure and ``rollout`` holds the
            samples recorded before it.
        ShapeError: If the initial state or a torque has the wrong shape.
        ValueError: If ``dt`` or ``t_max`` is not valid, or noise lacks ``rng``.

    Example:
        >>> run = simulate(plant, controller, PlantState(0.0, q0, v0), t_max=2.0)
    """
    dt = _positive_dt(dt)
    nq, nv = plant.nq, plant.nv
    t0 = float(initial_state.t)
    t_max = float(t_max)
    if not (math.isfinite(t0) and math.isfinite(t_max) and t_max > t0):
        raise ValueError(f"t_max must be finite and after the initial time {t0} s, got {t_max}")
    for name, value, size in (("q", initial_state.q, nq), ("v", initial_state.v, nv)):
        if value.shape != (size,):
            raise ShapeError(
                f"initial state {name} has shape {value.shape}; plant {plant.robot.name!r} "
                f"expects ({size},)"
            )
        if not np.all(np.isfinite(value)):
            raise ShapeError(f"initial state {name} must be finite, got {value.tolist()}")
    if plant.disturbances.noise is not None and rng is None:
        raise ValueError(
            "the plant has torque noise: pass rng=np.random.default_rng(seed) to simulate"
        )
    _check_stiffness(plant, initial_state.q, dt)
    n_periods = math.floor((t_max - t0) / dt + 1e-9)
    if n_periods < 1:
        raise ValueError(
            f"t_max = {t_max} s is less than one control period (dt = {dt} s) after the "
            f"initial time {t0} s"
        )
    names = dof_names(plant.robot.model)
    info = {
        "robot": plant.robot.name,
        "controller": type(controller).__name__,
        "dt": repr(dt),
        "substeps": str(plant.substeps),
        "t_max": repr(t_max),
        "disturbances": plant.disturbances.describe(),
        "plant_mass_kg": repr(float(sum(i.mass for i in plant.robot.model.inertias))),
        "joint_names": json.dumps(names),
    }
    info.update({str(k): str(v) for k, v in (metadata or {}).items()})
    recorder = _Recorder(plant, n_periods + 1)
    report_every = max(1, n_periods // 100)
    done = 0.0  # reported progress
    advance, clip = plant._advance, plant._clip
    draw = plant.disturbances.noise.sample if plant.disturbances.noise is not None else None
    isfinite = math.isfinite

    controller.reset(initial_state)
    state = initial_state
    q = np.array(initial_state.q, dtype=float)
    v = np.array(initial_state.v, dtype=float)
    finished = False
    for k in range(n_periods + 1):
        t = t0 + k * dt
        if k:
            state = PlantState._trusted(t, q, v)
        try:
            output = controller.compute(state)
        except PathtrackError as exc:
            # the controller could not go on (a kinematic singularity, the tool off the
            # path coordinates' domain, a failed self-check): keep what was recorded
            raise _diverged(
                f"controller {type(controller).__name__} failed at t = {t:.6g} s: {exc}",
                t, getattr(exc, "joint", "") or "", recorder.rollout(False, info),
            ) from exc
        if not isinstance(output, ControlOutput):
            raise TypeError(
                f"controller {type(controller).__name__}.compute returned "
                f"{type(output).__name__} at t = {t:.6g} s; expected a ControlOutput"
            )
        tau_cmd = output.tau
        if tau_cmd.shape != (nv,):
            raise ShapeError(
                f"controller {type(controller).__name__} returned a torque of shape "
                f"{tau_cmd.shape} at t = {t:.6g} s; plant expects ({nv},)"
            )
        if not isfinite(tau_cmd.sum()):
            bad = int(np.flatnonzero(~np.isfinite(tau_cmd))[0])
            raise _diverged(
                f"controller {type(controller).__name__} returned a non-finite torque at "
                f"t = {t:.6g} s: joint {names[bad]!r} tau = {tau_cmd[bad]} "
                f"(tau = {tau_cmd.tolist()}, status {output.status.name}, "
                f"q = {q.tolist()}, v = {v.tolist()})",
                t,
                names[bad],
                recorder.rollout(False, info),
            )
        tau = clip(tau_cmd + draw(rng)) if draw is not None else clip(tau_cmd)
        recorder.record(t, q, v, output, tau)
        if output.status is ControlStatus.FINISHED:
            finished = True
            break
        if k == n_periods:
            break
        q_next, v_next = advance(q, v, tau, dt)
        if not (isfinite(q_next.sum()) and isfinite(v_next.sum())):
            joint, detail = _first_bad(plant, names, q_next, v_next)
            raise _diverged(
                f"simulation diverged between t = {t:.6g} s and {t + dt:.6g} s: joint "
                f"{joint!r} became non-finite ({detail}); last finite state q = {q.tolist()}, "
                f"v = {v.tolist()}, applied tau = {tau.tolist()}",
                t + dt,
                joint,
                recorder.rollout(False, info),
            )
        q, v = q_next, v_next
        if progress is not None and k % report_every == 0:
            lam = output.progress  # NaN where the controller reports none
            done = max(done, min(1.0, (t - t0) / (t_max - t0)),
                       min(1.0, lam) if lam == lam else 0.0)
            progress(done)
    if progress is not None:
        progress(1.0)
    return recorder.rollout(finished, info)


def _diverged(message: str, t: float, joint: str, rollout: Rollout) -> SimulationDiverged:
    error = SimulationDiverged(message)
    error.t = t  # type: ignore[attr-defined]
    error.joint = joint  # type: ignore[attr-defined]
    error.rollout = rollout  # type: ignore[attr-defined]
    return error


def _first_bad(
    plant: Plant, names: list[str], q: FloatArray, v: FloatArray
) -> tuple[str, str]:
    """Return the name of the first joint with a non-finite q or v, and what was found."""
    bad_v = np.flatnonzero(~np.isfinite(v))
    if bad_v.size:
        k = int(bad_v[0])
        return names[k], f"v = {v[k]}"
    k = int(np.flatnonzero(~np.isfinite(q))[0])
    model = plant.robot.model
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.idx_q <= k < joint.idx_q + joint.nq:
            return str(model.names[j]), f"q[{k}] = {q[k]}"
    return f"q[{k}]", f"q[{k}] = {q[k]}"


def _check_stiffness(plant: Plant, q0: FloatArray, dt: float) -> None:
    """Warn when the friction makes RK4 unstable at the initial configuration."""
    stiffness = plant.friction_stiffness(q0)
    h = dt / plant.substeps
    if stiffness * h > RK4_STABILITY_LIMIT:
        needed = math.ceil(stiffness * dt / (STIFFNESS_SAFETY * RK4_STABILITY_LIMIT))
        warnings.warn(
            f"joint friction makes the dynamics stiff at the initial configuration "
            f"(eigenvalue {stiffness:.3g} 1/s): RK4 with step {h:.3g} s is unstable "
            f"(lambda h = {stiffness * h:.3g} > {RK4_STABILITY_LIMIT}); use substeps >= "
            f"{needed} or a larger friction smoothing",
            PathtrackWarning,
            stacklevel=3,
        )
