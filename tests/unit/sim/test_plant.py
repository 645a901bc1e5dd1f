"""Plant: RK4 accuracy (energy, order, an independent integrator), friction, saturation, models."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.testing import assert_allclose, assert_array_equal
from scipy.integrate import solve_ivp

from pathtrack.control.base import Controller, ControlOutput, PlantState
from pathtrack.exceptions import ModelError, PathtrackWarning, ShapeError
from pathtrack.robot import OperationalSpace, load_robot
from pathtrack.sim import (
    DEFAULT_SMOOTHING,
    DEFAULT_SUBSTEPS,
    PAPER_FRICTION_PLANAR2,
    Disturbances,
    JointFriction,
    Plant,
    TorqueNoise,
    simulate,
    with_payload,
    with_scaled_masses,
)

ROBOTS = ["planar2", "ur5"]
_ROBOTS: dict[str, object] = {}
seeds = st.integers(min_value=0, max_value=2**32 - 1)

# Tolerances (measured values in brackets, on these machines):
ENERGY_RTOL = 1e-9  # free run, 1 s at h = 0.25 ms: max |E - E0| / max T  [ur5 9e-11, planar2 3e-14]
IVP_ATOL = 1e-10  # |state - DOP853 (rtol 1e-12)| after 0.5 s, no friction  [2e-12, 1.3e-11]
IVP_FRICTION_ATOL = 2e-8  # same with friction (stiff near v = 0)  [4e-11 .. 1.7e-9]


def _robot(name):
    if name not in _ROBOTS:
        _ROBOTS[name] = load_robot(name)
    return _ROBOTS[name]


def _reference_rhs(robot, tau, friction=None):
    """x' = (v, M^-1 (tau - nle - friction)) from crba/nonLinearEffects: no aba involved."""
    model = robot.model
    data = model.createData()
    nq = robot.nq

    def rhs(_t, x):
        q, v = x[:nq], x[nq:]
        M = pin.crba(model, data, q)
        b = pin.nonLinearEffects(model, data, q, v) + robot.friction @ v
        if friction is not None:
            b = b + np.array(
                [
                    c * math.tanh(vi / friction.smoothing) + d * vi
                    for c, d, vi in zip(friction.coulomb, friction.viscous, v, strict=True)
                ]
            )
        return np.concatenate([v, np.linalg.solve(M, tau - b)])

    return rhs


# ------------------------------------------------------------------- accuracy
@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=4)
@given(seed=seeds)
def test_free_motion_conserves_energy(name, seed):
    robot = _robot(name)
    plant = Plant(robot)
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng)
    v = rng.uniform(-2.0, 2.0, robot.nv)
    tau = np.zeros(robot.nv)
    E0 = plant.mechanical_energy(q, v)
    worst = peak_kinetic = 0.0
    for _ in range(1000):  # 1 s at the default 1 kHz, 4 substeps
        q, v = plant.advance(q, v, tau, 1e-3)
        worst = max(worst, abs(plant.mechanical_energy(q, v) - E0))
        peak_kinetic = max(peak_kinetic, pin.computeKineticEnergy(robot.model, robot.data, q, v))
    assert worst <= ENERGY_RTOL * peak_kinetic, (worst, peak_kinetic)


@pytest.mark.parametrize(("name", "speed"), [("planar2", 8.0), ("ur5", 2.0)])
def test_rk4_error_falls_sixteenfold_when_the_step_halves(name, speed):
    robot = _robot(name)
    rng = np.random.default_rng(1)
    q0 = robot.random_configuration(rng)
    v0 = rng.uniform(-speed, speed, robot.nv)
    tau = np.zeros(robot.nv)
    duration = 0.25
    plant = Plant(robot, substeps=1)

    def run(n):
        q, v = q0, v0
        for _ in range(n):
            q, v = plant.advance(q, v, tau, duration / n)
        return np.concatenate([q, v])

    reference = run(3200)
    errors = np.array([np.abs(run(n) - reference).max() for n in (25, 50, 100)])
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all(errors > 1e-12), errors  # above round-off, so the ratio means something
    assert np.all((orders > 3.7) & (orders < 4.3)), (errors, orders)


