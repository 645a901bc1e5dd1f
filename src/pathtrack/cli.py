"""The ``pathtrack`` command: a thin argparse layer over the library."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from pathtrack.exceptions import PathtrackError


def _cmd_info(args: argparse.Namespace) -> int:
    from pathtrack.robot import load_robot, robot_names

    if args.robot is None:
        print("robots: " + ", ".join(robot_names()))
        return 0
    robot = load_robot(args.robot, tool_frame=args.tool_frame)
    print(robot.summary())
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``pathtrack`` command."""
    parser = argparse.ArgumentParser(
        prog="pathtrack",
        description="Minimum-time planning and torque-saturation-aware path tracking.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="load a robot (name or URDF path) and print its summary")
    info.add_argument("robot", nargs="?", help="robot name or URDF path; none lists the names")
    info.add_argument("--tool-frame", default=None, help="tool frame (default: the robot's)")
    info.set_defaults(func=_cmd_info)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``pathtrack`` command; return its exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except PathtrackError as exc:
        print(f"pathtrack: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
