"""The ``pathtrack play`` command, and HTML pages of runs for ``demo``/``track --html``.

A run saved by ``--save-runs`` holds, in its metadata, the experiment it came
from (``experiment_file``, ``experiment``): :func:`load_run` rebuilds the robot
and the path from it, and the nominal plan when asked. The viewer (and
meshcat) is imported only when a command needs it.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pathtrack.exceptions import ConfigError, PathtrackError

if TYPE_CHECKING:
    from pathtrack.dynamics import PathDynamics
    from pathtrack.experiment import Experiment
    from pathtrack.planning.planner import Plan
    from pathtrack.sim import Rollout
    from pathtrack.viewer import Viewer

_SAVE_HINT = ("save runs with `pathtrack demo --save-runs DIR` or `pathtrack track FILE "
              "--save-runs DIR`, then pass one of DIR/*.npz")


class RunFileError(PathtrackError):
    """A saved run cannot be played: missing, not a rollout, or without its experiment."""


@dataclasses.dataclass(frozen=True, eq=False)
class SavedRun:
    """A rollout read back with the experiment that produced it.

    Attributes:
        path: The run file.
        rollout: The rollout.
        experiment: Its experiment (robot, path coordinates, planner settings).
    """

    path: Path
    rollout: Rollout
    experiment: Experiment


def load_run(path: str | os.PathLike[str],
             experiments_dir: str | os.PathLike[str] | None = None) -> SavedRun:
    """Read a run file and rebuild its experiment from the metadata.

    The metadata may name a shipped experiment, or a TOML file beside the run file (or
    below its folder, or under ``experiments_dir``); a run file naming any other file
    is refused, not opened (a crafted file named /etc/passwd).

    Raises:
        RunFileError: If the file is missing, is not a rollout, names no
            experiment, or its experiment cannot be loaded or does not fit.
    """
    from pathtrack.experiment import load_experiment
    from pathtrack.sim import Rollout

    path = Path(path)
    if path.is_dir():
        names = sorted(p.name for p in path.glob("*.npz"))
        raise RunFileError(f"{path} is a folder; pass one of its run files: {names}")
    if not path.is_file():
        raise RunFileError(f"run file {path} not found; {_SAVE_HINT}")
    try:
        rollout = Rollout.load(path)
    except PathtrackError as exc:
        raise RunFileError(
            f"{exc}; `pathtrack play` takes a run written by --save-runs "
            "(plan_profile.npz in the same folder is a plan, not a run)"
        ) from exc
    metadata = rollout.metadata
    sources = [str(metadata[key]) for key in ("experiment_file", "experiment")
               if metadata.get(key)]
    allowed = [path.parent.resolve()] + ([Path(experiments_dir).resolve()]
                                         if experiments_dir is not None else [])
    if not sources and metadata.get("experiment_tables"):
        experiment = _embedded_experiment(path, metadata["experiment_tables"], allowed)
        return _checked(SavedRun(path=path, rollout=rollout, experiment=experiment))
    if not sources:
        raise RunFileError(
            f"{path} names no experiment (its metadata has {sorted(metadata)}, without "
            "'experiment_file' or 'experiment'), so the robot and the path cannot be "
            "rebuilt; runs saved by `pathtrack demo/track --save-runs` have it; from Python "
            "pass metadata={'experiment_file': 'my_experiment.toml'} to pathtrack.runs.run, "
            "or play the rollout with pathtrack.viewer.Viewer(robot).play(rollout, coords=...)"
        )
    from pathtrack.experiment import EXPERIMENTS_DIR

    shipped = EXPERIMENTS_DIR.resolve()
    candidates, refused = [], []
    for source in sources:
        as_path = Path(source)
        if as_path.suffix != ".toml" and "/" not in source and "\\" not in source:
            if (shipped / f"{source}.toml").is_file():  # a shipped experiment, by name
                candidates.append(str(shipped / f"{source}.toml"))
            continue
        # a TOML file: the one named, if it lies in an allowed folder or is shipped, else
        # a copy of it beside the run (`--save-runs` writes one)
        named = (as_path if as_path.is_absolute() else path.parent / as_path).resolve()
        if named.suffix == ".toml" and any(folder == named.parent or folder in named.parents
                                           for folder in (*allowed, shipped)):
            candidates.append(str(named))
        else:
            refused.append(source)
            copy = path.parent / as_path.name
            if as_path.suffix == ".toml" and copy.is_file():
                candidates.append(str(copy.resolve()))
    errors = []
    for candidate in dict.fromkeys(candidates):
        try:
            experiment = load_experiment(candidate)
            break
        except ConfigError as exc:
            errors.append(f"{candidate!r}: {exc}")
    else:
        if not errors and refused:
            raise RunFileError(
                f"{path} names the experiment file {refused[0]!r}, outside the run's folder: "
                "pathtrack play opens only shipped experiments and TOML files beside the run "
                "(or under --experiments DIR); copy the experiment file there"
            )
        raise RunFileError(
            f"{path}: its experiment cannot be loaded ({'; '.join(errors) or 'not found'}); "
            "put the experiment file back where it was, or save the run again"
        )
    return _checked(SavedRun(path=path, rollout=rollout, experiment=experiment))


def _checked(saved: SavedRun) -> SavedRun:
    experiment, rollout = saved.experiment, saved.rollout
    if experiment.robot.nq != rollout.nq:
        raise RunFileError(
            f"{saved.path} has configurations of size {rollout.nq} but its experiment "
            f"{experiment.name!r} has robot {experiment.robot.name!r} with nq = "
            f"{experiment.robot.nq}; the experiment file changed since the run was saved"
        )
    return saved


def _embedded_experiment(path: Path, text: str, allowed: list[Path]) -> Experiment:
    """The experiment a run saved from Python carries (``runs.replay_tables``). A robot
    given by URDF path is opened only inside the run's folder or ``--experiments DIR``."""
    import json

    from pathtrack.experiment import experiment_from_dict

    try:
        tables = json.loads(text)
    except json.JSONDecodeError as exc:
        raise RunFileError(f"{path}: its experiment_tables are not JSON: {exc}") from exc
    if not isinstance(tables, dict):
        raise RunFileError(f"{path}: its experiment_tables are not a table")
    robot = tables.get("robot")
    urdf = robot.get("urdf") if isinstance(robot, dict) else None
    if isinstance(urdf, str):
        named = Path(urdf).resolve()
        if not any(folder == named.parent or folder in named.parents for folder in allowed):
            raise RunFileError(
                f"{path}: its robot is the URDF {urdf!r}, outside the run's folder; pathtrack "
                "play opens a URDF only beside the run or under --experiments DIR: pass "
                "--experiments with the URDF's folder")
    try:
        return experiment_from_dict(tables, name=path.stem)
    except ConfigError as exc:
        raise RunFileError(f"{path}: its embedded experiment does not load: {exc}") from exc


