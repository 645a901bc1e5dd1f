"""Sweeps: many closed-loop runs over axes of parameters, on Dask.

A sweep file names a base experiment and its axes::

    name = "mass_and_controller"
    experiment = "paper"            # a shipped experiment, a file (relative to this one),
                                    # or the experiment's tables inline: [experiment.robot] ...
    seed = 7
    draws = 50                      # joint random draws (default 1)

    [axes]
    "controller.kind" = ["proposed", "conventional"]        # a grid
    "plant.mass_scale" = { distribution = "uniform", low = 0.8, high = 1.3 }
    "plant.payload" = { distribution = "uniform", low = 0.0, high = 0.2, count = 3 }

An axis is the dotted key of an experiment file's value (``table.key``: any key of
``[controller]``, ``[plant]``, ``[initial]``, ``[planner]``, ``[run]``, ...) or
``experiment`` (another experiment file: robot and path). Its values are a list (a
grid), or a distribution (``uniform`` and ``loguniform`` with ``low``/``high``,
``normal`` with ``mean``/``std``): with ``count`` a grid of that many seeded draws,
without it one fresh draw per joint draw. The runs are the product of the grids times
the draws; draw ``d`` is the same for every grid point, so two controllers are compared
on the same plants. Each run's seed (torque noise, per-link errors when
``plant.link_errors_*`` is an axis) comes from the sweep's seed and the draw.

:func:`run_sweep` runs them on a ``dask.distributed`` cluster (an embedded
``LocalCluster`` by default, or a scheduler's address), or in this process with
``workers=0``; every finished run is appended at once to ``OUT/results.csv`` (a failed
run is a row with its error), and a rerun skips the runs already there.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import io
import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pathtrack.dynamics.joint_path import compute_joint_path
from pathtrack.exceptions import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Folder of the shipped sweeps (``pathtrack sweep campaign_planar2``).
SWEEPS_DIR = Path(__file__).resolve().parent / "sweeps"

#: Distributions an axis may draw from, with their two parameters.
DISTRIBUTIONS = {"uniform": ("low", "high"), "loguniform": ("low", "high"),
                 "normal": ("mean", "std")}

_TOP_KEYS = {"name", "experiment", "seed", "draws", "axes"}


@dataclasses.dataclass(frozen=True)
class Axis:
    """One axis of a sweep.

    Attributes:
        key: ``table.key`` of the experiment file, or ``experiment``.
        values: The grid's values; None for a per-draw distribution.
        distribution: ``uniform``, ``loguniform`` or ``normal``, or None for a list.
        parameters: The distribution's two parameters.
    """

    key: str
    values: tuple[Any, ...] | None
    distribution: str | None = None
    parameters: tuple[float, float] = (0.0, 0.0)

    @property
    def is_grid(self) -> bool:
        """True for a list or a counted distribution (part of the product)."""
        return self.values is not None

    def draw(self, rng: np.random.Generator, size: int | None = None) -> Any:
        """Draw from the distribution (floats)."""
        a, b = self.parameters
        if self.distribution == "uniform":
            value = rng.uniform(a, b, size)
        elif self.distribution == "loguniform":
            value = np.exp(rng.uniform(math.log(a), math.log(b), size))
        else:
            value = rng.normal(a, b, size)
        return value.tolist() if size is not None else float(value)


@dataclasses.dataclass(frozen=True)
class RunPoint:
    """One run of a sweep: its index, its draw, its seed and the axis values."""

    index: int
    draw: int
    seed: int
    params: Mapping[str, Any]


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file (see the module docstring).

    Attributes:
        name: The sweep's name.
        experiment: The base experiment: a shipped name or a path, or its tables.
        seed: The sweep's seed.
        draws: Number of joint random draws.
        axes: The axes, in the file's order.
        base_dir: Folder that relative experiment paths resolve in.
        text: The file's text (recorded in ``sweep.json``).
    """

    name: str
    experiment: str | Mapping[str, Any]
    seed: int
    draws: int
    axes: tuple[Axis, ...]
    base_dir: Path
    text: str = ""

    def points(self) -> list[RunPoint]:
        """Return every run, draw-major: the first runs cover every grid point of draw 0."""
        grids = [(axis.key, axis.values) for axis in self.axes if axis.is_grid]
        joint = [axis for axis in self.axes if not axis.is_grid]
        combos = list(itertools.product(*(values for _, values in grids))) or [()]
        points = []
        for draw in range(self.draws):
            sequence = np.random.SeedSequence([self.seed, draw])
            seed = int(sequence.generate_state(1)[0])
            rng = np.random.default_rng(sequence)
            drawn = {axis.key: axis.draw(rng) for axis in joint}
            for combo in combos:
                params = dict(zip((key for key, _ in grids), combo, strict=True))
                params.update(drawn)
                points.append(RunPoint(index=len(points), draw=draw, seed=seed,
                                       params=params))
        return points


