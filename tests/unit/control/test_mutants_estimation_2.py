"""Online model correction, second pass over the mutation survivors: boundaries of the
settings, the documented prior covariance term by term, the residual RMS in closed form,
the projection schedule, the feasible step and the barrier's exact answers."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pathtrack.control.estimation import (
    _BASIS,
    _IDENTITY,
    CorrectionSettings,
    ModelEstimator,
    _closest_consistent,
    _feasible_step,
    _point_mass_parameters,
    _pseudo_inertia,
)
from pathtrack.robot import RobotModel, load_robot, with_scaled_masses
from pathtrack.robot.variants import _body_sizes
from tests.unit.control.test_estimation import (
    _excite,
    _params_of_pseudo,
    _projection_problem,
)

_B = _BASIS.reshape(10, 16)


def _toy_arm(masses, *, tool_body=-1):
    """Revolute joints about z, 0.3 m apart; a body of mass 0 has no inertia at all."""
    model = pin.Model()
    parent, joints = 0, []
    for j, m in enumerate(masses):
        placement = pin.SE3(np.eye(3), np.array([0.3 if j else 0.0, 0.0, 0.0]))
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{j}")
        lever = np.array([0.15, 0.0, 0.0]) if m > 0 else np.zeros(3)
        model.appendBodyToJoint(joint, pin.Inertia(m, lever, np.diag([1.0, 2.0, 3.0]) * 1e-2 * m),
                                pin.SE3.Identity())
        model.addJointFrame(joint)
        parent = joint
        joints.append(joint)
    model.addFrame(pin.Frame("tool", joints[tool_body], 0,
                             pin.SE3(np.eye(3), np.array([0.3, 0.0, 0.0])),
                             pin.FrameType.OP_FRAME))
    return RobotModel.from_pinocchio(model, tool_frame="tool",
                                     torque_limits=[10.0] * len(masses))


def _periods(truth, rng, count, dt=1e-3, offset=None):
    """Periods built about known midpoints from ``truth``'s dynamics (exact regression rows),
    plus ``offset`` added to every torque."""
    model, data = truth.model, truth.model.createData()
    out = []
    for _ in range(count):
        q, v = rng.uniform(-2.0, 2.0, truth.nv), rng.uniform(-3.0, 3.0, truth.nv)
        a = rng.uniform(-10.0, 10.0, truth.nv)
        tau = pin.rnea(model, data, q, v, a).copy()
        if offset is not None:
            tau += offset
        out.append((q - 0.5 * dt * v, v - 0.5 * dt * a, tau, q + 0.5 * dt * v,
                    v + 0.5 * dt * a, dt))
    return out


# ------------------------------------------------------------------ settings boundaries
def test_settings_accept_the_boundary_values():
    # mutants: boundary_tolerance > 0, an integer setting > 1 or >= 2
    settings = CorrectionSettings(boundary_tolerance=0.0, update_every=1, project_every=1,
                                  boundary_every=1)
    assert settings.boundary_tolerance == 0.0
    assert (settings.update_every, settings.project_every, settings.boundary_every) == (1, 1, 1)


# ------------------------------------------------------------------ the prior, term by term
def _documented_covariance(robot, estimator):
    """The prior covariance as ``_prior_information``'s docstring lists its terms."""
    model, n = robot.model, estimator.n_inertial
    prior, theta = estimator.settings.prior, estimator.nominal[:n]
    total = sum(model.inertias[j].mass for j in range(1, model.njoints))  # not the base's
    sizes = _body_sizes(model)
    cov = np.zeros((estimator.n_params, estimator.n_params))
    cov[:n, :n] = prior**2 * np.outer(theta, theta)
    for j in range(estimator.n_bodies):
        block = slice(10 * j, 10 * (j + 1))
        m, L = max(theta[10 * j], 1e-3 * total, 1e-6), sizes[j + 1]
        spread = 0.3 * prior * np.array([m, m * L, m * L, m * L] + [m * L * L] * 6)
        cov[block, block] += prior**2 * np.outer(theta[block], theta[block]) + np.diag(spread**2)
    payload = _point_mass_parameters(model, robot.tool_frame_id)
    cov[:n, :n] += (prior * total) ** 2 * np.outer(payload, payload)
    if estimator.has_friction:
        limit = np.maximum(np.abs(robot.tau_min), np.abs(robot.tau_max))
        k = np.arange(n, estimator.n_params)
        cov[k, k] = (estimator.settings.friction_prior * np.concatenate([limit, limit])) ** 2
    return cov


