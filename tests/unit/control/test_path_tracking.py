"""The proposed controller step by step: eq (20) realised, eq (23) guards, QP fallback."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pathtrack import SimulationDiverged, SolverError, runs
from pathtrack.control._lookup import ProfileLookup
from pathtrack.control.base import ControlStatus, PlantState
from pathtrack.control.gains import TrackingGains
from pathtrack.control.path_tracking import (
    PathTrackingController,
    final_braking_start,
    sdd_command,
)
from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import load_experiment
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings
from tests._experiments import planned


@pytest.fixture(scope="module")
def paper():
    return planned("paper", 500)[1:]


def _realised_steps(dynamics, plan, gains, *, stride, speed, seed):
    """Yield ``(ps, pdd, tau)`` at perturbed states along the plan where the controller's
    xdd_c is realised (status OK or SATURATED): ``pdd`` is what the plant's p does."""
    robot = dynamics.robot
    controller = PathTrackingController(dynamics, plan.profile, gains)
    rng = np.random.default_rng(seed)
    for k in range(0, len(plan.profile.s) - 1, stride):
        q = robot.integrate(plan.joint_path.q[k], rng.normal(scale=1e-4, size=robot.nv))
        v = plan.joint_path.dq[k] * speed * np.sqrt(plan.profile.x[k]) + rng.normal(
            scale=1e-3, size=robot.nv)
        state = PlantState(t=0.0, q=q, v=v)
        controller.reset(state)
        out = controller.compute(state)
        if out.status in (ControlStatus.OK, ControlStatus.SATURATED):
            ps = dynamics.state(q, v, None)
            yield ps, ps.J @ robot.forward_dynamics(q, v, out.tau) + ps.Jdot_v, out.tau


def test_realisable_xdd_c_is_exactly_what_the_arm_does(paper):
    """Where eq (22) leaves an sdd interval, the plant's x accelerates by xdd_c of eq (20)."""
    dynamics, plan = paper
    robot = dynamics.robot
    gains = runs.DEFAULT_GAINS
    checked = 0
    for ps, pdd, tau in _realised_steps(dynamics, plan, gains, stride=25, speed=0.5, seed=0):
        xdd_c = gains.kp * (dynamics.coords.x_desired - ps.x) - gains.kv * ps.xd
        np.testing.assert_allclose(pdd[:-1], xdd_c, rtol=1e-7, atol=1e-7)
        assert np.all(tau <= robot.tau_max) and np.all(tau >= robot.tau_min)
        checked += 1
    assert checked >= 10


def test_a_failing_qp_falls_back_to_a_safe_command_and_says_so(paper, monkeypatch):
    dynamics, plan = paper
    spec = [s for s in runs.paper_runs() if s.case == "initial_error"
            and s.controller is runs.ControllerKind.PROPOSED][0]
    spec = dataclasses.replace(spec, t_max=0.2)

    def broken(self, xdd_c, reachable):
        raise SolverError("simulated solver failure")

    monkeypatch.setattr("pathtrack.control.projection.Projector.project", broken)
    result = runs.run(spec, dynamics, plan)
    statuses = result.rollout.statuses
    assert ControlStatus.FALLBACK in statuses
    robot = dynamics.robot
    assert np.all(result.rollout.tau_cmd <= robot.tau_max * (1 + 1e-12))
    assert np.all(result.rollout.tau_cmd >= robot.tau_min * (1 + 1e-12))
    # the safe command still pulls the arm onto the path: from the imposed 15 mm to
    # 0.043 mm after 0.15 s (measured; bound with a margin of about 2)
    assert result.summary.max_path_error_mm == pytest.approx(15.0, abs=0.01)
    from pathtrack.metrics import max_path_error_after

    assert max_path_error_after(result.rollout, robot, dynamics.coords, t0=0.15) < 0.1


