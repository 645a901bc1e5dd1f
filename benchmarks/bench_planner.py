"""pathtrack's minimum-time planner against toppra, side by side (issue 3's table).

Cases: the paper's circle on planar2, a curve through waypoints on planar3
(heading held), a 3-D circle with constant tool orientation on ur5 (limits at
30 %). For each N in 100, 200, 500, 1000, 2000:

- both get the same joint path: pathtrack's inverse kinematics along the path
  (N+1 nodes, not timed); toppra gets it as a ``SplineInterpolator`` through
  an IK on a fine grid (4001 nodes);
- toppra: ``JointTorqueConstraint`` with Pinocchio's rnea as inverse dynamics,
  interpolation discretisation, ``ParametrizeConstAccel``, a non-binding joint
  velocity limit (its seidel LP needs one, see STACK.md), same gridpoints;
- pathtrack, two timings: the whole plan, :meth:`MinTimePlanner.plan` (the
  inverse kinematics along the path, the torque rows, the solve and the
  interior-margin pass: what a user waits for, the ``runtime_s`` of ``pathtrack
  plan --json``), and its core alone, :meth:`MinTimePlanner.plan_joint_path` on
  the joint path;
- runtime: the median of ``--repeats`` runs of each, run in turn (so a slow
  spell of the machine spoils one repeat of each), and the ratios to toppra;
- peak torque ratio: max |tau_k| / limit_k of each output resampled at 1 kHz,
  with exact inverse dynamics at the resampled states.

Run: ``python benchmarks/bench_planner.py [--json OUT] [--repeats K] [--sizes ...]``.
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

from pathtrack.dynamics import IKSettings, PathDynamics, compute_joint_path
from pathtrack.experiment import load_experiment
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings, resample_torques

logging.getLogger("toppra").setLevel(logging.ERROR)
CASES = ("paper", "planar3", "ur5")


def _toppra(robot, spline, s_end, n, sd_max):
    model, data = robot.model, robot.data

    def inv_dyn(q, qd, qdd):
        return pin.rnea(model, data, q, qd, qdd)

    torque = tc.JointTorqueConstraint(
        inv_dyn, np.vstack([robot.tau_min, robot.tau_max]).T, np.zeros(robot.nv),
        discretization_scheme=tc.DiscretizationType.Interpolation)
    vmax = np.full(robot.nv, sd_max)
    velocity = tc.JointVelocityConstraint(np.vstack([-vmax, vmax]).T)
    instance = algo.TOPPRA([torque, velocity], spline, gridpoints=np.linspace(0, s_end, n + 1),
                           parametrizer="ParametrizeConstAccel")
    return instance.compute_trajectory(0.0, 0.0)


def _toppra_peak(robot, traj, rate=1000.0):
    t = np.arange(0.0, traj.duration, 1.0 / rate)
    q, qd, qdd = traj(t), traj(t, 1), traj(t, 2)
    worst = 0.0
    for k in range(t.size):
        tau = pin.rnea(robot.model, robot.data, q[k], qd[k], qdd[k])
        limit = np.where(tau >= 0, robot.tau_max, -robot.tau_min)
        worst = max(worst, float(np.max(np.abs(tau) / limit)))
    return worst


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", default=None)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 200, 500, 1000, 2000])
    args = parser.parse_args(argv)
    rows = []
    for name in CASES:
        experiment = load_experiment(name)
        robot, coords = experiment.robot, experiment.coords
        dynamics = PathDynamics(robot, coords)
        s0, sf = coords.s_range
        # toppra's reference: every node of the fine grid solved (no interpolation)
        fine = compute_joint_path(dynamics, np.linspace(s0, sf, 4001), experiment.q_start,
                                  IKSettings(interpolation_tolerance=0.0))
        spline = toppra.SplineInterpolator(fine.s - s0, fine.q)
        for n in args.sizes:
            planner = MinTimePlanner(dynamics, PlannerSettings(grid_points=n))
            joint_path = compute_joint_path(dynamics, planner.grid(), experiment.q_start)
            whole, ours, theirs = [], [], []
            plan = planner.plan_joint_path(joint_path)
            # A joint velocity limit 3x above the plan's fastest joint: never binding, but
            # it keeps toppra's LP bounded (an unbounded or a far too large one fails).
            v_plan = np.abs(joint_path.dq) * np.sqrt(plan.profile.x)[:, None]
            sd_max = 3.0 * float(np.max(v_plan))
            traj = None
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                planned = planner.plan(experiment.q_start)
                t1 = time.perf_counter()
                plan = planner.plan_joint_path(joint_path)
                t2 = time.perf_counter()
                traj = _toppra(robot, spline, sf - s0, n, sd_max)
                t3 = time.perf_counter()
                whole.append(t1 - t0)
                ours.append(t2 - t1)
                theirs.append(t3 - t2)
            if abs(planned.duration / plan.duration - 1) > 1e-6:
                raise AssertionError(f"{name} N={n}: the whole plan's duration "
                                     f"{planned.duration} is not the core's {plan.duration}")
            ours_peak = resample_torques(plan, dynamics).peak_ratio
            theirs_peak = _toppra_peak(robot, traj)
            row = {
                "case": name, "N": n,
                "duration_pathtrack_s": plan.duration, "duration_toppra_s": traj.duration,
                "duration_whole_plan_s": planned.duration,
                "solved_nodes": int(np.sum(planned.joint_path.solved)),
                "runtime_whole_plan_ms": 1e3 * float(np.median(whole)),
                "runtime_pathtrack_ms": 1e3 * float(np.median(ours)),
                "runtime_toppra_ms": 1e3 * float(np.median(theirs)),
                "peak_torque_ratio_pathtrack": ours_peak,
                "peak_torque_ratio_toppra": theirs_peak,
            }
            row["runtime_ratio"] = row["runtime_pathtrack_ms"] / row["runtime_toppra_ms"]
            row["whole_plan_ratio"] = row["runtime_whole_plan_ms"] / row["runtime_toppra_ms"]
            row["duration_diff_pct"] = 100 * (plan.duration / traj.duration - 1)
            rows.append(row)
            print(f"{name:<8} N={n:<5} T {plan.duration:.4f} / {traj.duration:.4f} s "
                  f"({row['duration_diff_pct']:+.3f} %)  core {row['runtime_pathtrack_ms']:7.2f}"
                  f" / {row['runtime_toppra_ms']:7.2f} ms ({row['runtime_ratio']:.2f}), whole plan "
                  f"{row['runtime_whole_plan_ms']:7.2f} ms ({row['whole_plan_ratio']:.2f})  "
                  f"peak {ours_peak:.6f} / {theirs_peak:.6f}", flush=True)
    print("\ncase     N      T pathtrack  T toppra   diff %   ms pathtrack  ms toppra  ratio"
          "  ms whole plan  ratio  peak pathtrack  peak toppra")
    for r in rows:
        print(f"{r['case']:<8} {r['N']:<6} {r['duration_pathtrack_s']:>11.4f} "
              f"{r['duration_toppra_s']:>9.4f} {r['duration_diff_pct']:>8.3f} "
              f"{r['runtime_pathtrack_ms']:>13.2f} {r['runtime_toppra_ms']:>10.2f} "
              f"{r['runtime_ratio']:>6.2f} {r['runtime_whole_plan_ms']:>13.2f} "
              f"{r['whole_plan_ratio']:>6.2f} {r['peak_torque_ratio_pathtrack']:>15.6f} "
              f"{r['peak_torque_ratio_toppra']:>12.6f}")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(rows, handle, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
