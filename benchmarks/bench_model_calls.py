"""Cost of one call to M, b, J2 and J2dot v from Python, per robot (issue 2's figures).

Run: ``python benchmarks/bench_model_calls.py [--json OUT]``. Prints the median
and the 99th percentile in microseconds over repeated calls at random states.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from pathtrack import OperationalSpace, load_robot
from pathtrack.dynamics import PathDynamics
from pathtrack.paths import PolarCircle

CASES = [("planar2", OperationalSpace.PLANAR), ("ur5", OperationalSpace.POSE),
         ("panda", OperationalSpace.POSE)]


def _time(fn, repeats: int = 2000) -> tuple[float, float]:
    samples = np.empty(repeats)
    for k in range(repeats):
        start = time.perf_counter()
        fn()
        samples[k] = time.perf_counter() - start
    return float(np.median(samples) * 1e6), float(np.percentile(samples, 99) * 1e6)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", default=None, help="write the figures to this JSON file")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    rows = []
    for name, space in CASES:
        robot = load_robot(name)
        q = robot.random_configuration(rng)
        v = rng.normal(size=robot.nv)
        calls = {
            "M (crba)": lambda r=robot, q=q: r.mass_matrix(q),
            "b (nle + Gamma v)": lambda r=robot, q=q, v=v: r.bias(q, v),
            "J2": lambda r=robot, q=q, s=space: r.tool_jacobian(q, s),
            "J2dot v": lambda r=robot, q=q, v=v, s=space: r.tool_drift(q, v, s),
            "y, J2, J2dot v together": (
                lambda r=robot, q=q, v=v, s=space: r.tool_kinematics(q, v, s)
            ),
            "y, J2, J2dot v, M, b in one pass": (
                lambda r=robot, q=q, v=v, s=space: r.tool_dynamics(q, v, s)
            ),
        }
        if name == "planar2":
            dynamics = PathDynamics(robot, PolarCircle([0.4, 0.0], 0.1))
            q2 = np.array([-0.9, 1.9])
            calls["path dynamics state (eqs 7-19)"] = (
                lambda d=dynamics, q=q2, v=v: d.state(q, v, 0.5)
            )
        for call, fn in calls.items():
            fn()
            median, p99 = _time(fn)
            rows.append({"robot": name, "space": space.value, "call": call,
                         "median_us": round(median, 2), "p99_us": round(p99, 2)})
    print(f"{'robot':<8} {'space':<8} {'call':<32} {'median us':>10} {'p99 us':>8}")
    for row in rows:
        print(f"{row['robot']:<8} {row['space']:<8} {row['call']:<32} "
              f"{row['median_us']:>10.2f} {row['p99_us']:>8.2f}")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(rows, handle, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
