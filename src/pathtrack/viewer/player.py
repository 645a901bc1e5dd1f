"""The :class:`Viewer`: meshcat's browser viewer, live playback and HTML export."""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import io
import math
import os
import subprocess
import sys
import time
import webbrowser
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import meshcat
import meshcat.animation as mcanim
import meshcat.geometry as mcg
import numpy as np
import numpy.typing as npt
import pinocchio as pin
import zmq
from pinocchio.visualize import MeshcatVisualizer

from pathtrack.arrays import FloatArray
from pathtrack.paths.base import PathCoordinates
from pathtrack.planning.planner import Plan
from pathtrack.robot.model import RobotModel
from pathtrack.sim.rollout import Rollout
from pathtrack.viewer._common import (
    _CAMERA,
    _FOV_DEG,
    _LIMIT,
    _LINES,
    _LOOP_HOLD_S,
    _MAX_TRACE_CHUNKS,
    _NOMINAL,
    _PATH_RADIUS,
    _PLAYBACK,
    _ROBOT,
    _ROOT,
    DESIRED_PATH_COLOR,
    LIMIT_COLOR,
    NOMINAL_COLOR,
    TRACE_COLOR,
    BoolArray,
    PlaybackError,
    logger,
)
from pathtrack.viewer.frames import PlaybackFrames, playback_frames
from pathtrack.viewer.geometry import _matrix, _parents, _subset, load_geometry
from pathtrack.viewer.shapes import _extent, desired_path_points, tube_mesh


@dataclasses.dataclass(eq=False)
class _Layer:
    """One loaded copy of the robot's shapes in the meshcat tree."""

    geometry: pin.GeometryModel
    paths: list[str]
    scales: FloatArray  # (G, 3)


@dataclasses.dataclass(eq=False)
class _LayerMotion:
    """What one layer shows at each frame."""

    layer: _Layer
    poses: FloatArray  # (F, G, 7)
    visible: BoolArray | None  # (F, G); None: always visible


@dataclasses.dataclass(eq=False)
class _Playback:
    """Everything a playback sends, precomputed."""

    frames: PlaybackFrames
    motions: list[_LayerMotion]
    trace: FloatArray  # (K, 3) tool positions of every rollout sample, [m]
    radius: float  # of the trace tube, [m]


