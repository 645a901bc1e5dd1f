"""MinTimePlanner, interior_margin, torque_coefficients and the 1 kHz resampling (Plan.sample,
resample_torques): the cases mutation testing found unpinned (issue 15).

Mostly the paper's planar2 arm on its circle with a coarse grid (60 segments), plus three
small arms that reach the code paths the 2-DOF arm does not: planar2 with a continuous
elbow (``nq != nv``), planar3 on the planar circle (redundant, one null-space row), and a
one-joint gantry (a 3-dof translation joint: one joint name for three rows)."""

from __future__ import annotations

import dataclasses
import types
import warnings

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import KinematicsError, UncertaintySet
from pathtrack.dynamics import PathDynamics, compute_joint_path, solve_ik
from pathtrack.exceptions import InfeasiblePathError, LimitsError, PathtrackWarning
from pathtrack.paths import StraightLine
from pathtrack.planning import PathInequalities, solve_topp
from pathtrack.planning import planner as planner_module
from pathtrack.planning.planner import (
    MinTimePlanner,
    PlannerSettings,
    interior_margin,
    resample_torques,
    torque_coefficients,
)
from pathtrack.robot import RobotModel, load_robot
from tests.unit.planning.test_mutants_planner import CIRCLE, Q_START, N, _copy


@pytest.fixture(scope="module")
def dyn(planar2):
    return PathDynamics(planar2, CIRCLE)


@pytest.fixture(scope="module")
def joint_path(dyn):
    return compute_joint_path(dyn, np.linspace(0.0, 2 * np.pi, N + 1), Q_START)


@pytest.fixture(scope="module")
def plan(dyn, joint_path):
    return MinTimePlanner(dyn, PlannerSettings(grid_points=N)).plan_joint_path(joint_path)


def _planner(dyn, **settings):
    return MinTimePlanner(dyn, PlannerSettings(grid_points=N, **settings))


# ------------------------------------------------------------------ interior_margin
S = np.linspace(0.0, 1.0, 11)  # h = 0.1


def _margin_of_a(a, s=S, u=0.5):
    """interior_margin with the torque coefficient ``a`` alone (b = c = 0), x = 0."""
    n = s.size
    zero = np.zeros((n, 1))
    return interior_margin(s, np.asarray(a, dtype=float)[:, None], zero, zero,
                           np.full(n - 1, u), np.zeros(n))[:, 0]


def _expected(dd, h, u=0.5):
    """The margin by hand from the node values ``dd`` of |a''|: each segment's bound is
    2 (h^2 / 8) u max(dd_i, dd_i+1), each node takes the larger of its two segments."""
    bound = 2.0 * h**2 / 8.0 * u * np.maximum(dd[:-1], dd[1:])
    return np.maximum(np.append(bound, 0.0), np.append(0.0, bound))


def test_margin_copies_the_second_differences_of_the_first_and_last_inner_nodes_to_the_ends():
    """a = s^3 has a'' = 6 s, found exactly by the central difference on a uniform grid:
    |a''| = 0.6 i at the inner nodes, the ends copy their neighbours (0.6 and 5.4). Rising
    curvature pins the first node's copy (dd[0] = dd[1], not dd[2]); falling curvature,
    a = (1 - s)^3, pins the last node's (dd[-1] = dd[-2], not dd[2] or dd[-3]) and that each
    segment takes the max of its own two nodes (not of node 0 and its right node)."""
    rising = 6.0 * S
    rising[0], rising[-1] = rising[1], rising[-2]
    found = _margin_of_a(S**3)
    np.testing.assert_allclose(found, _expected(rising, 0.1), rtol=1e-9)
    assert found[0] == pytest.approx(2.0 * 0.01 / 8.0 * 0.5 * 0.6, rel=1e-9)  # 0.00075

    falling = 6.0 * (1.0 - S)
    falling[0], falling[-1] = falling[1], falling[-2]
    found = _margin_of_a((1.0 - S) ** 3)
    np.testing.assert_allclose(found, _expected(falling, 0.1), rtol=1e-9)
    assert found[-1] == pytest.approx(0.00075, rel=1e-9)
    # node 5: segment 4's max(|a''|) = max(3.6, 3.0) (segment 5's is 3.0)
    assert found[5] == pytest.approx(2.0 * 0.01 / 8.0 * 0.5 * 3.6, rel=1e-9)  # 0.0045


