"""PathDynamics: the parts the mutation run found untested (issue 15).

The redundant state's fields, the s branch of the hint, the joint derivatives off the
path, the singularity error's ``s`` and text, the tool passed in, and null_basis's
two constructions on hand-checkable matrices.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import KinematicsError, ModelError, PolarCircle, ShapeError, load_robot
from pathtrack.dynamics import PathDynamics, solve_ik
from pathtrack.dynamics.path_dynamics import null_basis
from pathtrack.paths import CylindricalCircle, HeadingCoordinates
from tests._finite_diff import assert_close

CENTER, RADIUS = [0.4, 0.0], 0.1
FOUR_PI = 4.0 * math.pi
Q3 = np.array([-0.6, 1.2, -0.6])  # planar3, its tool 0.21 m from CENTER
V3 = np.array([0.3, -0.2, 0.5])


@pytest.fixture(scope="module")
def planar3_redundant(planar3):
    """planar3 on a circle: nv = 3 > m = 2, one null direction."""
    return PathDynamics(planar3.with_friction([0.3, 0.2, 0.1]), PolarCircle(CENTER, RADIUS))


@pytest.fixture(scope="module")
def planar3_heading_keys(planar3):
    """planar3 on two turns of a circle whose desired heading turns 0 -> 1 rad over them:
    a square system (m = 3) whose frame depends on s, not only on s mod 2 pi."""
    circle = PolarCircle(CENTER, RADIUS, s_range=(0.0, FOUR_PI))
    return PathDynamics(planar3, HeadingCoordinates(circle, ([0.0, FOUR_PI], [0.0, 1.0])))


def _p_along(dyn, q, v, s_hint):
    """p(t) at t = h, 0, -h for q(t) = q + v t (zero joint acceleration)."""
    h = 1e-4
    return h, [dyn.path_jacobian(dyn.robot.integrate(q, v * t), s_hint)[0] for t in (h, 0, -h)]


# ------------------------------------------------------------------ the state's fields
def test_b_is_the_bias_of_eq_6_with_friction(planar3_redundant):
    """b = rnea(q, v, 0) + Gamma v, for a square arm and a redundant one."""
    square = PathDynamics(load_robot("planar2", friction=[0.4, 0.2]), PolarCircle(CENTER, RADIUS))
    for dyn, q, v in ((square, np.array([-0.5, 1.2]), np.array([0.7, -0.4])),
                      (planar3_redundant, Q3, V3)):
        robot = dyn.robot
        state = dyn.state(q, v, None)
        expected = pin.rnea(robot.model, robot.model.createData(), q, v, np.zeros(robot.nv))
        assert_close(state.b, expected + robot.friction @ v, rtol=1e-12, atol=1e-12, what="b")
        assert np.abs(robot.friction @ v).max() > 0.05  # measured 0.28 and 0.09 N m


def test_redundant_state_p_pd_and_drift_match_finite_differences(planar3_redundant):
    """p = to_path(y(q)), pd = d/dt p and Jdot v = d2/dt2 p along q + v t."""
    dyn = planar3_redundant
    state = dyn.state(Q3, V3, None)
    y = dyn.robot.operational_point(Q3, dyn.space)
    assert_close(state.p, dyn.coords.to_path(y), rtol=0, atol=1e-14, what="p")
    h, (p_plus, p_0, p_minus) = _p_along(dyn, Q3, V3, state.s)
    assert_close(state.pd, (p_plus - p_minus) / (2 * h), rtol=0, atol=1e-8, what="pd")
    assert_close(state.Jdot_v, (p_plus - 2 * p_0 + p_minus) / h**2, rtol=0, atol=2e-5,
                 what="Jdot v")
    assert np.abs(state.Jdot_v).max() > 0.05  # measured 0.093: a drift that is not zero


def test_redundant_torque_box_is_the_limits_less_b_tilde(planar3_redundant):
    """T~ = [tau_min - b~, tau_max - b~]; b~ is the torque of zero path acceleration
    (and zero null-space acceleration), checked through Pinocchio's aba."""
    dyn = planar3_redundant
    robot = dyn.robot
    state = dyn.state(Q3, V3, None)
    assert_close(state.tau_lower, robot.tau_min - state.b_tilde, rtol=0, atol=1e-14,
                 what="tau_lower")
    assert_close(state.tau_upper, robot.tau_max - state.b_tilde, rtol=0, atol=1e-14,
                 what="tau_upper")
    a = robot.forward_dynamics(Q3, V3, state.b_tilde)
    assert_close(state.J @ a + state.Jdot_v, np.zeros(2), rtol=0, atol=1e-10, what="pdd")
    assert_close(state.null_basis.T @ state.M @ a, np.zeros(1), rtol=0, atol=1e-10,
                 what="null-space acceleration")
    assert np.abs(state.b_tilde).max() > 0.05  # measured 0.095 N m: the box is shifted