@pytest.mark.parametrize("name", ["planar2", "ur5"])
def test_the_prior_information_inverts_the_documented_covariance(name):
    # mutants: the first moment's spread m / L, the base's mass (ur5: 4 kg) in the total
    robot = load_robot(name)
    estimator = ModelEstimator(robot)
    cov = _documented_covariance(robot, estimator)
    got = np.linalg.inv(estimator._prior_information(robot))
    # measured: diagonal to 2e-12 relative, every entry to 1.3e-11 of the largest
    np.testing.assert_allclose(np.diag(got), np.diag(cov), rtol=1e-8)
    np.testing.assert_allclose(got, cov, rtol=0, atol=1e-9 * np.abs(cov).max())


@pytest.mark.parametrize(("masses", "floor"), [
    ([2.0, 1e-5], 2.00001e-3),  # a body lighter than a thousandth of the arm (2.00001 kg)
    ([5e-4, 0.0], 1e-6),  # an arm of half a gram with a massless body: the 1 mg floor
], ids=["light body", "micro arm"])
def test_a_light_bodys_prior_spread_is_floored(masses, floor):
    # mutants: the floor of a thousandth of the arm dropped, 1e-3 / total, the 1e-6 dropped
    robot = _toy_arm(masses, tool_body=0)
    estimator = ModelEstimator(robot, CorrectionSettings(friction=False))
    cov = np.linalg.inv(estimator._prior_information(robot))
    L = _body_sizes(robot.model)[2]
    # the second body's product of inertia Ixy: no other term reaches it (the payload is in
    # the first body, Ixy of the URDF is 0), so its variance is (0.3 prior m L^2)^2
    assert estimator.nominal[10 + 5] == 0.0
    np.testing.assert_allclose(cov[10 + 5, 10 + 5], (0.3 * 0.5 * floor * L**2) ** 2,
                               rtol=1e-6)  # measured 2e-15 and 5e-15
    np.testing.assert_allclose(np.diag(cov), np.diag(_documented_covariance(robot, estimator)),
                               rtol=1e-6)


# ------------------------------------------------------------------ the residual RMS
def test_the_residual_rms_of_a_constant_torque_offset_in_closed_form():
    """Torques of the URDF's own dynamics plus ``d`` on the first joint only: at the URDF's
    parameters every row of that joint leaves ``d / limit``, the other's 0, so the RMS over
    the rows is ``d / (limit sqrt 2)``; not estimated (0) while rows <= parameters."""
    # mutants: the weights, the rows' count and the sums' accumulation and sign
    robot = load_robot("planar2")
    limit = np.maximum(np.abs(robot.tau_min), np.abs(robot.tau_max))
    d = 0.3 * limit[0]
    estimator = ModelEstimator(robot, CorrectionSettings(friction=False))
    assert estimator.n_params == 20
    assert estimator.residual_std() == 0.0
    rng = np.random.default_rng(11)
    for batch in range(3):  # 20 rows (as many as parameters), then 40, then 60
        for period in _periods(robot, rng, 10, offset=np.array([d, 0.0])):
            estimator.observe(*period)
        estimator._fold()  # the estimate stays at the URDF's parameters
        if batch == 0:
            assert estimator.residual_std() == 0.0
        else:  # measured 3e-16 relative
            assert estimator.residual_std() == pytest.approx(d / limit[0] / math.sqrt(2.0),
                                                             rel=1e-9)


