"""Redundant path dynamics (nv > m), the redundant joint path and the zonotope rows,
against finite differences, Pinocchio's forward dynamics and an LP."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pathtrack.control.projection import interval_from_torques, zonotope_rows
from pathtrack.dynamics import PathDynamics
from pathtrack.dynamics.joint_path import compute_joint_path
from pathtrack.exceptions import ModelError
from pathtrack.paths import CylindricalCircle, PoseCoordinates
from pathtrack.paths.pose import ConstantOrientation
from tests._finite_diff import assert_close

PANDA_Q = np.array([0.0, -0.6, 0.0, -1.9, 0.3, 1.6, 0.8])
UR5_Q = np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0])


def _circle(robot, q, rpy, pose):
    rotation = pin.utils.rpyToMatrix(*rpy)
    tool = robot.tool_placement(q)
    circle = CylindricalCircle(center=tool.translation - rotation[:, 0] * 0.1, radius=0.1,
                               rotation=rotation)
    coords = PoseCoordinates(circle, ConstantOrientation(tool.rotation)) if pose else circle
    return PathDynamics(robot, coords)


@pytest.fixture(scope="module")
def redundant_arms(panda, ur5):
    """panda on a tilted pose circle (nv - m = 1), ur5 on a position circle (3)."""
    return [(_circle(panda, PANDA_Q, (0.4, 0.3, 0.0), True), PANDA_Q),
            (_circle(ur5, UR5_Q, (0.5, 0.3, 0.0), False), UR5_Q)]


@pytest.fixture(scope="module")
def joint_paths(redundant_arms):
    return [compute_joint_path(dyn, np.linspace(*dyn.coords.s_range, 801), q)
            for dyn, q in redundant_arms]


def test_redundant_inverse_is_dynamically_consistent(redundant_arms):
    rng = np.random.default_rng(3)
    for dyn, q in redundant_arms:
        v = rng.normal(0.0, 0.5, dyn.robot.nv)
        ps = dyn.state(q, v, 0.0)
        m, nv = ps.J.shape
        assert dyn.redundancy == ps.redundancy == nv - m > 0
        assert_close(ps.J @ ps.H, np.eye(m), rtol=0, atol=1e-11, what="J H = I")
        N = np.eye(nv) - ps.H @ ps.J
        # M-weighted: the null-space motion is M-orthogonal to the range of H
        assert_close(ps.H.T @ ps.M @ N, np.zeros((m, nv)), rtol=0, atol=1e-10,
                     what="H^T M N = 0")
        assert_close(ps.H, np.linalg.solve(ps.M, ps.J.T) @ np.linalg.inv(
            ps.J @ np.linalg.solve(ps.M, ps.J.T)), rtol=1e-9, atol=1e-12, what="H")
        Z = ps.null_basis
        assert Z.shape == (nv, nv - m)
        assert_close(ps.J @ Z, np.zeros((m, nv - m)), rtol=0, atol=1e-12, what="J Z = 0")
        assert_close(Z.T @ ps.M @ Z, np.eye(nv - m), rtol=0, atol=1e-12, what="Z^T M Z = I")


def test_redundant_torque_gives_the_path_acceleration_asked_for(redundant_arms):
    """tau = M~ pdd + b~ + M Z w, through Pinocchio's ABA and a second finite difference
    of p(q(t)) with q(t) = q + v t + a t^2 / 2: pdd comes out, and the null-space part of
    the joint acceleration is Z w."""
    rng = np.random.default_rng(4)
    for dyn, q in redundant_arms:
        robot = dyn.robot
        v = rng.normal(0.0, 0.5, robot.nv)
        ps = dyn.state(q, v, 0.0)
        m, r = ps.J.shape[0], ps.redundancy
        pdd, w = rng.normal(0.0, 1.0, m), rng.normal(0.0, 1.0, r)
        tau = ps.torque(pdd[:-1], pdd[-1], w)
        a = pin.aba(robot.model, robot.data, q, v, tau)
        h = 1e-4

        p_at = [dyn.path_jacobian(robot.integrate(q, v * t + 0.5 * a * t * t), 0.0)[0]
                for t in (h, 0.0, -h)]
        fd = (p_at[0] - 2 * p_at[1] + p_at[2]) / (h * h)
        assert_close(fd, pdd, rtol=0, atol=2e-5, what="pdd from tau")
        N = np.eye(robot.nv) - ps.H @ ps.J
        assert_close(N @ a, ps.null_basis @ w, rtol=0, atol=1e-9, what="null acceleration")
        assert_close(ps.J_Minv @ (tau - ps.b_tilde), pdd, rtol=0, atol=1e-9,
                     what="pdd = J M^-1 (tau - b~)")


def test_redundant_joint_path_derivatives_and_no_self_motion(joint_paths, redundant_arms):
    for path, (dyn, _) in zip(joint_paths, redundant_arms, strict=True):
        h = float(path.s[1] - path.s[0])
        fd1 = (path.q[2:] - path.q[:-2]) / (2 * h)
        fd2 = (path.q[2:] - 2 * path.q[1:-1] + path.q[:-2]) / (h * h)
        scale1, scale2 = np.abs(path.dq).max(), np.abs(path.ddq).max()
        assert_close(fd1, path.dq[1:-1], rtol=0, atol=1e-4 * scale1, what="q'")
        assert_close(fd2, path.ddq[1:-1], rtol=0, atol=1e-4 * scale2, what="q''")
        C = path.null_rows
        assert C.shape == (dyn.redundancy, dyn.robot.nv)
        assert np.abs(path.dq @ C.T).max() < 1e-12  # C q' = 0: no self-motion
        assert np.abs((path.q - path.q[0]) @ C.T).max() < 1e-10
        assert np.abs(path.q[-1] - path.q[0]).max() < 1e-9  # a closed path closes
        for i in (0, 333, 800):  # every node is on the path
            # a solved node to 1e-10; an interpolated one within the interpolation's 1e-9
            # rad in q (IKSettings.interpolation_q_tolerance; measured 1.4e-10)
            p = dyn.path_jacobian(path.q[i], float(path.s[i]))[0]
            assert_close(p, np.append(dyn.coords.x_desired, path.s[i]), rtol=0,
                         atol=1e-10 if path.solved[i] else 1e-9, what="node on the path")


def test_first_node_is_the_configuration_on_the_path_closest_to_the_seed(
        joint_paths, redundant_arms):
    """Its null-space coordinates are stationary: moving along the null space off the
    first node (and back onto the path) does not bring it closer to the seed."""
    for path, (dyn, q_seed) in zip(joint_paths, redundant_arms, strict=True):
        q0 = path.q[0]
        J2 = dyn.robot.tool_point_and_jacobian(q0, dyn.coords.space)[1]
        Z0 = np.linalg.svd(J2)[2][J2.shape[0]:].T
        gradient = Z0.T @ dyn.robot.difference(q_seed, q0)  # d/dz |q - q_seed|^2 / 2
        assert np.abs(gradient).max() < 1e-8


def test_joint_derivatives_of_a_redundant_arm_need_the_null_rows(redundant_arms):
    dyn, q = redundant_arms[0]
    with pytest.raises(ModelError, match=r"redundant .* null_rows"):
        dyn.joint_derivatives(q, 0.0)


def test_zonotope_rows_describe_the_image_of_the_box_exactly():
    """The support function of the rows' polytope (an LP) equals the zonotope's."""
    from scipy.optimize import linprog

    rng = np.random.default_rng(1)
    for nv, m in [(7, 6), (6, 3), (3, 2), (4, 4)]:
        A = rng.standard_normal((m, nv))
        lower, upper = -rng.uniform(0.5, 2, nv), rng.uniform(0.5, 2, nv)
        G, lo, hi = zonotope_rows(A, lower, upper)
        assert G.shape[0] == len(list(__import__("itertools").combinations(range(nv), m - 1)))
        centre, radius = A @ (0.5 * (lower + upper)), 0.5 * (upper - lower)
        for _ in range(10):
            d = rng.standard_normal(m)
            exact = d @ centre + np.abs(d @ A) @ radius
            lp = linprog(-d, A_ub=np.vstack([G, -G]), b_ub=np.concatenate([hi, -lo]),
                         bounds=[(None, None)] * m)
            assert abs(-lp.fun - exact) <= 1e-9 * abs(exact)


def test_square_zonotope_rows_are_the_joint_rows(planar2):
    """With nv == m the facets are the joints' rows of eq (19), rescaled."""
    from pathtrack.paths import PolarCircle

    dyn = PathDynamics(planar2, PolarCircle(center=(0.4, 0.0), radius=0.1))
    q = np.array([-0.3, 1.4])
    ps = dyn.state(q, np.array([0.5, -0.2]), None)
    G, lo, hi = zonotope_rows(np.linalg.solve(ps.M, ps.J.T).T, ps.tau_lower, ps.tau_upper)
    for k in range(2):
        row = ps.M_tilde[k] / np.linalg.norm(ps.M_tilde[k])
        match = [j for j in range(2) if abs(abs(G[j] @ row) - 1) < 1e-12]
        assert len(match) == 1


