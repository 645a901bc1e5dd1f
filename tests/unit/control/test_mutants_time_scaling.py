"""The time-scaling baseline (Dahl and Nielsen) term by term: its joint PD law, the
reference it integrates, the sdd interval of the torque box and its end."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pathtrack.control._lookup import ProfileLookup
from pathtrack.control.base import ControlStatus, PlantState
from pathtrack.control.gains import TrackingGains
from pathtrack.control.path_tracking import final_braking_start, sdd_command
from pathtrack.control.time_scaling import TimeScalingController
from pathtrack.dynamics import PathDynamics
from pathtrack.robot import load_robot
from tests._experiments import planned

DT = 2e-3
#: Coupled, not symmetric joint gains: a transposed or swapped matrix changes the torque.
KP = np.array([[9e3, 2e3], [-1e3, 1.2e4]])
KV = np.array([[150.0, 40.0], [-20.0, 250.0]])
GAINS = TrackingGains(kp=KP, kv=KV, ks=15.0)


@pytest.fixture(scope="module")
def paper():
    """The paper's plan, and the same arm and path with limits no command reaches."""
    _, dynamics, plan = planned("paper", 300)
    wide = load_robot("planar2", torque_limits=[1e6, 1e6])
    return dynamics, PathDynamics(wide, dynamics.coords), plan


def _torque(dynamics, joint_path, q, v, s_r, sd_r, sdd):
    """``M (q_d' sdd + q_d'' sd^2 + Kp (q_d - q) + Kv (q_d' sd - v)) + b`` by hand."""
    robot = dynamics.robot
    q_d, dq_d, ddq_d = joint_path.evaluate(s_r, robot)
    a = dq_d * sdd + ddq_d * sd_r**2 + KP @ (q_d - q) + KV @ (dq_d * sd_r - v)
    return robot.mass_matrix(q) @ a + robot.bias(q, v)


def _state(plan, k, t=0.0):
    q = plan.joint_path.q[k] + np.array([1e-3, -2e-3])
    v = plan.joint_path.dq[k] * np.sqrt(plan.profile.x[k]) + np.array([0.03, -0.05])
    return PlantState(t=t, q=q, v=v)


def test_the_reference_follows_eq_23_and_the_torque_is_the_pd_law(paper):
    """Within the limits sdd_r is eq (23) at the reference, the reference advances by
    one period of constant sdd_r, and the torque is the joint PD law about q_d(s_r)."""
    _, wide, plan = paper
    controller = TimeScalingController(wide, plan.profile, plan.joint_path, GAINS, dt=DT)
    assert controller.name == "time_scaling"
    controller.reset(PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2)))
    lookup, s_brake = ProfileLookup(plan.profile), final_braking_start(plan.profile)
    s_r, sd_r = 0.0, float(plan.profile.sd(0.0))
    for step in range(4):
        state = _state(plan, 2 * step)
        out = controller.compute(state)
        assert out.status is ControlStatus.OK
        assert out.diagnostics["s_reference"] == pytest.approx(s_r, rel=1e-14, abs=1e-300)
        sdd = sdd_command(lookup, s_r, sd_r, 15.0, s_brake)
        assert sdd > 0.0
        assert out.diagnostics["sdd"] == pytest.approx(sdd, rel=1e-12)
        np.testing.assert_allclose(out.tau, _torque(wide, plan.joint_path, state.q, state.v,
                                                    s_r, sd_r, sdd), rtol=1e-9, atol=1e-9)
        s = float(wide.coords.to_path(wide.robot.operational_point(state.q, wide.space),
                                      0.0)[-1])
        assert out.diagnostics["s"] == pytest.approx(s, abs=1e-12)
        assert out.progress == pytest.approx(s / (2 * math.pi), abs=1e-12)
        s_r, sd_r = s_r + sd_r * DT + 0.5 * sdd * DT**2, sd_r + sdd * DT
    assert s_r > 0.0 and sd_r > 0.0


def test_reset_starts_the_reference_at_the_plans_start(paper):
    _, wide, plan = paper
    controller = TimeScalingController(wide, plan.profile, plan.joint_path, GAINS, dt=DT)
    start = PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2))
    controller.reset(start)
    first = controller.compute(_state(plan, 0))
    for _ in range(5):
        controller.compute(_state(plan, 3))
    controller.reset(start)
    again = controller.compute(_state(plan, 0))
    assert again.diagnostics["s_reference"] == 0.0
    np.testing.assert_array_equal(again.tau, first.tau)


