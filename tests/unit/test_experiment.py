"""Experiment files: the shipped paper case parses; bad files get errors that name the key."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import ConfigError
from pathtrack.experiment import load_experiment
from tests._experiments import PAPER_TOML

PAPER = PAPER_TOML


def test_shipped_paper_experiment_is_the_papers_case():
    experiment = load_experiment("paper")
    assert experiment.robot.name == "planar2"
    np.testing.assert_array_equal(experiment.robot.tau_max, [2.0, 1.0])
    np.testing.assert_allclose(experiment.coords.path_point(0.0), [0.5, 0.0], atol=1e-15)
    assert experiment.coords.s_range == pytest.approx((0.0, 2 * np.pi))
    assert experiment.planner.grid_points == 1000


def _write(tmp_path, text):
    path = tmp_path / "exp.toml"
    path.write_text(text)
    return path


def test_unknown_key_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"planner: unknown keys \['grid'\]"):
        load_experiment(_write(tmp_path, PAPER + "[planner]\ngrid = 10\n"))


def test_unknown_path_type_lists_the_types(tmp_path):
    with pytest.raises(ConfigError, match=r"path.type: expected one of \[.*'polar'.*got 'ellipse'"):
        load_experiment(_write(tmp_path, PAPER.replace('"polar"', '"ellipse"')))


def test_unknown_path_parameter_lists_the_accepted_ones(tmp_path):
    text = PAPER.replace("radius = 0.1", "radius = 0.1\nradious = 0.2")
    with pytest.raises(ConfigError, match=r"unknown keys \['radious'\] for type PolarCircle; "
                                          r"accepted: .*'radius'"):
        load_experiment(_write(tmp_path, text))


def test_toml_syntax_error_is_reported(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_experiment(_write(tmp_path, PAPER + "[planner\n"))


def test_robot_errors_become_config_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"'planar9' is neither a robot name"):
        load_experiment(_write(tmp_path, PAPER.replace('"planar2"', '"planar9"')))


def test_missing_experiment_lists_the_shipped_ones():
    with pytest.raises(ConfigError, match=r"shipped: \[.*'paper'"):
        load_experiment("no-such-experiment")


def test_robot_table_locks_add_to_the_defaults_unless_told_otherwise(tmp_path):
    panda = PAPER.replace('name = "planar2"', 'name = "panda"\nlocked_joints = ["panda_joint3"]')
    panda = panda.replace("q = [-0.5, 1.2]\n", "")
    assert load_experiment(_write(tmp_path, panda)).robot.nv == 6
    exact = panda.replace("[path]", "keep_default_locks = false\n[path]")
    assert load_experiment(_write(tmp_path, exact)).robot.nv == 8


def test_keep_default_locks_must_be_a_bool(tmp_path):
    text = PAPER.replace("[path]", 'keep_default_locks = "no"\n[path]')
    with pytest.raises(ConfigError, match=r"robot.keep_default_locks: expected true or false"):
        load_experiment(_write(tmp_path, text))


def test_planner_velocity_limits_are_on_by_default_and_opt_out(tmp_path):
    assert load_experiment("paper").planner.velocity_limits is True
    off = load_experiment(_write(tmp_path, PAPER + "[planner]\nvelocity_limits = false\n"))
    assert off.planner.velocity_limits is False
    with pytest.raises(ConfigError, match=r"planner.velocity_limits: expected true or false"):
        load_experiment(_write(tmp_path, PAPER + "[planner]\nvelocity_limits = 2.0\n"))
