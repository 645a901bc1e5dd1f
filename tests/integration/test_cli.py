"""The ``pathtrack`` command end to end: plan, demo, track, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pathtrack.cli import main
from tests._experiments import PAPER_TOML


def test_plan_writes_the_papers_duration_and_a_torque_check(tmp_path, capsys):
    out = tmp_path / "plan.json"
    plots = tmp_path / "plots"
    assert main(["plan", "paper", "--json", str(out), "--plots", str(plots)]) == 0
    data = json.loads(out.read_text())
    assert data["duration_s"] == pytest.approx(0.7588, abs=5e-4)
    assert data["grid_points"] == 1000
    assert data["peak_torque_ratio"] <= 1 + 1e-6
    assert data["peak_torque_ratio"] > 0.999  # the minimum-time plan saturates
    assert data["robot"]["name"] == "planar2"
    assert data["path"]["type"] == "polar"
    for name in ("fig03_path.png", "fig04a_path_velocity.png", "fig04bc_torques.png"):
        png = plots / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_demo_runs_the_nominal_case_and_writes_the_summaries(tmp_path, capsys):
    out = tmp_path / "demo.json"
    runs_dir = tmp_path / "runs"
    assert main(["demo", "--case", "nominal", "--json", str(out), "--save-runs",
                 str(runs_dir)]) == 0
    captured = capsys.readouterr()
    printed = captured.out
    # not a terminal: one progress line per run, no carriage-return counter
    assert "\r" not in captured.err and captured.err.count("\n") >= 4
    assert "nominal" in printed and "conventional" in printed
    data = json.loads(out.read_text())
    assert data["plan"]["duration_s"] == pytest.approx(0.7588, abs=5e-4)
    assert len(data["runs"]) == 4
    by_key = {(r["controller"], r["gains"]["kp"]): r for r in data["runs"]}
    proposed = by_key[("proposed", 10000.0)]
    # the demo table's nominal row (tests/data/paper_demo_table.txt): 0.013 mm, 0.004 mm
    # rms, 0.761 s, 20 % of the steps saturated, peak 1.0000; conventional 32.2 mm
    assert proposed["max_path_error_mm"] < 0.05 and proposed["finished"]
    assert by_key[("conventional", 10000.0)]["max_path_error_mm"] > 20
    assert proposed["rms_path_error_mm"] < proposed["max_path_error_mm"]
    assert proposed["completion_time_s"] == pytest.approx(0.761, abs=0.002)
    assert 0.1 < proposed["saturated_fraction"] < 0.3
    assert proposed["peak_torque_ratio"] == pytest.approx(1.0, abs=1e-4)
    from pathtrack.sim import Rollout

    saved = Rollout.load(runs_dir / "nominal_proposed_kp10000.npz")
    assert saved.finished and np.all(np.isfinite(saved.q))


def test_bad_experiment_file_is_a_clear_error_not_a_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nname = 'planar2'\n[path]\ntype = 'polar'\ncenter = [0.4, 0]\n"
                   "radius = 0.1\n[planner]\ngrid_points = 1\n")
    assert main(["plan", str(bad)]) == 2
    assert "planner.grid_points: expected an integer from 2 to" in capsys.readouterr().err


def test_unknown_robot_is_reported(capsys):
    assert main(["info", "nosuchbot"]) == 2
    assert "is neither a robot name nor an existing URDF file" in capsys.readouterr().err


def test_track_writes_one_page_per_run_and_an_index(tmp_path, capsys):
    out = tmp_path / "pages"
    assert main(["track", "planar3", "--quiet", "--html", str(out)]) == 0
    pages = sorted(p.name for p in out.glob("*.html"))
    assert pages == [f"friction_mass_error_{c}_kp10000.html"
                     for c in ("conventional", "proposed", "time_scaling")] + ["index.html"]
    html = (out / pages[1]).read_text()
    # no network: the viewer script is the one beside the pages, written once
    assert len(html) > 100_000 and '<script src="meshcat.min.js"></script>' in html
    assert '<script src="http' not in html and (out / "meshcat.min.js").is_file()
    # the table's columns line up under a case name longer than the default width
    lines = [line for line in capsys.readouterr().out.splitlines()
             if line.startswith(("case ", "friction_mass_error "))]
    header, rows = lines[0], lines[1:]
    assert len(rows) == 3
    at = header.index("controller")
    assert sorted(row[at:].split()[0] for row in rows) == [
        "conventional", "proposed", "time_scaling"]


def test_demo_runs_the_model_error_case(tmp_path, capsys):
    out = tmp_path / "demo.json"
    assert main(["demo", "--case", "model_error", "--quiet", "--json", str(out)]) == 0
    assert "model_error" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert [r["case"] for r in data["runs"]] == ["model_error"] * 4
    from pathtrack import __version__

    assert data["pathtrack_version"] == __version__
    plant = data["runs"][0]["plant"]  # what the arm really was: masses x 1.2, 0.1 kg
    assert plant["mass_scale"] == 1.2 and plant["payload"] == 0.1
    assert plant["disturbances"]["friction"]["coulomb"] == [0.2, 0.1]
    assert plant["substeps"] == 4  # automatic: the count the run took
    assert data["runs"][0]["dt"] == 1e-3 and data["runs"][0]["initial"]["sd"] == 0.0
    by_key = {(r["controller"], r["gains"]["kp"]): r for r in data["runs"]}
    for kp in (10000.0, 40000.0):
        proposed, conventional = by_key[("proposed", kp)], by_key[("conventional", kp)]
        assert proposed["finished"] and proposed["max_path_error_mm"] < 1.0
        assert conventional["max_path_error_mm"] > 10


_PLANAR3_MATRIX_GAINS = """
[robot]
name = "planar3"
tool_frame = "tool"
[path]
type = "heading"
heading = 0.0
[path.position]
type = "frenet"
waypoints = [[0.45, -0.15], [0.52, 0.0], [0.45, 0.12], [0.32, 0.16], [0.25, 0.05]]
[start]
q = [-0.6, 1.2, -0.6]
[planner]
grid_points = 200
[controller]
# (m - 1, m - 1) gains: the proposed controller's only (the conventional one's are (m, m))
kind = "proposed"
kp = [[1e4, 0.0], [0.0, 2e4]]
kv = [200.0, 300.0]
[run]
case = "matrix"
t_max = 0.2
"""


def test_track_with_matrix_gains(tmp_path, capsys):
    path = tmp_path / "matrix.toml"
    path.write_text(_PLANAR3_MATRIX_GAINS)
    runs_dir = tmp_path / "runs"
    assert main(["track", str(path), "--save-runs", str(runs_dir)]) == 0
    captured = capsys.readouterr()
    assert "Kp=[[10000,0],[0,20000]]" in captured.err  # the progress label
    rows = [line for line in captured.out.splitlines() if line.startswith("matrix ")]
    assert len(rows) == 1 and " 20000 " in rows[0]  # the largest entry
    assert [p.name for p in runs_dir.glob("matrix_*.npz")] == [
        "matrix_proposed_kp10000_0_0_20000.npz"]
    from types import SimpleNamespace

    from pathtrack._cli_play import _page_name
    from pathtrack.experiment import load_experiment
    from pathtrack.runs import specs_from_tables

    experiment = load_experiment(path)
    spec = specs_from_tables(experiment.tables, experiment.robot.nv)[0]
    assert _page_name(SimpleNamespace(spec=spec)) == "matrix_proposed_kp10000_0_0_20000.html"


_PAPER_COARSE = PAPER_TOML.replace(
    'name = "planar2"\n', 'name = "planar2"\ntorque_limits = [2.0, 1.0]\n'
) + "[planner]\ngrid_points = 200\n"


def test_plan_honours_the_planner_uncertainty_table(tmp_path, capsys):
    durations = {}
    for name, extra in (("nominal", ""),
                        ("robust", "[planner.uncertainty]\nmass_scale = [1.0, 1.3]\n"
                                   "payload = [0.0, 0.1]\n")):
        path = tmp_path / f"{name}.toml"
        path.write_text(_PAPER_COARSE + extra)
        out = tmp_path / f"{name}.json"
        assert main(["plan", str(path), "--json", str(out)]) == 0
        durations[name] = json.loads(out.read_text())["duration_s"]
    assert durations["nominal"] == pytest.approx(0.7588, abs=5e-3)
    # heavier arms need more time; the robust plan is within the limits of every one
    assert durations["robust"] > durations["nominal"] * 1.05


def test_demo_table_of_the_square_paper_arm_is_unchanged_to_every_printed_digit(capsys):
    """The redundant-arm code leaves the square case alone: the paper's demo table as it
    was printed before it landed (tests/data/paper_demo_table.txt)."""
    from pathlib import Path

    expected = (Path(__file__).resolve().parents[1] / "data"
                / "paper_demo_table.txt").read_text()
    assert main(["demo", "--quiet"]) == 0
    assert capsys.readouterr().out == expected


def test_demo_figures_are_numbered_as_the_papers_with_both_controllers(tmp_path, capsys):
    from PIL import Image

    plots = tmp_path / "figs"
    assert main(["demo", "--case", "friction", "--quiet", "--plots", str(plots)]) == 0
    names = sorted(p.name for p in plots.iterdir())
    assert names == sorted(f"fig{n}_friction_kp{kp}_{what}.png" for kp in ("10000", "40000")
                           for n, what in [("07", "paths"), ("08a", "path_velocity"),
                                           ("08bc", "torques")])
    # Fig. 7 is two panels, (a) proposed and (b) conventional, side by side.
    width, height = Image.open(plots / "fig07_friction_kp10000_paths.png").size
    assert width > 1.8 * height
