"""Core modules: survivors of the mutation run that change behaviour (issue 15).

PathDynamics' default condition bound and its finiteness check, end_reason's last
orientation error and summarize passing it on, the missing (None) entries of friction
and torque limits, and the fixed base's inertia left out of the inertia check.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pathtrack import LimitsError, PolarCircle, ShapeError, load_robot
from pathtrack.dynamics import PathDynamics
from pathtrack.metrics import end_reason, path_errors, summarize
from pathtrack.robot import RobotModel
from pathtrack.robot.model import check_inertias
from tests.unit.robot.test_mutants_model import LIMITS, _with_inertia
from tests.unit.sim.test_metrics import _HeadingLine, _robot, _rollout

CENTER, RADIUS = [0.4, 0.0], 0.1


# ------------------------------------------------------------------ path_dynamics
def test_the_default_condition_bound_is_1e8(planar2):
    """cond_max defaults to exactly 1e8 (the controller copies it into its own dynamics)."""
    dyn = PathDynamics(planar2, PolarCircle(CENTER, RADIUS))
    assert dyn.cond_max == 1e8
    assert PathDynamics(planar2, PolarCircle(CENTER, RADIUS), cond_max=50).cond_max == 50.0


def test_a_finite_state_is_not_rejected_as_non_finite(planar2):
    """ShapeError only for a NaN or inf entry: q and v of +-1e308 whose sums cancel are
    finite (q - v would overflow, q + v does not), so the state is computed."""
    dyn = PathDynamics(planar2, PolarCircle(CENTER, RADIUS))
    q, v = np.array([1e308, 1.2]), np.array([-1e308, -0.4])
    with np.errstate(all="ignore"):  # the huge speed overflows b, as it should
        state = dyn.state(q, v, None)
    assert np.all(np.isfinite(state.p)) and state.J.shape == (2, 2)
    with pytest.raises(ShapeError, match="^the joint state must be finite"):
        dyn.state(np.array([0.3, 1.2]), np.array([np.nan, 0.0]), None)


# ------------------------------------------------------------------ metrics
def test_the_time_limit_text_gives_the_last_orientation_error():
    """Three samples with orientation errors 0, 5 and 2 deg: the text names the last (2)."""
    run = _rollout(np.zeros((3, 2)), progress=np.array([0.25, 0.5, 0.75]))
    v = np.zeros((3, 2))
    v[-1] = [0.0, 0.001]
    run = dataclasses.replace(run, v=v)
    orientation = np.radians([0.0, 5.0, 2.0])
    assert end_reason(run, None, orientation) == (
        "time limit: stopped at t = 0.002 s with lambda = 0.75, joint speed 0.001 rad/s, 2 deg off"
    )
    both = end_reason(run, np.array([0.0, 0.004, 0.003]), orientation)
    assert both.endswith(", 3 mm and 2 deg off the path")


def test_summarize_reports_the_orientation_error_in_the_end_reason():
    """A heading system's run out of time: summary.end_reason has the last sample's
    position error in mm and orientation error in deg."""
    robot = _robot("planar3")
    rng = np.random.default_rng(4)
    q = np.array([robot.random_configuration(rng) for _ in range(5)])
    coords = _HeadingLine(position_dim=1)
    run = _rollout(q)
    position, orientation = path_errors(run, robot, coords)
    assert orientation is not None and math.degrees(orientation[-1]) > 1.0
    summary = summarize(run, robot, coords)
    expected = (
        f", {position[-1] * 1e3:.3g} mm and {math.degrees(orientation[-1]):.3g} deg off the path"
    )
    assert summary.end_reason.startswith("time limit: stopped at t = 0.004 s")
    assert summary.end_reason.endswith(expected)


# ------------------------------------------------------------------ robot model
def test_a_missing_friction_entry_is_reported_as_not_finite(planar2):
    """None in the friction (a value left out) becomes NaN: the ShapeError, no TypeError."""
    with pytest.raises(ShapeError, match="^friction must be finite$"):
        planar2.with_friction([None, 0.1])
    with pytest.raises(ShapeError, match="^friction must be finite$"):
        load_robot("planar2", friction=[[0.1, None], [0.0, 0.2]])


def test_a_missing_torque_limit_is_reported_as_not_usable():
    """None in the limits becomes NaN: a LimitsError naming the joint, no TypeError."""
    message = r"^joint 'joint1' has no usable torque limit \(effort = nan\)"
    with pytest.raises(LimitsError, match=message):
        load_robot("planar2", torque_limits=[None, 1.0])
    with pytest.raises(LimitsError, match=r"^joint 'joint2' has no usable torque limit"):
        load_robot("planar2", torque_limits=[[-1.0, 1.0], [-1.0, None]])


def test_the_fixed_base_inertia_is_not_checked(ur5):
    """The universe (joint 0) carries the fixed base's inertia (ur5: base_link's 4 kg),
    which never moves: a non-physical one there is not an error."""
    assert ur5.model.inertias[0].mass == pytest.approx(4.0)
    model = _with_inertia(mass=-1.0, joint=0)
    assert model.inertias[0].mass == -1.0
    check_inertias(model, "arm")  # no ModelError
    robot = RobotModel.from_pinocchio(model, torque_limits=LIMITS)
    assert robot.nv == 2 and robot.tau_max.tolist() == LIMITS
