"""Browser playback: frames of a rollout, limit colours, the nominal robot, HTML export."""

from __future__ import annotations

import base64
import re
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest
import umsgpack

from pathtrack.dynamics import PathDynamics
from pathtrack.experiment import load_experiment
from pathtrack.planning.planner import MinTimePlanner, PlannerSettings
from pathtrack.sim import Rollout
from pathtrack.viewer import (
    LIMIT_COLOR,
    PlaybackError,
    Viewer,
    load_geometry,
    playback_frames,
    tube_mesh,
)
from tests._experiments import planned


def make_rollout(q: np.ndarray, saturated: np.ndarray, dt: float = 1e-3) -> Rollout:
    """A rollout with the given configurations and saturation flags (the rest zero)."""
    K, nv = saturated.shape
    zeros = np.zeros((K, nv))
    return Rollout(t=np.arange(K) * dt, q=q, v=zeros, tau_cmd=zeros, tau=zeros,
                   saturated=saturated, status=np.zeros(K, dtype=np.int8),
                   progress=np.full(K, np.nan), metadata={"robot": "planar2"})


@pytest.fixture(scope="module")
def paper():
    experiment, _, plan = planned("paper", 300)
    return experiment, plan


@pytest.fixture(scope="module")
def geometry(planar2):
    return load_geometry(planar2)


# ------------------------------------------------------------------- frames
def test_frames_sample_the_rollout_at_fps_times_speed(planar2):
    K = 1001  # 1 s at 1 kHz
    q = np.column_stack([np.linspace(0.0, 1.0, K), np.zeros(K)])
    rollout = make_rollout(q, np.zeros((K, 2), dtype=bool))
    frames = playback_frames(rollout, planar2, fps=50.0, speed=0.5)
    # 0.5 rollout seconds per second: 2 s of playback at 50 fps, 100 intervals.
    assert len(frames) == 101
    np.testing.assert_allclose(frames.time, np.arange(101) * 0.01, atol=1e-12)
    np.testing.assert_allclose(frames.wall_time, np.arange(101) / 50.0)
    np.testing.assert_array_equal(frames.sample, np.arange(101) * 10)
    np.testing.assert_allclose(frames.q[:, 0], frames.time, atol=1e-12)
    assert frames.nominal_q is None


def test_last_frame_is_the_last_sample(planar2):
    K = 1035
    rollout = make_rollout(np.zeros((K, 2)), np.zeros((K, 2), dtype=bool))
    frames = playback_frames(rollout, planar2, fps=30.0)
    assert frames.sample[-1] == K - 1
    assert frames.time[-1] == pytest.approx(rollout.t[-1])
    assert np.all(np.diff(frames.time) > 0)


def test_saturated_joints_get_the_limit_colour_at_the_right_samples(planar2, geometry):
    K = 101
    saturated = np.zeros((K, 2), dtype=bool)
    saturated[15, 0] = True  # a 1 ms blip of joint1, between frames 1 and 2
    saturated[41:60, 1] = True  # joint2 from 41 ms to 59 ms
    rollout = make_rollout(np.zeros((K, 2)), saturated)
    frames = playback_frames(rollout, planar2, fps=100.0)  # one frame per 10 samples
    np.testing.assert_array_equal(frames.sample, np.arange(11) * 10)
    expected = np.zeros((11, 2), dtype=bool)
    expected[2, 0] = True  # the blip shows on the next frame, not lost between frames
    expected[5:7, 1] = True  # frames at 50 and 60 ms cover (40, 50] and (50, 60]
    np.testing.assert_array_equal(frames.saturated, expected)

    links = geometry.links_at_limit(frames.saturated)  # (F, ngeoms) of the visual shapes
    parents = np.array([obj.parentJoint for obj in geometry.visual.geometryObjects])
    names = [obj.name for obj in geometry.visual.geometryObjects]
    assert links.shape == (11, len(names))
    for g, name in enumerate(names):
        if parents[g] == 0:
            assert not links[:, g].any(), name  # the base never turns red
        else:
            np.testing.assert_array_equal(links[:, g], expected[:, parents[g] - 1], name)
    assert any(name.startswith("link1") for name in names)


