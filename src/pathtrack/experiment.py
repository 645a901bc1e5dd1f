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
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pathtrack import paths
from pathtrack._config import Table, is_finite_number, is_number, table_of
from pathtrack.arrays import FloatArray
from pathtrack.exceptions import ConfigError, PathtrackError
from pathtrack.paths.base import PathCoordinates
from pathtrack.planning.planner import PlannerSettings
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
class Experiment:
    """A parsed experiment file.

    Attributes:
        name: Experiment name (the file's stem unless given).
        robot: The robot model of the controller and the planner.
        coords: The path coordinate system.
        q_start: Seed configuration of the inverse kinematics at ``s0``
            (selects the branch, e.g. planar2's elbow), shape ``(nq,)``.
        planner: The planner settings of ``[planner]`` (the planner's own
            :class:`~pathtrack.planning.PlannerSettings`).
        tables: The raw tables, for the run settings of later layers.
        source: The file it came from, if any.
        sd_start: ``[planner] sd_start``, the path velocity at ``s0`` (an argument of
            :meth:`~pathtrack.planning.MinTimePlanner.plan`, not a setting).
        sd_end: ``[planner] sd_end``, the path velocity at ``sf``.
    """

    name: str
    robot: RobotModel
    coords: PathCoordinates
    q_start: FloatArray
    planner: PlannerSettings
    tables: Mapping[str, Any]
    source: Path | None = None
    sd_start: float = 0.0
    sd_end: float = 0.0

    def planner_settings(self, grid_points: int | None = None) -> PlannerSettings:
        """:attr:`planner`, with ``grid_points`` overridden if given (``--grid-points``).

        Raises:
            ConfigError: If ``grid_points`` is not an integer from 2 to MAX_GRID_POINTS.
        """
        if grid_points is None:
            return self.planner
        check_grid_points(grid_points, "--grid-points")
        return dataclasses.replace(self.planner, grid_points=grid_points)

    def describe(self) -> dict[str, Any]:
        """Return the robot and the path as JSON-ready values."""
        return {
            "robot": {
                "name": self.robot.name,
                "urdf": None if self.robot.urdf_path is None else str(self.robot.urdf_path),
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
    Table(tables, "experiment", {"name", "robot", "path", "start", "planner", "controller",
                                 "plant", "initial", "run"})
    if "name" in tables and not isinstance(tables["name"], str):
        raise ConfigError(f"name: expected a string, got {tables['name']!r}")
    robot_table = table_of(tables, "robot", _ROBOT_KEYS, required=True)
    path_table = table_of(tables, "path", None, required=True)
    try:
        robot = _build_robot(robot_table, None if source is None else Path(source).parent)
        coords = build_path(path_table.values)
    except PathtrackError as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{exc}") from exc
    start = table_of(tables, "start", {"q"})
    if "q" in start:
        q = start.numbers("q", robot.nq, what=" (the configuration)")
        try:
            q_start = robot.check_configuration(q)
        except PathtrackError as exc:
            raise ConfigError(f"start.q: {exc}") from exc
    else:
        q_start = robot.neutral()
    planner_table = table_of(tables, "planner", _PLANNER_KEYS)
    planner = _planner_settings(planner_table, robot)
    sd_start = planner_table.number("sd_start", 0.0, low=0.0, what="a path velocity")
    sd_end = planner_table.number("sd_end", 0.0, low=0.0, what="a path velocity")
    return Experiment(
        name=str(tables.get("name", name)),
        robot=robot,
        coords=coords,
        q_start=q_start,
        planner=planner,
        tables=tables,
        source=source,
        sd_start=sd_start,
        sd_end=sd_end,
    )


_ROBOT_KEYS = {"name", "urdf", "tool_frame", "torque_limits", "friction", "locked_joints",
               "keep_default_locks", "package_dirs"}
_PLANNER_KEYS = {"grid_points", "sd_start", "sd_end", "torque_scale", "velocity_limits",
                 "uncertainty"}


def _planner_settings(table: Table, robot: RobotModel) -> PlannerSettings:
    """The planner settings of a ``[planner]`` table, every field checked."""
    uncertainty = None
    if "uncertainty" in table:
        uncertainty = build_uncertainty(table.table("uncertainty", None).values)
        try:
            uncertainty.check(robot)
        except PathtrackError as exc:
            raise ConfigError(f"planner.uncertainty: {exc}") from exc
    return PlannerSettings(
        grid_points=table.integer("grid_points", 1000, low=2, high=MAX_GRID_POINTS),
        torque_scale=table.number("torque_scale", 1.0, low=0.0, high=1.0, low_open=True,
                                  what="a fraction of the torque limits"),
        velocity_limits=table.boolean("velocity_limits", True,
                                      " (true: the URDF's velocity limits, false: none)"),
        uncertainty=uncertainty)


def _build_robot(table: Table, folder: Path | None = None) -> RobotModel:
    """The robot of a ``[robot]`` table; a relative ``urdf`` (and ``package_dirs``) is
    resolved against ``folder``, the experiment file's, when it exists there."""
    if ("name" in table) == ("urdf" in table):
        raise ConfigError("robot: give exactly one of name (a robot name, e.g. \"ur5\") or "
                          "urdf (the path of a URDF file)")
    key = "name" if "name" in table else "urdf"
    source = table.string(key, "")
    if key == "urdf" and folder is not None and not Path(source).is_absolute():
        source = str(folder / source)  # beside the experiment file, not the current folder
    limits = table.values.get("torque_limits")
    if limits is not None and not _is_torque_limits(limits):
        raise table.fail("torque_limits", "a list of numbers (|tau| per joint), a list of "
                                          "[lower, upper] pairs, or a table joint = limit")
    locked = table.values.get("locked_joints")
    if locked is not None and not (
            (isinstance(locked, list) and all(isinstance(v, str) for v in locked))
            or (isinstance(locked, Mapping) and all(is_finite_number(v) for v in locked.values()))):
        raise table.fail("locked_joints", "a list of joint names, or a table joint = value")
    tool_frame = table.string("tool_frame", "") or None
    return load_robot(
        source,
        tool_frame=tool_frame,
        torque_limits=limits,
        friction=table.gain("friction", None) if "friction" in table else None,
        locked_joints=locked,
        keep_default_locks=table.boolean("keep_default_locks", True,
                                         " (false: lock exactly locked_joints)"),
        package_dirs=table.strings("package_dirs"),
    )


def _is_torque_limits(value: object) -> bool:
    """A list of numbers, a list of number pairs, or a mapping to either."""
    def limit(v: object) -> bool:
        return is_finite_number(v) or (isinstance(v, list) and len(v) == 2
                                       and all(map(is_finite_number, v)))

    if isinstance(value, Mapping):
        return all(limit(v) for v in value.values())
    return isinstance(value, list) and bool(value) and (
        all(map(is_finite_number, value)) or all(isinstance(v, list) and limit(v) for v in value))


# ------------------------------------------------------------------------ paths
def build_path(table: Mapping[str, Any], where: str = "path") -> PathCoordinates:
    """Build path coordinates from a ``[path]`` table: ``type`` plus the class's arguments.

    Nested systems (``pose``, ``heading``) take a ``position`` table of their own.
    ``where`` is the table's TOML path, for the messages.
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where}: expected a table ([{where}]), got {table!r}")
    table = dict(table)
    kind = table.pop("type", None)
    if not isinstance(kind, str) or kind not in PATH_TYPES:
        raise ConfigError(f"{where}.type: expected one of {sorted(PATH_TYPES)}, got {kind!r}")
    return PATH_TYPES[kind](table, where)


def _array(value: Any, where: str, expected: str) -> FloatArray:
    """``value`` as an array of finite floats (a number or a rectangular nested list)."""
    if isinstance(value, bool) or not (is_number(value) or isinstance(value, list)):
        raise ConfigError(f"{where}: expected {expected}, got {value!r}")
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):  # strings, ragged or mixed lists
        raise ConfigError(f"{where}: expected {expected}, got {value!r}") from None
    if array.size == 0 or not np.all(np.isfinite(array)):
        raise ConfigError(f"{where}: expected {expected}, got {value!r}")
    return array


def _constructor(cls: type) -> Callable[[dict[str, Any], str], PathCoordinates]:
    def build(table: dict[str, Any], where: str) -> PathCoordinates:
        signature = inspect.signature(cls)
        accepted = set(signature.parameters)
        unknown = set(table) - accepted
        if unknown:
            raise ConfigError(f"{where}: unknown keys {sorted(unknown)} for type "
                              f"{cls.__name__}; accepted: {sorted(accepted)}")
        kwargs = {}
        for key, value in table.items():
            # no path argument is text: "0.1" is a typo, not 0.1
            if isinstance(value, bool):
                kwargs[key] = value
                continue
            array = _array(value, f"{where}.{key}", "a finite number, a list of numbers or "
                                                    "true/false")
            if key == "s_range":
                if array.shape != (2,):
                    raise ConfigError(f"{where}.s_range: expected [s0, sf], got {value!r}")
                kwargs[key] = (float(array[0]), float(array[1]))
            else:
                kwargs[key] = float(array) if array.ndim == 0 else array
        try:
            return cls(**kwargs)
        except TypeError as exc:  # a missing argument: the signature says which
            raise ConfigError(f"{where} of type {cls.__name__}: {exc}") from exc

    return build


def _nested(cls_name: str,
            build_orientation: Callable[[Any, str], Any]) -> Callable[..., PathCoordinates]:
    def build(table: dict[str, Any], where: str) -> PathCoordinates:
        cls = getattr(paths, cls_name)
        key = "orientation" if cls_name == "PoseCoordinates" else "heading"
        if set(table) != {"position", key}:
            raise ConfigError(f"{where} of type {cls_name} takes a [{where}.position] table "
                              f"and '{key}', got {sorted(table)}")
        position = build_path(table["position"], f"{where}.position")
        return cls(position, build_orientation(table[key], f"{where}.{key}"))

    return build


def _orientation(value: Any, where: str) -> Any:
    if isinstance(value, Mapping) and "s_keys" in value:
        keys = Table(value, where, {"s_keys", "rotations"})
        if "rotations" not in keys:
            raise ConfigError(f"{where}: s_keys needs rotations (one 3x3 matrix per key)")
        return paths.KeyOrientations(
            _array(keys.values["s_keys"], f"{where}.s_keys", "a list of path positions"),
            _array(keys.values["rotations"], f"{where}.rotations", "a list of 3x3 matrices"))
    if isinstance(value, Mapping):
        import pinocchio as pin

        keys = Table(value, where, {"rpy"})
        if "rpy" not in keys:
            raise ConfigError(f"{where}: expected {{rpy = [r, p, y]}}, {{s_keys, rotations}} "
                              "or a 3x3 matrix")
        rpy = keys.numbers("rpy", 3)
        return paths.ConstantOrientation(pin.rpy.rpyToMatrix(*rpy))
    return paths.ConstantOrientation(_array(value, where, "a 3x3 rotation matrix, "
                                                          "{rpy = [r, p, y]} or "
                                                          "{s_keys, rotations}"))


def _heading(value: Any, where: str) -> Any:
    if isinstance(value, Mapping):
        keys = Table(value, where, {"s_keys", "angles"})
        if set(keys.values) != {"s_keys", "angles"}:
            raise ConfigError(f"{where}: expected an angle, or s_keys and angles")
        return (_array(keys.values["s_keys"], f"{where}.s_keys", "a list of path positions"),
                _array(keys.values["angles"], f"{where}.angles", "a list of angles [rad]"))
    return float(_array(value, where, "an angle [rad], or {s_keys, angles}"))


_PATH_CLASSES: dict[str, type] = {
    "polar": paths.PolarCircle, "cylindrical": paths.CylindricalCircle,
    "spherical": paths.SphericalCircle, "line": paths.StraightLine,
    "frenet": paths.FrenetCurve, "pose": paths.PoseCoordinates,
    "heading": paths.HeadingCoordinates,
}

PATH_TYPES: dict[str, Callable[[dict[str, Any], str], PathCoordinates]] = {
    "polar": _constructor(paths.PolarCircle),
    "cylindrical": _constructor(paths.CylindricalCircle),
    "spherical": _constructor(paths.SphericalCircle),
    "line": _constructor(paths.StraightLine),
    "frenet": _constructor(paths.FrenetCurve),
    "pose": _nested("PoseCoordinates", _orientation),
    "heading": _nested("HeadingCoordinates", _heading),
}


# ------------------------------------------------------- writing tables back
def path_table(coords: PathCoordinates) -> dict[str, Any]:
    """The ``[path]`` table that rebuilds ``coords`` with :func:`build_path`.

    Raises:
        ConfigError: For a path class no experiment file can name (one of your own).
    """
    kinds = {cls: kind for kind, cls in _PATH_CLASSES.items()}
    kind = kinds.get(type(coords))
    if kind is None:
        raise ConfigError(f"a {type(coords).__name__} cannot be written as a [path] table; "
                          f"types: {sorted(_PATH_CLASSES)}")
    table: dict[str, Any] = {"type": kind}
    for key, value in coords.arguments.items():
        if value is None:
            continue  # the default
        if isinstance(value, PathCoordinates):
            table[key] = path_table(value)
        elif isinstance(value, paths.ConstantOrientation):
            table[key] = value.rotation.tolist()
        elif isinstance(value, paths.KeyOrientations):
            args = value.arguments
            table[key] = {"s_keys": np.asarray(args["s_keys"], dtype=float).tolist(),
                          "rotations": np.asarray(args["rotations"], dtype=float).tolist()}
        elif key == "heading" and isinstance(value, tuple):
            table[key] = {"s_keys": np.asarray(value[0], dtype=float).tolist(),
                          "angles": np.asarray(value[1], dtype=float).tolist()}
        elif isinstance(value, bool):
            table[key] = value
        else:
            array = np.asarray(value, dtype=float)
            table[key] = float(array) if array.ndim == 0 else array.tolist()
    return table


def robot_table(robot: RobotModel) -> dict[str, Any]:
    """The ``[robot]`` table that rebuilds ``robot`` with :func:`load_robot`: its name
    for a registry robot loaded from its own URDF, else the URDF's absolute path."""
    from pathtrack.robot.loading import REGISTRY, registry_urdf

    if robot.urdf_path is None:
        raise ConfigError(f"robot {robot.name!r} was built in code (no URDF): it cannot be "
                          "written as a [robot] table")
    named = robot.name in REGISTRY and registry_urdf(robot.name) == robot.urdf_path.resolve()
    table: dict[str, Any] = ({"name": robot.name} if named
                             else {"urdf": str(robot.urdf_path.resolve())})
    table["tool_frame"] = robot.tool_frame
    table["torque_limits"] = [[float(lo), float(hi)]
                              for lo, hi in zip(robot.tau_min, robot.tau_max, strict=True)]
    if np.any(robot.friction):
        table["friction"] = robot.friction.tolist()
    table["locked_joints"] = {k: float(v) for k, v in robot.locked_joints.items()}
    table["keep_default_locks"] = False  # the locks above are all of them
    if robot.package_dirs:
        table["package_dirs"] = [str(p) for p in robot.package_dirs]
    return table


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
    where = "planner.uncertainty"
    values = Table(table, where, set(UNCERTAINTY_KEYS))
    kwargs: dict[str, Any] = {}
    for key, size in (("mass_scale", 2), ("payload", 2), ("payload_offset", 3)):
        if key in values:
            kwargs[key] = values.numbers(key, size, what=f" ({UNCERTAINTY_KEYS[key]})")
    if "link_mass_scale" in values:
        value = values.values["link_mass_scale"]
        if not (isinstance(value, list) and value):
            raise values.fail("link_mass_scale", UNCERTAINTY_KEYS["link_mass_scale"])
        for j, pair in enumerate(value):
            if not (isinstance(pair, list) and len(pair) == 2 and all(map(is_finite_number, pair))):
                raise ConfigError(f"{where}.link_mass_scale[{j}]: expected a pair [lo, hi] of "
                                  f"mass factors [-], got {pair!r}")
        kwargs["link_mass_scale"] = tuple((float(a), float(b)) for a, b in value)
    try:
        return UncertaintySet(**kwargs)
    except PathtrackError as exc:
        raise ConfigError(f"{where}: {exc}") from exc


# ---------------------------------------------------------------------- helpers
def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value
