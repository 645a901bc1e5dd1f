"""Online model correction, the cases the closed-form and regression tests leave open:
ties and lengths of the friction step, and one body a hair outside the consistent set."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pathtrack.control.estimation import (
    _BASIS,
    ModelEstimator,
    _semidefinite,
)
from pathtrack.robot import load_robot


@pytest.fixture(scope="module")
def planar2_estimator():
    estimator = ModelEstimator(load_robot("planar2"))
    phi = estimator.nominal.copy()
    phi[-4:] = [0.2, 0.1, 0.4, 0.3]  # Coulomb, then viscous
    estimator._write(phi)
    return estimator


def _pseudo(p):
    return p.dot(_BASIS.reshape(10, 16)).reshape(4, 4)


def test_at_exactly_the_creep_speed_the_measured_velocity_decides(planar2_estimator):
    """Only a joint *slower* than the creep speed takes the forward direction: at that
    speed, moving against the path, its friction opposes its own motion."""
    estimator = planar2_estimator
    eps = estimator.settings.coulomb_smoothing
    got = estimator.friction_torque([-0.02, 0.04], [1.0, -2.0], 0.02)
    np.testing.assert_allclose(got, [0.2 * math.tanh(-0.02 / eps) - 0.4 * 0.02,
                                     0.1 * math.tanh(0.04 / eps) + 0.3 * 0.04], rtol=1e-14)


def test_the_friction_step_refuses_lists_of_another_length(planar2_estimator):
    """One list per joint: a short one is a caller's bug, not a shorter answer."""
    estimator = planar2_estimator
    zeros = [0.0, 0.0]
    with pytest.raises(ValueError, match="shorter|longer"):
        estimator.with_friction([0.1], [1.0, 1.0], 0.02, zeros, zeros, zeros)
    with pytest.raises(ValueError, match="shorter|longer"):
        estimator.with_friction([0.1, 0.2], [1.0, 1.0], 0.02, zeros, zeros, [0.0])


def test_one_negative_eigenvalue_is_raised_to_zero_and_nothing_else_moves():
    """A body whose pseudo-inertia has exactly one eigenvalue below zero is written as the
    nearest semi-definite one: that eigenvalue clipped to 0, the others kept."""
    rng = np.random.default_rng(7)
    V, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    values = np.array([-3e-4, 0.02, 0.05, 1.2])
    P = (V * values) @ V.T
    S = P[:3, :3]
    inertia = np.trace(S) * np.eye(3) - S
    p = np.array([P[3, 3], P[0, 3], P[1, 3], P[2, 3], inertia[0, 0], inertia[0, 1],
                  inertia[1, 1], inertia[0, 2], inertia[1, 2], inertia[2, 2]])
    np.testing.assert_allclose(_pseudo(p), P, atol=1e-15)
    fixed = _semidefinite(p)
    expected = (V * np.maximum(values, 0.0)) @ V.T
    np.testing.assert_allclose(_pseudo(fixed), expected, rtol=0, atol=1e-14)


def _unbounded_planar_arm():
    """Two unbounded revolute joints about z (``nq = 4``, ``nv = 2``: cos/sin pairs)."""
    import pinocchio as pin

    from pathtrack.robot import RobotModel

    model = pin.Model()
    parent = 0
    for j in range(2):
        placement = pin.SE3(np.eye(3), np.array([0.3 * j, 0.0, 0.0]))
        joint = model.addJoint(parent, pin.JointModelRUBZ(), placement, f"j{j}")
        model.appendBodyToJoint(joint, pin.Inertia(1.5 - 0.5 * j, np.array([0.15, 0.02, 0.0]),
                                                   np.diag([0.01, 0.02, 0.03])),
                                pin.SE3.Identity())
        model.addJointFrame(joint)
        parent = joint
    model.addFrame(pin.Frame("tool", parent, model.getFrameId("j1"),
                             pin.SE3(np.eye(3), np.array([0.3, 0.0, 0.0])),
                             pin.FrameType.OP_FRAME))
    return RobotModel.from_pinocchio(model, tool_frame="tool", torque_limits=[10.0, 10.0])


def test_a_period_of_continuous_joints_is_taken_at_its_geodesic_midpoint():
    """With cos/sin configurations the midpoint of a period is ``pin.interpolate``'s (on
    the circle), not the chord's: periods built exactly about known midpoints from the
    URDF's own dynamics leave the estimate at the URDF (the chord moved it by 0.24)."""
    import pinocchio as pin

    from pathtrack.control.estimation import CorrectionSettings

    robot = _unbounded_planar_arm()
    model, data = robot.model, robot.model.createData()
    assert (robot.nq, robot.nv) == (4, 2)
    estimator = ModelEstimator(robot, CorrectionSettings(friction=False))
    rng = np.random.default_rng(0)
    dt = 0.1  # half a period turns a joint by up to 0.3 rad: the chord is 1 % short
    for _ in range(40):
        q_mid = pin.integrate(model, pin.neutral(model), rng.uniform(-3.0, 3.0, 2))
        v_mid, a = rng.uniform(-6.0, 6.0, 2), rng.uniform(-20.0, 20.0, 2)
        tau = pin.rnea(model, data, q_mid, v_mid, a)
        estimator.observe(pin.integrate(model, q_mid, -0.5 * dt * v_mid),
                          v_mid - 0.5 * dt * a, tau,
                          pin.integrate(model, q_mid, 0.5 * dt * v_mid),
                          v_mid + 0.5 * dt * a, dt)
    estimator.update()
    # measured 5e-14 and 2e-9 (the chord: 0.24 and 2.6e-3)
    assert np.abs(estimator.estimate - estimator.nominal).max() <= 1e-9
    assert estimator.residual_std() <= 1e-7
