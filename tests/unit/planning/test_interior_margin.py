"""The interior margin in closed form: the torque's bulge between two grid nodes.

Between nodes the torque a(s) sdd + b(s) sd^2 + c(s) is not linear in s; on a segment of
width h its excess over the chord is at most h^2/8 of its second derivative, which is
a'' u + b'' x + 4 b' u + c'' (x = sd^2, u = sdd). The planner tightens each node's limits
by twice that bound.
"""

from __future__ import annotations

import numpy as np
import pytest

from pathtrack.planning.planner import interior_margin

S = np.linspace(0.0, 1.0, 11)  # h = 0.1
ZERO = np.zeros((11, 1))


@pytest.mark.parametrize(("a", "b", "c", "u", "x", "margin"), [
    (S**2, 0 * S, 0 * S, 0.5, 0.0, 0.0025),  # 2 (h^2 / 8) a'' u = 2 (0.01 / 8) 2 0.5
    (0 * S, S, 0 * S, 0.5, 0.0, 0.005),  # 2 (h^2 / 8) 4 b' u
    (0 * S, S**2, 0 * S, 0.0, 1.0, 0.005),  # 2 (h^2 / 8) b'' x
    (0 * S, 0 * S, S**2, 0.0, 0.0, 0.005),  # 2 (h^2 / 8) c''
    (S**2, S, S**2, 0.5, 1.0, 0.0025 + 0.005 + 0.005),  # a'' u, 4 b' u, c''; b'' = 0
    (S, S, S, 0.0, 1.0, 0.0),  # linear in s with u = 0: no bulge
], ids=["a=s^2", "b=s", "b=s^2, x=1", "c=s^2", "all", "linear"])
def test_margin_is_twice_the_h2_over_8_bound(a, b, c, u, x, margin):
    found = interior_margin(S, a[:, None], b[:, None], c[:, None], np.full(10, u),
                            np.full(11, x))
    assert found.shape == (11, 1)
    np.testing.assert_allclose(found, margin, rtol=1e-9, atol=1e-15)


def test_margin_takes_the_larger_segment_at_each_node_and_scales_as_h_squared():
    a = S**2 * (S > 0.45)  # curved on the right half only
    found = interior_margin(S, a[:, None], ZERO, ZERO, np.full(10, 0.5), np.zeros(11))[:, 0]
    assert found[0] == 0.0 and found[-1] == pytest.approx(0.0025)
    fine = np.linspace(0.0, 1.0, 21)
    halved = interior_margin(fine, (fine**2)[:, None], np.zeros((21, 1)), np.zeros((21, 1)),
                             np.full(20, 0.5), np.zeros(21))
    np.testing.assert_allclose(halved, 0.0025 / 4, rtol=1e-9)