def load_sweep(source: str | os.PathLike[str]) -> SweepSpec:
    """Parse a sweep file: a path, or the name of a shipped sweep.

    Raises:
        ConfigError: Missing file, bad TOML, unknown key, bad axis (naming it).
    """
    path = Path(source)
    if not path.is_file():
        shipped = SWEEPS_DIR / f"{source}.toml"
        if not shipped.is_file():
            names = sorted(p.stem for p in SWEEPS_DIR.glob("*.toml"))
            raise ConfigError(f"sweep {str(source)!r} is neither a file nor a shipped sweep; "
                              f"shipped: {names}")
        path = shipped
    text = path.read_text()
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"sweep file {path} is not valid TOML: {exc}") from exc
    return sweep_from_dict(table, name=path.stem, base_dir=path.parent, text=text)


def sweep_from_dict(table: Mapping[str, Any], *, name: str = "sweep",
                    base_dir: Path | None = None, text: str = "") -> SweepSpec:
    """Build a :class:`SweepSpec` from parsed tables (see :func:`load_sweep`)."""
    unknown = set(table) - _TOP_KEYS
    if unknown:
        raise ConfigError(f"sweep: unknown keys {sorted(unknown)}; accepted: {sorted(_TOP_KEYS)}")
    if "experiment" not in table or not isinstance(table["experiment"], str | Mapping):
        raise ConfigError("sweep: 'experiment' must name the base experiment (a shipped "
                          "name such as \"paper\", or a TOML file), or hold its tables "
                          "([experiment.robot], [experiment.path], ...)")
    seed, draws = table.get("seed", 0), table.get("draws", 1)
    for key, value in (("seed", seed), ("draws", draws)):
        if not isinstance(value, int) or isinstance(value, bool) or value < (key == "draws"):
            raise ConfigError(f"sweep: {key} must be an integer >= {int(key == 'draws')}, "
                              f"got {value!r}")
    axes_table = table.get("axes", {})
    if not isinstance(axes_table, Mapping):
        raise ConfigError("sweep: [axes] must be a table of 'table.key' = values")
    axes = tuple(_axis(key, value, seed, k) for k, (key, value) in enumerate(axes_table.items()))
    return SweepSpec(name=str(table.get("name", name)), experiment=table["experiment"],
                     seed=seed, draws=draws, axes=axes,
                     base_dir=base_dir if base_dir is not None else Path.cwd(), text=text)


