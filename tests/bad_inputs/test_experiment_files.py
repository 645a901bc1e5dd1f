"""Bad experiment files and arguments through the CLI: exit 2, one line naming the field,
no traceback (issue 12's catalogue: the rows of its "tracebacks" and "silently wrong")."""

from __future__ import annotations

import re

import pytest

from pathtrack.cli import main
from tests._experiments import PAPER_TOML

FAST = "[planner]\ngrid_points = 150\n"
ROBOT = 'name = "planar2"'

# (name, text added to / replaced in the paper's file, command, fragment of the message)
CASES = [
    # [planner]
    ("grid_points string", '[planner]\ngrid_points = "1000"', None, "plan",
     "planner.grid_points: expected an integer from 2 to 200000, got '1000'"),
    ("grid_points float", "[planner]\ngrid_points = 10.5", None, "plan",
     "planner.grid_points: expected an integer"),
    ("grid_points 1e8", "[planner]\ngrid_points = 100000000", None, "plan",
     "from 2 to 200000, got 100000000"),
    ("grid_points 1", "[planner]\ngrid_points = 1", None, "plan", "from 2 to 200000, got 1"),
    ("sd_end nan", "[planner]\ngrid_points = 150\nsd_end = nan", None, "plan",
     "planner.sd_end: expected a path velocity, a finite number >= 0, got nan"),
    ("sd_start negative", "[planner]\nsd_start = -1.0", None, "plan", "planner.sd_start"),
    ("torque_scale string", '[planner]\ntorque_scale = "0.9"', None, "plan",
     "planner.torque_scale: expected a fraction of the torque limits, a finite number in "
     "(0, 1], got '0.9'"),
    ("torque_scale 2", "[planner]\ntorque_scale = 2.0", None, "plan", "in (0, 1], got 2.0"),
    ("velocity_limits 1", "[planner]\nvelocity_limits = 1", None, "plan",
     "planner.velocity_limits: expected true or false"),
    ("planner typo", "[planner]\ngrid = 100", None, "plan", "planner: unknown keys ['grid']"),
    ("uncertainty typo", "[planner.uncertainty]\nmass = [1.0, 1.2]", None, "plan",
     "planner.uncertainty: unknown keys ['mass']"),
    ("uncertainty pair", "[planner.uncertainty]\nmass_scale = 1.2", None, "plan",
     "planner.uncertainty.mass_scale: expected a list of 2 finite numbers"),
    ("link_mass_scale", "[planner.uncertainty]\nlink_mass_scale = [1.0, 1.2]", None, "plan",
     "planner.uncertainty.link_mass_scale[0]: expected a pair [lo, hi] of mass factors"),
    # [start]
    ("q string", "", ('q = [-0.5, 1.2]', 'q = "elbow up"'), "plan",
     "start.q: expected a list of 2 finite numbers (the configuration), got 'elbow up'"),
    ("q too short", "", ('q = [-0.5, 1.2]', "q = [0.1]"), "plan", "start.q: expected a list of 2"),
    ("q nan", "", ('q = [-0.5, 1.2]', "q = [nan, 1.2]"), "plan", "start.q: expected a list"),
    # [robot]
    ("robot unknown", "", ('name = "planar2"', 'name = "planar9"'), "plan",
     "'planar9' is neither a robot name nor an existing URDF file"),
    ("robot name number", "", ('name = "planar2"', "name = 2"), "plan",
     "robot.name: expected a string, got 2"),
    ("robot name and urdf", "", ('name = "planar2"', 'name = "planar2"\nurdf = "a.urdf"'),
     "plan", "robot: give exactly one of name"),
    ("urdf missing", "", ('name = "planar2"', 'urdf = "missing.urdf"'), "plan",
     "missing.urdf' is neither a robot name nor an existing URDF file"),
    ("tool frame unknown", "", (ROBOT, ROBOT + '\ntool_frame = "hand"'), "plan",
     "frame 'hand' not found; frames: ["),
    ("tool frame number", "", (ROBOT, ROBOT + "\ntool_frame = 1"), "plan",
     "robot.tool_frame: expected a string, got 1"),
    ("torque limits string", "", (ROBOT, ROBOT + '\ntorque_limits = "2"'), "plan",
     "robot.torque_limits: expected a list of numbers"),
    ("torque limits zero", "", (ROBOT, ROBOT + "\ntorque_limits = [2.0, 0.0]"), "plan",
     "torque limits must be positive, got [2.0, 0.0] (joints ['joint2'])"),
    ("locked joint unknown", "", (ROBOT, ROBOT + '\nlocked_joints = ["elbow"]'), "plan",
     "joint 'elbow' to lock not found"),
    ("locked joints number", "", (ROBOT, ROBOT + "\nlocked_joints = 5"), "plan",
     "robot.locked_joints: expected a list of joint names"),
    ("package_dirs string", "", (ROBOT, ROBOT + '\npackage_dirs = "meshes"'), "plan",
     "robot.package_dirs: expected a list of strings"),
    ("robot typo", "", (ROBOT, ROBOT + "\ntool = 1"), "plan", "robot: unknown keys ['tool']"),
    # [path]
    ("radius string", "", ("radius = 0.1", 'radius = "0.1"'), "plan",
     "path.radius: expected a finite number, a list of numbers or true/false, got '0.1'"),
    ("radius nan", "", ("radius = 0.1", "radius = nan"), "plan", "path.radius: expected"),
    ("radius table", "", ("radius = 0.1", "radius = {a = 1}"), "plan", "path.radius: expected"),
    ("center ragged", "", ("center = [0.4, 0.0]", "center = [[0.4], 0.0]"), "plan",
     "path.center: expected"),
    ("s_range scalar", "", ("radius = 0.1", "radius = 0.1\ns_range = 6.28"), "plan",
     "path.s_range: expected [s0, sf], got 6.28"),
    ("path type unknown", "", ('type = "polar"', 'type = "ellipse"'), "plan",
     "path.type: expected one of ['cylindrical', 'frenet', 'heading', 'line', 'polar', 'pose', "
     "'spherical'], got 'ellipse'"),
    ("path typo", "", ("radius = 0.1", "radious = 0.1"), "plan",
     "path: unknown keys ['radious'] for type PolarCircle"),
    ("path missing", "", ("[path]", "[paths]"), "plan", "unknown keys ['paths']"),
    ("circle unreachable", "", ("radius = 0.1", "radius = 0.5"), "plan",
     "the point [0.9 0. ] is probably out of the arm's reach"),
    # [controller]
    ("kp string", FAST + '[controller]\nkp = "high"', None, "track",
     "controller.kp: expected a number >= 0, a list of numbers >= 0 (the diagonal) or a "
     "square list of rows (a positive semi-definite matrix), got 'high'"),
    ("kp negative", FAST + "[controller]\nkp = -1e4", None, "track",
     "controller.kp: expected a number >= 0"),
    ("kv matrix not psd", FAST + "[controller]\nkv = [[1.0, 0.0], [0.0, -2.0]]", None, "track",
     "controller.kv: expected"),
    ("ki nan", FAST + "[controller]\nki = nan", None, "track", "controller.ki: expected"),
    ("ks negative", FAST + "[controller]\nks = -1.0", None, "track",
     "controller.ks: expected a finite number >= 0, got -1.0"),
    ("unknown controller", FAST + '[controller]\nkind = "pid"', None, "track",
     "controller.kind: expected one of ['proposed', 'conventional', 'time_scaling'], got 'pid'"),
    ("compare string", FAST + '[controller]\ncompare = "conventional"', None, "track",
     "controller.compare: expected a list of"),
    ("correction string", FAST + '[controller]\ncorrection = "yes"', None, "track",
     "controller.correction: expected true, false or a [controller.correction] table"),
    # [plant]
    ("mass_scale string", FAST + '[plant]\nmass_scale = "1.2"', None, "track",
     "plant.mass_scale: expected a mass factor (1: the model's), a finite number > 0, "
     "got '1.2'"),
    ("mass_scale zero", FAST + "[plant]\nmass_scale = 0", None, "track",
     "plant.mass_scale: expected"),
    ("payload negative", FAST + "[plant]\npayload = -0.1", None, "track",
     "plant.payload: expected a mass [kg], a finite number >= 0, got -0.1"),
    ("payload_offset short", FAST + "[plant]\npayload_offset = [0.0, 0.0]", None, "track",
     "plant.payload_offset: expected a list of 3 finite numbers"),
    ("friction unknown", FAST + '[plant]\nfriction = "paper"', None, "track",
     "plant.friction: expected \"default\""),
    ("friction negative", FAST + "[plant]\nfriction_coulomb = [0.1, -0.1]", None, "track",
     "plant.friction_coulomb: expected a list of 2 finite numbers >= 0"),
    ("friction_scale negative", FAST + "[plant]\nfriction_scale = -1.0", None, "track",
     "plant.friction_scale: expected a finite number >= 0, got -1.0"),
    ("link errors bound", FAST + "[plant]\nlink_errors_seed = 1\nlink_errors_mass = 1.5",
     None, "track", "plant.link_errors_mass: expected a finite number in [0, 1), got 1.5"),
    ("link errors no seed", FAST + "[plant]\nlink_errors_mass = 0.1", None, "track",
     "plant.link_errors_mass needs plant.link_errors_seed"),
    ("substeps zero", FAST + "[plant]\nsubsteps = 0", None, "track",
     "plant.substeps: expected an integer >= 1, got 0"),
    ("substeps 2.5", FAST + "[plant]\nsubsteps = 2.5", None, "track",
     "plant.substeps: expected an integer >= 1, got 2.5"),
    ("noise negative", FAST + "[plant]\ntorque_noise_std = [-0.1, 0.1]", None, "track",
     "plant.torque_noise_std: expected a list of 2 finite numbers >= 0 [N m], got [-0.1, 0.1]"),
    ("typo'd key", FAST + "[plant]\nmass_scael = 1.2", None, "track",
     "plant: unknown keys ['mass_scael']"),
    ("plant not a table", FAST, ("\n[robot]", "plant = 3\n[robot]"), "track",
     "plant: expected a table ([plant]), got int 3"),
    # [initial] and [run]
    ("x_offset string", FAST + '[initial]\nx_offset = "0.01"', None, "track",
     "initial.x_offset: expected a list of finite numbers, got '0.01'"),
    ("sd string", FAST + '[initial]\nsd = "0"', None, "track", "initial.sd: expected"),
    ("seed string", FAST + '[run]\nseed = "3"', None, "track",
     "run.seed: expected an integer >= 0, got '3'"),
    ("dt zero", FAST + "[run]\ndt = 0.0", None, "track",
     "run.dt: expected a control period [s], a finite number in (0, 0.1], got 0.0"),
    ("dt negative", FAST + "[run]\ndt = -0.001", None, "track", "run.dt: expected"),
    ("dt nan", FAST + "[run]\ndt = nan", None, "track", "run.dt: expected a control period"),
    ("dt 10 s", FAST + "[run]\ndt = 10.0", None, "track", "in (0, 0.1], got 10.0"),
    ("t_max negative", FAST + "[run]\nt_max = -1.0", None, "track",
     "run.t_max: expected a time limit [s], a finite number > 0, got -1.0"),
    ("case number", FAST + "[run]\ncase = 1", None, "track", "run.case: expected a string"),
    # the file
    ("toml syntax", "[planner\ngrid_points = 3", None, "plan", "not valid TOML"),
    ("name number", "", ("\n[robot]", "name = 3\n[robot]"), "plan",
     "name: expected a string, got 3"),
    ("top-level typo", "", ("\n[robot]", "seed = 3\n[robot]"), "plan",
     "experiment: unknown keys ['seed']"),
]


