"""Robust minimum-time plans on the paper's circle: every model of the uncertainty set
stays within its torque limits, and models outside the set do not."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack import InfeasiblePathError, PolarCircle, UncertaintySet
from pathtrack.dynamics import PathDynamics, compute_joint_path
from pathtrack.experiment import load_experiment
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings, resample_torques
from pathtrack.robot import with_payload, with_scaled_masses

CIRCLE = PolarCircle(center=[0.4, 0.0], radius=0.1)
Q_START = [-0.5, 1.2]
MASS = UncertaintySet(mass_scale=(0.8, 1.3))
PAYLOAD = UncertaintySet(payload=(0.0, 0.3))
MIXED = UncertaintySet(payload=(0.0, 0.2), payload_offset=(0.02, 0.0, 0.0),
                       link_mass_scale=((0.8, 1.2), (0.9, 1.3)))  # 8 vertices
PEAK_TOL = 1e-6


@pytest.fixture(scope="module")
def paper(planar2):
    """The paper's arm and circle, and its joint path (kinematic: shared by every model)."""
    dynamics = PathDynamics(planar2, CIRCLE)
    planner = MinTimePlanner(dynamics)
    joint_path = compute_joint_path(dynamics, planner.grid(), Q_START)
    return dynamics, joint_path


def _plan(paper, **settings):
    dynamics, joint_path = paper
    return MinTimePlanner(dynamics, PlannerSettings(**settings)).plan_joint_path(joint_path)


@pytest.fixture(scope="module")
def plans(paper):
    return {
        "nominal": _plan(paper),
        "mass": _plan(paper, uncertainty=MASS),
        "payload": _plan(paper, uncertainty=PAYLOAD),
        "mixed": _plan(paper, uncertainty=MIXED),
    }


def _peak(plan, robot):
    return resample_torques(plan, PathDynamics(robot, CIRCLE), rate_hz=1000.0).peak_ratio


def test_mass_scale_plan_is_the_nominal_plan_at_the_heaviest_scale(paper, plans):
    """No gravity on planar2: torques scale with the masses, so x1.3 binds everywhere."""
    robust = plans["mass"]
    scaled = _plan(paper, torque_scale=1 / 1.3)
    assert robust.duration == pytest.approx(scaled.duration, rel=1e-6)
    np.testing.assert_allclose(robust.profile.x, scaled.profile.x, rtol=1e-6, atol=1e-12)
    assert robust.duration > plans["nominal"].duration * 1.1


def test_metadata_and_row_names_record_the_vertices(plans):
    robust = plans["mass"]
    assert robust.profile.metadata["uncertainty_vertices"] == 2
    assert robust.profile.metadata["uncertainty"] == MASS.to_dict()
    assert robust.inequalities.row_names == (
        "joint1 @ mass x0.8", "joint2 @ mass x0.8", "joint1 @ mass x1.3", "joint2 @ mass x1.3")
    assert "vertex_models" in robust.timings
    assert plans["mixed"].profile.metadata["uncertainty_vertices"] == 8
    assert "uncertainty_vertices" not in plans["nominal"].profile.metadata
    assert plans["nominal"].inequalities.row_names == ("joint1", "joint2")


@pytest.mark.parametrize("name", ["mass", "payload", "mixed"])
def test_every_model_of_the_set_stays_within_its_limits(planar2, plans, name, rng):
    box = {"mass": MASS, "payload": PAYLOAD, "mixed": MIXED}[name]
    plan = plans[name]
    models = [*box.vertices(), *(box.sample(rng) for _ in range(3))]
    peaks = [_peak(plan, variant.build(planar2)) for variant in models]
    assert max(peaks) <= 1 + PEAK_TOL, dict(zip((v.label for v in models), peaks, strict=True))
    # the set binds: some vertex model reaches its limits
    assert max(peaks[: box.n_vertices]) > 0.999


def test_robust_plan_is_no_faster_than_any_vertex_models_own_plan(planar2, paper, plans):
    _, joint_path = paper
    robust = plans["mixed"].duration
    own = [MinTimePlanner(PathDynamics(vertex.build(planar2), CIRCLE)).plan_joint_path(
        joint_path).duration for vertex in MIXED.vertices()]
    assert robust >= max(own) * (1 - 1e-9)
    assert robust < 1.2 * max(own)  # and not absurdly conservative here


def test_payload_makes_the_plan_slower_and_the_set_binds_at_its_heaviest(planar2, paper, plans):
    nominal, robust = plans["nominal"].duration, plans["payload"].duration
    assert robust > nominal * 1.1
    heaviest = MinTimePlanner(PathDynamics(with_payload(planar2, 0.3), CIRCLE)).plan_joint_path(
        paper[1]).duration
    assert robust >= heaviest * (1 - 1e-9)
    wider = _plan(paper, uncertainty=UncertaintySet(payload=(0.0, 0.5))).duration
    assert wider > robust


def test_models_outside_the_set_exceed_the_limits(planar2, plans):
    assert _peak(plans["mass"], with_scaled_masses(planar2, 1.5)) > 1.1
    assert _peak(plans["payload"], with_payload(planar2, 0.6)) > 1.1
    # and the nominal plan is not robust: the heaviest model of the set breaks it
    assert _peak(plans["nominal"], with_scaled_masses(planar2, 1.3)) > 1.2


def test_infeasible_set_names_the_vertex_model():
    experiment = load_experiment("ur5")  # gravity: twice the masses cannot be held up
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    settings = PlannerSettings(grid_points=100, uncertainty=UncertaintySet(mass_scale=(1.0, 2.0)))
    with pytest.raises(InfeasiblePathError, match=r"'shoulder_lift_joint @ mass x2'") as info:
        MinTimePlanner(dynamics, settings).plan(experiment.q_start)
    assert info.value.joint == "shoulder_lift_joint @ mass x2"