class Viewer:
    """A robot in meshcat's browser viewer: show configurations, play and export runs.

    Args:
        robot: The robot to show.
        zmq_url: A running meshcat server to attach to (e.g.
            ``"tcp://127.0.0.1:6000"`` from ``meshcat-server``); default: start
            a server process, which :meth:`close` ends. It never outlives this
            process, whatever ends it (a signal, even SIGKILL).
        host: The address the started server listens on (both its sockets):
            127.0.0.1 by default, so only this machine sees the viewer; give
            ``"0.0.0.0"`` to serve every interface, deliberately.
        open: Open the viewer page in a web browser. Without a browser (or
            with False) point one at :attr:`url`; it is logged.

    Example:
        >>> viewer = Viewer(load_robot("planar2"), open=False)     # doctest: +SKIP
        >>> viewer.show([0.3, 1.2]); print(viewer.url); viewer.close()

    Raises:
        PlaybackError: If no server answers at ``zmq_url`` or the robot's
            shapes cannot be built.
    """

    def __init__(self, robot: RobotModel, *, zmq_url: str | None = None, open: bool = True,
                 host: str = "127.0.0.1") -> None:
        self.robot = robot
        self.geometry = load_geometry(robot)
        self._server: subprocess.Popen[bytes] | None = None
        if zmq_url is None:
            self._server, zmq_url = _start_server(host)
        else:
            _check_server(zmq_url)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL
                self.vis = meshcat.Visualizer(zmq_url=zmq_url)
        except BaseException:
            _stop_server(self._server)
            raise
        self._closed = False
        self._animated = False
        self._camera: tuple[np.ndarray, np.ndarray] | None = None  # set_camera's view
        self._robot: _Layer | None = None
        self._played = False
        self._drawn: dict[str, tuple[np.ndarray, int, float]] = {}
        try:
            self._reset_scene()
            self.show(robot.neutral())
        except BaseException:
            self.close()
            raise
        logger.info("meshcat viewer at %s", self.url)
        if open:
            self.open()

    # ------------------------------------------------------------- lifecycle
    @property
    def url(self) -> str:
        """The web address of the viewer page."""
        return str(self.vis.url())

    @property
    def zmq_url(self) -> str:
        """The address of the meshcat server's command socket."""
        return str(self.vis.window.zmq_url)

    @property
    def server_pid(self) -> int | None:
        """Process id of the meshcat server this viewer started (None if it attached)."""
        return None if self._server is None else int(self._server.pid)

    def open(self, *, wait: bool = False) -> bool:
        """Open :attr:`url` in a web browser.

        Args:
            wait: Then block until the page is connected (so a playback that
                follows is seen from its start).

        Returns:
            False, with the URL logged, when there is no browser to open.
        """
        headless = sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
        opened = False if headless else bool(webbrowser.open(self.url, new=2))
        if not opened:
            logger.warning("no web browser to open; point one at %s", self.url)
        elif wait:
            self.wait_for_browser()
        return opened

    def wait_for_browser(self) -> None:
        """Block until a browser has the viewer page open (meshcat's ``wait``)."""
        logger.info("waiting for a browser at %s", self.url)
        self.vis.wait()

    def hold(self) -> None:
        """Keep serving the page as it is until Ctrl-C (or SIGTERM through the CLI):
        the KeyboardInterrupt propagates, and ``with Viewer(...)`` then ends the server."""
        self._check_open()
        logger.info("serving %s until Ctrl-C", self.url)
        while True:
            time.sleep(3600)

    def close(self) -> None:
        """Disconnect, and end the meshcat server process if this viewer started it.

        Idempotent. The server's ports are free when this returns.
        """
        if getattr(self, "_closed", True):
            return
        self._closed = True
        window = self.vis.window
        with contextlib.suppress(zmq.ZMQError):
            window.zmq_socket.close(linger=0)
        _stop_server(self._server)

    def __enter__(self) -> Viewer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else self.url
        return f"Viewer({self.robot.name!r}, {state})"

    # ---------------------------------------------------------------- drawing
    def show(self, q: npt.ArrayLike) -> None:
        """Show the robot at configuration ``q``, shape ``(nq,)``."""
        robot = self._robot_layer()
        q = self.robot.check_configuration(q)
        self._clear_playback()
        self._set_poses(robot, self.geometry.poses(q, robot.geometry)[0], range(len(robot.paths)))
        if self._camera is None:
            self._frame(self.geometry.joint_origins(q).reshape(-1, 3))

    def draw_path(self, points: npt.ArrayLike, color: int = DESIRED_PATH_COLOR,
                  name: str = "path", radius: float = 0.002) -> None:
        """Draw a line through ``points``, shape ``(N, 3)`` or ``(N, 2)`` (z = 0), in [m].

        The line is a thin tube, so it shows at any zoom.

        Args:
            points: The points.
            color: Line colour, ``0xRRGGBB``.
            name: Name of the line; drawing the same name again replaces it.
            radius: Radius of the tube, in [m].
        """
        self._check_open()
        array = np.asarray(points, dtype=float)
        if array.ndim != 2 or array.shape[1] not in (2, 3) or array.shape[0] < 2:
            raise PlaybackError(
                f"points must have shape (N, 2) or (N, 3) with N >= 2, got {array.shape}")
        if array.shape[1] == 2:
            array = np.column_stack([array, np.zeros(len(array))])
        self._drawn[name] = (array, color, radius)
        self._tube(f"{_LINES}/{name}", array, color, radius)

    def set_camera(self, target: npt.ArrayLike, position: npt.ArrayLike) -> None:
        """Look at ``target`` from ``position`` (world frame, shape ``(3,)`` each, in [m]).

        Playbacks keep this view instead of framing the motion themselves.
        """
        self._check_open()
        self._camera = (np.array(target, dtype=float), np.array(position, dtype=float))
        self._place_camera(*self._camera)

    # --------------------------------------------------------------- playback
    def play(
        self,
        rollout: Rollout,
        *,
        coords: PathCoordinates | None = None,
        nominal: Plan | None = None,
        speed: float = 1.0,
        loop: bool = False,
        fps: float = 30.0,
        duration_limit: float | None = None,
    ) -> int:
        """Play a rollout in real time (time-scaled by ``speed``); block until it ends.

        Frames that cannot be sent in time are skipped, so the playback keeps
        to the clock.

        Args:
            rollout: The run.
            coords: Its path coordinates; the desired path is drawn when given.
            nominal: The nominal plan, shown as a translucent robot.
            speed: Rollout seconds per second of playback (0.5: half speed).
            loop: Start again after the end, until ``duration_limit`` (or
                KeyboardInterrupt).
            fps: Frames per second sent to the browser.
            duration_limit: Stop after this many seconds of playback, in [s].

        Returns:
            The number of frames sent.
        """
        self._check_open()
        if duration_limit is not None and not duration_limit > 0:
            raise PlaybackError(f"duration_limit must be positive, got {duration_limit}")
        playback = self._prepare(rollout, coords, nominal, fps=fps, speed=speed, live=True)
        frames = playback.frames
        start = time.perf_counter()
        sent = 0
        while True:
            self.vis[f"{_PLAYBACK}/trace"].delete()
            previous: int | None = None
            loop_start = time.perf_counter()
            for f in range(len(frames)):
                now = time.perf_counter()
                if duration_limit is not None and now - start >= duration_limit:
                    return sent
                due = loop_start + f / frames.fps
                if now < due:
                    time.sleep(due - now)
                elif previous is not None and f + 1 < len(frames) and (
                        now > loop_start + (f + 1) / frames.fps):
                    continue  # late: skip to the next frame
                self._send_frame(playback, f, previous)
                previous = f
                sent += 1
            elapsed = time.perf_counter() - start
            if not loop or (duration_limit is not None and elapsed >= duration_limit):
                return sent
            hold = _LOOP_HOLD_S if duration_limit is None else min(
                _LOOP_HOLD_S, duration_limit - elapsed)
            time.sleep(hold)

    def animate(
        self,
        rollout: Rollout,
        *,
        coords: PathCoordinates | None = None,
        nominal: Plan | None = None,
        speed: float = 1.0,
        loop: bool = False,
        fps: float = 60.0,
    ) -> PlaybackFrames:
        """Load a rollout as meshcat's animation (play, pause, scrub in the page's menu).

        The scene is rebuilt first, so it holds this run only; then
        :meth:`export_html` writes it as a standalone page.

        Args:
            rollout: The run.
            coords: Its path coordinates; the desired path is drawn when given.
            nominal: The nominal plan, shown as a translucent robot.
            speed: Rollout seconds per second of playback.
            loop: Repeat forever, with a short hold on the last frame.
            fps: Key frames per second.

        Returns:
            The frames the animation was built from.
        """
        self._check_open()
        self._reset_scene()
        playback = self._prepare(rollout, coords, nominal, fps=fps, speed=speed, live=False)
        frames = playback.frames
        # The trace appears piece by piece as the tool gets there.
        last = len(frames) - 1
        ends = np.unique(np.linspace(0, last, min(last, _MAX_TRACE_CHUNKS) + 1).astype(int))
        pieces = []
        for a, b in zip(ends[:-1], ends[1:], strict=True):
            path = f"{_PLAYBACK}/trace/{b:05d}"
            if self._trace_piece(playback, path, int(a), int(b)):
                pieces.append((path, int(b)))
        hold = round(_LOOP_HOLD_S * frames.fps) if loop else 0
        animation = _animation(playback, pieces, hold, lambda path: self.vis[path].path)
        self.vis.set_animation(animation, play=True, repetitions=2**31 - 1 if loop else 1)
        self._animated = True
        return frames

    def export_html(self, path: str | os.PathLike[str], rollout: Rollout | None = None,
                    *, shared_script: bool = False, **kwargs: Any) -> Path:
        """Write the scene as one self-contained HTML page (no server or network needed).

        Args:
            path: The HTML file to write (its folder is created).
            rollout: A run to animate first (:meth:`animate`, with ``kwargs``);
                None writes the scene as it is (the last :meth:`animate`, or a
                still picture).
            shared_script: Refer to meshcat's viewer script as ``meshcat.min.js``
                beside the page instead of inlining it (a folder of pages writes it
                once: :func:`pathtrack.viewer.page.viewer_script`).
            **kwargs: ``coords``, ``nominal``, ``speed``, ``loop``, ``fps`` of
                :meth:`animate`. A page of a rollout has a control panel: play/pause,
                a time slider, loop, speed, a readout of t, lambda and the path error,
                |tau|/limit bars and a legend (:mod:`pathtrack.viewer.page`).

        Returns:
            The path written.
        """
        from pathtrack.viewer import page

        self._check_open()
        panel = None
        if rollout is not None:
            frames = self.animate(rollout, **kwargs)
            coords = kwargs.get("coords")
            if coords is not None:
                from pathtrack.metrics import path_errors

                error = path_errors(rollout, self.robot, coords)[0]
            else:
                error = np.full(len(rollout), np.nan)
            panel = page.controls(frames, progress=np.asarray(rollout.progress), error_m=error,
                                  torque_ratio=self.robot.torque_ratio(rollout.tau),
                                  joint_names=self.robot.joint_names[: self.robot.nv],
                                  loop=bool(kwargs.get("loop", False)))
        elif kwargs:
            raise PlaybackError(f"export_html got {sorted(kwargs)} but no rollout to animate")
        html = self.vis.static_html()
        if panel is not None:
            html = page.with_controls(html, panel)
        if shared_script:
            html = page.share_viewer_script(html, page.viewer_script())
        from pathtrack._files import write_text

        out = Path(path)
        if not out.parent.exists():
            out.parent.mkdir(parents=True, exist_ok=True)
        return write_text(out, html)

    # --------------------------------------------------------------- internals
    def _check_open(self) -> None:
        if self._closed:
            raise PlaybackError("this viewer is closed; create a new Viewer")

    def _robot_layer(self) -> _Layer:
        self._check_open()
        assert self._robot is not None
        return self._robot

    def _reset_scene(self) -> None:
        """Delete pathtrack's part of the scene, then load the robot again."""
        self.vis[_ROOT].delete()
        self._animated = False
        self.vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
        self.vis["/Background"].set_property("bottom_color", [0.80, 0.82, 0.86])
        self.vis["/Axes"].set_property("visible", False)
        self.vis[_CAMERA].set_property("fov", _FOV_DEG)
        self._robot = self._load_layer(self.geometry.visual, _ROBOT, None)
        self._played = False
        for name, (points, color, radius) in self._drawn.items():
            self._tube(f"{_LINES}/{name}", points, color, radius)
        if self._camera is not None:  # the scene's shift went with it
            self._place_camera(*self._camera)

    def _load_layer(self, geometry: pin.GeometryModel, root: str,
                    color: tuple[float, ...] | None) -> _Layer:
        self.vis[root].delete()
        loader = _Loader(self.geometry.model, None, geometry)
        loader.initViewer(viewer=self.vis)
        loader.loadViewerModel(rootNodeName=root,
                               visual_color=None if color is None else list(color))
        paths = [loader.getViewerNodeName(obj, pin.GeometryType.VISUAL)
                 for obj in geometry.geometryObjects]
        scales = np.array([obj.meshScale for obj in geometry.geometryObjects],
                          dtype=float).reshape(-1, 3)
        return _Layer(geometry=geometry, paths=paths, scales=scales)

    def _clear_playback(self) -> None:
        """Remove what a playback added: animation, red links, nominal robot, lines."""
        if self._animated:
            self.vis.set_animation(mcanim.Animation(), play=False)
            self._animated = False
        if self._played:
            for root in (_PLAYBACK, _LIMIT, _NOMINAL):
                self.vis[root].delete()
            for path in self._robot_layer().paths:
                self.vis[path].set_property("visible", True)
            self._played = False

    def _set_poses(self, layer: _Layer, poses: np.ndarray, which: Iterable[int]) -> None:
        for g in which:
            self.vis[layer.paths[g]].set_transform(_matrix(poses[g], layer.scales[g]))

    def _tube(self, path: str, points: np.ndarray, color: int, radius: float,
              opacity: float = 1.0) -> bool:
        """Draw a polyline as a thin tube (WebGL draws lines one pixel wide)."""
        mesh = tube_mesh(points, radius)
        if mesh is None:
            return False
        material = mcg.MeshLambertMaterial(color=color, opacity=opacity,
                                           transparent=opacity < 1.0)
        self.vis[path].set_object(mcg.TriangularMeshGeometry(*mesh), material)
        return True

    def _trace_piece(self, playback: _Playback, path: str, a: int, b: int) -> bool:
        """Draw the trace from frame ``a``'s sample to frame ``b``'s."""
        start, end = playback.frames.sample[a], playback.frames.sample[b]
        return end > start and self._tube(path, playback.trace[start:end + 1], TRACE_COLOR,
                                           playback.radius)

    def _prepare(self, rollout: Rollout, coords: PathCoordinates | None, nominal: Plan | None,
                 *, fps: float, speed: float, live: bool) -> _Playback:
        """Compute a playback and load what it needs: lines, red links, nominal robot, camera."""
        robot = self._robot_layer()
        frames = playback_frames(rollout, self.robot, nominal=nominal, fps=fps, speed=speed)
        self._clear_playback()
        self._played = True
        geometry = self.geometry
        tool = np.array([self.robot.tool_placement(q).translation for q in rollout.q])  # (K, 3)
        points = [tool, geometry.joint_origins(frames.q).reshape(-1, 3)]
        desired = None
        if coords is not None:
            desired = desired_path_points(coords, z=float(tool[0, 2]))
            points.append(desired)
        motions = [_LayerMotion(robot, geometry.poses(frames.q), None)]
        at_limit = geometry.joints_at_limit(frames.saturated)  # (F, njoints)
        ever = np.flatnonzero(at_limit.any(axis=0))
        if ever.size:
            shapes = _subset(geometry.light, np.isin(_parents(geometry.light), ever))
            limit = self._load_layer(shapes, _LIMIT, LIMIT_COLOR)
            motions.append(_LayerMotion(limit, geometry.poses(frames.q, shapes),
                                        at_limit[:, _parents(shapes)]))
            parents = _parents(robot.geometry)
            motions[0].visible = ~(at_limit[:, parents] & np.isin(parents, ever))
        if frames.nominal_q is not None:
            # The moving links only: a second base would just tint the robot's.
            shapes = _subset(geometry.light, _parents(geometry.light) > 0)
            ghost = self._load_layer(shapes, _NOMINAL, NOMINAL_COLOR)
            motions.append(_LayerMotion(ghost, geometry.poses(frames.nominal_q, shapes), None))
            points.append(geometry.joint_origins(frames.nominal_q).reshape(-1, 3))
        cloud = np.concatenate(points)
        extent = _extent(cloud)
        if desired is not None:
            self._tube(f"{_PLAYBACK}/desired", desired, DESIRED_PATH_COLOR,
                       _PATH_RADIUS * extent, opacity=0.5)
        playback = _Playback(frames=frames, motions=motions, trace=tool,
                             radius=0.5 * _PATH_RADIUS * extent)
        if live:
            self._send_frame(playback, 0, None)
        else:
            # Poses only: a standalone page replays the scene's commands after
            # loading the animation, and meshcat's animation mixer re-applies a
            # value only when it changes, so a replayed visibility would stick.
            for motion in motions:
                self._set_poses(motion.layer, motion.poses[0], range(len(motion.layer.paths)))
        if self._camera is None:
            self._frame(cloud)
        return playback

    def _send_frame(self, playback: _Playback, f: int, previous: int | None) -> None:
        """Send frame ``f`` of a live playback (``previous``: the last frame sent)."""
        for motion in playback.motions:
            if motion.visible is None:
                self._set_poses(motion.layer, motion.poses[f], range(len(motion.layer.paths)))
                continue
            shown = motion.visible[f]
            self._set_poses(motion.layer, motion.poses[f], np.flatnonzero(shown))
            changed = (np.ones_like(shown) if previous is None
                       else shown != motion.visible[previous])
            for g in np.flatnonzero(changed):
                self.vis[motion.layer.paths[g]].set_property("visible", bool(shown[g]))
        if previous is not None:
            self._trace_piece(playback, f"{_PLAYBACK}/trace/{f:05d}", previous, f)

    def _frame(self, points: np.ndarray) -> None:
        """Aim the camera at the box around ``points``, shape ``(P, 3)``, in [m]."""
        lo, hi = points.min(axis=0), points.max(axis=0)
        extent = _extent(points)
        planar = float(hi[2] - lo[2]) < 0.05 * extent
        direction = np.array([0.0, -0.4, 1.0]) if planar else np.array([1.0, -1.1, 0.8])
        direction /= np.linalg.norm(direction)
        distance = 0.6 * extent / math.tan(math.radians(_FOV_DEG) / 2)
        target = 0.5 * (lo + hi)
        self._place_camera(target, target + distance * direction)

    def _place_camera(self, target: np.ndarray, position: np.ndarray) -> None:
        # Meshcat's camera orbits the world origin: move the scene (and the
        # grid and axes with it) so that ``target`` sits there.
        shift = np.eye(4)
        shift[:3, 3] = -target
        for node in (_ROOT, "/Grid", "/Axes"):
            self.vis[node].set_transform(shift)
        offset = position - target
        # The camera node is turned +90 deg about x: world (x, y, z) is (x, z, -y) there.
        self.vis[_CAMERA].set_property(
            "position", [float(offset[0]), float(offset[2]), float(-offset[1])])