def _axis(key: str, value: Any, seed: int, position: int) -> Axis:
    if key != "experiment" and (key.count(".") != 1 or not all(key.split("."))):
        raise ConfigError(f"sweep axis {key!r}: name a value of the experiment file as "
                          "'table.key' (e.g. \"plant.mass_scale\"), or 'experiment'")
    if isinstance(value, list):
        if not value:
            raise ConfigError(f"sweep axis {key!r}: the list of values is empty")
        return Axis(key=key, values=tuple(value))
    if not isinstance(value, Mapping) or "distribution" not in value:
        raise ConfigError(f"sweep axis {key!r}: give a list of values or a table with "
                          f"'distribution' (one of {sorted(DISTRIBUTIONS)}), got {value!r}")
    kind = value["distribution"]
    if kind not in DISTRIBUTIONS:
        raise ConfigError(f"sweep axis {key!r}: unknown distribution {kind!r}; "
                          f"distributions: {sorted(DISTRIBUTIONS)}")
    names = DISTRIBUTIONS[kind]
    extra = set(value) - {"distribution", "count", *names}
    if extra or not all(n in value for n in names):
        raise ConfigError(f"sweep axis {key!r}: a {kind} distribution takes {list(names)} "
                          f"(and an optional count), got {sorted(value)}")
    a, b = (value[n] for n in names)
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
               for v in (a, b)):
        raise ConfigError(f"sweep axis {key!r}: {names[0]} and {names[1]} must be numbers")
    if (kind != "normal" and not a <= b) or (kind == "loguniform" and a <= 0) or \
            (kind == "normal" and b < 0):
        raise ConfigError(f"sweep axis {key!r}: bad {kind} parameters {a!r}, {b!r}")
    axis = Axis(key=key, values=None, distribution=kind, parameters=(float(a), float(b)))
    if "count" in value:
        count = value["count"]
        if not isinstance(count, int) or isinstance(count, bool) or count < 1:
            raise ConfigError(f"sweep axis {key!r}: count must be an integer >= 1")
        rng = np.random.default_rng(np.random.SeedSequence([seed, 2**31 + position]))
        axis = dataclasses.replace(axis, values=tuple(axis.draw(rng, count)))
    return axis


# ------------------------------------------------------------------ one run
#: Columns of ``results.csv`` before the axes and the run summary's fields.
HEAD_COLUMNS = ("index", "draw", "seed", "controller", "status", "end_reason",
                "torque_violations", "error_after_0.1s_mm", "plan_duration_s", "run_time_s",
                "error_type", "error")

#: The transient after which ``error_after_0.1s_mm`` is taken (an initial offset is
#: imposed, not tracked), as in the paper's Section V [s].
SETTLING_S = 0.1

#: Keys whose value is a list but whose axis may give one number (its first component).
_LIST_KEYS = {"initial.x_offset"}

_CACHE: dict[str, Any] = {}  # per process: experiment, path dynamics and plan by tables


def run_point(point: RunPoint, base: Mapping[str, Any], base_dir: str,
              save_dir: str | None = None) -> dict[str, Any]:
    """Run one point of a sweep and return its results row (never raises for the run).

    Args:
        point: The run.
        base: The base experiment's parsed tables.
        base_dir: Folder that an ``experiment`` axis's relative paths resolve in.
        save_dir: If given, the run's rollout is saved there as ``run_<index>.npz``.
    """
    from pathtrack import runs

    start = time.perf_counter()
    row: dict[str, Any] = {"index": point.index, "draw": point.draw, "seed": point.seed,
                           **{f"axis:{k}": _cell(v) for k, v in point.params.items()}}
    try:
        tables = _tables_for(point, base, Path(base_dir))
        experiment, dynamics, plan = _planned(tables)
        spec = runs.specs_from_tables(tables, experiment.robot.nv, robot=experiment.robot)[0]
        row["controller"] = spec.controller.value
        row["plan_duration_s"] = plan.duration
        result = runs.run(spec, dynamics, plan)
        summary = result.summary
        from pathtrack.metrics import max_path_error_after

        row.update(status="ok", end_reason=summary.end_reason,
                   torque_violations=_torque_violations(result.rollout, experiment.robot))
        row["error_after_0.1s_mm"] = max_path_error_after(
            result.rollout, experiment.robot, experiment.coords, t0=SETTLING_S)
        row.update({field.name: _cell(getattr(summary, field.name))
                    for field in dataclasses.fields(summary)})
        if save_dir is not None:
            result.rollout.save(Path(save_dir) / f"run_{point.index}.npz")
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, never the sweep's end
        row.update(status="error", error_type=type(exc).__name__, error=str(exc)[:2000])
    row["run_time_s"] = time.perf_counter() - start
    return row