def test_slow_motion_keeps_saturated_samples(planar2):
    K = 20
    saturated = np.zeros((K, 2), dtype=bool)
    saturated[7, 1] = True
    frames = playback_frames(make_rollout(np.zeros((K, 2)), saturated), planar2,
                             fps=60.0, speed=0.01)  # several frames per sample
    shown = frames.saturated[frames.sample == 7]
    assert shown.shape[0] > 1 and shown[:, 1].all() and not shown[:, 0].any()
    assert not frames.saturated[frames.sample != 7].any()


def test_nominal_robot_follows_the_plan_in_time(paper):
    experiment, plan = paper
    robot, coords = experiment.robot, experiment.coords
    duration = plan.duration
    K = int(1.5 * duration / 1e-3)
    rollout = make_rollout(np.tile(plan.joint_path.q[0], (K, 1)), np.zeros((K, 2), dtype=bool))
    frames = playback_frames(rollout, robot, nominal=plan, fps=40.0)
    assert frames.nominal_q is not None and frames.nominal_q.shape == (len(frames), 2)
    for f in (0, 7, 19, len(frames) - 1):
        t = frames.time[f]
        expected = plan.joint_path.evaluate(float(plan.profile.s_at_time(t)), robot)[0]
        np.testing.assert_allclose(frames.nominal_q[f], expected, atol=1e-12)
        # Independent of the formula: the nominal tool is on the circle, at angle s(t).
        y = robot.operational_point(frames.nominal_q[f], coords.space)
        p = coords.to_path(y, float(plan.profile.s_at_time(t)))
        assert p[0] == pytest.approx(0.1, abs=1e-6)
        assert p[1] == pytest.approx(float(plan.profile.s_at_time(t)), abs=1e-5)
    # The plan is over before the rollout: the nominal robot rests at the end of the path.
    late = frames.time > duration + 0.05
    assert late.any()
    end = robot.operational_point(frames.nominal_q[late][-1], coords.space)
    np.testing.assert_allclose(end, coords.path_point(coords.s_range[1]), atol=1e-6)


def test_nominal_robot_of_a_redundant_arm_shows_the_null_space_motion():
    """ur5 on a position circle: the nominal robot is q_n(s_n(t)), on the path and with the
    joint path's null-space coordinates held, not any configuration on the path; and it
    moves in the null space (the configuration changes beyond what the path fixes)."""
    experiment = load_experiment("ur5_position")
    dynamics = PathDynamics(experiment.robot, experiment.coords)
    plan = MinTimePlanner(dynamics, PlannerSettings(grid_points=300)).plan(experiment.q_start)
    robot, coords = experiment.robot, experiment.coords
    C, q0 = plan.joint_path.null_constraint
    K = int(plan.duration / 1e-3)
    rollout = make_rollout(np.tile(q0, (K, 1)), np.zeros((K, robot.nv), dtype=bool))
    frames = playback_frames(rollout, robot, nominal=plan, fps=30.0)
    q_nominal = frames.nominal_q
    assert q_nominal.shape == (len(frames), robot.nq)
    for f in range(0, len(frames), 3):
        s = float(plan.profile.s_at_time(frames.time[f]))
        y = robot.operational_point(q_nominal[f], coords.space)
        np.testing.assert_allclose(y, coords.path_point(s), atol=1e-6)
        assert np.abs(C @ robot.difference(q0, q_nominal[f])).max() < 1e-6
    # the wrist joints (free on a position path) move with the joint path
    assert np.ptp(q_nominal[:, 3:], axis=0).max() > 0.05


def test_bad_playback_settings_raise(planar2, ur5):
    rollout = make_rollout(np.zeros((10, 2)), np.zeros((10, 2), dtype=bool))
    with pytest.raises(PlaybackError, match="fps"):
        playback_frames(rollout, planar2, fps=0.0)
    with pytest.raises(PlaybackError, match="speed"):
        playback_frames(rollout, planar2, speed=-1.0)
    with pytest.raises(PlaybackError, match="nq = 2 but robot 'ur5' has nq = 6"):
        playback_frames(rollout, ur5)


# ----------------------------------------------------------------- geometry
def test_geometry_of_a_reduced_model_matches_the_robot(panda):
    geometry = load_geometry(panda)  # fingers locked: the shapes are reduced the same way
    assert geometry.model.nq == panda.nq == 7
    assert [geometry.model.names[j] for j in range(1, geometry.model.njoints)] == (
        panda.joint_names)
    q = panda.neutral() + 0.3
    origins = geometry.joint_origins(q)[0]
    last = geometry.model.njoints - 1
    placement = panda.tool_placement(q)
    # The tool hangs below the last joint by a fixed offset; compare the distance to it.
    reach = np.linalg.norm(placement.translation - origins[last])
    assert 0.0 < reach < 0.3
    assert geometry.visual.ngeoms > 0 and geometry.light.ngeoms > 0
    assert all(obj.parentJoint < geometry.model.njoints
               for obj in geometry.light.geometryObjects)


