"""The proposed controller's edges, pinned exactly: the integral band and the boundary
tolerance are closed (a value on the bound counts as within), a one-point interval that
keeps the posture's w is not empty, an empty interval of w takes its midpoint, and a
redundant arm's steps use what the path state has (its null basis for the zonotope, the
posture's w0 as it is when it fits, without a QP)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pathtrack.control.path_tracking as path_tracking
from pathtrack.control.base import ControlStatus, PlantState
from pathtrack.control.gains import TrackingGains
from pathtrack.control.path_tracking import PathTrackingController
from pathtrack.control.projection import interval_from_torques
from pathtrack.dynamics import PathDynamics
from tests._experiments import planned
from tests.unit.control.test_mutants_path_tracking import _refreshing, _wide
from tests.unit.control.test_mutants_path_tracking_2 import OFF, _redundant_state

DT = 1e-3


# ------------------------------------------------------------ the integral band
def test_an_error_exactly_on_the_integral_band_is_integrated(paper_coarse):
    """``max|e| <= integral_band`` is closed: with the band set to the arm's own error,
    one period adds ``e dt`` to the integral; a hair below the error, nothing."""
    dynamics, plan = paper_coarse
    robot = dynamics.robot
    k = 120
    q = robot.integrate(plan.joint_path.q[k], np.array([1e-4, -1e-4]))
    state = PlantState(0.0, q, plan.joint_path.dq[k] * 0.5 * math.sqrt(plan.profile.x[k]))
    integrals = []
    for shrink in (False, True):
        controller = PathTrackingController(
            dynamics, plan.profile, TrackingGains(ki=100.0), dt=DT, correction=OFF
        )
        controller.reset(state)
        ps = dynamics.state(state.q, state.v, controller._s_hint)
        error = [
            x_d - x
            for x_d, x in zip(dynamics.coords.x_desired.tolist(), ps.p.tolist(), strict=False)
        ]
        band = max(map(abs, error))
        assert band > 1e-6  # a real error, not a zero one
        controller.integral_band = math.nextafter(band, 0.0) if shrink else band
        out = controller.compute(state)
        assert out.status in (ControlStatus.OK, ControlStatus.SATURATED)
        integrals.append(controller._integral)
    assert integrals[0] == [e * DT for e in error]
    assert integrals[1] == [0.0]


# ------------------------------------------------------------ the boundary refresh
def test_a_zero_boundary_tolerance_skips_only_rows_that_did_not_move(paper_coarse):
    """``change <= boundary_tolerance`` is closed: at tolerance 0 an estimate solved again
    to the same values (rows changed by exactly 0) is not recomputed; any move is."""
    controller, plan, calls = _refreshing(paper_coarse, [0.0, 0.0])
    controller.correction = dataclasses.replace(controller.correction, boundary_tolerance=0.0)
    estimator = controller._estimator
    s = plan.profile.s[100]
    controller._refresh_boundary(s)
    assert controller.boundary_recomputes == 1
    estimator.updates += 1  # solved again, the same estimate
    controller._refresh_boundary(s)
    assert calls == [100, 100]  # the rows were looked at
    assert controller.boundary_recomputes == 1
    estimator.updates += 1
    estimator.estimate[: estimator.n_inertial] *= 1.0 + 1e-9
    controller._refresh_boundary(s)
    assert controller.boundary_recomputes == 2


# ------------------------------------------------------------ a redundant arm
def test_a_one_point_interval_keeps_the_postures_w():
    """An interval ``[lo, lo]`` that keeps the posture's w is not empty: sdd is moved to
    its point by the posture's share (no posture-first QP, which needs the path state)."""
    controller, _ = _redundant_state("panda", 2, 1e-4, 0.5)
    band = controller._posture.gains.band

    def share(sdd, error):
        return controller._share_with_posture(
            (1.5, 1.5), None, None, None, None, None, sdd, None, None, error
        )

    assert share(3.0, band) == 1.5
    assert share(0.0, 0.5 * band) == pytest.approx(0.75, rel=1e-12)


