"""Instructions per controller step, counted by valgrind's callgrind (noise-free figures).

Wall-clock timings on a shared machine move by tens of per cent with the other
tenants; an instruction count does not. For each case a closed-loop run of
the proposed controller is recorded natively, then replayed through a fresh
controller under ``valgrind --tool=callgrind`` twice: one pass over the
states, and two passes (each with a fresh controller). The difference over
the number of steps is the mean cost of one ``PathTrackingController.compute``
(path dynamics, eq 20, the QP on the steps that need it, eq 23, eq 16) once
warm: start-up, imports and first-call set-up (a solver's lazy imports) fall
out. The replays run with one BLAS thread and a fixed hash seed.

Instructions are not seconds (a numpy call's overhead is many cheap
instructions; a cache miss is one), but two versions of the code compare
exactly: run this script on each (``PYTHONPATH=.../src``) and take the ratio.

Run: ``python benchmarks/bench_instructions.py [--cases paper ur5] [--json OUT]``
(about 90 s a case; needs ``valgrind`` on the PATH).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

import numpy as np

CASES = ("paper", "planar3", "ur5")


def _spec(name: str):
    from pathtrack import runs
    from pathtrack.experiment import load_experiment

    if name == "paper":
        return runs.paper_runs(controllers=(runs.ControllerKind.PROPOSED,))[0]  # friction
    experiment = load_experiment(name)
    return runs.specs_from_tables(experiment.tables, experiment.robot.nv,
                                  robot=experiment.robot)[0]


def _record(name: str, folder: str) -> None:
    """Plan and run the case natively; save the profile and the measured states."""
    from pathtrack import runs
    from pathtrack.dynamics import PathDynamics
    from pathtrack.experiment import load_experiment
    from pathtrack.planning.planner import MinTimePlanner, PlannerSettings

    experiment = load_experiment(name)
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=1000)).plan(experiment.q_start)
    rollout = runs.run(_spec(name), dynamics, plan).rollout
    plan.profile.save(os.path.join(folder, f"{name}_profile.npz"))
    path = plan.joint_path
    np.savez(os.path.join(folder, f"{name}_states.npz"), q=rollout.q, v=rollout.v,
             path_s=path.s, path_q=path.q, path_dq=path.dq, path_ddq=path.ddq)


def _replay(name: str, folder: str, passes: int, correction: bool) -> None:
    """Run the recorded states through ``passes`` fresh controllers (under valgrind)."""
    import dataclasses

    from pathtrack.control.base import ControlStatus, PlantState
    from pathtrack.control.path_tracking import PathTrackingController
    from pathtrack.dynamics import PathDynamics
    from pathtrack.dynamics.joint_path import JointPath
    from pathtrack.experiment import load_experiment
    from pathtrack.planning.profile import PathProfile

    experiment = load_experiment(name)
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    profile = PathProfile.load(os.path.join(folder, f"{name}_profile.npz"))
    data = np.load(os.path.join(folder, f"{name}_states.npz"))
    states = [PlantState(t=0.0, q=q, v=v) for q, v in zip(data["q"], data["v"], strict=True)]
    spec = _spec(name)
    joint_path = JointPath(s=data["path_s"], q=data["path_q"], dq=data["path_dq"],
                           ddq=data["path_ddq"])
    settings = dataclasses.replace(spec.correction, enabled=correction)
    done = 0
    for _ in range(passes):
        controller = PathTrackingController(dynamics, profile, spec.gains, dt=spec.dt,
                                            correction=settings, joint_path=joint_path)
        controller.reset(states[0])
        done = 0
        for state in states:
            if controller.compute(state).status is ControlStatus.FINISHED:
                break
            done += 1
    print(f"steps {done}")


def _count(name: str, folder: str, passes: int, correction: bool) -> tuple[int, int]:
    """Return (instructions, steps of a pass) of ``passes`` replays under callgrind."""
    out = os.path.join(folder, f"callgrind.{name}.{passes}.{int(correction)}")
    command = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable,
               __file__, "--replay", name, "--folder", folder, "--passes", str(passes),
               "--correction", "on" if correction else "off"]
    # One BLAS thread: idle OpenBLAS workers spin, and callgrind would count their spinning
    # (which depends on timing); a fixed hash seed keeps dict and set orders alike.
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", PYTHONHASHSEED="0")
    result = subprocess.run(command, capture_output=True, text=True, check=True, env=env)
    collected = re.search(r"Collected : (\d+)", result.stderr)
    done = re.search(r"steps (\d+)", result.stdout)
    if collected is None or done is None:
        raise RuntimeError(f"callgrind printed no count for {name}:\n{result.stderr[-2000:]}")
    return int(collected.group(1)), int(done.group(1))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", nargs="+", default=["paper", "ur5"], choices=CASES)
    parser.add_argument("--json", default=None)
    parser.add_argument("--replay", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--folder", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--passes", type=int, default=1, help=argparse.SUPPRESS)
    parser.add_argument("--correction", choices=("on", "off", "both"), default="both",
                        help="online model correction of the replayed controller")
    args = parser.parse_args(argv)
    if args.replay:
        _replay(args.replay, args.folder, args.passes, args.correction == "on")
        return 0
    settings = {"on": (True,), "off": (False,), "both": (True, False)}[args.correction]
    if shutil.which("valgrind") is None:
        print("valgrind is not on the PATH (Debian: apt-get install valgrind)", file=sys.stderr)
        return 2
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for name in args.cases:
            print(f"{name}: recording, then two replays under callgrind ...", flush=True)
            _record(name, folder)
            for correction in settings:
                base, _ = _count(name, folder, 1, correction)
                total, steps = _count(name, folder, 2, correction)
                rows.append({"case": name, "correction": correction, "steps": steps,
                             "instructions_per_step": (total - base) / steps})
    print(f"{'case':<8} {'corr':<4} {'steps':>6} {'instructions/step':>18}")
    for row in rows:
        print(f"{row['case']:<8} {'on' if row['correction'] else 'off':<4} {row['steps']:>6} "
              f"{row['instructions_per_step']:>18,.0f}")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(rows, handle, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
