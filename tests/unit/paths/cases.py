"""Path coordinate systems under test: every family adds its factories here.

Each case is ``(id, factory, x_noise)``: ``factory()`` builds the system and
``x_noise`` is the size of the random offsets from ``x_desired`` used for
points near the path (in the units of x).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pathtrack.paths import (
    ConstantOrientation,
    CylindricalCircle,
    FrenetCurve,
    HeadingCoordinates,
    KeyOrientations,
    PolarCircle,
    PoseCoordinates,
    SphericalCircle,
    StraightLine,
)

TILT = pin.exp3(np.array([0.4, -0.7, 0.2]))  # a non-trivial circle frame / orientation

# 2-D: an S with tight turns (an inflection between them) running into a straight stretch.
S_CURVE_2D = [[0.3, 0.0], [0.4, 0.1], [0.5, 0.0], [0.6, -0.1], [0.7, 0.0], [0.8, 0.0],
              [0.9, 0.0], [1.0, 0.0]]
# 2-D: almost two turns of a widening spiral; the second turn passes ~0.037 m from the first.
_th = np.linspace(0.0, 1.9 * 2 * np.pi, 15)
SPIRAL_2D = np.column_stack([0.5 + (0.2 + 0.05 * _th / (2 * np.pi)) * np.cos(_th),
                             (0.2 + 0.05 * _th / (2 * np.pi)) * np.sin(_th)])
# 3-D: two turns of a helix of pitch 0.06 m, so consecutive turns pass 0.06 m apart.
_th = np.linspace(0.0, 2 * 2 * np.pi, 17)
HELIX_3D = np.column_stack([0.2 * np.cos(_th), 0.2 * np.sin(_th), 0.3 + 0.06 * _th / (2 * np.pi)])
# 3-D: a straight stretch along x, then a bend that changes its turning direction.
BEND_3D = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0], [0.3, 0.0, 0.0],
           [0.4, 0.08, 0.02], [0.5, 0.1, 0.08], [0.6, 0.05, 0.15], [0.7, -0.05, 0.2],
           [0.8, -0.1, 0.2]]
# Closed curves (FrenetCurve(..., closed=True)); the first waypoint is not repeated.
# 2-D: an egg-shaped loop, counter-clockwise from (0.73, 0).
_th = np.linspace(0.0, 2 * np.pi, 10)[:-1]
LOOP_2D = np.column_stack([0.5 + 0.2 * np.cos(_th) + 0.03 * np.cos(2 * _th), 0.15 * np.sin(_th)])
# 2-D: a figure-eight (lemniscate) from (0.65, 0); it crosses itself at (0.45, 0) at
# s = L/4 and s = 3L/4 (by symmetry).
_th = np.linspace(0.0, 2 * np.pi, 17)[:-1]
LEMNISCATE_2D = np.column_stack([0.45 + 0.2 * np.cos(_th), 0.1 * np.sin(2 * _th)])
# 3-D: a trefoil knot; its rotation-minimising frame does not close (holonomy ~ -2.2 rad).
_th = np.linspace(0.0, 2 * np.pi, 25)[:-1]
TREFOIL_3D = 0.08 * np.column_stack([np.sin(_th) + 2 * np.sin(2 * _th),
                                     np.cos(_th) - 2 * np.cos(2 * _th),
                                     -np.sin(3 * _th)]) + [0.4, 0.0, 0.4]


def _key_rotations(count: int) -> np.ndarray:
    axes = [[0.0, 0.0, 0.0], [0.3, -1.2, 0.5], [1.5, 0.4, -0.9], [-0.6, 2.2, 0.3]]
    return np.stack([TILT @ pin.exp3(np.array(axes[k % 4])) for k in range(count)])


def _pose_on_bend() -> PoseCoordinates:
    curve = FrenetCurve(BEND_3D)
    L = curve.length
    keys = KeyOrientations([0.1 * L, 0.4 * L, 0.7 * L, 0.9 * L], _key_rotations(4))
    return PoseCoordinates(curve, keys)


def _pose_on_line() -> PoseCoordinates:
    line = StraightLine([0.4, -0.2, 0.3], [0.5, 0.3, 0.6], normal=[0.0, 0.0, 1.0])
    keys = KeyOrientations([-0.1, 0.3], _key_rotations(2)[::-1])  # first key before s0
    return PoseCoordinates(line, keys)


def _heading_on_spiral() -> HeadingCoordinates:
    curve = FrenetCurve(SPIRAL_2D)
    L = curve.length
    keys = ([0.2 * L, 0.5 * L, 0.8 * L], [0.0, 3.0, -2.0])
    return HeadingCoordinates(curve, keys)


CASES = [
    ("polar-paper", lambda: PolarCircle([0.4, 0.0], 0.1), 0.03),
    (
        "polar-cw-offset",
        lambda: PolarCircle([0.1, -0.2], 0.25, s_range=(-1.0, 2.5), start_angle=0.7,
                            clockwise=True),
        0.05,
    ),
    ("cylindrical-paper", lambda: CylindricalCircle([0.4, 0.0, 0.3], 0.1), 0.03),
    (
        "cylindrical-tilted-cw",
        lambda: CylindricalCircle([0.1, -0.2, 0.5], 0.25, rotation=TILT, s_range=(-1.0, 2.5),
                                  start_angle=0.7, clockwise=True),
        0.05,
    ),
    ("spherical-basic", lambda: SphericalCircle([0.0, 0.0, 0.5], 0.2), 0.05),
    (
        "spherical-tilted-cw",
        lambda: SphericalCircle([0.3, 0.1, 0.2], 0.15, rotation=TILT.T, s_range=(0.5, 6.0),
                                start_angle=-2.0, clockwise=True, min_radius=0.05),
        0.04,
    ),
    ("line-2d", lambda: StraightLine([0.3, -0.1], [0.5, 0.2]), 0.05),
    ("line-3d", lambda: StraightLine([0.1, 0.2, 0.3], [0.4, -0.1, 0.5]), 0.05),
    ("frenet-2d-s-curve-straight", lambda: FrenetCurve(S_CURVE_2D), 0.01),
    ("frenet-2d-spiral-near-self", lambda: FrenetCurve(SPIRAL_2D), 0.015),
    ("frenet-2d-two-waypoints", lambda: FrenetCurve([[0.2, 0.3], [0.5, -0.1]]), 0.05),
    ("frenet-3d-helix-near-self", lambda: FrenetCurve(HELIX_3D), 0.02),
    ("frenet-3d-straight-bend", lambda: FrenetCurve(BEND_3D, normal=[0.0, 0.0, 1.0]), 0.03),
    ("frenet-3d-three-waypoints",
     lambda: FrenetCurve([[0.0, 0.0, 0.2], [0.2, 0.1, 0.3], [0.3, 0.3, 0.2]]), 0.03),
    ("frenet-2d-closed-loop", lambda: FrenetCurve(LOOP_2D, closed=True), 0.02),
    ("frenet-2d-closed-lemniscate", lambda: FrenetCurve(LEMNISCATE_2D, closed=True), 0.01),
    ("frenet-3d-closed-trefoil", lambda: FrenetCurve(TREFOIL_3D, closed=True), 0.015),
    (
        "pose-cylinder-constant",
        lambda: PoseCoordinates(CylindricalCircle([0.4, 0.0, 0.3], 0.1, rotation=TILT),
                                ConstantOrientation(TILT.T)),
        0.05,
    ),
    ("pose-bend-keys", _pose_on_bend, 0.02),
    ("pose-line-keys", _pose_on_line, 0.3),
    ("heading-polar-near-pi", lambda: HeadingCoordinates(PolarCircle([0.4, 0.0], 0.1), 3.13), 0.03),
    ("heading-spiral-keys", _heading_on_spiral, 0.015),
    (
        "heading-line-keys",
        lambda: HeadingCoordinates(StraightLine([0.3, -0.1], [0.5, 0.2]),
                                   ([0.05, 0.3], [-1.0, 4.0])),
        0.3,
    ),
]


def random_p(coords, rng: np.random.Generator, x_noise: float) -> np.ndarray:
    """Draw ``p = [x_desired + noise, s]`` with ``s`` uniform in ``s_range``."""
    s0, sf = coords.s_range
    x = coords.x_desired + rng.uniform(-x_noise, x_noise, coords.dim - 1)
    return np.append(x, rng.uniform(s0, sf))