def _animation(playback: _Playback, pieces: Sequence[tuple[str, int]], hold: int,
               node: Callable[[str], Any]) -> mcanim.Animation:
    """Build meshcat's animation of a playback: key frame ``f`` is shown at ``f / fps``.

    Args:
        playback: The playback.
        pieces: Trace pieces (node path, frame at which it appears).
        hold: Extra frames on the last pose (before a loop starts again).
        node: Maps a node path to meshcat's path object.
    """
    frames = playback.frames
    fps = frames.fps
    last = len(frames) - 1
    keys = list(range(len(frames))) + ([last + hold] if hold else [])
    clips: dict[str, mcanim.AnimationClip] = {}

    def track(path: str, name: str, jstype: str, at: list[int], values: list[Any]) -> None:
        clip = clips.setdefault(path, mcanim.AnimationClip(fps=fps))
        clip.tracks[name] = mcanim.AnimationTrack(name, jstype, list(at), list(values))

    for motion in playback.motions:
        poses = motion.poses
        if hold:
            poses = np.concatenate([poses, poses[-1:]])
        for g, path in enumerate(motion.layer.paths):
            track(path, "position", "vector3", keys, poses[:, g, :3].tolist())
            track(path, "quaternion", "quaternion", keys, poses[:, g, 3:].tolist())
            if motion.visible is not None and not motion.visible[:, g].all():
                column = motion.visible[:, g]
                at = [0] + [int(f) for f in np.flatnonzero(column[1:] != column[:-1]) + 1]
                track(path, "visible", "boolean", at, [bool(column[f]) for f in at])
    end = keys[-1]  # every clip lasts the whole playback: a looping clip repeats on its own
    for path, f in pieces:
        at = [0, f, end] if f < end else [0, f]
        track(path, "visible", "boolean", at, [False, True, True][:len(at)])
    animation = mcanim.Animation(default_framerate=fps)
    for path, clip in clips.items():
        animation.clips[node(path)] = clip
    return animation



