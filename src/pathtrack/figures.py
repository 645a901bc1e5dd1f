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
        plots.plot_path(_desired(dynamics), out / "fig3_path.png",
                        traces={"tool (nominal)": _trace(dynamics, plan.joint_path.q)},
                        title="Fig. 3: desired path"),
        plots.plot_path_velocity(
            {
                "plan sd_n(s)": (profile.s, np.sqrt(profile.x)),
                "admissible velocity curve": (profile.s, np.sqrt(profile.x_mvc)),
                "controllable boundary": (profile.s, np.sqrt(profile.x_ctrl)),
            },
            out / "fig4a_path_velocity.png",
            s_unit=unit,
            title="Fig. 4(a): minimum-time path velocity",
            styles={"admissible velocity curve": {"color": "0.3", "lw": 0.8},
                    "controllable boundary": {"color": "tab:red", "lw": 0.8, "ls": "--"}},
        ),
        plots.plot_torques(samples.t, samples.tau, robot.tau_min, robot.tau_max,
                           out / "fig4bc_torques.png", joint_names=robot.joint_names,
                           title="Fig. 4(b)-(c): nominal torques (1 kHz resampling)"),
    ]
    return written


def run_figures(
    results: Sequence[RunResult], dynamics: PathDynamics, plan: Plan, out_dir: str | Path
) -> list[Path]:
    """Write, per case and gains, the path traces (Figs. 7, 9) and, for the proposed
    controller, its path velocity against the nominal and its torques (Figs. 8, 10)."""
    out = Path(out_dir)
    robot, coords = dynamics.robot, dynamics.coords
    desired = _desired(dynamics)
    written: list[Path] = []
    groups: dict[tuple[str, float], list[RunResult]] = {}
    for result in results:
        key = (result.spec.case, float(np.max(np.asarray(result.spec.gains.kp))))
        groups.setdefault(key, []).append(result)
    profile = plan.profile
    for (case, kp), group in groups.items():
        tag = f"{case}_kp{kp:g}"
        traces = {r.spec.controller.value: _trace(dynamics, r.rollout.q) for r in group}
        written.append(plots.plot_path(desired, out / f"{tag}_path.png", traces=traces,
                                       unit_scale=1000.0, unit="mm",
                                       title=f"{case}, Kp = {kp:g}: tool path"))
        for result in group:
            if result.spec.controller.value != "proposed":
                continue
            p = path_coordinates(result.rollout, robot, coords, dynamics.space)
            sd = np.gradient(p[:, -1], result.rollout.t)
            written.append(plots.plot_path_velocity(
                {"nominal sd_n(s)": (profile.s, np.sqrt(profile.x)),
                 "proposed (tracked)": (p[:, -1], sd)},
                out / f"{tag}_path_velocity.png", s_unit=coords.s_unit,
                title=f"{case}, Kp = {kp:g}: path velocity"))
            end = -1 if result.rollout.finished else None  # the FINISHED sample holds no torque
            written.append(plots.plot_torques(
                result.rollout.t[:end], result.rollout.tau[:end], robot.tau_min, robot.tau_max,
                out / f"{tag}_torques.png", joint_names=robot.joint_names,
                title=f"{case}, Kp = {kp:g}: proposed method, applied torques"))
    return written