def test_the_residual_rms_with_forgetting_weighs_squares_and_rows_alike():
    """Forgetting discounts the squared residuals and the count of rows by the same
    factors: one period per fold, the constant offset's RMS stays ``d / (limit sqrt 2)``."""
    # mutants: the decayed sum of squares or row count replaced, or divided by the decay
    robot = load_robot("planar2")
    limit = np.maximum(np.abs(robot.tau_min), np.abs(robot.tau_max))
    d = 0.3 * limit[0]
    estimator = ModelEstimator(robot, CorrectionSettings(friction=False, forgetting=0.98))
    rng = np.random.default_rng(12)
    for period in _periods(robot, rng, 40, offset=np.array([d, 0.0])):
        estimator.observe(*period)
        estimator._fold()
    assert 2.0 * (1.0 - 0.98**40) / 0.02 > estimator.n_params  # 55.4 discounted rows
    assert estimator.residual_std() == pytest.approx(d / limit[0] / math.sqrt(2.0), rel=1e-9)


# ------------------------------------------------------------------ update's bookkeeping
def test_update_counts_its_solves_and_reports_the_change_in_prior_deviations():
    # mutants: the solve counter's start and step, the change's scale (times or over 2)
    robot = load_robot("planar2")
    estimator = ModelEstimator(robot)
    assert estimator.updates == 0
    for period in _periods(with_scaled_masses(robot, 1.3), np.random.default_rng(13), 30):
        estimator.observe(*period)
    before = estimator.estimate.copy()
    # the conditional prior deviation 1 / sqrt(P0^-1_kk) (of the URDF's model: taken before
    # the update writes the estimate into the estimator's)
    deviation = 1.0 / np.sqrt(np.diag(estimator._prior_information(robot)))
    change = estimator.update()
    assert estimator.updates == 1
    expected = float(np.max(np.abs(estimator.estimate - before) / deviation))
    assert expected > 1.0  # measured 2.0: the data moved the estimate
    assert change == pytest.approx(expected, rel=1e-12)
    estimator.update()
    assert estimator.updates == 2
    estimator.reset()
    assert estimator.updates == 0


# ------------------------------------------------------------------ massless bodies
def test_a_massless_body_is_neither_estimated_nor_overwritten():
    """A body of mass 0 in the URDF (a frame-only link): not active, so the URDF's
    parameters are consistent, and writing an estimate leaves its (zero) inertia alone
    rather than dividing its first moment by its mass."""
    # mutants: active with mass >= 0, written with mass >= 0 (a NaN centre of mass)
    robot = _toy_arm([1.0, 0.0])
    estimator = ModelEstimator(robot, CorrectionSettings(friction=False))
    assert estimator._active == [0]
    assert estimator._physical(estimator.nominal.copy())
    estimator.update()
    np.testing.assert_allclose(estimator.estimate, estimator.nominal, rtol=1e-6, atol=1e-9)
    inertia = estimator.robot.model.inertias[2]
    assert inertia.mass == 0.0
    np.testing.assert_array_equal(inertia.lever, np.zeros(3))
    np.testing.assert_array_equal(inertia.inertia, np.zeros((3, 3)))


def test_the_semidefinite_option_writes_the_nearest_semidefinite_body():
    """A body 5e-4 of its trace outside the set is consistent (within the tolerance); with
    ``semidefinite=True`` the model holds its pseudo-inertia with that eigenvalue at 0."""
    # mutants: the option dropped (None, bool(None))
    robot = load_robot("planar2")
    phi = ModelEstimator(robot).nominal.copy()
    P = _pseudo_inertia(phi[10:20])
    phi[10:20] = _params_of_pseudo(P - 5e-4 * np.trace(P) * np.outer([0, 0, 1, 0], [0, 0, 1, 0]))
    assert np.linalg.eigvalsh(_pseudo_inertia(phi[10:20]))[0] < -1e-4 * np.trace(P)
    for semidefinite in (False, True):
        estimator = ModelEstimator(robot, semidefinite=semidefinite)
        assert estimator._physical(phi)
        estimator._write(phi)
        written = estimator.robot.model.inertias[2].toDynamicParameters()
        lowest = np.linalg.eigvalsh(_pseudo_inertia(written))[0]
        if semidefinite:  # measured 1e-19
            assert abs(lowest) <= 1e-12 * np.trace(P)
        else:
            np.testing.assert_allclose(written, phi[10:20], rtol=1e-12, atol=1e-15)


