"""Sweeps on Dask: the same rows in process, on a LocalCluster and on a real scheduler;
resume after an interruption; a failing run is a row."""

from __future__ import annotations

import csv
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pathtrack.exceptions import ConfigError
from pathtrack.sweep import load_sweep, run_sweep, sweep_from_dict

SMALL = {
    "name": "small",
    "experiment": "paper",
    "seed": 3,
    "draws": 2,
    "axes": {
        "controller.kind": ["proposed", "conventional"],
        "plant.mass_scale": {"distribution": "uniform", "low": 0.9, "high": 1.2},
        "planner.grid_points": [200],
    },
}


def _rows(out: Path) -> dict[str, dict[str, str]]:
    rows = list(csv.DictReader((out / "results.csv").open()))
    indices = [row["index"] for row in rows]
    assert len(indices) == len(set(indices))  # no duplicates
    return {row["index"]: {k: v for k, v in row.items() if k != "run_time_s"} for row in rows}


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "in_process"
    report = run_sweep(sweep_from_dict(SMALL), out, workers=0)
    assert (report.total, report.ran, report.failed) == (4, 4, 0)
    return _rows(out)


def test_points_are_seeded_and_compare_controllers_on_the_same_draws():
    points = sweep_from_dict(SMALL).points()
    assert [p.index for p in points] == [0, 1, 2, 3]
    # draw-major: both controllers see draw 0's plant first
    assert [p.params["controller.kind"] for p in points] == ["proposed", "conventional"] * 2
    assert points[0].params["plant.mass_scale"] == points[1].params["plant.mass_scale"]
    assert points[0].params["plant.mass_scale"] != points[2].params["plant.mass_scale"]
    assert points[0].seed == points[1].seed != points[2].seed
    again = sweep_from_dict(SMALL).points()
    assert [p.params for p in again] == [p.params for p in points]
    other = sweep_from_dict({**SMALL, "seed": 4}).points()
    assert other[0].params["plant.mass_scale"] != points[0].params["plant.mass_scale"]
    counted = sweep_from_dict({**SMALL, "axes": {
        "plant.payload": {"distribution": "loguniform", "low": 0.01, "high": 0.1, "count": 3},
        "controller.kind": ["proposed", "conventional"]}}).points()
    assert len(counted) == 2 * 3 * 2
    payloads = {p.params["plant.payload"] for p in counted}
    assert len(payloads) == 3 and all(0.01 <= v <= 0.1 for v in payloads)


