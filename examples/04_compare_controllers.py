"""Three controllers on one case: the paper's path tracking, computed torque, time scaling.

The paper's friction case on planar2 (a minimum-time plan, so the torques sit
at their limits, and friction the controllers do not model):

- ``proposed``: the paper's controller; it slows down along the path when the
  torques run out, and stays on the path;
- ``conventional``: computed torque on the nominal time trajectory with
  clipped torques; it keeps the schedule and leaves the path;
- ``time_scaling``: joint-space PD with on-line time scaling (Dahl and Nielsen).

It prints one line per controller and, with ``--save DIR``, writes
``DIR/compare_controllers.png``: the tool paths beside the circle, and the
path error and the path parameter over time.

    python examples/04_compare_controllers.py --headless --save out/
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pathtrack import runs
from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import load_experiment
from pathtrack.metrics import path_coordinates, path_errors
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings

CONTROLLERS = (runs.ControllerKind.PROPOSED, runs.ControllerKind.CONVENTIONAL,
               runs.ControllerKind.TIME_SCALING)


def plot(results: Sequence[runs.RunResult], dynamics: PathDynamics, path: Path) -> Path:
    """Write the comparison figure (matplotlib's object API, no window)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    robot, coords = dynamics.robot, dynamics.coords
    fig = Figure(figsize=(11.0, 3.8))
    FigureCanvasAgg(fig)
    ax_path, ax_error, ax_s = fig.subplots(1, 3)
    s = np.linspace(*coords.s_range, 400)
    desired = np.array([coords.path_point(si) for si in s]) * 1e3
    ax_path.plot(desired[:, 0], desired[:, 1], color="0.75", lw=4, label="desired")
    for result in results:
        rollout, name = result.rollout, result.spec.controller.value
        tool = np.array([robot.operational_point(q, coords.space) for q in rollout.q]) * 1e3
        ax_path.plot(tool[:, 0], tool[:, 1], lw=1.2, label=name)
        error_mm = path_errors(rollout, robot, coords)[0] * 1e3
        ax_error.plot(rollout.t, error_mm, lw=1.2, label=name)
        ax_s.plot(rollout.t, path_coordinates(rollout, robot, coords)[:, -1], lw=1.2, label=name)
    ax_path.set(xlabel="x [mm]", ylabel="y [mm]", title="tool path", aspect="equal")
    ax_error.set(xlabel="t [s]", ylabel="path error [mm]", title="distance from the path",
                 yscale="log", ylim=(1e-3, None))
    ax_s.set(xlabel="t [s]", ylabel=f"s [{coords.s_unit}]", title="progress along the path")
    for ax in (ax_path, ax_error, ax_s):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """Run the three controllers, print, plot; return the exit status."""
    parser = argparse.ArgumentParser(description="Compare the controllers on the paper's case.")
    parser.add_argument("--headless", action="store_true", help="do not open the viewer")
    parser.add_argument("--save", type=Path, help="write the figure and the runs here")
    args = parser.parse_args(argv)

    experiment = load_experiment("paper")
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=1000)).plan(experiment.q_start)
    specs = [s for s in runs.paper_runs(controllers=CONTROLLERS, gains=(runs.DEFAULT_GAINS,))
             if s.case == "friction"]
    metadata = {"experiment": experiment.name, "experiment_file": str(experiment.source)}
    results = [runs.run(spec, dynamics, plan, metadata=metadata) for spec in specs]

    print(f"plan: {plan.duration:.4f} s; friction case, Kp = {runs.DEFAULT_GAINS.kp:g}")
    print(f"{'controller':<13} {'max error mm':>12} {'rms mm':>8} {'time s':>7} {'sat %':>6}")
    for result in results:
        s = result.summary
        print(f"{result.spec.controller.value:<13} {s.max_path_error_mm:>12.4f} "
              f"{s.rms_path_error_mm:>8.4f} {s.completion_time_s:>7.4f} "
              f"{100 * s.saturated_fraction:>6.1f}")
    if args.save:
        print(f"wrote {plot(results, dynamics, args.save / 'compare_controllers.png')}")
        for result in results:
            path = args.save / f"friction_{result.spec.controller.value}.npz"
            result.rollout.save(path)
        print(f"wrote {len(results)} runs to {args.save}")
    if not args.headless:
        from pathtrack.viewer import Viewer

        with Viewer(experiment.robot, open=False) as viewer:
            viewer.open(wait=True)
            for result in results:
                print(f"playing {result.spec.controller.value}")
                viewer.play(result.rollout, coords=experiment.coords, nominal=plan, speed=0.5)
                print(f"serving {viewer.url} until Ctrl-C")
                with contextlib.suppress(KeyboardInterrupt):  # the page stays open till then
                    viewer.hold()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
