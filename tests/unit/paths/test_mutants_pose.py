"""Pose coordinates: the cases mutation testing found untested (issue 15)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pathtrack import PathDefinitionError, PathDomainError, ShapeError
from pathtrack.paths import ConstantOrientation, KeyOrientations, PoseCoordinates, StraightLine
from tests._finite_diff import assert_close

R0 = pin.exp3(np.array([0.4, -0.7, 0.2]))
R1 = R0 @ pin.exp3(np.array([0.3, -1.2, 0.5]))


def _pose() -> PoseCoordinates:
    line = StraightLine([0.4, -0.2, 0.3], [0.5, 0.3, 0.6], normal=[0.0, 0.0, 1.0])
    return PoseCoordinates(line, KeyOrientations([0.0, 0.5], [R0, R1]))


def test_drift_at_the_middle_of_a_key_segment():
    # At tau = 1/2 the smoothstep's second derivative is exactly 0 (w_d' = 0, w_d != 0):
    # the transport term sd w_d x (R J_r ed) must still be there.
    pose = _pose()
    p = np.array([0.01, -0.02, 0.3, -0.2, 0.1, 0.25])  # s = 0.25: tau = 0.25 * 2 = 0.5
    pd = np.array([0.2, -0.1, 0.7, 0.4, -0.5, 1.3])
    eps = 1e-6
    fd = (pose.jacobian(p + eps * pd) - pose.jacobian(p - eps * pd)) @ pd / (2 * eps)
    assert_close(pose.drift(p, pd), fd, rtol=1e-5, atol=1e-7, what="pose drift at tau = 1/2")


def test_cached_terms_are_never_those_of_another_p():
    # e's that share two of their three components, at the same s, one after the other.
    pose = _pose()
    s = 0.3
    for e in ([0.3, -0.2, 0.1], [-0.2, -0.2, 0.1], [0.3, -0.2, 0.1], [0.3, 0.1, 0.1]):
        p = np.array([0.01, 0.0, *e, s])
        fresh = _pose()
        np.testing.assert_array_equal(pose.jacobian(p), fresh.jacobian(p))
    y = pose.to_operational(np.array([0.01, 0.0, 0.3, -0.2, 0.1, s]))
    for k in range(2):
        p_back = pose.to_path(y, s_hint=s)  # caches the terms at e = (0.3, -0.2, 0.1)
        a, b, c = p_back[2:5]  # to round-off
        e = [b, b, c] if k == 0 else [a, c, c]
        p = np.array([0.01, 0.0, *e, p_back[5]])
        np.testing.assert_array_equal(pose.jacobian(p), _pose().jacobian(p))


def test_desired_rotation_follows_the_keys():
    pose = _pose()
    keys = pose.orientation.rotations  # R0, R1 snapped to rotations (to round-off)
    np.testing.assert_allclose(keys, [R0, R1], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(pose.desired_rotation(-0.05), keys[0])  # before the first key
    np.testing.assert_array_equal(pose.desired_rotation(0.5), keys[1])
    step = pin.log3(R0.T @ R1)
    np.testing.assert_allclose(pose.desired_rotation(0.25), keys[0] @ pin.exp3(0.5 * step),
                               rtol=0, atol=1e-15)  # sigma(1/2) = 1/2


def test_errors_name_what_is_wrong_and_carry_s():
    with pytest.raises(ShapeError, match=r"^orientation rotation must have shape \(3, 3\)"):
        ConstantOrientation(np.eye(4))
    with pytest.raises(PathDefinitionError, match=r"^orientation keys: s_keys must be strictly"):
        KeyOrientations([0.0, 0.0], [R0, R1])
    flip = R1 @ pin.exp3(np.array([np.pi, 0.0, 0.0]))
    with pytest.raises(PathDefinitionError, match=r"^orientation keys 1 and 2 differ by 180 deg"):
        KeyOrientations([0.0, 1.0, 2.0], [R0, R1, flip])
    pose = _pose()
    with pytest.raises(ShapeError, match=r"^path coordinates p must have shape \(6,\)"):
        pose.to_operational(np.zeros(5))
    with pytest.raises(PathDomainError, match="orientation error of 180 deg") as info:
        pose.to_operational(np.array([0.0, 0.0, np.pi, 0.0, 0.0, 0.2]))
    assert info.value.s == 0.2
    y = np.concatenate([pose.path_point(0.1)[:3], np.zeros(4)])
    with pytest.raises(ShapeError, match=r"non-zero, got \[0\.0, 0\.0, 0\.0, 0\.0\]$"):
        pose.to_path(y)
