"""Cost of one controller step, and the simulator's real-time factor (issue 4's figures).

For planar2 (the paper's case), planar3 and ur5 (the shipped experiments), a
closed-loop run of the proposed controller is recorded; its states are then
replayed through a fresh controller, once per installed QP solver, timing

- ``dynamics``: :meth:`PathDynamics.state` (eqs 7-19) alone,
- ``qp``: the projection QP (only on the steps that need it),
- ``step``: the whole :meth:`PathTrackingController.compute`,
- ``rest = step - dynamics`` (medians; the median step needs no QP),
- ``proj``: the whole step on the steps that project (median and p99); the cases
  ``paper_offset`` and ``ur5_offset`` start 15 mm off the path, so that some do.

The controller is timed alone in one pass over the recorded states, the path
dynamics alone in a second pass over the same states.

Timings on a shared machine move with its other tenants, by tens of per cent
from one second to the next. The repeats run round-robin over all rows, so a
slow spell spoils one repeat of each row rather than every repeat of one.
Every row gives the median over all repeats and, as ``best``, the median of
the fastest repeat (``timeit``'s rule: the fastest run is the least disturbed one).

It also times the plant alone (``Plant.advance`` per control period) and a
whole closed-loop run (real-time factor = simulated time / wall time).

Run: ``python benchmarks/bench_controller.py [--json OUT] [--repeats K] [--cases ...]
[--solvers ...]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time

import numpy as np
import qpsolvers

from pathtrack import runs
from pathtrack.control.base import ControlStatus, PlantState
from pathtrack.control.path_tracking import PathTrackingController
from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import load_experiment
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings

CASES = ("paper", "planar3", "ur5", "panda", "ur5_position", "paper_offset", "ur5_offset")
SOLVERS = [s for s in ("daqp", "quadprog", "osqp", "clarabel", "proxqp")
           if s in qpsolvers.available_solvers]


def _setup(name: str):
    base = name.removesuffix(_OFFSET)
    experiment = load_experiment(base)
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=1000)).plan(experiment.q_start)
    if base == "paper":
        spec = runs.paper_runs(controllers=(runs.ControllerKind.PROPOSED,))[0]  # friction
    else:
        spec = runs.specs_from_tables(experiment.tables, experiment.robot.nv,
                                      robot=experiment.robot)[0]
    if name.endswith(_OFFSET):  # start 15 mm off the path: the steps that project
        offset = np.zeros(experiment.coords.dim - 1)
        offset[0] = 0.015
        spec = dataclasses.replace(spec, initial=dataclasses.replace(
            spec.initial, x_offset=tuple(offset.tolist())))
    return experiment, dynamics, plan, spec


#: A case named ``NAME_offset`` starts 15 mm off the path (the first normal coordinate):
#: the proposed controller then projects on its first steps.
_OFFSET = "_offset"


def _percentiles(values: list[float]) -> tuple[float, float]:
    if not values:
        return float("nan"), float("nan")
    array = np.asarray(values) * 1e6
    return float(np.median(array)), float(np.percentile(array, 99))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", default=None)
    parser.add_argument("--repeats", type=int, default=5, help="replays per solver")
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    parser.add_argument("--solvers", nargs="+", default=SOLVERS, choices=SOLVERS)
    parser.add_argument("--correction", choices=("on", "off", "both"), default="both",
                        help="online model correction of the replayed controller")
    args = parser.parse_args(argv)
    rows, sims, cases = [], [], []
    for name in args.cases:
        experiment, dynamics, plan, spec = _setup(name)
        start = time.perf_counter()
        result = runs.run(spec, dynamics, plan)
        wall = time.perf_counter() - start
        rollout = result.rollout
        simulated = float(rollout.t[-1] - rollout.t[0])
        plant = runs.make_plant(spec.plant, dynamics)
        advance = []
        for k in range(0, len(rollout.t) - 1):
            t0 = time.perf_counter()
            plant.advance(rollout.q[k], rollout.v[k], rollout.tau[k], spec.dt)
            advance.append(time.perf_counter() - t0)
        sims.append({"case": name, "steps": len(rollout.t), "simulated_s": simulated,
                     "wall_s": wall, "real_time_factor": simulated / wall,
                     "plant_advance_median_us": _percentiles(advance)[0]})
        states = [PlantState(t=float(rollout.t[k]), q=rollout.q[k], v=rollout.v[k])
                  for k in range(len(rollout.t))]
        cases.append((name, experiment, dynamics, plan, spec, states))
    # Repeats outermost, round-robin over cases and solvers: a slow spell of the
    # machine (seconds long) then spoils one repeat of each row, not all of one row's.
    rows_of = [(solver, correction) for solver in args.solvers
               for correction in {"on": (True,), "off": (False,),
                                  "both": (True, False)}[args.correction]]
    timings = {(case[0], solver, correction): {"dyn": [], "step": [], "qp": [],
                                               "projected_step": [], "best": math.inf,
                                               "projected": 0}
               for case in cases for solver, correction in rows_of}
    for _ in range(args.repeats):
        for name, _experiment, dynamics, plan, spec, states in cases:
            for solver, correction in rows_of:
                timing = timings[name, solver, correction]
                # Pass 1: the controller alone, exactly as in the closed loop.
                controller = PathTrackingController(
                    dynamics, plan.profile, spec.gains, dt=spec.dt, solver=solver,
                    joint_path=plan.joint_path,
                    correction=dataclasses.replace(spec.correction, enabled=correction))
                controller.reset(states[0])
                hints, repeat_t = [], []
                for state in states:
                    t0 = time.perf_counter()
                    out = controller.compute(state)
                    t1 = time.perf_counter()
                    if out.status is ControlStatus.FINISHED:
                        break
                    hints.append(controller._s_hint)
                    repeat_t.append(t1 - t0)
                    if out.status in (ControlStatus.PROJECTED, ControlStatus.FALLBACK):
                        timing["projected"] += 1
                        timing["qp"].append(float(out.diagnostics.get("qp_time", 0.0)))
                        timing["projected_step"].append(t1 - t0)
                timing["step"] += repeat_t
                timing["best"] = min(timing["best"], _percentiles(repeat_t)[0])
                # Pass 2: its first stage, the path dynamics, on the same states.
                hint = None
                for state, next_hint in zip(states, hints, strict=False):
                    t0 = time.perf_counter()
                    dynamics.state(state.q, state.v, hint)
                    timing["dyn"].append(time.perf_counter() - t0)
                    hint = next_hint
    for name, experiment, *_ in cases:
        for solver, correction in rows_of:
            timing = timings[name, solver, correction]
            row = {"case": name, "robot": experiment.robot.name, "solver": solver,
                   "correction": correction,
                   "step_mean_us": float(np.mean(timing["step"]) * 1e6),
                   "steps": len(timing["step"]), "projected_steps": timing["projected"],
                   "step_best_repeat_median_us": timing["best"]}
            for key, values in (("step", timing["step"]), ("dynamics", timing["dyn"]),
                                ("qp", timing["qp"]),
                                ("projected_step", timing["projected_step"])):
                median, p99 = _percentiles(values)
                row[f"{key}_median_us"], row[f"{key}_p99_us"] = median, p99
            # The QP runs on the projected steps only: the median step has none.
            row["rest_median_us"] = row["step_median_us"] - row["dynamics_median_us"]
            rows.append(row)
    print("controller step (us; medians over all repeats, 'best' = the fastest repeat's "
          "median; qp over the projected steps only)")
    print(f"{'case':<8} {'solver':<9} {'corr':<4} {'steps':>6} {'proj':>5} {'step med':>9} "
          f"{'best':>7} {'mean':>7} {'step p99':>9} {'dyn med':>8} {'qp med':>8} {'qp p99':>8} "
          f"{'rest med':>9} {'proj med':>9} {'proj p99':>9}")
    for r in rows:
        print(f"{r['case']:<8} {r['solver']:<9} {'on' if r['correction'] else 'off':<4} "
              f"{r['steps']:>6} {r['projected_steps']:>5} "
              f"{r['step_median_us']:>9.1f} {r['step_best_repeat_median_us']:>7.1f} "
              f"{r['step_mean_us']:>7.1f} {r['step_p99_us']:>9.1f} "
              f"{r['dynamics_median_us']:>8.1f} {r['qp_median_us']:>8.1f} {r['qp_p99_us']:>8.1f} "
              f"{r['rest_median_us']:>9.1f} {r['projected_step_median_us']:>9.1f} "
              f"{r['projected_step_p99_us']:>9.1f}")
    print("\nsimulator (closed loop with the proposed controller, daqp)")
    print(f"{'case':<8} {'steps':>6} {'sim s':>7} {'wall s':>7} {'RT factor':>10} "
          f"{'plant us/period':>16}")
    for s in sims:
        print(f"{s['case']:<8} {s['steps']:>6} {s['simulated_s']:>7.3f} {s['wall_s']:>7.3f} "
              f"{s['real_time_factor']:>10.1f} {s['plant_advance_median_us']:>16.1f}")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump({"controller": rows, "simulator": sims}, handle, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