# ------------------------------------------------------------------ consistency
def _fat_second_body(estimator):
    """The URDF's parameters with planar2's second body given a moment about z larger
    than the sum of the other two (not consistent), and some friction."""
    phi = estimator.nominal.copy()
    phi[10 + 9] += 10.0 * (phi[10 + 4] + phi[10 + 6])
    phi[-4:] = [0.2, 0.1, 0.4, 0.3]
    assert not estimator._physical(phi)
    return phi


def test_an_inconsistent_estimate_is_projected_on_the_first_then_every_fourth_update():
    """``project_every = 4``: the first inconsistent estimate is projected, the next three
    keep the last consistent inertial part, the fourth is projected again; the friction
    part is always the estimate's own (the projection moves the inertial part only)."""
    # mutants: the skip counter's step and reset, the comparison, the projection counter,
    # the inertial part's length (the whole vector replaced)
    robot = load_robot("planar2")
    estimator = ModelEstimator(robot)  # no update yet: the prior is the metric
    assert estimator.settings.project_every == 4
    phi = _fat_second_body(estimator)
    n = estimator.n_inertial
    counts = []
    for _ in range(9):
        got = estimator._consistent(phi.copy())
        counts.append(estimator.projections)
        np.testing.assert_array_equal(got[n:], phi[n:])
        if counts[-1] > (counts[-2] if len(counts) > 1 else 0):  # projected
            assert estimator._physical(got)
            assert abs(got[10 + 9] - estimator.nominal[10 + 9]) > 1e-6  # it moved
        else:
            np.testing.assert_array_equal(got[:n], estimator.estimate[:n])
    assert counts == [1, 1, 1, 1, 2, 2, 2, 2, 3]


def test_a_failed_projection_keeps_the_last_consistent_inertial_part():
    """A metric the projection cannot use (all zero: a singular Newton system) raises
    ``LinAlgError`` in it; the inertial part stays at the last consistent estimate."""
    # mutant: None (NaN) written instead
    robot = load_robot("planar2")
    estimator = ModelEstimator(robot)
    phi = _fat_second_body(estimator)
    estimator._prior_info = np.zeros_like(estimator._prior_info)
    n = estimator.n_inertial
    with pytest.raises(np.linalg.LinAlgError):
        _closest_consistent(phi[:n], estimator._prior_info[:n, :n], estimator.estimate[:n],
                            estimator._active)
    got = estimator._consistent(phi.copy())
    np.testing.assert_array_equal(got[:n], estimator.nominal[:n])
    np.testing.assert_array_equal(got[n:], phi[n:])
    assert estimator.projections == 1


def test_a_body_of_zero_mass_is_not_physical():
    """Mass exactly 0, no first moment, a valid rotational inertia: the pseudo-inertia is
    positive semi-definite, but a body without mass is not a body."""
    # mutants: the mass check dropped, or `< 0`
    estimator = ModelEstimator(load_robot("planar2"))
    phi = estimator.nominal.copy()
    phi[10:20] = _params_of_pseudo(np.diag([0.01, 0.01, 0.01, 0.0]))
    assert np.linalg.eigvalsh(_pseudo_inertia(phi[10:20]))[0] == 0.0
    assert not estimator._physical(phi)
    phi[10] = 1e-9  # the lightest mass is a body
    assert estimator._physical(phi)


def test_a_body_exactly_at_the_tolerance_is_physical():
    """Lowest eigenvalue of the pseudo-inertia exactly ``-1e-3`` of its trace: accepted
    ("semi-definite to 1e-3 of its trace"), one ulp lower: rejected."""
    # mutant: `>` for `>=`
    estimator = ModelEstimator(load_robot("planar2"))
    phi = estimator.nominal.copy()
    a = -1e-3
    for _ in range(5):  # the fixed point a = -1e-3 (a + 1) in floating point
        a = float(-1e-3 * (a + 1.0))
    phi[10:20] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, a, 0.0, 0.0, a]  # P = diag(a, 0, 0, 1)
    P = phi[10:20].dot(_B).reshape(4, 4)
    assert np.linalg.eigvalsh(P)[0] == -1e-3 * np.trace(P)  # the tie, exactly
    assert estimator._physical(phi)
    phi[16] = phi[19] = np.nextafter(a, -1.0)
    assert not estimator._physical(phi)