@pytest.mark.parametrize(("name", "extra", "replace", "command", "fragment"), CASES,
                         ids=[case[0] for case in CASES])
def test_a_bad_experiment_file_is_one_clear_line(tmp_path, capsys, name, extra, replace,
                                                 command, fragment):
    assert replace is None or replace[0] in PAPER_TOML
    text = PAPER_TOML if replace is None else PAPER_TOML.replace(*replace)
    path = tmp_path / "bad.toml"
    path.write_text(text + "\n" + extra + "\n")
    args = [command, str(path)] + (["--quiet"] if command == "track" else [])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pathtrack: error:"), err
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


def test_a_line_beside_the_base_says_how_many_grid_points_it_needs(tmp_path, capsys):
    """The elbow folds near planar2's base: the torque varies too fast between 1000 nodes
    (it said "PathInequalities.lower is greater than upper at node 95"). The grid the
    message suggests plans."""
    path = tmp_path / "line.toml"
    path.write_text('[robot]\nname = "planar2"\n[path]\ntype = "line"\nstart = [0.3, 0.001]\n'
                    'end = [-0.3, 0.001]\n[start]\nq = [0.0, 0.5]\n')
    assert main(["plan", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    match = re.search(r"at s = 0\.29\d+ \(node 49\d\) the torque limits of 'joint1' .* use more "
                      r"grid points than 1000 \(planner\.grid_points or --grid-points\), about "
                      r"(\d+)$", err)
    assert match and len(err.splitlines()) == 1, err
    assert main(["plan", str(path), "--grid-points", match[1]]) == 0