def test_margin_on_a_non_uniform_grid_divides_by_the_mean_of_the_two_widths():
    """On any grid the second divided difference of s^2 is exactly 2 when each inner node
    divides by the mean of its own two segment widths (h_i-1 + h_i) / 2; so the margin of
    a = s^2 is 2 (h_i^2 / 8) 2 u on segment i, each node the larger of its two segments."""
    s = np.array([0.0, 0.1, 0.3, 0.4, 0.8, 1.0])
    h = np.diff(s)
    bound = 2.0 * h**2 / 8.0 * 2.0 * 0.5
    expected = np.maximum(np.append(bound, 0.0), np.append(0.0, bound))
    np.testing.assert_allclose(_margin_of_a(s**2, s), expected, rtol=1e-9)


# ------------------------------------------------------------------ torque_coefficients
def test_torque_coefficients_refuse_a_joint_path_whose_arrays_differ_in_length(dyn, joint_path):
    """The node rows of q, q' and q'' are zipped strictly: a q'' one node short is an
    error, not a last row left uninitialised."""
    short = dataclasses.replace(joint_path, ddq=joint_path.ddq[:-1])
    with pytest.raises(ValueError, match="zip.. argument 3 is shorter than arguments 1-2"):
        torque_coefficients(dyn, short)


# ------------------------------------------------------------------ __init__ and plan()
def test_the_friction_warning_is_attributed_to_the_code_that_builds_the_planner(
        planar2, monkeypatch):
    """stacklevel=2: the warning names the line that calls MinTimePlanner (not planner.py,
    not the caller's caller). Recorded at warnings.warn (mutmut's trampoline adds a frame,
    so the file a warning names differs under it)."""
    rubbing = PathDynamics(_copy(planar2, friction=[0.1, 0.1]), CIRCLE)
    calls = []
    with monkeypatch.context() as patch:
        patch.setattr(warnings, "warn", lambda *args, **kwargs: calls.append((args, kwargs)))
        MinTimePlanner(rubbing)
    assert len(calls) == 1
    (message, category), kwargs = calls[0]
    assert category is PathtrackWarning and message.startswith("the robot model has viscous")
    assert kwargs == {"stacklevel": 2}


def test_plan_times_each_stage_on_the_planners_clock(dyn, monkeypatch):
    """With a fake clock (1, 2, 4, 8, 16, 32 s at the successive calls: start and end of the
    joint path, then start, models, constraints, end of planning) the timings are exact:
    joint path 2 - 1, constraints 16 - 4, solve 32 - 16, planning 32 - 4, total 1 + 28."""
    ticks = iter([1.0, 2.0, 4.0, 8.0, 16.0, 32.0])
    monkeypatch.setattr(planner_module, "time", types.SimpleNamespace(
        perf_counter=lambda: next(ticks)))
    timings = _planner(dyn).plan(Q_START).timings
    assert dict(timings) == {"joint_path": 1.0, "constraints": 12.0, "solve": 16.0,
                             "planning": 28.0, "total": 29.0}


# ------------------------------------------------------------------ acceleration rows
def test_acceleration_limits_given_as_integers_are_reported_as_floats(dyn, joint_path):
    """The limits are read as floats: (20, 0) is reported as [20.  0.]."""
    with pytest.raises(LimitsError) as info:
        _planner(dyn, acceleration_limits=(20, 0)).plan_joint_path(joint_path)
    assert str(info.value) == "acceleration_limits must be positive with shape (2,), got [20.  0.]"


# ------------------------------------------------------------------ velocity limits
def test_urdf_velocity_limits_below_one_are_usable(planar2, joint_path):
    """Any positive finite URDF limit is usable (0.5 rad/s is not 'missing'); it binds."""
    slow = _copy(planar2, velocity=[0.5, 3.0])
    plan = MinTimePlanner(PathDynamics(slow, CIRCLE),
                          PlannerSettings(grid_points=N)).plan_joint_path(joint_path)
    speed = np.abs(plan.joint_path.dq) * plan.profile.sd_nodes[:, None] / [0.5, 3.0]
    assert 0.998 < np.max(speed) <= 1.0  # measured 1 - 1.1e-3