class _Loader(MeshcatVisualizer):  # type: ignore[misc]
    """Pinocchio's meshcat loader, with COLLADA meshes sent as coloured triangles
    (:mod:`pathtrack.viewer.meshes`): meshcat's own DAE loader scatters their parts."""

    def loadViewerGeometryObject(self, geometry_object: pin.GeometryObject,
                                 geometry_type: pin.GeometryType,
                                 color: Any = None) -> None:
        mesh_path = getattr(geometry_object, "meshPath", "") or ""
        if not mesh_path.lower().endswith(".dae"):
            return super().loadViewerGeometryObject(geometry_object, geometry_type, color)
        from pathtrack.viewer.meshes import load_dae

        try:
            mesh = load_dae(mesh_path)
        except PlaybackError as exc:  # no triangles trimesh can read: meshcat's own loader
            logger.warning("%s; meshcat's COLLADA loader draws it instead", exc)
            return super().loadViewerGeometryObject(geometry_object, geometry_type, color)
        node = self.viewer[self.getViewerNodeName(geometry_object, geometry_type)]
        if color is None:  # the DAE's own colours
            material = mcg.MeshPhongMaterial(vertexColors=True)
        else:
            rgba = [float(c) for c in color]
            material = mcg.MeshPhongMaterial(
                color=int(rgba[0] * 255) * 65536 + int(rgba[1] * 255) * 256 + int(rgba[2] * 255),
                transparent=rgba[3] < 1.0, opacity=rgba[3])
        node.set_object(mcg.TriangularMeshGeometry(mesh.vertices, mesh.faces,
                                                   color=mesh.colors), material)
        return None