def test_in_process_rows_hold_the_parameters_and_the_summaries(in_process):
    assert set(in_process) == {"0", "1", "2", "3"}
    for row in in_process.values():
        assert row["status"] == "ok" and row["torque_violations"] == "0"
        assert 0.9 <= float(row["axis:plant.mass_scale"]) <= 1.2
    assert {row["controller"] for row in in_process.values()} == {"proposed", "conventional"}
    proposed = [float(r["max_path_error_mm"]) for r in in_process.values()
                if r["controller"] == "proposed"]
    conventional = [float(r["max_path_error_mm"]) for r in in_process.values()
                    if r["controller"] == "conventional"]
    assert max(proposed) < min(conventional)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_local_cluster_gives_the_same_rows(tmp_path, in_process, workers):
    run_sweep(sweep_from_dict(SMALL), tmp_path, workers=workers)
    assert _rows(tmp_path) == in_process


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_a_real_scheduler_and_workers_give_the_same_rows(tmp_path, in_process):
    from distributed import Client

    dask = str(Path(sys.executable).with_name("dask"))
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port",
                                  str(port), "--no-dashboard"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        worker = subprocess.Popen([dask, "worker", address, "--nworkers", "2", "--nthreads",
                                   "1", "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(address, timeout="5s") as client:
                    client.wait_for_workers(2, timeout=60)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        run_sweep(sweep_from_dict(SMALL), tmp_path, scheduler=address)
        assert _rows(tmp_path) == in_process
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.terminate()
                process.wait(timeout=30)


def test_an_interrupted_sweep_resumes_without_duplicates_or_lost_rows(tmp_path, in_process):
    spec = sweep_from_dict(SMALL)
    first = run_sweep(spec, tmp_path, workers=0, max_runs=2)
    assert first.ran == 2
    # a kill in the middle of a row: the half-written line is dropped, the run redone
    with (tmp_path / "results.csv").open("a") as handle:
        handle.write("2,1,457190280,proposed,ok,arr")
    second = run_sweep(spec, tmp_path, workers=0)
    assert (second.skipped, second.ran) == (2, 2)
    assert _rows(tmp_path) == in_process
    third = run_sweep(spec, tmp_path, workers=0)
    assert (third.skipped, third.ran) == (4, 0)


def test_a_run_that_raises_is_a_row_with_its_error(tmp_path):
    spec = sweep_from_dict({**SMALL, "draws": 1, "axes": {
        "controller.kind": ["proposed", "no_such_controller"],
        "planner.grid_points": [200]}})
    report = run_sweep(spec, tmp_path, workers=0)
    assert (report.ran, report.failed) == (2, 1)
    rows = _rows(tmp_path)
    assert rows["0"]["status"] == "ok"
    assert rows["1"]["status"] == "error" and rows["1"]["error_type"] == "ConfigError"
    assert "no_such_controller" in rows["1"]["error"]


def test_the_base_experiment_may_be_inline(tmp_path, in_process):
    """The paper's tables inline in the sweep file give the same rows as naming it."""
    from pathtrack.experiment import load_experiment

    tables = dict(load_experiment("paper").tables)
    spec = sweep_from_dict({**SMALL, "experiment": tables})
    run_sweep(spec, tmp_path, workers=0)
    assert _rows(tmp_path) == in_process
    with pytest.raises(ConfigError, match=r"\[robot\]|robot"):
        run_sweep(sweep_from_dict({**SMALL, "experiment": {"path": tables["path"]}}),
                  tmp_path / "bad", workers=0)


def test_bad_sweep_files_are_clear_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"neither a file nor a shipped sweep"):
        load_sweep("no_such_sweep")
    with pytest.raises(ConfigError, match=r"'table.key'"):
        sweep_from_dict({**SMALL, "axes": {"mass_scale": [1.0]}})
    with pytest.raises(ConfigError, match=r"unknown distribution 'gauss'"):
        sweep_from_dict({**SMALL, "axes": {"plant.mass_scale": {"distribution": "gauss"}}})
    with pytest.raises(ConfigError, match=r"draws must be an integer >= 1"):
        sweep_from_dict({**SMALL, "draws": 0})
    (tmp_path / "out").write_text("a file")
    with pytest.raises(ConfigError, match=r"is a file"):
        run_sweep(sweep_from_dict(SMALL), tmp_path / "out", workers=0)


def test_the_command_runs_a_sweep_file_and_reports_it(tmp_path, capsys):
    import tomllib

    from pathtrack.cli import main

    text = "\n".join([
        'name = "cli"', 'experiment = "paper"', "seed = 3", "draws = 2", "[axes]",
        '"controller.kind" = ["proposed", "conventional"]',
        '"plant.mass_scale" = { distribution = "uniform", low = 0.9, high = 1.2 }',
        '"planner.grid_points" = [200]'])
    assert tomllib.loads(text)["draws"] == 2
    sweep_file = tmp_path / "cli.toml"
    sweep_file.write_text(text)
    out = tmp_path / "out"
    assert main(["sweep", str(sweep_file), "--out", str(out), "--workers", "0",
                 "--max-runs", "3"]) == 0
    printed = capsys.readouterr()
    assert "cli: 3 runs" in printed.out and "0 failed" in printed.out
    # progress (tqdm): done/total, runs/s, ETA, failures
    assert "3/3" in printed.err and "run/s" in printed.err and "failed=0" in printed.err
    assert len(_rows(out)) == 3
    assert main(["sweep", "report", str(out), "--out", str(tmp_path / "figs")]) == 0
    table = capsys.readouterr().out
    lines = [line for line in table.splitlines() if line.startswith("(all)")]
    assert len(lines) == 2  # one line per controller
    proposed = next(line for line in lines if "proposed" in line).split()
    conventional = next(line for line in lines if "conventional" in line).split()
    assert proposed[2:5] == ["2", "0", "1.000"]  # runs, crashes, arrived
    assert float(proposed[-1]) < float(conventional[-2])  # max < the other's p95
    assert (tmp_path / "figs" / "proposed_vs_conventional.png").is_file()
    assert (tmp_path / "figs" / "error_vs_plant_mass_scale.png").is_file()
    assert main(["sweep", str(sweep_file)]) == 2  # no --out: a clear error
    assert "needs --out" in capsys.readouterr().err
    assert main(["sweep", "report", str(tmp_path / "nothing")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_axes_of_every_kind_reach_the_run(tmp_path):
    """Gains, a robust plan's uncertainty set, the QP solver, the initial state, noise,
    per-link errors and another experiment file, each as an axis; every run finishes."""
    spec = sweep_from_dict({
        "name": "kinds", "experiment": "paper", "seed": 5, "draws": 1,
        "axes": {
            "experiment": ["paper"],
            "planner.grid_points": [200],
            "controller.kp": [1e4, 4e4],
            "controller.solver": ["osqp"],
            "planner.uncertainty": [{"mass_scale": [0.9, 1.2]}],
            "initial.x_offset": {"distribution": "normal", "mean": 0.0, "std": 0.005},
            "initial.sd": [0.5],
            "plant.torque_noise_std": [[0.02, 0.01]],
            "plant.link_errors_mass": [0.2],
        },
    })
    report = run_sweep(spec, tmp_path, workers=0, save_runs=True)
    assert (report.ran, report.failed) == (2, 0)
    rows = _rows(tmp_path)
    assert [rows[i]["axis:controller.kp"] for i in ("0", "1")] == ["10000.0", "40000.0"]
    assert rows["0"]["axis:planner.uncertainty"] == rows["1"]["axis:planner.uncertainty"]
    for row in rows.values():
        assert row["status"] == "ok" and row["end_reason"] == "arrived", row["error"]
        assert float(row["error_after_0.1s_mm"]) < 1.0
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["run_0.npz", "run_1.npz"]
    # the robust plan (masses x 0.9 to x 1.2) is slower than the nominal 0.7588 s: the
    # set reached the planner
    assert all(float(row["plan_duration_s"]) > 0.78 for row in rows.values())


def test_ctrl_c_leaves_a_valid_results_file_and_the_rerun_completes(tmp_path):
    import signal

    sweep_file = tmp_path / "long.toml"
    sweep_file.write_text("\n".join([
        'name = "long"', 'experiment = "paper"', "seed = 1", "draws = 30", "[axes]",
        '"planner.grid_points" = [200]',
        '"plant.mass_scale" = { distribution = "uniform", low = 0.9, high = 1.1 }']))
    out = tmp_path / "out"
    command = [str(Path(sys.executable).with_name("pathtrack")), "sweep", str(sweep_file),
               "--out", str(out), "--workers", "0", "--quiet"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if (out / "results.csv").is_file() and len(_rows(out)) >= 3:
            break
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "rerun the same command to resume" in err
    partial = _rows(out)
    assert 3 <= len(partial) < 30
    finished = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr
    assert f"{len(partial)} already done" in finished.stdout
    rows = _rows(out)
    assert sorted(int(i) for i in rows) == list(range(30))
    assert all(rows[i] == partial[i] for i in partial)  # nothing lost or changed
