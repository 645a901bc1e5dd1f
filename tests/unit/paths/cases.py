"""Path coordinate systems under test: every family adds its factories here.

Each case is ``(id, factory, x_noise)``: ``factory()`` builds the system and
``x_noise`` is the size of the random offsets from ``x_desired`` used for
points near the path (in the units of x).
"""

from __future__ import annotations

import numpy as np

from pathtrack.paths import PolarCircle

CASES = [
    ("polar-paper", lambda: PolarCircle([0.4, 0.0], 0.1), 0.03),
    (
        "polar-cw-offset",
        lambda: PolarCircle([0.1, -0.2], 0.25, s_range=(-1.0, 2.5), start_angle=0.7,
                            clockwise=True),
        0.05,
    ),
]


def random_p(coords, rng: np.random.Generator, x_noise: float) -> np.ndarray:
    """Draw ``p = [x_desired + noise, s]`` with ``s`` uniform in ``s_range``."""
    s0, sf = coords.s_range
    x = coords.x_desired + rng.uniform(-x_noise, x_noise, coords.dim - 1)
    return np.append(x, rng.uniform(s0, sf))
