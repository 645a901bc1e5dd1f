"""The arm a user really has: planar2 on the paper's circle, the plant unknown to the controller.

The plan uses 100 % of the model's torque limits; the plant differs from the
controller's model by scaled masses, a payload at the tool, or seeded per-link
random errors (mass, centre of mass, inertia, +-30 %), each with and without the
paper's friction. For every run it reports the largest path error, whether the
run arrived (``lambda = 1`` at rest on the path), its time, and the time ratio
``completion / max(plan duration, the plant's own minimum time)``, where the
plant's minimum time is a plan on its true model, friction included
(:func:`pathtrack.runs.plant_minimum_time`).

Rows: the proposed controller (online model correction on, the default), the
paper's controller without correction, and the conventional computed-torque
controller. Then the robust plan (``[planner.uncertainty] mass_scale = [0.8, 1.3]``)
on models inside that set.

Run: ``python benchmarks/bench_model_error.py [--seeds 50] [--json OUT]`` (about
2 minutes for 50 seeds).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from pathtrack import runs
from pathtrack.control.estimation import CorrectionSettings
from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import load_experiment
from pathtrack.planning.parametric import ParametricTorqueRows
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings
from pathtrack.planning.uncertainty import UncertaintySet
from pathtrack.sim import PAPER_FRICTION_PLANAR2, Disturbances

FIXED = {
    "exact model": {},
    "masses x 0.8": {"mass_scale": 0.8},
    "masses x 1.02": {"mass_scale": 1.02},
    "masses x 1.05": {"mass_scale": 1.05},
    "masses x 1.2": {"mass_scale": 1.2},
    "masses x 1.3": {"mass_scale": 1.3},
    "payload 0.05 kg": {"payload": 0.05},
    "payload 0.1 kg": {"payload": 0.1},
    "payload 0.2 kg": {"payload": 0.2},
    "payload 0.3 kg": {"payload": 0.3},
}
CONTROLLERS = {
    "proposed": (runs.ControllerKind.PROPOSED, CorrectionSettings()),
    "paper (no correction)": (runs.ControllerKind.PROPOSED, CorrectionSettings(enabled=False)),
    "conventional": (runs.ControllerKind.CONVENTIONAL, CorrectionSettings()),
}


def _row(label, controller, friction, result, plan, t_min):
    summary = result.summary
    reference = max(plan.duration, t_min)
    return {
        "plant": label, "controller": controller, "friction": friction,
        "max_path_error_mm": summary.max_path_error_mm,
        "final_path_error_mm": summary.final_path_error_mm,
        "end_reason": summary.end_reason,
        "completion_time_s": summary.completion_time_s,
        "plant_minimum_time_s": t_min,
        "time_ratio": summary.completion_time_s / reference,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=50, help="random per-link error draws")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    experiment = load_experiment("paper")
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics).plan(experiment.q_start)
    rows = ParametricTorqueRows(dynamics.robot, plan.joint_path)
    friction = Disturbances(friction=PAPER_FRICTION_PLANAR2)
    plants = [(label, kw) for label, kw in FIXED.items()]
    plants += [(f"link errors seed {seed}", {"link_errors": runs.LinkErrors(seed=seed)})
               for seed in range(args.seeds)]
    out = []
    start = time.perf_counter()
    for label, kw in plants:
        for with_friction in (False, True):
            settings = runs.PlantSettings(**kw, **({"disturbances": friction}
                                                   if with_friction else {}))
            t_min = runs.plant_minimum_time(settings, dynamics, plan, rows=rows)
            controllers = CONTROLLERS if label in FIXED else {"proposed": CONTROLLERS["proposed"]}
            for name, (kind, correction) in controllers.items():
                spec = runs.RunSpec(case=label, controller=kind, plant=settings,
                                    correction=correction)
                out.append(_row(label, name, with_friction, runs.run(spec, dynamics, plan),
                                plan, t_min))
    elapsed = time.perf_counter() - start
    print(f"plan {plan.duration:.4f} s; {len(out)} runs in {elapsed:.0f} s\n")
    print(f"{'plant':<18} {'friction':<8} {'proposed mm':>11} {'time ratio':>10} "
          f"{'paper mm':>9} {'conventional mm':>15}")
    for label in FIXED:
        for with_friction in (False, True):
            cells = {r["controller"]: r for r in out
                     if r["plant"] == label and r["friction"] == with_friction}
            p = cells["proposed"]
            print(f"{label:<18} {'yes' if with_friction else 'no':<8} "
                  f"{p['max_path_error_mm']:>11.3f} {p['time_ratio']:>10.3f} "
                  f"{cells['paper (no correction)']['max_path_error_mm']:>9.3f} "
                  f"{cells['conventional']['max_path_error_mm']:>15.1f}"
                  + ("" if p["end_reason"] == "arrived" else f"  ({p['end_reason']})"))
    for with_friction in (False, True):
        random_rows = [r for r in out if r["plant"].startswith("link errors")
                       and r["friction"] == with_friction]
        if not random_rows:
            continue
        errors = np.array([r["max_path_error_mm"] for r in random_rows])
        ratios = np.array([r["time_ratio"] for r in random_rows])
        arrived = sum(r["end_reason"] == "arrived" for r in random_rows)
        print(f"\nrandom link errors (+-30 %), {len(random_rows)} seeds, friction "
              f"{'yes' if with_friction else 'no'}: max path error p50 {np.median(errors):.3f}, "
              f"p95 {np.percentile(errors, 95):.3f}, max {errors.max():.3f} mm; arrived "
              f"{arrived}/{len(random_rows)}; time ratio max {np.nanmax(ratios):.3f}")
    # the robust plan over masses x [0.8, 1.3], tracked on models inside the set
    robust_plan = MinTimePlanner(dynamics, PlannerSettings(
        uncertainty=UncertaintySet(mass_scale=(0.8, 1.3)))).plan(experiment.q_start)
    robust = []
    for scale in (0.8, 0.9, 1.0, 1.1, 1.2, 1.3):
        for with_friction, enabled in ((False, True), (True, True), (False, False)):
            settings = runs.PlantSettings(mass_scale=scale,
                                          **({"disturbances": friction} if with_friction else {}))
            spec = runs.RunSpec(case="robust", plant=settings,
                                correction=CorrectionSettings(enabled=enabled))
            summary = runs.run(spec, dynamics, robust_plan).summary
            robust.append({"mass_scale": scale, "friction": with_friction, "correction": enabled,
                           "max_path_error_mm": summary.max_path_error_mm,
                           "completion_time_s": summary.completion_time_s,
                           "end_reason": summary.end_reason})
    worst = max(r["max_path_error_mm"] for r in robust if r["correction"])
    worst_paper = max(r["max_path_error_mm"] for r in robust if not r["correction"])
    print(f"\nrobust plan, masses x [0.8, 1.3]: {robust_plan.duration:.4f} s against "
          f"{plan.duration:.4f} s (+{100 * (robust_plan.duration / plan.duration - 1):.1f} %); "
          f"worst path error over masses x 0.8..1.3, with and without friction: {worst:.3f} mm "
          f"(without correction, no friction: {worst_paper:.3f} mm)")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump({"plan_duration_s": plan.duration, "runs": out,
                       "robust_plan_duration_s": robust_plan.duration, "robust": robust},
                      handle, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