def test_redundant_torque_without_w_has_no_null_space_part(planar3_redundant):
    """torque(xdd, sdd) of a redundant arm is the one of w = 0: M~ pdd + b~."""
    dyn = planar3_redundant
    state = dyn.state(Q3, V3, None)
    xdd, sdd = np.array([0.3]), -1.2
    tau = state.torque(xdd, sdd)
    assert_close(tau, state.torque(xdd, sdd, np.zeros(1)), rtol=0, atol=1e-14, what="w = 0")
    assert_close(tau, state.M_tilde @ np.array([0.3, -1.2]) + state.b_tilde, rtol=0,
                 atol=1e-12, what="M~ pdd + b~")
    a = dyn.robot.forward_dynamics(Q3, V3, tau)
    assert_close(state.J @ a + state.Jdot_v, [0.3, -1.2], rtol=0, atol=1e-10, what="pdd")


def test_redundant_null_basis_is_the_largest_projector_column(planar3_redundant):
    """With one null direction Z is the column e_k - H J e_k of the largest diagonal of
    I - H J, scaled to Z^T M Z = 1 (so Z[k] > 0: not the SVD's sign, which is the
    opposite here)."""
    state = planar3_redundant.state(Q3, V3, None)
    k = int(np.argmax(1.0 - np.diag(state.H @ state.J)))
    z = np.eye(3)[:, k] - state.H @ state.J[:, k]
    assert_close(state.null_basis[:, 0], z / math.sqrt(z @ state.M @ z), rtol=0, atol=1e-12,
                 what="Z")
    assert state.null_basis[k, 0] > 0.5  # measured 11.8


# ------------------------------------------------------------------ the s branch
def test_state_keeps_s_on_the_branch_of_the_hint(planar2):
    """On two turns of a circle the same tool point is at s and s + 2 pi: the hint picks."""
    dyn = PathDynamics(planar2, PolarCircle(CENTER, RADIUS, s_range=(0.0, FOUR_PI)))
    q = solve_ik(dyn, 1.0, np.array([-0.5, 1.2]), damped=True)
    assert dyn.state(q, np.zeros(2), None).s == pytest.approx(1.0, abs=1e-9)
    second = dyn.state(q, np.zeros(2), 2 * math.pi + 0.9)
    assert second.s == pytest.approx(2 * math.pi + 1.0, abs=1e-9)


def test_joint_derivatives_off_the_path_map_the_tool_on_the_hints_branch(planar3_heading_keys):
    """Off the path, by default q' = hs of the frame at the tool's own p (to_path on the
    branch of s), as path_jacobian gives it: not of p = [x_desired, s] (on_path=True)."""
    dyn = planar3_heading_keys
    s = 2 * math.pi + 1.0
    q = solve_ik(dyn, s, Q3, damped=True, x=[0.11, 0.2])  # 1 cm and 0.2 rad off
    p, J = dyn.path_jacobian(q, s)
    assert p == pytest.approx([0.11, 0.2, s], abs=1e-9)
    dq, _ = dyn.joint_derivatives(q, s - 0.05)
    assert_close(dq, np.linalg.inv(J)[:, -1], rtol=1e-10, atol=1e-12, what="q' off the path")
    dq_on, _ = dyn.joint_derivatives(q, s - 0.05, on_path=True)
    assert np.abs(dq_on - dq).max() > 0.03  # measured 0.055: on_path is another frame


