"""Third pass over the survivors of control/estimation.py, _lookup.py and base.py: the flat
arm's midpoint, an update whose normal equations cannot be solved, the projection in an
ill-conditioned metric, the lookup's check of the boundary lengths and the output's fast
path for the diagnostics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pathtrack.control._lookup import ProfileLookup
from pathtrack.control.base import ControlOutput, ControlStatus
from pathtrack.control.estimation import (
    CorrectionSettings,
    ModelEstimator,
    _closest_consistent,
    _pseudo_inertia,
)
from pathtrack.planning.profile import PathProfile
from pathtrack.robot import load_robot
from tests.unit.control.test_mutants_estimation_2 import (
    _ill_conditioned_problem,
    _optimality_residual,
)


# ------------------------------------------------------------------ estimation
def test_a_flat_arms_period_is_taken_at_the_arithmetic_midpoint():
    """planar2 (nq == nv) takes ``0.5 (q0 + q1)`` as the period's configuration, to the
    bit: the rows folded into ``R`` and ``z`` are the regressor there. The pair crosses
    zero, where ``pin.interpolate``'s ``q0 + 0.5 (q1 - q0)`` rounds differently (by
    1.4e-17 and 5.6e-17 rad)."""
    # mutants: `_flat = None` in __init__, `if self._flat and False` in _fold (both always
    # call pin.interpolate)
    robot = load_robot("planar2")
    estimator = ModelEstimator(robot, CorrectionSettings(friction=False))
    q0, q1 = np.array([-0.1, 0.1]), np.array([0.3, 0.7])
    v0, v1 = np.array([0.4, -0.2]), np.array([0.9, 0.3])
    tau, dt = np.array([1.5, -0.5]), 1e-3
    q = 0.5 * (q0 + q1)
    assert not np.array_equal(q, pin.interpolate(robot.model, q0, q1, 0.5))
    estimator.observe(q0, v0, tau, q1, v1, dt)
    estimator._fold()
    model = robot.model
    weight = 1.0 / np.maximum(np.abs(robot.tau_min), np.abs(robot.tau_max))
    rows = pin.computeJointTorqueRegressor(
        model, model.createData(), q, 0.5 * (v0 + v1), (v1 - v0) / dt
    )
    A = rows * weight[:, None]
    assert np.array_equal(estimator._R, A.T.dot(A))
    assert np.array_equal(estimator._z, A.T.dot(tau * weight))


def test_an_update_whose_normal_equations_cannot_be_solved_reports_no_change(monkeypatch):
    """When ``np.linalg.solve`` raises (it does for planar2 with friction after a period
    with ``dt = 0`` or a NaN configuration: "Singular matrix"), ``update`` counts the solve,
    keeps the estimate and reports a change of 0."""
    # mutant: `return 1.0` on LinAlgError
    estimator = ModelEstimator(load_robot("planar2"))
    before = estimator.estimate.copy()

    def singular(*args, **kwargs):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(np.linalg, "solve", singular)
    assert estimator.update() == 0.0
    assert estimator.updates == 1
    assert np.array_equal(estimator.estimate, before)


def test_the_projection_in_another_metric_conditioned_1e12_meets_the_optimality_conditions():
    """The first trial step of the line search is 0.99 of the step to the boundary of the
    set. In this metric (eigenvalues 1e-12 to 1) the answer meets the optimality
    conditions to 1.4e-7; a first trial past the boundary, halved to 0.995 of it, leaves
    iterates hugging the boundary and ends at 4.5e-6."""
    # mutant: `1.99 * _feasible_step(...)`
    target, info, start = _ill_conditioned_problem(2, 1)
    got = _closest_consistent(target, info, start, [0])
    assert np.linalg.eigvalsh(_pseudo_inertia(got))[0] > 0.0
    assert _optimality_residual(got, target, info) <= 1e-6  # measured 1.38e-7


# ------------------------------------------------------------------ _lookup
def _profile():
    s = np.array([0.0, 1.0, 2.0])
    return PathProfile(
        s,
        np.array([0.0, 1.0, 0.0]),
        np.array([0.5, -0.5]),
        np.array([0.0, 1.0, 2.0]),
        np.array([1.0, 1.0, 1.0]),
        np.array([0.25, 5.0, 4.0]),
        {},
    )


def test_the_boundary_refuses_curves_of_different_lengths():
    """``boundary`` pairs the two curves node by node: after ``replace_boundary`` with an
    admissible curve one node short it raises instead of dropping the last node."""
    # mutants: `zip(..., strict=True)` -> `strict=None` / `strict=False` / dropped
    lookup = ProfileLookup(_profile())
    assert lookup.boundary(1) == [1.0, 1.0]
    lookup.replace_boundary(1, [0.5, 0.75], [2.0])
    with pytest.raises(ValueError, match="zip"):
        lookup.boundary(1)


# ------------------------------------------------------------------ base
def test_the_fast_path_copies_the_diagnostics_without_converting_them():
    """A ControlStatus and a float progress take the fast path: the diagnostics dict is
    copied as it is (a numpy float stays a numpy float, no per-entry ``float``); the slow
    path (an int status) converts every value to a Python float."""
    # mutants: the fast path's guard `type(None) is ControlStatus` / `type(None) is float`
    value = np.float64(0.25)
    fast = ControlOutput(np.zeros(2), ControlStatus.OK, 0.5, {"qp_time": value})
    assert type(fast.diagnostics["qp_time"]) is np.float64
    assert fast.diagnostics == {"qp_time": 0.25}
    slow = ControlOutput(np.zeros(2), 0, 0.5, {"qp_time": value})
    assert type(slow.diagnostics["qp_time"]) is float
    assert slow.diagnostics == {"qp_time": 0.25}
