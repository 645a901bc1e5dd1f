"""Fourth pass over the survivors of control/estimation.py: the Armijo test of the
projection's line search, which must ask for a sufficient decrease (``f - 1e-4 alpha
decrement``), not merely allow a slight increase. Pinned on two random-metric problems
whose line search, late in the barrier schedule, meets a trial within ``1e-4 alpha
decrement`` of the current value: refused (the step halved) the projection ends
20 to 40 times closer to the optimality conditions than accepting it."""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.control.estimation import _closest_consistent, _pseudo_inertia
from tests.unit.control.test_estimation import _projection_problem
from tests.unit.control.test_mutants_estimation_2 import _optimality_residual


def _shifted_problem(seed, bodies, shift):
    """``_projection_problem`` (start on the boundary) with its target moved by ``shift``
    along a fixed random direction of length about 0.1 per parameter."""
    target, info, start = _projection_problem(seed, bodies, interior_start=False)
    direction = 0.1 * np.random.default_rng(1000 + seed).normal(size=10 * bodies)
    return target + shift * direction, info, start


@pytest.mark.parametrize(("seed", "shift"), [(15, 13 / 2048), (20, 3747 / 8192)])
def test_the_line_search_refuses_a_trial_that_does_not_decrease_the_objective(seed, shift):
    """Both problems (two bodies) meet, late in the schedule, a trial whose objective lies
    within ``1e-4 alpha decrement`` of the current value (the same for shifts of up to 1e-7
    either side, so no accident of round-off). The original refuses it and ends with a
    KKT residual of 6.5e-11 and 2.5e-11; accepting it (``f + 1e-4 alpha decrement``) ends
    at 1.2e-9 and 9.0e-10."""
    # mutant: `trial[0] <= f + 1e-4 * alpha * decrement` in the backtracking
    target, info, start = _shifted_problem(seed, 2, shift)
    got = _closest_consistent(target, info, start, [0, 1])
    for j in range(2):
        assert np.linalg.eigvalsh(_pseudo_inertia(got[10 * j : 10 * (j + 1)]))[0] > 0.0
    assert _optimality_residual(got, target, info) <= 3e-10  # measured 6.5e-11, 2.5e-11
