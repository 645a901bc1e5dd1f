"""A UR5 draws a horizontal circle while it holds its tool orientation.

Pose path coordinates: a 3-D circle in cylindrical coordinates
(``CylindricalCircle``: ``s`` is the polar angle, ``x`` the radius and height
errors) plus the orientation error from a constant desired rotation
(``ConstantOrientation``). The circle starts at the tool's position in the
start configuration and keeps the orientation it has there. The torque
limits are 30 % of the URDF's, so the plan saturates the shoulder joints; the
simulated arm has friction and 20 % more mass than the controller's model.

    python examples/03_ur5_circle.py --headless --save out/
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pathtrack import load_robot, runs
from pathtrack.dynamics import PathDynamics
from pathtrack.paths import ConstantOrientation, CylindricalCircle, PoseCoordinates
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings
from pathtrack.sim import Disturbances, JointFriction

Q_START = np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0])  # tool pointing down [rad]
RADIUS = 0.1  # [m]


def main(argv: Sequence[str] | None = None) -> int:
    """Plan and track the UR5 circle; return the exit status."""
    parser = argparse.ArgumentParser(description="UR5 on a 3-D circle, constant orientation.")
    parser.add_argument("--headless", action="store_true", help="do not open the viewer")
    parser.add_argument("--save", type=Path, help="write the run (NPZ) into this folder")
    args = parser.parse_args(argv)

    robot = load_robot("ur5", torque_limits=[45.0, 45.0, 45.0, 8.4, 8.4, 8.4])
    tool = robot.tool_placement(Q_START)
    # s = 0 is at angle 0 of the circle frame (world-aligned here): centre on -x of the tool.
    center = tool.translation - np.array([RADIUS, 0.0, 0.0])
    coords = PoseCoordinates(CylindricalCircle(center, RADIUS),
                             ConstantOrientation(tool.rotation))
    dynamics = PathDynamics(robot, coords)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=500)).plan(Q_START)
    print(f"circle centre {np.round(center, 4).tolist()} m, radius {RADIUS} m; "
          f"minimum time {plan.duration:.4f} s")

    friction = JointFriction(coulomb=np.array([1.0, 1.0, 0.5, 0.1, 0.1, 0.1]),
                             viscous=np.array([2.0, 2.0, 1.0, 0.2, 0.2, 0.2]))
    spec = runs.RunSpec(
        case="ur5_circle",
        plant=runs.PlantSettings(disturbances=Disturbances(friction=friction), mass_scale=1.2),
    )
    # The shipped experiment "ur5" is this circle: `pathtrack play` rebuilds it from the name.
    result = runs.run(spec, dynamics, plan, metadata={"experiment": "ur5"})
    summary = result.summary
    print(f"max path error: {summary.max_path_error_mm:.4f} mm")
    print(f"max orientation error: {summary.max_orientation_error_deg:.4f} deg")
    print(f"completion time: {summary.completion_time_s:.4f} s (finished: {summary.finished})")
    if args.save:
        args.save.mkdir(parents=True, exist_ok=True)
        path = args.save / "ur5_circle.npz"
        result.rollout.save(path)
        print(f"wrote {path}")
    if not args.headless:
        from pathtrack.viewer import Viewer

        with Viewer(robot, open=False) as viewer:
            viewer.open(wait=True)
            viewer.play(result.rollout, coords=coords, nominal=plan, speed=0.5)
            print(f"serving {viewer.url} until Ctrl-C")
            with contextlib.suppress(KeyboardInterrupt):  # the page stays open till then
                viewer.hold()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
