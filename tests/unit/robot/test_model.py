"""RobotModel: tool Jacobians and drifts against finite differences, M and b against rnea."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pathtrack.robot import OperationalSpace, difference, load_robot
from tests._finite_diff import assert_close, numerical_jacobian

CASES = [
    ("planar2", OperationalSpace.PLANAR),
    ("planar3", OperationalSpace.PLANAR_HEADING),
    ("ur5", OperationalSpace.POSITION),
    ("ur5", OperationalSpace.POSE),
    ("panda", OperationalSpace.POSE),
    ("panda", OperationalSpace.POSITION),
]
_ROBOTS: dict[str, object] = {}


def _robot(name):
    if name not in _ROBOTS:
        _ROBOTS[name] = load_robot(name)
    return _ROBOTS[name]


seeds = st.integers(min_value=0, max_value=2**32 - 1)


@pytest.mark.parametrize(("name", "space"), CASES)
@given(seed=seeds)
def test_tool_jacobian_matches_finite_differences(name, space, seed):
    robot = _robot(name)
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng)
    v = rng.normal(size=robot.nv)
    kin = robot.tool_kinematics(q, v, space)
    numeric = numerical_jacobian(
        lambda qq: robot.operational_point(qq, space),
        q,
        eps=1e-6,
        integrate=robot.integrate,
        difference=lambda a, b: difference(space, a, b),
        tangent_dim=robot.nv,
    )
    assert_close(kin.jacobian, numeric, rtol=1e-6, atol=1e-8, what=f"{name} J2 ({space.value})")
    assert_close(
        robot.tool_jacobian(q, space), kin.jacobian, rtol=0, atol=1e-14, what="tool_jacobian"
    )


@pytest.mark.parametrize(("name", "space"), CASES)
@given(seed=seeds)
def test_tool_drift_matches_finite_differences(name, space, seed):
    robot = _robot(name)
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng)
    v = rng.normal(size=robot.nv)
    eps = 1e-6
    J_plus = robot.tool_jacobian(robot.integrate(q, eps * v), space)
    J_minus = robot.tool_jacobian(robot.integrate(q, -eps * v), space)
    numeric = (J_plus - J_minus) @ v / (2 * eps)
    kin = robot.tool_kinematics(q, v, space)
    assert_close(kin.drift, numeric, rtol=1e-5, atol=1e-7, what=f"{name} J2dot v ({space.value})")
    assert_close(robot.tool_drift(q, v, space), kin.drift, rtol=0, atol=1e-13, what="tool_drift")
    fused = robot.tool_dynamics(q, v, space)  # one computeAllTerms pass
    assert_close(fused.y, kin.y, rtol=0, atol=1e-14, what="tool_dynamics y")
    assert_close(fused.jacobian, kin.jacobian, rtol=0, atol=1e-13, what="tool_dynamics J2")
    assert_close(fused.drift, kin.drift, rtol=0, atol=1e-12, what="tool_dynamics drift")


@pytest.mark.parametrize("name", ["planar2", "planar3", "ur5", "panda"])
@given(seed=seeds)
def test_mass_matrix_and_bias_match_independent_rnea(name, seed):
    """M by columns of rnea and b = rnea(q, v, 0) + Gamma v, on a model parsed afresh."""
    robot = _robot(name)
    gamma = np.diag(np.linspace(0.1, 0.5, robot.nv))
    with_friction = robot.with_friction(gamma)
    reference = pin.buildModelFromUrdf(str(robot.urdf_path))
    if robot.locked_joints:
        ids = [reference.getJointId(j) for j in robot.locked_joints]
        reference = pin.buildReducedModel(reference, ids, pin.neutral(reference))
    data = reference.createData()
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng)
    v = rng.normal(size=robot.nv)
    g = pin.rnea(reference, data, q, np.zeros(robot.nv), np.zeros(robot.nv))
    M_ref = np.column_stack(
        [pin.rnea(reference, data, q, np.zeros(robot.nv), e) - g for e in np.eye(robot.nv)]
    )
    b_ref = pin.rnea(reference, data, q, v, np.zeros(robot.nv)) + gamma @ v
    assert_close(with_friction.mass_matrix(q), M_ref, rtol=1e-10, atol=1e-12, what="M")
    assert_close(with_friction.bias(q, v), b_ref, rtol=1e-10, atol=1e-12, what="b")
    assert_close(with_friction.gravity(q), g, rtol=1e-10, atol=1e-12, what="g")
    fused = with_friction.tool_dynamics(q, v, OperationalSpace.POSITION if robot.nv > 3
                                        else OperationalSpace.PLANAR)
    assert_close(fused.M, M_ref, rtol=1e-10, atol=1e-12, what="tool_dynamics M (both triangles)")
    assert_close(fused.b, b_ref, rtol=1e-10, atol=1e-12, what="tool_dynamics b")
    kept = fused.M.copy()
    with_friction.tool_dynamics(robot.random_configuration(rng), v, OperationalSpace.PLANAR)
    assert np.array_equal(fused.M, kept), "tool_dynamics M must not alias pin.Data"
    a = rng.normal(size=robot.nv)
    tau = with_friction.inverse_dynamics(q, v, a)
    assert_close(tau, M_ref @ a + b_ref, rtol=1e-9, atol=1e-10, what="inverse dynamics")
    assert_close(with_friction.forward_dynamics(q, v, tau), a, rtol=1e-7, atol=1e-8, what="aba")


def test_planar2_matches_the_closed_form_two_link_arm(planar2):
    """The shipped URDF has the numbers its comment states (thin rods, 0.3 m links)."""
    m1, m2, L1, L2 = 1.0, 0.5, 0.3, 0.3
    I1, I2 = m1 * L1**2 / 12, m2 * L2**2 / 12
    q = np.array([0.4, -1.1])
    c2 = np.cos(q[1])
    M11 = I1 + I2 + m1 * (L1 / 2) ** 2 + m2 * (L1**2 + (L2 / 2) ** 2 + L1 * L2 * c2)
    M12 = I2 + m2 * ((L2 / 2) ** 2 + L1 * L2 / 2 * c2)
    M22 = I2 + m2 * (L2 / 2) ** 2
    assert_close(planar2.mass_matrix(q), [[M11, M12], [M12, M22]], rtol=1e-12, atol=0, what="M")
    y = planar2.operational_point(q, OperationalSpace.PLANAR)
    expected = [L1 * np.cos(q[0]) + L2 * np.cos(q.sum()), L1 * np.sin(q[0]) + L2 * np.sin(q.sum())]
    assert_close(y, expected, rtol=0, atol=1e-15, what="tool position")
    np.testing.assert_array_equal(planar2.tau_max, [2.0, 1.0])
    assert np.all(planar2.gravity(q) == 0.0)  # horizontal arm


def test_planar3_heading_is_the_sum_of_joint_angles(planar3):
    q = np.array([0.3, 0.9, 1.5])
    y = planar3.operational_point(q, OperationalSpace.PLANAR_HEADING)
    assert y[2] == pytest.approx(np.sum(q) - 2 * np.pi * 0, abs=1e-12)
    np.testing.assert_array_equal(planar3.tau_max, [3.0, 1.5, 0.5])


@pytest.mark.parametrize("name", ["ur3", "ur5", "ur10", "panda", "kinova", "xarm7", "z1", "so101"])
def test_example_robot_data_arms_load_with_their_limits(name):
    robot = load_robot(name)
    assert robot.nv == {"panda": 7, "xarm7": 7, "so101": 5}.get(name, 6)
    assert np.all(robot.tau_max > 0) and np.all(robot.tau_min == -robot.tau_max)
    y = robot.operational_point(robot.neutral(), OperationalSpace.POSITION)
    assert np.all(np.isfinite(y)) and np.linalg.norm(y) > 0.05


def test_torque_limits_override_by_joint_name_and_array(ur5):
    robot = load_robot("ur5", torque_limits={"elbow_joint": 20.0, "wrist_3_joint": (-3.0, 5.0)})
    assert robot.tau_max[2] == 20.0 and robot.tau_min[2] == -20.0
    assert (robot.tau_min[5], robot.tau_max[5]) == (-3.0, 5.0)
    assert robot.tau_max[0] == ur5.tau_max[0]
    scaled = robot.with_limits(scale=0.5)
    np.testing.assert_allclose(scaled.tau_max, 0.5 * robot.tau_max)
    np.testing.assert_array_equal(robot.tau_max[2], 20.0)  # the original is untouched


def test_locking_joints_removes_them():
    panda_all = load_robot("panda", locked_joints={}, keep_default_locks=False)
    assert panda_all.nv == 9
    panda_locked = load_robot("panda", locked_joints=["panda_joint7", "panda_finger_joint1",
                                                      "panda_finger_joint2"])
    assert panda_locked.nv == 6
    assert "panda_joint7" not in panda_locked.joint_names


def test_locked_joints_add_to_the_default_locks():
    fingers = ["panda_finger_joint1", "panda_finger_joint2"]
    default = load_robot("panda")
    assert default.nv == 7 and not set(fingers) & set(default.joint_names)
    assert load_robot("panda", locked_joints={}).nv == 7
    panda = load_robot("panda", locked_joints=["panda_joint3"])
    assert panda.nv == 6
    assert panda.joint_names == [f"panda_joint{k}" for k in (1, 2, 4, 5, 6, 7)]
    assert panda.locked_joints == {**dict.fromkeys(fingers, 0.0), "panda_joint3": 0.0}


def test_a_value_for_a_default_locked_joint_overrides_its_default():
    panda = load_robot("panda", locked_joints={"panda_finger_joint1": 0.02, "panda_joint3": 0.5})
    assert panda.nv == 6
    assert panda.locked_joints == {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.0,
                                   "panda_joint3": 0.5}


def test_without_the_default_locks_exactly_the_given_joints_are_locked():
    panda = load_robot("panda", locked_joints=["panda_joint3"], keep_default_locks=False)
    assert panda.nv == 8
    assert "panda_finger_joint1" in panda.joint_names
    assert "panda_joint3" not in panda.joint_names
    assert panda.locked_joints == {"panda_joint3": 0.0}