def test_osqp_works_and_keeps_the_torques_within_the_limits(paper):
    dynamics, plan = paper
    spec = [s for s in runs.paper_runs() if s.case == "initial_error"
            and s.controller is runs.ControllerKind.PROPOSED and s.gains == runs.DEFAULT_GAINS][0]
    daqp = runs.run(spec, dynamics, plan).summary
    osqp = runs.run(dataclasses.replace(spec, solver="osqp"), dynamics, plan).summary
    assert osqp.finished and osqp.peak_torque_ratio <= 1 + 1e-9
    assert osqp.max_path_error_mm == pytest.approx(daqp.max_path_error_mm, rel=1e-3)
    assert osqp.completion_time_s == pytest.approx(daqp.completion_time_s, abs=0.005)


def test_eq_23_drives_a_backwards_arm_forwards(paper):
    _, plan = paper
    lookup = ProfileLookup(plan.profile)
    s_brake = final_braking_start(plan.profile)
    s = 2.0
    sd_n = lookup.sd(s)
    ahead = sdd_command(lookup, s, 1.5 * sd_n, 20.0, s_brake)
    backwards = sdd_command(lookup, s, -1.5 * sd_n, 20.0, s_brake)
    assert ahead < lookup.sdd(s) < backwards  # plain sd^2 would brake the backwards arm too


def test_final_braking_never_stops_short_of_the_end(paper):
    _, plan = paper
    lookup = ProfileLookup(plan.profile)
    s_brake = final_braking_start(plan.profile)
    assert s_brake > 5.0  # the paper's plan brakes over its last radian or so
    s = lookup.sf - 0.01  # on the last stretch, a little slower than the nominal
    slow = 0.9 * lookup.sd(s)
    sdd = sdd_command(lookup, s, slow, 20.0, s_brake)
    plain = lookup.sdd(s) + 20.0 * (lookup.sd(s) ** 2 - slow**2)  # eq (23) alone
    assert plain < sdd < 0
    assert s + slow**2 / (2 * -plain) < lookup.sf  # eq (23) alone would stop short
    # constant deceleration at sdd from (s, slow) stops at or beyond sf
    assert s + slow**2 / (2 * -sdd) >= lookup.sf - 1e-12
    assert sdd > lookup.sdd(s)  # gentler than the nominal's full deceleration


@pytest.mark.parametrize("coupled", [False, True], ids=["diagonal", "coupled"])
def test_gain_matrices_act_as_matrices_in_eq_20(coupled):
    """planar3 (two normal components): x accelerates by Kp (x_d - x) - Kv xd exactly,
    with diagonal gains (applied on floats) and with coupled matrices, not symmetric
    (a transposed Kv or Kp would pass with symmetric ones)."""
    experiment = load_experiment("planar3")
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=300)).plan(experiment.q_start)
    if coupled:
        Kp, Kv = np.array([[1e4, 3e3], [0.0, 2e4]]), np.array([[200.0, 60.0], [0.0, 300.0]])
    else:
        Kp, Kv = np.diag([1e4, 2e4]), np.diag([200.0, 300.0])
    gains = TrackingGains(kp=Kp, kv=Kv, ki=0.0)
    checked = 0
    for ps, pdd, _ in _realised_steps(dynamics, plan, gains, stride=15, speed=0.3, seed=1):
        expected = Kp @ (dynamics.coords.x_desired - ps.x) - Kv @ ps.xd
        np.testing.assert_allclose(pdd[:-1], expected, rtol=1e-7, atol=1e-6)
        checked += 1
    assert checked >= 8


def test_a_torque_beyond_the_limits_is_an_error_not_a_clipped_command(paper, monkeypatch):
    """If eq (22)'s interval were wrong, the step raises instead of clipping silently."""
    dynamics, plan = paper
    monkeypatch.setattr("pathtrack.control.path_tracking.interval_from_torques",
                        lambda *args: (1e6, 1e6))
    controller = PathTrackingController(dynamics, plan.profile, runs.DEFAULT_GAINS)
    k = 100
    state = PlantState(t=0.0, q=plan.joint_path.q[k],
                       v=plan.joint_path.dq[k] * np.sqrt(plan.profile.x[k]))
    controller.reset(state)
    with pytest.raises(SimulationDiverged, match=r"controller torque \[.*\] leaves the limits"):
        controller.compute(state)