def test_substeps_divide_the_period():
    robot = _robot("planar2")
    q0, v0, tau = np.array([0.3, 1.2]), np.array([2.0, -3.0]), np.array([0.5, -0.2])
    q4, v4 = Plant(robot, substeps=4).advance(q0, v0, tau, 1e-3)
    one = Plant(robot, substeps=1)
    q, v = q0, v0
    for _ in range(4):
        q, v = one.advance(q, v, tau, 2.5e-4)
    assert_allclose(q4, q, rtol=0, atol=1e-15)
    assert_allclose(v4, v, rtol=0, atol=1e-13)


_UR5_FRICTION = JointFriction([1.0, 1.0, 0.5, 0.2, 0.2, 0.2], [0.5] * 6)


@pytest.mark.parametrize(
    ("name", "friction", "fraction", "atol"),
    [
        ("planar2", None, 0.3, IVP_ATOL),
        ("planar2", PAPER_FRICTION_PLANAR2, 0.3, IVP_FRICTION_ATOL),
        # Below the Coulomb levels: the arm creeps at |v| < eps, the stiff regime.
        ("planar2", PAPER_FRICTION_PLANAR2, 0.05, IVP_FRICTION_ATOL),
        ("ur5", None, 0.05, IVP_ATOL),
        ("ur5", _UR5_FRICTION, 0.05, IVP_FRICTION_ATOL),
    ],
    ids=["planar2", "planar2-friction", "planar2-creep", "ur5", "ur5-friction"],
)
def test_constant_torque_matches_an_independent_integrator(name, friction, fraction, atol):
    robot = _robot(name)
    rng = np.random.default_rng(7)
    q0 = robot.random_configuration(rng)
    v0 = rng.uniform(-1.0, 1.0, robot.nv)
    # Gravity at q0 plus a fraction of the limits: a constant torque at moderate speeds.
    tau = robot.gravity(q0) + fraction * robot.tau_max
    plant = Plant(robot, Disturbances(friction=friction))
    q, v = q0, v0
    for _ in range(500):
        q, v = plant.advance(q, v, tau, 1e-3)
    solution = solve_ivp(
        _reference_rhs(robot, tau, friction),
        (0.0, 0.5),
        np.concatenate([q0, v0]),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
    )
    assert solution.success
    expected = solution.y[:, -1]
    assert_allclose(np.concatenate([q, v]), expected, rtol=0, atol=atol)
    if fraction > 0.1:
        assert np.abs(expected[robot.nq :]).max() > 0.5  # the arm really moves


# ------------------------------------------------------------------- friction
@given(v=arrays(float, 2, elements=st.floats(-20.0, 20.0)))
def test_friction_matches_the_formula_and_opposes_motion(v):
    friction = PAPER_FRICTION_PLANAR2
    eps = friction.smoothing
    expected = np.array(
        [0.2 * math.tanh(v[0] / eps) + 0.4 * v[0], 0.1 * math.tanh(v[1] / eps) + 0.2 * v[1]]
    )
    tau_f = friction.torque(v)
    assert_allclose(tau_f, expected, rtol=1e-14, atol=1e-300)
    assert np.all(tau_f * v >= 0.0)
    assert np.all(np.sign(tau_f) == np.sign(v))
    plant = Plant(_robot("planar2"), Disturbances(friction=friction))
    assert_allclose(plant.friction_torque(v), expected, rtol=1e-14, atol=1e-300)


def test_paper_friction_values():
    friction = JointFriction.paper_planar2()
    assert_array_equal(friction.coulomb, [0.2, 0.1])
    assert_array_equal(friction.viscous, [0.4, 0.2])
    assert friction.smoothing == DEFAULT_SMOOTHING == 1e-2
    # Far from v = 0 the smooth sign is the sign: 0.2 + 0.4 * 1 and -(0.1 + 0.2 * 2).
    assert_allclose(friction.torque([1.0, -2.0]), [0.6, -0.5], rtol=1e-15)


