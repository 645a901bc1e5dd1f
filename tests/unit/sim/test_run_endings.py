"""How a run ends: partial rollouts of a failing controller, and the summary's end fields."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pathtrack import runs
from pathtrack.control import path_tracking
from pathtrack.control.base import Controller, ControlOutput, ControlStatus, PlantState
from pathtrack.control.path_tracking import Arrival
from pathtrack.exceptions import KinematicsError, PathDomainError, SimulationDiverged
from pathtrack.metrics import end_reason, path_errors, summarize
from pathtrack.sim import Plant, simulate


class _FailsAfter(Controller):
    """Holds a small torque for ``k`` periods, then raises ``error``."""

    def __init__(self, k, error):
        self.k, self.error, self.calls = k, error, 0

    def reset(self, state):
        self.calls = 0

    def compute(self, state):
        if self.calls == self.k:
            raise self.error
        self.calls += 1
        return ControlOutput(tau=np.array([0.1, -0.05]), status=ControlStatus.OK,
                             progress=0.01 * self.calls, diagnostics={"calls": self.calls})


@pytest.fixture(scope="module")
def paper(paper_coarse):
    return paper_coarse


@pytest.mark.parametrize("error", [PathDomainError("the tool left the annulus", s=1.0),
                                   KinematicsError("singular at the elbow", s=2.0)],
                         ids=["domain", "kinematics"])
def test_a_failing_controller_leaves_its_partial_rollout(planar2, error):
    k, dt = 7, 2e-3
    start = PlantState(0.5, np.array([-0.5, 1.2]), np.zeros(2))
    with pytest.raises(SimulationDiverged, match=r"controller _FailsAfter failed at "
                                                 r"t = 0\.514 s: ") as info:
        simulate(Plant(planar2), _FailsAfter(k, error), start, dt=dt, t_max=1.0)
    exc = info.value
    assert exc.__cause__ is error and str(error) in str(exc)
    assert exc.t == pytest.approx(0.5 + k * dt)
    rollout = exc.rollout
    assert len(rollout) == k and not rollout.finished
    np.testing.assert_allclose(rollout.t, 0.5 + dt * np.arange(k), rtol=1e-12)
    np.testing.assert_allclose(rollout.progress, 0.01 * np.arange(1, k + 1))
    np.testing.assert_array_equal(rollout.diagnostics["calls"], np.arange(1, k + 1))
    np.testing.assert_array_equal(rollout.q[0], start.q)
    assert np.all(rollout.v[-1] != 0)  # the recorded states are the simulated ones
    assert rollout.metadata["controller"] == "_FailsAfter"


def test_other_errors_of_a_controller_are_not_wrapped(planar2):
    start = PlantState(0.0, np.array([-0.5, 1.2]), np.zeros(2))
    with pytest.raises(ZeroDivisionError):
        simulate(Plant(planar2), _FailsAfter(3, ZeroDivisionError("bug")), start, t_max=1.0)


def test_a_run_stopped_early_is_summarised_with_its_reason(paper, monkeypatch):
    dynamics, plan = paper
    compute = path_tracking.PathTrackingController.compute
    calls = []

    def failing(self, state):
        if len(calls) == 40:
            raise KinematicsError("the elbow stretched out")
        calls.append(state.t)
        return compute(self, state)

    monkeypatch.setattr(path_tracking.PathTrackingController, "compute", failing)
    result = runs.run(runs.RunSpec(case="nominal"), dynamics, plan)
    summary = result.summary
    assert not summary.finished and summary.n_samples == 40 == len(result.rollout)
    assert summary.end_reason.startswith(
        "stopped early: controller PathTrackingController failed at t = 0.04 s: ")
    assert summary.end_reason.endswith("the elbow stretched out")
    assert result.rollout.metadata["case"] == "nominal"
    assert summary.final_progress == result.rollout.progress[-1] > 0
    assert np.isnan(summary.completion_time_s)
    assert result.to_dict()["end_reason"] == summary.end_reason


def test_a_run_that_fails_at_once_raises(paper, monkeypatch):
    dynamics, plan = paper

    def failing(self, state):
        raise PathDomainError("nowhere near the path")

    monkeypatch.setattr(path_tracking.PathTrackingController, "compute", failing)
    with pytest.raises(SimulationDiverged, match="nowhere near the path"):
        runs.run(runs.RunSpec(case="nominal"), dynamics, plan)


# ------------------------------------------------------------------ summary
@pytest.fixture(scope="module")
def finished(paper):
    dynamics, plan = paper
    return runs.run(runs.RunSpec(case="nominal"), dynamics, plan)


def test_a_finished_run_has_arrived_at_rest_on_the_path(paper, finished):
    dynamics, _ = paper
    summary, rollout = finished.summary, finished.rollout
    rule = Arrival()
    assert summary.finished and summary.end_reason == "arrived"
    assert summary.arrival_joint_speed == float(np.max(np.abs(rollout.v[-1])))
    assert summary.arrival_joint_speed <= rule.joint_speed
    position, _ = path_errors(rollout, dynamics.robot, dynamics.coords)
    assert summary.final_path_error_mm == pytest.approx(position[-1] * 1e3, rel=1e-12)
    assert summary.final_path_error_mm <= rule.path_error * 1e3
    assert summary.final_progress == pytest.approx(1.0, abs=rule.s_tolerance)
    assert summary.completion_time_s == pytest.approx(summary.simulated_time_s)
    assert {"final_path_error_mm", "arrival_joint_speed", "final_progress",
            "end_reason"} <= set(summary.to_dict())
    # the final progress is the last sample's, not the furthest one
    progress = np.array(rollout.progress)
    progress[-10] = 1.002
    overshot = summarize(dataclasses.replace(rollout, progress=progress), dynamics.robot,
                         dynamics.coords)
    assert overshot.final_progress == progress[-1]


def test_a_run_cut_by_the_time_limit_says_where_it_was(paper):
    dynamics, plan = paper
    result = runs.run(runs.RunSpec(case="nominal", t_max=0.3), dynamics, plan)
    summary, rollout = result.summary, result.rollout
    assert not summary.finished
    lam = float(rollout.progress[-1])
    assert 0.05 < lam < 0.95 and summary.final_progress == lam
    speed = float(np.max(np.abs(rollout.v[-1])))
    assert summary.end_reason == (
        f"time limit: stopped at t = 0.3 s with lambda = {lam:.6g}, joint speed "
        f"{speed:.3g} rad/s, {summary.final_path_error_mm:.3g} mm off the path")


def test_a_controller_that_finishes_elsewhere_has_not_arrived(finished):
    rollout = finished.rollout
    position = np.zeros(len(rollout))
    assert end_reason(rollout, position) == "arrived"
    position[-1] = 2.5e-3
    assert end_reason(rollout, position) == "finished 2.5 mm off the path"
    v = np.array(rollout.v)
    v[-1] = [0.3, -0.02]
    moving = dataclasses.replace(rollout, v=v)
    assert end_reason(moving, np.zeros(len(rollout))) == \
        "finished moving: joints at up to 0.3 rad/s"
    # a stored reason of a stopped run is kept as it is
    stopped = dataclasses.replace(rollout, finished=False,
                                  metadata={**rollout.metadata, "end_reason": "stopped early: x"})
    assert end_reason(stopped) == "stopped early: x"