def _tables_for(point: RunPoint, base: Mapping[str, Any], base_dir: Path) -> dict[str, Any]:
    """The experiment tables of one run: the base (or the ``experiment`` axis's) with the
    axis values set, one controller, and the run's seed."""
    params = dict(point.params)
    if "experiment" in params:
        from pathtrack.experiment import EXPERIMENTS_DIR

        source = Path(str(params.pop("experiment")))
        if not source.is_absolute() and (base_dir / source).is_file():
            source = base_dir / source
        elif not source.is_file():
            source = EXPERIMENTS_DIR / f"{source}.toml"
        tables = tomllib.loads(source.read_text())
    else:
        tables = copy.deepcopy(dict(base))
    for key, value in params.items():
        table, name = key.split(".")
        section = tables.setdefault(table, {})
        if not isinstance(section, dict):
            raise ConfigError(f"sweep axis {key!r}: [{table}] is not a table")
        if key in _LIST_KEYS and isinstance(value, int | float):
            value = [value]  # a drawn number is the first component (the radial offset)
        section[name] = value
    controller = tables.setdefault("controller", {})
    controller.pop("compare", None)  # one controller per run: sweep "controller.kind"
    plant = tables.setdefault("plant", {})
    if any(k.startswith("link_errors_") for k in plant) and "link_errors_seed" not in plant:
        plant["link_errors_seed"] = point.seed
    tables.setdefault("run", {})["seed"] = point.seed % (2**31)
    return tables


def _planned(tables: Mapping[str, Any]):
    """The experiment, path dynamics and plan of these tables, cached per process.

    The joint path (the inverse kinematics, most of a plan's time) is kept apart from the
    profile: a sweep over the plan's torque scale reuses it.
    """
    from pathtrack.dynamics import PathDynamics
    from pathtrack.experiment import experiment_from_dict
    from pathtrack.planning.planner import MinTimePlanner

    def key_of(names: Iterable[str], extra: Any = None) -> str:
        return json.dumps([{k: tables.get(k) for k in names}, extra], sort_keys=True,
                          default=str)

    key = key_of(("robot", "path", "start", "planner"))
    cached = _CACHE.get(key)
    if cached is None:
        experiment = experiment_from_dict(tables)
        settings = experiment.planner
        path_key = key_of(("robot", "path", "start"), settings.grid_points)
        if path_key not in _CACHE:
            dynamics = PathDynamics(experiment.robot, experiment.coords)
            planner = MinTimePlanner(dynamics, settings)
            joint_path = compute_joint_path(dynamics, planner.grid(), experiment.q_start,
                                            planner.ik)
            _CACHE[path_key] = (dynamics, joint_path)
        dynamics, joint_path = _CACHE[path_key]
        plan = MinTimePlanner(dynamics, settings).plan_joint_path(
            joint_path, sd_start=experiment.sd_start, sd_end=experiment.sd_end)
        cached = _CACHE[key] = (experiment, dynamics, plan)
        while len(_CACHE) > 32:
            _CACHE.pop(next(iter(_CACHE)))
    experiment, dynamics, plan = cached
    # the run tables (plant, controller, ...) are this run's; the robot and plan are shared
    return dataclasses.replace(experiment, tables=tables), dynamics, plan


def _torque_violations(rollout: Any, robot: Any) -> int:
    """Number of (step, joint) samples whose applied torque leaves the limits (more than
    round-off), from the rollout itself, not from the controller's flag."""
    tau = np.asarray(rollout.tau_cmd)
    scale = np.maximum(np.abs(robot.tau_min), np.abs(robot.tau_max))
    excess = np.maximum(tau - robot.tau_max, robot.tau_min - tau) / scale
    return int(np.count_nonzero(excess > 1e-9))


def _cell(value: Any) -> Any:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, list | tuple | np.ndarray):
        return json.dumps(np.asarray(value).tolist())
    return value


# ------------------------------------------------------------------ results file
def columns_for(spec: SweepSpec) -> list[str]:
    """The columns of ``results.csv``: head, one per axis, the run summary's fields."""
    from pathtrack.metrics import RunSummary

    return [*HEAD_COLUMNS, *(f"axis:{axis.key}" for axis in spec.axes),
            *(field.name for field in dataclasses.fields(RunSummary))]


def read_results(path: Path, columns: Sequence[str]) -> list[dict[str, str]]:
    """Return the complete rows of a results file (a row cut short by a kill is dropped)."""
    if not path.is_file():
        return []
    text = path.read_text()
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # the last row was being written
    reader = csv.DictReader(io.StringIO("".join(lines)))
    if reader.fieldnames is not None and list(reader.fieldnames) != list(columns):
        raise ConfigError(f"{path} holds the results of another sweep (its columns differ); "
                          "use another --out folder or remove it")
    return [row for row in reader if None not in row.values() and row.get("index")]


