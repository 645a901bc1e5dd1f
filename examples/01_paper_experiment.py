"""The paper's experiment (Arai, Tanie, Tachi 1994, Section V) through the Python API.

Plan the minimum-time motion of the two-link arm once around the circle, track
it with the proposed controller while the arm has joint friction the
controller does not model, print the summary and save the run. Without
``--headless`` the run plays in the browser (meshcat).

    python examples/01_paper_experiment.py --headless --save out/
    pathtrack play out/paper_friction_proposed.npz --nominal     # watch it again
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Sequence
from pathlib import Path

from pathtrack import runs
from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import load_experiment
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings


def main(argv: Sequence[str] | None = None) -> int:
    """Plan, track, print, save; return the exit status."""
    parser = argparse.ArgumentParser(description="The paper's experiment on planar2.")
    parser.add_argument("--headless", action="store_true", help="do not open the viewer")
    parser.add_argument("--save", type=Path, help="write the run (NPZ) into this folder")
    args = parser.parse_args(argv)

    # The robot, the circle and the IK seed come from the shipped experiment file.
    experiment = load_experiment("paper")
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=1000)).plan(experiment.q_start)
    print(f"minimum time once around the circle: {plan.duration:.4f} s")

    # The paper's friction case with the proposed controller and its default gains.
    spec = next(s for s in runs.paper_runs()
                if s.case == "friction" and s.controller is runs.ControllerKind.PROPOSED)
    metadata = {"experiment": experiment.name, "experiment_file": str(experiment.source)}
    result = runs.run(spec, dynamics, plan, metadata=metadata)
    summary = result.summary
    print(f"controller: {spec.controller.value}, Kp = {spec.gains.kp:g}")
    print(f"max path error: {summary.max_path_error_mm:.4f} mm")
    print(f"rms path error: {summary.rms_path_error_mm:.4f} mm")
    print(f"completion time: {summary.completion_time_s:.4f} s "
          f"(plan {plan.duration:.4f} s, finished: {summary.finished})")
    print(f"samples with a joint at its torque limit: {100 * summary.saturated_fraction:.1f} %")

    if args.save:
        args.save.mkdir(parents=True, exist_ok=True)
        path = args.save / "paper_friction_proposed.npz"
        result.rollout.save(path)
        print(f"wrote {path}")
    if not args.headless:
        from pathtrack.viewer import Viewer

        with Viewer(experiment.robot, open=False) as viewer:
            viewer.open(wait=True)
            viewer.play(result.rollout, coords=experiment.coords, nominal=plan, speed=0.5)
            print(f"serving {viewer.url} until Ctrl-C")
            with contextlib.suppress(KeyboardInterrupt):  # the page stays open till then
                viewer.hold()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