def test_the_null_space_in_the_budget_enlarges_the_reachable_set(redundant_arms,
                                                                 joint_paths):
    """The sdd interval at xdd = 0 with the null space in the budget contains the one with
    the null-space torque held fixed (w = 0, and w of the joint path) at every state
    tried, and is strictly larger at some."""
    strictly = 0
    for (dyn, _), path in zip(redundant_arms, joint_paths, strict=True):
        robot = dyn.robot
        for i in range(0, path.num_nodes, 40):
            q, dq = path.q[i], path.dq[i]
            ps = dyn.state(q, dq * 2.0, float(path.s[i]))
            G, lo, hi = zonotope_rows(ps.J_Minv, ps.tau_lower, ps.tau_upper)
            full = interval_from_torques([0.0] * len(lo), G[:, -1].tolist(), lo.tolist(),
                                         hi.tolist())
            MZ = ps.M @ ps.null_basis
            # held fixed: no null-space acceleration, or the joint path's at sdd = 0
            w_path = MZ.T @ (path.ddq[i] * 4.0)
            for w in (np.zeros(ps.redundancy), w_path):
                fixed = interval_from_torques((MZ @ w).tolist(), ps.m_s.tolist(),
                                              ps.tau_lower.tolist(), ps.tau_upper.tolist())
                if fixed[0] <= fixed[1]:
                    assert full[0] <= fixed[0] + 1e-9 and full[1] >= fixed[1] - 1e-9
                    if full[1] - full[0] > (fixed[1] - fixed[0]) * (1 + 1e-6):
                        strictly += 1
        assert robot.nv > dyn.coords.dim
    assert strictly > 0


