"""Time the TOPP core (pathtrack.planning.solve_topp) against toppra on the same arrays.

Both solvers get the same grid and the same constraint arrays
``lower <= a u + b x <= upper`` (computed once with Pinocchio, outside the
timing); toppra runs TOPPRA (seidel LP, interpolation scheme,
ParametrizeConstAccel), fed by a constraint that returns the arrays, plus the
finite non-binding ``x`` bound its LP needs (given to both). Problems:

* ``circle``: the paper's Section III example, planar2, k = 2 torque rows.
* ``ur5``: a random joint spline with gravity, k = 6 torque rows.
* ``panda``: a random joint spline, 7 torque + 7 joint-acceleration rows, k = 14.

Usage::

    python benchmarks/bench_topp_core.py [--repeat 7] [--json out.json]

Times are the best of ``--repeat`` runs of the solve alone (process CPU time).
Not a pytest file.
"""

from __future__ import annotations

import argparse
import json
import logging
import time

import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm as algo
import toppra.constraint as tc
from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

from pathtrack.planning import PathInequalities, solve_topp
from pathtrack.robot import load_robot

logging.getLogger("toppra").setLevel(logging.ERROR)

GRIDS = (100, 200, 500, 1000, 2000)
X_CAP = 1e4  # finite, non-binding bound on x = sd^2 for toppra's LP (given to both)


class ArrayConstraint(tc.LinearConstraint):
    """A toppra constraint that returns precomputed arrays (interpolation scheme)."""

    def __init__(self, ineq: PathInequalities, x_max: float) -> None:
        super().__init__()
        self.ineq, self.x_max, self.identical = ineq, x_max, False
        self.set_discretization_type(tc.DiscretizationType.Interpolation)

    def get_dof(self):
        return -1

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        n, k = self.ineq.coef_u.shape
        eye = np.eye(k)
        F = np.broadcast_to(np.vstack([eye, -eye]), (n, 2 * k, k)).copy()
        g = np.hstack([np.minimum(self.ineq.upper, 1e12), -np.maximum(self.ineq.lower, -1e12)])
        xbound = np.c_[np.zeros(n), np.full(n, self.x_max)]
        # toppra reads (a, b, c, F, g, ubound, xbound); the helper passes args 6, 7 through
        return canlinear_colloc_to_interpolate(
            self.ineq.coef_u, self.ineq.coef_x, np.zeros((n, k)), F, g, None, xbound, gridpoints
        )


def torque_rows(robot, q, dq, ddq) -> PathInequalities:
    """a = M q', b = M q'' + C(q, q') q', c = g via rnea, moved into the torque bounds."""
    model, data = robot.model, robot.data
    zero = np.zeros(model.nv)
    c = np.array([pin.rnea(model, data, qi, zero, zero) for qi in q])
    a = np.array([pin.rnea(model, data, qi, zero, v) for qi, v in zip(q, dq, strict=True)]) - c
    b = np.array([pin.rnea(model, data, qi, v, w) for qi, v, w in zip(q, dq, ddq, strict=True)]) - c
    return PathInequalities.from_affine(a, b, c, robot.tau_min, robot.tau_max, robot.joint_names)


def circle_path() -> tuple[toppra.SplineInterpolator, float]:
    l1 = l2 = 0.3
    ss = np.linspace(0.0, 2 * np.pi, 401)
    x, y = 0.4 + 0.1 * np.cos(ss), 0.1 * np.sin(ss)
    q2 = np.arccos((x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2))
    q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return toppra.SplineInterpolator(ss, np.unwrap(np.c_[q1, q2], axis=0)), 2 * np.pi


def spline_path(nv: int, seed: int) -> tuple[toppra.SplineInterpolator, float]:
    rng = np.random.default_rng(seed)
    ss = np.linspace(0.0, 1.0, 6)
    return toppra.SplineInterpolator(ss, np.cumsum(rng.uniform(-0.6, 0.6, (6, nv)), axis=0)), 1.0


def problem(name: str, N: int):
    """(s, PathInequalities) of a benchmark problem on an N-segment grid."""
    if name == "circle":
        robot, (path, length) = load_robot("planar2"), circle_path()
    else:
        robot = load_robot(name)
        path, length = spline_path(robot.nv, seed=0)
    s = np.linspace(0.0, length, N + 1)
    q, dq, ddq = path(s), path(s, 1), path(s, 2)
    ineq = torque_rows(robot, q, dq, ddq)
    if name == "panda":
        a_max = np.full(robot.nv, 10.0)
        ineq = ineq.stack(PathInequalities.from_affine(dq, ddq, 0.0, -a_max, a_max))
    return s, ineq


def best_time(fn, repeat: int, *args, **kwargs) -> tuple[float, object]:
    """Best process CPU time of ``fn(*args, **kwargs)`` over ``repeat`` runs, and its result."""
    out, best = None, np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn(*args, **kwargs)
        best = min(best, time.process_time() - t0)
    return best, out


def run_toppra(s, ineq):
    inst = algo.TOPPRA(
        [ArrayConstraint(ineq, X_CAP)],
        toppra.SplineInterpolator([s[0], s[-1]], [[0.0], [1.0]]),
        gridpoints=s,
        parametrizer="ParametrizeConstAccel",
    )
    _, sd, _, _ = inst.compute_parameterization(0.0, 0.0, return_data=True)
    return float(np.sum(2 * np.diff(s) / (sd[:-1] + sd[1:])))


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--json", help="also write the rows to this JSON file")
    parser.add_argument("--problems", nargs="+", default=["circle", "ur5", "panda"])
    args = parser.parse_args(argv)
    rows = []
    header = (
        f"{'problem':<8} {'k':>3} {'N':>5} | {'T ours [s]':>11} {'T toppra [s]':>12} "
        f"{'rel diff':>9} | {'ours [ms]':>9} {'toppra [ms]':>11} {'ratio':>6}"
    )
    print(header)
    print("-" * len(header))
    for name in args.problems:
        for N in GRIDS:
            s, ineq = problem(name, N)
            t_ours, prof = best_time(solve_topp, args.repeat, s, ineq, x_max=X_CAP)
            t_ref, dur_ref = best_time(run_toppra, args.repeat, s, ineq)
            row = dict(
                problem=name,
                k=ineq.n_rows,
                N=N,
                duration_ours=prof.duration,
                duration_toppra=dur_ref,
                rel_diff=prof.duration / dur_ref - 1.0,
                ms_ours=1e3 * t_ours,
                ms_toppra=1e3 * t_ref,
                ratio=t_ref / t_ours,
            )
            rows.append(row)
            print(
                f"{name:<8} {row['k']:>3} {N:>5} | {row['duration_ours']:>11.6f} "
                f"{row['duration_toppra']:>12.6f} {row['rel_diff']:>9.1e} | "
                f"{row['ms_ours']:>9.2f} {row['ms_toppra']:>11.2f} {row['ratio']:>5.1f}x"
            )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return rows


if __name__ == "__main__":
    main()
