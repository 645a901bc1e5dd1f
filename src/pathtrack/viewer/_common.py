"""Colours, scene paths and the error of the viewer package."""

from __future__ import annotations

import logging

import numpy as np
import numpy.typing as npt

from pathtrack.exceptions import PathtrackError

logger = logging.getLogger("pathtrack.viewer")

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

LIMIT_COLOR = (0.85, 0.08, 0.08, 1.0)
"""RGBA of a link while the joint driving it is at its torque limit."""
NOMINAL_COLOR = (0.6, 0.4, 0.9, 0.35)
"""RGBA of the translucent robot that follows the nominal plan."""
DESIRED_PATH_COLOR = 0x1A9641
"""Colour of the desired path (meshcat's 0xRRGGBB)."""
TRACE_COLOR = 0x202020
"""Colour of the tool's actual trace."""

_ROOT = "pathtrack"
_ROBOT = f"{_ROOT}/robot"
_LIMIT = f"{_ROOT}/limit"
_NOMINAL = f"{_ROOT}/nominal"
_LINES = f"{_ROOT}/lines"  # drawn with draw_path
_PLAYBACK = f"{_ROOT}/playback"  # desired path and trace of the current playback
_CAMERA = "/Cameras/default/rotated/<object>"
_LOOP_HOLD_S = 0.5  # pause on the last frame before a loop starts again, [s]
_MAX_TRACE_CHUNKS = 120  # pieces of the exported trace that appear one after another
_PATH_SAMPLES = 400
_PATH_RADIUS = 0.004  # desired-path tube radius per metre of scene extent, [-]
_FOV_DEG = 40.0  # vertical field of view of the camera (meshcat's default: 75)



class PlaybackError(PathtrackError):
    """A rollout cannot be shown: bad playback settings, wrong robot, no meshcat server."""
