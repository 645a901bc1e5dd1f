"""metrics: path errors, completion, saturation and torque numbers on synthetic rollouts."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from pathtrack.arrays import frozen
from pathtrack.control.base import ControlStatus
from pathtrack.metrics import (
    RunSummary,
    max_path_error_after,
    path_coordinates,
    path_errors,
    summarize,
)
from pathtrack.paths import PathCoordinates, PolarCircle
from pathtrack.robot import OperationalSpace, load_robot, wrap_angle
from pathtrack.sim import Rollout

L1 = L2 = 0.3  # planar2 link lengths [m]
CENTER, RADIUS = np.array([0.4, 0.0]), 0.1
_ROBOTS: dict[str, object] = {}


def _robot(name="planar2"):
    if name not in _ROBOTS:
        _ROBOTS[name] = load_robot(name)
    return _ROBOTS[name]


def _ik_planar2(point):
    """Closed-form elbow-up inverse kinematics of planar2 for a point in the plane."""
    x, y = point
    c2 = (x * x + y * y - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    q2 = math.acos(c2)
    q1 = math.atan2(y, x) - math.atan2(L2 * math.sin(q2), L1 + L2 * math.cos(q2))
    return np.array([q1, q2])


def _rollout(q, *, dt=1e-3, tau=None, saturated=None, status=None, progress=None,
             finished=False):
    K, nq = q.shape
    return Rollout(
        t=dt * np.arange(K),
        q=q,
        v=np.zeros((K, nq)),
        tau_cmd=np.zeros((K, nq)) if tau is None else tau,
        tau=np.zeros((K, nq)) if tau is None else tau,
        saturated=np.zeros((K, nq), bool) if saturated is None else saturated,
        status=np.zeros(K, int) if status is None else status,
        progress=np.full(K, np.nan) if progress is None else progress,
        finished=finished,
    )


def _circle_run(offsets, turns=1.0):
    """planar2 configurations along circles of radius RADIUS + offset[k] about CENTER."""
    K = len(offsets)
    angles = np.linspace(0.0, 2 * math.pi * turns, K)
    points = CENTER + (RADIUS + np.asarray(offsets))[:, None] * np.column_stack(
        [np.cos(angles), np.sin(angles)]
    )
    return _rollout(np.array([_ik_planar2(p) for p in points]))


@settings(max_examples=10)
@given(offset=st.floats(-0.02, 0.02))
def test_known_radius_offset_gives_that_error_in_mm(offset):
    run = _circle_run(np.full(200, offset))
    summary = summarize(run, _robot(), PolarCircle(CENTER, RADIUS))
    assert summary.max_path_error_mm == pytest.approx(abs(offset) * 1e3, rel=1e-9, abs=1e-9)
    assert summary.rms_path_error_mm == pytest.approx(abs(offset) * 1e3, rel=1e-9, abs=1e-9)
    assert math.isnan(summary.max_orientation_error_deg)


def test_rms_and_max_of_a_varying_error():
    offsets = np.where(np.arange(100) < 50, 0.003, -0.001)  # 3 mm out, then 1 mm in
    run = _circle_run(offsets)
    coords = PolarCircle(CENTER, RADIUS)
    summary = summarize(run, _robot(), coords, OperationalSpace.PLANAR)
    assert summary.max_path_error_mm == pytest.approx(3.0, rel=1e-9)
    assert summary.rms_path_error_mm == pytest.approx(math.sqrt((9 + 1) / 2), rel=1e-9)
    # samples 50.. start at t = 0.05 s
    assert max_path_error_after(run, _robot(), coords, t0=0.05) == pytest.approx(1.0, rel=1e-9)
    assert max_path_error_after(run, _robot(), coords, t0=0.0) == pytest.approx(3.0, rel=1e-9)
    assert math.isnan(max_path_error_after(run, _robot(), coords, t0=1.0))


def test_path_coordinates_chain_s_past_a_full_turn():
    run = _circle_run(np.zeros(300), turns=1.5)
    p = path_coordinates(run, _robot(), PolarCircle(CENTER, RADIUS, s_range=(0, 4 * math.pi)))
    assert p.shape == (300, 2)
    assert np.all(np.diff(p[:, 1]) > 0)  # no jump back at pi or 2 pi
    assert p[-1, 1] == pytest.approx(3 * math.pi)
    assert_allclose(p[:, 0], RADIUS, rtol=0, atol=1e-12)


def test_completion_saturation_and_peak_torque():
    K = 10
    q = np.tile(_ik_planar2(CENTER + [RADIUS, 0.0]), (K, 1))
    status = np.full(K, int(ControlStatus.OK))
    status[7] = ControlStatus.FINISHED
    saturated = np.zeros((K, 2), bool)
    saturated[[1, 2, 5], 0] = True
    saturated[5, 1] = True
    tau = np.zeros((K, 2))
    tau[3] = [1.5, -0.9]  # limits +-2, +-1: ratios 0.75 and 0.9
    tau[4] = [-1.0, 0.2]
    run = _rollout(q, tau=tau, saturated=saturated, status=status, finished=True, dt=0.01)
    summary = summarize(run, _robot(), PolarCircle(CENTER, RADIUS))
    assert summary.completion_time_s == pytest.approx(0.07)
    assert summary.finished
    assert summary.saturated_fraction == pytest.approx(0.3)
    assert summary.peak_torque_ratio == pytest.approx(0.9)
    assert summary.simulated_time_s == pytest.approx(0.09)
    assert summary.n_samples == K
    unfinished = summarize(_rollout(q), _robot(), PolarCircle(CENTER, RADIUS))
    assert math.isnan(unfinished.completion_time_s) and not unfinished.finished
    assert unfinished.peak_torque_ratio == 0.0


def test_peak_torque_ratio_uses_the_limit_on_the_side_of_the_torque():
    """With limits [-2, 1] and [-1, 0.5] N m, -2 and 0.5 N m are each at their limit
    (a ratio against tau_max for negative torques would say 2)."""
    robot = load_robot("planar2", torque_limits=[[-2.0, 1.0], [-1.0, 0.5]])
    K = 4
    q = np.tile(_ik_planar2(CENTER + [RADIUS, 0.0]), (K, 1))
    tau = np.array([[-2.0, 0.5], [0.5, -0.5], [-1.0, 0.25], [0.0, 0.0]])
    summary = summarize(_rollout(q, tau=tau), robot, PolarCircle(CENTER, RADIUS))
    assert summary.peak_torque_ratio == pytest.approx(1.0)
    half = summarize(_rollout(q, tau=tau * 0.5), robot, PolarCircle(CENTER, RADIUS))
    assert half.peak_torque_ratio == pytest.approx(0.5)
    tau[1, 0] = 0.8  # 0.8 of the upper limit 1, but 0.4 of |tau_min| = 2
    tau[0] = [-1.0, 0.1]  # 0.5 and 0.2
    tau[2] = [0.0, -0.7]  # 0.7 of |tau_min| = 1, but 1.4 of tau_max = 0.5
    mixed = summarize(_rollout(q, tau=tau), robot, PolarCircle(CENTER, RADIUS))
    assert mixed.peak_torque_ratio == pytest.approx(0.8)


def test_to_dict_is_strict_json():
    summary = summarize(_circle_run(np.full(20, 0.001)), _robot(), PolarCircle(CENTER, RADIUS))
    data = summary.to_dict()
    assert data["completion_time_s"] is None and data["max_orientation_error_deg"] is None
    assert data["max_path_error_mm"] == pytest.approx(1.0)
    text = json.dumps(data, allow_nan=False)
    rebuilt = RunSummary(**{k: (math.nan if v is None else v) for k, v in json.loads(text).items()})
    assert rebuilt.to_dict() == data  # every field survives the JSON round trip


class _HeadingLine(PathCoordinates):
    """PLANAR_HEADING coordinates about the x axis: p = [y, wrap(phi), x] (for tests)."""

    def __init__(self, *, position_dim=None, nested=False):
        self.space = OperationalSpace.PLANAR_HEADING
        self.x_desired = frozen([0.0, 0.0])
        self.s_range = (-1.0, 1.0)
        if position_dim is not None:
            self.position_dim = position_dim
        if nested:  # like HeadingCoordinates: a planar position system inside
            self.position = PolarCircle(CENTER, RADIUS)

    def to_operational(self, p):
        return np.array([p[2], p[0], p[1]])

    def to_path(self, y, s_hint=None):
        return np.array([y[1], wrap_angle(y[2]), y[0]])

    def jacobian(self, p):
        raise NotImplementedError

    def drift(self, p, pd):
        raise NotImplementedError


@pytest.mark.parametrize("how", ["position_dim", "nested", "neither"])
def test_heading_systems_split_position_and_orientation(how):
    robot = _robot("planar3")
    rng = np.random.default_rng(4)
    q = np.array([robot.random_configuration(rng) for _ in range(30)])
    coords = _HeadingLine(position_dim=1 if how == "position_dim" else None,
                          nested=how == "nested")
    run = _rollout(q)
    y = np.array([robot.operational_point(qk, OperationalSpace.PLANAR_HEADING) for qk in q])
    position, orientation = path_errors(run, robot, coords)
    summary = summarize(run, robot, coords)
    if how == "neither":  # all of x counts as position
        assert orientation is None
        assert_allclose(position, np.hypot(y[:, 1], y[:, 2]), rtol=1e-12)
        assert math.isnan(summary.max_orientation_error_deg)
        return
    assert_allclose(position, np.abs(y[:, 1]), rtol=1e-12)
    assert_allclose(orientation, np.abs(y[:, 2]), rtol=1e-12)
    assert summary.max_path_error_mm == pytest.approx(np.abs(y[:, 1]).max() * 1e3)
    assert summary.max_orientation_error_deg == pytest.approx(np.degrees(np.abs(y[:, 2]).max()))


def test_metrics_reject_mismatched_inputs():
    run = _circle_run(np.zeros(5))
    with pytest.raises(ValueError, match="does not match"):
        path_coordinates(run, _robot(), PolarCircle(CENTER, RADIUS), OperationalSpace.POSITION)
    with pytest.raises(Exception, match="nq"):
        path_coordinates(run, _robot("planar3"), _HeadingLine())
    with pytest.raises(ValueError, match="declares 3 position components"):
        path_errors(_rollout(np.zeros((2, 3))), _robot("planar3"), _HeadingLine(position_dim=3))
    with pytest.raises(ValueError, match="empty"):
        summarize(_rollout(np.zeros((0, 2))), _robot(), PolarCircle(CENTER, RADIUS))


def test_times_count_from_the_first_sample_not_from_zero():
    """A rollout that starts at t = 0.5 s (a run resumed, a window of one): completion
    and simulated time are spans, not clock readings."""
    K = 10
    q = np.tile(_ik_planar2(CENTER + [RADIUS, 0.0]), (K, 1))
    status = np.full(K, int(ControlStatus.OK))
    status[7] = ControlStatus.FINISHED
    run = _rollout(q, status=status, finished=True, dt=0.01)
    late = dataclasses.replace(run, t=run.t + 0.5)
    summary = summarize(late, _robot(), PolarCircle(CENTER, RADIUS))
    assert summary.completion_time_s == pytest.approx(0.07)
    assert summary.simulated_time_s == pytest.approx(0.09)
