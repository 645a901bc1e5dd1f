"""The ``pathtrack`` command: a thin argparse layer over the library.

Sub-commands: ``info`` (a robot's summary), ``check`` (URDFs and experiment files,
without planning), ``plan`` (minimum-time plan of an
experiment file), ``demo`` (the paper's Section V), ``track`` (any experiment
file in closed loop), ``play`` (a saved run in the browser, or as one HTML file).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pathtrack._signals import terminate_as_interrupt
from pathtrack.exceptions import ConfigError, PathtrackError


def _cmd_info(args: argparse.Namespace) -> int:
    from pathtrack.robot import load_robot, robot_names

    if args.robot is None:
        print("robots: " + ", ".join(robot_names()))
        return 0
    robot = load_robot(args.robot, tool_frame=args.tool_frame)
    print(robot.summary())
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    """Check URDFs, robot names and experiment or sweep files; exit 2 on any error."""
    errors = 0
    for target in args.targets:
        findings, summary = _check_one(target, args.package_dir)
        for finding in findings:
            print(finding)
        bad = sum(": error: " in f for f in findings)
        warnings = len(findings) - bad
        errors += bad
        print(f"{target}: {summary}, {bad} error{'s' * (bad != 1)}, "
              f"{warnings} warning{'s' * (warnings != 1)}")
    return 2 if errors else 0


def _check_one(target: str, package_dirs: Sequence[str]) -> tuple[list[str], str]:
    """The findings (formatted lines) about one target of ``pathtrack check``, and a
    summary of what it is. A name that is a robot and a shipped experiment (ur5) is
    checked as both."""
    from pathtrack.experiment import EXPERIMENTS_DIR
    from pathtrack.robot.check import check_urdf
    from pathtrack.robot.loading import REGISTRY, load_robot

    path = Path(target)
    if target in REGISTRY or (path.suffix.lower() in (".urdf", ".xml")):
        try:
            robot = load_robot(target) if target in REGISTRY else None
        except PathtrackError as exc:
            return [f"{target}: error: {exc}"], "robot"
        urdf = robot.urdf_path if robot is not None else path
        if not urdf.is_file():
            return [f"{urdf}: error: no such file"], "URDF"
        packages = [*package_dirs, *(robot.package_dirs if robot is not None else ())]
        findings = [f.format(urdf) for f in check_urdf(urdf, packages)]
        summary = f"URDF {urdf.name}"
        if target in REGISTRY and (EXPERIMENTS_DIR / f"{target}.toml").is_file():
            more, what = _check_toml(target, package_dirs, urdf_warnings=False)
            findings, summary = findings + more, f"{summary} and {what}"
        return findings, summary
    return _check_toml(target, package_dirs)


def _check_toml(target: str, package_dirs: Sequence[str], *,
                urdf_warnings: bool = True) -> tuple[list[str], str]:
    from pathtrack.experiment import EXPERIMENTS_DIR, load_experiment, tomllib
    from pathtrack.robot.check import check_urdf
    from pathtrack.runs import specs_from_tables
    from pathtrack.sweep import SWEEPS_DIR, load_sweep

    path = Path(target)
    if path.is_file():  # a sweep file names its base experiment at the top
        try:
            is_sweep = "experiment" in tomllib.loads(path.read_text(errors="replace"))
        except tomllib.TOMLDecodeError:
            is_sweep = False  # load_experiment says where the syntax error is
    else:
        is_sweep = (not (EXPERIMENTS_DIR / f"{target}.toml").is_file()
                    and (SWEEPS_DIR / f"{target}.toml").is_file())
    try:
        if is_sweep:
            sweep = load_sweep(target)
            return [], f"sweep {sweep.name} ({len(sweep.axes)} axes)"
        experiment = load_experiment(target)
        specs = specs_from_tables(experiment.tables, experiment.robot.nv, robot=experiment.robot)
    except PathtrackError as exc:
        return [f"{target}: error: {exc}"], "experiment"
    robot = experiment.robot
    findings = [f.format(robot.urdf_path) for f in
                check_urdf(robot.urdf_path, [*package_dirs, *robot.package_dirs])
                if urdf_warnings and f.severity == "warning"]  # errors stopped the load
    return findings, (f"experiment {experiment.name} (robot {robot.name}, {robot.nv} joints, "
                      f"{len(specs)} run{'s' * (len(specs) != 1)})")


def _plan(experiment: Any, grid_points: int | None = None) -> tuple[Any, Any]:
    from pathtrack.dynamics import PathDynamics
    from pathtrack.planning.planner import MinTimePlanner

    dynamics = PathDynamics(experiment.robot, experiment.coords)
    # every planner setting of the file, [planner.uncertainty] included
    settings = experiment.planner_settings(grid_points)
    plan = MinTimePlanner(dynamics, settings).plan(
        experiment.q_start, sd_start=experiment.sd_start,
        sd_end=experiment.sd_end)
    return dynamics, plan


def _write_json(path: str | Path, payload: dict[str, Any]) -> None:
    """Write JSON atomically (a unique temporary file renamed), so nothing saved is
    half-written and concurrent writers leave one whole file."""
    from pathtrack import __version__
    from pathtrack._files import write_text

    path = Path(path)
    if not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    payload = {"pathtrack_version": __version__, **payload}
    write_text(path, json.dumps(_clean(payload), indent=2) + "\n")


def _clean(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _cmd_plan(args: argparse.Namespace) -> int:
    from pathtrack.experiment import load_experiment
    from pathtrack.planning.planner import resample_torques

    experiment = load_experiment(args.file)
    start = time.perf_counter()
    dynamics, plan = _plan(experiment, args.grid_points)
    runtime = time.perf_counter() - start
    samples = resample_torques(plan, dynamics, rate_hz=1000.0)
    payload = {
        "experiment": experiment.name,
        "duration_s": plan.duration,
        "grid_points": plan.profile.n_segments,
        "runtime_s": runtime,
        "runtime_breakdown_s": dict(plan.timings),
        "peak_torque_ratio": samples.peak_ratio,
        **experiment.describe(),
    }
    ik_ms, planning_ms = plan.timings["joint_path"] * 1e3, plan.timings["planning"] * 1e3
    print(f"{experiment.name}: minimum time {plan.duration:.4f} s on {payload['grid_points']} "
          f"grid segments, planned in {runtime * 1e3:.1f} ms (IK {ik_ms:.1f} ms, planning "
          f"{planning_ms:.1f} ms); peak |tau|/limit at 1 kHz {samples.peak_ratio:.6f}")
    if args.json:
        _write_json(args.json, payload)
        print(f"wrote {args.json}")
    if args.save:
        written = plan.profile.save(args.save)  # .npz is appended if the name lacks it
        print(f"wrote {written}")
    if args.plots:
        from pathtrack.figures import plan_figures

        for path in plan_figures(plan, dynamics, samples, args.plots):
            print(f"wrote {path}")
    return 0


def _table_header(case_width: int = 14) -> str:
    return (f"{'case':<{case_width}} {'controller':<13} {'Kp':>8} {'max mm':>9} {'rms mm':>8} "
            f"{'after 0.1s':>10} {'time s':>7} {'arrived':>7} {'sat':>5} {'peak':>7}")


def _row(result: Any, dynamics: Any, case_width: int = 14) -> str:
    import numpy as np

    from pathtrack.metrics import max_path_error_after

    s = result.summary
    after = max_path_error_after(result.rollout, dynamics.robot, dynamics.coords, t0=0.1)
    kp = float(np.max(np.asarray(result.spec.gains.kp, dtype=float)))  # a matrix: its largest
    return (f"{result.spec.case:<{case_width}} {result.spec.controller.value:<13} {kp:>8.0f} "
            f"{s.max_path_error_mm:>9.3f} {s.rms_path_error_mm:>8.3f} {after:>10.3f} "
            f"{s.completion_time_s:>7.3f} {'yes' if s.end_reason == 'arrived' else 'no':>7} "
            f"{s.saturated_fraction:>5.2f} {s.peak_torque_ratio:>7.4f}")


def _run_all(specs: Sequence[Any], dynamics: Any, plan: Any, quiet: bool,
             experiment: Any) -> list[Any]:
    from pathtrack.runs import format_gain, run

    results = []
    for k, spec in enumerate(specs, start=1):
        label = (f"[{k}/{len(specs)}] {spec.case} {spec.controller.value} "
                 f"Kp={format_gain(spec.gains.kp)}")

        shown = [-1]
        # a live counter on a terminal; one line per run in a log or a pipe
        live = not quiet and sys.stderr.isatty()
        if not quiet and not live:
            print(label, end="", file=sys.stderr, flush=True)

        def progress(fraction: float, label: str = label, shown: list[int] = shown,
                     live: bool = live) -> None:
            tenth = int(fraction * 10)
            if live and tenth != shown[0]:
                shown[0] = tenth
                print(f"\r{label} {tenth * 10:3d} %", end="", file=sys.stderr, flush=True)

        source = str(experiment.source) if experiment.source is not None else experiment.name
        results.append(run(spec, dynamics, plan, progress=progress,
                           metadata={"experiment": experiment.name, "experiment_file": source}))
        if not quiet:
            print(file=sys.stderr)
    return results


def _report(results: Sequence[Any], dynamics: Any, plan: Any, args: argparse.Namespace,
            name: str) -> None:
    width = max([14, *(len(result.spec.case) for result in results)])  # the columns line up
    print(_table_header(width))
    for result in results:
        print(_row(result, dynamics, width))
    if args.json:
        from pathtrack.metrics import max_path_error_after

        runs_out = []
        for result in results:
            entry = result.to_dict()
            entry["max_path_error_after_0_1s_mm"] = max_path_error_after(
                result.rollout, dynamics.robot, dynamics.coords, t0=0.1)
            runs_out.append(entry)
        _write_json(args.json, {"experiment": name,
                                "plan": {"duration_s": plan.duration,
                                         "grid_points": plan.profile.n_segments},
                                "runs": runs_out})
        print(f"wrote {args.json}")
    if args.save_runs:
        from pathtrack._files import inside, safe_name
        from pathtrack.runs import format_gain

        out = Path(args.save_runs)
        if out.exists() and not out.is_dir():
            raise ConfigError(f"--save-runs {out} is a file; give a folder")
        out.mkdir(parents=True, exist_ok=True)
        for result in results:
            kp = format_gain(result.spec.gains.kp, file_safe=True)
            name = safe_name(f"{result.spec.case}_{result.spec.controller.value}_kp{kp}")
            result.rollout.save(inside(out, f"{name}.npz"))
        # the experiment file beside the runs, so that `pathtrack play` finds it there
        source = Path(str(results[0].rollout.metadata.get("experiment_file", ""))) \
            if results else None
        if source is not None and source.suffix == ".toml" and source.is_file() and \
                source.resolve().parent != out.resolve():
            from pathtrack._files import write_text
            from pathtrack.experiment import EXPERIMENTS_DIR

            if EXPERIMENTS_DIR.resolve() not in source.resolve().parents:
                write_text(inside(out, safe_name(source.name)), source.read_text())
        plan.profile.save(out / "plan_profile.npz")
        print(f"wrote {len(results)} runs to {out}")
    if args.html:
        from pathtrack._cli_play import export_runs_html

        for path in export_runs_html(results, dynamics, plan, args.html):
            print(f"wrote {path}")
    if args.plots:
        from pathtrack.figures import run_figures

        for path in run_figures(results, dynamics, plan, args.plots):
            print(f"wrote {path}")


def _cmd_demo(args: argparse.Namespace) -> int:
    from pathtrack.experiment import load_experiment
    from pathtrack.runs import DEMO_CASES, ControllerKind, paper_runs

    experiment = load_experiment("paper")
    dynamics, plan = _plan(experiment)
    print(f"paper's case: planar2, circle r = 0.1 m at (0.4, 0) m, limits +-2 / +-1 N m; "
          f"minimum time {plan.duration:.4f} s")
    controllers = tuple(ControllerKind(c) for c in args.controllers)
    cases = [case for case in DEMO_CASES if not args.case or case in args.case]
    specs = paper_runs(controllers=controllers, cases=cases)
    results = _run_all(specs, dynamics, plan, args.quiet, experiment)
    _report(results, dynamics, plan, args, "paper")
    return 0


def _cmd_track(args: argparse.Namespace) -> int:
    from pathtrack.experiment import load_experiment
    from pathtrack.runs import specs_from_tables

    experiment = load_experiment(args.file)
    # every run setting is checked before the plan, which takes seconds
    specs = specs_from_tables(experiment.tables, experiment.robot.nv, robot=experiment.robot)
    dynamics, plan = _plan(experiment)
    print(f"{experiment.name}: minimum time {plan.duration:.4f} s")
    results = _run_all(specs, dynamics, plan, args.quiet, experiment)
    _report(results, dynamics, plan, args, experiment.name)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``pathtrack`` command."""
    parser = argparse.ArgumentParser(
        prog="pathtrack",
        description="Minimum-time planning and torque-saturation-aware path tracking.",
    )
    from pathtrack import __version__

    parser.add_argument("--version", action="version", version=f"pathtrack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    info = sub.add_parser("info", help="load a robot (name or URDF path) and print its summary")
    info.add_argument("robot", nargs="?", help="robot name or URDF path; none lists the names")
    info.add_argument("--tool-frame", default=None, help="tool frame (default: the robot's)")
    info.set_defaults(func=_cmd_info)

    check = sub.add_parser(
        "check", help="check URDFs, robots and experiment or sweep files, without planning",
        description="Report every problem of each URDF at once (FILE:LINE: error|warning: "
                    "...), or the first of an experiment or sweep file. Exit 2 on any error.")
    check.add_argument("targets", nargs="+", metavar="TARGET",
                       help="a URDF file, a robot name (ur5), an experiment or sweep file")
    check.add_argument("--package-dir", action="append", default=[], metavar="DIR",
                       help="a folder package:// mesh URIs resolve in (repeatable)")
    check.set_defaults(func=_cmd_check)

    plan = sub.add_parser("plan", help="plan the minimum-time motion of an experiment file")
    plan.add_argument("file", help="experiment TOML file, or a shipped name (paper, planar3, ur5)")
    plan.add_argument("--json", help="write duration, runtime, peak torque ratio here")
    plan.add_argument("--save", help="save the profile (NPZ)")
    plan.add_argument("--plots", help="write the paper's Figs. 3-4 as PNG into this folder")
    plan.add_argument("--grid-points", type=int, default=None, help="override N")
    plan.set_defaults(func=_cmd_plan)

    for name, helptext in (("demo", "run the paper's Section V experiments on planar2"),
                           ("track", "run an experiment file in closed loop")):
        cmd = sub.add_parser(name, help=helptext)
        if name == "track":
            cmd.add_argument("file", help="experiment TOML file or shipped name")
        else:
            cmd.add_argument("--case", action="append",
                             choices=["friction", "initial_error", "nominal", "model_error"],
                             help="run only this case (repeatable); model_error: the "
                                  "paper's friction, masses x 1.2 and a 0.1 kg payload")
            cmd.add_argument("--controllers", nargs="+", default=["proposed", "conventional"],
                             choices=["proposed", "conventional", "time_scaling"])
        cmd.add_argument("--json", help="write the plan duration and every run's summary here")
        cmd.add_argument("--plots", help="write the paper's Figs. 7-10 as PNG into this folder")
        cmd.add_argument("--save-runs", help="save every run (NPZ) into this folder")
        cmd.add_argument("--html", metavar="DIR",
                         help="write one standalone HTML playback page per run into this folder")
        cmd.add_argument("--quiet", action="store_true", help="no progress lines")
        cmd.set_defaults(func=_cmd_demo if name == "demo" else _cmd_track)

    sweep = sub.add_parser(
        "sweep", help="run a sweep file (many closed-loop runs over axes) on Dask",
        description="Run every run of a sweep file on an embedded Dask LocalCluster (one "
                    "worker per core), on a running scheduler (--scheduler, or "
                    "DASK_SCHEDULER_ADDRESS), or in this process (--workers 0). Each "
                    "finished run is appended to OUT/results.csv; rerunning resumes.")
    sweep.add_argument("file", help="sweep TOML file, or a shipped name (campaign_planar2); "
                                    "or `report` to report on the folder OUT")
    sweep.add_argument("target", nargs="?", help="with `report`: the sweep's output folder")
    sweep.add_argument("--out", help="output folder (results.csv, sweep.json); with "
                                     "`report`: where to write the figures (default OUT)")
    sweep.add_argument("--workers", type=int, default=None,
                       help="local worker processes (default: one per core; 0: in-process)")
    sweep.add_argument("--scheduler", default=None,
                       help="address of a running Dask scheduler, tcp://HOST:PORT")
    sweep.add_argument("--max-runs", type=int, default=None, help="run only the first K runs")
    sweep.add_argument("--save-runs", action="store_true", help="also save each run's NPZ")
    sweep.add_argument("--quiet", action="store_true", help="no progress lines")
    sweep.set_defaults(func=_cmd_sweep)

    from pathtrack._cli_play import add_play_parser

    add_play_parser(sub)
    return parser


def _cmd_sweep(args: argparse.Namespace) -> int:
    from pathtrack.sweep import (
        TerminalProgress,
        load_sweep,
        report_figures,
        report_table,
        run_sweep,
    )

    if args.file == "report":
        if args.target is None:
            raise ConfigError("usage: pathtrack sweep report OUT (the folder of a sweep)")
        print(report_table(args.target))
        figures = report_figures(args.target, args.out or args.target)
        print(f"wrote {len(figures)} figures into {args.out or args.target}")
        return 0
    if args.target is not None:
        raise ConfigError(f"unexpected argument {args.target!r}; the output folder goes "
                          "after --out")
    if args.out is None:
        raise ConfigError("pathtrack sweep FILE needs --out DIR")
    if args.workers is not None and args.workers < 0:
        raise ConfigError(f"--workers must be >= 0, got {args.workers}")
    if args.max_runs is not None and args.max_runs < 1:
        raise ConfigError(f"--max-runs must be >= 1, got {args.max_runs}")
    spec = load_sweep(args.file)
    progress = None if args.quiet else TerminalProgress()
    try:
        report = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                           max_runs=args.max_runs, save_runs=args.save_runs,
                           progress=progress)
    except KeyboardInterrupt:
        print(f"pathtrack: interrupted; the finished runs are in {args.out}/results.csv "
              "(rerun the same command to resume)", file=sys.stderr)
        return 130
    finally:
        if progress is not None:
            progress.close()
    print(f"{spec.name}: {report.ran} runs in {report.wall_s:.1f} s "
          f"({report.runs_per_s:.2f} runs/s), {report.skipped} already done, "
          f"{report.failed} failed; results in {report.out / 'results.csv'}")
    return 0


def _require_extras(args: argparse.Namespace) -> None:
    """Fail before any work when an output asked for needs an optional part that is
    not installed (not after minutes of runs)."""
    from pathtrack._optional import require

    if getattr(args, "plots", None):
        require("plots")
    if getattr(args, "html", None) or getattr(args, "command", "") == "play":
        require("viewer")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``pathtrack`` command; return its exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with terminate_as_interrupt():
            _require_extras(args)
            return int(args.func(args))
    except PathtrackError as exc:
        print(f"pathtrack: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pathtrack: interrupted", file=sys.stderr)
        return 130
    except Exception:  # a bug in pathtrack, not an input error: show it, ask for a report
        import traceback

        traceback.print_exc()
        print("pathtrack: internal error (the traceback above is a bug in pathtrack, not in "
              "your input): please report it with the command you ran", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
