"""The end of a run: arrival, the end approach of eq (23), the torque self-check, the
controllable boundary recomputed on the estimated model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pathtrack import SimulationDiverged, runs
from pathtrack.control import path_tracking
from pathtrack.control._lookup import ProfileLookup
from pathtrack.control.base import ControlStatus, PlantState
from pathtrack.control.estimation import CorrectionSettings
from pathtrack.control.gains import TrackingGains
from pathtrack.control.path_tracking import (
    TORQUE_CHECK_RTOL,
    Arrival,
    PathTrackingController,
    final_braking_start,
    sdd_command,
)
from pathtrack.control.projection import interval_from_torques
from pathtrack.dynamics.joint_path import solve_ik
from pathtrack.experiment import load_experiment
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings
from pathtrack.planning.profile import PathProfile
from pathtrack.robot import with_scaled_masses
from pathtrack.sim import Plant, simulate
from tests._experiments import planned

OFF = CorrectionSettings(enabled=False)


@pytest.fixture(scope="module")
def paper(paper_coarse):
    return paper_coarse


def _on_path(dynamics, plan, s, *, x_offset=0.0, speed=0.0):
    """The arm at ``s`` (``x_offset`` [m] off the circle), its joints at ``speed`` [rad/s]
    along the path direction."""
    q_seed = plan.joint_path.evaluate(s, dynamics.robot)[0]
    x = np.asarray(dynamics.coords.x_desired, dtype=float) + x_offset
    q = solve_ik(dynamics, s, q_seed, x=x)
    dq = plan.joint_path.evaluate(s, dynamics.robot)[1]
    return q, dq / np.max(np.abs(dq)) * speed


def _status_at_the_end(dynamics, plan, q, v, *, arrival=None, correction=OFF):
    """Drive a fresh controller along the path (states at a quarter, half, three quarters,
    at the nominal speed), then return its status at ``(q, v)``."""
    controller = PathTrackingController(dynamics, plan.profile, runs.DEFAULT_GAINS,
                                        correction=correction, arrival=arrival)
    path = plan.joint_path
    controller.reset(PlantState(0.0, path.q[0], np.zeros_like(path.dq[0])))
    n = len(path.s) - 1
    for k in (n // 4, n // 2, 3 * n // 4):
        sd = math.sqrt(plan.profile.x[k])
        out = controller.compute(PlantState(0.1 * k, path.q[k], path.dq[k] * sd))
        assert out.status is not ControlStatus.FINISHED
    out = controller.compute(PlantState(1.0, q, v))
    if out.status is ControlStatus.FINISHED:
        np.testing.assert_array_equal(out.tau, np.zeros_like(v))
    return out


# ------------------------------------------------------------------ Arrival
@pytest.mark.parametrize("field", ["s_tolerance", "joint_speed", "path_error"])
@pytest.mark.parametrize("value", [0.0, -1e-3, math.nan, math.inf, True, "0.1"])
def test_arrival_bounds_must_be_positive_numbers(field, value):
    with pytest.raises(ValueError, match=f"Arrival.{field} must be a positive number"):
        Arrival(**{field: value})


def test_an_arm_at_the_end_at_rest_on_the_path_has_arrived(paper):
    dynamics, plan = paper
    sf = dynamics.coords.s_range[1]
    q, v = _on_path(dynamics, plan, sf)
    out = _status_at_the_end(dynamics, plan, q, v)
    assert out.status is ControlStatus.FINISHED
    assert out.progress == pytest.approx(1.0, abs=1e-9)
    # the model correction does not change the rule
    assert _status_at_the_end(dynamics, plan, q, v,
                              correction=CorrectionSettings()).status is ControlStatus.FINISHED


def test_an_arm_that_reaches_the_end_fast_has_not_arrived(paper):
    dynamics, plan = paper
    sf = dynamics.coords.s_range[1]
    limit = Arrival().joint_speed
    for speed, finished in ((0.99 * limit, True), (1.01 * limit, False), (0.5, False)):
        q, v = _on_path(dynamics, plan, sf, speed=speed)
        out = _status_at_the_end(dynamics, plan, q, v)
        assert (out.status is ControlStatus.FINISHED) is finished, speed
        if not finished:  # it is told to come back: a finite torque within the limits
            assert np.all(out.tau <= dynamics.robot.tau_max)
            assert np.all(out.tau >= dynamics.robot.tau_min)
    # a looser rule accepts the faster arm
    q, v = _on_path(dynamics, plan, sf, speed=2 * limit)
    out = _status_at_the_end(dynamics, plan, q, v, arrival=Arrival(joint_speed=3 * limit))
    assert out.status is ControlStatus.FINISHED


def test_an_arm_at_the_end_off_the_path_has_not_arrived(paper):
    dynamics, plan = paper
    sf = dynamics.coords.s_range[1]
    bound = Arrival().path_error
    for offset, finished in ((0.5 * bound, True), (-0.9 * bound, True), (1.5 * bound, False),
                             (-5.0 * bound, False)):
        q, v = _on_path(dynamics, plan, sf, x_offset=offset)
        out = _status_at_the_end(dynamics, plan, q, v)
        assert (out.status is ControlStatus.FINISHED) is finished, offset


def test_an_arm_short_of_the_end_has_not_arrived(paper):
    dynamics, plan = paper
    s0, sf = dynamics.coords.s_range
    tolerance = Arrival().s_tolerance * (sf - s0)
    for short, finished in ((0.5 * tolerance, True), (2.0 * tolerance, False),
                            (-0.5 * tolerance, True), (-2.0 * tolerance, False)):
        # past the end of the circle (short < 0) the tool is where it was just after s0;
        # the polar angle runs on beyond 2 pi
        s = sf - short if short > 0 else s0 - short
        q, v = _on_path(dynamics, plan, s)
        out = _status_at_the_end(dynamics, plan, q, v)
        assert (out.status is ControlStatus.FINISHED) is finished, short
        assert out.progress == pytest.approx(1.0 - short / (sf - s0), abs=1e-9)


def test_a_run_that_has_not_moved_has_not_arrived(paper):
    """On the closed circle the start is also the end (s = 0 and 2 pi): at rest there,
    before moving, the run has just begun."""
    dynamics, plan = paper
    path = plan.joint_path
    controller = PathTrackingController(dynamics, plan.profile, correction=OFF)
    start = PlantState(0.0, path.q[0], np.zeros_like(path.dq[0]))
    controller.reset(start)
    for k in range(3):
        out = controller.compute(PlantState(k * 1e-3, path.q[0], np.zeros_like(path.dq[0])))
        assert out.status is not ControlStatus.FINISHED
        assert out.progress == pytest.approx(0.0, abs=1e-9)
        assert out.diagnostics["sdd"] > 0  # it starts off forwards


def test_a_plan_that_ends_moving_finishes_as_it_passes_the_end(paper):
    dynamics, _ = paper
    experiment = load_experiment("paper")
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=300)).plan(
        experiment.q_start, sd_end=2.0)
    sf = dynamics.coords.s_range[1]
    dt = 1e-3
    for s, x_offset, finished in ((sf - 0.5 * 2.0 * dt, 0.0, True),
                                  (sf - 3.0 * 2.0 * dt, 0.0, False),
                                  (sf - 0.5 * 2.0 * dt, 3e-3, False)):
        q, _ = _on_path(dynamics, plan, s, x_offset=x_offset)
        v = plan.joint_path.evaluate(s, dynamics.robot)[1] * 2.0  # sd = 2
        out = _status_at_the_end(dynamics, plan, q, v)
        assert (out.status is ControlStatus.FINISHED) is finished, (s, x_offset)


# ------------------------------------------------------------------ eq (23) at the end
@pytest.fixture(scope="module")
def lookup(paper):
    _, plan = paper
    return ProfileLookup(plan.profile), final_braking_start(plan.profile)


def test_eq_23_is_the_nominal_acceleration_on_the_nominal(lookup):
    table, s_brake = lookup
    checked = 0
    for s in np.linspace(table.s0, s_brake, 400, endpoint=False):
        sd_n, sdd_n = table.sd_and_sdd(s)
        assert sdd_command(table, s, sd_n, 20.0, s_brake) == pytest.approx(sdd_n, abs=1e-9)
        checked += 1
    assert checked == 400


def test_an_arm_at_rest_short_of_the_end_is_driven_forwards(lookup):
    table, s_brake = lookup
    for s in np.linspace(table.s0, table.sf, 500, endpoint=False):
        assert sdd_command(table, s, 0.0, 20.0, s_brake) > 0.0, s
    # within 1 / (2 Ks) of the end too (eq 23 alone would drive it backwards there)
    s = table.sf - 1e-4
    assert table.sdd(s) + 20.0 * table.sd(s) ** 2 < 0
    assert sdd_command(table, s, 0.0, 20.0, s_brake) > 0.0


def test_past_the_end_the_arm_is_driven_back(lookup):
    table, s_brake = lookup
    for past in (1e-4, 1e-2, 0.2):
        s = table.sf + past
        assert sdd_command(table, s, 0.0, 20.0, s_brake) < 0.0  # at rest: back
        for sd in (0.1, 1.0, 5.0):  # moving away: back, harder the faster
            assert sdd_command(table, s, sd, 20.0, s_brake) < sdd_command(
                table, s, 0.5 * sd, 20.0, s_brake) < 0.0
        # mirrored: the nominal's braking speed at the mirror point is the target speed
        sd_m = table.sd(2 * table.sf - s)
        assert sdd_command(table, s, 0.0, 20.0, s_brake) == pytest.approx(
            -20.0 * sd_m**2, rel=1e-12)


def test_past_the_end_an_arm_coming_back_is_braked_to_stop_at_the_end(lookup):
    """The mirror image of the approach: from sf + d coming back at sd < 0, the command is
    minus the command at sf - d going forwards at -sd, so the arm stops at sf."""
    table, s_brake = lookup
    for past in (1e-3, 1e-2):
        for sd in (-0.5, -2.0):
            back = sdd_command(table, table.sf + past, sd, 20.0, s_brake)
            ahead = sdd_command(table, table.sf - past, -sd, 20.0, s_brake)
            assert back == pytest.approx(-ahead, rel=1e-9)


def test_the_last_period_brakes_to_rest_and_does_not_turn_the_arm_back(paper, lookup):
    """A hair short of sf and still moving, eq (23)'s braking to sf stops the arm within
    the period; held for the whole period it would turn the arm back (ur5's position
    circle bounced to sd = -0.46 and finished 1.0119 x its plan). The command is the
    deceleration that brings sd to 0 in one period, and the arm stays forwards."""
    dynamics, plan = paper
    table, s_brake = lookup
    sf = dynamics.coords.s_range[1]
    dt = 1e-3
    # inside the s tolerance, joints faster than Arrival.joint_speed, within the torque box
    for remaining, speed in ((2e-6, 0.012), (5e-6, 0.015)):
        q, v = _on_path(dynamics, plan, sf - remaining, speed=speed)
        out = _status_at_the_end(dynamics, plan, q, v)
        sd = out.diagnostics["sd"]
        assert sd > 0.0
        braking = sdd_command(table, out.diagnostics["s"], sd, 20.0, s_brake)
        assert braking * dt < -1.5 * sd  # eq (23) alone: sd would end below -sd / 2
        assert out.diagnostics["sdd"] == pytest.approx(-sd / dt, rel=1e-12)


def test_at_rest_off_the_path_the_friction_compensation_pushes_towards_the_path(paper):
    """At the end, at rest, 2 mm outside the circle: the forward creep has faded there, so
    a Coulomb estimate would add nothing at v = 0, and static friction would hold the
    error (xarm7's light wrist stayed 0.09 deg off its orientation). The compensation
    takes the direction of the joint rates that close the error at eq (20)'s rate
    Kv^-1 Kp e: f_i = c_i tanh(d_i / eps), d = H_x Kv^-1 Kp e."""
    dynamics, plan = paper
    sf = dynamics.coords.s_range[1]
    q, v = _on_path(dynamics, plan, sf, x_offset=2e-3)
    gains = TrackingGains(kp=1e3, kv=60.0, ki=0.0)  # eq (20) inside the torque box here
    coulomb = np.array([0.3, 0.1])
    torques = {}
    for c in (np.zeros(2), coulomb):
        controller = PathTrackingController(dynamics, plan.profile, gains,
                                            correction=CorrectionSettings())
        controller.reset(PlantState(0.0, plan.joint_path.q[0], np.zeros(2)))
        controller._s_hint = sf
        estimator = controller._estimator
        phi = estimator.estimate.copy()
        phi[estimator.n_inertial: estimator.n_inertial + 2] = c
        estimator._write(phi)
        out = controller.compute(PlantState(1.0, q, v))
        assert out.status is ControlStatus.OK  # 2 mm off: not arrived; inside the box
        torques[c[0]] = out.tau
    ps = dynamics.state(q, v, sf)
    error = np.asarray(dynamics.coords.x_desired) - ps.p[:-1]
    assert error[0] == pytest.approx(-2e-3, rel=1e-6)
    d = ps.H[:, :-1].dot(1e3 / 60.0 * error)
    eps = CorrectionSettings().coulomb_smoothing
    assert np.all(np.abs(d) > eps)  # both joints take part in closing the error
    np.testing.assert_allclose(torques[0.3] - torques[0.0], coulomb * np.tanh(d / eps),
                               rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------ stall guard
def test_stall_guard_builds_up_while_the_arm_lags_and_decays_when_it_moves(paper):
    dynamics, plan = paper
    controller = PathTrackingController(dynamics, plan.profile, correction=OFF)
    controller.reset(PlantState(0.0, plan.joint_path.q[0], np.zeros(2)))
    gain = path_tracking.STALL_GAIN
    table = ProfileLookup(plan.profile)
    s = 3.0
    assert controller._stall_bias(s, 0.0) == 0.0  # nothing commanded yet
    # commanded 40, realised 10 over the period, the arm far below the nominal speed
    controller._last_sdd, controller._last_sd = 40.0, 0.0
    bias = controller._stall_bias(s, 10.0 * controller.dt)
    assert bias == pytest.approx(gain * 30.0, rel=1e-12)
    controller._last_sd = 10.0 * controller.dt  # realised the command: no more shortfall
    controller._last_sdd = 10.0
    assert controller._stall_bias(s, controller._last_sd + 10.0 * controller.dt) == bias
    for _ in range(2000):  # bounded by the largest nominal |sdd|
        controller._last_sdd, controller._last_sd = 1e4, 0.0
        bias = controller._stall_bias(s, 0.0)
    assert bias == pytest.approx(table.max_abs_sdd, rel=1e-12)
    # above half the nominal speed it decays by STALL_GAIN a period
    controller._last_sdd, controller._last_sd = 1e4, 0.0
    decayed = controller._stall_bias(s, 0.51 * table.sd(s))
    assert decayed == pytest.approx(bias * (1 - gain), rel=1e-12)
    controller._last_sdd, controller._last_sd = 1e4, 0.0  # below half: it builds up
    assert controller._stall_bias(s, 0.49 * table.sd(s)) > decayed
    controller.reset(PlantState(0.0, plan.joint_path.q[0], np.zeros(2)))
    assert controller._sdd_bias == 0.0


# ------------------------------------------------------------------ torque self-check
@pytest.fixture(scope="module")
def ur5_case():
    return planned("ur5", 100)[1:]


def _excess(r, sigmas, lower, upper, inv_limit, sdd):
    """Largest excess of ``r + sigma sdd`` over ``[lower, upper]``, relative to the limits."""
    return max(max(r_i + s_i * sdd - u_i, l_i - r_i - s_i * sdd) * w
               for r_i, s_i, l_i, u_i, w in zip(r, sigmas, lower, upper, inv_limit,
                                                strict=True))


def _controller_past_the_limit(dynamics, plan, monkeypatch, target):
    """A controller whose sdd interval is pushed just beyond the torque box, so that the
    torque of eq (16) exceeds a limit by ``target`` of that limit; and the state. The
    joint that goes beyond is a 45 N m one (relative and absolute excess differ 45x)."""
    robot = dynamics.robot
    inv_limit = 1.0 / np.maximum(np.abs(robot.tau_min), np.abs(robot.tau_max))
    found = {}

    def pushed(r, sigmas, lower, upper):
        lo, hi = interval_from_torques(r, sigmas, lower, upper)
        a, b = hi, hi + 1e3
        for _ in range(200):  # bisection: the excess is convex and 0 at hi
            mid = 0.5 * (a + b)
            if _excess(r, sigmas, lower, upper, inv_limit, mid) < target:
                a = mid
            else:
                b = mid
        worst = int(np.argmax([max(r_i + s_i * b - u_i, l_i - r_i - s_i * b) * w
                               for r_i, s_i, l_i, u_i, w in zip(r, sigmas, lower, upper,
                                                                inv_limit, strict=True)]))
        found["joint"] = worst
        return b, b

    monkeypatch.setattr(path_tracking, "interval_from_torques", pushed)
    for k in range(5, len(plan.joint_path.s) - 5, 7):
        state = PlantState(0.0, plan.joint_path.q[k],
                           plan.joint_path.dq[k] * math.sqrt(plan.profile.x[k]))
        controller = PathTrackingController(dynamics, plan.profile, correction=OFF)
        controller.reset(state)
        try:
            controller.compute(state)
        except SimulationDiverged:
            pass
        if robot.tau_max[found["joint"]] == 45.0:
            controller.reset(state)
            return controller, state
    raise AssertionError("no state where a 45 N m joint leaves the box first")


@pytest.mark.parametrize("target", [1e-8, 0.5 * TORQUE_CHECK_RTOL])
def test_round_off_beyond_a_limit_is_clipped(ur5_case, monkeypatch, target):
    dynamics, plan = ur5_case
    controller, state = _controller_past_the_limit(dynamics, plan, monkeypatch, target)
    out = controller.compute(state)
    robot = dynamics.robot
    assert np.all(out.tau <= robot.tau_max) and np.all(out.tau >= robot.tau_min)
    assert np.any((out.tau == robot.tau_max) | (out.tau == robot.tau_min))  # clipped to it
    assert out.status is ControlStatus.SATURATED


def test_more_than_round_off_beyond_a_limit_is_an_error(ur5_case, monkeypatch):
    dynamics, plan = ur5_case
    controller, state = _controller_past_the_limit(dynamics, plan, monkeypatch,
                                                   2 * TORQUE_CHECK_RTOL)
    with pytest.raises(SimulationDiverged,
                       match=r"leaves the limits by 2e-06 \(relative, tolerance 1e-06\)"):
        controller.compute(state)


# ------------------------------------------------------------------ boundary refresh
def test_lookup_boundary_queries_and_replacement(paper):
    _, plan = paper
    profile = plan.profile
    table = ProfileLookup(profile)
    assert table.max_abs_sdd == float(np.max(np.abs(profile.u)))
    assert table.node(profile.s[0] - 1.0) == 0
    assert table.node(profile.s[-1] + 1.0) == profile.n_segments - 1
    assert table.node(0.5 * (profile.s[7] + profile.s[8])) == 7
    assert table.node(profile.s[7]) == 7
    np.testing.assert_array_equal(table.boundary(10),
                                  np.minimum(profile.x_ctrl, profile.x_mvc)[10:])
    lowered = (0.5 * np.asarray(table.boundary(10))).tolist()
    # the boundary is the lower of the two curves: here the new admissible curve
    table.replace_boundary(10, (2.0 * np.asarray(lowered)).tolist(), lowered)
    np.testing.assert_array_equal(table.boundary(10), lowered)
    np.testing.assert_array_equal(table.boundary(0)[:10],
                                  np.minimum(profile.x_ctrl, profile.x_mvc)[:10])
    s = 0.5 * (profile.s[20] + profile.s[21])
    assert table.sd_controllable(s) == pytest.approx(
        math.sqrt(0.5) * float(profile.sd_controllable(s)), rel=1e-12)


def test_largest_nominal_acceleration_counts_decelerations():
    s = np.linspace(0.0, 1.0, 3)
    profile = PathProfile(s, np.array([0.0, 1.0, 0.0]), np.array([1.0, -3.0]),
                          np.array([0.0, 1.0, 2.0]), np.ones(3), np.full(3, np.inf), {})
    assert ProfileLookup(profile).max_abs_sdd == 3.0


def test_the_boundary_is_recomputed_for_the_arm_that_is_there(paper):
    """A plant 1.3 times heavier (planar2 moves in the horizontal plane: every torque row
    scales by 1.3): the recomputed boundary is the nominal's times (1 - reserve) / 1.3."""
    dynamics, plan = paper
    settings = CorrectionSettings(friction=False)
    controller = PathTrackingController(dynamics, plan.profile, runs.DEFAULT_GAINS,
                                        correction=settings, joint_path=plan.joint_path)
    start = PlantState(0.0, plan.joint_path.q[0], np.zeros(2))
    simulate(Plant(with_scaled_masses(dynamics.robot, 1.3)), controller, start, t_max=0.3)
    assert controller.boundary_recomputes >= 2 and controller.boundary_failures == 0
    node = controller._boundary_rows[0]
    assert node > 0
    nominal = np.minimum(plan.profile.x_ctrl, plan.profile.x_mvc)[node:]
    got = np.asarray(controller._lookup.boundary(node))
    moving = nominal > 1e-3 * nominal.max()
    np.testing.assert_allclose(got[moving] / nominal[moving],
                               (1 - settings.torque_reserve) / 1.3, rtol=2e-3)
    # with an unchanged estimate there is nothing to recompute
    count = controller.boundary_recomputes
    controller._refresh_boundary(float(plan.profile.s[node]))
    assert controller.boundary_recomputes == count


def test_without_the_joint_path_the_boundary_stays_the_plans(paper):
    dynamics, plan = paper
    controller = PathTrackingController(dynamics, plan.profile, runs.DEFAULT_GAINS,
                                        correction=CorrectionSettings(friction=False))
    start = PlantState(0.0, plan.joint_path.q[0], np.zeros(2))
    simulate(Plant(with_scaled_masses(dynamics.robot, 1.3)), controller, start, t_max=0.1)
    assert controller.boundary_recomputes == 0
    np.testing.assert_array_equal(controller._lookup.boundary(0),
                                  np.minimum(plan.profile.x_ctrl, plan.profile.x_mvc))
