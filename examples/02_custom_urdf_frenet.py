"""Your own arm and your own curve: a URDF written here, a Frenet path through waypoints.

The script writes a two-link arm (links 0.35 m and 0.25 m, torque limits
3 and 1.5 N m) as a URDF, loads it with ``load_robot(path)``, plans the
minimum-time motion along a smooth curve through five waypoints
(``FrenetCurve``: ``s`` is arc length, ``x`` the signed distance from the
curve) and tracks it with the proposed controller.

With ``--save DIR`` the URDF, a matching experiment file and the run go into
DIR, so ``pathtrack play DIR/custom_arm_run.npz`` can rebuild everything.

    python examples/02_custom_urdf_frenet.py --headless --save out/
"""

from __future__ import annotations

import argparse
import contextlib
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pathtrack import load_robot, runs
from pathtrack.dynamics import PathDynamics
from pathtrack.paths import FrenetCurve
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings

WAYPOINTS = [[0.50, -0.10], [0.52, 0.06], [0.42, 0.17], [0.28, 0.20], [0.20, 0.10]]  # [m]
Q_SEED = [-0.8, 1.4]  # IK seed at the first waypoint: elbow up [rad]


def link(name: str, length: float, mass: float, rgba: str) -> str:
    """Return the URDF of a thin-rod link along x with its centre of mass at mid-length."""
    inertia = mass * length**2 / 12
    return f"""
  <link name="{name}">
    <inertial>
      <origin xyz="{length / 2} 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/>
    </inertial>
    <visual>
      <origin xyz="{length / 2} 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.015" length="{length}"/></geometry>
      <material name="{name}_color"><color rgba="{rgba}"/></material>
    </visual>
    <visual>
      <geometry><cylinder radius="0.025" length="0.035"/></geometry>
      <material name="joint_grey"><color rgba="0.3 0.3 0.3 1"/></material>
    </visual>
  </link>"""


def joint(name: str, parent: str, child: str, x: float, effort: float) -> str:
    """Return the URDF of a revolute joint about z at ``x`` along the parent link."""
    return f"""
  <joint name="{name}" type="revolute">
    <parent link="{parent}"/><child link="{child}"/>
    <origin xyz="{x} 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.3" upper="6.3" effort="{effort}" velocity="50"/>
  </joint>"""


def write_urdf(path: Path) -> Path:
    """Write the two-link arm (horizontal, so gravity loads no joint) to ``path``."""
    path.write_text(f"""<?xml version="1.0"?>
<robot name="custom_arm">
  <link name="base"/>{joint("shoulder", "base", "upper", 0.0, 3.0)}
  {link("upper", 0.35, 1.2, "0.15 0.55 0.35 1")}{joint("elbow", "upper", "fore", 0.35, 1.5)}
  {link("fore", 0.25, 0.6, "0.85 0.35 0.60 1")}
  <joint name="tool_joint" type="fixed">
    <parent link="fore"/><child link="tool"/><origin xyz="0.25 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
""")
    return path


def write_experiment(path: Path, urdf: Path) -> Path:
    """Write an experiment file for the same arm and curve (for ``pathtrack play``)."""
    points = ", ".join(f"[{x}, {y}]" for x, y in WAYPOINTS)
    path.write_text(f"""name = "custom_arm"

[robot]
urdf = "{urdf.resolve()}"
tool_frame = "tool"

[path]
type = "frenet"
waypoints = [{points}]

[start]
q = {Q_SEED}
""")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """Write the arm, plan, track, print; return the exit status."""
    parser = argparse.ArgumentParser(description="A custom URDF arm on a Frenet curve.")
    parser.add_argument("--headless", action="store_true", help="do not open the viewer")
    parser.add_argument("--save", type=Path, help="write the URDF, experiment and run here")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp:
        folder = args.save or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        robot = load_robot(write_urdf(folder / "custom_arm.urdf"), tool_frame="tool")
        print(f"loaded {robot.name}: joints {robot.joint_names}, |tau| <= {robot.tau_max} N m")

        curve = FrenetCurve(WAYPOINTS)
        print(f"curve through {len(WAYPOINTS)} waypoints, length {curve.length:.4f} m")
        dynamics = PathDynamics(robot, curve)
        plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=600)).plan(
            np.array(Q_SEED))
        print(f"minimum time along the curve: {plan.duration:.4f} s")

        metadata = {}
        if args.save:
            experiment = write_experiment(folder / "custom_arm.toml", folder / "custom_arm.urdf")
            metadata = {"experiment": "custom_arm", "experiment_file": str(experiment.resolve())}
        result = runs.run(runs.RunSpec(case="custom_curve"), dynamics, plan, metadata=metadata)
        summary = result.summary
        print(f"max path error: {summary.max_path_error_mm:.4f} mm")
        print(f"completion time: {summary.completion_time_s:.4f} s "
              f"(finished: {summary.finished})")
        print(f"peak |tau| / limit: {summary.peak_torque_ratio:.4f}")
        if args.save:
            path = folder / "custom_arm_run.npz"
            result.rollout.save(path)
            print(f"wrote {path}")
        if not args.headless:
            from pathtrack.viewer import Viewer

            with Viewer(robot, open=False) as viewer:
                viewer.open(wait=True)
                viewer.play(result.rollout, coords=curve, nominal=plan, speed=0.5)
                print(f"serving {viewer.url} until Ctrl-C")
                with contextlib.suppress(KeyboardInterrupt):  # the page stays open till then
                    viewer.hold()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