def test_the_posture_tasks_table_is_the_joint_paths_quintic_hermite(joint_paths,
                                                                   redundant_arms):
    """``q_n(s)`` of the posture task (a monomial table) against ``JointPath.evaluate``."""
    from pathtrack.control.null_space import _QuinticTable

    path, robot = joint_paths[0], redundant_arms[0][0].robot
    table = _QuinticTable(path)
    for s in np.linspace(path.s[0], path.s[-1], 257):
        for mine, reference in zip(table.evaluate(s), path.evaluate(s, robot), strict=True):
            assert_close(mine, reference, rtol=0, atol=1e-9 * (1 + np.abs(reference).max()),
                         what=f"q_n at s = {s}")


def test_an_indefinite_inertia_on_the_null_space_is_a_clear_error():
    from pathtrack.dynamics.path_dynamics import null_basis

    J = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    M = np.diag([1.0, 1.0, -1e-4])  # not an inertia: negative along the null space
    H = np.linalg.pinv(J)
    for kwargs in ({"H": H}, {}):
        with pytest.raises(ModelError, match=r"not positive definite on the null space"):
            null_basis(J, M, **kwargs)
    M2 = np.diag([1.0, 1.0, 1.0, -1e-4])
    with pytest.raises(ModelError, match=r"not positive definite"):
        null_basis(np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]), M2)


