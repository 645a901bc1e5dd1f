"""Default joint friction per robot name: every registry robot has a plausible one."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from pathtrack.exceptions import ModelError
from pathtrack.robot import load_robot, robot_names
from pathtrack.sim import DEFAULT_FRICTION, PAPER_FRICTION_PLANAR2, default_friction


def test_every_registry_robot_has_a_default_friction():
    assert sorted(DEFAULT_FRICTION) == robot_names()


def test_planar2_default_is_the_papers(planar2):
    friction = default_friction(planar2)
    assert_array_equal(friction.coulomb, PAPER_FRICTION_PLANAR2.coulomb)
    assert_array_equal(friction.viscous, PAPER_FRICTION_PLANAR2.viscous)
    assert friction.smoothing == PAPER_FRICTION_PLANAR2.smoothing


@pytest.mark.parametrize("name", sorted(set(DEFAULT_FRICTION) - {"planar2"}))
def test_default_friction_is_a_few_percent_of_the_limits(name):
    robot = load_robot(name)
    friction = default_friction(robot)
    assert friction.nv == robot.nv
    ratio = friction.coulomb / robot.tau_max
    assert np.all(ratio >= 0.015) and np.all(ratio <= 0.05), ratio
    # the viscous torque at 1 rad/s is of the order of the Coulomb level
    at_one = friction.viscous * 1.0
    assert np.all(at_one >= friction.coulomb / 3) and np.all(at_one <= 3 * friction.coulomb)


def test_no_default_for_an_unknown_robot_or_another_joint_count(planar2):
    other = planar2.copy()
    other.name = "my_arm"
    with pytest.raises(ModelError, match=r"no default friction for robot 'my_arm'.*"
                                         r"give the friction explicitly"):
        default_friction(other)
    unlocked = load_robot("panda", locked_joints={}, keep_default_locks=False)
    with pytest.raises(ModelError, match=r"'panda' has 7 joints .* nv = 9"):
        default_friction(unlocked)