def test_given_velocity_limits_below_one_are_accepted(dyn, joint_path):
    """Given limits need only be positive: (0.5, 3.0) rad/s plans, and binds."""
    plan = _planner(dyn, velocity_limits=(0.5, 3.0)).plan_joint_path(joint_path)
    speed = np.abs(plan.joint_path.dq) * plan.profile.sd_nodes[:, None] / [0.5, 3.0]
    assert 0.998 < np.max(speed) <= 1.0  # measured 1 - 1.1e-3


def test_urdf_without_velocity_limits_lists_every_bad_joint_in_the_message(planar2):
    """The whole message, with both joints listed (', '-separated) and the ways out."""
    bad = _copy(planar2, velocity=[0.0, np.inf])
    with pytest.raises(LimitsError) as info:
        MinTimePlanner(PathDynamics(bad, CIRCLE))
    assert str(info.value) == (
        "planar2: the URDF gives no usable velocity limit for joint(s) 'joint1' (0), "
        "'joint2' (inf): 0 or missing; give them in the URDF (<limit velocity=...>), pass "
        "PlannerSettings(velocity_limits=(...)) with 2 limits in [rad/s] (inf for none), or "
        "opt out with velocity_limits=False ([planner] velocity_limits = false)")


def test_given_velocity_limits_as_integers_are_reported_as_floats(dyn):
    """The given limits are read as floats: (2, 0) is reported as [2. 0.]."""
    with pytest.raises(LimitsError) as info:
        _planner(dyn, velocity_limits=(2, 0))
    assert str(info.value) == ("velocity limits must be positive (inf for none) with shape "
                               "(2,), got [2. 0.]")


# ------------------------------------------------------------------ plan_joint_path
def test_without_the_interior_margin_the_one_solve_keeps_every_setting(dyn, joint_path):
    """interior_margin=False: the plan is the first solve, so it alone must have the
    acceleration rows, the velocity curve and both boundary velocities."""
    plan = _planner(dyn, interior_margin=False, velocity_limits=(2.0, 3.0),
                    acceleration_limits=(200.0, 300.0)).plan_joint_path(
        joint_path, sd_start=1.0, sd_end=0.5)
    assert plan.inequalities.row_names == ("joint1", "joint2", "joint1 acceleration",
                                           "joint2 acceleration")
    prof = plan.profile
    assert prof.metadata["has_x_max"] is True
    assert np.all(prof.x <= np.array(prof.metadata["x_max"]))
    speed = np.abs(plan.joint_path.dq) * prof.sd_nodes[:, None] / [2.0, 3.0]
    assert np.max(speed) == pytest.approx(1.0, abs=1e-3)  # the limits bind
    assert prof.x[0] == pytest.approx(1.0, rel=1e-12)
    assert prof.x[-1] == pytest.approx(0.25, rel=1e-12)


def test_the_interior_margin_raises_the_lower_limits_too(dyn, joint_path):
    """The re-solve's torque rows are [tau_min + margin, tau_max - margin], the margin from
    the first solve's u and x."""
    planner = _planner(dyn)
    plan = planner.plan_joint_path(joint_path)
    a, b, c = torque_coefficients(dyn, joint_path)
    robot = dyn.robot
    first = solve_topp(joint_path.s,
                       PathInequalities.from_affine(a, b, c, robot.tau_min, robot.tau_max),
                       x_max=planner._velocity_curve(joint_path))
    margin = interior_margin(joint_path.s, a, b, c, first.u, first.x)
    assert np.all(margin > 0)
    np.testing.assert_allclose(plan.inequalities.lower, robot.tau_min + margin, rtol=1e-9)
    np.testing.assert_allclose(plan.inequalities.upper, robot.tau_max - margin, rtol=1e-9)


