"""Seeded per-link inertia errors: repeatable, bounded, physically consistent."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pathtrack.exceptions import ModelError
from pathtrack.robot import with_link_errors


def _bodies(robot):
    """(mass, lever, rotational inertia about the COM) of every body."""
    model = robot.model
    return [(model.inertias[j].mass, np.array(model.inertias[j].lever),
             np.array(model.inertias[j].inertia)) for j in range(1, model.njoints)]


def _sizes(robot):
    """The documented body size: the larger of the COM distance and the distance to the
    next joint (floored at a tenth of the largest size)."""
    model = robot.model
    sizes = [0.0] * model.njoints
    for j in range(1, model.njoints):  # a parent comes before its children
        sizes[j] = float(np.linalg.norm(model.inertias[j].lever))
        parent = model.parents[j]
        if parent > 0:
            sizes[parent] = max(sizes[parent],
                                float(np.linalg.norm(model.jointPlacements[j].translation)))
    floor = 0.1 * max(max(sizes), 1e-3)
    return [max(size, floor) for size in sizes[1:]]


def _pseudo_inertia(mass, lever, inertia):
    """``int [r r^T, r; r^T, 1] dm`` of a body from its mass, COM and COM inertia."""
    about_origin = inertia + mass * (lever.dot(lever) * np.eye(3) - np.outer(lever, lever))
    sigma = 0.5 * np.trace(about_origin) * np.eye(3) - about_origin
    out = np.empty((4, 4))
    out[:3, :3], out[:3, 3], out[3, :3], out[3, 3] = sigma, mass * lever, mass * lever, mass
    return out


@pytest.fixture(params=["planar2", "ur5"])
def robot(request, planar2, ur5):
    return {"planar2": planar2, "ur5": ur5}[request.param]


def test_the_same_seed_gives_the_same_arm_another_seed_another(robot):
    first = _bodies(with_link_errors(robot, np.random.default_rng(3)))
    again = _bodies(with_link_errors(robot, np.random.default_rng(3)))
    other = _bodies(with_link_errors(robot, np.random.default_rng(4)))
    for (m1, c1, i1), (m2, c2, i2), (m3, c3, _) in zip(first, again, other, strict=True):
        assert m1 == m2
        np.testing.assert_array_equal(c1, c2)
        np.testing.assert_array_equal(i1, i2)
        assert m1 != m3 and not np.array_equal(c1, c3)


def test_errors_stay_within_their_bounds_and_the_bodies_stay_physical(robot):
    nominal = _bodies(robot)
    sizes = _sizes(robot)
    moved = np.zeros(len(nominal))
    for seed in range(12):
        varied = _bodies(with_link_errors(robot, np.random.default_rng(seed), mass=0.2,
                                          com=0.25, inertia=0.4))
        for j, ((m0, c0, i0), (m, c, i)) in enumerate(zip(nominal, varied, strict=True)):
            if m0 == 0.0:  # a massless body stays as it is
                assert m == 0.0
                continue
            assert 0.8 * m0 - 1e-12 <= m <= 1.2 * m0 + 1e-12
            shift = np.abs(c - c0)
            assert np.all(shift <= 0.25 * sizes[j] + 1e-12)
            moved[j] = max(moved[j], float(np.max(shift)) / sizes[j])
            moments = np.linalg.eigvalsh(i)
            nominal_moments = np.linalg.eigvalsh(i0)
            assert np.all(moments >= -1e-12)
            assert np.all(moments <= 1.4 * nominal_moments.max() + 1e-12)
            assert np.all(moments <= moments.sum() - moments + 1e-12)  # triangle inequality
            assert np.linalg.eigvalsh(_pseudo_inertia(m, c, i))[0] >= -1e-12 * m
    # the COM moves by a good part of its bound on every massive body
    massive = np.array([m > 0 for m, _, _ in nominal])
    assert np.all(moved[massive] > 0.1)


def test_a_com_at_the_joint_origin_still_moves(planar2):
    """The size is at least the distance to the next joint, so a COM at the origin moves."""
    varied = with_link_errors(planar2, np.random.default_rng(0), mass=0.0, inertia=0.0)
    for (_, c0, _), (_, c, _) in zip(_bodies(planar2), _bodies(varied), strict=True):
        assert np.linalg.norm(c - c0) > 1e-3


def test_zero_bounds_leave_the_arm_and_the_input_is_not_modified(robot):
    before = _bodies(robot)
    same = with_link_errors(robot, np.random.default_rng(1), mass=0.0, com=0.0, inertia=0.0)
    for (m0, c0, i0), (m, c, i) in zip(before, _bodies(same), strict=True):
        assert m == pytest.approx(m0, rel=1e-15)
        np.testing.assert_allclose(c, c0, rtol=0, atol=1e-15)
        np.testing.assert_allclose(i, i0, rtol=1e-12, atol=1e-15)
    with_link_errors(robot, np.random.default_rng(1))
    for (m0, c0, i0), (m, c, i) in zip(before, _bodies(robot), strict=True):
        assert m == m0 and np.array_equal(c, c0) and np.array_equal(i, i0)
    assert same.tool_frame == robot.tool_frame
    np.testing.assert_array_equal(same.tau_max, robot.tau_max)


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"mass": -0.1}, "mass"), ({"mass": 1.0}, "mass"), ({"inertia": 1.0}, "inertia"),
    ({"inertia": math.nan}, "inertia"), ({"com": -1e-3}, "com"), ({"com": math.inf}, "com"),
])
def test_bad_bounds_are_model_errors_naming_the_bound(planar2, kwargs, name):
    with pytest.raises(ModelError, match=f"bound {name} must be in"):
        with_link_errors(planar2, np.random.default_rng(0), **kwargs)