# ------------------------------------------------------------------ the payload direction
def test_the_point_mass_sits_in_the_block_of_the_frames_joint():
    # mutants: `joint >= 0` (a frame of the base: an empty block) and `joint > 1`
    robot = _toy_arm([1.0, 0.5], tool_body=0)  # the tool 0.3 m out on the first body
    got = _point_mass_parameters(robot.model, robot.tool_frame_id)
    x = 0.3  # [m, m c, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] of 1 kg at (x, 0, 0)
    np.testing.assert_allclose(got[:10], [1.0, x, 0, 0, 0, 0, x * x, 0, 0, x * x], atol=1e-15)
    np.testing.assert_array_equal(got[10:], np.zeros(10))
    base = robot.model.getFrameId("universe")
    assert robot.model.frames[base].parentJoint == 0
    np.testing.assert_array_equal(_point_mass_parameters(robot.model, base), np.zeros(20))


# ------------------------------------------------------------------ the feasible step
def test_the_feasible_step_is_the_distance_to_the_first_singular_pseudo_inertia():
    """Body 0 at ``P = 1``, stepping ``dP = diag(-1, -2, 0, 0)``: singular at ``alpha =
    1/2``. Body 1 at ``P = 2``, stepping ``diag(0, 1, 1, 1)``: never (its lowest rate is
    exactly 0, which bounds nothing). Outside the set no step is feasible."""
    # mutants: the second-lowest rate, `<= 0`, the shrinking mask dropped, -2 / rate
    theta = np.concatenate([_IDENTITY, 2.0 * _IDENTITY])
    step = np.concatenate([_params_of_pseudo(np.diag([-1.0, -2.0, 0.0, 0.0])),
                           _params_of_pseudo(np.diag([0.0, 1.0, 1.0, 1.0]))])
    assert _feasible_step(theta, step, 2) == 0.5
    P = _pseudo_inertia((theta + 0.5 * step)[:10])
    assert np.linalg.eigvalsh(P)[0] == pytest.approx(0.0, abs=1e-15)
    assert _feasible_step(theta[10:], step[10:], 1) == math.inf
    # mutant: 1.0 for a start outside the set
    outside = theta.copy()
    outside[:10] = _params_of_pseudo(np.diag([-0.1, 1.0, 1.0, 1.0]))
    assert _feasible_step(outside, step, 2) == 0.0


# ------------------------------------------------------------------ the projection's answers
_G = _B.dot(_B.T)  # theta^T G theta = |P(theta)|_F^2: the Frobenius metric of pseudo-inertias


def _frobenius_problem(seed, bodies, *, scale=1.0, interior_start=True):
    """A target with one negative eigenvalue per body, in the Frobenius metric of the
    pseudo-inertias: the closest consistent point is the eigenvalue clip (closed form)."""
    rng = np.random.default_rng(seed)
    target, start, clipped = [], [], []
    for _ in range(bodies):
        V, _ = np.linalg.qr(rng.normal(size=(4, 4)))
        values = scale * np.array([-0.5, 0.3, 0.7, 1.5])
        target.append(_params_of_pseudo((V * values) @ V.T))
        clipped.append(_params_of_pseudo((V * np.maximum(values, 0.0)) @ V.T))
        L = rng.normal(size=(4, 4) if interior_start else (4, 3))
        start.append(_params_of_pseudo(scale * L @ L.T))
    return (np.concatenate(target), np.kron(np.eye(bodies), _G), np.concatenate(start),
            np.concatenate(clipped))