@pytest.mark.parametrize(
    "gamma", [None, [0.05, 0.02], [[0.05, 0.01], [0.01, 0.02]]], ids=["none", "diag", "full"]
)
@settings(max_examples=10)
@given(seed=seeds)
def test_acceleration_subtracts_model_and_disturbance_friction(gamma, seed):
    robot = _robot("planar2").with_friction(gamma)
    plant = Plant(robot, Disturbances(friction=PAPER_FRICTION_PLANAR2))
    rng = np.random.default_rng(seed)
    q, v, tau = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
    expected_friction = robot.friction @ v + PAPER_FRICTION_PLANAR2.torque(v)
    assert_allclose(plant.friction_torque(v), expected_friction, rtol=1e-14)
    M = robot.mass_matrix(q)
    expected = np.linalg.solve(M, tau - robot.bias(q, v) - PAPER_FRICTION_PLANAR2.torque(v))
    assert_allclose(plant.acceleration(q, v, tau), expected, rtol=1e-10, atol=1e-12)


def test_friction_dissipates_energy():
    plant = Plant(_robot("planar2"), Disturbances(friction=PAPER_FRICTION_PLANAR2))
    q, v, tau = np.array([0.2, 1.0]), np.array([3.0, -4.0]), np.zeros(2)
    energies = [plant.mechanical_energy(q, v)]
    for _ in range(500):
        q, v = plant.advance(q, v, tau, 1e-3)
        energies.append(plant.mechanical_energy(q, v))
    assert np.all(np.diff(energies) <= 1e-15)
    assert energies[-1] < 0.05 * energies[0]


def test_default_smoothing_is_stable_where_1e_3_chatters():
    """The reason for DEFAULT_SMOOTHING: at eps = 1e-3 the 0.25 ms RK4 step is unstable."""
    robot = _robot("planar2")
    q_stretched = np.zeros(2)  # the smallest inertia about joint 2, the stiffest friction
    final = {}
    for eps in (1e-3, DEFAULT_SMOOTHING):
        plant = Plant(robot, Disturbances(friction=JointFriction([0.2, 0.1], [0.4, 0.2], eps)))
        stiffness_h = plant.friction_stiffness(q_stretched) * 2.5e-4
        q, v = q_stretched, np.array([0.05, -0.05])
        for _ in range(300):
            q, v = plant.advance(q, v, np.zeros(2), 1e-3)
        final[eps] = (stiffness_h, np.abs(v).max())
    assert final[1e-3][0] > 2.785 > 1.0 > final[DEFAULT_SMOOTHING][0]
    assert final[1e-3][1] > 1e-4  # chatters about v = 0
    assert final[DEFAULT_SMOOTHING][1] < 1e-9  # comes to rest


def test_stable_substeps_bring_a_stiff_friction_to_rest_where_the_default_chatters():
    """Friction at eps = 1e-3 on planar2 stretched: lambda h > 2.785 at the default 0.25 ms.
    ``stable_substeps`` holds lambda h at 0.8 of the limit (the fewest steps that do), and
    with it the arm comes to rest; one step fewer per period would be over 0.8 x 2.785."""
    robot = _robot("planar2")
    friction = Disturbances(friction=JointFriction([0.2, 0.1], [0.4, 0.2], 1e-3))
    plant = Plant(robot, friction)
    q_stretched, q_folded = np.zeros(2), np.array([0.0, 2.5])
    stiffness = plant.friction_stiffness(q_stretched)
    assert stiffness > plant.friction_stiffness(q_folded)  # the stretched arm is the stiffest
    n = plant.stable_substeps([q_folded, q_stretched], 1e-3)
    assert n == math.ceil(stiffness * 1e-3 / (0.8 * 2.785))
    assert n > DEFAULT_SUBSTEPS
    assert stiffness * 1e-3 / n <= 0.8 * 2.785 < stiffness * 1e-3 / (n - 1)
    assert plant.stable_substeps([q_folded], 1e-3) < n  # the stiffness where the run goes
    assert plant.stable_substeps(q_stretched, 2e-3) in (2 * n - 1, 2 * n)  # a longer period
    final = {}
    for substeps in (DEFAULT_SUBSTEPS, n):
        stepped = Plant(robot, friction, substeps=substeps)
        q, v = q_stretched, np.array([0.05, -0.05])
        for _ in range(300):
            q, v = stepped.advance(q, v, np.zeros(2), 1e-3)
        final[substeps] = np.abs(v).max()
    assert final[DEFAULT_SUBSTEPS] > 1e-4  # chatters about v = 0
    assert final[n] < 1e-9  # comes to rest
    # without friction, or with the default smoothing, the default count is kept
    assert Plant(robot).stable_substeps([q_stretched], 1e-3) == DEFAULT_SUBSTEPS
    paper = Plant(robot, Disturbances(friction=PAPER_FRICTION_PLANAR2))
    assert paper.stable_substeps([q_stretched, q_folded], 1e-3) == DEFAULT_SUBSTEPS