def _fake_margin(monkeypatch, entries):
    """Make the planner's interior margin zero but at ``{(node, joint): value}``."""
    def fake(s, a, b, c, u, x):
        margin = np.zeros_like(a)
        for (i, k), value in entries.items():
            margin[i, k] = value
        return margin
    monkeypatch.setattr(planner_module, "interior_margin", fake)


@pytest.mark.parametrize(("need", "scale", "joint", "about"), [
    (0.6, 1.0, 0, 120),  # 60 sqrt(2.4) = 93 -> 100, below twice the grid: 120
    (2.25, 1.0, 0, 200),  # 60 sqrt(9) = 180 -> 200
    (2.805625, 1.0, 1, 300),  # 60 sqrt(11.2225) = 201 -> 300 (hundreds, rounded up)
    (2.25, 0.1, 1, 200),  # a room of 0.2 N m (< 1): still need = margin / room
])
def test_a_crossing_margin_suggests_a_grid_from_the_margin_over_the_room(
        dyn, joint_path, monkeypatch, need, scale, joint, about):
    """The suggestion is N sqrt(4 margin / room) rounded up to hundreds, at least 2 N
    (N = 60), with room = the scaled tau_max - tau_min of the crossing row."""
    room = scale * (dyn.robot.tau_max[joint] - dyn.robot.tau_min[joint])
    _fake_margin(monkeypatch, {(7, joint): need * room})
    planner = _planner(dyn, torque_scale=scale, velocity_limits=False)
    with pytest.raises(InfeasiblePathError) as info:
        planner.plan_joint_path(joint_path)
    assert (info.value.s_index, info.value.joint) == (7, f"joint{joint + 1}")
    assert str(info.value).endswith(f"use more grid points than 60 (planner.grid_points or "
                                    f"--grid-points), about {about}")


def test_limits_that_meet_without_crossing_are_not_the_reported_crossing(
        dyn, joint_path, monkeypatch):
    """joint1's limits meet at node 5 (margin = room / 2: lower = upper = 0) and joint2's
    cross at node 10: the error names node 10, the first where lower > upper."""
    _fake_margin(monkeypatch, {(5, 0): 2.0, (10, 1): 1.5})
    with pytest.raises(InfeasiblePathError) as info:
        _planner(dyn, velocity_limits=False).plan_joint_path(joint_path)
    assert (info.value.s_index, info.value.joint) == (10, "joint2")
    assert str(info.value).startswith("at s = 1.0472 (node 10) the torque limits of 'joint2'")


def test_limits_that_only_meet_leave_one_torque_value_and_still_plan(
        dyn, joint_path, monkeypatch):
    """A margin of exactly half the room (joint2 at node 30: lower = upper = 0) is no
    crossing: the planner re-solves, and joint2's torque at node 30 is 0 on both sides."""
    _fake_margin(monkeypatch, {(30, 1): 1.0})
    plan = _planner(dyn, velocity_limits=False).plan_joint_path(joint_path)
    assert plan.inequalities.lower[30, 1] == 0.0 == plan.inequalities.upper[30, 1]
    a, b, _ = torque_coefficients(dyn, joint_path)
    prof = plan.profile
    for u in (prof.u[29], prof.u[30]):  # the segments ending and starting at node 30
        assert abs(a[30, 1] * u + b[30, 1] * prof.x[30]) < 1e-12
    assert prof.x[30] > 0.0


# ------------------------------------------------------------------ resampling
def _reference(plan, dynamics, t):
    """The documented computation, sample by sample: IK at s(t) seeded by the joint path's
    interpolation, q' and q'' at (q, s), tau = rnea(q, q' sd, q' sdd + q'' sd^2)."""
    robot, jp = dynamics.robot, plan.joint_path
    smp = plan.profile.sample_at(t)
    rows = []
    for s, sd, sdd in zip(smp.s.tolist(), smp.sd.tolist(), smp.sdd.tolist(), strict=True):
        q = solve_ik(dynamics, s, jp.evaluate(s, robot)[0], null_rows=jp.null_constraint)
        dq, ddq = dynamics.joint_derivatives(q, s, jp.null_rows)
        qd, qdd = dq * sd, dq * sdd + ddq * sd * sd
        rows.append((q, qd, qdd, pin.rnea(robot.model, robot.data, q, qd, qdd)))
    q, qd, qdd, tau = (np.array(col) for col in zip(*rows, strict=True))
    return smp, q, qd, qdd, tau