def _interval(robot, alpha, beta):
    """The sdd that keep ``alpha sdd + beta`` within the box, joint by joint."""
    lo, hi = -math.inf, math.inf
    for a, b, t_min, t_max in zip(alpha, beta, robot.tau_min, robot.tau_max, strict=True):
        ends = sorted([(t_min - b) / a, (t_max - b) / a])
        lo, hi = max(lo, ends[0]), min(hi, ends[1])
    return lo, hi


@pytest.mark.parametrize(("k", "factor"), [(10, 0.7), (135, 1.3), (185, 0.7)])
def test_sdd_is_clipped_into_the_interval_the_box_leaves(paper, k, factor):
    """On the real limits sdd_r is eq (23) clipped into the sdd interval of the box: the
    torque is within the limits and, where it was clipped, on one of them."""
    dynamics, wide, plan = paper
    robot = dynamics.robot
    controller = TimeScalingController(dynamics, plan.profile, plan.joint_path, GAINS, dt=DT)
    controller.reset(PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2)))
    s_r = float(plan.profile.s[k])
    sd_r = factor * float(plan.profile.sd(s_r))  # off the nominal: eq (23) pulls hard
    controller._s_r, controller._sd_r = s_r, sd_r
    state = _state(plan, k)
    out = controller.compute(state)
    sdd_c = sdd_command(ProfileLookup(plan.profile), s_r, sd_r, 15.0,
                        final_braking_start(plan.profile))
    beta = _torque(dynamics, plan.joint_path, state.q, state.v, s_r, sd_r, 0.0)
    alpha = _torque(dynamics, plan.joint_path, state.q, state.v, s_r, sd_r, 1.0) - beta
    lo, hi = _interval(robot, alpha, beta)
    assert lo <= hi
    assert not lo <= sdd_c <= hi  # eq (23) alone leaves the box here
    assert out.diagnostics["sdd"] == pytest.approx(min(max(sdd_c, lo), hi), rel=1e-9)
    assert out.status is ControlStatus.OK
    np.testing.assert_allclose(out.tau, alpha * out.diagnostics["sdd"] + beta, rtol=1e-9)
    margin = np.minimum(robot.tau_max - out.tau, out.tau - robot.tau_min)
    assert np.min(margin) == pytest.approx(0.0, abs=1e-9)
    assert np.min(margin) >= -1e-9
    # the reference moved by the clipped sdd
    sdd = out.diagnostics["sdd"]
    assert controller._s_r == pytest.approx(s_r + sd_r * DT + 0.5 * sdd * DT**2, rel=1e-14)
    assert controller._sd_r == pytest.approx(sd_r + sdd * DT, rel=1e-14)


def test_where_no_sdd_fits_the_torque_is_clipped_at_the_middle_of_the_empty_interval(paper):
    dynamics, _, plan = paper
    robot = dynamics.robot
    controller = TimeScalingController(dynamics, plan.profile, plan.joint_path, GAINS, dt=DT)
    controller.reset(PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2)))
    k = 150
    s_r = float(plan.profile.s[k])
    sd_r = float(plan.profile.sd(s_r))
    controller._s_r, controller._sd_r = s_r, sd_r
    q = plan.joint_path.q[k] + np.array([0.03, -0.04])  # a large error: the PD saturates
    state = PlantState(t=0.0, q=q, v=plan.joint_path.dq[k] * sd_r)
    out = controller.compute(state)
    beta = _torque(dynamics, plan.joint_path, q, state.v, s_r, sd_r, 0.0)
    alpha = _torque(dynamics, plan.joint_path, q, state.v, s_r, sd_r, 1.0) - beta
    lo, hi = _interval(robot, alpha, beta)
    assert lo > hi
    sdd = out.diagnostics["sdd"]
    assert sdd == pytest.approx(0.5 * (lo + hi), rel=1e-9)
    np.testing.assert_allclose(
        out.tau, np.clip(alpha * sdd + beta, robot.tau_min, robot.tau_max), rtol=1e-12)
    assert out.status is ControlStatus.SATURATED