# ------------------------------------------------------------------ errors
def _check_singular(call, s):
    with pytest.raises(KinematicsError) as error:
        call()
    assert error.value.s == pytest.approx(s, abs=1e-12)
    message = str(error.value)
    assert f"singular at s = {s:.6g} (condition number " in message
    assert message.endswith("the arm is at a kinematic singularity (stretched out or folded) or "
                            "the path coordinates are singular there; move the path away "
                            "from it")


def test_singularity_error_carries_s_for_square_and_redundant_arms(planar3_heading_keys,
                                                                   planar3_redundant):
    """cond_max = 1 (below every condition number, >= sqrt(m)) makes every state singular:
    the error gives the s of the state, p[-1], in its text and as ``s``."""
    heading = PathDynamics(planar3_heading_keys.robot, planar3_heading_keys.coords,
                           cond_max=1.0)
    redundant = PathDynamics(planar3_redundant.robot, planar3_redundant.coords, cond_max=1.0)
    s_heading = planar3_heading_keys.state(Q3, V3, None).s
    s_redundant = planar3_redundant.state(Q3, V3, None).s
    _check_singular(lambda: heading.state(Q3, V3, None), s_heading)
    _check_singular(lambda: redundant.state(Q3, V3, None), s_redundant)
    _check_singular(lambda: heading.joint_derivatives(Q3, s_heading), s_heading)
    C = np.array([[0.0, 0.0, 1.0]])
    _check_singular(lambda: redundant.joint_derivatives(Q3, s_redundant, C), s_redundant)


def test_the_condition_limit_itself_is_accepted(planar2):
    """cond_max is the largest accepted value: a state exactly at it passes, the next
    float below it raises."""
    coords = PolarCircle(CENTER, RADIUS)
    q, v = np.array([-0.4, 1.2]), np.zeros(2)
    state = PathDynamics(planar2, coords).state(q, v, None)
    J, H = state.J.ravel(), state.H.ravel()
    cond = math.sqrt(float(J.dot(J)) * float(H.dot(H)))  # the Frobenius number, as computed
    at_it = PathDynamics(planar2, coords, cond_max=cond).state(q, v, None)
    np.testing.assert_array_equal(at_it.H, state.H)
    with pytest.raises(KinematicsError, match="singular"):
        PathDynamics(planar2, coords, cond_max=np.nextafter(cond, 0.0)).state(q, v, None)


def test_null_rows_of_the_wrong_shape_or_missing_are_named(planar3_redundant):
    dyn = planar3_redundant
    fix = r"; use the joint path's \(compute_joint_path\)$"
    with pytest.raises(ModelError, match=r"null_rows of shape \(1, 3\), got None" + fix):
        dyn.joint_derivatives(Q3, 0.0)
    with pytest.raises(ModelError, match=r"null_rows of shape \(1, 3\), got \(2, 3\)" + fix):
        dyn.joint_derivatives(Q3, 0.0, np.zeros((2, 3)))


def test_errors_name_the_coordinates_and_the_bad_state(planar2):
    with pytest.raises(ModelError, match=r"3 path coordinates of CylindricalCircle \(position\)"):
        PathDynamics(planar2, CylindricalCircle(center=[0.4, 0.0, 0.0], radius=0.1))
    dyn = PathDynamics(planar2, PolarCircle(CENTER, RADIUS))
    with pytest.raises(ShapeError, match=r"got q = \[-0\.4, nan\], v = \[0\.1, -0\.2\]$"):
        dyn.state(np.array([-0.4, np.nan]), np.array([0.1, -0.2]), None)