class _Zero(Controller):
    def compute(self, state):
        return ControlOutput(np.zeros(state.v.shape[0]))


def test_simulate_warns_when_friction_makes_rk4_unstable():
    robot = _robot("planar2")
    stiff = Plant(robot, Disturbances(friction=JointFriction([0.2, 0.1], [0.4, 0.2], 1e-3)))
    state = PlantState(0.0, np.zeros(2), np.zeros(2))
    with pytest.warns(PathtrackWarning, match=r"stiff.*substeps >= \d+"):
        simulate(stiff, _Zero(), state, t_max=0.002)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        simulate(Plant(robot, Disturbances(friction=PAPER_FRICTION_PLANAR2)), _Zero(), state,
                 t_max=0.002)


def test_friction_rejects_bad_values():
    with pytest.raises(ModelError, match="non-negative"):
        JointFriction([-0.1, 0.1], [0.0, 0.0])
    with pytest.raises(ShapeError, match="shape"):
        JointFriction([0.1, 0.1], [0.0, 0.0, 0.0])
    with pytest.raises(ModelError, match="smoothing"):
        JointFriction([0.1], [0.1], smoothing=0.0)
    with pytest.raises(ShapeError, match="nv = 2"):
        Plant(_robot("planar2"), Disturbances(friction=JointFriction([0.1] * 3, [0.1] * 3)))
    with pytest.raises(ShapeError, match="nv = 2"):
        Plant(_robot("planar2"), Disturbances(noise=TorqueNoise([0.1] * 6)))
    with pytest.raises(ValueError, match="substeps"):
        Plant(_robot("planar2"), substeps=0)


# ----------------------------------------------------------------- saturation
_LIMITS = st.floats(-5.0, 5.0)


@given(tau=arrays(float, 2, elements=_LIMITS), noise=arrays(float, 2, elements=_LIMITS))
def test_actuator_clips_and_flags(tau, noise):
    robot = _robot("planar2")  # limits +-2 and +-1 N m
    plant = Plant(robot)
    applied, saturated = plant.actuate(tau)
    assert_array_equal(applied, np.clip(tau, robot.tau_min, robot.tau_max))
    at_limit = np.isclose(applied, robot.tau_max, rtol=1e-9, atol=0) | np.isclose(
        applied, robot.tau_min, rtol=1e-9, atol=0
    )
    assert_array_equal(saturated, at_limit)
    assert np.all(saturated[(tau > robot.tau_max) | (tau < robot.tau_min)])
    assert_array_equal(applied[~saturated], tau[~saturated])
    noisy, _ = plant.actuate(tau, noise)
    assert_array_equal(noisy, np.clip(tau + noise, robot.tau_min, robot.tau_max))


def test_actuator_flags_a_command_exactly_at_its_limit():
    plant = Plant(_robot("planar2"))
    applied, saturated = plant.actuate([2.0, -0.999])
    assert_array_equal(applied, [2.0, -0.999])
    assert_array_equal(saturated, [True, False])
    _, saturated = plant.actuate([-3.0, 1.0])
    assert_array_equal(saturated, [True, True])


def test_plant_limits_are_the_plant_robots():
    weak = _robot("planar2").with_limits(scale=0.5)
    applied, saturated = Plant(weak).actuate([1.5, 0.4])
    assert_array_equal(applied, [1.0, 0.4])
    assert_array_equal(saturated, [True, False])


