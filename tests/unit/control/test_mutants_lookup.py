"""The scalar profile view at the very end of its grid."""

from __future__ import annotations

import math

import numpy as np

from pathtrack.control._lookup import ProfileLookup
from pathtrack.planning.profile import PathProfile


def test_the_controllable_speed_at_sf_is_the_last_nodes():
    """At ``sf`` (the far end of the last segment) both curves are read at the last node:
    here the admissible curve two nodes back is far lower, and must not count."""
    s = np.array([0.0, 1.0, 2.0])
    profile = PathProfile(s, np.array([0.0, 1.0, 0.0]), np.array([0.5, -0.5]),
                          np.array([0.0, 1.0, 2.0]), np.array([1.0, 1.0, 1.0]),
                          np.array([0.25, 5.0, 4.0]), {})
    lookup = ProfileLookup(profile)
    assert lookup.sd_controllable(2.0) == 1.0
    assert lookup.sd_controllable(1.5) == 1.0  # min(1, 4.5)
    # inside the first segment the admissible curve, linear in x, is the lower
    assert math.isclose(lookup.sd_controllable(0.1), math.sqrt(0.9 * 0.25 + 0.1 * 5.0),
                        rel_tol=1e-14)
