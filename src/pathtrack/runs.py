"""Closed-loop runs: a plan, a controller, a plant with disturbances, a summary.

This is the layer the ``pathtrack demo`` and ``pathtrack track`` commands and
the examples use: :func:`run` simulates one :class:`RunSpec` and
:func:`paper_runs` lists the paper's Section V cases.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable, Mapping

import numpy as np
import numpy.typing as npt

from pathtrack.control.base import Controller, PlantState
from pathtrack.control.computed_torque import ComputedTorqueController
from pathtrack.control.gains import TrackingGains
from pathtrack.control.path_tracking import PathTrackingController, SpeedLaw
from pathtrack.control.time_scaling import TimeScalingController
from pathtrack.dynamics.joint_path import solve_ik
from pathtrack.dynamics.path_dynamics import PathDynamics
from pathtrack.metrics import RunSummary, summarize
from pathtrack.planning.planner import Plan
from pathtrack.sim import (
    PAPER_FRICTION_PLANAR2,
    Disturbances,
    Plant,
    Rollout,
    simulate,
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
class PlantSettings:
    """How the simulated arm differs from the controller's model.

    Attributes:
        disturbances: Joint friction and torque noise.
        mass_scale: Factor on every body's mass and inertia (1: none).
        payload: Point mass at the tool, in [kg] (0: none).
        substeps: RK4 steps per control period.
    """

    disturbances: Disturbances = dataclasses.field(default_factory=Disturbances)
    mass_scale: float = 1.0
    payload: float = 0.0
    substeps: int = 4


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
        """Return ``case``, ``controller``, ``gains`` and the summary fields (JSON-ready)."""
        return {
            "case": self.spec.case,
            "controller": self.spec.controller.value,
            "gains": self.spec.gains.as_dict(),
            **self.summary.to_dict(),
        }


def make_controller(spec: RunSpec, dynamics: PathDynamics, plan: Plan) -> Controller:
    """Return the controller of ``spec`` for this plan."""
    factories: Mapping[ControllerKind, Callable[[], Controller]] = {
        ControllerKind.PROPOSED: lambda: PathTrackingController(
            dynamics, plan.profile, spec.gains, dt=spec.dt, speed_law=spec.speed_law,
            solver=spec.solver, joint_path=plan.joint_path),
        ControllerKind.CONVENTIONAL: lambda: ComputedTorqueController(
            dynamics, plan.profile, spec.gains),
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


def make_plant(settings: PlantSettings, dynamics: PathDynamics) -> Plant:
    """Return the simulated arm: the controller's model changed as the settings say."""
    robot = dynamics.robot
    if settings.mass_scale != 1.0:
        robot = with_scaled_masses(robot, settings.mass_scale)
    if settings.payload:
        robot = with_payload(robot, settings.payload)
    return Plant(robot, settings.disturbances, substeps=settings.substeps)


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
    plant = make_plant(spec.plant, dynamics)
    start = initial_state(spec, dynamics, plan)
    t_max = spec.t_max if spec.t_max is not None else 3.0 * plan.duration + 0.5
    rollout = simulate(
        plant, controller, start, dt=spec.dt, t_max=t_max,
        rng=np.random.default_rng(spec.seed), progress=progress,
        metadata={"case": spec.case, "controller": spec.controller.value,
                  "robot": dynamics.robot.name, "urdf": str(dynamics.robot.urdf_path),
                  "tool_frame": dynamics.robot.tool_frame, **(metadata or {})},
    )
    summary = summarize(rollout, dynamics.robot, dynamics.coords, dynamics.space)
    return RunResult(spec=spec, rollout=rollout, summary=summary)


#: The paper's gains (chosen here: the paper does not print them) and the raised ones.
DEFAULT_GAINS = TrackingGains(kp=1e4, kv=200.0, ki=1e5, ks=20.0)
RAISED_GAINS = TrackingGains(kp=4e4, kv=400.0, ki=1e5, ks=20.0)


def paper_runs(
    controllers: tuple[ControllerKind, ...] = (ControllerKind.PROPOSED,
                                               ControllerKind.CONVENTIONAL),
    gains: tuple[TrackingGains, ...] = (DEFAULT_GAINS, RAISED_GAINS),
    initial_error: npt.ArrayLike = (0.015,),
) -> list[RunSpec]:
    """Return the paper's Section V runs on planar2: friction, initial error, nominal."""
    friction = PlantSettings(disturbances=Disturbances(friction=PAPER_FRICTION_PLANAR2))
    cases = {
        "friction": (friction, InitialCondition()),
        "initial_error": (PlantSettings(),
                          InitialCondition(x_offset=tuple(float(v) for v in
                                                          np.atleast_1d(initial_error)))),
        "nominal": (PlantSettings(), InitialCondition()),
    }
    return [
        RunSpec(case=case, controller=kind, gains=g, plant=plant, initial=initial)
        for case, (plant, initial) in cases.items()
        for g in gains
        for kind in controllers
    ]