# --------------------------------------------------------------- model changes
def test_payload_adds_a_point_mass_at_the_tool_planar2():
    robot = _robot("planar2")
    mass, l1, l2 = 0.2, 0.3, 0.3
    q = np.array([0.3, 0.7])
    M_before = robot.mass_matrix(q).copy()
    heavy = with_payload(robot, mass)
    c2 = math.cos(q[1])
    # Parallel axis: a point mass at distance r from an axis adds m r^2.
    expected = mass * np.array(
        [[l1**2 + l2**2 + 2 * l1 * l2 * c2, l2**2 + l1 * l2 * c2], [l2**2 + l1 * l2 * c2, l2**2]]
    )
    assert_allclose(heavy.mass_matrix(q) - M_before, expected, rtol=1e-12, atol=1e-15)
    assert_array_equal(robot.mass_matrix(q), M_before)  # the input is unchanged
    assert heavy.model is not robot.model
    assert heavy.tool_frame == robot.tool_frame and heavy.tool_frame_id == robot.tool_frame_id
    assert_array_equal(heavy.tau_min, robot.tau_min)
    assert_array_equal(heavy.tau_max, robot.tau_max)
    assert_array_equal(heavy.friction, robot.friction)
    assert heavy.name == robot.name


def test_payload_with_offset_matches_the_point_jacobian_ur5():
    robot = _robot("ur5")
    mass, offset = 1.5, np.array([0.05, -0.02, 0.1])
    q = robot.random_configuration(np.random.default_rng(3))
    inertias_before = [(i.mass, i.lever.copy(), i.inertia.copy()) for i in robot.model.inertias]
    M0, g0 = robot.mass_matrix(q).copy(), robot.gravity(q).copy()
    heavy = with_payload(robot, mass, offset)
    placement = robot.tool_placement(q)
    arm = placement.rotation @ offset  # tool origin -> mass, world frame
    J6 = robot.tool_jacobian(q, OperationalSpace.POSE)  # (6, nv)
    Jp = J6[:3] - pin.skew(arm) @ J6[3:]  # linear Jacobian of the point
    assert_allclose(heavy.mass_matrix(q) - M0, mass * Jp.T @ Jp, rtol=1e-10, atol=1e-12)
    gravity = -robot.model.gravity.linear  # (0, 0, 9.81)
    assert_allclose(heavy.gravity(q) - g0, mass * Jp.T @ gravity, rtol=1e-10, atol=1e-10)
    for (mass0, lever0, inertia0), after in zip(
        inertias_before, robot.model.inertias, strict=True
    ):
        assert mass0 == after.mass
        assert_array_equal(lever0, after.lever)
        assert_array_equal(inertia0, after.inertia)


def test_zero_payload_changes_nothing_and_bad_payloads_raise():
    robot = _robot("planar2")
    q = np.array([1.0, -0.5])
    assert_allclose(with_payload(robot, 0.0).mass_matrix(q), robot.mass_matrix(q), rtol=0)
    with pytest.raises(ModelError, match="mass"):
        with_payload(robot, -1.0)
    with pytest.raises(ShapeError, match="offset"):
        with_payload(robot, 1.0, offset=(0.0, 0.0))


@settings(max_examples=10)
@given(factor=st.floats(0.1, 10.0), seed=seeds)
def test_scaled_masses_scale_inertia_and_gravity(factor, seed):
    robot = _robot("ur5")
    q = robot.random_configuration(np.random.default_rng(seed))
    M0, g0 = robot.mass_matrix(q).copy(), robot.gravity(q).copy()
    scaled = with_scaled_masses(robot, factor)
    assert_allclose(scaled.mass_matrix(q), factor * M0, rtol=1e-12, atol=1e-14)
    assert_allclose(scaled.gravity(q), factor * g0, rtol=1e-12, atol=1e-12)
    assert_array_equal(robot.mass_matrix(q), M0)
    assert_array_equal(scaled.tau_max, robot.tau_max)


@pytest.mark.parametrize("factor", [0.0, -1.0, math.nan, math.inf])
def test_scaled_masses_reject_bad_factors(factor):
    with pytest.raises(ModelError, match="factor"):
        with_scaled_masses(_robot("planar2"), factor)


