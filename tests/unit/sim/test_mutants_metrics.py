"""metrics: the parts the mutation run found untested (issue 15).

The first sample's s hint and the chaining of s in three coordinates, the wrapping of
orientation errors, the bounds of a declared position_dim, the space argument passed
on, the t0 window's first sample, and end_reason's numbers and edge cases.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from pathtrack.arrays import frozen
from pathtrack.control.path_tracking import Arrival
from pathtrack.dynamics import PathDynamics, solve_ik
from pathtrack.exceptions import ShapeError
from pathtrack.metrics import (
    end_reason,
    max_path_error_after,
    path_coordinates,
    path_errors,
    peak_torque_ratio,
    summarize,
)
from pathtrack.paths import HeadingCoordinates, PolarCircle
from pathtrack.robot import OperationalSpace
from tests.unit.sim.test_metrics import CENTER, RADIUS, _HeadingLine, _ik_planar2, _robot, _rollout

TWO_PI = 2.0 * math.pi
RULE = Arrival()  # end_reason's bounds: 1 mm, 0.01 rad/s


def _at_angle(angle, offset=0.0):
    """planar2 at ``angle`` on the circle of radius RADIUS + offset about CENTER."""
    return _ik_planar2(CENTER + (RADIUS + offset) * np.array([math.cos(angle), math.sin(angle)]))


# ------------------------------------------------------------------ path_coordinates
def test_the_first_hint_is_the_progress_of_the_first_sample():
    """s_range = (2 pi, 6 pi): the tool at angle 1 is at s = 1 + 2 pi, 1 + 4 pi or 1 + 6 pi.
    Without a finite lambda the first branch inside the range is taken; lambda_0 =
    (1 + 2 pi) / (4 pi) puts the hint s0 + lambda_0 (sf - s0) at 1 + 4 pi."""
    coords = PolarCircle(CENTER, RADIUS, s_range=(TWO_PI, 3 * TWO_PI))
    q = np.array([_at_angle(1.0), _at_angle(1.01)])
    no_hint = path_coordinates(_rollout(q), _robot(), coords)
    assert_allclose(no_hint[:, 1], [1.0 + TWO_PI, 1.01 + TWO_PI], rtol=0, atol=1e-12)
    lam0 = (1.0 + TWO_PI) / (2 * TWO_PI)
    hinted = path_coordinates(_rollout(q, progress=np.array([lam0, np.nan])), _robot(), coords)
    assert_allclose(hinted[:, 1], [1.0 + 2 * TWO_PI, 1.01 + 2 * TWO_PI], rtol=0, atol=1e-12)


def test_s_is_chained_in_three_coordinates():
    """planar3 on 1.5 turns of a circle with a heading, p = [r, heading error, s]: s (the
    last component, not the middle one) is the next hint, so it runs on past pi."""
    robot = _robot("planar3")
    coords = HeadingCoordinates(PolarCircle(CENTER, RADIUS, s_range=(0.0, 3 * math.pi)), 0.0)
    dyn = PathDynamics(robot, coords)
    s = np.linspace(0.0, 3 * math.pi, 40)
    q, qs = np.array([-0.6, 1.2, -0.6]), []
    for sk in s:
        q = solve_ik(dyn, float(sk), q, damped=True)
        qs.append(q)
    p = path_coordinates(_rollout(np.array(qs)), robot, coords)
    assert_allclose(p[:, 2], s, rtol=0, atol=1e-9)
    assert_allclose(p[:, :2], np.tile([RADIUS, 0.0], (40, 1)), rtol=0, atol=1e-9)


# ------------------------------------------------------------------ path_errors
def test_orientation_errors_are_wrapped_to_half_a_turn():
    """x_desired heading 3 rad and a tool heading of -3 rad: the error -6 rad is
    2 pi - 6 = 0.283 rad once wrapped."""
    robot = _robot("planar3")
    coords = _HeadingLine(position_dim=1)
    coords.x_desired = frozen([0.0, 3.0])
    q = np.array([[0.0, 0.0, -3.0], [0.0, 0.0, 2.5]])  # headings -3 and 2.5 rad
    _, orientation = path_errors(_rollout(q), robot, coords)
    assert_allclose(orientation, [TWO_PI - 6.0, 0.5], rtol=0, atol=1e-12)


@pytest.mark.parametrize("n_pos", [0, 2])
def test_position_dim_may_be_none_or_all_of_x(n_pos):
    """position_dim = 0: x is all orientation (zero position error); = m - 1: all position."""
    robot = _robot("planar3")
    q = np.array([[0.3, 0.8, -0.5], [0.1, 0.4, 0.2]])
    y = np.array([robot.operational_point(qk, OperationalSpace.PLANAR_HEADING) for qk in q])
    position, orientation = path_errors(_rollout(q), robot, _HeadingLine(position_dim=n_pos))
    if n_pos == 0:
        assert_allclose(position, [0.0, 0.0], rtol=0, atol=0)
        assert_allclose(orientation, np.hypot(y[:, 1], y[:, 2]), rtol=1e-12)
    else:
        assert orientation is None
        assert_allclose(position, np.hypot(y[:, 1], y[:, 2]), rtol=1e-12)


def test_bad_inputs_are_named():
    robot = _robot("planar3")
    with pytest.raises(ValueError, match=r"^_HeadingLine declares -1 position components but x "
                                         r"has 2$"):
        path_errors(_rollout(np.zeros((2, 3))), robot, _HeadingLine(position_dim=-1))
    with pytest.raises(ShapeError, match=r"^rollout has nv = 3 but robot 'planar2' has 2$"):
        peak_torque_ratio(_rollout(np.zeros((2, 3))), _robot())
    with pytest.raises(ValueError, match=r"^cannot summarize an empty rollout \(no samples\)$"):
        summarize(_rollout(np.zeros((0, 2))), _robot(), PolarCircle(CENTER, RADIUS))


def test_every_metric_checks_the_space_it_is_given():
    run = _rollout(np.array([_at_angle(0.0), _at_angle(1.0)]))
    coords = PolarCircle(CENTER, RADIUS)
    wrong = OperationalSpace.POSITION
    for call in (lambda: path_errors(run, _robot(), coords, wrong),
                 lambda: summarize(run, _robot(), coords, wrong),
                 lambda: max_path_error_after(run, _robot(), coords, wrong, t0=0.0)):
        with pytest.raises(ValueError, match="'position' does not match"):
            call()


def test_the_window_starts_with_the_sample_at_t0():
    """t >= t0: the sample at t0 itself (here the largest error, 3 mm) is in the window."""
    q = np.array([_at_angle(a, off) for a, off in ((0.0, 0.005), (0.5, 0.003), (1.0, 0.001))])
    run = _rollout(q, dt=0.25)
    coords = PolarCircle(CENTER, RADIUS)
    t0 = float(run.t[1])
    assert max_path_error_after(run, _robot(), coords, t0=t0) == pytest.approx(3.0, rel=1e-9)
    after = max_path_error_after(run, _robot(), coords, t0=float(np.nextafter(t0, 1.0)))
    assert after == pytest.approx(1.0, rel=1e-9)


# ------------------------------------------------------------------ end_reason
def _last(v_last, *, finished, metadata=None):
    """A 2-sample planar2 rollout with the last velocity ``v_last``."""
    run = _rollout(np.zeros((2, 2)), finished=finished, progress=np.array([0.5, 0.75]))
    v = np.zeros((2, 2))
    v[-1] = v_last
    return dataclasses.replace(run, v=v, metadata=metadata or {})


def test_arrival_bounds_are_inclusive():
    """Exactly at Arrival's path error and joint speed bounds still counts as arrived."""
    at_rest = _last([0.0, 0.0], finished=True)
    assert end_reason(at_rest, np.array([0.0, RULE.path_error])) == "arrived"
    at_speed = _last([0.0, -RULE.joint_speed], finished=True)
    assert end_reason(at_speed, np.array([0.0, 0.0])) == "arrived"
    assert end_reason(at_speed) == "arrived"  # no position errors: only the speed is checked
    assert end_reason(_last([0.0, 0.02], finished=True)) == (
        "finished moving: joints at up to 0.02 rad/s")