# ------------------------------------------------------------ experiment files
_CONTROLLER_KEYS = {"kind", "compare", "kp", "kv", "ki", "ks", "speed_law", "solver"}
_PLANT_KEYS = {"friction_coulomb", "friction_viscous", "paper_friction", "mass_scale",
               "payload", "torque_noise_std", "substeps"}
_INITIAL_KEYS = {"x_offset", "sd"}
_RUN_KEYS = {"dt", "t_max", "seed", "case"}


def specs_from_tables(tables: Mapping[str, object], nv: int) -> list[RunSpec]:
    """Return the runs an experiment file's ``[controller]``, ``[plant]``, ``[initial]``
    and ``[run]`` tables describe: the ``kind`` controller, then each of ``compare``.

    Raises:
        ConfigError: On an unknown key or a value of the wrong kind.
    """
    from pathtrack.exceptions import ConfigError
    from pathtrack.sim import JointFriction, TorqueNoise

    def table(name: str, keys: set[str]) -> dict[str, object]:
        value = dict(tables.get(name, {}) or {})  # type: ignore[call-overload]
        unknown = set(value) - keys
        if unknown:
            raise ConfigError(f"[{name}]: unknown keys {sorted(unknown)}; accepted: {sorted(keys)}")
        return value

    controller = table("controller", _CONTROLLER_KEYS)
    plant = table("plant", _PLANT_KEYS)
    initial = table("initial", _INITIAL_KEYS)
    run_table = table("run", _RUN_KEYS)
    try:
        kinds = [ControllerKind(controller.get("kind", "proposed"))]
        kinds += [ControllerKind(k) for k in controller.get("compare", [])]  # type: ignore[union-attr]
        speed_law = SpeedLaw(controller.get("speed_law", "controllable"))
    except ValueError as exc:
        raise ConfigError(
            f"[controller]: {exc}; controllers: {[k.value for k in ControllerKind]}, "
            f"speed laws: {[law.value for law in SpeedLaw]}"
        ) from exc
    defaults = DEFAULT_GAINS
    gains = TrackingGains(
        kp=controller.get("kp", defaults.kp),  # type: ignore[arg-type]
        kv=controller.get("kv", defaults.kv),  # type: ignore[arg-type]
        ki=controller.get("ki", defaults.ki),  # type: ignore[arg-type]
        ks=float(controller.get("ks", defaults.ks)),  # type: ignore[arg-type]
    )
    friction = None
    if plant.get("paper_friction"):
        friction = PAPER_FRICTION_PLANAR2
    elif "friction_coulomb" in plant or "friction_viscous" in plant:
        friction = JointFriction(
            coulomb=np.asarray(plant.get("friction_coulomb", np.zeros(nv)), dtype=float),
            viscous=np.asarray(plant.get("friction_viscous", np.zeros(nv)), dtype=float),
        )
    noise = None
    if "torque_noise_std" in plant:
        noise = TorqueNoise(std=np.asarray(plant["torque_noise_std"], dtype=float))
    plant_settings = PlantSettings(
        disturbances=Disturbances(friction=friction, noise=noise),
        mass_scale=float(plant.get("mass_scale", 1.0)),  # type: ignore[arg-type]
        payload=float(plant.get("payload", 0.0)),  # type: ignore[arg-type]
        substeps=int(plant.get("substeps", 4)),  # type: ignore[call-overload]
    )
    start = InitialCondition(
        x_offset=tuple(float(v) for v in initial.get("x_offset", ())),  # type: ignore[union-attr]
        sd=float(initial.get("sd", 0.0)),  # type: ignore[arg-type]
    )
    t_max = run_table.get("t_max")
    return [
        RunSpec(
            case=str(run_table.get("case", "experiment")),
            controller=kind,
            gains=gains,
            plant=plant_settings,
            initial=start,
            speed_law=speed_law,
            solver=str(controller.get("solver", "daqp")),
            dt=float(run_table.get("dt", 1e-3)),  # type: ignore[arg-type]
            t_max=None if t_max is None else float(t_max),  # type: ignore[arg-type]
            seed=int(run_table.get("seed", 0)),  # type: ignore[call-overload]
        )
        for kind in kinds
    ]
