"""Bad robot input gets a clear error that names the problem."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import LimitsError, ModelError, ShapeError, load_robot
from pathtrack.robot import shipped_robots_dir

GOOD = (shipped_robots_dir() / "planar2.urdf").read_text()


def _write(tmp_path, text, name="arm.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_unknown_robot_name_lists_the_names():
    with pytest.raises(ModelError, match=r"'ur55' is neither a robot name.*'ur5'"):
        load_robot("ur55")


def test_malformed_xml_reports_the_line(tmp_path):
    lines = GOOD.splitlines()
    closing = max(i for i, line in enumerate(lines) if "</joint>" in line)
    del lines[closing]  # drop the closing tag of the last joint
    path = _write(tmp_path, "\n".join(lines))
    with pytest.raises(ModelError, match=r"line \d+: not well-formed XML: mismatched tag"):
        load_robot(path)


def test_missing_child_link_is_reported_by_the_urdf_parser(tmp_path):
    path = _write(tmp_path, GOOD.replace('<child link="link2"/>', '<child link="link9"/>'))
    with pytest.raises(ModelError, match=r"does not parse: .*link9"):
        load_robot(path)


def test_revolute_joint_without_limits_is_reported(tmp_path):
    text = GOOD.replace(
        '<limit lower="-6.283185307179586" upper="6.283185307179586" effort="1" velocity="50"/>',
        "",
    )
    assert text != GOOD
    with pytest.raises(ModelError, match=r"joint2.*does not specify limits"):
        load_robot(_write(tmp_path, text))


def test_negative_mass_is_rejected(tmp_path):
    text = GOOD.replace('<mass value="0.5"/>', '<mass value="-0.5"/>')
    with pytest.raises(ModelError, match=r"line \d+: link 'link2' has a negative mass, -0.5 kg"):
        load_robot(_write(tmp_path, text))


def test_unknown_tool_frame_lists_the_frames():
    with pytest.raises(ModelError, match=r"frame 'hand' not found; frames: \[.*'tool'"):
        load_robot("planar2", tool_frame="hand")


def test_unknown_joint_in_limits_lists_the_joints():
    expected = r"joint 'elbow' not found; joints: \['joint1', 'joint2'\]"
    with pytest.raises(ModelError, match=expected):
        load_robot("planar2", torque_limits={"elbow": 1.0})


def test_unknown_joint_to_lock_lists_the_joints():
    with pytest.raises(ModelError, match=r"joint 'joint3' to lock not found"):
        load_robot("planar2", locked_joints=["joint3"])


@pytest.mark.parametrize("limits", [[2.0, 0.0], [2.0, -1.0]])
def test_non_positive_torque_limit_is_rejected(limits):
    with pytest.raises(LimitsError, match="must be positive"):
        load_robot("planar2", torque_limits=limits)


def test_missing_effort_limit_is_rejected(tmp_path):
    text = GOOD.replace('effort="1"', 'effort="0"')
    with pytest.raises(LimitsError, match=r"joint 'joint2' has no usable torque limit"):
        load_robot(_write(tmp_path, text))


def test_torque_limits_of_the_wrong_shape():
    with pytest.raises(LimitsError, match=r"shape \(2,\) or \(2, 2\), got \(3,\)"):
        load_robot("planar2", torque_limits=[1.0, 2.0, 3.0])


def test_configuration_with_nan_or_wrong_shape(planar2):
    with pytest.raises(ShapeError, match="must be finite"):
        planar2.check_configuration([0.1, np.nan])
    with pytest.raises(ShapeError, match=r"shape \(2,\), got shape \(3,\)"):
        planar2.check_configuration([0.1, 0.2, 0.3])


def test_friction_of_the_wrong_shape(planar2):
    with pytest.raises(ShapeError, match="friction must have shape"):
        planar2.with_friction(np.ones(3))