def plan_experiment(experiment: Experiment) -> tuple[PathDynamics, Plan]:
    """Return the path dynamics and the nominal plan of an experiment (as ``demo`` plans)."""
    from pathtrack.dynamics import PathDynamics
    from pathtrack.planning.planner import MinTimePlanner

    dynamics = PathDynamics(experiment.robot, experiment.coords)
    settings = experiment.planner
    plan = MinTimePlanner(dynamics, settings).plan(
        experiment.q_start, sd_start=experiment.sd_start,
        sd_end=experiment.sd_end)
    return dynamics, plan


# ------------------------------------------------------------------ HTML pages
def export_run_html(
    result_or_rollout: Any,
    dynamics: PathDynamics,
    plan: Plan | None,
    path: str | os.PathLike[str],
    *,
    nominal: bool = True,
    speed: float = 1.0,
    loop: bool = True,
    fps: float = 60.0,
    viewer: Viewer | None = None,
    shared_script: bool = False,
) -> Path:
    """Write one run as a standalone HTML page (robot, desired path, trace, limits, plan).

    Args:
        result_or_rollout: A :class:`~pathtrack.runs.RunResult` or a
            :class:`~pathtrack.sim.Rollout`.
        dynamics: The run's path dynamics (its robot and path coordinates).
        plan: The nominal plan (drawn as a translucent robot when ``nominal``).
        path: The HTML file to write.
        nominal: Show the nominal plan.
        speed: Rollout seconds per second of playback.
        loop: Repeat the animation.
        fps: Key frames per second.
        viewer: A viewer of the same robot to reuse (no new server); default:
            start one and close it afterwards.
        shared_script: Refer to ``meshcat.min.js`` beside the page instead of
            inlining it (:func:`export_runs_html` writes it once).

    Returns:
        The path written.
    """
    from pathtrack.viewer import Viewer

    rollout = getattr(result_or_rollout, "rollout", result_or_rollout)
    own = viewer is None
    active = Viewer(dynamics.robot, open=False) if viewer is None else viewer
    try:
        return active.export_html(path, rollout, coords=dynamics.coords,
                                  nominal=plan if nominal else None,
                                  speed=speed, loop=loop, fps=fps,
                                  shared_script=shared_script)
    finally:
        if own:
            active.close()


