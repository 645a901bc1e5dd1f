"""The core against toppra 0.6.10 (TOPPRA, interpolation scheme, ParametrizeConstAccel).

Both solvers get the same grid and the same constraint arrays: for the
paper's circle, toppra's own ``JointTorqueConstraint`` on a ``SplineInterpolator``
of the IK path gives the arrays; for random joint splines, Pinocchio's rnea does.
toppra also needs a finite, non-binding bound on ``x`` (see ``_toppra_ref``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import toppra
import toppra.algorithm as algo
import toppra.constraint as tc
from hypothesis import given, settings
from hypothesis import strategies as st

from pathtrack.planning import PathInequalities, constraint_violation, solve_topp
from tests.unit.planning._problems import (
    acceleration_rows,
    circle_path,
    circle_problem,
    robot,
    spline_torque_problem,
)
from tests.unit.planning._toppra_ref import toppra_solve

X_CAP = 1e4  # non-binding here (max x is about 200 on the circle, 10 on the splines)


def _toppra_torque(name, scheme=tc.DiscretizationType.Interpolation):
    rob = robot(name)

    def inv_dyn(q, v, a):
        return pin.rnea(rob.model, rob.data, q, v, a)

    return tc.JointTorqueConstraint(
        inv_dyn,
        np.c_[rob.tau_min, rob.tau_max],
        np.zeros(rob.nv),
        discretization_scheme=scheme,
    )


def test_paper_circle_matches_toppra_end_to_end():
    """toppra on its own torque constraint vs our core on the same arrays, N = 1000."""
    N = 1000
    path = circle_path()
    s = np.linspace(0.0, 2.0 * np.pi, N + 1)
    vel = tc.JointVelocityConstraint(np.c_[-np.full(2, 100.0), np.full(2, 100.0)])
    vel.set_discretization_type(tc.DiscretizationType.Interpolation)
    inst = algo.TOPPRA(
        [_toppra_torque("planar2"), vel], path, gridpoints=s, parametrizer="ParametrizeConstAccel"
    )
    traj = inst.compute_trajectory(0.0, 0.0)
    _, sd_ref, _, K_ref = inst.compute_parameterization(0.0, 0.0, return_data=True)
    # the same a, b, c, collocated (our core applies the interpolation itself)
    colloc = _toppra_torque("planar2", tc.DiscretizationType.Collocation)
    a, b, c, *_ = colloc.compute_constraint_params(path, s)
    rob = robot("planar2")
    ineq = PathInequalities.from_affine(a, b, c, rob.tau_min, rob.tau_max, rob.joint_names)
    profile = solve_topp(s, ineq)
    assert traj.duration == pytest.approx(0.7588, abs=5e-4)  # STACK.md's number
    assert profile.duration == pytest.approx(traj.duration, rel=5e-3)  # the brief's bar
    assert profile.duration == pytest.approx(traj.duration, rel=1e-6)  # what we get
    np.testing.assert_allclose(profile.x, sd_ref**2, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(profile.x_ctrl, K_ref[:, 1], rtol=1e-9, atol=1e-9)
    assert constraint_violation(s, ineq, profile.x, profile.u) <= 1e-9


@pytest.mark.parametrize("N", [100, 1000])
def test_circle_same_arrays(N):
    s, ineq = circle_problem(N)
    profile = solve_topp(s, ineq, x_max=X_CAP)
    x_ref, K_ref, t_ref = toppra_solve(s, ineq, X_CAP)
    assert profile.duration == pytest.approx(t_ref, rel=1e-6)
    np.testing.assert_allclose(profile.x_ctrl, K_ref[:, 1], rtol=1e-9, atol=1e-9)


@settings(max_examples=6)
@given(seed=st.integers(0, 2**31 - 1), name=st.sampled_from(["planar3", "ur5", "panda"]))
def test_random_spline_torque_matches_toppra(seed, name):
    """Random 3-, 6- and 7-joint splines with gravity, toppra end to end on its own
    JointTorqueConstraint (rnea) + a non-binding JointVelocityConstraint; our core
    gets the same a, b, c and the same x bound. Same duration within 1e-6."""
    _, _, path = spline_torque_problem(seed, name, 10)
    rob = robot(name)
    s = np.linspace(0.0, 1.0, 1001)
    vel = tc.JointVelocityConstraint(np.c_[-np.full(rob.nv, 50.0), np.full(rob.nv, 50.0)])
    vel.set_discretization_type(tc.DiscretizationType.Interpolation)
    inst = algo.TOPPRA(
        [_toppra_torque(name), vel], path, gridpoints=s, parametrizer="ParametrizeConstAccel"
    )
    _, sd_ref, _, K_ref = inst.compute_parameterization(0.0, 0.0, return_data=True)
    assert sd_ref is not None
    t_ref = float(np.sum(2 * np.diff(s) / (sd_ref[:-1] + sd_ref[1:])))
    a, b, c, *_ = _toppra_torque(name, tc.DiscretizationType.Collocation).compute_constraint_params(
        path, s
    )
    x_max = vel.compute_constraint_params(path, s)[6][:, 1]
    ineq = PathInequalities.from_affine(a, b, c, rob.tau_min, rob.tau_max, rob.joint_names)
    profile = solve_topp(s, ineq, x_max=x_max)
    assert profile.duration == pytest.approx(t_ref, rel=5e-3)  # the brief's bar
    assert profile.duration == pytest.approx(t_ref, rel=1e-6)
    assert profile.duration <= t_ref * (1 + 1e-9)  # toppra shrinks x by ~1e-8 each step
    np.testing.assert_allclose(profile.x_ctrl, K_ref[:, 1], rtol=1e-7, atol=1e-9)
    assert constraint_violation(s, ineq, profile.x, profile.u, x_max=x_max) <= 1e-9


@settings(max_examples=6)
@given(seed=st.integers(0, 2**31 - 1), name=st.sampled_from(["planar3", "ur5"]))
def test_random_spline_same_arrays(seed, name):
    """The same on identical arrays (our Pinocchio rows fed to toppra)."""
    s, ineq, _ = spline_torque_problem(seed, name, 500)
    profile = solve_topp(s, ineq, x_max=X_CAP)
    x_ref, K_ref, t_ref = toppra_solve(s, ineq, X_CAP)
    assert x_ref is not None
    assert profile.duration == pytest.approx(t_ref, rel=1e-6)
    np.testing.assert_allclose(profile.x_ctrl, K_ref[:, 1], rtol=1e-7, atol=1e-9)


@settings(max_examples=6)
@given(seed=st.integers(0, 2**31 - 1), n_joints=st.integers(3, 6))
def test_random_spline_acceleration_and_velocity_rows(seed, n_joints):
    """Joint acceleration rows (coef_u = q' changes sign) plus velocity rows (coef_u = 0)."""
    rng = np.random.default_rng(seed)
    ss = np.linspace(0.0, 1.0, 6)
    path = toppra.SplineInterpolator(ss, rng.uniform(-1, 1, size=(6, n_joints)))
    s = np.linspace(0.0, 1.0, 1001)
    acc = acceleration_rows(path, s, rng.uniform(1.0, 5.0, n_joints))
    vel = PathInequalities.velocity_rows(path(s, 1), rng.uniform(0.5, 2.0, n_joints))
    ineq = acc.stack(vel)
    profile = solve_topp(s, ineq, x_max=X_CAP)
    _, _, t_ref = toppra_solve(s, ineq, X_CAP)
    # slow motions (x ~ 1e-2): toppra's 1e-8 shrink of every x costs it ~1e-5
    assert profile.duration == pytest.approx(t_ref, rel=1e-4)
    assert profile.duration <= t_ref * (1 + 1e-9)