def test_tube_mesh_is_a_tube():
    points = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.505, 0.0, 0.0],
                       [1.0, 0.5, 0.0]])
    vertices, faces = tube_mesh(points, radius=0.01, sides=6)
    assert vertices.shape == (3 * 6, 3)  # the repeated and the too close points are dropped
    assert faces.shape == (2 * 2 * 6, 3) and faces.max() == len(vertices) - 1
    ring = vertices[:6] - points[0]
    np.testing.assert_allclose(np.linalg.norm(ring, axis=1), 0.01)
    np.testing.assert_allclose(ring[:, 0], 0.0, atol=1e-12)  # normal to the first segment
    assert tube_mesh(points[:1], radius=0.01) is None


# --------------------------------------------------------------- the viewer
def _commands(html: str) -> list[dict]:
    """Decode the meshcat commands a standalone page replays."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in blobs]


def _port_open(port: int) -> bool:
    with socket.socket() as sock:
        sock.settimeout(0.5)
        return sock.connect_ex(("127.0.0.1", port)) == 0


def test_html_export_is_one_self_contained_file(tmp_path, paper):
    experiment, plan = paper
    robot = experiment.robot
    K = 400
    q = plan.joint_path.q[np.linspace(0, len(plan.joint_path.q) - 1, K).astype(int)]
    saturated = np.zeros((K, 2), dtype=bool)
    saturated[100:200, 0] = True  # joint1 at its limit from 0.1 s to 0.2 s
    rollout = make_rollout(q, saturated)
    with Viewer(robot, open=False) as viewer:
        out = viewer.export_html(tmp_path / "run.html", rollout, coords=experiment.coords,
                                 nominal=plan, fps=50.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.html"]
    html = out.read_text(encoding="utf-8")
    size = out.stat().st_size
    assert 0.8e6 < size < 5e6  # meshcat's viewer code (~0.85 MB) and a small scene
    assert not re.search(r"<script[^>]*\bsrc\s*=", html)  # all code inline
    assert not re.search(r"""(src|href)\s*=\s*["']?https?:""", html)
    assert "new MeshCat.Viewer" in html

    commands = _commands(html)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    assert any("/pathtrack/robot/visuals/link1" in p for p in objects)
    assert any("/pathtrack/nominal/visuals/" in p for p in objects)
    assert "/meshcat/pathtrack/playback/desired" in objects
    animations = [c for c in commands if c["type"] == "set_animation"]
    assert len(animations) == 1
    clips = {a["path"]: a["clip"] for a in animations[0]["animations"]}
    fps = 50.0
    for path, clip in clips.items():
        assert clip["fps"] == fps, path

    def visible(path: str) -> dict[int, bool]:
        track = next(t for t in clips[path]["tracks"] if t["name"] == ".visible")
        return {key["time"]: key["value"] for key in track["keys"]}

    # joint1 saturated from sample 100 to 199: frames 5..9 (samples 100..180) and
    # frame 10 (window (180, 200] holds 181..199) are red; frame 11 is not.
    red = next(p for p in clips if "/pathtrack/limit/visuals/" in p and "link1_0" in p)
    assert visible(red) == {0: False, 5: True, 11: False}
    grey = "/meshcat/pathtrack/robot/visuals/link1_0"
    assert visible(grey) == {0: True, 5: False, 11: True}
    assert not any("link2" in p for p in clips if "/pathtrack/limit/" in p)  # never saturated
    # The red copy has the limit colour.
    red_object = next(c for c in commands if c["type"] == "set_object" and c["path"] == red)
    color = red_object["object"]["materials"][0]["color"]
    expected = (int(LIMIT_COLOR[0] * 255) << 16) + (int(LIMIT_COLOR[1] * 255) << 8) + int(
        LIMIT_COLOR[2] * 255)
    assert color == expected
    # Every frame of the robot is a key: the last one is the rollout's end.
    position = next(t for t in clips[grey]["tracks"] if t["name"] == ".position")
    assert position["keys"][-1]["time"] == 20  # 0.399 s at 50 fps, last sample


