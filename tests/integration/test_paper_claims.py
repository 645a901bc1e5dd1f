"""The paper's Section V claims in closed loop on planar2 at 1 kHz, plan at the full limits.

Friction unknown to the controller, an initial error of 15 mm, no disturbance;
the proposed controller against the conventional computed-torque one, at the
default gains and at raised gains (the paper's last paragraph of Section V).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pathtrack import runs
from pathtrack.control.base import ControlStatus
from pathtrack.control.path_tracking import SpeedLaw
from pathtrack.experiment import load_experiment
from pathtrack.metrics import max_path_error_after
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings
from tests._experiments import planned


@pytest.fixture(scope="module")
def setup():
    return planned("paper", 1000)[1:]


@pytest.fixture(scope="module")
def results(setup):
    dynamics, plan = setup
    out = {}
    for spec in runs.paper_runs():
        gains = "default" if spec.gains == runs.DEFAULT_GAINS else "raised"
        out[(spec.case, spec.controller.value, gains)] = runs.run(spec, dynamics, plan)
    return out


def _after(result, setup, t0=0.1):
    dynamics, _ = setup
    return max_path_error_after(result.rollout, dynamics.robot, dynamics.coords, t0=t0)


def test_with_friction_the_proposed_method_stays_on_the_path(results, setup):
    """Measured: 0.014 mm and 0.875 s (1.153 x the plan's 0.7588 s: friction costs time);
    conventional 43.1 mm. Bounds: about 3 x the error, and the time within 1.2 x (eq 23
    with sd_n - sd in place of the squares took 1.231 s)."""
    _, plan = setup
    proposed = results[("friction", "proposed", "default")].summary
    conventional = results[("friction", "conventional", "default")].summary
    assert proposed.max_path_error_mm <= 0.05
    assert conventional.max_path_error_mm >= 20.0
    assert proposed.finished
    assert plan.duration < proposed.completion_time_s <= 1.2 * plan.duration


def test_initial_error_is_suppressed_within_0_1_s(results, setup):
    proposed = results[("initial_error", "proposed", "default")]
    conventional = results[("initial_error", "conventional", "default")]
    assert proposed.summary.max_path_error_mm == pytest.approx(15.0, abs=0.01)  # the start
    assert _after(proposed, setup) <= 0.05
    assert _after(conventional, setup) >= 50.0  # the conventional method expands the error
    assert proposed.summary.finished
    # measured 0.789 s, 1.040 x the plan: the time axis stretches while the error goes
    _, plan = setup
    assert plan.duration < proposed.summary.completion_time_s <= 1.1 * plan.duration


def test_undisturbed_run_is_on_the_path_and_takes_the_minimum_time(results, setup):
    _, plan = setup
    proposed = results[("nominal", "proposed", "default")].summary
    assert proposed.max_path_error_mm <= 0.05  # measured 0.013 mm
    assert proposed.finished
    assert abs(proposed.completion_time_s - plan.duration) <= 0.01 * plan.duration


@pytest.mark.parametrize("case", ["friction", "initial_error"])
def test_raising_the_gains_helps_the_proposed_and_hurts_the_conventional(results, setup, case):
    def error(controller, gains):
        result = results[(case, controller, gains)]
        return _after(result, setup, 0.1 if case == "initial_error" else 0.0)

    assert error("proposed", "raised") < error("proposed", "default")
    assert error("conventional", "raised") > error("conventional", "default")


def test_proposed_controller_never_commands_beyond_a_limit(results, setup):
    dynamics, _ = setup
    robot = dynamics.robot
    for (case, controller, gains), result in results.items():
        if controller != "proposed":
            continue
        tau = result.rollout.tau_cmd
        assert np.all(tau <= robot.tau_max * (1 + 1e-12)), (case, gains)
        assert np.all(tau >= robot.tau_min * (1 + 1e-12)), (case, gains)
        statuses = set(result.rollout.statuses)
        assert ControlStatus.FALLBACK not in statuses, (case, gains)
        assert result.summary.peak_torque_ratio <= 1.0 + 1e-9


def test_the_papers_speed_law_alone_leaves_the_path(setup, results):
    """Eq (23) alone, at full-limit plans, lifts sd above the controllable boundary."""
    dynamics, plan = setup
    spec = runs.RunSpec(case="nominal", speed_law=SpeedLaw.PAPER, gains=runs.DEFAULT_GAINS)
    paper_law = runs.run(spec, dynamics, plan).summary
    guarded = results[("nominal", "proposed", "default")].summary
    assert paper_law.max_path_error_mm > 10 * guarded.max_path_error_mm
    assert paper_law.max_path_error_mm > 1.0


def test_a_torque_margin_in_the_plan_lowers_the_error_at_raised_gains(setup):
    dynamics, plan = setup
    experiment = load_experiment("paper")
    margin_plan = MinTimePlanner(
        dynamics, PlannerSettings(grid_points=1000, torque_scale=0.95)
    ).plan(experiment.q_start)
    spec = [s for s in runs.paper_runs() if s.case == "friction"
            and s.controller is runs.ControllerKind.PROPOSED and s.gains == runs.RAISED_GAINS][0]
    with_margin = runs.run(spec, dynamics, margin_plan).summary
    full = runs.run(spec, dynamics, plan).summary
    assert with_margin.max_path_error_mm < 0.6
    assert with_margin.max_path_error_mm < full.max_path_error_mm
    assert margin_plan.duration > plan.duration


def test_reset_and_same_inputs_give_the_same_rollout(setup):
    dynamics, plan = setup
    spec = dataclasses.replace(runs.paper_runs()[0], t_max=0.3)
    first = runs.run(spec, dynamics, plan).rollout
    second = runs.run(spec, dynamics, plan).rollout
    np.testing.assert_array_equal(first.q, second.q)
    np.testing.assert_array_equal(first.tau, second.tau)


def test_the_papers_controller_on_its_model_alone_with_friction(setup):
    """Correction off: eq (23)'s speed law on the nominal model, against friction it
    does not know. Measured: 1.45 mm (the README's figure) and 1.086 s. With
    Ks (sd_n - sd) in place of Ks (sd_n^2 - sd^2) the run took 1.212 s (the model
    correction hides that bug: 0.875 s either way with it on)."""
    from pathtrack.control.estimation import CorrectionSettings

    dynamics, plan = setup
    spec = next(s for s in runs.paper_runs(controllers=(runs.ControllerKind.PROPOSED,),
                                           gains=(runs.DEFAULT_GAINS,), cases=("friction",)))
    result = runs.run(dataclasses.replace(spec, correction=CorrectionSettings(enabled=False)),
                      dynamics, plan)
    summary = result.summary
    assert summary.end_reason == "arrived"
    assert 1.0 < summary.max_path_error_mm <= 2.0
    assert 1.05 * plan.duration < summary.completion_time_s <= 1.12  # measured 1.086 s