@pytest.mark.parametrize(("seed", "bodies", "scale", "interior_start"), [
    (0, 1, 1.0, True), (1, 2, 1.0, True), (2, 1, 100.0, True), (3, 1, 1.0, False),
    (4, 1, 1e-3, True),
], ids=["one body", "two bodies", "heavy", "start on the boundary", "light"])
def test_the_projection_in_the_frobenius_metric_is_the_eigenvalue_clip(seed, bodies, scale,
                                                                       interior_start):
    """Closed form: the nearest positive semi-definite matrix in the Frobenius norm clips
    the negative eigenvalue to 0. The result sits strictly inside, its lowest eigenvalue
    raised to the documented floor of 1e-12 of the trace."""
    # mutants: the objective's value or the line search inconsistent with its gradient, the
    # ridge, the step length, the stopping rule, the final floor (1e-12 / trace, its eigen-
    # value index)
    target, info, start, clipped = _frobenius_problem(seed, bodies, scale=scale,
                                                      interior_start=interior_start)
    got = _closest_consistent(target, info, start, list(range(bodies)))
    # measured at most 2.5e-9 of the largest parameter (the mutants: 3e-8 to 0.03)
    np.testing.assert_allclose(got, clipped, rtol=0, atol=1e-8 * np.abs(clipped).max())
    for j in range(bodies):
        P = _pseudo_inertia(got[10 * j: 10 * (j + 1)])
        # measured 1e-12 (9.997e-13 for the light body); the mutants: 1e-16 to 2e-7
        assert np.linalg.eigvalsh(P)[0] / np.trace(P) == pytest.approx(1e-12, rel=1e-2, abs=0.0)


