"""The paper's figures from plans and runs: Figs. 3-4 (plan) and 7-10 (tracking)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pathtrack import plots
from pathtrack.dynamics.path_dynamics import PathDynamics
from pathtrack.metrics import path_coordinates
from pathtrack.planning.planner import Plan, TorqueSamples
from pathtrack.runs import RunResult


def _desired(dynamics: PathDynamics, num: int = 400) -> np.ndarray:
    coords = dynamics.coords
    s = np.linspace(*coords.s_range, num)
    return np.array([coords.path_point(si)[:3] for si in s])


def _trace(dynamics: PathDynamics, q: np.ndarray) -> np.ndarray:
    space = dynamics.space
    return np.array([dynamics.robot.operational_point(qi, space)[:3] for qi in q])


def plan_figures(
    plan: Plan, dynamics: PathDynamics, samples: TorqueSamples, out_dir: str | Path
) -> list[Path]:
    """Write Fig. 3 (the path) and Fig. 4 (path velocity; torques with limits) as PNG."""
    out = Path(out_dir)
    profile = plan.profile
    robot = dynamics.robot
    unit = dynamics.coords.s_unit
    written = [
        plots.plot_path(_desired(dynamics), out / "fig03_path.png",
                        traces={"tool (nominal)": _trace(dynamics, plan.joint_path.q)},
                        title="Fig. 3: desired path"),
        plots.plot_path_velocity(
            {
                "plan sd_n(s)": (profile.s, np.sqrt(profile.x)),
                "admissible velocity curve": (profile.s, np.sqrt(profile.x_mvc)),
                "controllable boundary": (profile.s, np.sqrt(profile.x_ctrl)),
            },
            out / "fig04a_path_velocity.png",
            s_unit=unit,
            title="Fig. 4(a): minimum-time path velocity",
            styles={"admissible velocity curve": {"color": "0.3", "lw": 0.8},
                    "controllable boundary": {"color": "tab:red", "lw": 0.8, "ls": "--"}},
        ),
        plots.plot_torques(samples.t, samples.tau, robot.tau_min, robot.tau_max,
                           out / "fig04bc_torques.png", joint_names=robot.joint_names,
                           title="Fig. 4(b)-(c): nominal torques (1 kHz resampling)",
                           panels="bc"),
    ]
    return written


#: The paper's figure numbers of the cases it shows: (paths, velocity and torques).
PAPER_FIGURES = {"friction": (7, 8), "initial_error": (9, 10)}
_CASE_TITLES = {"friction": "with joint friction", "initial_error": "with initial error",
                "nominal": "nominal", "model_error": "with model error"}


def run_figures(
    results: Sequence[RunResult], dynamics: PathDynamics, plan: Plan, out_dir: str | Path
) -> list[Path]:
    """Write, per case and gains, the tool paths of each controller side by side (the
    paper's Figs. 7 and 9: (a) proposed, (b) conventional), and the path velocities and
    torques of both against the nominal plan (Figs. 8 and 10).

    Files are named by the paper's figure number where it has one
    (``fig07_friction_kp10000_paths.png``, ``fig08a_...``, ``fig08bc_...``), else by
    the case (``nominal_kp10000_paths.png``).
    """
    out = Path(out_dir)
    robot, coords = dynamics.robot, dynamics.coords
    desired = _desired(dynamics)
    written: list[Path] = []
    groups: dict[tuple[str, float], list[RunResult]] = {}
    for result in results:
        key = (result.spec.case, float(np.max(np.asarray(result.spec.gains.kp))))
        groups.setdefault(key, []).append(result)
    profile = plan.profile
    order = {"proposed": 0, "conventional": 1, "time_scaling": 2}
    for (case, kp), group in groups.items():
        group = sorted(group, key=lambda r: order.get(r.spec.controller.value, 9))
        numbers = PAPER_FIGURES.get(case)
        what = _CASE_TITLES.get(case, case)
        paths_name = (f"fig{numbers[0]:02d}_{case}_kp{kp:g}_paths.png" if numbers
                      else f"{case}_kp{kp:g}_paths.png")
        prefix = f"Fig. {numbers[0]}: " if numbers else ""
        written.append(plots.plot_paths_side_by_side(
            desired,
            {f"({chr(97 + k)}) {r.spec.controller.value.replace('_', ' ')} method":
             _trace(dynamics, r.rollout.q) for k, r in enumerate(group)},
            out / paths_name, unit_scale=1000.0, unit="mm",
            title=f"{prefix}simulation results {what}, Kp = {kp:g}"))
        curves = {"nominal sd_n(s)": (profile.s, np.sqrt(profile.x))}
        for result in group:
            p = path_coordinates(result.rollout, robot, coords, dynamics.space)
            curves[result.spec.controller.value] = (p[:, -1], np.gradient(p[:, -1],
                                                                          result.rollout.t))
        stem = f"fig{numbers[1]:02d}" if numbers else case
        prefix = f"Fig. {numbers[1]}" if numbers else case
        written.append(plots.plot_path_velocity(
            curves, out / (f"{stem}a_{case}_kp{kp:g}_path_velocity.png" if numbers
                           else f"{stem}_kp{kp:g}_path_velocity.png"),
            s_unit=coords.s_unit,
            title=f"{prefix}(a): path velocity {what}, Kp = {kp:g}"))
        series = {}
        for result in group:
            end = -1 if result.rollout.finished else None  # the FINISHED sample holds no torque
            series[result.spec.controller.value] = (result.rollout.t[:end],
                                                    result.rollout.tau[:end])
        written.append(plots.plot_torque_series(
            series, robot.tau_min, robot.tau_max,
            out / (f"{stem}bc_{case}_kp{kp:g}_torques.png" if numbers
                   else f"{stem}_kp{kp:g}_torques.png"),
            joint_names=robot.joint_names,
            title=f"{prefix}(b)-(c): applied torques {what}, Kp = {kp:g}"))
    return written