def export_runs_html(
    results: Iterable[Any],
    dynamics: PathDynamics,
    plan: Plan | None,
    directory: str | os.PathLike[str],
    **kwargs: Any,
) -> list[Path]:
    """Write one HTML page per run into ``directory``, named like ``--save-runs`` files.

    One meshcat server serves all pages. ``kwargs`` go to :func:`export_run_html`.

    Returns:
        The pages written, e.g. ``DIR/nominal_proposed_kp10000.html``.
    """
    from pathtrack._files import write_text
    from pathtrack.viewer import Viewer, page

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written, rows = [], []
    results = list(results)
    with Viewer(dynamics.robot, open=False) as viewer:
        for result in results:
            path = export_run_html(result, dynamics, plan, out / _page_name(result),
                                   viewer=viewer, shared_script=True, **kwargs)
            written.append(path)
            rows.append(_index_row(result, path.name))
    write_text(out / page.VIEWER_SCRIPT, page.viewer_script())  # once, for every page
    written.append(page.write_index(out, rows, title=f"pathtrack runs: {dynamics.robot.name}"))
    return written


def _index_row(result: Any, name: str) -> dict[str, Any]:
    spec, summary = getattr(result, "spec", None), getattr(result, "summary", None)
    if spec is None or summary is None:
        metadata = getattr(result, "metadata", {})
        return {"page": name, "case": metadata.get("case", "run"),
                "controller": metadata.get("controller", "?"), "gains": "",
                "max_error_mm": math.nan, "time_s": math.nan, "end": ""}
    from pathtrack.runs import format_gain

    return {"page": name, "case": spec.case, "controller": spec.controller.value,
            "gains": f"Kp {format_gain(spec.gains.kp)}, Kv {format_gain(spec.gains.kv)}",
            "max_error_mm": summary.max_path_error_mm, "time_s": summary.completion_time_s,
            "end": summary.end_reason}


def _page_name(result: Any) -> str:
    """A page's file name from its run's case and controller, sanitised (a ``case`` of
    ``../../x`` or ``/etc/x`` stays a plain name inside the output folder)."""
    from pathtrack._files import safe_name

    spec = getattr(result, "spec", None)
    if spec is not None:
        from pathtrack.runs import format_gain

        kp = format_gain(spec.gains.kp, file_safe=True)
        return safe_name(f"{spec.case}_{spec.controller.value}_kp{kp}") + ".html"
    metadata = getattr(result, "metadata", {})
    return safe_name(f"{metadata.get('case', 'run')}_"
                     f"{metadata.get('controller', 'controller')}") + ".html"


# --------------------------------------------------------------------- command
def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return value