def test_resampled_trajectory_is_the_inverse_kinematics_and_dynamics_at_each_sample(dyn, plan):
    """Every field of the samples, bit for bit against the documented computation (its
    q' and q'' take the sample's own s as the branch hint), at 120 given times."""
    t = np.linspace(0.0, plan.duration, 120)
    smp, q, qd, qdd, tau = _reference(plan, dyn, t)
    out = plan.sample(dyn, t=t)
    for name, value in (("t", t), ("s", smp.s), ("sd", smp.sd), ("sdd", smp.sdd), ("q", q),
                        ("qd", qd), ("qdd", qdd), ("tau", tau)):
        np.testing.assert_array_equal(getattr(out, name), value, err_msg=name)
    assert out.peak_ratio == float(np.max(dyn.robot.torque_ratio(tau)))
    assert 0.9 < out.peak_ratio <= 1.0 + 1e-6


def test_sampling_rate_defaults_to_1_khz(dyn, plan):
    """Plan.sample and resample_torques without a rate: t_k = k / 1000 up to the duration
    (the plan lasts 0.7725 s: 773 samples)."""
    for samples in (plan.sample(dyn), resample_torques(plan, dyn)):
        assert samples.t.size == int(np.floor(plan.duration * 1000.0)) + 1 == 773
        np.testing.assert_array_equal(samples.t, np.arange(773) / 1000.0)


def test_plan_sample_passes_its_rate_on(dyn, plan):
    """plan.sample(dyn, 40) samples at k / 40 s (31 samples over 0.7725 s), the same as
    resample_torques at 40 Hz."""
    samples = plan.sample(dyn, 40.0)
    np.testing.assert_array_equal(samples.t, np.arange(31) / 40.0)
    np.testing.assert_array_equal(samples.tau, resample_torques(plan, dyn, 40.0).tau)


def test_no_sample_times_give_empty_samples_and_a_zero_peak(dyn, plan):
    """t = []: no sample, and the peak torque ratio of nothing is 0 (not 1, not an error)."""
    samples = plan.sample(dyn, t=[])
    assert samples.t.shape == (0,) and samples.tau.shape == (0, 2)
    assert samples.peak_ratio == 0.0


def test_resampling_checks_the_position_limits_at_the_samples_and_names_their_s(planar2, plan):
    """joint2 (the elbow) is limited below its largest angle along the path; of the three
    sample times only the middle one goes past it: the error names that sample and its s."""
    q2 = plan.joint_path.q[:, 1]
    limit = 0.5 * (q2.min() + q2.max())
    narrow = PathDynamics(_copy(planar2, upper=[2 * np.pi, limit]), CIRCLE)
    k_hi, k_lo = int(np.argmax(q2)), int(np.argmin(q2))
    t = plan.profile.t[[k_lo, k_hi, k_lo]]
    s_hi = float(plan.profile.sample_at(t).s[1])
    with pytest.raises(KinematicsError) as info:
        plan.sample(narrow, t=t)
    assert info.value.s == s_hi
    assert f"past its upper position limit {limit:.6g}" in str(info.value)
    assert f"at s = {s_hi:.6g} (configuration 1 of 3)" in str(info.value)


# ------------------------------------------------------------------ other arms
@pytest.fixture(scope="module")
def elbow_continuous(planar2, tmp_path_factory):
    """planar2 with a continuous elbow: q = (q1, cos q2, sin q2), nq = 3, nv = 2."""
    urdf = planar2.urdf_path.read_text().replace('<joint name="joint2" type="revolute">',
                                                 '<joint name="joint2" type="continuous">')
    path = tmp_path_factory.mktemp("continuous") / "planar2_continuous.urdf"
    path.write_text(urdf)
    robot = load_robot(path, tool_frame="tool")
    assert (robot.nq, robot.nv) == (3, 2)
    return PathDynamics(robot, CIRCLE)