def test_end_reason_reports_the_error_in_mm():
    """9 mm (3 significant digits: a wrong factor of 1001 would read 9.01)."""
    off = end_reason(_last([0.0, 0.0], finished=True), np.array([0.0, 0.009]))
    assert off == "finished 9 mm off the path"
    stopped = end_reason(_last([0.5, -2.0], finished=False), np.array([0.0, 0.009]))
    assert stopped == ("time limit: stopped at t = 0.001 s with lambda = 0.75, "
                       "joint speed 2 rad/s, 9 mm off the path")
    assert end_reason(_last([0.5, -2.0], finished=False)) == (
        "time limit: stopped at t = 0.001 s with lambda = 0.75, joint speed 2 rad/s")
    stored = _last([0.5, -2.0], finished=False, metadata={"end_reason": "diverged"})
    assert end_reason(stored) == "diverged"


def test_a_run_out_of_time_names_its_orientation_error():
    """A pose path's arm can be on the path in position and held off it in orientation
    (xarm7's wrist by friction): the time-limit text gives both; an empty run says so."""
    stopped = _last([0.0, 0.001], finished=False)
    both = end_reason(stopped, np.array([0.0, 2.2e-6]), np.radians([0.0, 0.0939]))
    assert both == ("time limit: stopped at t = 0.001 s with lambda = 0.75, joint speed "
                    "0.001 rad/s, 0.0022 mm and 0.0939 deg off the path")
    assert end_reason(stopped, None, np.radians([0.0, 2.0])).endswith(", 2 deg off")
    empty = dataclasses.replace(stopped, t=stopped.t[:0], q=stopped.q[:0], v=stopped.v[:0],
                                tau_cmd=stopped.tau_cmd[:0], tau=stopped.tau[:0],
                                saturated=stopped.saturated[:0], status=stopped.status[:0],
                                progress=stopped.progress[:0])
    assert end_reason(empty) == "time limit: no samples"
    with pytest.raises(ShapeError, match="a rollout with no samples cannot be finished"):
        dataclasses.replace(empty, finished=True)