def test_an_empty_interval_of_w_takes_its_midpoint():
    """One null direction, an sdd no w fits (the interval of w empty by a wide margin):
    w is the midpoint of the crossed bounds, which shares the excess evenly between the
    two rows that bound it (not the one bound w0 is beyond)."""
    controller, state = _redundant_state("panda", 2, 1e-4, 0.5)
    ps = controller._model.state(state.q, state.v, controller._s_hint)
    MZ = ps.M @ ps.null_basis
    mus = MZ[:, 0].tolist()
    acc, dq_n, _ = controller._posture.affine_acceleration(state.q, state.v, ps.s, ps.sd)
    xdd = np.zeros(ps.M_x.shape[1])
    lower, upper = ps.tau_lower, ps.tau_upper
    g, sigmas = ps.M_x.dot(xdd).tolist(), ps.m_s.tolist()
    alpha, beta = float(MZ[:, 0].dot(acc)), float(MZ[:, 0].dot(dq_n))
    keeping = interval_from_torques(
        [g_i + m * alpha for g_i, m in zip(g, mus, strict=True)],
        [s_i + m * beta for s_i, m in zip(sigmas, mus, strict=True)],
        lower.tolist(),
        upper.tolist(),
    )
    assert keeping[0] <= keeping[1]  # so the sdd given is kept (null error 0: share 1)
    sdd = keeping[1] + 5e3
    sdd_out, torque, _ = controller._one_null_direction(
        ps, MZ, xdd, sdd, acc, dq_n, lower, upper, 0.0
    )
    assert sdd_out == pytest.approx(sdd, rel=1e-12)
    task = [g_i + s_i * sdd_out for g_i, s_i in zip(g, sigmas, strict=True)]
    lo, hi = interval_from_torques(task, mus, lower.tolist(), upper.tolist())
    assert lo - hi > 1.0  # empty by far more than round-off
    j = int(np.argmax(np.abs(mus)))
    w = (torque[j] - task[j]) / mus[j]
    assert w == pytest.approx(0.5 * (lo + hi), abs=1e-9 * (lo - hi))


def test_a_posture_w0_that_fits_the_box_is_taken_without_a_qp():
    """Several null directions (ur5 on a position circle) within torque limits no command
    reaches: the posture's ``w0`` fits, so no QP is solved, for xdd or for w."""
    _, dynamics, plan = planned("ur5_position", 100)
    wide = PathDynamics(_wide(dynamics.robot), dynamics.coords)
    controller = PathTrackingController(
        wide, plan.profile, joint_path=plan.joint_path, dt=DT, correction=OFF
    )
    k = 25
    state = PlantState(
        0.0, plan.joint_path.q[k], plan.joint_path.dq[k] * 0.5 * math.sqrt(plan.profile.x[k])
    )
    controller.reset(state)
    calls = []
    project = controller.projector.project
    controller.projector.project = lambda goal, rows: calls.append(goal) or project(goal, rows)
    out = controller.compute(state)
    assert out.status is ControlStatus.OK
    assert calls == []
    assert out.diagnostics["null_error"] >= 0.0


def _null_bases(monkeypatch):
    """Record the null basis that each zonotope_rows call of the controller is given."""
    bases = []
    zonotope_rows = path_tracking.zonotope_rows

    def spy(J_Minv, lower, upper, null=None):
        bases.append(null)
        return zonotope_rows(J_Minv, lower, upper, null)

    monkeypatch.setattr(path_tracking, "zonotope_rows", spy)
    return bases


@pytest.mark.parametrize(
    ("name", "k", "scale", "status"),
    [
        ("ur5_position", 26, 1e-4, ControlStatus.SATURATED),  # the rows of the interval
        ("panda", 10, 3e-2, ControlStatus.PROJECTED),  # one direction: the projection's rows
    ],
)
def test_the_zonotope_is_built_on_the_path_states_null_basis(monkeypatch, name, k, scale, status):
    """The zonotope's rows get ``M Z`` of the path state (``Z`` its null basis), not a
    basis of their own by an SVD each step."""
    controller, state = _redundant_state(name, k, scale, 0.5)
    bases = _null_bases(monkeypatch)
    out = controller.compute(state)
    assert out.status is status
    ps = controller._model.state(state.q, state.v, None)
    assert len(bases) == 1 and bases[0] is not None
    np.testing.assert_allclose(bases[0], ps.M @ ps.null_basis, rtol=1e-12, atol=1e-12)
