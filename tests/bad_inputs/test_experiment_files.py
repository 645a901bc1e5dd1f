"""Bad experiment files and arguments through the CLI: exit 2, one line naming the field,
no traceback (issue 12's catalogue: the rows of its "tracebacks" and "silently wrong")."""

from __future__ import annotations

import re

import pytest

from pathtrack.cli import main
from tests._experiments import PAPER_TOML

FAST = "[planner]\ngrid_points = 150\n"

# (name, text added to / replaced in the paper's file, command, fragment of the message)
CASES = [
    ("grid_points string", '[planner]\ngrid_points = "1000"', None, "plan",
     "planner.grid_points: expected an integer"),
    ("grid_points float", "[planner]\ngrid_points = 10.5", None, "plan",
     "planner.grid_points: expected an integer"),
    ("grid_points 1e8", "[planner]\ngrid_points = 100000000", None, "plan",
     "from 2 to 200000, got 100000000"),
    ("sd_end nan", "[planner]\ngrid_points = 150\nsd_end = nan", None, "plan",
     "planner.sd_end: expected a finite number"),
    ("torque_scale string", '[planner]\ntorque_scale = "0.9"', None, "plan",
     "planner.torque_scale: expected a finite number"),
    ("q string", "", ('q = [-0.5, 1.2]', 'q = "elbow up"'), "plan", "start.q: expected a list"),
    ("q too short", "", ('q = [-0.5, 1.2]', "q = [0.1]"), "plan", "start.q"),
    ("radius string", "", ("radius = 0.1", 'radius = "0.1"'), "plan",
     "path.radius: expected a number"),
    ("kp string", FAST + '[controller]\nkp = "high"', None, "track", "[controller] kp must be"),
    ("kp negative", FAST + "[controller]\nkp = -1e4", None, "track",
     "[controller] kp must be >= 0"),
    ("kv matrix not psd", FAST + "[controller]\nkv = [[1.0, 0.0], [0.0, -2.0]]", None, "track",
     "[controller] kv must be >= 0"),
    ("ks negative", FAST + "[controller]\nks = -1.0", None, "track", "[controller] ks must be"),
    ("mass_scale string", FAST + '[plant]\nmass_scale = "1.2"', None, "track",
     "[plant] mass_scale must be a finite number"),
    ("x_offset string", FAST + '[initial]\nx_offset = "0.01"', None, "track",
     "[initial] x_offset must be a list"),
    ("seed string", FAST + '[run]\nseed = "3"', None, "track", "[run] seed must be an integer"),
    ("dt zero", FAST + "[run]\ndt = 0.0", None, "track", "[run] dt must be a control period"),
    ("dt negative", FAST + "[run]\ndt = -0.001", None, "track", "[run] dt must be"),
    ("dt nan", FAST + "[run]\ndt = nan", None, "track", "[run] dt must be a finite number"),
    ("dt 10 s", FAST + "[run]\ndt = 10.0", None, "track", "in (0, 0.1] s"),
    ("t_max negative", FAST + "[run]\nt_max = -1.0", None, "track",
     "[run] t_max must be a time limit > 0 s"),
    ("substeps zero", FAST + "[plant]\nsubsteps = 0", None, "track", "substeps"),
    ("substeps 2.5", FAST + "[plant]\nsubsteps = 2.5", None, "track",
     "[plant] substeps must be an integer"),
    ("noise negative", FAST + "[plant]\ntorque_noise_std = [-0.1, 0.1]", None, "track",
     "a standard deviation is >= 0"),
    ("unknown controller", FAST + '[controller]\nkind = "pid"', None, "track", "'pid'"),
    ("typo'd key", FAST + "[plant]\nmass_scael = 1.2", None, "track", "mass_scael"),
    ("toml syntax", "[planner\ngrid_points = 3", None, "plan", "not valid TOML"),
]


@pytest.mark.parametrize(("name", "extra", "replace", "command", "fragment"), CASES,
                         ids=[case[0] for case in CASES])
def test_a_bad_experiment_file_is_one_clear_line(tmp_path, capsys, name, extra, replace,
                                                 command, fragment):
    text = PAPER_TOML if replace is None else PAPER_TOML.replace(*replace)
    path = tmp_path / "bad.toml"
    path.write_text(text + "\n" + extra + "\n")
    args = [command, str(path)] + (["--quiet"] if command == "track" else [])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines[-1].startswith("pathtrack: error:"), err
    assert fragment in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]  # nothing written


@pytest.mark.parametrize("value", ["1", "-5", "0"])
def test_bad_grid_points_on_the_command_line(tmp_path, capsys, value):
    path = tmp_path / "paper.toml"
    path.write_text(PAPER_TOML)
    assert main(["plan", str(path), "--grid-points", value]) == 2
    assert f"--grid-points: expected an integer from 2 to 200000, got {value}" in \
        capsys.readouterr().err


def _planar2_urdf() -> str:
    from pathtrack.robot.loading import shipped_robots_dir

    return (shipped_robots_dir() / "planar2.urdf").read_text()


@pytest.mark.parametrize("bad", ["nan", "heavy", "inf"])
def test_a_urdf_with_a_non_numeric_mass_is_refused_naming_the_link(tmp_path, capsys, bad):
    text = _planar2_urdf()
    first = text.index('<mass value="') + len('<mass value="')
    end = text.index('"', first)
    (tmp_path / "arm.urdf").write_text(text[:first] + bad + text[end:])
    experiment = tmp_path / "arm.toml"
    experiment.write_text(PAPER_TOML.replace('name = "planar2"', 'urdf = "arm.urdf"\n'
                                             'tool_frame = "tool"'))
    assert main(["plan", str(experiment)]) == 2  # the urdf beside the TOML is found
    err = capsys.readouterr().err
    assert "Traceback" not in err and "not a finite number" in err and "link" in err
    line = text[:first].count("\n") + 1  # the <mass> element's line
    assert re.search(rf"arm\.urdf, line {line}: link 'link1' has mass '{bad}'", err), err


def test_a_relative_urdf_is_resolved_beside_the_experiment_file(tmp_path, capsys,
                                                                 monkeypatch):
    (tmp_path / "arms").mkdir()
    (tmp_path / "arms" / "arm.urdf").write_text(_planar2_urdf())
    experiment = tmp_path / "arms" / "arm.toml"
    experiment.write_text(PAPER_TOML.replace('name = "planar2"', 'urdf = "arm.urdf"\n'
                                             'tool_frame = "tool"') + FAST)
    monkeypatch.chdir(tmp_path)  # not the experiment's folder
    assert main(["plan", str(experiment)]) == 0
    assert "minimum time" in capsys.readouterr().out
