"""The control loop's scalar profile view answers as the profile does."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.control._lookup import ProfileLookup
from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import load_experiment
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings


@pytest.fixture(scope="module")
def profile():
    experiment = load_experiment("paper")
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    return MinTimePlanner(dynamics, PlannerSettings(grid_points=200)).plan(
        experiment.q_start).profile


def test_lookup_matches_the_profile_everywhere(profile):
    lookup = ProfileLookup(profile)
    rng = np.random.default_rng(1)
    s_values = np.concatenate([rng.uniform(profile.s[0], profile.s[-1], 500), profile.s])
    for s in s_values:
        assert lookup.sd(s) == pytest.approx(float(profile.sd(s)), rel=1e-12, abs=1e-12)
        assert lookup.sdd(s) == float(profile.sdd(s))
        assert lookup.sd_controllable(s) == pytest.approx(
            float(profile.sd_controllable(s)), rel=1e-12, abs=1e-12)
    # outside the grid it clamps instead of raising (the arm may overshoot sf by a step)
    assert lookup.sd(profile.s[-1] + 0.1) == pytest.approx(float(profile.sd(profile.s[-1])))