def test_plant_uses_its_own_model_and_data():
    robot = _robot("planar2")
    heavy = with_payload(robot, 0.5)
    q, v, tau = np.array([0.1, 0.4]), np.zeros(2), np.array([1.0, 0.5])
    a_light = Plant(robot).acceleration(q, v, tau)
    a_heavy = Plant(heavy).acceleration(q, v, tau)
    assert np.all(np.abs(a_heavy) < np.abs(a_light))
    assert_allclose(a_heavy, np.linalg.solve(heavy.mass_matrix(q), tau), rtol=1e-12)


@pytest.mark.parametrize("gamma", ["none", "diagonal", "full"])
@pytest.mark.parametrize("with_friction", [False, True])
def test_every_friction_path_gives_aba_of_the_torque_less_friction(gamma, with_friction):
    """The plant picks a fast path for the friction it has (none, diagonal or full model
    Gamma, with or without joint friction); each must equal the one formula
    aba(q, v, tau - Gamma v - coulomb tanh(v / eps) - viscous v)."""
    matrix = {"none": None, "diagonal": [0.3, 0.2], "full": [[0.3, 0.1], [0.05, 0.2]]}[gamma]
    robot = load_robot("planar2", friction=matrix)
    friction = JointFriction(coulomb=[0.2, 0.1], viscous=[0.4, 0.25], smoothing=0.02) \
        if with_friction else None
    plant = Plant(robot, Disturbances(friction=friction))
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v, tau = rng.uniform(-1, 1, 2), rng.uniform(-2, 2, 2), rng.uniform(-1, 1, 2)
        tau_f = robot.friction @ v
        if friction is not None:
            tau_f = tau_f + np.array([0.2, 0.1]) * np.tanh(v / 0.02) + np.array([0.4, 0.25]) * v
        expected = pin.aba(robot.model, robot.data, q, v, tau - tau_f)
        assert_allclose(plant.acceleration(q, v, tau), expected, rtol=1e-12, atol=1e-12)
        assert_allclose(plant.friction_torque(v), tau_f, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name", ROBOTS)
def test_revolute_arms_integrate_by_addition_to_the_bit(name):
    """On revolute and prismatic joints the RK4 stages add q + h v instead of calling
    pin.integrate: the same sums, so the same state to the last bit."""
    import functools

    robot = load_robot(name)
    friction = JointFriction(coulomb=np.full(robot.nv, 0.1), viscous=np.full(robot.nv, 0.05))
    plant = Plant(robot, Disturbances(friction=friction))
    reference = Plant(robot, plant.disturbances)
    reference._integrate = functools.partial(pin.integrate, reference._model)
    assert plant._integrate is np.add
    rng = np.random.default_rng(5)
    q, v = pin.randomConfiguration(robot.model), rng.normal(size=robot.nv)
    tau = rng.uniform(robot.tau_min, robot.tau_max)
    q1, v1 = plant.advance(q, v, tau, 1e-3)
    q2, v2 = reference.advance(q, v, tau, 1e-3)
    assert_array_equal(q1, q2)
    assert_array_equal(v1, v2)
    assert np.max(np.abs(q1 - q)) > 1e-4  # it moved


def test_a_continuous_joint_integrates_on_its_circle():
    """A continuous joint's configuration is (cos, sin): pin.integrate keeps it on the
    unit circle, where an addition would leave it."""
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelRUBZ(), pin.SE3.Identity(), "wheel")
    model.appendBodyToJoint(joint, pin.Inertia(1.0, np.array([0.2, 0.0, 0.0]),
                                               np.diag([0.01, 0.01, 0.01])), pin.SE3.Identity())
    model.addFrame(pin.Frame("tool", joint, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    from pathtrack.robot import RobotModel

    plant = Plant(RobotModel.from_pinocchio(model, tool_frame="tool", torque_limits=[1.0]))
    assert plant._integrate is not np.add
    q, v = np.array([1.0, 0.0]), np.array([3.0])
    for _ in range(200):
        q, v = plant.advance(q, v, np.array([0.5]), 1e-3)
    assert abs(np.hypot(*q) - 1.0) < 1e-12 and math.atan2(q[1], q[0]) > 0.6