def add_play_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``play`` sub-command to ``subparsers`` (of :func:`pathtrack.cli.build_parser`)."""
    play = subparsers.add_parser(
        "play", help="play a saved run in the browser (meshcat), or write it as an HTML page")
    play.add_argument("result", help="a run saved by `demo/track --save-runs` (NPZ)")
    play.add_argument("--experiments", metavar="DIR", default=None,
                      help="also open the run's experiment file under this folder (by "
                           "default only shipped ones and those beside the run)")
    play.add_argument("--speed", type=_positive, default=1.0,
                      help="rollout seconds per second of playback (default 1: real time)")
    play.add_argument("--loop", action="store_true", help="play again and again")
    play.add_argument("--nominal", action="store_true",
                      help="show the nominal plan as a translucent robot (plans it first)")
    play.add_argument("--html", metavar="OUT.html",
                      help="write a standalone HTML page instead (no server needed to watch)")
    play.add_argument("--no-browser", action="store_true",
                      help="do not open a browser; print the viewer's address")
    play.add_argument("--duration-limit", type=_positive, metavar="S",
                      help="stop after S seconds of playback (also with --loop)")
    play.add_argument("--once", action="store_true",
                      help="exit when the playback ends (default: keep serving the last "
                           "frame until Ctrl-C, so the page stays open)")
    play.add_argument("--fps", type=_positive, default=None,
                      help="frames per second (default 30 live, 60 in --html)")
    play.add_argument("--host", default="127.0.0.1",
                      help="the address the viewer's server listens on (default 127.0.0.1: "
                           "this machine only; 0.0.0.0 serves every interface)")
    play.add_argument("--zmq-url", default=None,
                      help="attach to a running meshcat-server (e.g. tcp://127.0.0.1:6000)")
    play.set_defaults(func=cmd_play)
    return play


def cmd_play(args: argparse.Namespace) -> int:
    """Run ``pathtrack play``; return the exit status."""
    from pathtrack.viewer import Viewer

    saved = load_run(args.result, args.experiments)
    experiment = saved.experiment
    plan = plan_experiment(experiment)[1] if args.nominal else None
    robot, coords = experiment.robot, experiment.coords
    if args.html:
        start = time.perf_counter()
        with Viewer(robot, zmq_url=args.zmq_url, open=False) as viewer:
            out = viewer.export_html(args.html, saved.rollout, coords=coords, nominal=plan,
                                     speed=args.speed, loop=args.loop, fps=args.fps or 60.0)
        size = out.stat().st_size / 1e6
        print(f"wrote {out} ({size:.1f} MB, {time.perf_counter() - start:.2f} s); open it in "
              "a browser (no server needed)")
        return 0
    with Viewer(robot, zmq_url=args.zmq_url, open=False, host=args.host) as viewer:
        server = f", server pid {viewer.server_pid}" if viewer.server_pid else ""
        print(f"meshcat viewer at {viewer.url} (zmq {viewer.zmq_url}{server})", flush=True)
        opened = not args.no_browser and viewer.open()
        if opened:
            print("waiting for the browser to connect (Ctrl-C to stop)", flush=True)
        elif not args.once:
            print(f"open {viewer.url} to watch (Ctrl-C to stop)", flush=True)
        try:
            if opened:
                viewer.wait_for_browser()
            sent = viewer.play(saved.rollout, coords=coords, nominal=plan, speed=args.speed,
                               loop=args.loop, fps=args.fps or 30.0,
                               duration_limit=args.duration_limit)
            if not (args.once or args.duration_limit):
                # the page stays live (its own menu replays the clip) until a signal
                print(f"played {sent} frames; serving the last one at {viewer.url} until "
                      "Ctrl-C (--once exits here)", flush=True)
                viewer.hold()
        except KeyboardInterrupt:
            print("stopped", flush=True)
            return 130
    t = saved.rollout.t
    print(f"played {saved.path.name}: {t[-1] - t[0]:.3f} s of {experiment.name} "
          f"({saved.rollout.metadata.get('controller', '?')}) at speed {args.speed:g}, "
          f"{sent} frames", flush=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``play`` alone (``python -m pathtrack._cli_play RESULT.npz ...``)."""
    import sys

    from pathtrack.cli import main as cli_main

    return cli_main(["play", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    raise SystemExit(main())
