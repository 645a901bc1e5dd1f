"""The null-space posture task term by term: its gains' checks, the desired acceleration
against the joint path, the push off the position limits, the quintic table on a coarse
path (where the high-order terms count)."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.control.null_space import PostureGains, PostureTask, _QuinticTable
from pathtrack.dynamics import PathDynamics
from pathtrack.dynamics.joint_path import compute_joint_path
from pathtrack.paths import CylindricalCircle

PANDA_Q = np.array([0.0, -0.6, 0.0, -1.9, 0.3, 1.6, 0.8])


@pytest.fixture(scope="module")
def coarse(panda):
    """panda on a position circle, its joint path on 9 nodes only."""
    tool = panda.tool_placement(PANDA_Q)
    circle = CylindricalCircle(center=tool.translation - np.array([0.1, 0.0, 0.0]),
                               radius=0.1)
    dynamics = PathDynamics(panda, circle)
    return panda, compute_joint_path(dynamics, np.linspace(*circle.s_range, 9), PANDA_Q)


@pytest.mark.parametrize("field", ["kp", "kv", "limit_margin", "band"])
def test_posture_gains_must_be_numbers_not_below_zero(field):
    for value in (-1.0, float("nan"), float("inf"), True, "1"):
        with pytest.raises(ValueError, match=f"PostureGains.{field} must be a number >= 0"):
            PostureGains(**{field: value})
    with pytest.raises(ValueError, match="PostureGains.band must be > 0, got 0"):
        PostureGains(band=0.0)
    assert getattr(PostureGains(**{field: 0.5}), field) == 0.5


def test_the_table_is_the_quintic_hermite_inside_every_segment(coarse):
    """Against ``JointPath.evaluate`` at points inside each of the 8 segments (the first
    and the last included): on 9 nodes the quintic's high-order terms are large."""
    robot, path = coarse
    table = _QuinticTable(path)
    h = path.s[1] - path.s[0]
    for s in np.concatenate([path.s[:-1] + f * h for f in (0.13, 0.5, 0.91)]):
        for mine, reference in zip(table.evaluate(s), path.evaluate(s, robot), strict=True):
            np.testing.assert_allclose(mine, reference, rtol=0,
                                       atol=1e-10 * (1 + np.abs(reference).max()))
    # beyond the ends: clamped to them
    for s, end in ((path.s[0] - 1.0, path.s[0]), (path.s[-1] + 1.0, path.s[-1])):
        for mine, reference in zip(table.evaluate(s), path.evaluate(end, robot), strict=True):
            np.testing.assert_allclose(mine, reference, rtol=0, atol=1e-10)


def test_the_posture_acceleration_is_the_pd_about_the_joint_path(coarse):
    """``q_n'' sd^2 + q_n' sdd + Kp (q_n - q) + Kv (q_n' sd - v)``, and ``|q_n - q|``."""
    robot, path = coarse
    gains = PostureGains(kp=900.0, kv=70.0, limit_margin=0.0)
    task = PostureTask(robot, path, gains)
    rng = np.random.default_rng(2)
    s, sd, sdd = 1.234, 3.1, -7.5
    q_n, dq_n, ddq_n = path.evaluate(s, robot)
    q = q_n + rng.normal(scale=0.01, size=robot.nv)
    v = rng.normal(scale=0.3, size=robot.nv)
    acc, error = task.acceleration(q, v, s, sd, sdd)
    expected = ddq_n * sd**2 + dq_n * sdd + 900.0 * (q_n - q) + 70.0 * (dq_n * sd - v)
    np.testing.assert_allclose(acc, expected, rtol=1e-9, atol=1e-9)
    assert error == pytest.approx(np.linalg.norm(q_n - q), rel=1e-12)
    a, slope, error2 = task.affine_acceleration(q, v, s, sd)
    np.testing.assert_allclose(a + slope * sdd, expected, rtol=1e-9, atol=1e-9)
    assert error2 == error


def test_a_joint_within_the_margin_of_a_limit_is_pushed_off_it(coarse):
    """Joints 1 and 4 (indices 0, 3) 0.02 and 0.01 rad inside their lower limits, joint 6
    0.02 rad inside its upper one, margin 0.05: ``Kp (0.03)`` and ``Kp (0.04)`` up,
    ``Kp (0.03)`` down, nothing elsewhere."""
    robot, path = coarse
    lower = np.asarray(robot.model.lowerPositionLimit)
    upper = np.asarray(robot.model.upperPositionLimit)
    s, sd = 2.0, 1.5
    q = path.evaluate(s, robot)[0].copy()
    q[0] = lower[0] + 0.02
    q[3] = lower[3] + 0.01
    q[5] = upper[5] - 0.02
    v = np.zeros(robot.nv)
    free = PostureTask(robot, path, PostureGains(limit_margin=0.0))
    kept = PostureTask(robot, path, PostureGains(limit_margin=0.05))
    push = kept.acceleration(q, v, s, sd, 0.0)[0] - free.acceleration(q, v, s, sd, 0.0)[0]
    expected = np.zeros(robot.nv)
    expected[0], expected[3], expected[5] = 1e4 * 0.03, 1e4 * 0.04, -1e4 * 0.03
    np.testing.assert_allclose(push, expected, rtol=1e-9, atol=1e-6)