class ResultsFile:
    """``results.csv``, appended one complete row at a time (a kill leaves it readable)."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = path
        self.columns = list(columns)
        rows = read_results(path, self.columns)
        self.done = {int(row["index"]) for row in rows}
        # rewrite what was complete (drops a half-written last line)
        with path.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, self.columns)
            writer.writeheader()
            writer.writerows(rows)
        self._handle = path.open("a", newline="")

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one row and flush it."""
        buffer = io.StringIO()
        csv.DictWriter(buffer, self.columns, extrasaction="ignore").writerow(
            {k: ("" if v is None else v) for k, v in row.items()})
        self._handle.write(buffer.getvalue())
        self._handle.flush()
        self.done.add(int(row["index"]))

    def close(self) -> None:
        """Close the file."""
        self._handle.close()


# ------------------------------------------------------------------ the sweep
@dataclasses.dataclass
class SweepReport:
    """What :func:`run_sweep` did."""

    total: int
    ran: int
    skipped: int
    failed: int
    wall_s: float
    out: Path

    @property
    def runs_per_s(self) -> float:
        """Runs finished per second of wall time (this call)."""
        return self.ran / self.wall_s if self.wall_s > 0 else math.nan


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    max_runs: int | None = None,
    save_runs: bool = False,
    progress: Callable[[int, int, int, float, int], None] | None = None,
) -> SweepReport:
    """Run a sweep, appending each finished run to ``OUT/results.csv``.

    Args:
        spec: The sweep.
        out: Output folder (created); a rerun with the same folder resumes.
        workers: Local worker processes (default: one per core); 0 runs in this process.
        scheduler: Address of a running Dask scheduler (``tcp://host:port``); default
            ``DASK_SCHEDULER_ADDRESS`` if set, else an embedded ``LocalCluster``.
        max_runs: Only the first K runs.
        save_runs: Also save every run's rollout (``OUT/runs/run_<index>.npz``).
        progress: Called as ``progress(done, total, failed, elapsed_s, ran)`` after each
            run (``ran``: the runs of this call, ``done`` includes those resumed).

    Raises:
        ConfigError: If the base experiment does not load, or ``out`` holds another
            sweep's results.
    """
    from pathtrack import __version__
    from pathtrack.experiment import load_experiment

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} is a file; give a folder")
    out.mkdir(parents=True, exist_ok=True)
    if isinstance(spec.experiment, Mapping):  # the tables inline: checked here, once
        from pathtrack.experiment import experiment_from_dict

        base = dict(experiment_from_dict(spec.experiment, name=spec.name).tables)
    else:
        source = Path(spec.experiment)
        if not source.is_absolute() and (spec.base_dir / source).is_file():
            source = spec.base_dir / source
        base = dict(load_experiment(source).tables)
    points = spec.points()
    if max_runs is not None:
        points = points[:max_runs]
    results = ResultsFile(out / "results.csv", columns_for(spec))
    todo = [p for p in points if p.index not in results.done]
    save_dir = None
    if save_runs:
        save_dir = out / "runs"
        save_dir.mkdir(exist_ok=True)
    scheduler = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    start = time.perf_counter()
    failed = 0
    done = len(points) - len(todo)
    try:
        for row in _execute(todo, base, str(spec.base_dir), None if save_dir is None
                            else str(save_dir), workers, scheduler):
            results.append(row)
            done += 1
            failed += row.get("status") != "ok"
            if progress is not None:
                progress(done, len(points), failed, time.perf_counter() - start,
                         done - (len(points) - len(todo)))
    finally:
        results.close()
        wall = time.perf_counter() - start
        report = SweepReport(total=len(points), ran=done - (len(points) - len(todo)),
                             skipped=len(points) - len(todo), failed=failed, wall_s=wall,
                             out=out)
        (out / "sweep.json").write_text(json.dumps({
            "name": spec.name, "experiment": spec.experiment if isinstance(
                spec.experiment, str) else "inline", "seed": spec.seed,
            "pathtrack_version": __version__, "runs": report.total, "ran": report.ran,
            "skipped": report.skipped, "failed": report.failed, "wall_s": wall,
            "runs_per_s": report.runs_per_s, "workers": workers,
            "scheduler": scheduler or ("in-process" if workers == 0 else "LocalCluster"),
            "sweep_file": spec.text,
        }, indent=2))
    return report