def test_live_playback_keeps_to_the_clock_and_close_frees_the_server(paper):
    experiment, plan = paper
    K = 600
    q = plan.joint_path.q[np.linspace(0, len(plan.joint_path.q) - 1, K).astype(int)]
    saturated = np.zeros((K, 2), dtype=bool)
    saturated[300:, 1] = True
    rollout = make_rollout(q, saturated)
    viewer = Viewer(experiment.robot, open=False)
    viewer.draw_path([[0.0, 0.0], [0.3, 0.0]], name="mine")
    pid = viewer.server_pid
    port = int(viewer.url.rsplit(":", 1)[1].split("/")[0])
    assert pid is not None and _port_open(port)
    start = time.perf_counter()
    sent = viewer.play(rollout, coords=experiment.coords, speed=2.0, fps=20.0)
    elapsed = time.perf_counter() - start
    assert 0.25 < elapsed < 1.5  # 0.6 s of rollout at double speed: 0.3 s
    assert 2 <= sent <= 8
    start = time.perf_counter()
    viewer.play(rollout, loop=True, speed=0.1, duration_limit=0.5)
    assert time.perf_counter() - start < 1.5
    scene = {c["path"] for c in _commands(viewer.vis.static_html()) if c["type"] == "set_object"}
    assert any("/pathtrack/limit/" in p for p in scene)
    # Showing a configuration clears the playback (red links, trace), not the user's lines.
    viewer.show(experiment.q_start)
    scene = {c["path"] for c in _commands(viewer.vis.static_html()) if c["type"] == "set_object"}
    assert not any("/pathtrack/limit/" in p or "/pathtrack/playback/" in p for p in scene)
    assert "/meshcat/pathtrack/lines/mine" in scene
    viewer.close()
    viewer.close()  # idempotent
    assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    assert not _port_open(port)
    with pytest.raises(PlaybackError, match="closed"):
        viewer.show(experiment.q_start)


def _listening(pid: int) -> list[tuple[str, int]]:
    """The (address, port) pairs process ``pid`` listens on (TCP, IPv4 and IPv6)."""
    return [(c.laddr.ip, c.laddr.port) for c in psutil.Process(pid).net_connections("inet")
            if c.status == psutil.CONN_LISTEN]


def test_the_viewer_serves_this_machine_only(planar2):
    with Viewer(planar2, open=False) as viewer:
        listening = _listening(viewer.server_pid)
        web_port = int(viewer.url.rsplit(":", 1)[1].split("/")[0])
        zmq_port = int(viewer.zmq_url.rsplit(":", 1)[1])
        assert viewer.url.startswith("http://127.0.0.1:")
    # Both sockets, and nothing on 0.0.0.0 or [::] (meshcat's own server binds those).
    assert sorted(listening) == sorted([("127.0.0.1", web_port), ("127.0.0.1", zmq_port)])


def test_the_viewer_server_dies_with_the_process_that_started_it(tmp_path):
    """Even a SIGKILL of its parent, which runs no cleanup, leaves no server behind."""
    script = ("from pathtrack.robot import load_robot; from pathtrack.viewer import Viewer; "
              "import time; v = Viewer(load_robot('planar2'), open=False); "
              "print(v.server_pid, flush=True); time.sleep(60)")
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        pid = int(parent.stdout.readline())
        server = psutil.Process(pid)
        assert server.ppid() == parent.pid and server.is_running()
        ports = [port for _, port in _listening(pid)]
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)
        server.wait(timeout=5)  # psutil.TimeoutExpired if it outlived its parent
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
    assert not any(_port_open(port) for port in ports)


def test_attaching_to_no_server_fails_fast(planar2):
    start = time.perf_counter()
    with pytest.raises(PlaybackError, match="no meshcat server answers"):
        Viewer(planar2, zmq_url="tcp://127.0.0.1:1", open=False)
    assert time.perf_counter() - start < 10


def test_a_viewer_attaches_to_a_running_server_and_leaves_it_running(planar2):
    with Viewer(planar2, open=False) as first:
        second = Viewer(planar2, zmq_url=first.zmq_url, open=False)
        assert second.server_pid is None and second.url == first.url
        second.show([0.3, 1.0])
        second.close()
        server = psutil.Process(first.server_pid)
        assert server.is_running() and server.status() != psutil.STATUS_ZOMBIE  # not ours
        first.show([0.0, 0.5])  # and it still answers
    assert not server.is_running() or server.status() == psutil.STATUS_ZOMBIE
