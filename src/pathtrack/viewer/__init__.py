"""Browser playback of robots and closed-loop runs with meshcat.

:class:`Viewer` shows a :class:`~pathtrack.robot.RobotModel` in meshcat's
browser viewer and plays :class:`~pathtrack.sim.Rollout` objects in real time
(time-scaled by ``speed``): the desired path and the tool's actual trace are
drawn as lines (thin tubes), each link turns red while the joint that drives it is at its
torque limit, and the nominal plan can ride along as a second, translucent
robot, so the time stretching of the path tracking controller shows beside
the plan. :meth:`Viewer.export_html` writes the same playback as one
self-contained HTML file (meshcat's animation, viewer code and meshes
inlined): it plays in any browser with no server and no network.

The numbers behind a playback (:func:`playback_frames`,
:meth:`RobotGeometry.links_at_limit`) are plain arrays; they need no server.

Example:
    >>> with Viewer(robot) as viewer:                                  # doctest: +SKIP
    ...     viewer.play(result.rollout, coords=coords, nominal=plan)
    ...     viewer.export_html("run.html", result.rollout, coords=coords, nominal=plan)

Stack notes (meshcat 0.3.2, pin 4.1): pin's ``MeshcatVisualizer`` only loads
the shapes here; its ``setCameraTarget``/``setCameraPosition`` call methods
meshcat lacks, so the camera is placed with ``set_property("position")`` on
``/Cameras/default/rotated/<object>``. Meshcat's camera orbits the world
origin, so the scene is shifted to put the point of interest there.
``ViewerWindow`` has no ``close()``: :meth:`Viewer.close` ends the server
process this viewer started.
"""

from pathtrack._optional import require
from pathtrack._signals import deferred_signals

require("viewer")

with deferred_signals():  # trimesh's import swallows a Ctrl-C (it catches BaseException)
    from pathtrack.viewer._common import (
        DESIRED_PATH_COLOR,
        LIMIT_COLOR,
        NOMINAL_COLOR,
        TRACE_COLOR,
        PlaybackError,
    )
    from pathtrack.viewer.frames import PlaybackFrames, playback_frames
    from pathtrack.viewer.geometry import RobotGeometry, load_geometry
    from pathtrack.viewer.player import Viewer
    from pathtrack.viewer.shapes import desired_path_points, tube_mesh

__all__ = [
    "DESIRED_PATH_COLOR",
    "LIMIT_COLOR",
    "NOMINAL_COLOR",
    "TRACE_COLOR",
    "PlaybackError",
    "PlaybackFrames",
    "RobotGeometry",
    "Viewer",
    "desired_path_points",
    "load_geometry",
    "playback_frames",
    "tube_mesh",
]
