"""Experiment files: the robot, the path, the planner and the run, in TOML.

An experiment file has the tables ``[robot]``, ``[path]``, ``[start]``,
``[planner]`` (with an optional ``[planner.uncertainty]`` for a robust plan,
see :func:`build_uncertainty`) and, for tracking runs, ``[controller]``, ``[plant]`` and
``[initial]``. Every key is checked: a misspelt key or a value of the wrong
kind is a :class:`~pathtrack.exceptions.ConfigError` naming the table, the
key and what is accepted. See ``src/pathtrack/experiments/*.toml``.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pathtrack import paths
from pathtrack.arrays import FloatArray
from pathtrack.exceptions import ConfigError, PathtrackError
from pathtrack.paths.base import PathCoordinates
from pathtrack.planning.planner import PlannerSettings as MinTimePlannerSettings
from pathtrack.planning.uncertainty import UncertaintySet
from pathtrack.robot import RobotModel, load_robot

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

EXPERIMENTS_DIR = Path(__file__).parent / "experiments"


#: Largest grid a plan may have: 2e5 segments take minutes of inverse kinematics; more
#: is a typo (1e8 ran out of memory).
MAX_GRID_POINTS = 200_000


def check_grid_points(value: object, where: str) -> None:
    """Raise a ConfigError unless ``value`` is an integer in [2, MAX_GRID_POINTS]."""
    if not (isinstance(value, int) and not isinstance(value, bool)
            and 2 <= value <= MAX_GRID_POINTS):
        raise ConfigError(f"{where}: expected an integer from 2 to {MAX_GRID_POINTS}, "
                          f"got {value!r}")


@dataclasses.dataclass(frozen=True)
class PlannerSettings:
    """Settings of the minimum-time planner.

    Attributes:
        grid_points: Number of grid intervals N (N + 1 nodes).
        sd_start: Path velocity at ``s0``, in the path's unit per second.
        sd_end: Path velocity at ``sf``.
        torque_scale: Plan with this fraction of the torque limits (a margin
            for the controller; 1 uses the full limits).
        velocity_limits: Keep the joint speeds within the URDF's velocity
            limits (default); ``false`` plans under the torque limits alone.
        uncertainty: Plan for every model of this set (the
            ``[planner.uncertainty]`` table), or None for the nominal model.
    """

    grid_points: int = 1000
    sd_start: float = 0.0
    sd_end: float = 0.0
    torque_scale: float = 1.0
    velocity_limits: bool = True
    uncertainty: UncertaintySet | None = None

    def __post_init__(self) -> None:
        check_grid_points(self.grid_points, "planner.grid_points")
        for name in ("sd_start", "sd_end", "torque_scale"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and not isinstance(value, bool)
                    and math.isfinite(value)):
                raise ConfigError(f"planner.{name}: expected a finite number, got {value!r}")
        if not 0 < self.torque_scale <= 1:
            raise ConfigError(f"planner.torque_scale must be in (0, 1], got {self.torque_scale}")
        if self.sd_start < 0 or self.sd_end < 0:
            raise ConfigError("planner.sd_start and planner.sd_end must be >= 0")
        if not isinstance(self.velocity_limits, bool):
            raise ConfigError(f"planner.velocity_limits must be true (the URDF's limits) or "
                              f"false (none), got {self.velocity_limits!r}")
        if self.uncertainty is not None and not isinstance(self.uncertainty, UncertaintySet):
            raise ConfigError(f"planner.uncertainty must be an UncertaintySet (a "
                              f"[planner.uncertainty] table), got {self.uncertainty!r}")

    def planner_settings(self, grid_points: int | None = None) -> MinTimePlannerSettings:
        """Return the :class:`pathtrack.planning.PlannerSettings` these settings describe.

        ``sd_start`` and ``sd_end`` are arguments of ``MinTimePlanner.plan``, not
        settings: pass them there.

        Args:
            grid_points: Override of ``grid_points`` (e.g. from the command line).
        """
        if grid_points is not None:
            check_grid_points(grid_points, "--grid-points")
        return MinTimePlannerSettings(grid_points=grid_points if grid_points is not None
                                      else self.grid_points,
                                      torque_scale=self.torque_scale,
                                      velocity_limits=self.velocity_limits,
                                      uncertainty=self.uncertainty)


@dataclasses.dataclass(frozen=True)
class Experiment:
    """A parsed experiment file.

    Attributes:
        name: Experiment name (the file's stem unless given).
        robot: The robot model of the controller and the planner.
        coords: The path coordinate system.
        q_start: Seed configuration of the inverse kinematics at ``s0``
            (selects the branch, e.g. planar2's elbow), shape ``(nq,)``.
        planner: Planner settings.
        tables: The raw tables, for the run settings of later layers.
        source: The file it came from, if any.
    """

    name: str
    robot: RobotModel
    coords: PathCoordinates
    q_start: FloatArray
    planner: PlannerSettings
    tables: Mapping[str, Any]
    source: Path | None = None

    def describe(self) -> dict[str, Any]:
        """Return the robot and the path as JSON-ready values."""
        return {
            "robot": {
                "name": self.robot.name,
                "urdf": str(self.robot.urdf_path),
                "tool_frame": self.robot.tool_frame,
                "tau_min": self.robot.tau_min.tolist(),
                "tau_max": self.robot.tau_max.tolist(),
            },
            "path": _jsonable(dict(self.tables.get("path", {}))),
        }


def load_experiment(source: str | Path) -> Experiment:
    """Parse an experiment file: a path, or the name of a shipped one (e.g. ``paper``).

    Raises:
        ConfigError: Missing file, TOML syntax error, unknown key or bad value.
    """
    path = Path(source)
    if not path.is_file():
        shipped = EXPERIMENTS_DIR / f"{source}.toml"
        if shipped.is_file():
            path = shipped
        else:
            names = sorted(p.stem for p in EXPERIMENTS_DIR.glob("*.toml"))
            raise ConfigError(
                f"experiment {str(source)!r} is neither a file nor a shipped experiment; "
                f"shipped: {names}"
            )
    try:
        tables = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"experiment file {path} is not valid TOML: {exc}") from exc
    return experiment_from_dict(tables, name=path.stem, source=path)


def experiment_from_dict(
    tables: Mapping[str, Any], *, name: str = "experiment", source: Path | None = None
) -> Experiment:
    """Build an :class:`Experiment` from already parsed tables (see :func:`load_experiment`)."""
    _check_keys(tables, "experiment", {"name", "robot", "path", "start", "planner", "controller",
                                       "plant", "initial", "run"})
    robot_table = dict(_table(tables, "robot", required=True))
    _check_keys(robot_table, "robot", {"name", "urdf", "tool_frame", "torque_limits",
                                       "friction", "locked_joints", "keep_default_locks",
                                       "package_dirs"})
    try:
        robot = _build_robot(robot_table, None if source is None else Path(source).parent)
        coords = build_path(_table(tables, "path", required=True))
    except PathtrackError as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{exc}") from exc
    start = _table(tables, "start")
    _check_keys(start, "start", {"q"})
    if "q" in start:
        q = start["q"]
        if not (isinstance(q, list) and all(isinstance(v, int | float)
                                            and not isinstance(v, bool) for v in q)):
            raise ConfigError(f"start.q: expected a list of {robot.nq} numbers (the "
                              f"configuration), got {q!r}")
        try:
            q_start = robot.check_configuration(q)
        except PathtrackError as exc:
            raise ConfigError(f"start.q: {exc}") from exc
    else:
        q_start = robot.neutral()
    planner_table = _table(tables, "planner")
    _check_keys(planner_table, "planner", {f.name for f in dataclasses.fields(PlannerSettings)})
    if "uncertainty" in planner_table:
        planner_table["uncertainty"] = build_uncertainty(_table(planner_table, "uncertainty",
                                                                where="planner.uncertainty"))
        try:
            planner_table["uncertainty"].check(robot)
        except PathtrackError as exc:
            raise ConfigError(f"[planner.uncertainty]: {exc}") from exc
    planner = PlannerSettings(**planner_table)
    return Experiment(
        name=str(tables.get("name", name)),
        robot=robot,
        coords=coords,
        q_start=q_start,
        planner=planner,
        tables=tables,
        source=source,
    )


def _build_robot(table: Mapping[str, Any], folder: Path | None = None) -> RobotModel:
    """The robot of a ``[robot]`` table; a relative ``urdf`` (and ``package_dirs``) is
    resolved against ``folder``, the experiment file's, when it exists there."""
    if ("name" in table) == ("urdf" in table):
        raise ConfigError("[robot] needs exactly one of 'name' (a robot name) or 'urdf' (a path)")
    source = table.get("name") or table["urdf"]
    if not isinstance(source, str):
        raise ConfigError(f"[robot] {'name' if 'name' in table else 'urdf'} must be a string, "
                          f"got {source!r}")
    if "urdf" in table and folder is not None and not Path(source).is_absolute():
        source = str(folder / source)  # beside the experiment file, not the current folder
    limits = table.get("torque_limits")
    keep_default_locks = table.get("keep_default_locks", True)
    if not isinstance(keep_default_locks, bool):
        raise ConfigError(f"[robot] keep_default_locks must be true or false (false: lock "
                          f"exactly locked_joints), got {keep_default_locks!r}")
    return load_robot(
        source,
        tool_frame=table.get("tool_frame"),
        torque_limits=limits,
        friction=table.get("friction"),
        locked_joints=table.get("locked_joints"),
        keep_default_locks=keep_default_locks,
        package_dirs=table.get("package_dirs", ()),
    )


# ------------------------------------------------------------------------ paths
def build_path(table: Mapping[str, Any]) -> PathCoordinates:
    """Build path coordinates from a ``[path]`` table: ``type`` plus the class's arguments.

    Nested systems (``pose``, ``heading``) take a ``position`` table of their own.
    """
    table = dict(table)
    kind = table.pop("type", None)
    if kind not in PATH_TYPES:
        raise ConfigError(f"[path] type {kind!r} unknown; types: {sorted(PATH_TYPES)}")
    return PATH_TYPES[kind](table)


def _constructor(cls: type) -> Callable[[dict[str, Any]], PathCoordinates]:
    def build(table: dict[str, Any]) -> PathCoordinates:
        signature = inspect.signature(cls)
        accepted = set(signature.parameters)
        unknown = set(table) - accepted
        if unknown:
            raise ConfigError(
                f"[path] of type {cls.__name__}: unknown keys {sorted(unknown)}; "
                f"accepted: {sorted(accepted)}"
            )
        for key, value in table.items():
            if isinstance(value, str):  # no path argument is text: "0.1" is a typo, not 0.1
                raise ConfigError(f"path.{key}: expected a number, a list of numbers or "
                                  f"true/false, got the string {value!r}")
        kwargs = {k: _tuple_if_pair(k, v) for k, v in table.items()}
        try:
            return cls(**kwargs)
        except TypeError as exc:
            raise ConfigError(f"[path] of type {cls.__name__}: {exc}") from exc

    return build


def _tuple_if_pair(key: str, value: Any) -> Any:
    if key == "s_range":
        return tuple(float(v) for v in value)
    if isinstance(value, list):
        return np.asarray(value, dtype=float)
    return value


def _nested(cls_name: str, build_orientation: Callable[[Any], Any]) -> Callable[..., Any]:
    def build(table: dict[str, Any]) -> PathCoordinates:
        cls = getattr(paths, cls_name)
        if "position" not in table:
            raise ConfigError(f"[path] of type {cls_name} needs a [path.position] table")
        position = build_path(table.pop("position"))
        keys = set(table)
        key = "orientation" if cls_name == "PoseCoordinates" else "heading"
        if keys != {key}:
            raise ConfigError(f"[path] of type {cls_name} takes 'position' and '{key}', "
                              f"got {sorted(keys | {'position'})}")
        return cls(position, build_orientation(table[key]))

    return build


def _orientation(value: Any) -> Any:
    if isinstance(value, Mapping) and "s_keys" in value:
        rotations = np.asarray(value["rotations"], dtype=float)
        return paths.KeyOrientations(np.asarray(value["s_keys"], dtype=float), rotations)
    if isinstance(value, Mapping) and "rpy" in value:
        import pinocchio as pin

        return paths.ConstantOrientation(pin.rpy.rpyToMatrix(*map(float, value["rpy"])))
    return paths.ConstantOrientation(np.asarray(value, dtype=float))


def _heading(value: Any) -> Any:
    if isinstance(value, Mapping):
        return (np.asarray(value["s_keys"], dtype=float), np.asarray(value["angles"], dtype=float))
    return float(value)


PATH_TYPES: dict[str, Callable[[dict[str, Any]], PathCoordinates]] = {
    "polar": _constructor(paths.PolarCircle),
    "cylindrical": _constructor(paths.CylindricalCircle),
    "spherical": _constructor(paths.SphericalCircle),
    "line": _constructor(paths.StraightLine),
    "frenet": _constructor(paths.FrenetCurve),
    "pose": _nested("PoseCoordinates", _orientation),
    "heading": _nested("HeadingCoordinates", _heading),
}


# ------------------------------------------------------------------ uncertainty
UNCERTAINTY_KEYS = {
    "mass_scale": "a pair [lo, hi] of mass factors [-]",
    "payload": "a pair [lo, hi] of payload masses [kg]",
    "payload_offset": "the payload's position [x, y, z] in the tool frame [m]",
    "link_mass_scale": "one pair [lo, hi] of mass factors per joint, [[lo, hi], ...]",
}


def build_uncertainty(table: Mapping[str, Any]) -> UncertaintySet:
    """Build an :class:`~pathtrack.planning.UncertaintySet` from a ``[planner.uncertainty]`` table.

    Keys (all optional): ``mass_scale = [0.8, 1.3]``, ``payload = [0.0, 0.3]``
    (kg), ``payload_offset = [x, y, z]`` (m, tool frame) and
    ``link_mass_scale = [[lo, hi], ...]`` (one pair per joint).

    Raises:
        ConfigError: Unknown key, a value of the wrong kind, or an invalid set.
    """
    where = "[planner.uncertainty]"
    _check_keys(table, "planner.uncertainty", set(UNCERTAINTY_KEYS))
    kwargs: dict[str, Any] = {}
    for key, size in (("mass_scale", 2), ("payload", 2), ("payload_offset", 3)):
        if key in table:
            kwargs[key] = _numbers(table[key], size, f"{where} {key}", UNCERTAINTY_KEYS[key])
    if "link_mass_scale" in table:
        value = table["link_mass_scale"]
        what = f"{where} link_mass_scale"
        if not isinstance(value, list) or not value:
            raise ConfigError(f"{what} must be {UNCERTAINTY_KEYS['link_mass_scale']}, "
                              f"got {value!r}")
        kwargs["link_mass_scale"] = tuple(
            _numbers(pair, 2, f"{what}[{j}]", "a pair [lo, hi] of mass factors [-]")
            for j, pair in enumerate(value)
        )
    try:
        return UncertaintySet(**kwargs)
    except PathtrackError as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def _numbers(value: Any, size: int, what: str, expected: str) -> tuple[float, ...]:
    is_number = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)  # noqa: E731
    if not (isinstance(value, list) and len(value) == size and all(map(is_number, value))):
        raise ConfigError(f"{what} must be {expected} ({size} numbers), got {value!r}")
    return tuple(float(v) for v in value)


# ---------------------------------------------------------------------- helpers
def _table(
    tables: Mapping[str, Any], key: str, *, required: bool = False, where: str | None = None
) -> dict[str, Any]:
    if key not in tables:
        if required:
            raise ConfigError(f"experiment needs a [{where or key}] table")
        return {}
    value = tables[key]
    if not isinstance(value, Mapping):
        raise ConfigError(f"[{where or key}] must be a table, got {type(value).__name__}")
    return dict(value)


def _check_keys(table: Mapping[str, Any], where: str, accepted: set[str]) -> None:
    unknown = set(table) - accepted
    if unknown:
        raise ConfigError(
            f"[{where}]: unknown keys {sorted(unknown)}; accepted: {sorted(accepted)}"
        )


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value