def _optimality_residual(theta, target, info):
    """Relative residual of the KKT conditions of the projection: the gradient
    ``info (theta - target)`` must be ``sum_j B_j vec(Z_j)`` with ``Z_j`` supported on the
    null space of body j's pseudo-inertia (eigenvalues below 1e-6 of its trace)."""
    gradient = info.dot(theta - target)
    columns = []
    for j in range(len(theta) // 10):
        P = _pseudo_inertia(theta[10 * j: 10 * (j + 1)])
        values, vectors = np.linalg.eigh(P)
        U = vectors[:, values < 1e-6 * np.trace(P)]
        for a in range(U.shape[1]):
            for b in range(a, U.shape[1]):
                Z = np.outer(U[:, a], U[:, b])
                column = np.zeros(len(theta))
                column[10 * j: 10 * (j + 1)] = _B.dot((Z + Z.T).reshape(16))
                columns.append(column)
    C = np.array(columns).T
    coefficients, *_ = np.linalg.lstsq(C, gradient, rcond=None)
    return float(np.linalg.norm(gradient - C.dot(coefficients)) / np.linalg.norm(gradient))


@pytest.mark.parametrize(("seed", "bodies"), [(1, 2), (2, 3), (4, 2), (5, 3), (8, 3)])
def test_the_projection_meets_the_optimality_conditions_in_a_random_metric(seed, bodies):
    """No reference solver needed: at the minimiser the metric's gradient lies in the cone
    spanned by the active constraints (the null spaces of the singular pseudo-inertias)."""
    # mutants: the backtracking's factor (fixed 0.5, growing), the barrier's weight in the
    # objective's value, the ridge's sign
    target, info, start = _projection_problem(seed, bodies, interior_start=False)
    got = _closest_consistent(target, info, start, list(range(bodies)))
    # measured 2e-11 to 4e-9 (the mutants: 3e-8 to 0.8)
    assert _optimality_residual(got, target, info) <= 1e-8


def _ill_conditioned_problem(seed, bodies):
    """``_random_problem`` in a metric with eigenvalues from 1e-12 to 1 (as the prior alone
    holds some directions of real data)."""
    target, _, start = _projection_problem(seed, bodies, interior_start=False)
    n = 10 * bodies
    V, _ = np.linalg.qr(np.random.default_rng(100 + seed).normal(size=(n, n)))
    return target, (V * np.logspace(-12, 0, n)) @ V.T, start


def test_the_projection_in_a_metric_conditioned_1e12_still_answers():
    """At some levels the line search cannot decrease the objective any more (three times
    here), which ends that level, not the projection."""
    # mutant: `return` (None) when the backtracking runs out
    target, info, start = _ill_conditioned_problem(1, 1)
    got = _closest_consistent(target, info, start, [0])
    assert got is not None and got.shape == (10,)
    assert np.linalg.eigvalsh(_pseudo_inertia(got))[0] > 0.0
    assert _optimality_residual(got, target, info) <= 1e-6  # measured 7.9e-8


def test_a_body_lifted_to_the_floor_sits_exactly_on_it():
    """The last barrier step leaves the first body's lowest eigenvalue at 2.6e-13 of its
    trace, below the floor of 1e-12: it is raised by the difference along the identity's
    pseudo-inertia, so it ends on the floor (the second body, above it, is left alone)."""
    # mutant: raised by the floor plus the eigenvalue (to 1.5e-12)
    target, info, start = _ill_conditioned_problem(3, 2)
    got = _closest_consistent(target, info, start, [0, 1])
    lowest = [np.linalg.eigvalsh(_pseudo_inertia(got[10 * j: 10 * (j + 1)]))[0]
              / np.trace(_pseudo_inertia(got[10 * j: 10 * (j + 1)])) for j in range(2)]
    assert lowest[0] == pytest.approx(1e-12, rel=1e-3, abs=0.0)  # measured 1.0000e-12
    assert lowest[1] >= 1e-12  # measured 1.494e-12


def test_the_projection_meets_the_optimality_conditions_in_the_metric_of_real_data():
    """50 periods of ur5 carrying 2 kg it does not know of: the metric of the data plus
    the prior (some directions only the prior holds). The barrier's final weight must be
    negligible there too (a larger one biases the answer along the weak directions)."""
    # mutants: the barrier's first weight times n (not over n), times 101, its scale cubed
    # or floored at 1 (not at 1e-12: the answer then depends on the parameters' units)
    from pathtrack.robot import with_payload
    from pathtrack.sim import Plant

    robot = load_robot("ur5")
    truth = with_payload(robot, 2.0, [0.02, 0.0, 0.03])
    periods = _excite(Plant(truth), np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0]),
                      np.random.default_rng(0), duration=0.05)
    settings = CorrectionSettings(friction=False)
    estimator = ModelEstimator(robot, settings)
    model, data = robot.model, robot.model.createData()
    weight = 1.0 / np.maximum(np.abs(robot.tau_min), np.abs(robot.tau_max))
    rows = np.concatenate([
        pin.computeJointTorqueRegressor(model, data, 0.5 * (q0 + q1), 0.5 * (v0 + v1),
                                        (v1 - v0) / 1e-3) * weight[:, None]
        for q0, v0, _, q1, v1 in periods])
    torques = np.concatenate([tau * weight for _, _, tau, _, _ in periods])
    prior = estimator._prior_information(robot) * settings.noise**2
    info = rows.T @ rows + prior
    target = np.linalg.solve(info, rows.T @ torques + prior @ estimator.nominal)
    assert not estimator._physical(target)
    got = _closest_consistent(target, info, estimator.nominal, estimator._active)
    # measured 1.2e-8 (the mutants: 1.0e-7 to 4e-5)
    assert _optimality_residual(got, target, info) <= 5e-8
    # the same problem with every parameter in units 100 times larger: the same answer
    s = 1e-2
    scaled = _closest_consistent(s * target, info / s**2, s * estimator.nominal,
                                 estimator._active)
    # measured 1.5e-15 of the largest parameter (a weight floored at 1: 3.8e-8)
    np.testing.assert_allclose(scaled / s, got, rtol=0, atol=1e-12 * np.abs(got).max())


def test_a_start_a_hair_inside_the_set_is_thickened_first():
    """A heavy body (pseudo-inertia of trace 100) starting 1e-10 of its trace inside the
    set counts as on its boundary (below 1e-9 of the trace): it is thickened by 1e-3 of its
    trace before the barrier schedule, which then reaches the minimiser (started from the
    hair-thin point instead, it ended 130 times farther from optimal)."""
    # mutants: the interior test against 1e-9 / trace, a thickening by 1.001 of the trace
    target, info, start = _projection_problem(4, 1, interior_start=False)
    P = _pseudo_inertia(start)
    factor = 100.0 / np.trace(P)
    P = factor * P
    P += (1e-10 * np.trace(P) - np.linalg.eigvalsh(P)[0]) * np.eye(4)
    got = _closest_consistent(factor * target, info, _params_of_pseudo(P), [0])
    # measured 3.0e-10 (the mutants: 1.3e-8 and 3.9e-8)
    assert _optimality_residual(got, factor * target, info) <= 3e-9
