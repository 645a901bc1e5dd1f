"""Closed-loop runs: a plan, a controller, a plant with disturbances, a summary.

This is the layer the ``pathtrack demo`` and ``pathtrack track`` commands and
the examples use: :func:`run` simulates one :class:`RunSpec` and
:func:`paper_runs` lists the paper's Section V cases.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from pathtrack._config import Table
from pathtrack._config import is_integer as _is_integer
from pathtrack._config import is_number as _is_number
from pathtrack.control.base import Controller, PlantState
from pathtrack.control.computed_torque import ComputedTorqueController
from pathtrack.control.estimation import CorrectionSettings
from pathtrack.control.gains import TrackingGains
from pathtrack.control.path_tracking import PathTrackingController, SpeedLaw
from pathtrack.control.time_scaling import TimeScalingController
from pathtrack.dynamics.joint_path import solve_ik
from pathtrack.dynamics.path_dynamics import PathDynamics
from pathtrack.exceptions import ConfigError, ModelError, PathtrackError, SimulationDiverged
from pathtrack.metrics import RunSummary, summarize
from pathtrack.planning.parametric import ParametricTorqueRows
from pathtrack.planning.planner import Plan
from pathtrack.robot.model import RobotModel
from pathtrack.sim import (
    DEFAULT_SUBSTEPS,
    PAPER_FRICTION_PLANAR2,
    Disturbances,
    JointFriction,
    Plant,
    Rollout,
    TorqueNoise,
    default_friction,
    simulate,
    with_link_errors,
    with_payload,
    with_scaled_masses,
)


class ControllerKind(enum.Enum):
    """The controllers a run can use.

    Members:
        PROPOSED: the paper's path tracking controller (Section IV).
        CONVENTIONAL: operational-space computed torque on the nominal time
            trajectory, clipped torques (the paper's comparison).
        TIME_SCALING: joint-space PD with on-line time scaling (Dahl and Nielsen).
    """

    PROPOSED = "proposed"
    CONVENTIONAL = "conventional"
    TIME_SCALING = "time_scaling"


@dataclasses.dataclass(frozen=True)
class LinkErrors:
    """Seeded random errors on every body's inertia (see :func:`~pathtrack.robot.with_link_errors`).

    Attributes:
        seed: Seed of the generator the errors are drawn from, an int ``>= 0``;
            the same seed gives the same plant.
        mass: Largest relative mass error, in [0, 1) [-].
        com: Largest centre-of-mass shift relative to the body's size, ``>= 0`` [-].
        inertia: Largest relative error of a principal moment, in [0, 1) [-].
    """

    seed: int
    mass: float = 0.3
    com: float = 0.3
    inertia: float = 0.3

    def __post_init__(self) -> None:
        if not (_is_integer(self.seed) and self.seed >= 0):
            raise ModelError(f"LinkErrors.seed must be an integer >= 0, got {self.seed!r}")
        for name, top in (("mass", 1.0), ("com", math.inf), ("inertia", 1.0)):
            value = getattr(self, name)
            if not (_is_number(value) and math.isfinite(value) and 0 <= value < top):
                bound = "a finite number >= 0" if top == math.inf else f"a number in [0, {top:g})"
                raise ModelError(f"LinkErrors.{name} must be {bound}, got {value!r}")
            object.__setattr__(self, name, float(value))
        object.__setattr__(self, "seed", int(self.seed))


@dataclasses.dataclass(frozen=True)
class PlantSettings:
    """How the simulated arm differs from the controller's model.

    :func:`make_plant` applies them in this order: link errors, mass scale, payload.

    Attributes:
        disturbances: Joint friction and torque noise.
        mass_scale: Factor on every body's mass and inertia, ``> 0`` (1: none) [-].
        payload: Point mass at the tool, in [kg], ``>= 0`` (0: none).
        payload_offset: Position of the payload in the tool frame, 3 numbers, in [m].
        link_errors: Seeded random errors on every body's inertia, or None.
        substeps: RK4 steps per control period, an int ``>= 1``; None (the default):
            :data:`~pathtrack.sim.plant.DEFAULT_SUBSTEPS`, or more where the plant's
            friction makes RK4 unstable along the joint path
            (:meth:`~pathtrack.sim.Plant.stable_substeps`).
    """

    disturbances: Disturbances = dataclasses.field(default_factory=Disturbances)
    mass_scale: float = 1.0
    payload: float = 0.0
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    link_errors: LinkErrors | None = None
    substeps: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.disturbances, Disturbances):
            raise ModelError(f"PlantSettings.disturbances must be a Disturbances, got "
                             f"{type(self.disturbances).__name__}")
        if not (_is_number(self.mass_scale) and math.isfinite(self.mass_scale)
                and self.mass_scale > 0):
            raise ModelError(f"PlantSettings.mass_scale must be a finite number > 0 (1 for "
                             f"the model's masses), got {self.mass_scale!r}")
        if not (_is_number(self.payload) and math.isfinite(self.payload) and self.payload >= 0):
            raise ModelError(f"PlantSettings.payload must be a finite mass >= 0 kg (0 for "
                             f"none), got {self.payload!r}")
        offset = self.payload_offset
        if not (isinstance(offset, (tuple, list, np.ndarray)) and len(offset) == 3
                and all(_is_number(v) and math.isfinite(v) for v in offset)):
            raise ModelError(f"PlantSettings.payload_offset must be 3 finite numbers [x, y, z] "
                             f"in the tool frame [m], got {offset!r}")
        if self.link_errors is not None and not isinstance(self.link_errors, LinkErrors):
            raise ModelError(f"PlantSettings.link_errors must be a LinkErrors or None, got "
                             f"{type(self.link_errors).__name__}")
        if not (self.substeps is None or (_is_integer(self.substeps) and self.substeps >= 1)):
            raise ModelError(f"PlantSettings.substeps must be an integer >= 1 (RK4 steps per "
                             f"control period) or None (automatic), got {self.substeps!r}")
        object.__setattr__(self, "mass_scale", float(self.mass_scale))
        object.__setattr__(self, "payload", float(self.payload))
        object.__setattr__(self, "payload_offset", tuple(float(v) for v in offset))
        if self.substeps is not None:
            object.__setattr__(self, "substeps", int(self.substeps))


@dataclasses.dataclass(frozen=True)
class InitialCondition:
    """Where the run starts.

    Attributes:
        x_offset: Offset of the normal coordinates from ``x_desired`` at ``s0``,
            shape ``(m - 1,)`` or empty for none (the paper's initial error:
            ``[0.015]`` m on the radius).
        sd: Initial path velocity (the arm moving along the path), in the
            path's unit per second.
    """

    x_offset: tuple[float, ...] = ()
    sd: float = 0.0


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One closed-loop run.

    Attributes:
        case: Name of the case (e.g. ``friction``).
        controller: Which controller.
        gains: Feedback gains.
        plant: Plant settings.
        initial: Initial condition.
        speed_law: s-control law of the proposed controller.
        solver: QP solver of the proposed controller.
        correction: Online model correction of the proposed controller (on by
            default; ``CorrectionSettings(enabled=False)`` is the paper's controller).
        dt: Control period, in [s].
        t_max: End time, in [s]; None means three times the plan's duration.
        seed: Seed of the torque noise.
    """

    case: str
    controller: ControllerKind = ControllerKind.PROPOSED
    gains: TrackingGains = dataclasses.field(default_factory=TrackingGains)
    plant: PlantSettings = dataclasses.field(default_factory=PlantSettings)
    initial: InitialCondition = dataclasses.field(default_factory=InitialCondition)
    speed_law: SpeedLaw = SpeedLaw.CONTROLLABLE
    solver: str = "daqp"
    correction: CorrectionSettings = dataclasses.field(default_factory=CorrectionSettings)
    dt: float = 1e-3
    t_max: float | None = None
    seed: int = 0


@dataclasses.dataclass(frozen=True, eq=False)
class RunResult:
    """A finished run: its spec, its rollout and its summary."""

    spec: RunSpec
    rollout: Rollout
    summary: RunSummary

    def to_dict(self) -> dict[str, object]:
        """Return ``case``, ``controller``, ``gains``, the plant (with the substeps the
        run took), the initial state, ``dt``, ``seed`` and the summary fields (JSON-ready)."""
        plant = _plain(self.spec.plant)
        taken = self.rollout.metadata.get("substeps")
        if plant["substeps"] is None and taken is not None:  # type: ignore[index]
            plant["substeps"] = int(taken)  # type: ignore[index]
        return {
            "case": self.spec.case,
            "controller": self.spec.controller.value,
            "gains": self.spec.gains.as_dict(),
            "plant": plant,
            "initial": _plain(self.spec.initial),
            "dt": self.spec.dt,
            "seed": self.spec.seed,
            **self.summary.to_dict(),
        }


def _plain(value: object) -> object:
    """A dataclass (nested), array or tuple as JSON-ready dicts, lists and numbers."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if not f.name.startswith("_")}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, enum.Enum):
        return value.value
    return value


def make_controller(spec: RunSpec, dynamics: PathDynamics, plan: Plan) -> Controller:
    """Return the controller of ``spec`` for this plan."""
    factories: Mapping[ControllerKind, Callable[[], Controller]] = {
        ControllerKind.PROPOSED: lambda: PathTrackingController(
            dynamics, plan.profile, spec.gains, dt=spec.dt, speed_law=spec.speed_law,
            solver=spec.solver, correction=spec.correction, joint_path=plan.joint_path),
        ControllerKind.CONVENTIONAL: lambda: ComputedTorqueController(
            dynamics, plan.profile, spec.gains, joint_path=plan.joint_path),
        ControllerKind.TIME_SCALING: lambda: TimeScalingController(
            dynamics, plan.profile, plan.joint_path, spec.gains, dt=spec.dt),
    }
    return factories[spec.controller]()


def initial_state(spec: RunSpec, dynamics: PathDynamics, plan: Plan) -> PlantState:
    """Return the plant state the run starts from (at rest unless ``initial.sd``)."""
    coords = dynamics.coords
    s0 = coords.s_range[0]
    q_seed = plan.joint_path.q[0]
    x = None
    if spec.initial.x_offset:
        x = np.asarray(coords.x_desired, dtype=float) + np.asarray(spec.initial.x_offset)
    q = solve_ik(dynamics, s0, q_seed, x=x, damped=x is not None)
    if x is not None:
        q = solve_ik(dynamics, s0, q, x=x)
    v = plan.joint_path.dq[0] * spec.initial.sd
    return PlantState(t=0.0, q=q, v=v)


#: Joint-path nodes (about) at which automatic substeps check the friction's stiffness.
_STIFFNESS_SAMPLES = 32


def make_plant(
    settings: PlantSettings,
    dynamics: PathDynamics,
    *,
    configurations: npt.ArrayLike | None = None,
    dt: float = 1e-3,
) -> Plant:
    """Return the simulated arm: the controller's model changed as the settings say.

    Link errors first (drawn from ``np.random.default_rng(settings.link_errors.seed)``,
    so the same seed gives the same arm), then the mass scale, then the payload.

    Args:
        settings: The plant.
        dynamics: The controller's model and path.
        configurations: Where the run goes, shape ``(k, nq)``: with automatic substeps
            (``settings.substeps`` None), the count is stable at each of them.
        dt: Control period, in [s], for automatic substeps.
    """
    robot = dynamics.robot
    errors = settings.link_errors
    if errors is not None:
        robot = with_link_errors(robot, np.random.default_rng(errors.seed), mass=errors.mass,
                                 com=errors.com, inertia=errors.inertia)
    if settings.mass_scale != 1.0:
        robot = with_scaled_masses(robot, settings.mass_scale)
    if settings.payload:
        robot = with_payload(robot, settings.payload, settings.payload_offset)
    if settings.substeps is not None:
        return Plant(robot, settings.disturbances, substeps=settings.substeps)
    plant = Plant(robot, settings.disturbances)
    if configurations is None:
        return plant
    substeps = plant.stable_substeps(configurations, dt)
    return plant if substeps == plant.substeps else Plant(robot, settings.disturbances,
                                                          substeps=substeps)


def plant_minimum_time(
    settings: PlantSettings,
    dynamics: PathDynamics,
    plan: Plan,
    *,
    rows: ParametricTorqueRows | None = None,
) -> float:
    """Return the simulated arm's own minimum time along the plan's joint path, in [s].

    The planner on the plant's true model, rest to rest at the full torque limits,
    with its joint friction (Coulomb and viscous; the viscous term iterated to a
    fixed point, see :meth:`ParametricTorqueRows.minimum_time_profile`) and without
    the interior margin: the time no controller can beat on that arm.

    Args:
        settings: The plant (see :func:`make_plant`).
        dynamics: The controller's model and path.
        plan: The nominal plan (its joint path is the plant's too: the kinematics agree).
        rows: The regressor tables of the joint path, to reuse between calls.
    """
    plant = make_plant(settings, dynamics)
    rows = rows if rows is not None else ParametricTorqueRows(dynamics.robot, plan.joint_path)
    model = plant.robot.model
    theta = np.concatenate([model.inertias[j].toDynamicParameters()
                            for j in range(1, model.njoints)])
    friction = settings.disturbances.friction
    robot = dynamics.robot
    profile = rows.minimum_time_profile(
        theta, robot.tau_min, robot.tau_max,
        coulomb=None if friction is None else friction.coulomb,
        viscous=None if friction is None else friction.viscous,
    )
    return profile.duration


def run(
    spec: RunSpec,
    dynamics: PathDynamics,
    plan: Plan,
    *,
    progress: Callable[[float], None] | None = None,
    metadata: Mapping[str, str] | None = None,
) -> RunResult:
    """Simulate one run and summarise it.

    Args:
        spec: What to run.
        dynamics: The controller's robot and path coordinates.
        plan: The nominal plan.
        progress: Called with the fraction of the run done (see :func:`~pathtrack.sim.simulate`).
        metadata: Extra strings stored in the rollout (e.g. the experiment file,
            so that ``pathtrack play`` can rebuild the robot and the path).
    """
    controller = make_controller(spec, dynamics, plan)
    start = initial_state(spec, dynamics, plan)
    path_q = plan.joint_path.q
    plant = make_plant(spec.plant, dynamics, dt=spec.dt, configurations=np.vstack(
        [start.q, path_q[::max(1, len(path_q) // _STIFFNESS_SAMPLES)], path_q[-1]]))
    t_max = spec.t_max if spec.t_max is not None else 3.0 * plan.duration + 0.5
    try:
        rollout = simulate(
            plant, controller, start, dt=spec.dt, t_max=t_max,
            rng=np.random.default_rng(spec.seed), progress=progress,
            metadata={"case": spec.case, "controller": spec.controller.value,
                      "robot": dynamics.robot.name, "urdf": str(dynamics.robot.urdf_path or ""),
                      "tool_frame": dynamics.robot.tool_frame,
                      **replay_tables(dynamics, plan), **(metadata or {})},
        )
    except SimulationDiverged as exc:
        # a run that stops early keeps what it recorded, and says why
        partial = getattr(exc, "rollout", None)
        if partial is None or not len(partial):
            raise
        rollout = dataclasses.replace(
            partial, metadata={**partial.metadata, "end_reason": f"stopped early: {exc}"})
    summary = summarize(rollout, dynamics.robot, dynamics.coords, dynamics.space)
    return RunResult(spec=spec, rollout=rollout, summary=summary)


def replay_tables(dynamics: PathDynamics, plan: Plan) -> dict[str, str]:
    """``{"experiment_tables": JSON}``: the experiment tables that rebuild a run's robot,
    path, start and planner (what ``pathtrack play`` reads from a run saved in Python),
    or ``{}`` for a path class no experiment file can name."""
    from pathtrack.experiment import path_table, robot_table

    try:
        tables: dict[str, Any] = {"robot": robot_table(dynamics.robot),
                                  "path": path_table(dynamics.coords)}
    except ConfigError:
        return {}
    tables["start"] = {"q": [float(v) for v in plan.joint_path.q[0]]}
    settings = plan.settings
    if settings is not None:
        tables["planner"] = {"grid_points": settings.grid_points,
                             "torque_scale": settings.torque_scale}
        if isinstance(settings.velocity_limits, bool):
            tables["planner"]["velocity_limits"] = settings.velocity_limits
    return {"experiment_tables": json.dumps(tables)}


def format_gain(value: float | npt.ArrayLike, *, file_safe: bool = False) -> str:
    """Return a gain in a few characters, for labels and file names.

    Args:
        value: A scalar gain, a diagonal ``(k,)`` or a matrix ``(k, k)``.
        file_safe: Join the entries with ``_`` (no brackets or commas), for file names.

    Returns:
        ``"10000"``; ``"[10000,20000]"`` for a diagonal; ``"[[10000,0],[0,20000]]"``
        for a matrix; with ``file_safe``, ``"10000_0_0_20000"``.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        return f"{float(array):g}"
    if file_safe:
        return "_".join(f"{v:g}" for v in array.ravel())
    if array.ndim == 1:
        return "[" + ",".join(f"{v:g}" for v in array) + "]"
    return "[" + ",".join("[" + ",".join(f"{v:g}" for v in row) + "]" for row in array) + "]"


#: The paper's gains (chosen here: the paper does not print them) and the raised ones.
DEFAULT_GAINS = TrackingGains(kp=1e4, kv=200.0, ki=1e5, ks=20.0)
RAISED_GAINS = TrackingGains(kp=4e4, kv=400.0, ki=1e5, ks=20.0)


#: The paper's Section V cases, in the paper's order.
PAPER_CASES = ("friction", "initial_error", "nominal")
#: The demo's cases: the paper's, then ``model_error`` (the paper's friction, masses
#: x 1.2 and a 0.1 kg payload at the tool, none of which the controller knows).
DEMO_CASES = (*PAPER_CASES, "model_error")


def paper_runs(
    controllers: tuple[ControllerKind, ...] = (ControllerKind.PROPOSED,
                                               ControllerKind.CONVENTIONAL),
    gains: tuple[TrackingGains, ...] = (DEFAULT_GAINS, RAISED_GAINS),
    initial_error: npt.ArrayLike = (0.015,),
    cases: Sequence[str] = PAPER_CASES,
) -> list[RunSpec]:
    """Return the paper's Section V runs on planar2: friction, initial error, nominal.

    Args:
        controllers: The controllers of every case and gain.
        gains: The gain settings of every case.
        initial_error: Offset of the radius at the start of ``initial_error``, in [m].
        cases: Which cases, in this order; :data:`DEMO_CASES` adds ``model_error``
            (the paper's friction, every mass x 1.2 and a 0.1 kg payload at the tool).

    Raises:
        ValueError: On an unknown case name.
    """
    friction = Disturbances(friction=PAPER_FRICTION_PLANAR2)
    table = {
        "friction": (PlantSettings(disturbances=friction), InitialCondition()),
        "initial_error": (PlantSettings(),
                          InitialCondition(x_offset=tuple(float(v) for v in
                                                          np.atleast_1d(initial_error)))),
        "nominal": (PlantSettings(), InitialCondition()),
        "model_error": (PlantSettings(disturbances=friction, mass_scale=1.2, payload=0.1),
                        InitialCondition()),
    }
    unknown = [case for case in cases if case not in table]
    if unknown:
        raise ValueError(f"unknown paper cases {unknown}; cases: {list(table)}")
    return [
        RunSpec(case=case, controller=kind, gains=g, plant=table[case][0],
                initial=table[case][1])
        for case in cases
        for g in gains
        for kind in controllers
    ]


# ------------------------------------------------------------ experiment files
_CONTROLLER_KEYS = {"kind", "compare", "kp", "kv", "ki", "ks", "speed_law", "solver",
                    "correction"}
_PLANT_KEYS = {"friction", "friction_coulomb", "friction_viscous", "paper_friction",
               "friction_scale", "mass_scale", "payload", "payload_offset",
               "link_errors_seed", "link_errors_mass", "link_errors_com", "link_errors_inertia",
               "torque_noise_std", "substeps"}
_INITIAL_KEYS = {"x_offset", "sd"}

#: Longest control period an experiment file may ask for, in [s]: beyond it the torque
#: held over a period is no longer a control (10 s was accepted, and crashed).
MAX_DT = 0.1
_RUN_KEYS = {"dt", "t_max", "seed", "case"}


def _correction_settings(value: object) -> CorrectionSettings:
    """Return the correction of ``[controller] correction``: a bool or a table of fields."""
    if isinstance(value, bool):
        return CorrectionSettings(enabled=value)
    where = "controller.correction"
    if not isinstance(value, Mapping):
        raise ConfigError(f"controller.correction: expected true, false or a [{where}] "
                          f"table, got {value!r}")
    defaults = CorrectionSettings()
    names = {f.name for f in dataclasses.fields(CorrectionSettings)}
    table = Table(value, where, names)
    kwargs: dict[str, object] = {}
    for name in table.values:
        default = getattr(defaults, name)
        if isinstance(default, bool):
            kwargs[name] = table.boolean(name, default)
        elif isinstance(default, int):
            kwargs[name] = table.integer(name, default)
        else:
            kwargs[name] = table.number(name, default)
    try:
        return CorrectionSettings(**kwargs)  # type: ignore[arg-type]
    except PathtrackError as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def _plant_friction(plant: Table, nv: int, robot: RobotModel | None) -> JointFriction | None:
    """Return the friction of a ``[plant]`` table (see :func:`specs_from_tables`)."""
    choice = plant.string("friction", "default") if "friction" in plant else None
    if choice not in (None, "default"):
        raise plant.fail("friction", '"default" (the robot\'s default friction)')
    paper = plant.boolean("paper_friction", False)
    explicit = "friction_coulomb" in plant or "friction_viscous" in plant
    given = [name for name, on in (('friction = "default"', choice is not None),
                                   ("paper_friction = true", paper),
                                   ("friction_coulomb / friction_viscous", explicit)) if on]
    if len(given) > 1:
        raise ConfigError(f"plant: give one friction, got {' and '.join(given)}")

    def robot_default() -> JointFriction:
        if robot is None:
            raise ConfigError("plant.friction: the robot's default friction needs the robot; pass "
                              "robot= to specs_from_tables")
        try:
            return default_friction(robot)
        except PathtrackError as exc:
            raise ConfigError(f"plant.friction: {exc}") from exc

    friction = None
    if choice is not None:
        friction = robot_default()
    elif paper:
        if nv != PAPER_FRICTION_PLANAR2.nv:
            raise ConfigError(f"plant.paper_friction: planar2's friction (2 joints) but the "
                              f"robot has nv = {nv}; use friction = \"default\" or "
                              f"friction_coulomb / friction_viscous")
        friction = PAPER_FRICTION_PLANAR2
    elif explicit:
        zeros = (0.0,) * nv
        coulomb = plant.numbers("friction_coulomb", nv, zeros, low=0.0, what=" [N m]")
        viscous = plant.numbers("friction_viscous", nv, zeros, low=0.0, what=" [N m s/rad]")
        try:
            friction = JointFriction(coulomb=coulomb, viscous=viscous)
        except PathtrackError as exc:
            raise ConfigError(f"plant: {exc}") from exc
    if "friction_scale" in plant:
        scale = plant.number("friction_scale", 1.0, low=0.0)
        base = friction if friction is not None else robot_default()
        friction = JointFriction(coulomb=scale * base.coulomb, viscous=scale * base.viscous,
                                 smoothing=base.smoothing)
    return friction


def _plant_settings(plant: Table, nv: int, robot: RobotModel | None) -> PlantSettings:
    """Return the plant of a ``[plant]`` table (see :func:`specs_from_tables`)."""
    friction = _plant_friction(plant, nv, robot)
    noise = None
    if "torque_noise_std" in plant:
        std = plant.numbers("torque_noise_std", nv, low=0.0, what=" [N m]")
        try:
            noise = TorqueNoise(std=np.asarray(std))
        except PathtrackError as exc:
            raise ConfigError(f"plant.torque_noise_std: {exc}") from exc
    link_errors = None
    bounds = [key for key in ("link_errors_mass", "link_errors_com", "link_errors_inertia")
              if key in plant]
    if "link_errors_seed" in plant:
        defaults = LinkErrors(seed=0)
        kwargs = {key.removeprefix("link_errors_"): plant.number(
            key, getattr(defaults, key.removeprefix("link_errors_")), low=0.0,
            high=None if key == "link_errors_com" else 1.0,
            high_open=True) for key in bounds}
        seed = plant.integer("link_errors_seed", 0, low=0)
        try:
            link_errors = LinkErrors(seed=seed, **kwargs)
        except PathtrackError as exc:
            raise ConfigError(f"plant.link_errors_*: {exc}") from exc
    elif bounds:
        raise ConfigError(f"plant.{bounds[0]} needs plant.link_errors_seed (an integer >= 0, the "
                          f"seed of the random link errors)")
    mass_scale = plant.number("mass_scale", 1.0, low=0.0, low_open=True,
                              what="a mass factor (1: the model's)")
    payload = plant.number("payload", 0.0, low=0.0, what="a mass [kg]")
    offset = plant.numbers("payload_offset", 3, (0.0, 0.0, 0.0), what=" [m]")
    # absent: automatic (DEFAULT_SUBSTEPS, or more where the friction is stiff)
    substeps = plant.integer("substeps", DEFAULT_SUBSTEPS, low=1) if "substeps" in plant else None
    try:
        return PlantSettings(
            disturbances=Disturbances(friction=friction, noise=noise),
            mass_scale=mass_scale,
            payload=payload,
            payload_offset=offset,  # type: ignore[arg-type]
            link_errors=link_errors,
            substeps=substeps,
        )
    except PathtrackError as exc:
        raise ConfigError(f"plant: {exc}") from exc


def specs_from_tables(
    tables: Mapping[str, object], nv: int, *, robot: RobotModel | None = None
) -> list[RunSpec]:
    """Return the runs an experiment file's ``[controller]``, ``[plant]``, ``[initial]``
    and ``[run]`` tables describe: the ``kind`` controller, then each of ``compare``.

    ``[plant]`` keys (all optional): ``friction = "default"`` (the robot's, see
    :func:`~pathtrack.sim.default_friction`), ``paper_friction = true`` or
    ``friction_coulomb`` / ``friction_viscous`` (nv numbers each, [N m], [N m s/rad]),
    at most one of these; ``friction_scale`` (a factor on that friction, or on the
    robot's default one if none is given); ``mass_scale``; ``payload`` [kg] and
    ``payload_offset`` ([x, y, z] in the tool frame, [m]); ``link_errors_seed`` with
    the optional bounds ``link_errors_mass``, ``link_errors_com``,
    ``link_errors_inertia`` (see :class:`LinkErrors`); ``torque_noise_std`` (nv
    numbers, [N m]); ``substeps`` (absent: automatic, see :class:`PlantSettings`).
    ``[controller]`` takes ``correction = true|false``
    or a ``[controller.correction]`` table of
    :class:`~pathtrack.control.estimation.CorrectionSettings` fields.

    Args:
        tables: The parsed experiment file.
        nv: Number of joint velocities (the length of per-joint lists).
        robot: The controller's robot: needed for ``friction = "default"`` and for
            ``friction_scale`` without a friction.

    Raises:
        ConfigError: On an unknown key or a value of the wrong kind (naming the key).
    """
    controller = Table(tables.get("controller"), "controller", _CONTROLLER_KEYS)
    plant = Table(tables.get("plant"), "plant", _PLANT_KEYS)
    initial = Table(tables.get("initial"), "initial", _INITIAL_KEYS)
    run_table = Table(tables.get("run"), "run", _RUN_KEYS)
    names = [k.value for k in ControllerKind]
    kinds = [ControllerKind(controller.string("kind", "proposed", choices=names))]
    kinds += [ControllerKind(k) for k in controller.strings("compare", choices=names)]
    speed_law = SpeedLaw(controller.string("speed_law", "controllable",
                                           choices=[law.value for law in SpeedLaw]))
    defaults = DEFAULT_GAINS
    gains = TrackingGains(
        kp=controller.gain("kp", defaults.kp),
        kv=controller.gain("kv", defaults.kv),
        ki=controller.gain("ki", defaults.ki),
        ks=controller.number("ks", defaults.ks, low=0.0),
    )
    correction = (_correction_settings(controller.values["correction"])
                  if "correction" in controller else CorrectionSettings())
    plant_settings = _plant_settings(plant, nv, robot)
    start = InitialCondition(
        x_offset=initial.numbers("x_offset"),
        sd=initial.number("sd", 0.0, low=0.0, what="a path velocity"),
    )
    dt = run_table.number("dt", 1e-3, low=0.0, high=MAX_DT, low_open=True,
                          what="a control period [s]")
    t_max = (run_table.number("t_max", 0.0, low=0.0, low_open=True, what="a time limit [s]")
             if "t_max" in run_table else None)
    return [
        RunSpec(
            case=run_table.string("case", "experiment"),
            controller=kind,
            gains=gains,
            plant=plant_settings,
            initial=start,
            speed_law=speed_law,
            solver=controller.string("solver", "daqp"),
            correction=correction,
            dt=dt,
            t_max=t_max,
            seed=run_table.integer("seed", 0, low=0),
        )
        for kind in kinds
    ]