def _execute(points: Sequence[RunPoint], base: Mapping[str, Any], base_dir: str,
             save_dir: str | None, workers: int | None,
             scheduler: str | None) -> Iterable[dict[str, Any]]:
    """Yield the rows of these runs as they finish: in process, or on a Dask cluster."""
    if not points:
        return
    if workers == 0 and scheduler is None:
        for point in points:
            yield run_point(point, base, base_dir, save_dir)
        return
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        # on this machine only (no port open to the network); the scheduler's HTTP
        # server (health and metrics, no dashboard without bokeh) on a free local port,
        # not on 8787 (a second sweep then warned that the port was taken)
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0")
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise ConfigError(f"no Dask scheduler answers at {scheduler}: {exc}; start one "
                              "with `dask scheduler` (and `dask worker ADDRESS`)") from exc
    try:
        shared = client.scatter([dict(base)], broadcast=True)[0]
        futures = [client.submit(run_point, point, shared, base_dir, save_dir, pure=False)
                   for point in points]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


class TerminalProgress:
    """A tqdm bar on stderr: done/total, runs/s, ETA, and the failures so far.

    Call it as ``progress(done, total, failed, elapsed_s, ran)``; :meth:`close` at the end.
    """

    def __init__(self) -> None:
        self._bar = None

    def __call__(self, done: int, total: int, failed: int, elapsed: float, ran: int) -> None:
        from tqdm import tqdm

        if self._bar is None:
            self._bar = tqdm(total=total, initial=done - 1, unit="run", file=sys.stderr,
                             dynamic_ncols=True, mininterval=0.5)
        self._bar.set_postfix(failed=failed, refresh=False)
        self._bar.update(1)

    def close(self) -> None:
        """Finish the bar's line."""
        if self._bar is not None:
            self._bar.close()