def _start_server(host: str) -> tuple[subprocess.Popen[bytes], str]:
    """Start meshcat's server on ``host`` (see :mod:`pathtrack.viewer._server`); return
    the process and its command socket's address."""
    command = [sys.executable, "-u", "-m", "pathtrack.viewer._server", "--host", host,
               "--parent", str(os.getpid())]
    # Its own session: a Ctrl-C in the terminal reaches this process, which ends it.
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline().decode(errors="replace").strip()
        if not line.startswith("zmq_url="):
            proc.wait(timeout=10)
            error = proc.stderr.read().decode(errors="replace").strip() if proc.stderr else ""
            raise PlaybackError(f"the meshcat server did not start on {host!r} (exit "
                                f"{proc.returncode}): {error.splitlines()[-1] if error else line}")
        proc.stdout.readline()  # web_url=...
    except BaseException:
        _stop_server(proc)
        raise
    atexit.register(_stop_server, proc)
    return proc, line.removeprefix("zmq_url=")


def _stop_server(proc: subprocess.Popen[bytes] | None) -> None:
    """End a server process started by :func:`_start_server` (idempotent); its ports
    are free when this returns."""
    if proc is None:
        return
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            stream.close()


def _check_server(zmq_url: str, timeout_s: float = 3.0) -> None:
    """Raise :class:`PlaybackError` unless a meshcat server answers at ``zmq_url``."""
    socket = zmq.Context.instance().socket(zmq.REQ)
    socket.setsockopt(zmq.RCVTIMEO, int(timeout_s * 1000))
    socket.setsockopt(zmq.LINGER, 0)
    try:
        socket.connect(zmq_url)
        socket.send(b"url")
        socket.recv()
    except zmq.ZMQError as exc:
        raise PlaybackError(
            f"no meshcat server answers at {zmq_url!r} ({exc}); start one with "
            "`meshcat-server`, or leave zmq_url out to start one"
        ) from exc
    finally:
        socket.close()