def test_a_continuous_elbow_plans_and_resamples_like_the_revolute_one(dyn, elbow_continuous):
    """With nq != nv the velocity curve and the resampling's IK seed need the robot (the
    Lie-group step between nodes): the plan under velocity limits and its samples are
    those of the revolute arm, with the elbow as (cos, sin)."""
    settings = PlannerSettings(grid_points=20, velocity_limits=(3.0, 4.0))
    rev = MinTimePlanner(dyn, settings).plan(Q_START)
    cont = MinTimePlanner(elbow_continuous, settings).plan(
        [Q_START[0], np.cos(Q_START[1]), np.sin(Q_START[1])])
    np.testing.assert_allclose(cont.profile.x, rev.profile.x, rtol=1e-6, atol=1e-9)
    t = np.linspace(0.0, rev.duration, 5)
    a, b = rev.sample(dyn, t=t), cont.sample(elbow_continuous, t=t)
    np.testing.assert_allclose(b.q[:, 0], a.q[:, 0], atol=1e-6)
    np.testing.assert_allclose(b.q[:, 1:], np.column_stack([np.cos(a.q[:, 1]),
                                                            np.sin(a.q[:, 1])]), atol=1e-6)
    np.testing.assert_allclose(b.tau, a.tau, atol=1e-5)


@pytest.fixture(scope="module")
def redundant(planar3):
    """planar3 on the planar circle (m = 2, nv = 3): one null-space row C."""
    dynamics = PathDynamics(planar3, CIRCLE)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=20)).plan([-0.5, 1.2, 0.3])
    assert dynamics.redundancy == 1 and plan.joint_path.null_rows.shape == (1, 3)
    return dynamics, plan


def test_a_redundant_arms_samples_keep_its_null_space_rows(redundant):
    """Between the nodes the IK holds C (q - q0) = 0 (the joint path's null rows, not the
    least-squares step) and q', q'' are those of the square [J; C] system."""
    dynamics, plan = redundant
    t = np.linspace(0.0, plan.duration, 9)
    out = plan.sample(dynamics, t=t)
    C, q0 = plan.joint_path.null_constraint
    np.testing.assert_allclose(C @ (out.q - q0).T, 0.0, atol=1e-13)
    np.testing.assert_allclose(out.qd @ C.T, 0.0, atol=1e-12)
    np.testing.assert_allclose(out.qdd @ C.T, 0.0, atol=1e-10)
    _, q, qd, qdd, tau = _reference(plan, dynamics, t)
    np.testing.assert_array_equal(out.q, q)
    np.testing.assert_array_equal(out.tau, tau)


def _gantry():
    """One translation joint "xyz" (3 dofs, one name), a 2 kg body, efforts 50 N."""
    model = pin.Model()
    model.name = "gantry"
    joint = model.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), "xyz",
                           np.full(3, 50.0), np.full(3, 2.0), np.full(3, -1.0), np.full(3, 1.0))
    model.appendBodyToJoint(joint, pin.Inertia.FromBox(2.0, 0.1, 0.1, 0.1), pin.SE3.Identity())
    model.addFrame(pin.Frame("tool", joint, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    robot = RobotModel.from_pinocchio(model, tool_frame="tool")
    assert robot.joint_names == ["xyz"] and robot.nv == 3
    return PathDynamics(robot, StraightLine([0.0, 0.0, 0.0], [0.3, 0.1, 0.2]))


def test_an_arm_with_fewer_joint_names_than_dofs_gets_numbered_rows():
    """One joint name for three dofs: the torque and acceleration rows are unnamed
    ("row k" from the stack), the robust ones "row k @ label"."""
    dynamics = _gantry()
    plain = MinTimePlanner(dynamics, PlannerSettings(grid_points=10,
                                                     acceleration_limits=(5.0, 5.0, 5.0)))
    assert plain.plan([0.0, 0.0, 0.0]).inequalities.row_names == tuple(
        f"row {k}" for k in range(6))
    robust = MinTimePlanner(dynamics, PlannerSettings(
        grid_points=10, uncertainty=UncertaintySet(mass_scale=(0.8, 1.2))))
    assert robust.plan([0.0, 0.0, 0.0]).inequalities.row_names == tuple(
        f"row {k} @ mass x{m}" for m in (0.8, 1.2) for k in range(3))
