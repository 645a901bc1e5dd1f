"""Eq (16) against forward dynamics and finite differences of p(t), at random states."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pathtrack import KinematicsError, ModelError, PolarCircle, ShapeError, load_robot
from pathtrack.dynamics import PathDynamics
from tests._finite_diff import assert_close
from tests.unit.dynamics.systems import SYSTEMS, build_system

seeds = st.integers(min_value=0, max_value=2**32 - 1)


@pytest.fixture(params=sorted(SYSTEMS), scope="module")
def system(request):
    return build_system(request.param)


@given(seed=seeds)
def test_commanded_path_accelerations_are_realised(system, seed):
    """tau = M~x xdd + m~s sdd + b~ makes the plant's p(t) accelerate by (xdd, sdd).

    The plant is Pinocchio's aba on the same model; p(t) comes from forward
    kinematics and the path coordinates alone, differentiated numerically.
    """
    dynamics, q_on_path, _ = system
    robot, coords = dynamics.robot, dynamics.coords
    rng = np.random.default_rng(seed)
    # A state near (not on) the path, moving.
    q = robot.integrate(q_on_path(rng.uniform(*coords.s_range)), rng.normal(scale=0.02,
                                                                           size=robot.nv))
    v = rng.normal(scale=0.5, size=robot.nv)
    state = dynamics.state(q, v, s_hint=None)
    xdd = rng.normal(size=coords.dim - 1)
    sdd = float(rng.normal())
    tau = state.torque(xdd, sdd)
    a = robot.forward_dynamics(q, v, tau)
    assert_close(robot.inverse_dynamics(q, v, a), tau, rtol=1e-9, atol=1e-9, what="rnea(aba)")

    def p_at(t):
        qt = robot.integrate(q, v * t + 0.5 * a * t * t)
        y = robot.operational_point(qt, coords.space)
        return coords.to_path(y, state.s)

    eps = 1e-4
    p_plus, p_0, p_minus = p_at(eps), p_at(0.0), p_at(-eps)
    assert_close(p_0, state.p, rtol=0, atol=1e-12, what="p")
    assert_close((p_plus - p_minus) / (2 * eps), state.pd, rtol=1e-6, atol=1e-7, what="pd")
    pdd_numeric = (p_plus - 2 * p_0 + p_minus) / eps**2
    assert_close(pdd_numeric, np.append(xdd, sdd), rtol=1e-4, atol=2e-5, what="pdd")


@given(seed=seeds)
def test_identity_against_rnea(system, seed):
    """M~x xdd + m~s sdd + b~ equals rnea(q, v, H (pdd - Jdot v)) + Gamma v."""
    dynamics, q_on_path, _ = system
    robot, coords = dynamics.robot, dynamics.coords
    rng = np.random.default_rng(seed)
    q = robot.integrate(q_on_path(rng.uniform(*coords.s_range)),
                        rng.normal(scale=0.02, size=robot.nv))
    v = rng.normal(scale=0.5, size=robot.nv)
    state = dynamics.state(q, v, s_hint=None)
    pdd = rng.normal(size=coords.dim)
    a = state.H @ (pdd - state.Jdot_v)
    expected = pin.rnea(robot.model, robot.data, q, v, a) + robot.friction @ v
    assert_close(state.torque(pdd[:-1], pdd[-1]), expected, rtol=1e-9, atol=1e-9, what="eq 16")
    assert_close(state.tau_upper - state.tau_lower, robot.tau_max - robot.tau_min, rtol=1e-12,
                 atol=1e-12, what="box width")
    assert_close(state.J @ state.H, np.eye(coords.dim), rtol=0, atol=1e-9, what="J H")


@pytest.mark.filterwarnings("ignore:invalid value encountered in inv:RuntimeWarning")
def test_singular_arm_raises_a_clear_error():
    robot = load_robot("planar2")
    dynamics = PathDynamics(robot, PolarCircle([0.3, 0.0], 0.3))
    with pytest.raises(KinematicsError, match=r"singular at s = .*kinematic singularity"):
        dynamics.state(np.array([0.0, 0.0]), np.zeros(2), s_hint=0.0)  # stretched out


def test_condition_limit_is_the_frobenius_condition_number():
    """cond_max bounds ||J||_F ||J^-1||_F; the error reports that number."""
    robot = load_robot("planar2")
    coords = PolarCircle([0.4, 0.0], 0.1)
    q = np.array([-0.4, 1.2])
    J = PathDynamics(robot, coords).state(q, np.zeros(2), s_hint=None).J
    cond = np.linalg.cond(J, "fro")
    at_the_bound = PathDynamics(robot, coords, cond_max=cond * (1 + 1e-9))
    np.testing.assert_array_equal(at_the_bound.state(q, np.zeros(2), None).J, J)
    with pytest.raises(KinematicsError, match=rf"condition number {cond:.3g} > "):
        PathDynamics(robot, coords, cond_max=cond * (1 - 1e-9)).state(q, np.zeros(2), None)


@pytest.mark.parametrize("bad", ["q", "v"])
@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_non_finite_state_is_rejected_by_name(bad, value):
    robot = load_robot("planar2")
    dynamics = PathDynamics(robot, PolarCircle([0.4, 0.0], 0.1))
    q, v = np.array([-0.4, 1.2]), np.array([0.1, -0.2])
    (q if bad == "q" else v)[1] = value
    with pytest.raises(ShapeError, match=r"joint state must be finite, got q = .* v = "):
        dynamics.state(q, v, s_hint=0.0)


def test_an_arm_with_fewer_joints_than_path_coordinates_is_rejected_with_the_fix():
    from pathtrack.paths import CylindricalCircle

    robot = load_robot("planar2")
    with pytest.raises(ModelError, match=r"nv = 2 joints, fewer than the 3 path coordinates"
                                         r".* use a smaller operational space"):
        PathDynamics(robot, CylindricalCircle(center=[0.4, 0.0, 0.0], radius=0.1))


def test_a_redundant_arm_is_accepted_and_a_square_one_computes_no_null_space():
    planar3 = PathDynamics(load_robot("planar3"), PolarCircle([0.4, 0.0], 0.1))
    assert planar3.redundancy == 1
    planar2 = PathDynamics(load_robot("planar2"), PolarCircle([0.4, 0.0], 0.1))
    state = planar2.state(np.array([-0.4, 1.2]), np.array([0.1, -0.2]), 0.0)
    assert planar2.redundancy == state.redundancy == 0
    assert state.null_basis is None and state.J_Minv is None