def test_a_tool_passed_in_saves_the_kinematics_pass(planar3_redundant, monkeypatch):
    """path_jacobian and joint_derivatives with ``tool=`` use it and call no kinematics."""
    dyn = PathDynamics(planar3_redundant.robot.copy(), planar3_redundant.coords)
    tool = dyn.robot.tool_point_and_jacobian(Q3, dyn.space)
    C = np.array([[0.0, 0.0, 1.0]])
    p, J = dyn.path_jacobian(Q3, None)
    dq, ddq = dyn.joint_derivatives(Q3, p[-1], C)

    def no_pass(*_args):
        raise AssertionError("a kinematics pass although the tool was given")

    monkeypatch.setattr(dyn.robot, "tool_point_and_jacobian", no_pass)
    p_tool, J_tool = dyn.path_jacobian(Q3, None, tool=tool)
    np.testing.assert_array_equal(J_tool, J)
    dq_tool, ddq_tool = dyn.joint_derivatives(Q3, p[-1], C, tool=tool)
    np.testing.assert_array_equal(dq_tool, dq)
    np.testing.assert_array_equal(ddq_tool, ddq)


# ------------------------------------------------------------------ null_basis
# J = [[1, 0, 0], [0, 1, 1]] has the null space (0, 1, -1).
J_HAND = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])


def test_null_basis_from_the_projector_column_by_hand():
    """M = diag(1, 2, 3): H = M^-1 J^T (J M^-1 J^T)^-1 = [[1, 0], [0, 0.6], [0, 0.4]], so
    diag(H J) = (1, 0.6, 0.4) (column 0 of I - H J is zero), k = 2 and
    z = (0, -0.6, 0.6), z^T M z = 1.8: Z = (0, -1, 1) / sqrt(5)."""
    M = np.diag([1.0, 2.0, 3.0])
    H = np.array([[1.0, 0.0], [0.0, 0.6], [0.0, 0.4]])
    assert_close(J_HAND @ H, np.eye(2), rtol=0, atol=1e-15, what="J H")
    Z = null_basis(J_HAND, M, H)
    assert_close(Z, np.array([[0.0], [-1.0], [1.0]]) / math.sqrt(5.0), rtol=0, atol=1e-15,
                 what="Z")


def test_null_basis_by_svd_with_one_direction_by_hand():
    """Without H: Z0 = +-(0, 1, -1) / sqrt(2); M = diag(0.1, 0.2, 0.3) gives the Gram
    value 0.25 (below 1), so Z = +-(0, sqrt 2, -sqrt 2)."""
    M = np.diag([0.1, 0.2, 0.3])
    Z = null_basis(J_HAND, M)
    assert Z.shape == (3, 1)
    assert_close(Z * np.sign(Z[1, 0]), np.array([[0.0], [math.sqrt(2)], [-math.sqrt(2)]]),
                 rtol=0, atol=1e-14, what="Z")
    assert_close(Z.T @ M @ Z, np.eye(1), rtol=0, atol=1e-14, what="Z^T M Z")


@pytest.mark.filterwarnings("error")  # a division by zero would be a warning
def test_a_zero_inertia_on_the_null_space_is_rejected_by_both_constructions():
    """z^T M z = 0 exactly (M = 0) is not positive: a ModelError with the fix, never Z / 0."""
    M = np.zeros((3, 3))
    H = np.array([[1.0, 0.0], [0.0, 0.5], [0.0, 0.5]])
    fix = r"\(check the URDF's masses and inertias\) or the state is not finite$"
    for kwargs in ({"H": H}, {}):
        with pytest.raises(ModelError, match=r"\(smallest value 0\): .*" + fix):
            null_basis(J_HAND, M, **kwargs)
