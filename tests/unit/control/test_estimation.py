"""Online model correction: the RLS estimate, its prior and its physical consistency."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import scipy.optimize

from pathtrack.control.estimation import (
    CorrectionSettings,
    ModelEstimator,
    _closest_consistent,
    _point_mass_parameters,
    _pseudo_inertia,
)
from pathtrack.exceptions import ModelError
from pathtrack.experiment import load_experiment
from pathtrack.robot import (
    RobotModel,
    load_robot,
    with_link_errors,
    with_payload,
    with_scaled_masses,
)
from pathtrack.sim import Disturbances, JointFriction, Plant

DT = 1e-3
Q_START = {"planar2": np.array([-0.5, 1.2]),
           "ur5": np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0])}



@pytest.fixture(scope="module")
def arms():
    return {"planar2": load_robot("planar2"), "ur5": load_experiment("ur5").robot}


def _theta(robot):
    model = robot.model
    return np.concatenate([model.inertias[j].toDynamicParameters()
                           for j in range(1, model.njoints)])


def _params_of_pseudo(P):
    """Pinocchio's dynamic parameters of a 4x4 pseudo-inertia (the inverse of
    ``_pseudo_inertia``): ``I = tr(Sigma) 1 - Sigma``."""
    S = P[:3, :3]
    inertia = np.trace(S) * np.eye(3) - S
    return np.array([P[3, 3], P[0, 3], P[1, 3], P[2, 3], inertia[0, 0], inertia[0, 1],
                     inertia[1, 1], inertia[0, 2], inertia[1, 2], inertia[2, 2]])


def _lowest_relative_eigenvalue(block):
    """Lowest eigenvalue of a body's pseudo-inertia over its trace, computed from the
    dynamic parameters by hand (mass, first moment, inertia about the joint frame)."""
    m, h, (ixx, ixy, iyy, ixz, iyz, izz) = block[0], block[1:4], block[4:]
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    P = np.zeros((4, 4))
    P[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    P[:3, 3] = P[3, :3] = h
    P[3, 3] = m
    return np.linalg.eigvalsh(P)[0] / np.trace(P)


def _assert_physical(estimator):
    """Every body of the URDF with a mass keeps a positive mass and a pseudo-inertia that is
    positive semi-definite (to 1e-3 of its trace, the estimator's documented tolerance),
    and the estimator's model holds exactly the estimate."""
    theta = estimator.inertial_parameters()
    model = estimator.robot.model
    for j in range(estimator.n_bodies):
        block = theta[10 * j: 10 * (j + 1)]
        assert block[0] > 0.0
        assert _lowest_relative_eigenvalue(block) >= -1e-3
        np.testing.assert_allclose(model.inertias[j + 1].toDynamicParameters(), block,
                                   rtol=1e-9, atol=1e-12)


def _excite(plant, q_start, rng, duration=1.0):
    """Periods ``(q0, v0, tau, q1, v1)`` of the plant under a PD on a sum of sines plus
    random torques, clipped to the limits: rich, bounded motion."""
    nv = plant.nv
    robot = plant.robot
    scale = plant.tau_max / plant.tau_max.max()
    freq = rng.uniform(0.5, 2.0, (3, nv))
    phase = rng.uniform(0.0, 2.0 * np.pi, (3, nv))
    amp = 0.8 if nv == 2 else 0.6
    q, v = q_start.copy(), np.zeros(nv)
    periods = []
    for k in range(int(round(duration / DT))):
        ref = q_start + amp * np.mean(np.sin(2 * np.pi * freq * k * DT + phase), axis=0)
        tau = (robot.inverse_dynamics(q, np.zeros(nv), np.zeros(nv))
               + (50.0 * robot.difference(q, ref) - 5.0 * v) * scale
               + rng.normal(0.0, 0.1, nv) * plant.tau_max)
        tau = np.clip(tau, plant.tau_min, plant.tau_max)
        q1, v1 = plant.advance(q, v, tau, DT)
        periods.append((q, v, tau, q1, v1))
        q, v = q1, v1
    return periods


def _feed(estimator, periods, every=50, check=None):
    for k, (q0, v0, tau, q1, v1) in enumerate(periods):
        estimator.observe(q0, v0, tau, q1, v1, DT)
        if k % every == every - 1:
            estimator.update()
            if check is not None:
                check(estimator)


def _prediction_error(robot, truth, periods, rng, count=30):
    """Largest relative error of ``robot``'s inverse dynamics against ``truth``'s at
    states along the motion with fresh velocities and accelerations."""
    m1, d1 = robot.model, robot.model.createData()
    m2, d2 = truth.model, truth.model.createData()
    worst = 0.0
    for k in rng.choice(len(periods), count, replace=False):
        q, v = periods[k][0], periods[k][1] * rng.uniform(0.5, 1.5)
        a = rng.normal(0.0, 5.0, truth.nv)
        expected = pin.rnea(m2, d2, q, v, a)
        got = pin.rnea(m1, d1, q, v, a)
        worst = max(worst, float(np.linalg.norm(got - expected) / np.linalg.norm(expected)))
    return worst


def _variant(robot, kind):
    if kind == "mass x1.3":
        return with_scaled_masses(robot, 1.3)
    if kind == "payload":
        mass = 0.3 if robot.nv == 2 else 2.0
        return with_payload(robot, mass, [0.02, 0.0, 0.03])
    return with_link_errors(robot, np.random.default_rng(3))


# ------------------------------------------------------------------ settings
@pytest.mark.parametrize(("field", "value"), [
    ("prior", 0.0), ("friction_prior", -1.0), ("noise", math.nan), ("creep_speed", math.inf),
    ("coulomb_smoothing", "0.01"), ("forgetting", 0.0), ("forgetting", 1.01),
    ("boundary_tolerance", -1e-3), ("update_every", 0), ("update_every", 2.0),
    ("boundary_every", True),
])
def test_settings_reject_bad_values_naming_the_field(field, value):
    with pytest.raises(ModelError, match=f"CorrectionSettings.{field} must be"):
        CorrectionSettings(**{field: value})


# ------------------------------------------------------------------ estimates
def test_without_data_the_estimate_is_the_urdf(arms):
    robot = arms["ur5"]
    estimator = ModelEstimator(robot)
    assert estimator.update() == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(estimator.estimate, estimator.nominal, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(estimator.inertial_parameters(), _theta(robot), rtol=1e-6,
                               atol=1e-9)
    np.testing.assert_array_equal(estimator.coulomb, np.zeros(robot.nv))
    assert estimator.samples == 0 and estimator.has_friction
    assert estimator.n_params == 10 * estimator.n_bodies + 2 * robot.nv


@pytest.mark.parametrize(("name", "kind", "tolerance"), [
    ("planar2", "mass x1.3", 1e-3), ("planar2", "payload", 1e-3),
    ("planar2", "link errors", 1e-3),
    ("ur5", "mass x1.3", 1e-3),  # the least-squares estimate is consistent: no projection
    # ur5 with a payload or link errors: the least-squares estimate (the prior holding
    # what the data does not see) is not consistent; the closest consistent one in the
    # posterior metric predicts to about 1 % (measured with a converged projection)
    ("ur5", "payload", 3e-2),
    ("ur5", "link errors", 3e-2),
])
def test_estimate_predicts_the_plants_torques(arms, name, kind, tolerance):
    """Regression data of another arm: the estimate's inverse dynamics is that arm's,
    and every intermediate estimate is physically consistent."""
    robot = arms[name]
    truth = _variant(robot, kind)
    rng = np.random.default_rng(0)
    periods = _excite(Plant(truth), Q_START[name], rng)
    estimator = ModelEstimator(robot, CorrectionSettings(friction=False))
    assert _prediction_error(estimator.robot, truth, periods, rng) > 0.1  # the URDF is off
    _feed(estimator, periods, check=_assert_physical)
    estimator.update()
    _assert_physical(estimator)
    assert estimator.samples == len(periods)
    # no body heavier than the whole arm
    total = sum(truth.model.inertias[j].mass for j in range(1, truth.model.njoints))
    assert np.all(estimator.inertial_parameters()[::10] < total)
    assert _prediction_error(estimator.robot, truth, periods, rng) < tolerance
    if kind == "link errors":  # the least-squares estimate was projected, too
        assert estimator.projections > 0
    # the controller's model is untouched: the estimate lives in a private copy
    np.testing.assert_array_equal(_theta(robot), estimator.nominal)


@pytest.mark.parametrize("scale", [1.0, 2.0], ids=["paper friction", "twice the paper's"])
def test_friction_estimates_approach_the_plants(arms, scale):
    robot = arms["planar2"]
    coulomb, viscous = scale * np.array([0.2, 0.1]), scale * np.array([0.4, 0.2])
    plant = Plant(with_scaled_masses(robot, 1.2),
                  Disturbances(friction=JointFriction(coulomb=coulomb, viscous=viscous)))
    rng = np.random.default_rng(1)
    periods = _excite(plant, Q_START["planar2"], rng, duration=1.5)
    estimator = ModelEstimator(robot)
    _feed(estimator, periods, check=_assert_physical)
    np.testing.assert_allclose(estimator.coulomb, coulomb, rtol=0.05)
    np.testing.assert_allclose(estimator.viscous, viscous, rtol=0.05)
    assert _prediction_error(estimator.robot, plant.robot, periods, rng) < 1e-2


def test_friction_stays_physical_when_the_data_asks_for_less(arms):
    """Data that would fit negative friction: Coulomb is clipped at 0, viscous at the value
    that cancels the model's own viscous friction."""
    base = arms["planar2"]
    own = 0.3
    robot = RobotModel(pin.Model(base.model), name=base.name, urdf_path=base.urdf_path,
                       tool_frame=base.tool_frame,
                       torque_limits=np.column_stack([base.tau_min, base.tau_max]),
                       friction=np.diag([own, own]))
    rng = np.random.default_rng(2)
    periods = _excite(Plant(robot), Q_START["planar2"], rng)
    eps = CorrectionSettings().coulomb_smoothing

    def told(extra_coulomb, extra_viscous):
        """The torques as a sensor that is off by a friction-like torque reports them."""
        return [(q0, v0, tau + extra_coulomb * np.tanh(0.5 * (v0 + v1) / eps)
                 + extra_viscous * 0.5 * (v0 + v1), q1, v1)
                for q0, v0, tau, q1, v1 in periods]

    more = ModelEstimator(robot)
    _feed(more, told(0.1, 0.2))
    np.testing.assert_allclose(more.coulomb, [0.1, 0.1], rtol=0.05)
    np.testing.assert_allclose(more.viscous, [0.2, 0.2], rtol=0.05)
    less = ModelEstimator(robot)
    _feed(less, told(-0.1, -0.5))
    np.testing.assert_array_equal(less.coulomb, [0.0, 0.0])
    np.testing.assert_array_equal(less.viscous, [-own, -own])


def test_forgetting_follows_an_arm_that_changes(arms):
    """With forgetting the estimate describes the arm of the last periods; without it, a
    blend of everything seen."""
    robot = arms["planar2"]
    before, after = with_scaled_masses(robot, 0.8), with_scaled_masses(robot, 1.3)
    rng = np.random.default_rng(4)
    first = _excite(Plant(before), Q_START["planar2"], rng, duration=0.4)
    second = _excite(Plant(after), Q_START["planar2"], rng, duration=0.4)
    forgetting = ModelEstimator(robot, CorrectionSettings(friction=False, forgetting=0.97))
    keeping = ModelEstimator(robot, CorrectionSettings(friction=False))
    for estimator in (forgetting, keeping):
        _feed(estimator, first + second, every=10)
    assert _prediction_error(forgetting.robot, after, second, rng) < 1e-3
    assert _prediction_error(keeping.robot, after, second, rng) > 2e-2


def test_the_estimate_does_not_depend_on_when_it_is_solved(arms):
    """Forgetting is per control period: folding 37 queued periods at once must weigh
    them as 37 single updates would (lambda^(k-1-i) for the i-th of k)."""
    robot = arms["planar2"]
    rng = np.random.default_rng(4)
    periods = _excite(Plant(with_scaled_masses(robot, 1.3)), Q_START["planar2"], rng,
                      duration=0.3)
    settings = CorrectionSettings(friction=False, forgetting=0.98)
    often, rarely = ModelEstimator(robot, settings), ModelEstimator(robot, settings)
    _feed(often, periods, every=1)
    _feed(rarely, periods, every=37)
    rarely.update()
    assert often.projections == rarely.projections == 0
    np.testing.assert_allclose(rarely.estimate, often.estimate, rtol=1e-9, atol=1e-12)


def test_reset_forgets_the_folded_and_the_queued_data(arms):
    robot = arms["planar2"]
    truth = with_scaled_masses(robot, 1.3)
    rng = np.random.default_rng(5)
    periods = _excite(Plant(truth), Q_START["planar2"], rng, duration=0.2)
    estimator = ModelEstimator(robot)
    _feed(estimator, periods[:100])
    for q0, v0, tau, q1, v1 in periods[100:]:  # queued, not yet folded
        estimator.observe(q0, v0, tau, q1, v1, DT)
    assert np.max(np.abs(estimator.estimate - estimator.nominal)) > 1e-3
    estimator.reset()
    assert estimator.samples == 0
    np.testing.assert_array_equal(estimator.estimate, estimator.nominal)
    np.testing.assert_allclose(_theta(estimator.robot), _theta(robot), rtol=1e-12)
    estimator.update()
    np.testing.assert_allclose(estimator.estimate, estimator.nominal, rtol=1e-6, atol=1e-9)


def test_friction_torque_takes_the_forward_direction_below_the_creep_speed(arms):
    robot = arms["planar2"]
    estimator = ModelEstimator(robot)
    phi = estimator.nominal.copy()
    phi[-4:] = [0.2, 0.1, 0.4, 0.3]  # Coulomb, then viscous
    estimator._write(phi)
    eps = estimator.settings.coulomb_smoothing
    # fast joints: the smooth Coulomb sign of their own velocity plus viscous
    v = [0.5, -0.8]
    got = estimator.friction_torque(v, [1.0, 1.0], 0.02)
    np.testing.assert_allclose(got, [0.2 * math.tanh(0.5 / eps) + 0.4 * 0.5,
                                     0.1 * math.tanh(-0.8 / eps) - 0.3 * 0.8], rtol=1e-14)
    # at rest: the direction of forward motion, scaled to the creep speed
    got = estimator.friction_torque([0.0, 0.001], [1.0, -2.0], 0.02)
    np.testing.assert_allclose(got, [0.2 * math.tanh(0.02 / eps),
                                     0.1 * math.tanh(-0.04 / eps) + 0.3 * 0.001], rtol=1e-14)
    # a negative scale (driven back past the end) reverses it
    back = estimator.friction_torque([0.0, 0.0], [1.0, -2.0], -0.02)
    np.testing.assert_allclose(back, [-0.2 * math.tanh(0.02 / eps),
                                      0.1 * math.tanh(0.04 / eps)], rtol=1e-14)


# ------------------------------------------------------------------ the prior
@pytest.mark.parametrize("name", ["planar2", "ur5"])
def test_prior_spreads_the_likely_errors_and_nothing_else_much(arms, name):
    """``u^T P0^-1 u`` of an error direction with prior spread ``sigma`` is at most
    ``1 / sigma^2`` (it is one of the covariance's terms) and, these terms being nearly
    independent, not much less."""
    robot = arms[name]
    settings = CorrectionSettings()
    estimator = ModelEstimator(robot, settings)
    info = estimator._prior_information(robot)
    n, prior = estimator.n_inertial, settings.prior
    np.testing.assert_allclose(info, info.T, rtol=0, atol=1e-9 * np.abs(info).max())
    assert np.linalg.eigvalsh(info)[0] > 0

    def form(u):
        full = np.zeros(estimator.n_params)
        full[:n] = u
        return float(full.dot(info).dot(full))

    theta = _theta(robot)
    assert 0.5 <= prior**2 * form(theta) <= 1.0  # every body heavier together
    for j in range(estimator.n_bodies):  # one body heavier
        body = np.zeros(n)
        body[10 * j: 10 * (j + 1)] = theta[10 * j: 10 * (j + 1)]
        assert 0.5 <= prior**2 * form(body) <= 1.0
    total = sum(robot.model.inertias[j].mass for j in range(1, robot.model.njoints))
    payload = _point_mass_parameters(robot.model, robot.tool_frame_id)
    assert 0.5 <= (prior * total) ** 2 * form(payload) <= 1.0 + 1e-9
    # a 0.5 kg point mass in the middle of the first body is far less likely than at the tool
    inside = np.zeros(n)
    inside[:10] = pin.Inertia(1.0, 0.5 * robot.model.inertias[1].lever,
                              np.zeros((3, 3))).toDynamicParameters()
    assert form(inside) > 3.0 * form(payload)
    # friction: independent, spread friction_prior times the torque limit
    limit = np.maximum(np.abs(robot.tau_min), np.abs(robot.tau_max))
    spread = settings.friction_prior * np.concatenate([limit, limit])
    np.testing.assert_allclose(np.diag(info)[n:] * spread**2, 1.0, rtol=1e-9)
    assert np.max(np.abs(info[n:, :n])) < 1e-9 * np.abs(info).max()


def test_point_mass_parameters_are_a_payload_at_the_tool(arms):
    for robot in arms.values():
        mass = 1.7
        expected = _theta(with_payload(robot, mass)) - _theta(robot)
        got = mass * _point_mass_parameters(robot.model, robot.tool_frame_id)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
        assert np.count_nonzero(np.abs(got) > 0) >= 4  # it sits in the tool's body


def test_pseudo_inertia_is_the_second_moment_of_the_mass():
    rng = np.random.default_rng(6)
    masses, points = rng.uniform(0.1, 2.0, 5), rng.normal(0.0, 0.3, (5, 3))
    body = pin.Inertia.Zero()
    expected = np.zeros((4, 4))
    for m, r in zip(masses, points, strict=True):
        body = body + pin.Inertia(m, r, np.zeros((3, 3)))
        homogeneous = np.append(r, 1.0)
        expected += m * np.outer(homogeneous, homogeneous)
    np.testing.assert_allclose(_pseudo_inertia(body.toDynamicParameters()), expected,
                               rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(_params_of_pseudo(expected), body.toDynamicParameters(),
                               rtol=1e-12, atol=1e-14)


def test_physical_accepts_the_urdf_and_rejects_impossible_bodies(arms):
    robot = arms["planar2"]  # thin rods: pseudo-inertias on the boundary of the set
    estimator = ModelEstimator(robot)
    phi = estimator.nominal.copy()
    assert estimator._physical(phi)
    assert estimator._consistent(phi.copy()) is not None
    np.testing.assert_array_equal(estimator._consistent(phi.copy()), phi)  # returned as is
    negative = phi.copy()
    negative[10] = -0.1  # the second body's mass
    assert not estimator._physical(negative)
    fat = phi.copy()  # a moment larger than the sum of the other two about the COM
    fat[10 + 9] += 10.0 * (phi[10 + 4] + phi[10 + 6])
    assert not estimator._physical(fat)
    within = phi.copy()  # a little inside the tolerance of 1e-3 of the trace
    trace = np.trace(_pseudo_inertia(phi[10:20]))
    within[10:20] = _params_of_pseudo(_pseudo_inertia(phi[10:20])
                                      - 5e-4 * trace * np.outer([0, 0, 1, 0], [0, 0, 1, 0]))
    assert estimator._physical(within)
    beyond = phi.copy()
    beyond[10:20] = _params_of_pseudo(_pseudo_inertia(phi[10:20])
                                      - 3e-3 * trace * np.outer([0, 0, 1, 0], [0, 0, 1, 0]))
    assert not estimator._physical(beyond)


# ------------------------------------------------------------ the projection
_TRIL = np.tril_indices(4)


def _reference_projection(target, info, start):
    """The consistent minimiser by BFGS over Cholesky factors (P_j = L_j L_j^T)."""
    bodies = len(target) // 10

    def params(x):
        out = []
        for j in range(bodies):
            L = np.zeros((4, 4))
            L[_TRIL] = x[10 * j: 10 * (j + 1)]
            out.append(_params_of_pseudo(L @ L.T))
        return np.concatenate(out)

    def cost(x):
        d = params(x) - target
        return 0.5 * d.dot(info).dot(d)

    x0 = np.concatenate([np.linalg.cholesky(_pseudo_inertia(start[10 * j: 10 * (j + 1)])
                                            + 1e-9 * np.eye(4))[_TRIL] for j in range(bodies)])
    result = scipy.optimize.minimize(cost, x0, method="BFGS",
                                     options={"gtol": 1e-14, "maxiter": 5000})
    return params(result.x), float(result.fun)


def _projection_problem(seed, bodies, *, interior_start):
    """A random PD metric, a consistent start (on the boundary of the set, or inside it)
    and a target made inconsistent by a rank-one dent in every body's pseudo-inertia."""
    rng = np.random.default_rng(seed)
    start, target = [], []
    for _ in range(bodies):
        L = rng.normal(size=(4, 4) if interior_start else (4, 3))
        P = L @ L.T
        start.append(_params_of_pseudo(P))
        dent = rng.normal(size=4)
        target.append(_params_of_pseudo(P - 2.0 * np.outer(dent, dent)))
    A = rng.normal(size=(10 * bodies, 10 * bodies))
    return np.concatenate(target), A @ A.T + 0.5 * np.eye(10 * bodies), np.concatenate(start)


def _cost(theta, target, info):
    d = theta - target
    return 0.5 * float(d.dot(info).dot(d))


def _consistent_everywhere(theta):
    return all(np.linalg.eigvalsh(_pseudo_inertia(theta[10 * j: 10 * (j + 1)]))[0] >= 0
               for j in range(len(theta) // 10))


@pytest.mark.parametrize(("seed", "bodies"), [(1, 1), (2, 1), (3, 2)])
def test_projection_is_the_closest_consistent_point_in_the_metric(seed, bodies):
    target, info, start = _projection_problem(seed, bodies, interior_start=False)
    assert not _consistent_everywhere(target)
    got = _closest_consistent(target, info, start, list(range(bodies)))
    assert _consistent_everywhere(got)
    reference, best = _reference_projection(target, info, start)
    assert _cost(got, target, info) <= best * (1 + 1e-3)
    np.testing.assert_allclose(got, reference, rtol=0, atol=1e-4 * np.abs(reference).max())
    # no consistent point nearby is cheaper
    rng = np.random.default_rng(seed)
    cost = _cost(got, target, info)
    for _ in range(200):
        trial = got + rng.normal(0.0, 1e-3, got.size) * np.abs(got).max()
        if _consistent_everywhere(trial):
            assert _cost(trial, target, info) >= cost * (1 - 1e-9)


def test_projection_of_a_consistent_target_is_the_target():
    target, info, start = _projection_problem(4, 2, interior_start=False)
    inside = np.concatenate([_params_of_pseudo(_pseudo_inertia(start[10 * j: 10 * (j + 1)])
                                               + 0.5 * np.eye(4)) for j in range(2)])
    got = _closest_consistent(inside, info, start, [0, 1])
    np.testing.assert_allclose(got, inside, rtol=0, atol=2e-5 * np.abs(inside).max())


def test_projection_keeps_inactive_bodies_at_the_start():
    target, info, start = _projection_problem(5, 2, interior_start=False)
    got = _closest_consistent(target, info, start, [1])
    np.testing.assert_array_equal(got[:10], start[:10])
    assert _consistent_everywhere(got[10:])
    reference, best = _reference_projection(target[10:], info[10:, 10:], start[10:])
    assert _cost(got[10:], target[10:], info[10:, 10:]) <= best * (1 + 1e-3)


def test_projection_from_an_interior_start_far_from_the_minimiser():
    """An interior start far from the minimiser: the whole barrier schedule still reaches
    it (a shortened one from a warm start was measured to stop far short, DEVELOPING)."""
    target, info, start = _projection_problem(0, 1, interior_start=True)
    got = _closest_consistent(target, info, start, [0])
    _, best = _reference_projection(target, info, start)
    assert _cost(got, target, info) <= best * (1 + 1e-3)


def test_projection_in_the_metric_of_real_data(arms):
    """The metric of 50 periods of ur5 data with a payload: the prior alone holds some
    directions (the first body's mass: joint 1 is vertical). The projection must beat the
    plain eigenvalue clip of each body's pseudo-inertia (consistent, not optimal), and a
    second projection from its own result must stay there, as the estimator does it."""
    robot = arms["ur5"]
    rng = np.random.default_rng(0)
    periods = _excite(Plant(_variant(robot, "payload")), Q_START["ur5"], rng, duration=0.05)
    settings = CorrectionSettings(friction=False)
    estimator = ModelEstimator(robot, settings)
    model, data = robot.model, robot.model.createData()
    weight = 1.0 / np.maximum(np.abs(robot.tau_min), np.abs(robot.tau_max))
    rows = np.concatenate([
        pin.computeJointTorqueRegressor(model, data, 0.5 * (q0 + q1), 0.5 * (v0 + v1),
                                        (v1 - v0) / DT) * weight[:, None]
        for q0, v0, _, q1, v1 in periods])
    torques = np.concatenate([tau * weight for _, _, tau, _, _ in periods])
    prior = estimator._prior_information(robot) * settings.noise**2
    info = rows.T @ rows + prior
    nominal = _theta(robot)
    target = np.linalg.solve(info, rows.T @ torques + prior @ nominal)
    assert not _consistent_everywhere(target)
    clipped = []
    for j in range(estimator.n_bodies):
        w, V = np.linalg.eigh(_pseudo_inertia(target[10 * j: 10 * (j + 1)]))
        clipped.append(_params_of_pseudo((V * np.maximum(w, 0.0)) @ V.T))
    witness = _cost(np.concatenate(clipped), target, info)
    active = list(range(estimator.n_bodies))
    got = _closest_consistent(target, info, nominal, active)
    again = _closest_consistent(target, info, got, active)
    masses = target[::10]
    assert _cost(got, target, info) <= witness
    np.testing.assert_allclose(again[::10], got[::10], rtol=1e-3)
    np.testing.assert_allclose(got[::10], masses, rtol=0.05)


def test_the_residual_rms_with_forgetting_does_not_depend_on_how_periods_are_folded():
    """The squares of the residuals are discounted by age, and so is the count of rows
    they are divided by: folding 1, 5 or 40 periods at a time gives the same RMS (it was
    2 % low at 5 and 17 % at 40 with forgetting 0.98, when every new row counted 1)."""
    robot = load_robot("planar2")
    model, data = robot.model, robot.model.createData()
    limit = np.maximum(abs(robot.tau_min), abs(robot.tau_max))
    disturbance = 0.3 * limit[0]
    rng = np.random.default_rng(12)
    periods = []
    for _ in range(40):
        q, v, a = rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 2), rng.uniform(-10, 10, 2)
        tau = pin.rnea(model, data, q, v, a) + [disturbance, 0.0]
        periods.append((q - 5e-4 * v, v - 5e-4 * a, tau, q + 5e-4 * v, v + 5e-4 * a, 1e-3))
    rms = []
    for every in (1, 5, 40):
        estimator = ModelEstimator(robot, CorrectionSettings(friction=False, forgetting=0.98))
        for k, period in enumerate(periods):
            estimator.observe(*period)
            if k % every == every - 1:
                estimator._fold()
        rms.append(estimator.residual_std())
    np.testing.assert_allclose(rms[1:], rms[0], rtol=1e-9)