def test_a_pseudo_inertia_a_hair_outside_is_written_as_the_nearest_semidefinite_one():
    from pathtrack.control.estimation import _BASIS, _semidefinite

    def pseudo(p):
        return p.dot(_BASIS.reshape(10, 16)).reshape(4, 4)

    # a 1 kg thin rod along x (no inertia about x), its Ixx pushed below zero
    good = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.1])
    assert np.array_equal(_semidefinite(good), good)  # consistent: untouched
    bad = good.copy()
    bad[4] = -2e-4  # Ixx
    assert np.linalg.eigvalsh(pseudo(bad))[0] < 0
    fixed = _semidefinite(bad)
    assert np.linalg.eigvalsh(pseudo(fixed))[0] >= -1e-12
    assert np.abs(fixed - bad).max() < 5e-4  # the nearest: a small change


def test_interval_with_one_null_direction_is_the_zonotope_rows_interval(redundant_arms,
                                                                      joint_paths):
    """The float elimination of w (the controller's common step) against the facets."""
    from pathtrack.control.projection import interval_with_null

    dyn, path = redundant_arms[0][0], joint_paths[0]
    rng = np.random.default_rng(7)
    empty = 0
    for i in range(0, path.num_nodes, 50):
        ps = dyn.state(path.q[i], path.dq[i] * 3.0, float(path.s[i]))
        MZ = ps.M @ ps.null_basis
        G, lo, hi = zonotope_rows(ps.J_Minv, ps.tau_lower, ps.tau_upper, MZ)
        for scale in (0.0, 30.0, 3000.0):
            xdd = rng.normal(0.0, 1.0, ps.J.shape[0] - 1) * scale
            rows = interval_from_torques((G[:, :-1] @ xdd).tolist(), G[:, -1].tolist(),
                                         lo.tolist(), hi.tolist())
            mine = interval_with_null((ps.M_x @ xdd).tolist(), ps.m_s.tolist(),
                                      MZ[:, 0].tolist(), ps.tau_lower.tolist(),
                                      ps.tau_upper.tolist())
            if rows[0] > rows[1]:
                empty += 1
                assert mine[0] > mine[1] - 1e-9 * max(1.0, abs(mine[0]))
            else:
                assert mine == pytest.approx(rows, rel=1e-9, abs=1e-9)
    assert empty > 0  # the large commands are out of reach


def test_the_largest_joint_speed_factor_inside_a_segment(joint_paths, redundant_arms):
    """``max_speed_factor`` against a dense evaluation of the quintic slope: never below
    it by more than round-off, and above both segment ends where the slope bulges."""
    path, robot = joint_paths[0], redundant_arms[0][0].robot
    factor = path.max_speed_factor(robot)
    assert factor.shape == (path.num_nodes - 1, robot.nv)
    for i in range(0, path.num_nodes - 1, 37):
        s = np.linspace(path.s[i], path.s[i + 1], 41)
        dense = np.max([np.abs(path.evaluate(si, robot)[1]) for si in s], axis=0)
        assert np.all(dense <= factor[i] * (1 + 1e-7))
        assert np.all(factor[i] <= dense * (1 + 1e-7))
    ends = np.maximum(np.abs(path.dq[:-1]), np.abs(path.dq[1:]))
    assert np.any(factor > ends * (1 + 1e-9))  # somewhere the slope bulges
