"""Plant: the parts the mutation run found untested (issue 15).

The constructor's checks and messages, the names in the input errors, the saturation
threshold itself, the friction stiffness against its closed form, stable_substeps
without configurations, and the read-only accessors.
"""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
from numpy.testing import assert_array_equal

from pathtrack.exceptions import ShapeError
from pathtrack.robot import load_robot
from pathtrack.sim import (
    DEFAULT_SUBSTEPS,
    PAPER_FRICTION_PLANAR2,
    Disturbances,
    JointFriction,
    Plant,
    TorqueNoise,
)
from pathtrack.sim.plant import SATURATION_RTOL

Q, V, TAU = np.array([0.3, 1.2]), np.array([2.0, -3.0]), np.array([0.5, -0.2])
_ROBOTS: dict[str, object] = {}


def _planar2(**kwargs):
    key = repr(sorted(kwargs.items()))
    if key not in _ROBOTS:
        _ROBOTS[key] = load_robot("planar2", **kwargs)
    return _ROBOTS[key]


# ------------------------------------------------------------------ construction
@pytest.mark.parametrize("substeps", [True, 2.0, np.float64(3.0)])
def test_substeps_must_be_an_integer_not_a_bool_or_a_float(substeps):
    with pytest.raises(ValueError, match=rf"^substeps must be a positive integer, got "
                                         rf"{re.escape(repr(substeps))}$"):
        Plant(_planar2(), substeps=substeps)
    assert Plant(_planar2(), substeps=np.int64(2)).substeps == 2


def test_constructor_errors_name_the_problem():
    with pytest.raises(TypeError, match=r"^disturbances must be a Disturbances, got "
                                        r"<class 'dict'>$"):
        Plant(_planar2(), {})
    with pytest.raises(ShapeError, match=r"^friction is given for 3 joints but robot 'planar2' "
                                         r"has nv = 2$"):
        Plant(_planar2(), Disturbances(friction=JointFriction([0.1] * 3, [0.1] * 3)))
    with pytest.raises(ShapeError, match=r"^noise is given for 6 joints but robot 'planar2' "
                                         r"has nv = 2$"):
        Plant(_planar2(), Disturbances(noise=TorqueNoise([0.1] * 6)))


@pytest.mark.parametrize(("method", "args", "bad", "name"), [
    ("acceleration", (Q, V, TAU), 0, "configuration q"),
    ("acceleration", (Q, V, TAU), 1, "joint velocity v"),
    ("acceleration", (Q, V, TAU), 2, "actuator torque"),
    ("advance", (Q, V, TAU, 1e-3), 0, "configuration q"),
    ("advance", (Q, V, TAU, 1e-3), 1, "joint velocity v"),
    ("advance", (Q, V, TAU, 1e-3), 2, "actuator torque"),
    ("actuate", (TAU, TAU), 0, "commanded torque"),
    ("actuate", (TAU, TAU), 1, "torque noise"),
    ("friction_torque", (V,), 0, "joint velocity v"),
    ("mechanical_energy", (Q, V), 0, "configuration q"),
    ("mechanical_energy", (Q, V), 1, "joint velocity v"),
    ("friction_stiffness", (Q,), 0, "configuration q"),
])
def test_input_errors_name_the_vector(method, args, bad, name):
    plant = Plant(_planar2(), Disturbances(friction=PAPER_FRICTION_PLANAR2))
    args = list(args)
    args[bad] = np.array([1.0, 2.0, 3.0])
    with pytest.raises(ShapeError, match=rf"^{name} must have shape \(2,\), got shape \(3,\)$"):
        getattr(plant, method)(*args)


# ------------------------------------------------------------------ saturation
def test_a_torque_exactly_at_the_saturation_threshold_is_flagged():
    """Within SATURATION_RTOL of a limit, the threshold included; just inside, not."""
    plant = Plant(_planar2())  # limits +-2 and +-1 N m
    hi, lo = 2.0 * (1.0 - SATURATION_RTOL), -1.0 * (1.0 - SATURATION_RTOL)
    applied, saturated = plant.actuate([hi, lo])
    assert_array_equal(applied, [hi, lo])
    assert_array_equal(saturated, [True, True])
    inside = [np.nextafter(hi, 0.0), np.nextafter(lo, 0.0)]
    assert_array_equal(plant.actuate(inside)[1], [False, False])


# ------------------------------------------------------------------ friction stiffness
def test_friction_stiffness_is_the_largest_eigenvalue_of_m_inverse_d():
    """D = Gamma + diag(coulomb / smoothing + viscous) at v = 0 (both parts)."""
    gamma = np.array([[0.3, 0.1], [0.05, 0.2]])
    robot = _planar2(friction=gamma)
    friction = JointFriction([0.2, 0.1], [0.4, 0.25], smoothing=0.02)
    D = gamma + np.diag([0.2 / 0.02 + 0.4, 0.1 / 0.02 + 0.25])
    M = robot.mass_matrix(Q)
    expected = max(np.linalg.eigvals(np.linalg.inv(M) @ D).real)
    plant = Plant(robot, Disturbances(friction=friction))
    assert plant.friction_stiffness(Q) == pytest.approx(expected, rel=1e-12)
    assert Plant(_planar2()).friction_stiffness(Q) == 0.0  # no friction: no stiffness


def test_no_configuration_gives_the_default_substeps_at_any_period():
    plant = Plant(_planar2(), Disturbances(friction=PAPER_FRICTION_PLANAR2))
    for dt in (1e-3, 10.0):
        assert plant.stable_substeps(np.zeros((0, 2)), dt) == DEFAULT_SUBSTEPS


# ------------------------------------------------------------------ accessors
def test_accessors_and_repr():
    robot = _planar2()
    noise = TorqueNoise([0.1, 0.05])
    plant = Plant(robot, Disturbances(noise=noise), substeps=3)
    assert plant.robot is robot and plant.disturbances.noise is noise
    assert (plant.nq, plant.nv, plant.substeps) == (2, 2, 3)
    assert plant.dof_names == ["joint1", "joint2"]
    assert_array_equal(plant.tau_min, [-2.0, -1.0])
    assert_array_equal(plant.tau_max, [2.0, 1.0])
    assert repr(plant) == ("Plant('planar2', substeps=3, disturbances=torque noise(std=[0.1, "
                           "0.05] N m))")
    draw = plant.draw_noise(np.random.default_rng(5))
    assert_array_equal(draw, np.array([0.1, 0.05]) * np.random.default_rng(5).standard_normal(2))
    assert Plant(robot).draw_noise(np.random.default_rng(5)) is None


def test_mechanical_energy_is_kinetic_plus_potential():
    """planar2 is horizontal: E = v^T M v / 2; ur5 adds m g z_com of its moving bodies."""
    robot = _planar2()
    energy = Plant(robot).mechanical_energy(Q, V)
    assert energy == pytest.approx(0.5 * V @ robot.mass_matrix(Q) @ V, rel=1e-12)
    assert energy > 0.1  # measured 0.14 J
    ur5 = load_robot("ur5")
    q = np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0])
    data = ur5.model.createData()
    com = pin.centerOfMass(ur5.model, data, q)
    mass = sum(inertia.mass for inertia in ur5.model.inertias[1:])  # not the fixed base
    potential = -mass * float(ur5.model.gravity.linear @ com)  # m g z_com
    v = np.full(6, 0.5)
    kinetic = 0.5 * v @ ur5.mass_matrix(q) @ v
    assert Plant(ur5).mechanical_energy(q, v) == pytest.approx(kinetic + potential, rel=1e-12)
    assert abs(potential) > 10.0  # measured 49 J: the potential term is in the test
