"""``pathtrack check`` and the URDF checks behind it: every problem at once, each with
its line, errors and warnings apart; load_robot refuses what makes the model wrong."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pathtrack.cli import main
from pathtrack.exceptions import ModelError
from pathtrack.robot import load_robot
from pathtrack.robot.check import check_urdf
from pathtrack.robot.loading import REGISTRY

#: A three-joint arm with one problem per element; ``#`` marks what the check must say.
BAD = """<?xml version="1.0"?>
<robot name="bad">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="l1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="2"/>
  </joint>
  <link name="l1">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.01"/>
    </inertial>
    <visual><geometry><mesh filename="package://nowhere/l1.stl"/></geometry></visual>
  </link>
  <joint name="j2" type="continuous">
    <parent link="l1"/>
    <child link="l2"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="l2"/>
  <joint name="j3" type="revolute">
    <parent link="l2"/>
    <child link="l3"/>
    <axis xyz="0 0 1"/>
    <limit lower="1" upper="-1" effort="1" velocity="1"/>
  </joint>
  <link name="l3">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="j4" type="prismatic">
    <parent link="l3"/>
    <child link="l4"/>
    <axis xyz="1 0 0"/>
  </joint>
  <link name="l4"/>
</robot>
"""

EXPECTED = [  # (the element's text, severity, what the message must say)
    ('<limit lower="-3"', "error", "joint 'j1' has no effort limit"),
    ('izz="0.01"', "error", "link 'l1' has an inertia that breaks the triangle inequality"),
    ("<mesh", "warning", "mesh 'package://nowhere/l1.stl' not found"),
    ('<joint name="j2"', "error", "joint 'j2' has no effort limit"),
    ('<joint name="j2"', "warning", "joint 'j2' (continuous) has no velocity limit"),
    ('<joint name="j2"', "warning", "joint 'j2' carries link 'l2', which has no mass"),
    ('<limit lower="1"', "error", "joint 'j3' has lower limit 1 above upper limit -1"),
    ('<joint name="j4"', "error", "joint 'j4' (prismatic) has no <limit>"),
    ('<joint name="j4"', "error", "joint 'j4' moves no mass"),
]


def _line_of(text: str, fragment: str) -> int:
    return text[:text.index(fragment)].count("\n") + 1


def test_check_reports_every_problem_with_its_line(tmp_path, capsys):
    path = tmp_path / "bad.urdf"
    path.write_text(BAD)
    assert main(["check", str(path)]) == 2
    out = capsys.readouterr().out.splitlines()
    found = [re.match(rf"{re.escape(str(path))}:(\d+): (error|warning): (.*)", line)
             for line in out[:-1]]
    assert all(found), out
    got = [(int(m[1]), m[2], m[3]) for m in found]
    assert len(got) == len(EXPECTED), got
    for line, severity, message in got:
        assert any(line == _line_of(BAD, fragment) and severity == kind
                   and message.startswith(start) for fragment, kind, start in EXPECTED), got
    assert out[-1] == f"{path}: URDF bad.urdf, 6 errors, 3 warnings"


@pytest.mark.parametrize(("original", "bad", "message"), [
    ('<mass value="0.5"/>', '<mass value="nan"/>', "link 'l3' has mass 'nan', not a finite"),
    ('<mass value="0.5"/>', '<mass value="-0.5"/>', "link 'l3' has a negative mass"),
    ('ixx="0.02" ixy="0"', 'ixx="0.02" ixy="0.05"', "link 'l3' has an inertia that is not "
                                                     "positive semi-definite"),
    ('iyy="0.02" iyz', 'iyy="x" iyz', "link 'l3' has inertia iyy='x', not finite"),
    ('<axis xyz="1 0 0"/>', '<axis xyz="0 0 0"/>', "joint 'j4' has axis '0 0 0'"),
    ('<child link="l4"/>', '<child link="l5"/>', "joint 'j4': its child link 'l5' is not defined"),
    ('<link name="l4"/>', '<link name="l3"/>', "link 'l3' is defined twice"),
])
def test_each_kind_of_error_is_named(tmp_path, original, bad, message):
    assert original in BAD
    path = tmp_path / "arm.urdf"
    path.write_text(BAD.replace(original, bad, 1))
    errors = [f for f in check_urdf(path) if f.severity == "error"]
    assert any(f.message.startswith(message) and f.line == _line_of(BAD, original)
               for f in errors), [f.format(path) for f in errors]


def test_load_refuses_a_wrong_model_but_not_what_the_user_can_supply(tmp_path):
    """An indefinite inertia: the model is wrong, load refuses. A zero effort limit
    (torque_limits can give it) or an inertia no body has but Pinocchio computes with
    (vendor URDFs such as pr2's have them): check reports it, load goes on."""
    arm = BAD.replace('velocity="2"/>', 'effort="2" velocity="2"/>')
    arm = arm[:arm.index('  <joint name="j2"')] + "</robot>\n"
    path = tmp_path / "arm.urdf"
    path.write_text(arm)
    assert [f.code for f in check_urdf(path)] == ["triangle", "mesh"]
    assert load_robot(path).nv == 1
    zero_effort = tmp_path / "zero_effort.urdf"
    zero_effort.write_text(arm.replace(' effort="2"', ' effort="0"'))
    assert [f.code for f in check_urdf(zero_effort) if f.severity == "error"] == [
        "limits", "triangle"]
    assert load_robot(zero_effort, torque_limits=[2.0]).tau_max.tolist() == [2.0]
    indefinite = tmp_path / "indefinite.urdf"
    indefinite.write_text(arm.replace('ixy="0" ixz="0" iyy="0.001"',
                                      'ixy="0.01" ixz="0" iyy="0.001"'))
    with pytest.raises(ModelError, match=r"indefinite\.urdf, line 13: link 'l1' has an "
                                         r"inertia that is not positive semi-definite"):
        load_robot(indefinite)


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_every_registry_robot_checks_clean(name, capsys):
    robot = load_robot(name)
    assert [f.format(robot.urdf_path) for f in
            check_urdf(robot.urdf_path, robot.package_dirs)] == []


def test_check_of_experiment_and_sweep_files(tmp_path, capsys):
    assert main(["check", "paper", "campaign_planar2"]) == 0
    out = capsys.readouterr().out
    assert "paper: experiment paper (robot planar2, 2 joints, 1 run), 0 errors" in out
    assert "campaign_planar2: sweep campaign_planar2" in out
    bad = tmp_path / "bad.toml"
    bad.write_text((Path(__file__).parents[2] / "src/pathtrack/experiments/paper.toml")
                   .read_text() + '\n[controller]\nkp = "high"\n')
    assert main(["check", str(bad)]) == 2
    out = capsys.readouterr().out
    assert "bad.toml: error: controller.kp: expected a number >= 0" in out
    assert out.strip().endswith("1 error, 0 warnings")