def test_the_reference_never_runs_backwards(paper):
    """Where eq (23) brakes harder than stops the reference within a period, sdd_r stops
    it: sdd_r = -sd_r / dt, the reference speed 0 after the period."""
    _, wide, plan = paper
    controller = TimeScalingController(wide, plan.profile, plan.joint_path, GAINS, dt=DT)
    controller.reset(PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2)))
    s_r = float(plan.profile.s[100])
    sd_r = 4.0 * float(plan.profile.sd(s_r))  # four times the nominal: ks (x_n - 16 x_n)
    controller._s_r, controller._sd_r = s_r, sd_r
    sdd_c = sdd_command(ProfileLookup(plan.profile), s_r, sd_r, 15.0,
                        final_braking_start(plan.profile))
    assert sdd_c < -sd_r / DT
    out = controller.compute(_state(plan, 100))
    assert out.diagnostics["sdd"] == pytest.approx(-sd_r / DT, rel=1e-12)
    assert controller._sd_r == 0.0
    assert controller._s_r == pytest.approx(s_r + 0.5 * sd_r * DT, rel=1e-12)


def test_the_run_finishes_when_the_reference_reaches_the_end(paper):
    """FINISHED once the reference's next period reaches sf (``sf - s_r <= sd_r dt``),
    zero torque, the progress that of the measured s."""
    dynamics, _, plan = paper
    controller = TimeScalingController(dynamics, plan.profile, plan.joint_path, GAINS, dt=DT)
    controller.reset(PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2)))
    sf = 2 * math.pi
    state = _state(plan, 150)
    controller._s_r, controller._sd_r = sf - 1e-3, 0.4  # 0.8e-3 in the period: short
    going = controller.compute(state)
    assert going.status is not ControlStatus.FINISHED
    controller._s_r, controller._sd_r = sf - 1e-3, 0.6  # 1.2e-3 in the period: there
    done = controller.compute(state)
    assert done.status is ControlStatus.FINISHED
    np.testing.assert_array_equal(done.tau, np.zeros(2))
    assert done.progress == going.progress == pytest.approx(0.5, abs=2e-3)


def test_defaults_and_the_closed_circles_seam(paper):
    """Default gains and period; the measured s follows the run (hint s0 at reset, then
    the last s): a hair behind the start is s < 0, and the progress is lambda of it."""
    from pathtrack.dynamics.joint_path import solve_ik

    dynamics, _, plan = paper
    controller = TimeScalingController(dynamics, plan.profile, plan.joint_path)
    assert controller.gains == TrackingGains() and controller.dt == 1e-3
    controller.reset(PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2)))
    sf = 2 * math.pi
    for s in (-1e-3, 1.5, 3.0, 4.5):
        q = solve_ik(dynamics, s, plan.joint_path.evaluate(s % sf, dynamics.robot)[0])
        out = controller.compute(PlantState(t=0.0, q=q, v=np.zeros(2)))
        assert out.diagnostics["s"] == pytest.approx(s, abs=1e-9)
        assert out.progress == pytest.approx(s / sf, abs=1e-9)


def test_progress_on_an_arc_that_starts_elsewhere(paper):
    from pathtrack import PolarCircle
    from pathtrack.dynamics.joint_path import solve_ik

    dynamics, _, plan = paper
    arc = PathDynamics(dynamics.robot, PolarCircle([0.4, 0.0], 0.1, s_range=(1.0, 3.0)))
    controller = TimeScalingController(arc, plan.profile, plan.joint_path, GAINS, dt=DT)
    controller.reset(PlantState(t=0.0, q=plan.joint_path.q[0], v=np.zeros(2)))
    q = solve_ik(arc, 2.5, plan.joint_path.evaluate(2.5, dynamics.robot)[0])
    assert controller.compute(PlantState(t=0.0, q=q, v=np.zeros(2))).progress == \
        pytest.approx(0.75, abs=1e-9)


def test_gains_of_the_wrong_shape_are_named(paper):
    from pathtrack.exceptions import ShapeError

    _, _, plan = paper
    dynamics = planned("paper", 300)[1]
    for name in ("kp", "kv"):
        with pytest.raises(ShapeError, match=rf"^gain {name} must be a scalar, \(2,\)"):
            TimeScalingController(dynamics, plan.profile, plan.joint_path,
                                  TrackingGains(**{name: np.ones(3)}))
