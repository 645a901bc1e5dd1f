"""The backward pass's early exit when the next node's controllable set lies above every
motion of the segment (found by mutation testing, issue 15).

A row of node i with ``2 h coef_x = coef_u`` bounds ``x_{i+1} = x_i + 2 h u`` alone; the
controllable set of node i+1 does not see it (it comes from node i+1 onwards), so the two
can miss each other.
"""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.exceptions import InfeasiblePathError
from pathtrack.planning import PathInequalities, controllable_sets

inf = np.inf
S = np.array([0.0, 0.5, 1.0])  # h = 0.5: 2h = 1


def _ineq():
    # node 0: |u| <= 1 (row 0), u + x <= 2 (row 1), i.e. x_1 = x_0 + u <= 2 on segment 0;
    # nodes 1 and 2: |u| <= 1 only, so K_1 = [x_end - 1, x_end + 1] (from the end alone).
    return PathInequalities(
        np.ones((3, 2)), np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]]),
        np.array([[-1.0, -inf], [-1.0, -100.0], [-1.0, -100.0]]),
        np.array([[1.0, 2.0], [1.0, 100.0], [1.0, 100.0]]))  # fmt: skip


def test_a_next_set_above_every_motion_of_the_segment_is_an_error():
    # sd_end^2 = 4: K_1 = [3, 5], but every motion of segment 0 ends at x_1 <= 2 (row 1).
    # Guards the early exit `lo > y_hi (1 + rtol) + 1e-300` (its factor, its slack, its
    # message and the row it names).
    with pytest.raises(InfeasiblePathError) as err:
        controllable_sets(S, _ineq(), sd_end=2.0)
    assert err.value.s_index == 0
    assert str(err.value) == (
        "infeasible path at s = 0 (node 0): no admissible motion on the segment reaches the "
        "controllable sd^2 >= 3 of the next node. Limiting: 'row 1' at s = 0: 1 sdd + 1 sd^2 "
        "in [-inf, 2]")


def test_a_next_set_that_starts_exactly_at_the_segments_reach_is_kept():
    # sd_end^2 = 3: K_1 = [2, 4] starts exactly where row 1 stops (x_1 <= 2): only x_1 = 2
    # is left, reached from x_0 in [1, 3] (u = 2 - x_0 in [-1, 1]). Guards the tolerance's
    # sign: a test `lo > y_hi / (1 + rtol)` or `* (1 - rtol)` would refuse it.
    KL, KU = controllable_sets(S, _ineq(), sd_end=np.sqrt(3.0))
    np.testing.assert_allclose(KL, [1.0, 2.0, 3.0], rtol=1e-12)
    np.testing.assert_allclose(KU, [3.0, 4.0, 3.0], rtol=1e-12)