# ------------------------------------------------------------------ report
def load_results(out: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Return the rows of ``OUT/results.csv`` with numbers parsed, in index order.

    Raises:
        ConfigError: If the folder holds no results.
    """
    path = Path(out) / "results.csv"
    if not path.is_file():
        raise ConfigError(f"{path} does not exist: run `pathtrack sweep FILE --out {out}` first")
    rows = []
    for row in csv.DictReader(path.open()):
        parsed: dict[str, Any] = {}
        for key, value in row.items():
            try:
                parsed[key] = float(value) if value not in ("", None) else None
            except ValueError:
                parsed[key] = value
        rows.append(parsed)
    return sorted(rows, key=lambda r: r["index"])


def _stats(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    errors = np.array([r["error_after_0.1s_mm"] for r in rows
                       if r.get("status") == "ok" and r.get("error_after_0.1s_mm") is not None])
    arrived = sum(r.get("end_reason") == "arrived" for r in rows)
    return {
        "runs": len(rows),
        "crashes": sum(r.get("status") != "ok" for r in rows),
        "arrived": arrived / len(rows) if rows else math.nan,
        "torque_violations": sum(int(r.get("torque_violations") or 0) for r in rows),
        "p50": float(np.percentile(errors, 50)) if errors.size else math.nan,
        "p95": float(np.percentile(errors, 95)) if errors.size else math.nan,
        "max": float(errors.max()) if errors.size else math.nan,
    }


def _groups(rows: Sequence[Mapping[str, Any]], column: str) -> list[tuple[str, list]]:
    """Rows grouped by an axis: by value for few values, else by quartile of the value."""
    values = [r.get(column) for r in rows]
    distinct = sorted({v for v in values if v is not None}, key=str)
    if len(distinct) <= 6 or not all(isinstance(v, float) for v in distinct):
        return [(str(v), [r for r in rows if r.get(column) == v]) for v in distinct]
    edges = np.quantile(np.array(distinct, dtype=float), [0.0, 0.25, 0.5, 0.75, 1.0])
    groups = []
    for lo, hi in itertools.pairwise(edges):
        last = hi == edges[-1]
        members = [r for r in rows if r.get(column) is not None
                   and lo <= r[column] and (r[column] <= hi if last else r[column] < hi)]
        groups.append((f"{lo:.4g}..{hi:.4g}", members))
    return groups


def report_table(out: str | os.PathLike[str]) -> str:
    """Return the report of a sweep's results: per controller, then per axis value, the
    runs, crashes, fraction arrived (at rest on the path), torque violations and the path
    error after the first 0.1 s (an initial offset is imposed, not tracked), p50 / p95 /
    max [mm]."""
    rows = load_results(out)
    axes = [c for c in (rows[0] if rows else {}) if c.startswith("axis:")
            and c != "axis:controller.kind"]
    controllers = sorted({str(r.get("controller")) for r in rows})
    header = (f"{'axis':28s} {'value':18s} {'controller':13s} {'runs':>5s} {'crash':>5s} "
              f"{'arrived':>7s} {'tau>lim':>7s} {'p50 mm':>8s} {'p95 mm':>8s} {'max mm':>8s}")
    lines = [header]

    def add(axis: str, value: str, subset: Sequence[Mapping[str, Any]]) -> None:
        for controller in controllers:
            mine = [r for r in subset if str(r.get("controller")) == controller]
            if not mine:
                continue
            s = _stats(mine)
            lines.append(f"{axis:28s} {value:18s} {controller:13s} {s['runs']:5d} "
                         f"{s['crashes']:5d} {s['arrived']:7.3f} {s['torque_violations']:7d} "
                         f"{s['p50']:8.3f} {s['p95']:8.3f} {s['max']:8.3f}")

    add("(all)", "", rows)
    for axis in axes:
        for value, subset in _groups(rows, axis):
            add(axis[5:], value, subset)
    return "\n".join(lines)


def report_figures(out: str | os.PathLike[str], folder: str | os.PathLike[str]) -> list[Path]:
    """Write PNG figures: the path error against each axis, and the proposed controller
    against the conventional one on the same draws. Returns the files written."""
    from pathtrack._optional import require

    require("plots")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in load_results(out) if r.get("status") == "ok"]
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    axes = [c for c in (rows[0] if rows else {}) if c.startswith("axis:")
            and isinstance(rows[0].get(c), float)]
    controllers = sorted({str(r.get("controller")) for r in rows})
    for axis in axes:
        fig, ax = plt.subplots(figsize=(6, 4))
        for controller in controllers:
            mine = [r for r in rows if str(r.get("controller")) == controller]
            ax.scatter([r[axis] for r in mine], [r["error_after_0.1s_mm"] for r in mine],
                       s=8, label=controller)
        ax.set_yscale("log")
        ax.set_xlabel(axis[5:])
        ax.set_ylabel("max path error after 0.1 s [mm]")
        ax.legend()
        fig.tight_layout()
        path = folder / f"error_vs_{axis[5:].replace('.', '_')}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    by_draw: dict[tuple, dict[str, float]] = {}
    for r in rows:
        key = (r["draw"], *(r[c] for c in r if c.startswith("axis:")
                            and c != "axis:controller.kind"))
        by_draw.setdefault(key, {})[str(r.get("controller"))] = r["error_after_0.1s_mm"]
    pairs = [(d["conventional"], d["proposed"]) for d in by_draw.values()
             if "conventional" in d and "proposed" in d]
    if pairs:
        fig, ax = plt.subplots(figsize=(5, 5))
        conv, prop = np.array(pairs).T
        ax.scatter(conv, prop, s=8)
        low = max(min(conv.min(), prop.min()), 1e-4)
        high = max(conv.max(), prop.max())
        ax.plot([low, high], [low, high], "k--", lw=0.8, label="equal error")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("conventional: max path error after 0.1 s [mm]")
        ax.set_ylabel("proposed: max path error after 0.1 s [mm]")
        ax.set_title("the same plants, run by run")
        ax.legend()
        fig.tight_layout()
        path = folder / "proposed_vs_conventional.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written
